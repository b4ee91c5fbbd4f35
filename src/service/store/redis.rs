//! Jobs on Redis 7 (or Valkey): any replica answers for any job, a dead replica's jobs run elsewhere.
//!
//! Keys (all under one prefix, `quayplan` by default):
//! - `{p}:queue`, a Stream with the consumer group `workers`: one entry `id=<job id>` per job.
//!   Workers take entries with `XREADGROUP`; an entry whose lease (job time limit + margin) expired
//!   is taken over with `XAUTOCLAIM`. A job's result is written first, then its entry is `XACK`ed
//!   and `XDEL`eted, so `XLEN - pending` is the number of jobs waiting.
//! - `{p}:job:{id}`, a hash: kind, the request body, status, progress, attempts.
//! - `{p}:result:{id}`, the final record (status, result or problem, scene) as JSON, written once
//!   (`SET NX`) with the result TTL as its expiry. A re-run after a lost worker computes the same
//!   result (the pipeline is deterministic) and cannot overwrite the first one anyway.
//! - `{p}:results` (sorted set by finish time) and `{p}:sizes` / `{p}:bytes`: the byte budget and
//!   the count bound, enforced by a sweep script every replica runs each second.
//! - `{p}:cancel:{id}`, `{p}:tomb:{id}`, `{p}:idem:{key}`.
//! - Channel `{p}:events`: `u:<id>` when a job changed, `c:<id>` to cancel it. Each replica holds
//!   one subscription and wakes its local `?wait` and SSE watchers, or cancels its running job.
//!
//! Redis unreachable: new work is refused with 503 at once (a ping every 200 ms keeps the flag),
//! `/readyz` fails, connections are re-made with backoff, and no call panics.

use super::{BoxFut, JobStore, NewJob, Unavailable};
use crate::cancel::Cancel;
use crate::pipeline::{self, ComparisonResult, PlanError, PlanResult, Stage};
use crate::request::{CompareRequest, PlanRequest};
use crate::scene::Scene;
use crate::service::error::Problem;
use crate::service::jobs::{
    JobConfig, JobKind, JobStatus, Output, Progress, Snapshot, SubmitError, Work, outcome, run_work,
};
use crate::service::metrics::Metrics;
use axum::http::StatusCode;
use redis::aio::{ConnectionManager, ConnectionManagerConfig};
use redis::{Client, Value};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, RwLock};
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, watch};

/// Runs of one job at most; the next claim fails it as "worker lost".
pub const MAX_ATTEMPTS: i64 = 3;
const GROUP: &str = "workers";
/// How long a worker's `XREADGROUP` blocks (it re-checks for claims and shutdown in between).
const BLOCK_MS: u64 = 1000;
const PING_EVERY: Duration = Duration::from_millis(200);
const PING_TIMEOUT: Duration = Duration::from_millis(500);

/// Settings of the Redis store.
#[derive(Clone, Debug)]
pub struct RedisConfig {
    pub url: String,
    /// Key prefix (several deployments can share one Redis).
    pub prefix: String,
    /// Added to the job time limit to make the lease after which another replica takes a job.
    pub lease_margin: Duration,
}

struct Keys {
    p: String,
    queue: String,
    channel: String,
    results: String,
    sizes: String,
    bytes: String,
}

impl Keys {
    fn new(p: &str) -> Keys {
        Keys {
            p: p.to_string(),
            queue: format!("{p}:queue"),
            channel: format!("{p}:events"),
            results: format!("{p}:results"),
            sizes: format!("{p}:sizes"),
            bytes: format!("{p}:bytes"),
        }
    }
    fn job(&self, id: &str) -> String {
        format!("{}:job:{id}", self.p)
    }
    fn result(&self, id: &str) -> String {
        format!("{}:result:{id}", self.p)
    }
    fn cancel(&self, id: &str) -> String {
        format!("{}:cancel:{id}", self.p)
    }
    fn tomb(&self, id: &str) -> String {
        format!("{}:tomb:{id}", self.p)
    }
    fn idem(&self, key: &str) -> String {
        format!("{}:idem:{key}", self.p)
    }
}

/// The final record of a job, as stored.
#[derive(Serialize, Deserialize)]
struct Record {
    kind: JobKind,
    status: JobStatus,
    progress: Progress,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    plan: Option<PlanResult>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    comparison: Option<ComparisonResult>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    mission: Option<crate::mission::MissionResult>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    error: Option<Problem>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    scene: Option<Scene>,
}

#[derive(Serialize)]
struct RecordRef<'a> {
    kind: JobKind,
    status: JobStatus,
    progress: &'a Progress,
    #[serde(skip_serializing_if = "Option::is_none")]
    plan: Option<&'a PlanResult>,
    #[serde(skip_serializing_if = "Option::is_none")]
    comparison: Option<&'a ComparisonResult>,
    #[serde(skip_serializing_if = "Option::is_none")]
    mission: Option<&'a crate::mission::MissionResult>,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<&'a Problem>,
    #[serde(skip_serializing_if = "Option::is_none")]
    scene: Option<&'a Scene>,
}

/// Queue a job atomically: idempotency key, cluster-wide bound, job hash, stream entry.
/// KEYS: queue, job hash, idem key. ARGV: group, bound, id, kind, request, job ttl, use key, key ttl.
/// Answers {1, id} queued, {2, id} an existing job for the key, {0, ""} the queue is full.
const SUBMIT_LUA: &str = r#"
if ARGV[7] == '1' then
  local prev = redis.call('GET', KEYS[3])
  if prev then return {2, prev} end
end
local len = redis.call('XLEN', KEYS[1])
local pending = 0
local ok, info = pcall(redis.call, 'XPENDING', KEYS[1], ARGV[1])
if ok and type(info) == 'table' then pending = tonumber(info[1]) or 0 end
if len - pending >= tonumber(ARGV[2]) then return {0, ''} end
redis.call('HSET', KEYS[2], 'kind', ARGV[4], 'request', ARGV[5], 'status', 'queued', 'attempts', 0)
redis.call('EXPIRE', KEYS[2], tonumber(ARGV[6]))
redis.call('XADD', KEYS[1], '*', 'id', ARGV[3])
if ARGV[7] == '1' then redis.call('SET', KEYS[3], ARGV[3], 'EX', tonumber(ARGV[8])) end
return {1, ARGV[3]}
"#;

/// Drops results past the TTL, over the count or over the byte budget (oldest first, never the
/// newest), leaving tombstones. KEYS: results, sizes, bytes. ARGV: cutoff ms, byte budget, prefix,
/// tombstone ttl, max results. Answers the bytes held after the sweep.
const SWEEP_LUA: &str = r#"
local function drop(id)
  local sz = tonumber(redis.call('HGET', KEYS[2], id) or '0') or 0
  redis.call('ZREM', KEYS[1], id)
  redis.call('HDEL', KEYS[2], id)
  redis.call('DECRBY', KEYS[3], sz)
  redis.call('SET', ARGV[3] .. ':tomb:' .. id, '1', 'EX', tonumber(ARGV[4]))
  redis.call('DEL', ARGV[3] .. ':result:' .. id, ARGV[3] .. ':job:' .. id)
end
for _, id in ipairs(redis.call('ZRANGEBYSCORE', KEYS[1], '-inf', ARGV[1], 'LIMIT', 0, 1000)) do drop(id) end
local n = redis.call('ZCARD', KEYS[1])
local b = tonumber(redis.call('GET', KEYS[3]) or '0') or 0
while n > 1 and (b > tonumber(ARGV[2]) or n > tonumber(ARGV[5])) do
  drop(redis.call('ZRANGE', KEYS[1], 0, 0)[1])
  n = n - 1
  b = tonumber(redis.call('GET', KEYS[3]) or '0') or 0
end
return b
"#;

/// Writes a final record once, and in the same step counts it against the budget and marks the
/// job hash final (a replica killed in between must not leave a record the sweep cannot see).
/// KEYS: result, results, sizes, bytes, job hash. ARGV: record, ttl, now ms, id, status.
/// Answers 1 if this call wrote the record, 0 if one was there.
const FINISH_LUA: &str = r#"
if not redis.call('SET', KEYS[1], ARGV[1], 'NX', 'EX', tonumber(ARGV[2])) then return 0 end
local n = string.len(ARGV[1])
redis.call('ZADD', KEYS[2], tonumber(ARGV[3]), ARGV[4])
redis.call('HSET', KEYS[3], ARGV[4], n)
redis.call('INCRBY', KEYS[4], n)
redis.call('HSET', KEYS[5], 'status', ARGV[5])
redis.call('HDEL', KEYS[5], 'request')
redis.call('EXPIRE', KEYS[5], tonumber(ARGV[2]))
return 1
"#;

/// One stream entry: (entry id, job id).
type Entry = (String, String);

/// The Redis store.
pub struct RedisStore {
    cfg: JobConfig,
    lease: Duration,
    keys: Keys,
    client: Client,
    conn: RwLock<ConnectionManager>,
    rt: tokio::runtime::Handle,
    consumer: String,
    metrics: Arc<Metrics>,
    up: AtomicBool,
    draining: AtomicBool,
    running: AtomicUsize,
    workers_alive: AtomicUsize,
    waiting: AtomicUsize,
    pending: AtomicUsize,
    stream_len: AtomicUsize,
    retained: AtomicUsize,
    claims: AtomicU64,
    reconnects: AtomicU64,
    lost: AtomicU64,
    requeued: AtomicU64,
    /// Local `?wait` / SSE watchers by job id.
    watchers: Mutex<HashMap<String, watch::Sender<u64>>>,
    /// Jobs running on this replica, so a `c:<id>` message cancels them.
    tokens: Mutex<HashMap<String, Cancel>>,
    progress_tx: mpsc::UnboundedSender<(String, Progress)>,
    threads: Mutex<Vec<std::thread::JoinHandle<()>>>,
}

fn manager(client: &Client, response_timeout: Duration) -> redis::RedisResult<ConnectionManager> {
    let cfg = ConnectionManagerConfig::new()
        .set_connection_timeout(Some(Duration::from_millis(500)))
        .set_response_timeout(Some(response_timeout))
        .set_number_of_retries(2)
        .set_min_delay(Duration::from_millis(50))
        .set_max_delay(Duration::from_secs(2));
    ConnectionManager::new_lazy_with_config(client.clone(), cfg)
}

/// The entries of an `XREADGROUP` or `XAUTOCLAIM` reply, whatever its nesting: an entry is
/// `[id, [field, value, ...]]` with only strings in its field list (a reply's `[stream, [entry,
/// ...]]` has the same shape one level up, but its second element holds arrays).
fn entries(v: &Value, out: &mut Vec<Entry>) {
    let Value::Array(items) = v else { return };
    if let [Value::BulkString(eid), Value::Array(fields)] = items.as_slice()
        && fields.iter().all(|f| matches!(f, Value::BulkString(_)))
    {
        for pair in fields.chunks(2) {
            if let [Value::BulkString(k), Value::BulkString(val)] = pair
                && k == b"id"
            {
                out.push((
                    String::from_utf8_lossy(eid).into_owned(),
                    String::from_utf8_lossy(val).into_owned(),
                ));
            }
        }
        return;
    }
    for i in items {
        entries(i, out);
    }
}

fn text(v: &Value) -> Option<String> {
    match v {
        Value::BulkString(b) => Some(String::from_utf8_lossy(b).into_owned()),
        Value::SimpleString(s) => Some(s.clone()),
        Value::Int(i) => Some(i.to_string()),
        _ => None,
    }
}

fn now_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

fn kind_str(k: JobKind) -> &'static str {
    match k {
        JobKind::Plan => "plan",
        JobKind::Comparison => "comparison",
        JobKind::Mission => "mission",
    }
}

fn parse_kind(s: &str) -> Option<JobKind> {
    match s {
        "plan" => Some(JobKind::Plan),
        "comparison" => Some(JobKind::Comparison),
        "mission" => Some(JobKind::Mission),
        _ => None,
    }
}

fn parse_status(s: &str) -> JobStatus {
    match s {
        "running" => JobStatus::Running,
        "succeeded" => JobStatus::Succeeded,
        "failed" => JobStatus::Failed,
        "cancelled" => JobStatus::Cancelled,
        "expired" => JobStatus::Expired,
        _ => JobStatus::Queued,
    }
}

/// The problem of a job whose workers died [`MAX_ATTEMPTS`] times.
pub fn worker_lost_problem() -> Problem {
    Problem::new(
        StatusCode::INTERNAL_SERVER_ERROR,
        "worker-lost",
        "The worker running the job was lost",
        format!(
            "the replica running this job stopped before it finished, {MAX_ATTEMPTS} times; the job was given up"
        ),
    )
}

fn record_snapshot(id: &str, r: Record) -> Snapshot {
    let output = match (r.plan, r.comparison, r.mission) {
        (Some(p), _, _) => Some(Output::Plan(Arc::new(p))),
        (None, Some(c), _) => Some(Output::Comparison(Arc::new(c))),
        (None, None, Some(m)) => Some(Output::Mission(Arc::new(m))),
        _ => None,
    };
    Snapshot {
        id: id.to_string(),
        kind: r.kind,
        status: r.status,
        progress: r.progress,
        output,
        error: r.error,
        scene: r.scene.map(Arc::new),
    }
}

fn queued_progress() -> Progress {
    Progress {
        stage: Stage::Queued,
        fraction: 0.0,
    }
}

fn done_progress() -> Progress {
    Progress {
        stage: Stage::Done,
        fraction: 1.0,
    }
}

impl RedisStore {
    /// Connects lazily (an unreachable Redis at start is not an error: the store waits for it),
    /// starts the background tasks and the worker threads. Must run inside a tokio runtime.
    pub fn start(
        cfg: JobConfig,
        rcfg: RedisConfig,
        metrics: Arc<Metrics>,
    ) -> Result<Arc<RedisStore>, String> {
        // TCP_NODELAY: without it Nagle's algorithm holds a pipelined command back until the
        // previous reply's delayed ACK, tens of milliseconds per job.
        let info = redis::IntoConnectionInfo::into_connection_info(rcfg.url.as_str())
            .map_err(|e| format!("QUAYPLAN_REDIS_URL is not a Redis URL: {e}"))?
            .set_tcp_settings(redis::io::tcp::TcpSettings::default().set_nodelay(true));
        let client = Client::open(info)
            .map_err(|e| format!("QUAYPLAN_REDIS_URL is not a Redis URL: {e}"))?;
        let rt = tokio::runtime::Handle::try_current()
            .map_err(|_| "the Redis store needs a tokio runtime".to_string())?;
        let conn = {
            let _g = rt.enter();
            manager(&client, Duration::from_secs(2)).map_err(|e| e.to_string())?
        };
        let (progress_tx, progress_rx) = mpsc::unbounded_channel();
        let host = std::env::var("HOSTNAME").unwrap_or_else(|_| "quayplan".into());
        let store = Arc::new(RedisStore {
            lease: cfg.job_timeout + rcfg.lease_margin,
            keys: Keys::new(&rcfg.prefix),
            client,
            conn: RwLock::new(conn),
            rt: rt.clone(),
            consumer: format!("{host}-{}", uuid::Uuid::new_v4().simple()),
            metrics,
            up: AtomicBool::new(false),
            draining: AtomicBool::new(false),
            running: AtomicUsize::new(0),
            workers_alive: AtomicUsize::new(0),
            waiting: AtomicUsize::new(0),
            pending: AtomicUsize::new(0),
            stream_len: AtomicUsize::new(0),
            retained: AtomicUsize::new(0),
            claims: AtomicU64::new(0),
            reconnects: AtomicU64::new(0),
            lost: AtomicU64::new(0),
            requeued: AtomicU64::new(0),
            watchers: Mutex::new(HashMap::new()),
            tokens: Mutex::new(HashMap::new()),
            progress_tx,
            threads: Mutex::new(Vec::new()),
            cfg,
        });
        rt.spawn(store.clone().health_loop());
        rt.spawn(store.clone().pubsub_loop());
        rt.spawn(store.clone().progress_loop(progress_rx));
        for w in 0..store.cfg.workers.max(1) {
            let s = store.clone();
            store.workers_alive.fetch_add(1, Ordering::SeqCst);
            let h = std::thread::Builder::new()
                .name(format!("quayplan-redis-worker-{w}"))
                .spawn(move || s.worker(w))
                .map_err(|e| e.to_string())?;
            store.threads.lock().unwrap().push(h);
        }
        Ok(store)
    }

    fn conn(&self) -> ConnectionManager {
        self.conn.read().unwrap().clone()
    }

    fn result_ttl_s(&self) -> u64 {
        self.cfg.result_ttl.as_secs().max(1)
    }

    /// How long a job's hash lives while it waits or runs.
    fn job_ttl_s(&self) -> u64 {
        self.result_ttl_s().max(3600) + (self.lease.as_secs() + 1) * (MAX_ATTEMPTS as u64 + 1)
    }

    async fn ensure_group(&self, conn: &mut ConnectionManager) {
        let r: redis::RedisResult<Value> = redis::cmd("XGROUP")
            .arg("CREATE")
            .arg(&self.keys.queue)
            .arg(GROUP)
            .arg("0")
            .arg("MKSTREAM")
            .query_async(conn)
            .await;
        if let Err(e) = r
            && e.code() != Some("BUSYGROUP")
        {
            tracing::warn!(error = %e, "could not create the Redis consumer group");
        }
    }

    /// Pings every 200 ms (the up flag behind 503 and `/readyz`), refreshes the queue gauges, and
    /// sweeps each second.
    async fn health_loop(self: Arc<Self>) {
        let mut tick = 0u64;
        let mut down_since: Option<Instant> = None;
        loop {
            let mut conn = self.conn();
            let ping = tokio::time::timeout(
                PING_TIMEOUT,
                redis::cmd("PING").query_async::<String>(&mut conn),
            )
            .await;
            let ok = matches!(ping, Ok(Ok(_)));
            let was = self.up.swap(ok, Ordering::SeqCst);
            if ok && !was {
                tracing::info!("Redis reachable");
                if down_since.is_some() {
                    self.reconnects.fetch_add(1, Ordering::Relaxed);
                }
                down_since = None;
                self.ensure_group(&mut conn).await;
                self.wake_all();
            }
            if !ok {
                if was {
                    tracing::warn!("Redis unreachable: refusing new work until it returns");
                }
                let since = *down_since.get_or_insert_with(Instant::now);
                // Long outages: make a fresh connection manager rather than trust the old one.
                if since.elapsed() > Duration::from_secs(3) {
                    let _g = self.rt.enter();
                    if let Ok(m) = manager(&self.client, Duration::from_secs(2)) {
                        *self.conn.write().unwrap() = m;
                    }
                    down_since = Some(Instant::now());
                }
            } else {
                self.refresh_gauges(&mut conn).await;
                if tick.is_multiple_of(5) {
                    self.sweep_once(&mut conn).await;
                }
            }
            tick += 1;
            tokio::time::sleep(PING_EVERY).await;
        }
    }

    async fn refresh_gauges(&self, conn: &mut ConnectionManager) {
        let len: redis::RedisResult<usize> = redis::cmd("XLEN")
            .arg(&self.keys.queue)
            .query_async(conn)
            .await;
        let pend: redis::RedisResult<Value> = redis::cmd("XPENDING")
            .arg(&self.keys.queue)
            .arg(GROUP)
            .query_async(conn)
            .await;
        let pending = match &pend {
            Ok(Value::Array(a)) => a.first().and_then(text).and_then(|s| s.parse().ok()),
            Err(e) if e.code() == Some("NOGROUP") => {
                self.ensure_group(conn).await;
                None
            }
            _ => None,
        }
        .unwrap_or(0usize);
        if let Ok(len) = len {
            self.stream_len.store(len, Ordering::Relaxed);
            self.pending.store(pending, Ordering::Relaxed);
            self.waiting
                .store(len.saturating_sub(pending), Ordering::Relaxed);
            self.metrics
                .set_queue(len.saturating_sub(pending), self.running());
        }
    }

    async fn sweep_once(&self, conn: &mut ConnectionManager) {
        let cutoff = now_ms().saturating_sub(self.cfg.result_ttl.as_millis() as u64);
        let r: redis::RedisResult<i64> = redis::cmd("EVAL")
            .arg(SWEEP_LUA)
            .arg(3)
            .arg(&self.keys.results)
            .arg(&self.keys.sizes)
            .arg(&self.keys.bytes)
            .arg(cutoff)
            .arg(self.cfg.max_retained_bytes)
            .arg(&self.keys.p)
            .arg(self.result_ttl_s() * 4)
            .arg(self.cfg.max_finished)
            .query_async(conn)
            .await;
        match r {
            Ok(b) => self.retained.store(b.max(0) as usize, Ordering::Relaxed),
            Err(e) => tracing::warn!(error = %e, "Redis sweep failed"),
        }
    }

    /// One subscription to the events channel, re-made with backoff when it drops.
    async fn pubsub_loop(self: Arc<Self>) {
        use futures_util::StreamExt;
        let mut backoff = Duration::from_millis(50);
        loop {
            let ps =
                tokio::time::timeout(Duration::from_secs(1), self.client.get_async_pubsub()).await;
            if let Ok(Ok(mut ps)) = ps
                && ps.subscribe(&self.keys.channel).await.is_ok()
            {
                backoff = Duration::from_millis(50);
                // Anything missed while unsubscribed: let every watcher look again.
                self.wake_all();
                let mut msgs = ps.on_message();
                while let Some(m) = msgs.next().await {
                    self.on_event(m.get_payload_bytes());
                }
                tracing::warn!("Redis subscription dropped; re-subscribing");
                self.reconnects.fetch_add(1, Ordering::Relaxed);
            }
            tokio::time::sleep(backoff).await;
            backoff = (backoff * 2).min(Duration::from_secs(2));
        }
    }

    fn on_event(&self, payload: &[u8]) {
        let s = String::from_utf8_lossy(payload);
        let (tag, id) = s.split_once(':').unwrap_or(("u", &s));
        if tag == "c"
            && let Some(t) = self.tokens.lock().unwrap().get(id)
        {
            t.cancel();
        }
        if let Some(tx) = self.watchers.lock().unwrap().get(id) {
            tx.send_modify(|v| *v += 1);
        }
    }

    fn wake_all(&self) {
        let mut w = self.watchers.lock().unwrap();
        w.retain(|_, tx| tx.receiver_count() > 0);
        for tx in w.values() {
            tx.send_modify(|v| *v += 1);
        }
    }

    async fn publish(&self, conn: &mut ConnectionManager, msg: String) {
        let _: redis::RedisResult<i64> = redis::cmd("PUBLISH")
            .arg(&self.keys.channel)
            .arg(msg)
            .query_async(conn)
            .await;
    }

    /// Writes progress reports, keeping only the newest per job when they pile up.
    async fn progress_loop(self: Arc<Self>, mut rx: mpsc::UnboundedReceiver<(String, Progress)>) {
        while let Some((id, p)) = rx.recv().await {
            let mut latest = HashMap::from([(id, p)]);
            while let Ok((id, p)) = rx.try_recv() {
                latest.insert(id, p);
            }
            let mut conn = self.conn();
            for (id, p) in latest {
                let json = serde_json::to_string(&p).unwrap_or_default();
                let _: redis::RedisResult<Value> = redis::pipe()
                    .cmd("HSET")
                    .arg(self.keys.job(&id))
                    .arg("progress")
                    .arg(json)
                    .ignore()
                    .cmd("PUBLISH")
                    .arg(&self.keys.channel)
                    .arg(format!("u:{id}"))
                    .ignore()
                    .query_async(&mut conn)
                    .await;
            }
        }
    }

    async fn fetch_async(&self, id: &str) -> Result<Option<Snapshot>, Unavailable> {
        if !self.up.load(Ordering::SeqCst) {
            return Err(Unavailable);
        }
        let mut conn = self.conn();
        type Read = (Option<Vec<u8>>, Vec<Option<String>>, bool);
        let r: redis::RedisResult<Read> = redis::pipe()
            .cmd("GET")
            .arg(self.keys.result(id))
            .cmd("HMGET")
            .arg(self.keys.job(id))
            .arg("kind")
            .arg("status")
            .arg("progress")
            .cmd("EXISTS")
            .arg(self.keys.tomb(id))
            .query_async(&mut conn)
            .await;
        let (result, job, tomb) = r.map_err(|_| Unavailable)?;
        if let Some(bytes) = result {
            return match serde_json::from_slice::<Record>(&bytes) {
                Ok(rec) => Ok(Some(record_snapshot(id, rec))),
                Err(e) => {
                    tracing::error!(job = %id, error = %e, "unreadable result record");
                    Err(Unavailable)
                }
            };
        }
        if let Some(kind) = job
            .first()
            .cloned()
            .flatten()
            .as_deref()
            .and_then(parse_kind)
        {
            let status = job
                .get(1)
                .cloned()
                .flatten()
                .map_or(JobStatus::Queued, |s| parse_status(&s));
            let progress = job
                .get(2)
                .cloned()
                .flatten()
                .and_then(|p| serde_json::from_str(&p).ok())
                .unwrap_or_else(queued_progress);
            return Ok(Some(Snapshot {
                id: id.to_string(),
                kind,
                // A final status without a record is a record that expired a moment ago.
                status: if status.is_final() {
                    JobStatus::Expired
                } else {
                    status
                },
                progress,
                output: None,
                error: None,
                scene: None,
            }));
        }
        Ok(tomb.then(|| Snapshot {
            id: id.to_string(),
            kind: JobKind::Plan,
            status: JobStatus::Expired,
            progress: done_progress(),
            output: None,
            error: None,
            scene: None,
        }))
    }

    /// Writes the final record once (`SET NX`); true if this call wrote it.
    #[allow(clippy::too_many_arguments)]
    async fn finish(
        &self,
        conn: &mut ConnectionManager,
        id: &str,
        kind: JobKind,
        status: JobStatus,
        output: Option<&Output>,
        error: Option<&Problem>,
        scene: Option<&Scene>,
    ) -> redis::RedisResult<bool> {
        let progress = if status == JobStatus::Succeeded {
            done_progress()
        } else {
            // Keep the stage it reached, as the memory store does.
            let p: Option<String> = redis::cmd("HGET")
                .arg(self.keys.job(id))
                .arg("progress")
                .query_async(conn)
                .await?;
            p.and_then(|p| serde_json::from_str(&p).ok())
                .unwrap_or_else(queued_progress)
        };
        let rec = RecordRef {
            kind,
            status,
            progress: &progress,
            plan: match output {
                Some(Output::Plan(p)) => Some(p),
                _ => None,
            },
            comparison: match output {
                Some(Output::Comparison(c)) => Some(c),
                _ => None,
            },
            mission: match output {
                Some(Output::Mission(m)) => Some(m),
                _ => None,
            },
            error,
            scene: if status == JobStatus::Succeeded {
                scene
            } else {
                None
            },
        };
        let bytes = serde_json::to_vec(&rec).map_err(|e| {
            redis::RedisError::from((redis::ErrorKind::Client, "serialize", e.to_string()))
        })?;
        let written: i64 = redis::cmd("EVAL")
            .arg(FINISH_LUA)
            .arg(5)
            .arg(self.keys.result(id))
            .arg(&self.keys.results)
            .arg(&self.keys.sizes)
            .arg(&self.keys.bytes)
            .arg(self.keys.job(id))
            .arg(bytes)
            .arg(self.result_ttl_s())
            .arg(now_ms())
            .arg(id)
            .arg(status.as_str())
            .query_async(conn)
            .await?;
        let written = written == 1;
        if written {
            self.metrics.job_finished(kind, status);
        }
        self.publish(conn, format!("u:{id}")).await;
        Ok(written)
    }

    async fn ack(&self, conn: &mut ConnectionManager, entry: &str) -> redis::RedisResult<()> {
        let _: Value = redis::pipe()
            .cmd("XACK")
            .arg(&self.keys.queue)
            .arg(GROUP)
            .arg(entry)
            .ignore()
            .cmd("XDEL")
            .arg(&self.keys.queue)
            .arg(entry)
            .ignore()
            .query_async(conn)
            .await?;
        Ok(())
    }

    /// A job whose lease expired, else a new one (blocking up to a second).
    async fn next_entry(
        &self,
        conn: &mut ConnectionManager,
        consumer: &str,
    ) -> redis::RedisResult<Option<(Entry, bool)>> {
        let claimed: Value = redis::cmd("XAUTOCLAIM")
            .arg(&self.keys.queue)
            .arg(GROUP)
            .arg(consumer)
            .arg(self.lease.as_millis() as u64)
            .arg("0-0")
            .arg("COUNT")
            .arg(1)
            .query_async(conn)
            .await?;
        let mut found = Vec::new();
        if let Value::Array(parts) = &claimed
            && let Some(list) = parts.get(1)
        {
            entries(list, &mut found);
        }
        if let Some(e) = found.pop() {
            self.claims.fetch_add(1, Ordering::Relaxed);
            return Ok(Some((e, true)));
        }
        let read: Value = redis::cmd("XREADGROUP")
            .arg("GROUP")
            .arg(GROUP)
            .arg(consumer)
            .arg("COUNT")
            .arg(1)
            .arg("BLOCK")
            .arg(BLOCK_MS)
            .arg("STREAMS")
            .arg(&self.keys.queue)
            .arg(">")
            .query_async(conn)
            .await?;
        entries(&read, &mut found);
        if found.len() > 1 {
            tracing::error!(
                entries = found.len(),
                "XREADGROUP COUNT 1 answered several entries"
            );
        }
        Ok(found.pop().map(|e| (e, false)))
    }

    fn worker(self: Arc<Self>, n: usize) {
        let consumer = format!("{}-w{n}", self.consumer);
        let mut conn = {
            let _g = self.rt.enter();
            manager(
                &self.client,
                Duration::from_millis(BLOCK_MS) + Duration::from_secs(2),
            )
        };
        let mut backoff = Duration::from_millis(50);
        while !self.draining.load(Ordering::SeqCst) {
            let c = match &mut conn {
                Ok(c) => c,
                Err(_) => {
                    std::thread::sleep(backoff);
                    let _g = self.rt.enter();
                    conn = manager(&self.client, Duration::from_secs(3));
                    continue;
                }
            };
            if !self.up.load(Ordering::SeqCst) {
                std::thread::sleep(PING_EVERY);
                continue;
            }
            match self.rt.block_on(self.next_entry(c, &consumer)) {
                Ok(Some((entry, claimed))) => {
                    backoff = Duration::from_millis(50);
                    if claimed {
                        tracing::warn!(job = %entry.1, "lease expired: taking the job over");
                    }
                    self.run_entry(c, entry);
                }
                Ok(None) => backoff = Duration::from_millis(50),
                Err(e) => {
                    if e.code() == Some("NOGROUP") {
                        self.rt.block_on(self.ensure_group(c));
                    } else {
                        tracing::debug!(error = %e, "worker could not read the queue");
                    }
                    std::thread::sleep(backoff);
                    backoff = (backoff * 2).min(Duration::from_secs(2));
                }
            }
        }
        self.workers_alive.fetch_sub(1, Ordering::SeqCst);
    }

    /// Retries a final write until it lands or the lease is over (then another replica re-runs the
    /// job, which computes the same result).
    #[allow(clippy::too_many_arguments)]
    fn finish_retrying(
        &self,
        conn: &mut ConnectionManager,
        entry: &str,
        job: (&str, JobKind),
        status: JobStatus,
        output: Option<&Output>,
        error: Option<&Problem>,
        scene: Option<&Scene>,
    ) {
        let until = Instant::now() + self.lease;
        let mut wait = Duration::from_millis(50);
        loop {
            let r = self.rt.block_on(async {
                self.finish(conn, job.0, job.1, status, output, error, scene)
                    .await?;
                self.ack(conn, entry).await
            });
            match r {
                Ok(()) => return,
                Err(e) if Instant::now() < until => {
                    tracing::warn!(job = %job.0, error = %e, "could not store the result yet; retrying");
                    std::thread::sleep(wait);
                    wait = (wait * 2).min(Duration::from_secs(1));
                }
                Err(e) => {
                    tracing::error!(job = %job.0, error = %e, "gave up storing the result; another replica will re-run the job");
                    return;
                }
            }
        }
    }

    fn run_entry(&self, conn: &mut ConnectionManager, (entry, id): Entry) {
        type Pre = (Vec<Option<Vec<u8>>>, bool, bool);
        let pre: redis::RedisResult<Pre> = self.rt.block_on(
            redis::pipe()
                .cmd("HMGET")
                .arg(self.keys.job(&id))
                .arg("kind")
                .arg("request")
                .cmd("EXISTS")
                .arg(self.keys.result(&id))
                .cmd("EXISTS")
                .arg(self.keys.cancel(&id))
                .query_async(conn),
        );
        // Unreadable now: the entry stays pending and is claimed again after the lease.
        let (fields, has_result, cancelled) = match pre {
            Ok(p) => p,
            Err(e) => {
                tracing::warn!(job = %id, error = %e, "could not read the job; it is retried after the lease");
                return;
            }
        };
        let kind = fields
            .first()
            .cloned()
            .flatten()
            .and_then(|k| parse_kind(&String::from_utf8_lossy(&k)));
        let request = fields.get(1).cloned().flatten();
        let (Some(kind), Some(request), false) = (kind, request, has_result) else {
            // Finished already (its worker died between the result and the ack), cancelled while
            // queued, or expired: nothing to run.
            let _ = self.rt.block_on(self.ack(conn, &entry));
            return;
        };
        let attempts: i64 = match self.rt.block_on(
            redis::cmd("HINCRBY")
                .arg(self.keys.job(&id))
                .arg("attempts")
                .arg(1)
                .query_async(conn),
        ) {
            Ok(a) => a,
            Err(_) => return,
        };
        let job = (id.as_str(), kind);
        if attempts > MAX_ATTEMPTS {
            self.lost.fetch_add(1, Ordering::Relaxed);
            tracing::error!(job = %id, "job lost its worker {MAX_ATTEMPTS} times: failing it");
            let p = worker_lost_problem();
            self.finish_retrying(conn, &entry, job, JobStatus::Failed, None, Some(&p), None);
            return;
        }
        if cancelled {
            self.finish_retrying(conn, &entry, job, JobStatus::Cancelled, None, None, None);
            return;
        }
        let token = Cancel::new();
        self.tokens
            .lock()
            .unwrap()
            .insert(id.clone(), token.clone());
        self.running.fetch_add(1, Ordering::SeqCst);
        let _: redis::RedisResult<Value> = self.rt.block_on(
            redis::pipe()
                .cmd("HSET")
                .arg(self.keys.job(&id))
                .arg("status")
                .arg("running")
                .ignore()
                .cmd("PUBLISH")
                .arg(&self.keys.channel)
                .arg(format!("u:{id}"))
                .ignore()
                .query_async(conn),
        );
        let deadline = token.and_deadline(Instant::now() + self.cfg.job_timeout);
        let mut scene: Option<Scene> = None;
        let result = catch_unwind(AssertUnwindSafe(|| {
            let work = prepare(kind, &request)?;
            scene = Some(match &work {
                Work::Plan(p) => p.scene.clone(),
                Work::Comparison(c) => c.scene.clone(),
                Work::Mission(m) => m.scene().clone(),
            });
            let tx = self.progress_tx.clone();
            let progress = |stage: Stage, fraction: f64| {
                let _ = tx.send((id.clone(), Progress { stage, fraction }));
            };
            run_work(&work, &progress, &self.metrics, &deadline)
        }));
        self.tokens.lock().unwrap().remove(&id);
        self.running.fetch_sub(1, Ordering::SeqCst);
        let (status, output, error) = outcome(&id, result);
        if status == JobStatus::Cancelled && self.draining.load(Ordering::SeqCst) {
            let user: bool = self
                .rt
                .block_on(
                    redis::cmd("EXISTS")
                        .arg(self.keys.cancel(&id))
                        .query_async(conn),
                )
                .unwrap_or(false);
            if !user {
                // Stopped by this replica's shutdown, not by a client: hand the job back at once
                // (a shutdown is not a lost worker).
                let r: redis::RedisResult<Value> = self.rt.block_on(
                    redis::pipe()
                        .atomic()
                        .cmd("XADD")
                        .arg(&self.keys.queue)
                        .arg("*")
                        .arg("id")
                        .arg(&id)
                        .ignore()
                        .cmd("HINCRBY")
                        .arg(self.keys.job(&id))
                        .arg("attempts")
                        .arg(-1)
                        .ignore()
                        .cmd("HSET")
                        .arg(self.keys.job(&id))
                        .arg("status")
                        .arg("queued")
                        .ignore()
                        .cmd("XACK")
                        .arg(&self.keys.queue)
                        .arg(GROUP)
                        .arg(&entry)
                        .ignore()
                        .cmd("XDEL")
                        .arg(&self.keys.queue)
                        .arg(&entry)
                        .ignore()
                        .query_async(conn),
                );
                if r.is_ok() {
                    self.requeued.fetch_add(1, Ordering::Relaxed);
                }
                return;
            }
        }
        self.finish_retrying(
            conn,
            &entry,
            job,
            status,
            output.as_ref(),
            error.as_ref(),
            scene.as_ref(),
        );
        self.metrics.set_queue(self.queued(), self.running());
    }

    async fn enqueue_async(&self, job: NewJob) -> Result<String, SubmitError> {
        if self.draining.load(Ordering::SeqCst) {
            return Err(SubmitError::ShuttingDown);
        }
        if !self.up.load(Ordering::SeqCst) {
            return Err(SubmitError::Unavailable);
        }
        let Some(request) = job.request else {
            // Another replica could not run it: this store needs the request body.
            return Err(SubmitError::Unavailable);
        };
        let id = uuid::Uuid::new_v4().simple().to_string();
        let key = job.idempotency_key.unwrap_or_default();
        let mut conn = self.conn();
        let r: redis::RedisResult<(i64, String)> = redis::cmd("EVAL")
            .arg(SUBMIT_LUA)
            .arg(3)
            .arg(&self.keys.queue)
            .arg(self.keys.job(&id))
            .arg(self.keys.idem(&key))
            .arg(GROUP)
            .arg(self.cfg.queue.max(1))
            .arg(&id)
            .arg(kind_str(job.kind))
            .arg(request)
            .arg(self.job_ttl_s())
            .arg(if key.is_empty() { "0" } else { "1" })
            .arg(self.result_ttl_s())
            .query_async(&mut conn)
            .await;
        match r {
            Ok((0, _)) => Err(SubmitError::QueueFull),
            Ok((_, id)) => {
                self.waiting.fetch_add(1, Ordering::Relaxed);
                Ok(id)
            }
            Err(e) => {
                tracing::warn!(error = %e, "could not queue the job on Redis");
                Err(SubmitError::Unavailable)
            }
        }
    }

    async fn cancel_async(
        &self,
        id: &str,
    ) -> Result<Option<Result<Snapshot, JobStatus>>, Unavailable> {
        let Some(snap) = self.fetch_async(id).await? else {
            return Ok(None);
        };
        if snap.status.is_final() {
            return Ok(Some(Err(snap.status)));
        }
        let mut conn = self.conn();
        let r: redis::RedisResult<Value> = redis::pipe()
            .cmd("SET")
            .arg(self.keys.cancel(id))
            .arg("1")
            .arg("EX")
            .arg(self.job_ttl_s())
            .ignore()
            .cmd("PUBLISH")
            .arg(&self.keys.channel)
            .arg(format!("c:{id}"))
            .ignore()
            .query_async(&mut conn)
            .await;
        r.map_err(|_| Unavailable)?;
        if snap.status == JobStatus::Queued {
            // Final at once, as with the memory store; the worker that takes the entry skips it.
            self.finish(
                &mut conn,
                id,
                snap.kind,
                JobStatus::Cancelled,
                None,
                None,
                None,
            )
            .await
            .map_err(|_| Unavailable)?;
            return match self.fetch_async(id).await? {
                Some(s) if s.status == JobStatus::Cancelled => Ok(Some(Ok(s))),
                Some(s) if s.status.is_final() => Ok(Some(Err(s.status))),
                Some(s) => Ok(Some(Ok(s))),
                None => Ok(None),
            };
        }
        Ok(Some(Ok(snap)))
    }

    /// Runs a future to completion from any thread, async context or not (blocking forms only).
    fn block<T: Send>(&self, f: impl std::future::Future<Output = T> + Send) -> T {
        std::thread::scope(|s| {
            s.spawn(|| self.rt.block_on(f))
                .join()
                .unwrap_or_else(|p| std::panic::resume_unwind(p))
        })
    }
}

/// Parses the stored request body and prepares it, as the handler did on the replica that took it.
fn prepare(kind: JobKind, body: &[u8]) -> Result<Work, PlanError> {
    let invalid = |e: serde_json::Error| {
        PlanError::Invalid(vec![crate::request::FieldIssue::new(
            "",
            format!("the stored request does not parse: {e}"),
        )])
    };
    Ok(match kind {
        JobKind::Plan => {
            let req: PlanRequest = serde_json::from_slice(body).map_err(invalid)?;
            Work::Plan(Box::new(pipeline::prepare(&req)?))
        }
        JobKind::Comparison => {
            let req: CompareRequest = serde_json::from_slice(body).map_err(invalid)?;
            Work::Comparison(Box::new(pipeline::prepare_compare(&req)?))
        }
        JobKind::Mission => {
            let req: crate::mission::MissionRequest =
                serde_json::from_slice(body).map_err(invalid)?;
            Work::Mission(Box::new(crate::mission::prepare(&req)?))
        }
    })
}

impl JobStore for RedisStore {
    fn backend(&self) -> &'static str {
        "redis"
    }
    fn config(&self) -> &JobConfig {
        &self.cfg
    }
    fn wants_request(&self) -> bool {
        true
    }
    fn enqueue(&self, job: NewJob) -> BoxFut<'_, Result<String, SubmitError>> {
        Box::pin(self.enqueue_async(job))
    }
    fn fetch<'a>(&'a self, id: &'a str) -> BoxFut<'a, Result<Option<Snapshot>, Unavailable>> {
        Box::pin(self.fetch_async(id))
    }
    fn cancel_job<'a>(
        &'a self,
        id: &'a str,
    ) -> BoxFut<'a, Result<Option<Result<Snapshot, JobStatus>>, Unavailable>> {
        Box::pin(self.cancel_async(id))
    }
    fn subscribe(&self, id: &str) -> Option<watch::Receiver<u64>> {
        let mut w = self.watchers.lock().unwrap();
        if w.len() > 4096 {
            w.retain(|_, tx| tx.receiver_count() > 0);
        }
        Some(
            w.entry(id.to_string())
                .or_insert_with(|| watch::channel(0).0)
                .subscribe(),
        )
    }
    fn ready(&self) -> bool {
        self.up.load(Ordering::SeqCst)
            && !self.draining.load(Ordering::SeqCst)
            && self.workers_alive.load(Ordering::SeqCst) > 0
            && self.waiting.load(Ordering::Relaxed) < self.cfg.queue.max(1)
    }
    fn queued(&self) -> usize {
        self.waiting.load(Ordering::Relaxed)
    }
    fn running(&self) -> usize {
        self.running.load(Ordering::SeqCst)
    }
    fn is_draining(&self) -> bool {
        self.draining.load(Ordering::SeqCst)
    }
    fn drain(&self, grace: Duration) {
        self.draining.store(true, Ordering::SeqCst);
        let until = Instant::now() + grace;
        while Instant::now() < until && self.running() > 0 {
            std::thread::sleep(Duration::from_millis(20));
        }
        for t in self.tokens.lock().unwrap().values() {
            t.cancel();
        }
        let handles: Vec<_> = self.threads.lock().unwrap().drain(..).collect();
        for h in handles {
            let _ = h.join();
        }
    }
    fn sweep(&self) {
        // Every replica sweeps Redis each second in the background.
    }
    fn retained_bytes(&self) -> usize {
        self.retained.load(Ordering::Relaxed)
    }
    fn render_metrics(&self) -> String {
        let g = |name: &str, help: &str, kind: &str, v: u64| {
            format!("# HELP {name} {help}\n# TYPE {name} {kind}\n{name} {v}\n")
        };
        let mut o = String::from(
            "# HELP quayplan_store_info The job store in use.\n# TYPE quayplan_store_info gauge\nquayplan_store_info{backend=\"redis\"} 1\n",
        );
        o += &g(
            "quayplan_store_up",
            "1 while Redis answers pings.",
            "gauge",
            self.up.load(Ordering::SeqCst) as u64,
        );
        o += &g(
            "quayplan_store_stream_length",
            "Entries in the job stream (waiting + pending).",
            "gauge",
            self.stream_len.load(Ordering::Relaxed) as u64,
        );
        o += &g(
            "quayplan_store_pending",
            "Entries delivered to a worker and not yet acknowledged, cluster-wide.",
            "gauge",
            self.pending.load(Ordering::Relaxed) as u64,
        );
        o += &g(
            "quayplan_store_waiting",
            "Jobs waiting for a worker, cluster-wide.",
            "gauge",
            self.waiting.load(Ordering::Relaxed) as u64,
        );
        o += &g(
            "quayplan_store_retained_bytes",
            "Bytes of stored results, cluster-wide.",
            "gauge",
            self.retained.load(Ordering::Relaxed) as u64,
        );
        o += &g(
            "quayplan_store_claims_total",
            "Jobs this replica took over after their lease expired.",
            "counter",
            self.claims.load(Ordering::Relaxed),
        );
        o += &g(
            "quayplan_store_reconnects_total",
            "Times this replica re-established its Redis connections.",
            "counter",
            self.reconnects.load(Ordering::Relaxed),
        );
        o += &g(
            "quayplan_store_worker_lost_total",
            "Jobs this replica failed after losing their worker too often.",
            "counter",
            self.lost.load(Ordering::Relaxed),
        );
        o += &g(
            "quayplan_store_requeued_total",
            "Jobs this replica handed back to the queue when shutting down.",
            "counter",
            self.requeued.load(Ordering::Relaxed),
        );
        o
    }
    fn get(&self, id: &str) -> Option<Snapshot> {
        self.block(self.fetch_async(id)).ok().flatten()
    }
    fn submit(
        &self,
        _kind: JobKind,
        _work: Work,
        _scene: Option<Arc<Scene>>,
    ) -> Result<String, SubmitError> {
        // Without the request body another replica could not run the job.
        Err(SubmitError::Unavailable)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_are_found_in_read_and_claim_replies() {
        let b = |s: &str| Value::BulkString(s.as_bytes().to_vec());
        let entry = Value::Array(vec![b("1-0"), Value::Array(vec![b("id"), b("abc")])]);
        // XREADGROUP: [[stream, [entry]]]
        let read = Value::Array(vec![Value::Array(vec![
            b("quayplan:queue"),
            Value::Array(vec![entry.clone()]),
        ])]);
        let mut out = Vec::new();
        entries(&read, &mut out);
        assert_eq!(out, vec![("1-0".to_string(), "abc".to_string())]);
        // XAUTOCLAIM's list part: [entry]
        out.clear();
        entries(&Value::Array(vec![entry]), &mut out);
        assert_eq!(out.len(), 1);
        out.clear();
        entries(&Value::Nil, &mut out);
        assert!(out.is_empty());
        // An XAUTOCLAIM reply: [cursor, [entries], [deleted ids]].
        let two = Value::Array(vec![
            b("0-0"),
            Value::Array(vec![
                Value::Array(vec![b("2-0"), Value::Array(vec![b("id"), b("x")])]),
                Value::Array(vec![b("3-0"), Value::Array(vec![b("id"), b("y")])]),
            ]),
            Value::Array(vec![]),
        ]);
        entries(&two, &mut out);
        assert_eq!(
            out,
            vec![("2-0".into(), "x".into()), ("3-0".into(), "y".into())]
        );
    }

    #[test]
    fn a_record_round_trips_to_the_same_snapshot() {
        let p = Progress {
            stage: Stage::Done,
            fraction: 1.0,
        };
        let err = worker_lost_problem();
        let r = RecordRef {
            kind: JobKind::Plan,
            status: JobStatus::Failed,
            progress: &p,
            plan: None,
            comparison: None,
            mission: None,
            error: Some(&err),
            scene: None,
        };
        let bytes = serde_json::to_vec(&r).unwrap();
        let s = record_snapshot("x", serde_json::from_slice(&bytes).unwrap());
        assert_eq!(s.status, JobStatus::Failed);
        assert_eq!(s.error.unwrap().type_uri, err.type_uri);
        assert!(s.output.is_none());
    }
}
