//! The Redis job store with a real `redis-server` and real `quayplan serve` processes.
//!
//! Each test starts its own redis-server (AOF on, `appendfsync always`) on a free port and its own
//! replicas of the release binary. Without `redis-server` the tests skip with a loud message, unless
//! `CI` is set: then its absence fails them (`.ci/tools.sh` installs it). The figures of
//! BENCHMARKS.md come from `cargo bench --bench store` (benches/store.rs), on the same test bed.

mod common;
#[path = "common/redis_bed.rs"]
mod redis_bed;

use redis_bed::*;
use serde_json::{Value, json};
use std::time::{Duration, Instant};

/// A job of about a second of CPU (more on a loaded machine): a comparison over several trials.
fn slow_job() -> Value {
    json!({"trials": 6})
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn three_replicas_answer_for_each_others_jobs() {
    let Some((_bed, dir, redis, c)) = setup("three").await else {
        return;
    };
    let r = start_ready(&c, &redis.url(), &dir, 0..3, opts()).await;
    let plan = json!({"method": "uqp"});

    // POST to A; events through C; GET through B and C.
    let (s, acc) = post(&c, &r[0].url("/v1/plans"), &plan).await;
    assert_eq!(s, 202, "{acc}");
    let id = acc["id"].as_str().unwrap().to_string();
    let sse = c
        .get(r[2].url(&format!("/v1/plans/{id}/events")))
        .send()
        .await
        .unwrap();
    assert_eq!(sse.status(), 200);
    let text = tokio::time::timeout(Duration::from_secs(60), sse.text())
        .await
        .expect("the event stream ends after done")
        .unwrap();
    assert!(text.contains("event: done"), "{text}");
    assert!(text.contains("succeeded"), "{text}");
    let via_b: Value = c
        .get(r[1].url(&format!("/v1/plans/{id}")))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(via_b["status"], "succeeded", "{via_b}");
    let via_c: Value = c
        .get(r[2].url(&format!("/v1/plans/{id}")))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(via_b, via_c, "two replicas, one result");
    let plot = c
        .get(r[1].url(&format!("/v1/plans/{id}/plots/scene.svg")))
        .send()
        .await
        .unwrap();
    assert_eq!(
        plot.status(),
        200,
        "the stored scene draws on another replica"
    );
    // The stored result parses for the routes that need its fields: the same CSV from two
    // replicas.
    let csv = |k: usize| {
        let c = c.clone();
        let url = r[k].url(&format!("/v1/plans/{id}/samples.csv"));
        async move {
            let res = c.get(url).send().await.unwrap();
            assert_eq!(res.status(), 200);
            res.text().await.unwrap()
        }
    };
    let (csv_b, csv_c) = (csv(1).await, csv(2).await);
    assert!(csv_b.lines().count() > 10, "{csv_b}");
    assert_eq!(csv_b, csv_c);

    // ?wait through B: 200 with the finished job, the same trajectory as the memory store's.
    let (s, waited) = post(&c, &r[1].url("/v1/plans?wait=60"), &plan).await;
    assert_eq!(s, 200, "{waited}");
    assert_eq!(waited["status"], "succeeded");
    assert_eq!(
        waited["result"]["trajectory"],
        via_b["result"]["trajectory"]
    );
    let mem = common::Server::start(common::small(1, 4)).await;
    let (s, local) = post(&c, &mem.url("/v1/plans?wait=60"), &plan).await;
    assert_eq!(s, 200);
    assert_eq!(
        local["result"]["trajectory"], via_b["result"]["trajectory"],
        "same request, same trajectory on either store"
    );
    mem.shutdown().await.unwrap();

    // Idempotency-Key: one job for one key, across replicas.
    let keyed = |url: String, key: &'static str| {
        let c = c.clone();
        let plan = plan.clone();
        async move {
            let res = c
                .post(url)
                .header("Idempotency-Key", key)
                .json(&plan)
                .send()
                .await
                .unwrap();
            assert_eq!(res.status(), 202);
            res.json::<Value>().await.unwrap()["id"]
                .as_str()
                .unwrap()
                .to_string()
        }
    };
    let k1 = keyed(r[0].url("/v1/plans"), "fleet-42").await;
    let k2 = keyed(r[2].url("/v1/plans"), "fleet-42").await;
    let k3 = keyed(r[1].url("/v1/plans"), "fleet-43").await;
    assert_eq!(k1, k2);
    assert_ne!(k1, k3);

    // DELETE through C of a job POSTed to A, seen as cancelled through B.
    let (s, acc) = post(&c, &r[0].url("/v1/comparisons"), &slow_job()).await;
    assert_eq!(s, 202);
    let cid = acc["id"].as_str().unwrap().to_string();
    assert_eq!(
        delete_status(&c, &r[2].url(&format!("/v1/comparisons/{cid}"))).await,
        202
    );
    let end = poll_any(
        &c,
        &[r[1].url(&format!("/v1/comparisons/{cid}"))],
        Duration::from_secs(60),
    )
    .await;
    assert_eq!(end["status"], "cancelled", "{end}");
    assert_eq!(
        delete_status(&c, &r[1].url(&format!("/v1/comparisons/{cid}"))).await,
        409
    );

    // Unknown ids are 404 everywhere; the store reports itself in /metrics.
    let res = c
        .get(r[1].url("/v1/plans/0123456789abcdef0123456789abcdef"))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 404);
    let m = metrics_text(&c, &r[0]).await;
    assert!(
        m.contains("quayplan_store_info{backend=\"redis\"} 1"),
        "{m}"
    );
    assert!(m.contains("quayplan_store_stream_length"));
    drop(r);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn kill_9_of_the_running_replica_finishes_the_job_elsewhere_once() {
    let Some((_bed, dir, redis, c)) = setup("kill9").await else {
        return;
    };
    let o = Opts { queue: 8, ..opts() };
    let mut r = start_ready(&c, &redis.url(), &dir, 0..2, o).await;
    let (s, acc) = post(&c, &r[0].url("/v1/comparisons"), &slow_job()).await;
    assert_eq!(s, 202);
    let id = acc["id"].as_str().unwrap().to_string();
    // Which replica runs it? The one whose /healthz counts a running job.
    let until = Instant::now() + Duration::from_secs(30);
    let runner = loop {
        let mut found = None;
        for (k, x) in r.iter().enumerate() {
            let h: Value = c
                .get(x.url("/healthz"))
                .send()
                .await
                .unwrap()
                .json()
                .await
                .unwrap();
            if h["running"].as_u64() == Some(1) {
                found = Some(k);
            }
        }
        if let Some(k) = found {
            break k;
        }
        assert!(Instant::now() < until, "the job never started");
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    r[runner].kill9();
    let killed = Instant::now();
    let other = &r[1 - runner];
    let lease = Duration::from_secs_f64(o.job_timeout_s + o.lease_margin_s);
    let end = poll_any(
        &c,
        &[other.url(&format!("/v1/comparisons/{id}"))],
        lease + Duration::from_secs(60),
    )
    .await;
    assert_eq!(end["status"], "succeeded", "{end}");
    eprintln!("kill -9 to finished elsewhere: {:?}", killed.elapsed());
    // One result: the stored record is the one every read returns, and nothing is left pending.
    let again: Value = c
        .get(other.url(&format!("/v1/comparisons/{id}")))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(end, again);
    let mut rc = redis.conn();
    let n_pending = pending_entries(&mut rc);
    assert_eq!(n_pending, 0, "the entry was acknowledged");
    let attempts = job_attempts(&mut rc, &id);
    assert_eq!(attempts, 2, "run twice: once killed, once to the end");
    let m = metrics_text(&c, other).await;
    assert!(m.contains("quayplan_store_claims_total 1"), "{m}");
    drop(r);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn redis_restarted_with_aof_while_jobs_wait_loses_none() {
    let Some((_bed, dir, mut redis, c)) = setup("aof").await else {
        return;
    };
    let r = start_ready(&c, &redis.url(), &dir, 0..2, opts()).await;
    let mut urls = Vec::new();
    for k in 0..12 {
        let (s, acc) = post(&c, &r[k % 2].url("/v1/plans"), &json!({"method": "uqp"})).await;
        assert_eq!(s, 202, "{acc}");
        urls.push(acc["id"].as_str().unwrap().to_string());
    }
    redis.kill();
    tokio::time::sleep(Duration::from_millis(500)).await;
    redis.restart();
    for id in &urls {
        let end = poll_any(
            &c,
            &[
                r[0].url(&format!("/v1/plans/{id}")),
                r[1].url(&format!("/v1/plans/{id}")),
            ],
            Duration::from_secs(90),
        )
        .await;
        assert_eq!(end["status"], "succeeded", "{id}: {end}");
    }
    drop(r);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn redis_stopped_means_503_and_not_ready_then_recovery() {
    let Some((_bed, dir, mut redis, c)) = setup("down").await else {
        return;
    };
    let r = Replica::start(&redis.url(), &dir, 0, opts());
    wait_ready(&c, &r).await;
    let plan = json!({"method": "uqp"});
    redis.kill();
    // One second after Redis went away:
    tokio::time::sleep(Duration::from_secs(1)).await;
    let res = c.post(r.url("/v1/plans")).json(&plan).send().await.unwrap();
    assert_eq!(res.status(), 503);
    assert!(res.headers().get("retry-after").is_some());
    assert_eq!(
        res.headers()["content-type"].to_str().unwrap(),
        "application/problem+json"
    );
    let p: Value = res.json().await.unwrap();
    assert!(p["type"].as_str().unwrap().ends_with("store-unavailable"));
    assert_eq!(c.get(r.url("/readyz")).send().await.unwrap().status(), 503);
    assert_eq!(c.get(r.url("/healthz")).send().await.unwrap().status(), 200);
    let res = c
        .get(r.url("/v1/plans/0123456789abcdef0123456789abcdef"))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 503, "reads cannot answer either");
    // Redis back: the replica reconnects on its own.
    redis.restart();
    wait_ready(&c, &r).await;
    let (s, acc) = post(&c, &r.url("/v1/plans?wait=60"), &plan).await;
    assert_eq!(s, 200, "{acc}");
    assert_eq!(acc["status"], "succeeded");
    let m = metrics_text(&c, &r).await;
    assert!(!m.contains("quayplan_store_reconnects_total 0"), "{m}");
    drop(r);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_that_lost_its_worker_three_times_fails_as_worker_lost() {
    let Some((_bed, dir, redis, c)) = setup("lost").await else {
        return;
    };
    // The state three killed runs leave behind: the job hash with attempts = 3 and its entry
    // back in the stream (here written before any replica exists).
    let mut rc = redis.conn();
    let id = "0123456789abcdef0123456789abcde0";
    let _: () = redis::cmd("HSET")
        .arg(format!("quayplan:job:{id}"))
        .arg("kind")
        .arg("plan")
        .arg("request")
        .arg(r#"{"method": "uqp"}"#)
        .arg("status")
        .arg("running")
        .arg("attempts")
        .arg(3)
        .query(&mut rc)
        .unwrap();
    let _: String = redis::cmd("XADD")
        .arg("quayplan:queue")
        .arg("*")
        .arg("id")
        .arg(id)
        .query(&mut rc)
        .unwrap();
    let r = Replica::start(&redis.url(), &dir, 0, opts());
    wait_ready(&c, &r).await;
    let end = poll_any(
        &c,
        &[r.url(&format!("/v1/plans/{id}"))],
        Duration::from_secs(30),
    )
    .await;
    assert_eq!(end["status"], "failed", "{end}");
    assert!(
        end["error"]["type"]
            .as_str()
            .unwrap()
            .ends_with("worker-lost"),
        "{end}"
    );
    let m = metrics_text(&c, &r).await;
    assert!(m.contains("quayplan_store_worker_lost_total 1"), "{m}");
    drop(r);
}

/// Entries delivered to a worker and not yet acknowledged.
fn pending_entries(rc: &mut redis::Connection) -> i64 {
    redis::cmd("XPENDING")
        .arg("quayplan:queue")
        .arg("workers")
        .query::<(i64, redis::Value, redis::Value, redis::Value)>(rc)
        .unwrap()
        .0
}

/// A job's counted attempts.
fn job_attempts(rc: &mut redis::Connection, id: &str) -> i64 {
    redis::cmd("HGET")
        .arg(format!("quayplan:job:{id}"))
        .arg("attempts")
        .query(rc)
        .unwrap()
}

/// A DELETE's status.
async fn delete_status(c: &reqwest::Client, url: &str) -> u16 {
    c.delete(url).send().await.unwrap().status().as_u16()
}

/// A GET's JSON body.
async fn get_json(c: &reqwest::Client, url: &str) -> Value {
    c.get(url).send().await.unwrap().json().await.unwrap()
}

/// A counter of a replica's `/metrics` (0 when absent).
async fn counter(c: &reqwest::Client, r: &Replica, name: &str) -> u64 {
    let m = metrics_text(c, r).await;
    m.lines()
        .find_map(|l| l.strip_prefix(name)?.strip_prefix(' ')?.parse().ok())
        .unwrap_or(0)
}

/// Waits until a counter of replica `r` reaches `n` (a job runs before its submit is answered, so
/// `/healthz` may count it running before the counter moves).
async fn until_counter(c: &reqwest::Client, r: &Replica, name: &str, n: u64) {
    let until = Instant::now() + Duration::from_secs(30);
    loop {
        let v = counter(c, r, name).await;
        if v == n {
            return;
        }
        assert!(Instant::now() < until, "{name} is {v}, not {n}");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

/// Waits until replica `here` runs a waited job at once (its direct counter at `n`), then finds
/// the job's id by its idempotency `key` through replica `other`.
async fn run_here_id(
    c: &reqwest::Client,
    (here, other): (&Replica, &Replica),
    key: &str,
    n: u64,
) -> String {
    until_running(c, here, 1, key).await;
    // Its submit answered as run here (the key is known from then on).
    until_counter(c, here, "quayplan_store_direct_total", n).await;
    let (s, same) = post_keyed(c, &other.url("/v1/comparisons"), key, &slow_job()).await;
    assert_eq!(s, 202, "{same}");
    same["id"].as_str().unwrap().to_string()
}

/// POSTs with an `Idempotency-Key`: the status and the body.
async fn post_keyed(c: &reqwest::Client, url: &str, key: &str, body: &Value) -> (u16, Value) {
    let res = c
        .post(url)
        .header("Idempotency-Key", key)
        .json(body)
        .send()
        .await
        .unwrap();
    let s = res.status().as_u16();
    (s, res.json().await.unwrap_or(Value::Null))
}

/// Waits until replica `r`'s `/healthz` counts `n` running jobs (`what`: which job, for the message).
async fn until_running(c: &reqwest::Client, r: &Replica, n: u64, what: &str) {
    let until = Instant::now() + Duration::from_secs(30);
    loop {
        let h = get_json(c, &r.url("/healthz")).await;
        if h["running"].as_u64() == Some(n) {
            return;
        }
        assert!(Instant::now() < until, "{what}: {h}");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_waited_job_starts_at_once_on_an_idle_replica_and_stays_one_job() {
    let Some((_bed, dir, redis, c)) = setup("direct").await else {
        return;
    };
    let o = opts();
    let mut r = start_ready(&c, &redis.url(), &dir, 0..2, o).await;
    let direct = "quayplan_store_direct_total";
    let plan = json!({"method": "uqp"});

    // A ?wait plan on an idle replica runs there at once, and is the same plan as one that went
    // through the queue to the other replica.
    let (s, waited) = post(&c, &r[0].url("/v1/plans?wait=60"), &plan).await;
    assert_eq!(s, 200, "{waited}");
    assert_eq!(waited["status"], "succeeded");
    assert_eq!(counter(&c, &r[0], direct).await, 1);
    let (s, acc) = post(&c, &r[1].url("/v1/plans"), &plan).await;
    assert_eq!(s, 202, "{acc}");
    let queued = poll_any(
        &c,
        &[r[1].url(&format!("/v1/plans/{}", acc["id"].as_str().unwrap()))],
        Duration::from_secs(60),
    )
    .await;
    assert_eq!(
        waited["result"]["trajectory"], queued["result"]["trajectory"],
        "run at once or through the queue, the same trajectory"
    );
    assert_eq!(
        counter(&c, &r[1], direct).await,
        0,
        "no client waited there"
    );
    // Read back from the other replica (the record was not published inline).
    let id = waited["id"].as_str().unwrap();
    let res = c
        .get(r[1].url(&format!("/v1/plans/{id}")))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 200);
    let back: Value = res.json().await.unwrap();
    assert_eq!(back["result"]["trajectory"], waited["result"]["trajectory"]);

    // A waited job running at once is found by its key from the other replica, seen running
    // there, and cancelled from there.
    // (None: the replica died under the request.)
    let slow = |key: &'static str| {
        let (c, url) = (c.clone(), r[0].url("/v1/comparisons?wait=60"));
        tokio::spawn(async move {
            let res = c
                .post(url)
                .header("Idempotency-Key", key)
                .json(&slow_job())
                .send()
                .await
                .ok()?;
            let s = res.status().as_u16();
            Some((s, res.json::<Value>().await.unwrap_or(Value::Null)))
        })
    };
    let first = slow("direct-cancelled");
    let cid = run_here_id(&c, (&r[0], &r[1]), "direct-cancelled", 2).await;
    let seen = get_json(&c, &r[1].url(&format!("/v1/comparisons/{cid}"))).await;
    assert_eq!(seen["status"], "running", "{seen}");
    assert_eq!(
        delete_status(&c, &r[1].url(&format!("/v1/comparisons/{cid}"))).await,
        202
    );
    let (s, ended) = first.await.unwrap().unwrap();
    assert_eq!(s, 200, "{ended}");
    assert_eq!(ended["id"], cid.as_str());
    assert_eq!(ended["status"], "cancelled", "{ended}");

    // While the slot is busy, another waited job goes through the queue (and still succeeds).
    let busy = slow("direct-busy");
    until_running(&c, &r[0], 1, "the job that keeps the slot").await;
    let (s, second) = post(&c, &r[0].url("/v1/plans?wait=60"), &plan).await;
    assert_eq!(s, 200, "{second}");
    assert_eq!(second["status"], "succeeded");
    let (s, ended) = busy.await.unwrap().unwrap();
    assert_eq!(
        (s, ended["status"].as_str()),
        (200, Some("succeeded")),
        "{ended}"
    );
    assert_eq!(
        counter(&c, &r[0], direct).await,
        3,
        "the job that found the slot busy was not run at once"
    );

    // A replica killed while it runs a waited job: the job's entry is claimed after the lease
    // and runs to the end on the other replica, once.
    let doomed = slow("direct-doomed");
    let did = run_here_id(&c, (&r[0], &r[1]), "direct-doomed", 4).await;
    r[0].kill9();
    let _ = doomed.await;
    let lease = Duration::from_secs_f64(o.job_timeout_s + o.lease_margin_s);
    let end = poll_any(
        &c,
        &[r[1].url(&format!("/v1/comparisons/{did}"))],
        lease + Duration::from_secs(60),
    )
    .await;
    assert_eq!(end["status"], "succeeded", "{end}");
    let mut rc = redis.conn();
    let attempts = job_attempts(&mut rc, &did);
    assert_eq!(attempts, 2, "run twice: once killed, once to the end");
    assert_eq!(counter(&c, &r[1], "quayplan_store_claims_total").await, 1);
    let n_pending = pending_entries(&mut rc);
    assert_eq!(n_pending, 0, "every entry was acknowledged");
    drop(r);
}

/// The consumer names of the workers' group.
fn consumers(redis: &RedisServer) -> Vec<String> {
    let v: redis::Value = redis::cmd("XINFO")
        .arg("CONSUMERS")
        .arg("quayplan:queue")
        .arg("workers")
        .query(&mut redis.conn())
        .unwrap_or(redis::Value::Nil);
    // Each consumer: a flat [field, value, ...] list (RESP2) or a map (RESP3).
    let name = |c: &redis::Value| -> Option<String> {
        let pairs: Vec<(redis::Value, redis::Value)> = match c {
            redis::Value::Array(f) => f
                .chunks(2)
                .filter_map(|p| Some((p.first()?.clone(), p.get(1)?.clone())))
                .collect(),
            redis::Value::Map(m) => m.clone(),
            _ => return None,
        };
        pairs.into_iter().find_map(|(k, v)| {
            (redis::from_redis_value_ref::<String>(&k).ok()? == "name")
                .then(|| redis::from_redis_value_ref::<String>(&v).ok())
                .flatten()
        })
    };
    let mut names: Vec<String> = match &v {
        redis::Value::Array(list) => list.iter().filter_map(name).collect(),
        _ => Vec::new(),
    };
    names.sort();
    names
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_consumers_of_dead_replicas_are_deleted_once_nothing_is_pending() {
    let Some((_bed, dir, redis, c)) = setup("consumers").await else {
        return;
    };
    // A lease of 4 s: a consumer idle longer than that with nothing pending is a dead one.
    let o = Opts {
        job_timeout_s: 3.0,
        queue: 8,
        ..opts()
    };
    let mut rc = redis.conn();
    // Two consumers of replicas that died: one idle with nothing pending, one that took an entry
    // (of a job that no longer exists) and never acknowledged it. Made before the live replica
    // starts, so that its worker cannot take the entry first.
    let _: () = redis::cmd("XGROUP")
        .arg("CREATE")
        .arg("quayplan:queue")
        .arg("workers")
        .arg("0")
        .arg("MKSTREAM")
        .query(&mut rc)
        .unwrap();
    let _: () = redis::cmd("XGROUP")
        .arg("CREATECONSUMER")
        .arg("quayplan:queue")
        .arg("workers")
        .arg("ghost-idle")
        .query(&mut rc)
        .unwrap();
    let _: String = redis::cmd("XADD")
        .arg("quayplan:queue")
        .arg("*")
        .arg("id")
        .arg("0123456789abcdef0123456789abcdee")
        .query(&mut rc)
        .unwrap();
    let _: redis::Value = redis::cmd("XREADGROUP")
        .arg("GROUP")
        .arg("workers")
        .arg("ghost-pending")
        .arg("COUNT")
        .arg(1)
        .arg("STREAMS")
        .arg("quayplan:queue")
        .arg(">")
        .query(&mut rc)
        .unwrap();
    let ghosts = ["ghost-idle".to_string(), "ghost-pending".to_string()];
    assert!(ghosts.iter().all(|g| consumers(&redis).contains(g)));
    let r = start_ready(&c, &redis.url(), &dir, 0..1, o).await;
    // Both go: the idle one after the lease, the other once its entry was claimed (after the
    // lease) and dealt with. Had it been deleted with its pending entry, the entry would stay in
    // the stream for ever (nobody would be delivered it again).
    let until = Instant::now() + Duration::from_secs(40);
    loop {
        let now = consumers(&redis);
        let len: usize = redis::cmd("XLEN")
            .arg("quayplan:queue")
            .query(&mut rc)
            .unwrap();
        if !now.iter().any(|n| ghosts.contains(n)) && len == 0 {
            break;
        }
        assert!(
            Instant::now() < until,
            "consumers {now:?}, stream length {len}"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    let m = metrics_text(&c, &r[0]).await;
    assert!(
        m.contains("quayplan_store_consumers_deleted_total 2"),
        "{m}"
    );
    assert!(m.contains("quayplan_store_claims_total 1"), "{m}");
    // The live replica still works (a worker whose consumer was swept is made again by its
    // next read).
    let (s, v) = post(
        &c,
        &r[0].url("/v1/plans?wait=60"),
        &json!({"method": "uqp"}),
    )
    .await;
    assert_eq!(s, 200, "{v}");
    assert_eq!(v["status"], "succeeded");
    drop(r);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_sse_stream_and_readyz_ride_out_a_redis_blip() {
    let Some((_bed, dir, mut redis, c)) = setup("blip").await else {
        return;
    };
    let r = start_ready(&c, &redis.url(), &dir, 0..2, opts()).await;
    // A comparison of a few seconds, watched from the other replica.
    let (s, acc) = post(&c, &r[0].url("/v1/comparisons"), &json!({"trials": 10})).await;
    assert_eq!(s, 202, "{acc}");
    let id = acc["id"].as_str().unwrap().to_string();
    let mut sse = c
        .get(r[1].url(&format!("/v1/comparisons/{id}/events")))
        .send()
        .await
        .unwrap();
    assert_eq!(sse.status(), 200);
    let first = sse.chunk().await.unwrap().unwrap_or_default();
    let mut text = String::from_utf8_lossy(&first).into_owned();
    assert!(text.contains("event: "), "{text}");
    // The blip: Redis away for a second and back (its AOF keeps the job).
    redis.kill();
    tokio::time::sleep(Duration::from_secs(1)).await;
    assert_eq!(
        c.get(r[1].url("/readyz")).send().await.unwrap().status(),
        503
    );
    assert_eq!(
        c.get(r[1].url("/healthz")).send().await.unwrap().status(),
        200
    );
    redis.restart();
    wait_ready(&c, &r[1]).await;
    wait_ready(&c, &r[0]).await;
    // The stream went on and ends with the job's result, not with an error.
    let rest = tokio::time::timeout(Duration::from_secs(120), async {
        let mut more = String::new();
        while let Ok(Some(b)) = sse.chunk().await {
            more.push_str(&String::from_utf8_lossy(&b));
        }
        more
    })
    .await
    .expect("the stream ends");
    text.push_str(&rest);
    assert!(!text.contains("event: error"), "{text}");
    let done = text
        .split("event: done")
        .nth(1)
        .unwrap_or_else(|| panic!("no done event: {text}"));
    let data = done
        .lines()
        .find_map(|l| l.strip_prefix("data: "))
        .expect("done data");
    let v: Value = serde_json::from_str(data).unwrap();
    assert_eq!(v["status"], "succeeded", "{v}");
    // An unknown job's stream is refused up front; one that goes away mid-stream would end with
    // an `error` event (the memory and Redis stores share that code path).
    let res = c
        .get(r[1].url("/v1/comparisons/0123456789abcdef0123456789abcdef/events"))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 404);
    drop(r);
}

/// A small xorshift: the chaos schedule is random but reproducible.
struct Rng(u64);
impl Rng {
    fn below(&mut self, n: usize) -> usize {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 % n as u64) as usize
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn chaos_replicas_killed_and_restarted_lose_no_job() {
    let Some((_bed, dir, redis, c)) = setup("chaos").await else {
        return;
    };
    let o = Opts {
        job_timeout_s: 3.0,
        queue: 32,
        ..opts()
    };
    let mut r = start_ready(&c, &redis.url(), &dir, 0..3, o).await;
    let ports: Vec<u16> = r.iter().map(|x| x.port).collect();
    let jobs = 160usize;
    // Clients: post to a random replica; a dead one (connection refused) is tried next door.
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<(u16, Option<String>)>();
    let mut posters = Vec::new();
    for w in 0..4usize {
        let (c, tx, ports) = (c.clone(), tx.clone(), ports.clone());
        posters.push(tokio::spawn(async move {
            let mut rng = Rng(0x9E37_79B9_7F4A_7C15 ^ (w as u64 + 1));
            for n in 0..jobs / 4 {
                // A patient client: 429/503 and dead replicas are retried, elsewhere, with one
                // Idempotency-Key per job (a replica killed after queueing the job but before
                // answering must not make the retry a second job).
                let key = format!("chaos-{w}-{n}");
                let mut k = rng.below(ports.len());
                for _ in 0..100 {
                    let url = format!("http://127.0.0.1:{}/v1/plans", ports[k]);
                    k = (k + 1) % ports.len();
                    let req = c.post(url).header("Idempotency-Key", &key);
                    match req.json(&json!({"method": "uqp"})).send().await {
                        Ok(res) => {
                            let s = res.status().as_u16();
                            let v: Value = res.json().await.unwrap_or(Value::Null);
                            let id = v["id"].as_str().map(str::to_string);
                            let ok = s == 202 || s == 200;
                            let _ = tx.send((s, if ok { id } else { None }));
                            if ok {
                                break;
                            }
                            tokio::time::sleep(Duration::from_millis(150)).await;
                        }
                        Err(_) => tokio::time::sleep(Duration::from_millis(20)).await,
                    }
                }
            }
        }));
    }
    drop(tx);
    // Chaos: kill -9 a random replica, restart it a moment later, until the clients are done.
    let mut rng = Rng(42);
    let mut kills = 0;
    let started = Instant::now();
    while posters.iter().any(|p| !p.is_finished()) || started.elapsed() < Duration::from_secs(8) {
        let k = rng.below(r.len());
        r[k].kill9();
        kills += 1;
        tokio::time::sleep(Duration::from_millis(300 + rng.below(400) as u64)).await;
        r[k].spawn();
        tokio::time::sleep(Duration::from_millis(400 + rng.below(600) as u64)).await;
    }
    for p in posters {
        p.await.unwrap();
    }
    for x in &r {
        assert!(x.alive());
        wait_ready(&c, x).await;
    }
    let mut accepted = Vec::new();
    let mut answers = std::collections::BTreeMap::new();
    while let Some((s, id)) = rx.recv().await {
        *answers.entry(s).or_insert(0) += 1;
        assert!(
            [200, 202, 429, 503].contains(&s),
            "only 200/202/429/503, got {s}"
        );
        if let Some(id) = id {
            accepted.push(id);
        }
    }
    eprintln!("chaos: {kills} kills, answers {answers:?}");
    assert!(kills >= 4);
    assert!(
        accepted.len() >= jobs * 9 / 10,
        "patient clients get in: {answers:?}"
    );
    let mut finished = 0;
    for id in &accepted {
        let urls: Vec<String> = r
            .iter()
            .map(|x| x.url(&format!("/v1/plans/{id}")))
            .collect();
        let end = poll_any(&c, &urls, Duration::from_secs(120)).await;
        let status = end["status"].as_str().unwrap();
        assert!(
            status == "succeeded"
                || (status == "failed"
                    && end["error"]["type"]
                        .as_str()
                        .unwrap()
                        .ends_with("worker-lost")),
            "{id}: {end}"
        );
        // The same record from every replica.
        for u in &urls {
            let v: Value = c.get(u).send().await.unwrap().json().await.unwrap();
            assert_eq!(v, end, "{id} has one result");
        }
        finished += 1;
    }
    assert_eq!(finished, accepted.len());
    let mut rc = redis.conn();
    let stored: usize = redis::cmd("ZCARD")
        .arg("quayplan:results")
        .query(&mut rc)
        .unwrap();
    assert_eq!(stored, accepted.len(), "one stored record per accepted job");
    drop(r);
}
