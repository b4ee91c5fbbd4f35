//! Overload, disconnects, shutdown under load and resource bounds against the real
//! server on 127.0.0.1:0 with a small pool (2 workers, queue 4).
//!
//! These tests assert behaviour, not speed: latencies are measured and printed (run with
//! `--nocapture`), and only checked against a very generous sanity bound. Every loop is bounded in
//! count and time.

mod common;
use common::*;
use quayplan::service::ServiceConfig;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

/// The tests share 2 cores with everything else: run them one at a time.
static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// About 0.15 s of work on one worker in release (plan + quadrotor simulation of the default crane).
fn busy_plan() -> Value {
    json!({"method": "uqp", "simulate": true})
}

const FINAL: [&str; 4] = ["succeeded", "failed", "cancelled", "expired"];

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[k.min(sorted.len() - 1)]
}

/// Probes `/healthz` every 20 ms until `stop`; answers (status, seconds) per probe.
fn spawn_health_probe(
    c: reqwest::Client,
    url: String,
    stop: Arc<AtomicBool>,
) -> tokio::task::JoinHandle<Vec<(u16, f64)>> {
    tokio::spawn(async move {
        let mut out = Vec::new();
        // Bounded: at most 3,000 probes (60 s).
        for _ in 0..3000 {
            if stop.load(Ordering::Relaxed) {
                break;
            }
            let t = Instant::now();
            let status = match c.get(&url).send().await {
                Ok(r) => r.status().as_u16(),
                Err(_) => 0,
            };
            out.push((status, t.elapsed().as_secs_f64()));
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        out
    })
}

/// Waits (bounded) until nothing is queued or running and /readyz answers 200.
async fn wait_idle_and_ready(c: &reqwest::Client, s: &Server) {
    for _ in 0..600 {
        let h: Value = get_json(c, &s.url("/healthz")).await;
        let ready = c.get(s.url("/readyz")).send().await.unwrap().status();
        if h["queued"] == 0 && h["running"] == 0 && ready == 200 {
            return;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!("the server did not drain back to idle and ready within 30 s");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn overload_answers_only_200_202_429_and_every_accepted_job_ends() {
    let _g = SERIAL.lock().await;
    let s = Server::start(small(2, 4)).await;
    let c = client();
    let stop = Arc::new(AtomicBool::new(false));
    let probe = spawn_health_probe(c.clone(), s.url("/healthz"), stop.clone());

    // 16 clients, 40 jobs in all: ten times what the queue holds. A quarter use ?wait.
    const CLIENTS: usize = 16;
    const JOBS: usize = 40;
    let started = Instant::now();
    let mut tasks = Vec::new();
    for k in 0..CLIENTS {
        let (c, base) = (c.clone(), s.base.clone());
        tasks.push(tokio::spawn(async move {
            let mut answers = Vec::new();
            for j in (k..JOBS).step_by(CLIENTS) {
                let url = if j % 4 == 0 {
                    format!("{base}/v1/plans?wait=10")
                } else {
                    format!("{base}/v1/plans")
                };
                let r = post_json(&c, &url, &busy_plan()).await;
                let status = r.status().as_u16();
                let retry = r.headers().get("retry-after").cloned();
                let ctype = r
                    .headers()
                    .get("content-type")
                    .map(|v| v.to_str().unwrap().to_string())
                    .unwrap_or_default();
                let body: Value = r.json().await.unwrap_or(Value::Null);
                answers.push((status, retry.is_some(), ctype, body));
            }
            answers
        }));
    }
    let mut by_status: BTreeMap<u16, usize> = BTreeMap::new();
    let mut accepted = Vec::new();
    for t in tasks {
        let answers = tokio::time::timeout(Duration::from_secs(120), t)
            .await
            .expect("clients finished in time")
            .unwrap();
        for (status, retry, ctype, body) in answers {
            *by_status.entry(status).or_default() += 1;
            assert!(
                matches!(status, 200 | 202 | 429),
                "POST under overload answered {status}: {body}"
            );
            if status == 429 {
                assert!(retry, "429 without Retry-After");
                assert_eq!(ctype, "application/problem+json");
            } else {
                accepted.push(body);
            }
        }
    }
    let posting = started.elapsed();
    assert_eq!(by_status.values().sum::<usize>(), JOBS);
    assert!(
        by_status.get(&429).copied().unwrap_or(0) > 0,
        "ten times the queue should overflow it at least once: {by_status:?}"
    );
    assert!(!accepted.is_empty(), "nothing was accepted: {by_status:?}");

    // Every accepted job ends as documented.
    let mut ends: BTreeMap<String, usize> = BTreeMap::new();
    for body in &accepted {
        let job = if body["status"] == "queued" {
            poll_final(&c, &s.url(body["links"]["self"].as_str().unwrap())).await
        } else {
            body.clone()
        };
        let st = job["status"].as_str().unwrap_or("").to_string();
        assert!(FINAL.contains(&st.as_str()), "job ended as {st:?}: {job}");
        if st == "failed" {
            assert!(
                job["error"]["type"].is_string(),
                "failed without a problem: {job}"
            );
        }
        *ends.entry(st).or_default() += 1;
    }
    assert_eq!(
        ends.get("succeeded").copied().unwrap_or(0),
        accepted.len(),
        "uqp on the default crane plans: {ends:?}"
    );
    wait_idle_and_ready(&c, &s).await;
    stop.store(true, Ordering::Relaxed);
    let probes = probe.await.unwrap();
    let mut lat: Vec<f64> = probes.iter().map(|p| p.1).collect();
    lat.sort_by(f64::total_cmp);
    assert!(probes.iter().all(|p| p.0 == 200), "a /healthz probe failed");
    let (p50, p99) = (percentile(&lat, 0.5), percentile(&lat, 0.99));
    eprintln!(
        "overload: {JOBS} POSTs from {CLIENTS} clients in {:.2} s: {by_status:?}; jobs ended {ends:?}; \
         /healthz {} probes p50 {:.2} ms p99 {:.2} ms max {:.2} ms",
        posting.as_secs_f64(),
        lat.len(),
        p50 * 1e3,
        p99 * 1e3,
        lat.last().copied().unwrap_or(0.0) * 1e3
    );
    // A sanity bound only: liveness must not queue behind the CPU-bound jobs.
    assert!(p99 < 5.0, "/healthz p99 {p99} s while the workers are busy");
    // The memory bound the README states (the deployment's limit), on this whole process's peak:
    // server, clients and whatever test of this binary ran before.
    if let Some(kb) = peak_rss_kb() {
        eprintln!(
            "overload: peak RSS of the test process {:.1} MB",
            kb as f64 / 1e3
        );
        assert!(
            kb < MAX_RSS_KB,
            "peak RSS {kb} kB over the stated {MAX_RSS_KB} kB"
        );
    }
    s.shutdown().await.unwrap();
}

/// The peak RSS the README states for the service under overload at the default limits: 512 MiB.
const MAX_RSS_KB: u64 = 512 * 1024;

/// This process's peak resident set (VmHWM), in kB; `None` where /proc has no such line.
fn peak_rss_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Sends a POST ?wait=60 over a raw socket and closes it after `after`, mid-wait.
async fn post_and_hang_up(addr: &str, body: &str, after: Duration) {
    let mut sock = tokio::net::TcpStream::connect(addr).await.unwrap();
    let req = format!(
        "POST /v1/plans?wait=60 HTTP/1.1\r\nhost: {addr}\r\ncontent-type: application/json\r\n\
         content-length: {}\r\n\r\n{body}",
        body.len()
    );
    sock.write_all(req.as_bytes()).await.unwrap();
    tokio::time::sleep(after).await;
    drop(sock);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn clients_that_hang_up_mid_wait_do_not_leak_slots() {
    let _g = SERIAL.lock().await;
    let s = Server::start(small(2, 4)).await;
    let c = client();
    let addr = s.base.trim_start_matches("http://").to_string();
    let body = busy_plan().to_string();
    // Twelve waiting clients (more than workers + queue) all hang up after 100 ms.
    let mut hangups = Vec::new();
    for _ in 0..12 {
        let (addr, body) = (addr.clone(), body.clone());
        hangups.push(tokio::spawn(async move {
            post_and_hang_up(&addr, &body, Duration::from_millis(100)).await
        }));
    }
    for h in hangups {
        h.await.unwrap();
    }
    // And one reqwest client that gives up (timeout) mid-wait.
    let impatient = reqwest::Client::builder()
        .timeout(Duration::from_millis(50))
        .build()
        .unwrap();
    let _ = impatient
        .post(s.url("/v1/plans?wait=60"))
        .json(&busy_plan())
        .send()
        .await;
    // The jobs run to their end, the queue drains, readiness returns, and the slots are reusable:
    // the full queue takes new work again.
    wait_idle_and_ready(&c, &s).await;
    let mut statuses = Vec::new();
    for _ in 0..(2 + 4) {
        statuses.push(
            post_json(&c, &s.url("/v1/plans"), &busy_plan())
                .await
                .status()
                .as_u16(),
        );
    }
    assert!(
        statuses.iter().filter(|&&x| x == 202).count() >= 4,
        "the queue's slots were not given back: {statuses:?}"
    );
    wait_idle_and_ready(&c, &s).await;
    s.shutdown().await.unwrap();
}

/// A raw socket reading `GET path` once (the server's answer line), to see if it still serves.
async fn status_line(addr: &str, path: &str) -> Option<String> {
    let mut sock =
        tokio::time::timeout(Duration::from_secs(5), tokio::net::TcpStream::connect(addr))
            .await
            .ok()?
            .ok()?;
    let req = format!("GET {path} HTTP/1.1\r\nhost: {addr}\r\nconnection: close\r\n\r\n");
    sock.write_all(req.as_bytes()).await.ok()?;
    let mut buf = vec![0u8; 64];
    let n = tokio::time::timeout(Duration::from_secs(5), sock.read(&mut buf))
        .await
        .ok()?
        .ok()?;
    String::from_utf8_lossy(&buf[..n])
        .lines()
        .next()
        .map(str::to_string)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn shutdown_under_load_ends_every_job_cleanly_and_a_restart_serves() {
    let _g = SERIAL.lock().await;
    let cfg = ServiceConfig {
        shutdown_grace: Duration::from_millis(300),
        ..small(2, 4)
    };
    let mut s = Server::start(cfg.clone()).await;
    let c = client();
    // Fill the pool and the queue with comparisons (seconds each), plus plans that overflow.
    let mut ids = Vec::new();
    for k in 0..10 {
        let (path, body) = if k % 2 == 0 {
            ("/v1/comparisons", json!({"trials": 4}))
        } else {
            ("/v1/plans", busy_plan())
        };
        let r = post_json(&c, &s.url(path), &body).await;
        let st = r.status().as_u16();
        assert!(matches!(st, 202 | 429), "POST {path} answered {st}");
        if st == 202 {
            let v: Value = r.json().await.unwrap();
            ids.push(v["id"].as_str().unwrap().to_string());
        }
    }
    assert!(ids.len() >= 2);
    // Clients keep posting while the server stops: each answer is 2xx, 429 or 503, or the
    // connection is refused once the listener closes. Never another 5xx.
    let stop = Arc::new(AtomicBool::new(false));
    let poster = {
        let (c, url, stop) = (c.clone(), s.url("/v1/plans"), stop.clone());
        tokio::spawn(async move {
            let mut seen = Vec::new();
            for _ in 0..500 {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                match c.post(&url).json(&busy_plan()).send().await {
                    Ok(r) => seen.push(r.status().as_u16()),
                    Err(_) => seen.push(0),
                }
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
            seen
        })
    };
    tokio::time::sleep(Duration::from_millis(200)).await;
    let t = Instant::now();
    s.trigger_shutdown();
    let res = tokio::time::timeout(Duration::from_secs(60), &mut s.handle)
        .await
        .expect("the server stopped within 60 s")
        .unwrap();
    assert!(res.is_ok(), "serve_on returned {res:?}");
    eprintln!(
        "shutdown under load took {:.2} s",
        t.elapsed().as_secs_f64()
    );
    stop.store(true, Ordering::Relaxed);
    let seen = poster.await.unwrap();
    assert!(
        seen.iter().all(|&x| matches!(x, 0 | 200 | 202 | 429 | 503)),
        "answers during shutdown: {seen:?}"
    );
    // Every job that was accepted is final: finished, or cancelled by the drain.
    for id in &ids {
        let snap = s.state.jobs.get(id).expect("the job is still known");
        assert!(
            FINAL.contains(&snap.status.as_str()),
            "job {id} left as {:?}",
            snap.status
        );
    }
    assert_eq!(s.state.jobs.queued() + s.state.jobs.running(), 0);
    let addr = s.base.trim_start_matches("http://").to_string();
    assert!(
        status_line(&addr, "/healthz").await.is_none(),
        "the old listener still answers after shutdown"
    );

    // A restart on a new listener serves again.
    let s2 = Server::start(cfg).await;
    let r = post_json(&c, &s2.url("/v1/plans?wait=60"), &json!({"method": "uqp"})).await;
    assert_eq!(r.status(), 200);
    let v: Value = r.json().await.unwrap();
    assert_eq!(v["status"], "succeeded", "{v}");
    s2.shutdown().await.unwrap();
}

/// Requests built to be expensive are refused by validation (422 at the POST) or stopped by the
/// job time limit (the job fails with the `time-limit` problem); the server stays up.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn expensive_requests_are_refused_or_time_limited() {
    let _g = SERIAL.lock().await;
    let cfg = ServiceConfig {
        job_timeout: Duration::from_secs(5),
        max_body_bytes: 8 * 1024 * 1024,
        ..small(2, 4)
    };
    let s = Server::start(cfg).await;
    let c = client();
    let crane: Value = get_json(&c, &s.url("/v1/scenes/default")).await;

    // 1. A huge volume: refused at the POST, naming /scene/volume.
    let mut huge = crane.clone();
    huge["volume"] = json!({"min": [-1e5, -1e5, 0.0], "max": [1e5, 1e5, 1e4]});
    let r = post_json(
        &c,
        &s.url("/v1/plans"),
        &json!({"scene": huge, "method": "uqp"}),
    )
    .await;
    assert_eq!(r.status(), 422);
    let p: Value = r.json().await.unwrap();
    assert!(p.to_string().contains("/scene/volume"), "{p}");

    // 2. The finest grid the API allows on the crane's volume (162 x 52 x 85 m at 0.1 m is 7e8
    //    cells, over the 2.5e8 limit): refused at the POST, naming the parameter and the finest
    //    resolution that would do, before any job is queued.
    let r = post_json(
        &c,
        &s.url("/v1/plans?wait=30"),
        &json!({"method": "uqp", "params": {"grid_resolution_m": 0.1}}),
    )
    .await;
    assert_eq!(r.status(), 422);
    let v: Value = r.json().await.unwrap();
    assert_eq!(
        v["errors"][0]["pointer"], "/params/grid_resolution_m",
        "{v}"
    );
    assert!(
        v.to_string().contains("grid_resolution_m >= 0.15"),
        "the advice names the finest resolution: {v}"
    );
    // The advised resolution is accepted (queued; on this server's 5 s job limit its route may
    // run out of time), and a coarser one plans.
    let r = post_json(
        &c,
        &s.url("/v1/plans"),
        &json!({"method": "uqp", "params": {"grid_resolution_m": 0.15}}),
    )
    .await;
    assert_eq!(r.status(), 202);
    let r = post_json(
        &c,
        &s.url("/v1/plans?wait=30"),
        &json!({"method": "uqp", "params": {"grid_resolution_m": 0.45}}),
    )
    .await;
    assert_eq!(r.status(), 200);
    let v: Value = r.json().await.unwrap();
    assert_eq!(v["status"], "succeeded", "{v}");

    // 3. More obstacles than the limit (2,000): refused at the POST.
    let boxes = |n: usize| -> Vec<Value> {
        (0..n)
            .map(|k| {
                json!({"type": "box", "center": [41.0 + (k % 40) as f64 * 0.1, 70.0, 80.0 + (k / 40) as f64 * 0.01],
                       "half_extents": [0.01, 0.01, 0.001]})
            })
            .collect()
    };
    let mut many = crane.clone();
    many["obstacles"] = Value::Array(boxes(2001));
    let r = post_json(
        &c,
        &s.url("/v1/plans"),
        &json!({"scene": many, "method": "uqp"}),
    )
    .await;
    assert_eq!(r.status(), 422);
    let p: Value = r.json().await.unwrap();
    assert!(p.to_string().contains("/scene/obstacles"), "{p}");

    // 4. A mesh over the triangle limit (200,000): refused at the POST.
    let n = 200_001usize;
    let tris: Vec<[u32; 3]> = (0..n).map(|_| [0, 1, 2]).collect();
    let mut meshy = crane.clone();
    meshy["obstacles"] = json!([{"type": "mesh",
        "vertices": [[45.0, 70.0, 84.0], [45.5, 70.0, 84.0], [45.0, 70.5, 84.0]],
        "triangles": tris}]);
    let r = post_json(
        &c,
        &s.url("/v1/plans"),
        &json!({"scene": meshy, "method": "uqp"}),
    )
    .await;
    assert_eq!(r.status(), 422);

    // 5. A body over the limit: 413.
    let big = format!(
        r#"{{"scene":"default","pad":"{}"}}"#,
        "x".repeat(9 * 1024 * 1024)
    );
    let r = post_body(&c, &s.url("/v1/plans"), big).await;
    assert_eq!(r.status(), 413);

    // 6. Work past the job time limit: a 20-trial comparison of every method (seconds of CPU on
    //    this crane) on a server with a 200 ms limit fails with the time-limit problem.
    let strict = Server::start(ServiceConfig {
        job_timeout: Duration::from_millis(200),
        ..small(1, 2)
    })
    .await;
    let r = post_json(
        &c,
        &strict.url("/v1/comparisons?wait=30"),
        &json!({"trials": 20}),
    )
    .await;
    assert_eq!(r.status(), 200);
    let v: Value = r.json().await.unwrap();
    assert_eq!(v["status"], "failed", "{v}");
    assert_eq!(
        v["error"]["type"], "https://quayplan.dev/problems/time-limit",
        "{v}"
    );
    assert_eq!(v["error"]["status"], 422);
    wait_idle_and_ready(&c, &strict).await;
    strict.shutdown().await.unwrap();

    // The server is still healthy afterwards.
    wait_idle_and_ready(&c, &s).await;
    s.shutdown().await.unwrap();
}

// ---- the memory budget: admission control, streaming, bounded labels ----

/// A problem+json answer with a Retry-After of at least 1 s.
async fn assert_budget_problem(r: reqwest::Response, status: u16) {
    assert_eq!(r.status().as_u16(), status);
    let retry = r
        .headers()
        .get("retry-after")
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok())
        .expect("a Retry-After header in seconds");
    assert!(retry >= 1);
    let ct = r.headers()["content-type"].to_str().unwrap().to_string();
    assert!(ct.starts_with("application/problem+json"), "{ct}");
    let p: Value = r.json().await.unwrap();
    assert_eq!(p["status"], status);
    assert_eq!(p["type"], "https://quayplan.dev/problems/memory-budget");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_slow_upload_that_holds_the_budget_gets_others_503_until_it_goes() {
    let _g = SERIAL.lock().await;
    let s = Server::start(ServiceConfig {
        budget_bytes: Some(4 << 20),
        ..small(1, 4)
    })
    .await;
    let c = client();
    // A client announces 3.5 MiB, sends a little and stalls: the announced bytes are borrowed.
    let addr = s.base.trim_start_matches("http://").to_string();
    let mut slow = tokio::net::TcpStream::connect(&addr).await.unwrap();
    let head = format!(
        "POST /v1/plans HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{{\"method\":",
        7 << 19
    );
    slow.write_all(head.as_bytes()).await.unwrap();
    let mut held = false;
    for _ in 0..200 {
        if s.state.budget.used() >= 7 << 19 {
            held = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert!(held, "the slow upload did not borrow its announced bytes");
    // Another client's body does not fit in what is left: 503, Retry-After, problem+json.
    let big = json!({"method": "uqp", "waypoints": vec![[10.0, 10.0, 20.0]; 40_000]});
    let r = post_json(&c, &s.url("/v1/plans"), &big).await;
    assert_budget_problem(r, 503).await;
    // Probes and small requests still answer.
    assert_eq!(c.get(s.url("/healthz")).send().await.unwrap().status(), 200);
    // The slow client goes away: its bytes come back and the same request is accepted.
    drop(slow);
    let mut freed = false;
    for _ in 0..200 {
        if s.state.budget.used() == 0 {
            freed = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert!(freed, "budget still lent out: {}", s.state.budget.used());
    let r = post_json(&c, &s.url("/v1/plans"), &json!({"method": "uqp"})).await;
    assert_eq!(r.status(), 202);
    let v: Value = r.json().await.unwrap();
    let done = poll_final(&c, &s.url(v["links"]["self"].as_str().unwrap())).await;
    assert_eq!(done["status"], "succeeded");
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn queued_job_inputs_that_fill_the_budget_get_429_and_give_it_back() {
    let _g = SERIAL.lock().await;
    // Room for two job inputs (2 MiB each), a queue with room for eight jobs.
    let s = Server::start(ServiceConfig {
        budget_bytes: Some(5 << 20),
        ..small(1, 8)
    })
    .await;
    let c = client();
    let mut accepted = Vec::new();
    let mut refused = 0;
    for _ in 0..6 {
        let r = post_json(&c, &s.url("/v1/plans"), &busy_plan()).await;
        match r.status().as_u16() {
            202 => {
                let v: Value = r.json().await.unwrap();
                accepted.push(v["links"]["self"].as_str().unwrap().to_string());
            }
            429 => {
                refused += 1;
                assert_budget_problem(r, 429).await;
            }
            other => panic!("POST answered {other}"),
        }
    }
    assert!(
        refused >= 1 && accepted.len() >= 2,
        "{refused} refused, {} accepted",
        accepted.len()
    );
    for url in &accepted {
        assert_eq!(poll_final(&c, &s.url(url)).await["status"], "succeeded");
    }
    // Every finished job gave its input's bytes back.
    for _ in 0..100 {
        if s.state.budget.used() == 0 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert_eq!(s.state.budget.used(), 0);
    assert!(s.state.budget.peak() <= 5 << 20);
    let r = post_json(&c, &s.url("/v1/plans"), &busy_plan()).await;
    assert_eq!(r.status(), 202);
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn samples_csv_streams_and_concurrent_downloads_are_bounded() {
    let _g = SERIAL.lock().await;
    // Room for one job input or one download at a time.
    let s = Server::start(ServiceConfig {
        budget_bytes: Some(3 << 20),
        ..small(1, 4)
    })
    .await;
    let c = client();
    let r = post_json(
        &c,
        &s.url("/v1/plans"),
        &json!({"method": "uqp", "params": {"sample_dt_s": 0.001}}),
    )
    .await;
    assert_eq!(r.status(), 202);
    let v: Value = r.json().await.unwrap();
    let job = s.url(v["links"]["self"].as_str().unwrap());
    let done = poll_final(&c, &job).await;
    assert_eq!(done["status"], "succeeded");
    let duration = done["result"]["metrics"]["duration_s"]
        .as_f64()
        .or_else(|| done["result"]["trajectory"]["duration_s"].as_f64());
    let csv_url = format!("{job}/samples.csv");
    // One reader that does not read: the body is streamed, so it is still in flight.
    let stalled = c.get(&csv_url).send().await.unwrap();
    assert_eq!(stalled.status(), 200);
    assert!(
        stalled.headers().get("content-length").is_none(),
        "a streamed body has no length up front"
    );
    // A second concurrent download does not fit in the budget.
    assert_budget_problem(c.get(&csv_url).send().await.unwrap(), 503).await;
    // The first reader reads it all: header, then the rows in time order.
    let text = stalled.text().await.unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some(quayplan::export::SAMPLES_CSV_HEADER),
        "header first"
    );
    let rows: Vec<&str> = lines.collect();
    assert!(rows.len() > 10_000, "{} rows", rows.len());
    assert!(rows.iter().all(|r| r.split(',').count() == 9));
    let t: Vec<f64> = rows
        .iter()
        .map(|r| r.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(t.windows(2).all(|w| w[1] > w[0]));
    // A long plan is sampled more coarsely than asked, never with more rows than the cap.
    assert!(rows.len() <= quayplan::export::MAX_CSV_ROWS);
    assert!(t[1] - t[0] >= 0.001 - 1e-9);
    if let Some(d) = duration {
        assert!(
            (t.last().unwrap() - d).abs() < 1e-3,
            "{} vs {d}",
            t.last().unwrap()
        );
    }
    // Its permit is back: a new download succeeds, and the budget ends empty.
    let mut ok = false;
    for _ in 0..100 {
        let r = c.get(&csv_url).send().await.unwrap();
        if r.status() == 200 {
            assert_eq!(r.text().await.unwrap(), text, "the same bytes each time");
            ok = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(ok);
    for _ in 0..100 {
        if s.state.budget.used() == 0 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert_eq!(s.state.budget.used(), 0);
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn hostile_methods_never_become_metric_labels() {
    let _g = SERIAL.lock().await;
    let s = Server::start(small(1, 4)).await;
    let c = client();
    let addr = s.base.trim_start_matches("http://").to_string();
    let token = "Q".repeat(20_000);
    for i in 0..20 {
        let mut t = tokio::net::TcpStream::connect(&addr).await.unwrap();
        let path = if i % 2 == 0 { "/healthz" } else { "/no/such/x" };
        let req = format!("{token}{i} {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
        t.write_all(req.as_bytes()).await.unwrap();
        let mut buf = Vec::new();
        let _ = tokio::time::timeout(Duration::from_secs(5), t.read_to_end(&mut buf)).await;
        let head = String::from_utf8_lossy(&buf);
        assert!(
            head.starts_with("HTTP/1.1 4"),
            "{}",
            &head[..head.len().min(80)]
        );
    }
    let text = get_text(&c, &s.url("/metrics")).await;
    assert!(!text.contains("QQQQ"), "a method token became a label");
    assert!(!text.contains("/no/such"), "a raw path became a label");
    assert!(text.contains("route=\"/healthz\",method=\"other\""));
    assert!(text.contains("route=\"other\",method=\"other\""));
    assert!(text.contains("quayplan_memory_budget_bytes"));
    s.shutdown().await.unwrap();
}
