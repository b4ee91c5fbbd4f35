//! The HTTP service end to end: the real server on 127.0.0.1:0.

mod common;
use common::*;
use quayplan::service::ServiceConfig;
use serde_json::{Value, json};
use std::time::Duration;

fn problem_type(r: &reqwest::Response) -> String {
    r.headers()
        .get("content-type")
        .map(|v| v.to_str().unwrap().to_string())
        .unwrap_or_default()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn plans_the_default_scene_by_polling_and_with_wait() {
    let s = Server::start(small(2, 8)).await;
    let c = client();
    let r = post_json(
        &c,
        &s.url("/v1/plans"),
        &json!({"scene": "default", "params": {"seed": 3}}),
    )
    .await;
    assert_eq!(r.status(), 202);
    let loc = r.headers()["location"].to_str().unwrap().to_string();
    let acc: Value = r.json().await.unwrap();
    assert_eq!(acc["status"], "queued");
    assert_eq!(loc, acc["links"]["self"].as_str().unwrap());
    let job = poll_final(&c, &s.url(&loc)).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    let m = &job["result"]["metrics"];
    assert!(m["collisions_detected"].as_u64().is_some());
    assert!(m["max_deviation_m"].as_f64().unwrap() <= 2.0);
    assert!(
        job["result"]["trajectory"]["segments"]
            .as_array()
            .unwrap()
            .len()
            > 10
    );

    // ?wait answers 200 with the finished job, and the same seed gives the same trajectory.
    let r = post_json(
        &c,
        &s.url("/v1/plans?wait=60"),
        &json!({"params": {"seed": 3}}),
    )
    .await;
    assert_eq!(r.status(), 200);
    let waited: Value = r.json().await.unwrap();
    assert_eq!(waited["status"], "succeeded");
    assert_eq!(waited["result"]["trajectory"], job["result"]["trajectory"]);
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn events_stream_ends_with_a_done_event() {
    let s = Server::start(small(1, 8)).await;
    let c = client();
    let acc: Value = post_json(&c, &s.url("/v1/plans"), &json!({}))
        .await
        .json()
        .await
        .unwrap();
    let events = acc["links"]["events"].as_str().unwrap();
    let r = c.get(s.url(events)).send().await.unwrap();
    assert_eq!(r.status(), 200);
    assert!(problem_type(&r).starts_with("text/event-stream"));
    let text = tokio::time::timeout(Duration::from_secs(60), r.text())
        .await
        .unwrap()
        .unwrap();
    let names: Vec<&str> = text
        .lines()
        .filter_map(|l| l.strip_prefix("event: "))
        .collect();
    assert!(names.len() >= 2, "{text}");
    assert_eq!(*names.last().unwrap(), "done");
    assert!(names[..names.len() - 1].iter().all(|n| *n == "progress"));
    let last_data = text
        .lines()
        .filter_map(|l| l.strip_prefix("data: "))
        .next_back()
        .unwrap();
    let done: Value = serde_json::from_str(last_data).unwrap();
    assert_eq!(done["status"], "succeeded");
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancelling_queued_and_running_jobs() {
    let s = Server::start(small(1, 8)).await;
    let c = client();
    // A comparison keeps the single worker busy; the plan behind it waits in the queue.
    let busy: Value = post_json(&c, &s.url("/v1/comparisons"), &json!({"trials": 5}))
        .await
        .json()
        .await
        .unwrap();
    let queued: Value = post_json(&c, &s.url("/v1/plans"), &json!({}))
        .await
        .json()
        .await
        .unwrap();
    let qurl = s.url(queued["links"]["self"].as_str().unwrap());
    let r = c.delete(&qurl).send().await.unwrap();
    assert_eq!(r.status(), 202);
    let v: Value = get_json(&c, &qurl).await;
    assert_eq!(v["status"], "cancelled");
    // Cancelling again: already final.
    let r = c.delete(&qurl).send().await.unwrap();
    assert_eq!(r.status(), 409);
    assert_eq!(problem_type(&r), "application/problem+json");
    // The running comparison stops cooperatively.
    let burl = s.url(busy["links"]["self"].as_str().unwrap());
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert_eq!(c.delete(&burl).send().await.unwrap().status(), 202);
    let v = poll_final(&c, &burl).await;
    assert_eq!(v["status"], "cancelled", "{v}");
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_queue_answers_429_with_retry_after() {
    let s = Server::start(small(1, 1)).await;
    let c = client();
    // The one worker takes the first comparison before the queue is filled, so that the queue's
    // one slot is what the later posts contend for (not the race of the worker's pickup).
    let first = post_json(&c, &s.url("/v1/comparisons"), &json!({"trials": 3})).await;
    assert_eq!(first.status(), 202);
    let first: Value = first.json().await.unwrap();
    let furl = s.url(first["links"]["self"].as_str().unwrap());
    for _ in 0..500 {
        if get_json(&c, &furl).await["status"] == "running" {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert_eq!(get_json(&c, &furl).await["status"], "running");
    let mut statuses = Vec::new();
    let mut retry_after = None;
    for _ in 0..5 {
        let r = post_json(&c, &s.url("/v1/comparisons"), &json!({"trials": 3})).await;
        if r.status() == 429 {
            retry_after = r
                .headers()
                .get("retry-after")
                .map(|v| v.to_str().unwrap().to_string());
            assert_eq!(problem_type(&r), "application/problem+json");
            let p: Value = r.json().await.unwrap();
            assert_eq!(p["status"], 429);
            statuses.push(429);
        } else {
            statuses.push(r.status().as_u16());
        }
    }
    assert!(
        statuses.contains(&202) && statuses.contains(&429),
        "{statuses:?}"
    );
    assert!(retry_after.unwrap().parse::<u64>().unwrap() >= 1);
    // Readiness reports the full queue.
    let r = c.get(s.url("/readyz")).send().await.unwrap();
    assert_eq!(r.status(), 503);
    s.state.jobs.drain(Duration::from_millis(0));
}

#[tokio::test]
async fn bad_requests_get_problem_json_with_pointers() {
    let s = Server::start(ServiceConfig {
        max_body_bytes: 256 * 1024,
        ..small(1, 4)
    })
    .await;
    let c = client();
    // 400: malformed, with line and column.
    let r = post_body(&c, &s.url("/v1/plans"), "{\n  \"method\": ").await;
    assert_eq!(r.status(), 400);
    assert_eq!(problem_type(&r), "application/problem+json");
    let p: Value = r.json().await.unwrap();
    assert!(p["detail"].as_str().unwrap().contains("line 2"), "{p}");
    // 415: not JSON.
    let r = c
        .post(s.url("/v1/plans"))
        .header("content-type", "text/plain")
        .body("{}")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 415);
    assert_eq!(problem_type(&r), "application/problem+json");
    // 413: over the limit.
    let big = format!("{{\"scene\":\"{}\"}}", "x".repeat(300_000));
    let r = post_body(&c, &s.url("/v1/plans"), big).await;
    assert_eq!(r.status(), 413);
    assert_eq!(problem_type(&r), "application/problem+json");
    // 422: an unknown field is named.
    let r = post_json(&c, &s.url("/v1/plans"), &json!({"params": {"vmax": 3}})).await;
    assert_eq!(r.status(), 422);
    let p: Value = r.json().await.unwrap();
    assert_eq!(p["errors"][0]["pointer"], "/params/vmax", "{p}");
    // 422: out-of-range values, each named.
    let r = post_json(
        &c,
        &s.url("/v1/plans"),
        &json!({"params": {"vmax_mps": -1, "sample_dt_s": 0}}),
    )
    .await;
    assert_eq!(r.status(), 422);
    let p: Value = r.json().await.unwrap();
    assert_eq!(pointers(&p), ["/params/vmax_mps", "/params/sample_dt_s"]);
    // 422: a wrong type deep inside a scene names the field inside it.
    let mut scene: Value = get_json(&c, &s.url("/v1/scenes/default")).await;
    scene["obstacles"][2]["radius_typo"] = json!(1);
    let r = post_json(&c, &s.url("/v1/plans"), &json!({"scene": scene})).await;
    assert_eq!(r.status(), 422);
    let p: Value = r.json().await.unwrap();
    assert!(
        p["errors"][0]["pointer"]
            .as_str()
            .unwrap()
            .starts_with("/scene/obstacles/2"),
        "{p}"
    );
    // 422: wait out of range.
    let r = post_json(&c, &s.url("/v1/plans?wait=600"), &json!({})).await;
    assert_eq!(r.status(), 422);
    // 404s, as problems.
    let r = c
        .get(s.url("/v1/plans/does-not-exist"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    assert_eq!(problem_type(&r), "application/problem+json");
    let r = c.get(s.url("/no/such/route")).send().await.unwrap();
    assert_eq!(r.status(), 404);
    assert_eq!(problem_type(&r), "application/problem+json");
    // 405 becomes a problem too.
    let r = c.put(s.url("/v1/plans")).send().await.unwrap();
    assert_eq!(r.status(), 405);
    assert_eq!(problem_type(&r), "application/problem+json");
    s.shutdown().await.unwrap();
}

#[tokio::test]
async fn a_waypoint_inside_the_crane_is_named() {
    let s = Server::start(small(1, 4)).await;
    let c = client();
    let scene: Value = get_json(&c, &s.url("/v1/scenes/default")).await;
    // The centre of the first obstacle is inside it.
    let o = &scene["obstacles"][0];
    let inside = o
        .get("center")
        .or_else(|| o.get("a"))
        .or_else(|| o.get("base_center"))
        .unwrap()
        .clone();
    let r = post_json(
        &c,
        &s.url("/v1/plans"),
        &json!({"waypoints": ["start", inside, "end"]}),
    )
    .await;
    assert_eq!(r.status(), 422);
    let p: Value = r.json().await.unwrap();
    assert_eq!(p["errors"][0]["pointer"], "/waypoints/1", "{p}");
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn results_expire_after_the_ttl() {
    let s = Server::start(ServiceConfig {
        result_ttl: Duration::from_millis(300),
        ..small(1, 4)
    })
    .await;
    let c = client();
    let r = post_json(&c, &s.url("/v1/plans?wait=60"), &json!({})).await;
    assert_eq!(r.status(), 200);
    let v: Value = r.json().await.unwrap();
    let url = s.url(v["links"]["self"].as_str().unwrap());
    tokio::time::sleep(Duration::from_millis(500)).await;
    let v: Value = get_json(&c, &url).await;
    assert_eq!(v["status"], "expired");
    assert!(v.get("result").is_none());
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn graceful_shutdown_finishes_the_job_in_flight_and_refuses_new_work() {
    let mut s = Server::start(small(1, 4)).await;
    let c = client();
    let acc: Value = post_json(&c, &s.url("/v1/plans"), &json!({"method": "uqp"}))
        .await
        .json()
        .await
        .unwrap();
    let url = s.url(acc["links"]["self"].as_str().unwrap());
    // Wait until it runs, then ask the server to stop.
    for _ in 0..200 {
        let v: Value = get_json(&c, &url).await;
        if v["status"] != "queued" {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    s.trigger_shutdown();
    tokio::time::sleep(Duration::from_millis(20)).await;
    // While draining: new work is refused with 503 (or the listener is already closed).
    if let Ok(r) = c.post(s.url("/v1/plans")).json(&json!({})).send().await {
        assert_eq!(r.status(), 503);
    }
    let res = tokio::time::timeout(Duration::from_secs(60), s.handle)
        .await
        .unwrap()
        .unwrap();
    assert!(res.is_ok());
    let after = s.state.jobs.get(acc["id"].as_str().unwrap()).unwrap();
    assert_eq!(after.status.as_str(), "succeeded");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn metrics_count_what_happened() {
    let s = Server::start(small(1, 4)).await;
    let c = client();
    assert_eq!(
        post_json(&c, &s.url("/v1/plans?wait=60"), &json!({}))
            .await
            .status(),
        200
    );
    assert_eq!(
        c.get(s.url("/v1/plans/nope"))
            .send()
            .await
            .unwrap()
            .status(),
        404
    );
    let text = get_text(&c, &s.url("/metrics")).await;
    assert!(
        text.contains(
            r#"quayplan_http_requests_total{route="/v1/plans",method="POST",status="200"} 1"#
        ),
        "{text}"
    );
    assert!(
        text.contains(
            r#"quayplan_http_requests_total{route="/v1/plans/{id}",method="GET",status="404"} 1"#
        ),
        "{text}"
    );
    assert!(
        text.contains(r#"quayplan_jobs_finished_total{kind="plan",status="succeeded"} 1"#),
        "{text}"
    );
    assert!(text.contains("quayplan_queue_depth 0"));
    assert!(
        text.contains(r#"quayplan_plan_stage_duration_seconds_count{stage="optimize"} 1"#),
        "{text}"
    );
    assert!(text.contains("quayplan_http_request_duration_seconds_bucket"));
    s.shutdown().await.unwrap();
}

#[tokio::test]
async fn health_docs_and_request_ids() {
    let s = Server::start(small(1, 4)).await;
    let c = client();
    let r = c
        .get(s.url("/healthz"))
        .header("x-request-id", "abc-123")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["x-request-id"], "abc-123");
    let r = c.get(s.url("/readyz")).send().await.unwrap();
    assert_eq!(r.status(), 200);
    assert!(
        c.get(s.url("/healthz"))
            .send()
            .await
            .unwrap()
            .headers()
            .contains_key("x-request-id")
    );
    let api: Value = get_json(&c, &s.url("/openapi.json")).await;
    assert!(api["paths"]["/v1/plans"]["post"].is_object());
    let r = c.get(s.url("/docs/")).send().await.unwrap();
    assert_eq!(r.status(), 200);
    assert!(r.text().await.unwrap().to_lowercase().contains("swagger"));
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_plan_can_be_flown_in_wind_and_bad_wind_is_named() {
    let s = Server::start(small(1, 4)).await;
    let c = client();
    let body = json!({"simulation": {"wind_mps": [6.0, 0.0, 0.0], "gust_std_mps": 1.5, "sensor_noise": true}, "params": {"seed": 4}});
    let r = post_json(&c, &s.url("/v1/plans?wait=60"), &body).await;
    assert_eq!(r.status(), 200);
    let v: Value = r.json().await.unwrap();
    assert_eq!(v["status"], "succeeded", "{v}");
    let t = &v["result"]["tracking"];
    let err = t["max_position_error_m"].as_f64().unwrap();
    assert!(err > 0.0 && err <= 1.0, "{err}");
    // The effective settings are echoed, so the flight can be reproduced.
    assert_eq!(
        v["result"]["params"]["simulation"]["wind_mps"],
        json!([6.0, 0.0, 0.0])
    );
    let r = post_json(
        &c,
        &s.url("/v1/plans"),
        &json!({"simulation": {"wind_mps": [40.0, 0.0, 0.0], "gust_std_mps": -1}}),
    )
    .await;
    assert_eq!(r.status(), 422);
    let p: Value = r.json().await.unwrap();
    assert_eq!(
        pointers(&p),
        ["/simulation/wind_mps", "/simulation/gust_std_mps"]
    );
    s.shutdown().await.unwrap();
}
