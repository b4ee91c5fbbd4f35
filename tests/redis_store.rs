//! The Redis job store with a real `redis-server` and real `quayplan serve` processes.
//!
//! Each test starts its own redis-server (AOF on, `appendfsync always`) on a free port and its own
//! replicas of the release binary. Without `redis-server` the tests skip with a loud message, unless
//! `CI` is set: then its absence fails them (`.ci/tools.sh` installs it).

mod common;

use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The tests share 2 cores with everything else: one at a time.
static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

const FINAL: [&str; 4] = ["succeeded", "failed", "cancelled", "expired"];

fn redis_available() -> bool {
    let ok = Command::new("redis-server")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        let ci = std::env::var("CI").unwrap_or_default();
        if !ci.is_empty() && ci != "0" && ci != "false" {
            panic!(
                "redis-server is not installed and CI={ci}: .ci/tools.sh must install it (apt-get install redis-server)"
            );
        }
        eprintln!(
            "\n############################################################\n\
             ## SKIPPED: redis-server is not installed, so the Redis   ##\n\
             ## job store tests did NOT run. apt-get install redis-server\n\
             ############################################################\n"
        );
    }
    ok
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quayplan-redis-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

struct RedisServer {
    port: u16,
    dir: PathBuf,
    child: Option<Child>,
}

impl RedisServer {
    fn start(dir: &Path) -> RedisServer {
        let mut r = RedisServer {
            port: free_port(),
            dir: dir.to_path_buf(),
            child: None,
        };
        r.restart();
        r
    }

    fn url(&self) -> String {
        format!("redis://127.0.0.1:{}/", self.port)
    }

    fn restart(&mut self) {
        let log = std::fs::File::create(self.dir.join("redis.log")).unwrap();
        let child = Command::new("redis-server")
            .args(["--port", &self.port.to_string(), "--bind", "127.0.0.1"])
            .args(["--dir", self.dir.to_str().unwrap()])
            .args([
                "--appendonly",
                "yes",
                "--appendfsync",
                "always",
                "--save",
                "",
            ])
            .args(["--protected-mode", "no"])
            .stdout(log)
            .stderr(Stdio::null())
            .spawn()
            .expect("start redis-server");
        self.child = Some(child);
        let client = redis::Client::open(self.url()).unwrap();
        let until = Instant::now() + Duration::from_secs(20);
        loop {
            if let Ok(mut c) = client.get_connection()
                && redis::cmd("PING").query::<String>(&mut c).is_ok()
            {
                return;
            }
            assert!(Instant::now() < until, "redis-server did not come up");
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn kill(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    fn conn(&self) -> redis::Connection {
        redis::Client::open(self.url())
            .unwrap()
            .get_connection()
            .unwrap()
    }
}

impl Drop for RedisServer {
    fn drop(&mut self) {
        self.kill();
    }
}

#[derive(Clone, Copy)]
struct Opts {
    workers: usize,
    /// Log the store's per-step timestamps (`quayplan::store::timing`).
    timing: bool,
    job_timeout_s: f64,
    lease_margin_s: f64,
    queue: usize,
}

struct Replica {
    port: u16,
    redis_url: String,
    log: PathBuf,
    opts: Opts,
    child: Option<Child>,
}

impl Replica {
    fn start(redis_url: &str, dir: &Path, n: usize, opts: Opts) -> Replica {
        let mut r = Replica {
            port: free_port(),
            redis_url: redis_url.to_string(),
            log: dir.join(format!("replica-{n}.log")),
            opts,
            child: None,
        };
        r.spawn();
        r
    }

    fn spawn(&mut self) {
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.log)
            .unwrap();
        // `QUAYPLAN_BENCH_BIN`: another build (the benchmark's before/after runs).
        let bin = std::env::var("QUAYPLAN_BENCH_BIN")
            .unwrap_or_else(|_| env!("CARGO_BIN_EXE_quayplan").to_string());
        let mut cmd = Command::new(bin);
        if !self.redis_url.is_empty() {
            // An empty URL: the same binary on the memory store (the benchmark's comparison).
            cmd.env("QUAYPLAN_REDIS_URL", &self.redis_url);
        }
        let child = cmd
            .args(["serve", "--addr", &format!("127.0.0.1:{}", self.port)])
            .env("QUAYPLAN_WORKERS", self.opts.workers.to_string())
            .env("QUAYPLAN_QUEUE", self.opts.queue.to_string())
            .env(
                "QUAYPLAN_JOB_TIMEOUT_S",
                self.opts.job_timeout_s.to_string(),
            )
            .env(
                "QUAYPLAN_LEASE_MARGIN_S",
                self.opts.lease_margin_s.to_string(),
            )
            .env("QUAYPLAN_SHUTDOWN_GRACE_S", "2")
            .env("NO_COLOR", "1")
            .env(
                "RUST_LOG",
                if self.opts.timing {
                    "info,quayplan::store::timing=debug"
                } else {
                    "info"
                },
            )
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .expect("start quayplan serve");
        self.child = Some(child);
    }

    fn url(&self, path: &str) -> String {
        format!("http://127.0.0.1:{}{path}", self.port)
    }

    fn kill9(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill(); // SIGKILL
            let _ = c.wait();
        }
    }

    fn alive(&self) -> bool {
        self.child.is_some()
    }

    fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }
}

impl Drop for Replica {
    fn drop(&mut self) {
        self.kill9();
    }
}

/// What every test holds to its end: the one-at-a-time lock and its scratch directory (removed
/// when dropped, after the test's Redis and replicas, which are declared after it).
struct Bed {
    _lock: tokio::sync::MutexGuard<'static, ()>,
    dir: PathBuf,
}

impl Drop for Bed {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// What every test starts with: the lock, a scratch directory `name`, its own redis-server (AOF
/// `always`) and a client. `None` (the test skips, loudly) without redis-server.
async fn setup(name: &str) -> Option<(Bed, PathBuf, RedisServer, reqwest::Client)> {
    let lock = SERIAL.lock().await;
    if !redis_available() {
        return None;
    }
    let dir = scratch(name);
    let redis = RedisServer::start(&dir);
    let bed = Bed {
        _lock: lock,
        dir: dir.clone(),
    };
    Some((bed, dir, redis, common::client()))
}

/// Starts replicas `ids` on one Redis and waits until each is ready.
async fn start_ready(
    c: &reqwest::Client,
    redis_url: &str,
    dir: &Path,
    ids: std::ops::Range<usize>,
    o: Opts,
) -> Vec<Replica> {
    let r: Vec<Replica> = ids.map(|i| Replica::start(redis_url, dir, i, o)).collect();
    for x in &r {
        wait_ready(c, x).await;
    }
    r
}

async fn wait_ready(c: &reqwest::Client, r: &Replica) {
    let until = Instant::now() + Duration::from_secs(30);
    loop {
        if let Ok(res) = c.get(r.url("/readyz")).send().await
            && res.status() == 200
        {
            return;
        }
        assert!(
            Instant::now() < until,
            "replica on {} not ready; log: {}",
            r.port,
            std::fs::read_to_string(&r.log).unwrap_or_default()
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

fn opts() -> Opts {
    Opts {
        workers: 1,
        timing: false,
        job_timeout_s: 20.0,
        lease_margin_s: 1.0,
        queue: 64,
    }
}

/// A job of about a second of CPU (more on a loaded machine): a comparison over several trials.
fn slow_job() -> Value {
    json!({"trials": 6})
}

/// Polls a job at `urls` in turn (any replica) until it is final; 503s and dead replicas retried.
async fn poll_any(c: &reqwest::Client, urls: &[String], within: Duration) -> Value {
    let until = Instant::now() + within;
    let mut k = 0;
    loop {
        let url = &urls[k % urls.len()];
        k += 1;
        if let Ok(res) = c.get(url).send().await
            && res.status() == 200
            && let Ok(v) = res.json::<Value>().await
            && FINAL.contains(&v["status"].as_str().unwrap_or(""))
        {
            return v;
        }
        assert!(
            Instant::now() < until,
            "job at {url} did not finish in {within:?}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

async fn post(c: &reqwest::Client, url: &str, body: &Value) -> (u16, Value) {
    let res = c.post(url).json(body).send().await.unwrap();
    let s = res.status().as_u16();
    (s, res.json().await.unwrap_or(Value::Null))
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

/// A replica's `/metrics` text.
async fn metrics_text(c: &reqwest::Client, r: &Replica) -> String {
    c.get(r.url("/metrics"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap()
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

fn p50(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Sequential `POST ?wait` plans: per-request milliseconds (and the job ids, in `ids`).
async fn wait_latencies_ids(
    c: &reqwest::Client,
    url: &str,
    n: usize,
    ids: &mut Vec<String>,
) -> Vec<f64> {
    let mut out = Vec::new();
    for _ in 0..n {
        let t = Instant::now();
        let (s, v) = post(c, url, &json!({"method": "uqp"})).await;
        assert_eq!(s, 200, "{v}");
        out.push(t.elapsed().as_secs_f64() * 1e3);
        ids.push(v["id"].as_str().unwrap_or_default().to_string());
    }
    out
}

async fn wait_latencies(c: &reqwest::Client, url: &str, n: usize) -> Vec<f64> {
    wait_latencies_ids(c, url, n, &mut Vec::new()).await
}

/// The steps the Redis store logs for each job (`quayplan::store::timing`), in order.
const STEPS: [&str; 10] = [
    "accepted",
    "queued",
    "taken",
    "started",
    "prepared",
    "computed",
    "serialized",
    "evaled",
    "woken",
    "stored",
];

/// Per-step medians (ms from the previous step) over the jobs `ids`, from a replica's log.
fn step_medians(log: &Path, ids: &[String]) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let mut at: std::collections::HashMap<(String, String), f64> = Default::default();
    for raw in text
        .lines()
        .filter(|l| l.contains("quayplan::store::timing"))
    {
        // Without colour escapes, should the log have them.
        let mut line = String::new();
        let mut esc = false;
        for ch in raw.chars() {
            match (esc, ch) {
                (false, '\u{1b}') => esc = true,
                (true, 'm') => esc = false,
                (true, _) => {}
                (false, c) => line.push(c),
            }
        }
        let field = |name: &str| {
            line.split_whitespace()
                .find_map(|w| w.strip_prefix(name))
                .map(|v| v.trim_matches('"').to_string())
        };
        if let (Some(job), Some(step), Some(t)) = (field("job="), field("step="), field("t_us="))
            && let Ok(t) = t.parse::<f64>()
        {
            at.entry((job, step)).or_insert(t / 1e3);
        }
    }
    let mut out = Vec::new();
    // A job run at once on the replica that accepted it (`?wait`, a slot free) has no `taken`:
    // it starts from `accepted`, and its `queued` (the submit script's answer) comes while it
    // plans.
    let pairs = STEPS
        .windows(2)
        .map(|w| (w[0], w[1]))
        .chain([("accepted", "started")]);
    for (a, b) in pairs {
        let mut d: Vec<f64> = ids
            .iter()
            .filter_map(|id| {
                let ta = at.get(&(id.clone(), a.to_string()))?;
                let tb = at.get(&(id.clone(), b.to_string()))?;
                Some(tb - ta)
            })
            .collect();
        if d.is_empty() {
            out.push(format!("{a}->{b}: n/a"));
        } else {
            out.push(format!("{a}->{b} {:.2}", p50(&mut d)));
        }
    }
    out.join(", ")
}

/// `jobs` plans with simulation (about 0.15 s of CPU each) posted at once, spread over `urls`,
/// each polled to the end: jobs per second.
async fn throughput(c: &reqwest::Client, urls: &[String], jobs: usize) -> f64 {
    let t = Instant::now();
    let mut tasks = Vec::new();
    for k in 0..jobs {
        let (c, url, all) = (c.clone(), urls[k % urls.len()].clone(), urls.to_vec());
        tasks.push(tokio::spawn(async move {
            let body = json!({"method": "uqp", "simulate": true});
            let (s, v) = post(&c, &format!("{url}/v1/plans"), &body).await;
            assert_eq!(s, 202, "{v}");
            let id = v["id"].as_str().unwrap().to_string();
            let polls: Vec<String> = all.iter().map(|u| format!("{u}/v1/plans/{id}")).collect();
            let end = poll_any(&c, &polls, Duration::from_secs(300)).await;
            assert_eq!(end["status"], "succeeded");
        }));
    }
    for t in tasks {
        t.await.unwrap();
    }
    jobs as f64 / t.elapsed().as_secs_f64()
}

/// Jobs each replica has finished (its `quayplan_jobs_finished_total`, all kinds and statuses).
async fn finished_counts(c: &reqwest::Client, r: &[Replica]) -> Vec<u64> {
    let mut out = Vec::new();
    for x in r {
        let m = metrics_text(c, x).await;
        out.push(
            m.lines()
                .filter(|l| l.starts_with("quayplan_jobs_finished_total{"))
                .filter_map(|l| l.rsplit(' ').next()?.parse::<u64>().ok())
                .sum(),
        );
    }
    out
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .unwrap_or_default()
        .split_whitespace()
        .take(3)
        .collect::<Vec<_>>()
        .join(" ")
}

/// CPU seconds (user + system) of each thread of process `pid`, summed by thread name (as
/// `/proc` keeps it: 15 characters), read from `/proc/PID/task/*/stat`.
/// The whole process (threads that ended included) is the entry "".
fn cpu_by_thread(pid: u32) -> std::collections::BTreeMap<String, f64> {
    // pid (comm) state ...: comm may hold spaces, the fields after ')' do not; utime and stime
    // are fields 14 and 15 of the line, 12 and 13 after the comm (clock ticks of 10 ms).
    fn parse(stat: &str) -> Option<(String, f64)> {
        let (open, close) = (stat.find('(')?, stat.rfind(')')?);
        let f: Vec<&str> = stat.get(close + 2..)?.split_whitespace().collect();
        let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
        Some((
            stat[open + 1..close].to_string(),
            (ticks(11) + ticks(12)) / 100.0,
        ))
    }
    let mut out = std::collections::BTreeMap::new();
    if let Some((_, s)) = std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .as_deref()
        .and_then(parse)
    {
        out.insert(String::new(), s);
    }
    for t in std::fs::read_dir(format!("/proc/{pid}/task"))
        .into_iter()
        .flatten()
        .flatten()
    {
        if let Some((name, s)) = std::fs::read_to_string(t.path().join("stat"))
            .ok()
            .as_deref()
            .and_then(parse)
        {
            *out.entry(name).or_insert(0.0) += s;
        }
    }
    out
}

/// CPU milliseconds per job spent between two `cpu_by_thread` readings, by thread name.
fn cpu_per_job(
    before: &std::collections::BTreeMap<String, f64>,
    after: &std::collections::BTreeMap<String, f64>,
    jobs: usize,
) -> String {
    let per_job = |name: &str| {
        (after.get(name).copied().unwrap_or(0.0) - before.get(name).copied().unwrap_or(0.0)) * 1e3
            / jobs as f64
    };
    let parts: Vec<String> = after
        .keys()
        .filter(|n| !n.is_empty() && per_job(n) > 0.0)
        .map(|n| format!("{n} {:.1}", per_job(n)))
        .collect();
    format!("{:.1} ({})", per_job(""), parts.join(", "))
}

/// [`cpu_per_job`] over several (before, after) samples of one process: the sum of their deltas.
type CpuSample = (
    std::collections::BTreeMap<String, f64>,
    std::collections::BTreeMap<String, f64>,
);
fn cpu_per_job_over(samples: &[CpuSample], jobs: usize) -> String {
    let (mut before, mut after) = (
        std::collections::BTreeMap::new(),
        std::collections::BTreeMap::new(),
    );
    for (b, a) in samples {
        for (k, v) in b {
            *before.entry(k.clone()).or_insert(0.0) += v;
        }
        for (k, v) in a {
            *after.entry(k.clone()).or_insert(0.0) += v;
        }
    }
    cpu_per_job(&before, &after, jobs)
}

fn set_fsync(redis: &RedisServer, mode: &str) {
    let _: () = redis::cmd("CONFIG")
        .arg("SET")
        .arg("appendfsync")
        .arg(mode)
        .query(&mut redis.conn())
        .unwrap();
}

/// The figures of BENCHMARKS.md ("Job store: memory vs Redis"). Not a test: run it with
/// `cargo test --release --test redis_store -- --ignored --nocapture store_benchmark`.
///
/// Both stores run as child processes of the same release binary (only `QUAYPLAN_REDIS_URL`
/// differs). The Redis store is measured with the AOF fsynced on every write (`appendfsync
/// always`, as the deployment runs it) and once a second (`everysec`), in interleaved rounds.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore]
async fn store_benchmark() {
    let n: usize = std::env::var("BENCH_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(60);
    let jobs: usize = std::env::var("BENCH_JOBS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(40);
    let Some((_bed, dir, redis, c)) = setup("bench").await else {
        return;
    };
    let o = Opts {
        job_timeout_s: 60.0,
        lease_margin_s: 10.0,
        queue: 256,
        ..opts()
    };
    println!("load average at start: {}", load_average());
    // Latency at low load: one replica, one worker, one request at a time; interleaved rounds so
    // every configuration sees the same machine load.
    let mem = Replica::start("", &dir, 10, o);
    let red = Replica::start(&redis.url(), &dir, 0, Opts { timing: true, ..o });
    wait_ready(&c, &mem).await;
    wait_ready(&c, &red).await;
    let (mut lm, mut la, mut le) = (Vec::new(), Vec::new(), Vec::new());
    let (mut ia, mut ie) = (Vec::new(), Vec::new());
    let _ = wait_latencies(&c, &mem.url("/v1/plans?wait=60"), 3).await;
    let _ = wait_latencies(&c, &red.url("/v1/plans?wait=60"), 3).await;
    for _ in 0..n / 10 {
        lm.extend(wait_latencies(&c, &mem.url("/v1/plans?wait=60"), 10).await);
        set_fsync(&redis, "always");
        la.extend(wait_latencies_ids(&c, &red.url("/v1/plans?wait=60"), 10, &mut ia).await);
        set_fsync(&redis, "everysec");
        le.extend(wait_latencies_ids(&c, &red.url("/v1/plans?wait=60"), 10, &mut ie).await);
    }
    set_fsync(&redis, "always");
    let (pm, pa, pe) = (p50(&mut lm), p50(&mut la), p50(&mut le));
    println!(
        "latency ?wait plan, p50 over {} each: memory {pm:.2} ms, redis (fsync always) {pa:.2} ms, added {:.2} ms; redis (fsync everysec) {pe:.2} ms, added {:.2} ms",
        lm.len(),
        pa - pm,
        pe - pm
    );
    println!(
        "redis steps, p50 ms (fsync always): {}",
        step_medians(&red.log, &ia)
    );
    println!(
        "redis steps, p50 ms (fsync everysec): {}",
        step_medians(&red.log, &ie)
    );
    println!("load average after the latency runs: {}", load_average());
    drop(mem);
    drop(red);
    // Throughput: 2 replicas x 1 worker on Redis against 1 replica x 2 workers in memory, in
    // `BENCH_ROUNDS` rounds (default 3) that alternate which store goes first, so a drift of the
    // machine's speed during the run falls on both; the figure is the median of the rounds'
    // ratios. CPU per job of each process (and of this one, the client that posts and polls) over
    // all rounds.
    let rounds: usize = std::env::var("BENCH_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let me = std::process::id();
    let mem2 = Replica::start("", &dir, 11, Opts { workers: 2, ..o });
    wait_ready(&c, &mem2).await;
    let r2 = start_ready(&c, &redis.url(), &dir, 1..3, o).await;
    let bases: Vec<String> = r2.iter().map(|x| x.url("")).collect();
    let (mut t_mem, mut t_red) = (Duration::ZERO, Duration::ZERO);
    let (mut c_mem, mut c_me_mem, mut c_me_red) = (Vec::new(), Vec::new(), Vec::new());
    let mut c_red: Vec<Vec<CpuSample>> = vec![Vec::new(); r2.len()];
    let mut c_redis = Vec::new();
    let mut ran = vec![0u64; r2.len()];
    let mut ratios = Vec::new();
    for round in 0..rounds {
        let mut rates = [0.0f64; 2];
        for k in 0..2 {
            let redis_turn = (k == 0) == (round % 2 == 1);
            if redis_turn {
                let before: Vec<_> = r2.iter().map(|x| cpu_by_thread(x.pid())).collect();
                let (b_redis, b_me) = (cpu_by_thread(redis.pid()), cpu_by_thread(me));
                let ran_before = finished_counts(&c, &r2).await;
                let t = Instant::now();
                rates[1] = throughput(&c, &bases, jobs).await;
                t_red += t.elapsed();
                for (i, n) in finished_counts(&c, &r2).await.iter().enumerate() {
                    ran[i] += n - ran_before[i];
                }
                for (i, x) in r2.iter().enumerate() {
                    c_red[i].push((before[i].clone(), cpu_by_thread(x.pid())));
                }
                c_redis.push((b_redis, cpu_by_thread(redis.pid())));
                c_me_red.push((b_me, cpu_by_thread(me)));
            } else {
                let (b_srv, b_me) = (cpu_by_thread(mem2.pid()), cpu_by_thread(me));
                let t = Instant::now();
                rates[0] = throughput(&c, &[mem2.url("")], jobs).await;
                t_mem += t.elapsed();
                c_mem.push((b_srv, cpu_by_thread(mem2.pid())));
                c_me_mem.push((b_me, cpu_by_thread(me)));
            }
        }
        println!(
            "round {round}: 1 replica x 2 workers (memory) {:.2} jobs/s, 2 replicas x 1 worker (redis) {:.2} jobs/s, ratio {:.3}",
            rates[0],
            rates[1],
            rates[1] / rates[0]
        );
        ratios.push(rates[1] / rates[0]);
    }
    let all = jobs * rounds;
    println!(
        "cpu ms per job, memory 1x2: replica {}; client {}",
        cpu_per_job_over(&c_mem, all),
        cpu_per_job_over(&c_me_mem, all)
    );
    for (k, samples) in c_red.iter().enumerate() {
        println!(
            "cpu ms per job (of all {all}), redis replica {k} (ran {} jobs): {}",
            ran[k],
            cpu_per_job_over(samples, all)
        );
    }
    println!(
        "cpu ms per job, redis-server {}; client {}",
        cpu_per_job_over(&c_redis, all),
        cpu_per_job_over(&c_me_red, all)
    );
    ratios.sort_by(f64::total_cmp);
    println!(
        "throughput over {rounds} rounds of {jobs} plans: memory {:.2} jobs/s, redis {:.2} jobs/s overall; median of the rounds' ratios {:.3} (all: {ratios:.3?})",
        all as f64 / t_mem.as_secs_f64(),
        all as f64 / t_red.as_secs_f64(),
        ratios[ratios.len() / 2]
    );
    println!("load average at the end: {}", load_average());
    drop(r2);
    drop(mem2);
}
