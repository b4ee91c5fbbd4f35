//! Regression tests of the API contract: each answer once found wrong, asked again of the real
//! server, plus the OpenAPI shapes generated clients rely on.

mod common;
use common::*;
use serde_json::{Value, json};

async fn problem(r: reqwest::Response, status: u16) -> Value {
    assert_eq!(r.status(), status);
    let ct = r.headers()["content-type"].to_str().unwrap().to_string();
    assert_eq!(ct, "application/problem+json");
    r.json().await.unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn waypoints_outside_the_volume_are_refused_at_the_post() {
    let s = Server::start(small(1, 4)).await;
    let c = client();
    for bad in [
        json!([1e300, 95.0, 10.0]),
        json!([-1e308, 95.0, 10.0]),
        json!([120.0, 95.0, -10.0]),
    ] {
        let body = json!({"waypoints": ["start", bad, "end"]});
        let p = problem(post_json(&c, &s.url("/v1/plans"), &body).await, 422).await;
        assert_eq!(pointers(&p), ["/waypoints/1"], "{bad}: {p}");
        assert!(p["detail"].as_str().unwrap().contains("outside"), "{p}");
        let p = problem(post_json(&c, &s.url("/v1/comparisons"), &body).await, 422).await;
        assert_eq!(pointers(&p), ["/waypoints/1"], "{bad}: {p}");
    }
    // A number JSON cannot hold as f64 is a 400, never a job.
    let r = post_body(
        &c,
        &s.url("/v1/plans"),
        r#"{"waypoints": ["start", [1e400, 0, 0], "end"]}"#,
    )
    .await;
    assert_eq!(r.status(), 400);
    // An empty id is refused by name, like an unknown one.
    let p = problem(
        post_json(&c, &s.url("/v1/plans"), &json!({"waypoints": ["", "end"]})).await,
        422,
    )
    .await;
    assert_eq!(pointers(&p), ["/waypoints/0"], "{p}");
    s.shutdown().await.unwrap();
}

/// A hollow box: six 1 m walls around a 10 m cube of free space centred on (20, 20, 20).
fn shell_scene() -> Value {
    let wall = |c: [f64; 3], h: [f64; 3]| json!({"type": "box", "center": c, "half_extents": h});
    json!({
        "obstacles": [
            wall([14.5, 20.0, 20.0], [0.5, 6.0, 6.0]),
            wall([25.5, 20.0, 20.0], [0.5, 6.0, 6.0]),
            wall([20.0, 14.5, 20.0], [6.0, 0.5, 6.0]),
            wall([20.0, 25.5, 20.0], [6.0, 0.5, 6.0]),
            wall([20.0, 20.0, 14.5], [6.0, 6.0, 0.5]),
            wall([20.0, 20.0, 25.5], [6.0, 6.0, 0.5]),
        ],
        "vulnerable_points": [],
        "start": [2.0, 2.0, 0.0],
        "end": [38.0, 2.0, 0.0],
        "volume": {"min": [0.0, 0.0, 0.0], "max": [40.0, 40.0, 40.0]},
        "safety_margin_m": 0.5
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_enclosed_waypoint_is_named_when_the_job_fails() {
    let s = Server::start(small(1, 4)).await;
    let c = client();
    let body = json!({
        "scene": shell_scene(),
        "waypoints": ["start", [38.0, 38.0, 5.0], [20.0, 20.0, 20.0], "end"],
    });
    let r = post_json(&c, &s.url("/v1/plans?wait=60"), &body).await;
    assert_eq!(r.status(), 200);
    let job: Value = r.json().await.unwrap();
    assert_eq!(job["status"], "failed", "{job}");
    assert_eq!(pointers(&job["error"]), ["/waypoints/2"], "{job}");
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_numeric_parameter_is_bounded_in_validation() {
    let s = Server::start(small(1, 4)).await;
    let c = client();
    for (field, v) in [
        ("vmax_mps", json!(1e-300)),
        ("amax_mps2", json!(1e-300)),
        ("corridor_width_m", json!(1e-300)),
        ("time_weight", json!(1e-300)),
        ("seed", json!(9_007_199_254_740_992_u64)),
    ] {
        let body = json!({"params": {field: v}});
        let p = problem(post_json(&c, &s.url("/v1/plans"), &body).await, 422).await;
        assert_eq!(pointers(&p), [format!("/params/{field}")], "{p}");
    }
    // The largest documented seed is accepted.
    let r = post_json(
        &c,
        &s.url("/v1/plans"),
        &json!({"params": {"seed": 9_007_199_254_740_991_u64}}),
    )
    .await;
    assert_eq!(r.status(), 202);
    s.shutdown().await.unwrap();
}

#[tokio::test]
async fn quay_crane_problems_name_their_field_and_answers_stay_finite() {
    let s = Server::start(small(1, 4)).await;
    let c = client();
    let url = s.url("/v1/scenes/quay-crane");
    let p = problem(post_json(&c, &url, &json!({"backreach_m": 12})).await, 422).await;
    assert_eq!(pointers(&p), ["/backreach_m"], "{p}");
    for field in ["outreach_m", "center_y_m", "rail_x_m", "backreach_m"] {
        let p = problem(post_json(&c, &url, &json!({ field: 1e308 })).await, 422).await;
        assert_eq!(pointers(&p), [format!("/{field}")], "{p}");
    }
    // The extremes of the documented ranges build a scene of numbers only.
    let r = post_json(&c, &url, &json!({"rail_x_m": 10000, "center_y_m": -10000})).await;
    assert_eq!(r.status(), 200);
    let text = r.text().await.unwrap();
    // serde_json writes a non-finite number as null; arrays hold only numbers here.
    assert!(!text.contains("[null") && !text.contains(",null"), "{text}");
    s.shutdown().await.unwrap();
}

#[tokio::test]
async fn identical_or_overlapping_cranes_are_refused_alike() {
    let s = Server::start(small(1, 4)).await;
    let c = client();
    let url = s.url("/v1/scenes/quay");
    let p = problem(post_json(&c, &url, &json!({"cranes": [{}, {}]})).await, 422).await;
    assert_eq!(pointers(&p), ["/cranes/1/center_y_m"], "{p}");
    let p = problem(
        post_json(&c, &url, &json!({"cranes": [{}, {"center_y_m": 105.0}]})).await,
        422,
    )
    .await;
    assert_eq!(pointers(&p), ["/cranes/1/center_y_m"], "{p}");
    let r = post_json(&c, &url, &json!({"cranes": [{}, {"center_y_m": 155.0}]})).await;
    assert_eq!(r.status(), 200);
    let p = problem(post_json(&c, &url, &json!({"cranes": []})).await, 422).await;
    assert_eq!(pointers(&p), ["/cranes"], "{p}");
    // A terminal's quay line: 32 cranes 40 m apart are one scene, 33 are refused.
    let row = |n: usize| -> Vec<Value> {
        (0..n)
            .map(|k| json!({"center_y_m": 95.0 + 40.0 * k as f64}))
            .collect()
    };
    let r = post_json(&c, &url, &json!({"cranes": row(32)})).await;
    assert_eq!(r.status(), 200);
    let scene: Value = r.json().await.unwrap();
    assert_eq!(
        scene["vulnerable_points"].as_array().unwrap().len(),
        32 * 40
    );
    let p = problem(post_json(&c, &url, &json!({"cranes": row(33)})).await, 422).await;
    assert_eq!(pointers(&p), ["/cranes"], "{p}");
    assert!(p.to_string().contains("give 1 to 32 cranes, got 33"), "{p}");
    let p = problem(
        post_json(&c, &url, &json!({"cranes": [{"backreach_m": 12}]})).await,
        422,
    )
    .await;
    assert_eq!(pointers(&p), ["/cranes/0/backreach_m"], "{p}");
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn get_with_wait_long_polls_plans_and_comparisons() {
    let s = Server::start(small(1, 8)).await;
    let c = client();
    for (post, body) in [
        ("/v1/plans", json!({"params": {"seed": 5}})),
        (
            "/v1/comparisons",
            json!({"methods": ["quayplan"], "trials": 1}),
        ),
    ] {
        let r = post_json(&c, &s.url(post), &body).await;
        assert_eq!(r.status(), 202);
        let acc: Value = r.json().await.unwrap();
        let url = s.url(acc["links"]["self"].as_str().unwrap());
        // One GET, held until the job is final: no polling loop.
        let job = get_json(&c, &format!("{url}?wait=60")).await;
        assert_eq!(job["status"], "succeeded", "{job}");
        assert!(job["result"].is_object());
        // Out of range: a problem naming the parameter.
        let r = c.get(format!("{url}?wait=61")).send().await.unwrap();
        let p = problem(r, 422).await;
        assert_eq!(pointers(&p), ["/wait"]);
    }
    s.shutdown().await.unwrap();
}

#[tokio::test]
async fn protocol_errors_carry_a_useful_problem() {
    let s = Server::start(small(1, 4)).await;
    let c = client();
    // 405: a detail, and the Allow header says what is allowed.
    let r = c.put(s.url("/v1/plans")).send().await.unwrap();
    assert_eq!(r.headers()["allow"], "POST,GET,HEAD");
    let p = problem(r, 405).await;
    let detail = p["detail"].as_str().unwrap();
    assert!(detail.contains("PUT") && detail.contains("Allow"), "{p}");
    // 414: a problem body, not an empty answer.
    let long = format!("/v1/plans/{}", "a".repeat(20_000));
    let p = problem(c.get(s.url(&long)).send().await.unwrap(), 414).await;
    assert!(!p["detail"].as_str().unwrap().is_empty(), "{p}");
    // 400: the position once.
    let r = post_body(&c, &s.url("/v1/plans"), "{\"method\": }").await;
    let p = problem(r, 400).await;
    let detail = p["detail"].as_str().unwrap();
    assert_eq!(detail.matches("line").count(), 1, "{detail}");
    assert!(detail.starts_with("line 1, column 12"), "{detail}");
    s.shutdown().await.unwrap();
}

#[test]
fn the_document_describes_what_generated_clients_need() {
    let doc: Value =
        serde_json::from_str(&quayplan::service::openapi().to_pretty_json().unwrap()).unwrap();
    let schemas = &doc["components"]["schemas"];
    // Event streams are strings, their event shape in the description.
    for p in ["/v1/plans/{id}/events", "/v1/comparisons/{id}/events"] {
        let body = &doc["paths"][p]["get"]["responses"]["200"]["content"]["text/event-stream"];
        assert_eq!(body["schema"]["type"], "string", "{p}");
        let d = doc["paths"][p]["get"]["responses"]["200"]["description"]
            .as_str()
            .unwrap();
        assert!(d.contains("progress") && d.contains("done"), "{d}");
    }
    assert!(schemas.get("StreamEvent").is_none());
    // Obstacle: named variants, a discriminator, closed objects.
    let o = &schemas["Obstacle"];
    assert_eq!(o["discriminator"]["propertyName"], "type");
    for name in [
        "BoxObstacle",
        "CylinderObstacle",
        "CapsuleObstacle",
        "MeshObstacle",
    ] {
        let v = &schemas[name];
        assert_eq!(v["additionalProperties"], false, "{name}");
        assert!(
            o["oneOf"]
                .as_array()
                .unwrap()
                .iter()
                .any(|r| r["$ref"] == format!("#/components/schemas/{name}"))
        );
    }
    assert_eq!(
        schemas["BoxObstacle"]["properties"]["quaternion"]["maxItems"],
        4
    );
    assert_eq!(
        schemas["MeshObstacle"]["properties"]["vertices"]["items"]["minItems"],
        3
    );
    // QuayCraneParams: no defaults, every field bounded.
    for (k, p) in schemas["QuayCraneParams"]["properties"]
        .as_object()
        .unwrap()
    {
        assert!(p.get("default").is_none(), "{k}");
        assert!(p["minimum"].is_number() && p["maximum"].is_number(), "{k}");
    }
    let cranes = &schemas["QuayRequest"]["properties"]["cranes"];
    assert_eq!(
        (cranes["minItems"].as_u64(), cranes["maxItems"].as_u64()),
        (Some(1), Some(32))
    );
    // Fixed-length vectors.
    for (schema, field) in [
        ("Scene", "start"),
        ("Scene", "end"),
        ("FlightVolume", "min"),
        ("FlightVolume", "max"),
        ("VulnerablePoint", "position"),
        ("SimulationInput", "wind_mps"),
    ] {
        let f = &schemas[schema]["properties"][field];
        assert_eq!(
            (f["minItems"].as_u64(), f["maxItems"].as_u64()),
            (Some(3), Some(3)),
            "{schema}.{field}"
        );
    }
    let w = &schemas["WaypointInput"]["oneOf"];
    assert_eq!(w[0]["minLength"], 1);
    assert_eq!(w[1]["maxItems"], 3);
    assert_eq!(
        schemas["VulnerablePoint"]["properties"]["id"]["minLength"],
        1
    );
    // seed: exact in JavaScript.
    assert_eq!(
        schemas["ParamsInput"]["properties"]["seed"]["maximum"].as_u64(),
        Some((1 << 53) - 1)
    );
    // GET ?wait is documented.
    for p in ["/v1/plans/{id}", "/v1/comparisons/{id}"] {
        let params = doc["paths"][p]["get"]["parameters"].as_array().unwrap();
        assert!(
            params
                .iter()
                .any(|q| q["name"] == "wait" && q["in"] == "query"),
            "{p}"
        );
    }
}

/// schemathesis (stateful): one Idempotency-Key sent to POST /v1/comparisons and then to POST
/// /v1/plans answered the comparison's id for the plan, so the "created" plan was a 404. Keys are
/// per collection; within one collection the same key still answers the same job.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_idempotency_key_names_one_job_per_collection() {
    let s = Server::start(small(1, 8)).await;
    let c = client();
    let post = |path: &'static str, body: Value| {
        let c = c.clone();
        let url = s.url(path);
        async move {
            let r = c
                .post(url)
                .header("content-type", "application/json")
                .header("idempotency-key", "same-key-1")
                .body(body.to_string())
                .send()
                .await
                .unwrap();
            assert_eq!(r.status(), 202);
            let v: Value = r.json().await.unwrap();
            v["id"].as_str().unwrap().to_string()
        }
    };
    let comparison = post("/v1/comparisons", json!({"trials": 1})).await;
    let plan = post("/v1/plans", json!({"method": "uqp"})).await;
    assert_ne!(plan, comparison);
    let r = c
        .get(s.url(&format!("/v1/plans/{plan}")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(post("/v1/plans", json!({"method": "uqp"})).await, plan);
}
