//! Tenants on the memory store, end to end: a job is its tenant's only (404 for another tenant
//! on every route that names it), a reader key may read but not write, each tenant lists its own
//! jobs, idempotency keys are per tenant and bound to the body, a per-tenant quota, the last
//! free worker kept for a tenant active lately while another floods, and a wrong-typed field
//! answering 422 naming its pointer.

mod common;
use common::*;
use quayplan::service::ServiceConfig;
use quayplan::service::auth::ApiKeys;
use serde_json::{Value, json};

const A: &str = "alpha-0123456789abcdef";
const A_READER: &str = "alpha-reader-99887766";
const B: &str = "beta-fedcba9876543210";
const PLAIN: &str = "plainkey-0a1b2c3d4e5f";

fn tenants(quota: usize) -> ServiceConfig {
    ServiceConfig {
        api_keys: ApiKeys::parse(
            Some(&format!("alpha:{A},alpha:{A_READER}:reader,beta:{B}")),
            Some((
                "keys.txt",
                &format!("# a plain key is its own tenant\n{PLAIN}\n"),
            )),
        )
        .unwrap(),
        tenant_quota: quota,
        ..small(1, 16)
    }
}

async fn send(
    c: &reqwest::Client,
    method: reqwest::Method,
    url: &str,
    key: &str,
    body: Option<&Value>,
) -> (u16, Value) {
    let mut r = c.request(method, url).bearer_auth(key);
    if let Some(b) = body {
        r = r.json(b);
    }
    let res = r.send().await.unwrap();
    let status = res.status().as_u16();
    let text = res.text().await.unwrap();
    (
        status,
        serde_json::from_str(&text).unwrap_or(Value::String(text)),
    )
}

fn ids(list: &Value) -> Vec<String> {
    list["items"]
        .as_array()
        .expect("a listing")
        .iter()
        .map(|j| j["id"].as_str().unwrap().to_string())
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn another_tenant_gets_404_and_a_reader_may_only_read() {
    let s = Server::start(tenants(0)).await;
    let c = client();
    use reqwest::Method as M;
    let (st, job) = send(
        &c,
        M::POST,
        &s.url("/v1/plans?wait=60"),
        A,
        Some(&json!({})),
    )
    .await;
    assert_eq!(st, 200, "{job}");
    assert_eq!(job["status"], "succeeded");
    assert_eq!(job["attempts"], 1, "one run: {job}");
    let id = job["id"].as_str().unwrap();
    let paths = [
        format!("/v1/plans/{id}"),
        format!("/v1/plans/{id}/events"),
        format!("/v1/plans/{id}/plots/scene.svg"),
        format!("/v1/plans/{id}/samples.csv"),
        format!("/v1/plans/{id}/exports/route.geojson"),
    ];
    for p in &paths {
        let (st, body) = send(&c, M::GET, &s.url(p), B, None).await;
        assert_eq!(st, 404, "{p} for another tenant: {body}");
        assert!(
            body["type"].as_str().unwrap().ends_with("/not-found"),
            "{body}"
        );
        // A plain key is a tenant of its own.
        assert_eq!(send(&c, M::GET, &s.url(p), PLAIN, None).await.0, 404, "{p}");
    }
    // The owner and its reader see it.
    for key in [A, A_READER] {
        assert_eq!(send(&c, M::GET, &s.url(&paths[0]), key, None).await.0, 200);
        assert_eq!(send(&c, M::GET, &s.url(&paths[2]), key, None).await.0, 200);
    }
    // Another tenant cannot cancel it: 404 as for a job that does not exist.
    assert_eq!(send(&c, M::DELETE, &s.url(&paths[0]), B, None).await.0, 404);
    // The reader may not write.
    let (st, p) = send(&c, M::POST, &s.url("/v1/plans"), A_READER, Some(&json!({}))).await;
    assert_eq!(st, 403, "{p}");
    assert!(
        p["type"].as_str().unwrap().ends_with("/read-only-key"),
        "{p}"
    );
    let (st, _) = send(&c, M::DELETE, &s.url(&paths[0]), A_READER, None).await;
    assert_eq!(st, 403);
    // The owner's DELETE of its finished job: 409, it is its job.
    assert_eq!(send(&c, M::DELETE, &s.url(&paths[0]), A, None).await.0, 409);

    // Listings: each tenant its own.
    let (st, la) = send(&c, M::GET, &s.url("/v1/plans"), A_READER, None).await;
    assert_eq!(st, 200, "{la}");
    assert_eq!(ids(&la), vec![id.to_string()]);
    assert_eq!(la["items"][0]["status"], "succeeded");
    let (_, lb) = send(&c, M::GET, &s.url("/v1/plans"), B, None).await;
    assert!(ids(&lb).is_empty(), "{lb}");
    let (_, lm) = send(&c, M::GET, &s.url("/v1/missions"), A, None).await;
    assert!(ids(&lm).is_empty(), "a plan is not a mission: {lm}");
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn listings_page_newest_first_and_filter_by_status() {
    let s = Server::start(tenants(0)).await;
    let c = client();
    use reqwest::Method as M;
    let mut made = Vec::new();
    for seed in 0..5 {
        let body = json!({"params": {"seed": seed}});
        let (st, j) = send(&c, M::POST, &s.url("/v1/plans?wait=60"), B, Some(&body)).await;
        assert_eq!(st, 200, "{j}");
        made.push(j["id"].as_str().unwrap().to_string());
    }
    // One of A's in between: never in B's pages.
    send(
        &c,
        M::POST,
        &s.url("/v1/plans?wait=60"),
        A,
        Some(&json!({})),
    )
    .await;
    let mut seen = Vec::new();
    let mut url = s.url("/v1/plans?limit=2");
    loop {
        let (st, page) = send(&c, M::GET, &url, B, None).await;
        assert_eq!(st, 200, "{page}");
        assert!(page["items"].as_array().unwrap().len() <= 2);
        seen.extend(ids(&page));
        match page["next"].as_str() {
            Some(n) => url = s.url(&format!("/v1/plans?limit=2&cursor={n}")),
            None => break,
        }
    }
    made.reverse();
    assert_eq!(seen, made, "every job once, newest first");
    let (_, ok) = send(&c, M::GET, &s.url("/v1/plans?status=succeeded"), B, None).await;
    assert_eq!(ids(&ok).len(), 5);
    let (_, none) = send(&c, M::GET, &s.url("/v1/plans?status=failed"), B, None).await;
    assert!(ids(&none).is_empty(), "{none}");
    for bad in ["limit=0", "limit=101", "cursor=abc"] {
        let (st, p) = send(&c, M::GET, &s.url(&format!("/v1/plans?{bad}")), B, None).await;
        assert_eq!(st, 422, "{bad}: {p}");
    }
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idempotency_keys_are_per_tenant_and_bound_to_the_body() {
    let s = Server::start(tenants(0)).await;
    let c = client();
    let post = |key: &'static str, idem: &'static str, body: Value| {
        let c = c.clone();
        let url = s.url("/v1/plans");
        async move {
            let res = c
                .post(url)
                .bearer_auth(key)
                .header("Idempotency-Key", idem)
                .json(&body)
                .send()
                .await
                .unwrap();
            let st = res.status().as_u16();
            (st, res.json::<Value>().await.unwrap())
        }
    };
    let body = json!({"params": {"seed": 11}});
    let (s1, j1) = post(A, "order-1", body.clone()).await;
    let (s2, j2) = post(A, "order-1", body.clone()).await;
    assert_eq!((s1, s2), (202, 202));
    assert_eq!(j1["id"], j2["id"], "same key, same body: one job");
    let (s3, p) = post(A, "order-1", json!({"params": {"seed": 12}})).await;
    assert_eq!(s3, 422, "same key, another body: {p}");
    assert!(
        p["type"]
            .as_str()
            .unwrap()
            .ends_with("/idempotency-key-reused"),
        "{p}"
    );
    let (s4, j4) = post(B, "order-1", body.clone()).await;
    assert_eq!(s4, 202, "{j4}");
    assert_ne!(j4["id"], j1["id"], "another tenant's key makes its own job");
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_tenant_past_its_quota_gets_429_and_others_are_served() {
    let s = Server::start(tenants(2)).await;
    let c = client();
    use reqwest::Method as M;
    let slow = json!({"trials": 8});
    let mut accepted = Vec::new();
    let mut refused = None;
    for _ in 0..4 {
        let (st, p) = send(&c, M::POST, &s.url("/v1/comparisons"), A, Some(&slow)).await;
        match st {
            202 => accepted.push(p["id"].as_str().unwrap().to_string()),
            429 => refused = Some(p),
            other => panic!("{other}: {p}"),
        }
    }
    assert_eq!(accepted.len(), 2, "the quota is 2 queued or running");
    let p = refused.expect("past the quota: 429");
    assert!(
        p["type"].as_str().unwrap().ends_with("/tenant-quota"),
        "{p}"
    );
    assert!(p["detail"].as_str().unwrap().contains('2'), "{p}");
    // The quota is read before the body is parsed: a body that would be a 422 is refused as
    // the quota, so a flooding tenant's refusals cost no parsing or preparation.
    let bad = json!({"trials": "many"});
    let (st, p) = send(&c, M::POST, &s.url("/v1/comparisons"), A, Some(&bad)).await;
    assert_eq!(st, 429, "{p}");
    assert!(
        p["type"].as_str().unwrap().ends_with("/tenant-quota"),
        "{p}"
    );
    // Another tenant still gets in.
    let (st, p) = send(&c, M::POST, &s.url("/v1/plans"), B, Some(&json!({}))).await;
    assert_eq!(st, 202, "{p}");
    // A cancelled job no longer counts: A has room again.
    for id in &accepted {
        let url = s.url(&format!("/v1/comparisons/{id}"));
        assert_eq!(send(&c, M::DELETE, &url, A, None).await.0, 202);
    }
    let until = std::time::Instant::now() + std::time::Duration::from_secs(30);
    loop {
        let (st, p) = send(&c, M::POST, &s.url("/v1/plans"), A, Some(&json!({}))).await;
        if st == 202 {
            break;
        }
        assert_eq!(st, 429, "{p}");
        assert!(std::time::Instant::now() < until, "the quota never freed");
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_wrong_typed_field_is_422_naming_its_pointer() {
    let s = Server::start(small(1, 4)).await;
    let c = client();
    for (body, pointer) in [
        (r#"{"method": 7}"#, "/method"),
        (r#"{"method": [1]}"#, "/method"),
        (r#"{"params": {"seed": "x"}}"#, "/params/seed"),
        (r#"{"params": 3}"#, "/params"),
        (r#"{"scene": 5}"#, "/scene"),
    ] {
        let res = post_body(&c, &s.url("/v1/plans"), body).await;
        assert_eq!(res.status(), 422, "{body}");
        let p: Value = res.json().await.unwrap();
        assert_eq!(pointers(&p), vec![pointer], "{body}: {p}");
    }
    let res = post_body(&c, &s.url("/v1/comparisons"), r#"{"methods": "uqp"}"#).await;
    assert_eq!(res.status(), 422);
    let res = post_body(&c, &s.url("/v1/missions"), r#"{"fleet": 7}"#).await;
    assert_eq!(res.status(), 422);
    // Not JSON at all stays 400.
    let res = post_body(&c, &s.url("/v1/plans"), r#"{"method": }"#).await;
    assert_eq!(res.status(), 400);
    s.shutdown().await.unwrap();
}

/// Tenant `key`'s comparisons with `status`.
async fn comparisons(c: &reqwest::Client, s: &Server, key: &str, status: &str) -> usize {
    let url = s.url(&format!("/v1/comparisons?status={status}"));
    let (st, list) = send(c, reqwest::Method::GET, &url, key, None).await;
    assert_eq!(st, 200, "{list}");
    ids(&list).len()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_flood_leaves_the_last_worker_to_a_tenant_active_lately() {
    let s = Server::start(ServiceConfig {
        workers: 2,
        ..tenants(0)
    })
    .await;
    let c = client();
    use reqwest::Method as M;
    let plan = |c: reqwest::Client, url: String| async move {
        let (st, j) = send(&c, M::POST, &url, B, Some(&json!({}))).await;
        assert_eq!((st, j["status"].as_str()), (200, Some("succeeded")), "{j}");
    };
    // B was active (a plan waited for), then A queues three long comparisons.
    plan(c.clone(), s.url("/v1/plans?wait=60")).await;
    let long = json!({"trials": 20});
    for _ in 0..3 {
        let (st, p) = send(&c, M::POST, &s.url("/v1/comparisons"), A, Some(&long)).await;
        assert_eq!(st, 202, "{p}");
    }
    let until = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while comparisons(&c, &s, A, "running").await == 0 {
        assert!(std::time::Instant::now() < until, "A's first never started");
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
    // The second worker is kept for B (active within the 5 s window): A runs one at a time.
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    assert_eq!(comparisons(&c, &s, A, "running").await, 1);
    assert_eq!(comparisons(&c, &s, A, "queued").await, 2);
    // B's next plan starts at once on it, while A's first still runs.
    plan(c.clone(), s.url("/v1/plans?wait=60")).await;
    assert_eq!(comparisons(&c, &s, A, "succeeded").await, 0);
    s.shutdown().await.unwrap();
}
