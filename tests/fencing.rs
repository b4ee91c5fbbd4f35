//! The fenced Redis store with real `redis-server` and `quayplan serve` processes: a frozen
//! replica cannot overwrite the outcome of the replica that took its job over, a full Redis
//! fails jobs loudly and refuses new work until it has room, a submit answered 503 during a
//! Redis stall never runs, tenants share one Redis without seeing each other's jobs, and a
//! flooding tenant leaves the last free worker to a tenant active lately (and, with no quota
//! given, may hold only its share of the queue).
//! Skips loudly without redis-server, fails without it under CI (as tests/redis_store.rs).

mod common;
#[path = "common/redis_bed.rs"]
mod redis_bed;

use redis_bed::*;
use serde_json::{Value, json};
use std::time::{Duration, Instant};

const A: &str = "alpha-0123456789abcdef";
const B: &str = "beta-fedcba9876543210";

/// A job of a few seconds of CPU (about 2 s idle, 8 s on a loaded machine): a comparison.
fn long_job() -> Value {
    json!({"trials": 8})
}

async fn get(c: &reqwest::Client, url: &str) -> (u16, Value) {
    let res = c.get(url).send().await.unwrap();
    let st = res.status().as_u16();
    (st, res.json().await.unwrap_or(Value::Null))
}

/// The value of a metric series without labels, 0 if absent.
fn metric(text: &str, name: &str) -> f64 {
    text.lines()
        .find_map(|l| l.strip_prefix(name)?.strip_prefix(' '))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(0.0)
}

/// Waits until the job is running, as seen through `url`.
async fn until_running(c: &reqwest::Client, url: &str) {
    let until = Instant::now() + Duration::from_secs(30);
    loop {
        let (_, v) = get(c, url).await;
        if v["status"] == "running" {
            return;
        }
        assert!(v["status"] == "queued", "{v}");
        assert!(Instant::now() < until, "the job never started: {v}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// Job timeout 40 s, lease margin 2 s: a replica frozen 0.6 s into a job loses it after 42 s
/// (the 6 s and 2 s, with room for the takeover's run on a loaded 2-core machine, where
/// the job takes several times its idle 2 s).
fn fenced_opts() -> Opts {
    Opts {
        job_timeout_s: 40.0,
        lease_margin_s: 2.0,
        ..opts()
    }
}

/// Replica A starts the job and is frozen; B takes it over after the lease; A wakes while
/// (`during`) or after B runs it. Every replica must answer `succeeded`, with 2 attempts, and A
/// must count its refused write.
async fn frozen_replica(name: &str, wake_after_takeover_finished: bool) {
    let Some((_bed, dir, redis, c)) = setup(name).await else {
        return;
    };
    let o = fenced_opts();
    let mut a = start_ready(&c, &redis.url(), &dir, 0..1, o).await.remove(0);
    let (s, acc) = post(&c, &a.url("/v1/comparisons"), &long_job()).await;
    assert_eq!(s, 202, "{acc}");
    let id = acc["id"].as_str().unwrap().to_string();
    let path = format!("/v1/comparisons/{id}");
    until_running(&c, &a.url(&path)).await;
    tokio::time::sleep(Duration::from_millis(600)).await;
    a.signal("STOP");
    let frozen = Instant::now();
    let b = start_ready(&c, &redis.url(), &dir, 1..2, o).await.remove(0);
    let resume_at = frozen + Duration::from_millis(42_000 + 1_300);
    if wake_after_takeover_finished {
        let done = poll_any(&c, &[b.url(&path)], Duration::from_secs(150)).await;
        assert_eq!(done["status"], "succeeded", "{done}");
    } else {
        tokio::time::sleep_until(resume_at.into()).await;
    }
    a.signal("CONT");
    let end_b = poll_any(&c, &[b.url(&path)], Duration::from_secs(120)).await;
    // A's stale write is refused (and counted) once it wakes and its run ends.
    let until = Instant::now() + Duration::from_secs(90);
    loop {
        let m = metrics_text(&c, &a).await;
        if metric(&m, "quayplan_store_stale_writes_total") >= 1.0 {
            break;
        }
        assert!(
            Instant::now() < until,
            "no stale write counted on the frozen replica; log: {}",
            std::fs::read_to_string(&a.log).unwrap_or_default()
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let end_a = poll_any(&c, &[a.url(&path)], Duration::from_secs(60)).await;
    for (who, end) in [("takeover", &end_b), ("frozen", &end_a)] {
        assert_eq!(end["status"], "succeeded", "{who}: {end}");
        assert!(end["attempts"].as_u64().unwrap() >= 2, "{who}: {end}");
    }
    assert_eq!(
        end_a["result"], end_b["result"],
        "one outcome on every replica"
    );
    let log = std::fs::read_to_string(&a.log).unwrap_or_default();
    assert!(
        log.contains("stale attempt"),
        "the refusal is logged: {log}"
    );
    a.kill9();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_frozen_replica_cannot_overwrite_the_takeovers_outcome() {
    frozen_replica("frozen-during", false).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_frozen_replica_that_wakes_after_the_takeover_finished_changes_nothing() {
    frozen_replica("frozen-after", true).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_redis_fails_jobs_as_store_full_and_refuses_new_work_until_it_has_room() {
    let Some((_bed, dir, redis, c)) = setup("full").await else {
        return;
    };
    let o = Opts {
        job_timeout_s: 60.0,
        lease_margin_s: 2.0,
        ..opts()
    };
    let r = start_ready(&c, &redis.url(), &dir, 0..1, o).await;
    // The longest comparison (20 trials): still running once Redis is full.
    let (s, acc) = post(&c, &r[0].url("/v1/comparisons"), &json!({"trials": 20})).await;
    assert_eq!(s, 202, "{acc}");
    let id = acc["id"].as_str().unwrap().to_string();
    let path = format!("/v1/comparisons/{id}");
    until_running(&c, &r[0].url(&path)).await;
    // Fill Redis, then set maxmemory well under what it holds: every write is refused until
    // memory is freed (no dip below the limit lets a result through).
    let mut conn = redis.conn();
    let junk = vec![b'x'; 256 * 1024];
    for i in 0..32 {
        redis::cmd("SET")
            .arg(format!("junk:{i}"))
            .arg(&junk)
            .query::<()>(&mut conn)
            .unwrap();
    }
    let used: String = redis::cmd("INFO").arg("memory").query(&mut conn).unwrap();
    let used: u64 = used
        .lines()
        .find_map(|l| l.strip_prefix("used_memory:"))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    redis::cmd("CONFIG")
        .arg("SET")
        .arg("maxmemory-policy")
        .arg("noeviction")
        .query::<()>(&mut conn)
        .unwrap();
    redis::cmd("CONFIG")
        .arg("SET")
        .arg("maxmemory")
        .arg(used * 2 / 3)
        .query::<()>(&mut conn)
        .unwrap();
    let refused: redis::RedisResult<()> = redis::cmd("SET").arg("probe").arg("1").query(&mut conn);
    assert_eq!(refused.unwrap_err().code(), Some("OOM"));
    let (_, now) = get(&c, &r[0].url(&path)).await;
    assert_eq!(now["status"], "running", "full while the job runs: {now}");
    // The running job ends as soon as its result is refused: failed as store-full, within its
    // time limit plus the lease.
    let end = tokio::time::timeout(
        Duration::from_secs(62),
        poll_any(&c, &[r[0].url(&path)], Duration::from_secs(70)),
    )
    .await
    .unwrap_or_else(|_| {
        panic!(
            "not final within its time limit plus the lease; log: {}",
            std::fs::read_to_string(&r[0].log).unwrap_or_default()
        )
    });
    assert_eq!(end["status"], "failed", "{end}");
    assert!(
        end["error"]["type"]
            .as_str()
            .unwrap()
            .ends_with("/store-full"),
        "{end}"
    );
    // New work: 503 store-full with Retry-After; /readyz fails and says why; the gauge is 1.
    let res = c
        .post(r[0].url("/v1/plans"))
        .json(&json!({}))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 503);
    assert!(res.headers().contains_key("retry-after"));
    let p: Value = res.json().await.unwrap();
    assert!(p["type"].as_str().unwrap().ends_with("/store-full"), "{p}");
    let (st, ready) = get(&c, &r[0].url("/readyz")).await;
    assert_eq!(st, 503, "{ready}");
    assert!(
        ready["detail"].as_str().unwrap().contains("store-full"),
        "{ready}"
    );
    let m = metrics_text(&c, &r[0]).await;
    assert_eq!(metric(&m, "quayplan_store_full"), 1.0, "{m}");
    assert!(metric(&m, "quayplan_store_full_failures_total") >= 1.0);
    // Room again: ready, and a default plan succeeds.
    redis::cmd("FLUSHDB").query::<()>(&mut conn).ok();
    let until = Instant::now() + Duration::from_secs(20);
    while get(&c, &r[0].url("/readyz")).await.0 != 200 {
        assert!(Instant::now() < until, "never ready again");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let (s, acc) = post(&c, &r[0].url("/v1/plans"), &json!({})).await;
    assert_eq!(s, 202, "{acc}");
    let plan = format!("/v1/plans/{}", acc["id"].as_str().unwrap());
    let done = poll_any(&c, &[r[0].url(&plan)], Duration::from_secs(120)).await;
    assert_eq!(done["status"], "succeeded", "{done}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_submit_answered_503_during_a_redis_stall_never_runs() {
    let Some((_bed, dir, redis, c)) = setup("stall").await else {
        return;
    };
    let r = start_ready(&c, &redis.url(), &dir, 0..1, opts()).await;
    redis.signal("STOP");
    // Sent at once, before the replica's pings notice: these reach Redis's socket and wait.
    let posts: Vec<_> = (0..4)
        .map(|seed| {
            let c = c.clone();
            let url = r[0].url("/v1/plans");
            tokio::spawn(async move {
                let res = c
                    .post(url)
                    .json(&json!({"params": {"seed": seed}}))
                    .send()
                    .await
                    .unwrap();
                res.status().as_u16()
            })
        })
        .collect();
    // Redis stays stalled until every answer is in: each 503 comes from the submit's own
    // deadline, never from Redis waking (the guard only keeps a hang from blocking the run).
    for p in posts {
        let status = tokio::time::timeout(Duration::from_secs(60), p)
            .await
            .expect("a POST hung while Redis was stalled")
            .unwrap();
        assert_eq!(status, 503, "nothing is accepted while Redis is stalled");
    }
    tokio::time::sleep(Duration::from_secs(5)).await;
    redis.signal("CONT");
    wait_ready(&c, &r[0]).await;
    tokio::time::sleep(Duration::from_secs(2)).await;
    let mut conn = redis.conn();
    let jobs: Vec<String> = redis::cmd("KEYS")
        .arg("quayplan:job:*")
        .query(&mut conn)
        .unwrap();
    assert!(jobs.is_empty(), "ghost jobs: {jobs:?}");
    let len: u64 = redis::cmd("XLEN")
        .arg("quayplan:queue")
        .query(&mut conn)
        .unwrap();
    assert_eq!(len, 0);
    let (_, list) = get(&c, &r[0].url("/v1/plans")).await;
    assert_eq!(list["items"], json!([]), "{list}");
    // Each submit that reached Redis is counted: run past its deadline, or withdrawn.
    let m = metrics_text(&c, &r[0]).await;
    let late = metric(&m, "quayplan_store_late_submits_total");
    let withdrawn: f64 = ["deleted", "cancelled", "final", "absent", "failed"]
        .iter()
        .map(|o| {
            metric(
                &m,
                &format!("quayplan_store_withdrawals_total{{outcome=\"{o}\"}}"),
            )
        })
        .sum();
    assert!((1.0..=4.0).contains(&(late + withdrawn)), "{m}");
    assert_eq!(
        metric(
            &m,
            "quayplan_store_withdrawals_total{outcome=\"cancelled\"}"
        ),
        0.0,
        "nothing had started"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tenants_share_one_redis_without_seeing_each_others_jobs() {
    let Some((_bed, dir, redis, c)) = setup("tenants").await else {
        return;
    };
    let keys = format!("alpha:{A},beta:{B}");
    let env = [
        ("QUAYPLAN_API_KEYS", keys.as_str()),
        ("QUAYPLAN_TENANT_QUOTA", "3"),
    ];
    let r: Vec<Replica> = (0..2)
        .map(|i| Replica::start_with(&redis.url(), &dir, i, opts(), &env))
        .collect();
    for x in &r {
        wait_ready(&c, x).await;
    }
    let send = |url: String, key: &'static str, idem: Option<&'static str>, body: Value| {
        let c = c.clone();
        async move {
            let mut req = c.post(url).bearer_auth(key).json(&body);
            if let Some(k) = idem {
                req = req.header("Idempotency-Key", k);
            }
            let res = req.send().await.unwrap();
            let st = res.status().as_u16();
            (st, res.json::<Value>().await.unwrap())
        }
    };
    // The same key and body on two replicas at once: one job.
    let body = json!({"params": {"seed": 5}});
    let (x, y) = tokio::join!(
        send(r[0].url("/v1/plans"), A, Some("k-1"), body.clone()),
        send(r[1].url("/v1/plans"), A, Some("k-1"), body.clone()),
    );
    assert_eq!((x.0, y.0), (202, 202), "{} {}", x.1, y.1);
    assert_eq!(x.1["id"], y.1["id"]);
    let id = x.1["id"].as_str().unwrap().to_string();
    // Another body: refused. Another tenant: its own job.
    let (st, p) = send(r[1].url("/v1/plans"), A, Some("k-1"), json!({})).await;
    assert_eq!(st, 422, "{p}");
    assert!(
        p["type"]
            .as_str()
            .unwrap()
            .ends_with("/idempotency-key-reused")
    );
    let (st, other) = send(r[1].url("/v1/plans"), B, Some("k-1"), body.clone()).await;
    assert_eq!(st, 202, "{other}");
    assert_ne!(other["id"], x.1["id"]);
    let path = format!("/v1/plans/{id}");
    let done = poll_keyed(&c, &r[1].url(&path), A).await;
    assert_eq!(done["status"], "succeeded", "{done}");
    for p in [
        path.clone(),
        format!("{path}/events"),
        format!("{path}/plots/scene.svg"),
        format!("{path}/samples.csv"),
    ] {
        for x in &r {
            let res = c.get(x.url(&p)).bearer_auth(B).send().await.unwrap();
            assert_eq!(res.status(), 404, "{p}");
        }
    }
    let res = c
        .delete(r[0].url(&path))
        .bearer_auth(B)
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 404);
    // Listings, from either replica: each tenant its own.
    for x in &r {
        let la = get_keyed(&c, &x.url("/v1/plans"), A).await;
        assert_eq!(la["items"].as_array().unwrap().len(), 1, "{la}");
        assert_eq!(la["items"][0]["id"], id.as_str());
        let lb = get_keyed(&c, &x.url("/v1/plans"), B).await;
        assert_eq!(lb["items"][0]["id"], other["id"], "{lb}");
    }
    // The quota: 3 queued or running per tenant, across replicas.
    let mut codes = Vec::new();
    for i in 0..5 {
        let (st, _) = send(r[i % 2].url("/v1/comparisons"), A, None, long_job()).await;
        codes.push(st);
    }
    assert_eq!(codes.iter().filter(|&&s| s == 202).count(), 3, "{codes:?}");
    assert_eq!(codes.iter().filter(|&&s| s == 429).count(), 2, "{codes:?}");
    // Read before the body is parsed: a body that would be a 422 is refused as the quota.
    let (st, _) = send(
        r[1].url("/v1/comparisons"),
        A,
        None,
        json!({"trials": "many"}),
    )
    .await;
    assert_eq!(st, 429, "the quota is read before the body is parsed");
    let (st, _) = send(
        r[1].url("/v1/comparisons"),
        B,
        None,
        json!({"trials": "many"}),
    )
    .await;
    assert_eq!(st, 422, "a tenant under its quota gets its body checked");
    let (st, _) = send(r[0].url("/v1/plans"), B, None, json!({})).await;
    assert_eq!(st, 202, "another tenant is served");
}

/// GET `url` with `key`, its JSON body.
async fn get_keyed(c: &reqwest::Client, url: &str, key: &str) -> Value {
    let res = c.get(url).bearer_auth(key).send().await.unwrap();
    res.json().await.unwrap()
}

async fn poll_keyed(c: &reqwest::Client, url: &str, key: &str) -> Value {
    let until = Instant::now() + Duration::from_secs(60);
    loop {
        let v = get_keyed(c, url, key).await;
        if !matches!(v["status"].as_str(), Some("queued" | "running")) {
            return v;
        }
        assert!(Instant::now() < until, "{v}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// Tenant `key`'s comparisons with `status`, as replica `r` lists them.
async fn comparisons(c: &reqwest::Client, r: &Replica, key: &str, status: &str) -> usize {
    let url = r.url(&format!("/v1/comparisons?status={status}"));
    let list = get_keyed(c, &url, key).await;
    list["items"].as_array().expect("a listing").len()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_flood_leaves_the_last_worker_to_a_tenant_active_lately() {
    let Some((_bed, dir, redis, c)) = setup("reserve").await else {
        return;
    };
    let keys = format!("alpha:{A},beta:{B}");
    let env = [("QUAYPLAN_API_KEYS", keys.as_str())];
    // No --tenant-quota: two tenants share the queue bound of 6, 3 each.
    let o = Opts {
        workers: 2,
        queue: 6,
        ..opts()
    };
    let r = Replica::start_with(&redis.url(), &dir, 0, o, &env);
    wait_ready(&c, &r).await;
    let plan = || async {
        let res = c
            .post(r.url("/v1/plans?wait=60"))
            .bearer_auth(B)
            .json(&json!({}))
            .send()
            .await
            .unwrap();
        let st = res.status().as_u16();
        let j: Value = res.json().await.unwrap();
        assert_eq!((st, j["status"].as_str()), (200, Some("succeeded")), "{j}");
    };
    let long = || {
        c.post(r.url("/v1/comparisons"))
            .bearer_auth(A)
            .json(&json!({"trials": 20}))
            .send()
    };
    // B was active (a plan waited for), then A queues three long comparisons.
    plan().await;
    for _ in 0..3 {
        assert_eq!(long().await.unwrap().status(), 202);
    }
    let res = long().await.unwrap();
    assert_eq!(res.status(), 429, "the derived quota is 3");
    let p: Value = res.json().await.unwrap();
    assert!(
        p["type"].as_str().unwrap().ends_with("/tenant-quota"),
        "{p}"
    );
    let until = Instant::now() + Duration::from_secs(30);
    while comparisons(&c, &r, A, "running").await == 0 {
        assert!(Instant::now() < until, "A's first never started");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    // The second worker keeps its entry unbound for B (active within the 5 s window).
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(comparisons(&c, &r, A, "running").await, 1);
    assert_eq!(comparisons(&c, &r, A, "queued").await, 2);
    // B's next plan (queued behind A's two: no direct run) is bound by the held worker at
    // once, while A's first still runs.
    plan().await;
    assert_eq!(comparisons(&c, &r, A, "succeeded").await, 0);
}
