//! Regression tests for what the API fuzzing (.ci/fuzz.sh, schemathesis) found.

mod common;
use common::*;
use serde_json::{Value, json};
use std::time::Duration;

/// schemathesis: `GET /readyz` answered 503 as a generic problem+json ("the error was logged"),
/// not the documented `Health` body: the problem middleware rewrote every non-problem 5xx.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn readyz_503_keeps_its_documented_health_body() {
    let s = Server::start(small(1, 1)).await;
    let c = client();
    // A comparison occupies the worker, a plan fills the one queue slot.
    let r = post_json(&c, &s.url("/v1/comparisons"), &json!({"trials": 5})).await;
    assert_eq!(r.status(), 202);
    let busy: Value = r.json().await.unwrap();
    let mut full = false;
    for _ in 0..100 {
        let r = post_json(&c, &s.url("/v1/plans"), &json!({"method": "uqp"})).await;
        if r.status() == 429 || s.state.jobs.queued() >= 1 {
            full = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(full, "could not fill the queue");
    let r = c.get(s.url("/readyz")).send().await.unwrap();
    assert_eq!(r.status(), 503);
    assert_eq!(
        r.headers()["content-type"].to_str().unwrap(),
        "application/json"
    );
    let h: Value = r.json().await.unwrap();
    assert_eq!(h["status"], "not_ready", "{h}");
    assert_eq!(h["queue_capacity"], 1, "{h}");
    assert_eq!(h["queued"], 1, "{h}");
    assert_eq!(h["workers"], 1, "{h}");
    // Unknown routes and bad methods are still problems.
    let r = c.get(s.url("/nope")).send().await.unwrap();
    assert_eq!(r.status(), 404);
    assert_eq!(
        r.headers()["content-type"].to_str().unwrap(),
        "application/problem+json"
    );
    let r = c.put(s.url("/healthz")).send().await.unwrap();
    assert_eq!(r.status(), 405);
    assert_eq!(
        r.headers()["content-type"].to_str().unwrap(),
        "application/problem+json"
    );
    let _ = c
        .delete(s.url(busy["links"]["self"].as_str().unwrap()))
        .send()
        .await;
    s.shutdown().await.unwrap();
}

/// Generated clients (issue 12): under OpenAPI 3.1 the schema of a `text/event-stream` response
/// describes the whole body, so a `$ref` to an event object made the generated Python client
/// crash on every events call. The body is declared as a string and the event shape is described
/// in words; the stream itself must still send `event:` progress|done with JSON `data:`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn event_streams_document_and_send_event_objects() {
    let doc = quayplan::service::openapi().to_pretty_json().unwrap();
    let doc: Value = serde_json::from_str(&doc).unwrap();
    for path in ["/v1/plans/{id}/events", "/v1/comparisons/{id}/events"] {
        let response = &doc["paths"][path]["get"]["responses"]["200"];
        let schema = &response["content"]["text/event-stream"]["schema"];
        assert_eq!(schema["type"], "string", "{path}: {schema}");
        assert!(schema.get("$ref").is_none(), "{path}: {schema}");
        let words = format!("{} {}", response["description"], schema["description"]);
        assert!(
            words.contains("progress") && words.contains("done"),
            "{path}: the event shape is not described: {words}"
        );
    }
    // A real stream: each event is `event:` progress|done with JSON `data:`.
    let s = Server::start(small(1, 4)).await;
    let c = client();
    let acc: Value = post_json(&c, &s.url("/v1/plans"), &json!({"method": "uqp"}))
        .await
        .json()
        .await
        .unwrap();
    let text = tokio::time::timeout(
        Duration::from_secs(60),
        c.get(s.url(acc["links"]["events"].as_str().unwrap()))
            .send()
            .await
            .unwrap()
            .text(),
    )
    .await
    .unwrap()
    .unwrap();
    let mut events = 0;
    for block in text.split("\n\n").filter(|b| b.contains("data:")) {
        let event = block
            .lines()
            .find_map(|l| l.strip_prefix("event: "))
            .unwrap();
        let data = block
            .lines()
            .find_map(|l| l.strip_prefix("data: "))
            .unwrap();
        assert!(matches!(event, "progress" | "done"), "{block}");
        let _: Value = serde_json::from_str(data).unwrap();
        events += 1;
    }
    assert!(events >= 2, "{text}");
    s.shutdown().await.unwrap();
}

/// Load benchmark / resource bounds: finished jobs were bounded by count (1,000) only, and one
/// simulated plan holds about 3 MB of samples (`simulate` with a fine `sample_dt_s`), so the
/// table could grow to gigabytes (measured: +57 MB per 20 such jobs). Now the finished jobs
/// share a byte budget; the oldest are evicted (and answer `expired`) past it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn finished_results_are_bounded_in_bytes() {
    let budget = 8 * 1024 * 1024;
    let s = Server::start(quayplan::service::ServiceConfig {
        max_retained_bytes: budget,
        ..small(2, 4)
    })
    .await;
    let c = client();
    let body = json!({"method": "uqp", "simulate": true, "params": {"sample_dt_s": 0.001}});
    let mut ids = Vec::new();
    for _ in 0..6 {
        let r = post_json(&c, &s.url("/v1/plans?wait=60"), &body).await;
        assert_eq!(r.status(), 200);
        let v: Value = r.json().await.unwrap();
        assert_eq!(v["status"], "succeeded");
        assert!(v["result"]["tracking"]["samples"].as_array().unwrap().len() > 10_000);
        ids.push(v["id"].as_str().unwrap().to_string());
        s.state.jobs.sweep();
        let held = s.state.jobs.retained_bytes();
        assert!(held <= budget, "{held} bytes held, budget {budget}");
    }
    // Each result is estimated at a few MB, so only the newest few are kept.
    let first: Value = get_json(&c, &s.url(&format!("/v1/plans/{}", ids[0]))).await;
    assert_eq!(first["status"], "expired", "{}", first["status"]);
    let last: Value = get_json(&c, &s.url(&format!("/v1/plans/{}", ids[5]))).await;
    assert_eq!(last["status"], "succeeded");
    s.shutdown().await.unwrap();
}

/// schemathesis warned that `POST /v1/plans` "mostly rejected generated data": the parameters had
/// no bounds in the OpenAPI document, only in `resolve_params`. They are documented now; this
/// checks every documented numeric bound of `ParamsInput` against what `resolve_params` accepts.
#[test]
fn documented_parameter_bounds_are_the_enforced_ones() {
    use quayplan::pipeline::Method;
    use quayplan::request::{ParamsInput, resolve_params};
    let doc: Value =
        serde_json::from_str(&quayplan::service::openapi().to_pretty_json().unwrap()).unwrap();
    let props = doc["components"]["schemas"]["ParamsInput"]["properties"]
        .as_object()
        .unwrap();
    let scene = quayplan::scene::quay_crane::default_scene();
    let accepts = |field: &str, v: f64| -> Option<bool> {
        let v = if v.fract() == 0.0
            && v.abs() < 1e16
            && props[field]["type"].to_string().contains("integer")
        {
            json!(v as i64)
        } else {
            json!(v)
        };
        let p: ParamsInput = serde_json::from_value(json!({ field: v })).ok()?;
        Some(resolve_params(Some(&p), Method::Uqp, &scene, "/params").is_ok())
    };
    let mut checked = 0;
    for (field, s) in props {
        let integer = s["type"].to_string().contains("integer");
        let step = |x: f64| {
            if integer {
                1.0
            } else {
                x.abs().max(1.0) * 1e-9
            }
        };
        if let Some(hi) = s["maximum"].as_f64() {
            assert_eq!(accepts(field, hi), Some(true), "{field} = max {hi}");
            assert_ne!(
                accepts(field, hi + step(hi)),
                Some(true),
                "{field} above {hi}"
            );
            checked += 1;
        }
        if let Some(lo) = s["minimum"].as_f64() {
            assert_eq!(accepts(field, lo), Some(true), "{field} = min {lo}");
            assert_ne!(
                accepts(field, lo - step(lo)),
                Some(true),
                "{field} below {lo}"
            );
            checked += 1;
        }
        if let Some(lo) = s["exclusiveMinimum"].as_f64() {
            assert_ne!(
                accepts(field, lo),
                Some(true),
                "{field} = exclusive min {lo}"
            );
            assert_eq!(
                accepts(field, lo + step(lo)),
                Some(true),
                "{field} above {lo}"
            );
            checked += 1;
        }
    }
    assert!(checked >= 16, "only {checked} bounds documented");
}
