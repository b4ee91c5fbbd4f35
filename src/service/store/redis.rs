//! Jobs on Redis 7 (or Valkey): any replica answers for any job, a dead replica's jobs run elsewhere.
//!
//! Keys (all under one prefix, `quayplan` by default):
//! - `{p}:queue`, a Stream with the consumer group `workers`: one entry `id=<job id>` per job.
//!   Workers take entries with `XREADGROUP`; an entry whose lease (job time limit + margin) expired
//!   is taken over with `XAUTOCLAIM`. A job's result is written first, then its entry is `XACK`ed
//!   and `XDEL`eted, so `XLEN - pending` is the number of jobs waiting.
//! - `{p}:job:{id}`, a hash: kind, the request body, status, progress, attempts.
//! - `{p}:result:{id}`, the final record, written once (`SET NX`) with the result TTL as its expiry:
//!   a JSON header (kind, status, progress, problem, scene, and which result follows), a newline,
//!   and the result's JSON as the replica that ran the job serialized it
//!   ([`RedisStore::record_bytes`]). A reader parses the header only; the result goes out in the
//!   job's view as it is, and only a route that needs its fields parses it ([`Output::Stored`]).
//!   A replica of before this format reads such a record as unreadable (503 for that job) until
//!   it is upgraded too. A re-run after a lost worker computes the same result (the pipeline is
//!   deterministic) and cannot overwrite the first one anyway.
//! - `{p}:results` (sorted set by finish time) and `{p}:sizes` / `{p}:bytes`: the byte budget and
//!   the count bound, enforced by a sweep script every replica runs each second.
//! - `{p}:cancel:{id}`, `{p}:tomb:{id}`, `{p}:idem:{key}`.
//! - Channel `{p}:events`: `u:<id>` when a job changed, `c:<id>` to cancel it. Each replica holds
//!   one subscription and wakes its local `?wait` and SSE watchers, or cancels its running job.
//!
//! Redis unreachable: new work is refused with 503 at once (a ping every 200 ms keeps the flag),
//! `/readyz` fails, connections are re-made with backoff, and no call panics.
//!
//! The `?wait` path is kept to few round trips (see BENCHMARKS.md, "Job store: memory vs Redis"):
//! one script queues the job; the worker, on its own blocking connection (no hop through the async
//! runtime), takes the entry, then one script reads the job, counts the attempt and marks it
//! running, and one script writes the result, acknowledges the entry and publishes the final
//! record itself (`r:<id>:<record>`), so a waiting replica answers from the message without
//! reading Redis again. A job queued and taken by the same replica runs on the work its handler
//! already prepared (same request, same parser, so the same result as a re-parse elsewhere); its
//! start script is sent before the plan and answered after it (its round trip and fsync are not
//! on the path; the answer still decides whether the result is stored), and that replica's own
//! watchers are answered from the record in memory once it is stored, not from the published copy.
//!
//! A `?wait` job that finds one of this replica's worker slots free runs at once on a direct-run
//! thread, beside its submit script instead of after it ([`RedisStore::run_direct`]): the script
//! delivers the new entry to this replica's direct consumer (`<replica>-d`) in the same step, and
//! marks the job running with its first attempt counted, when no other job waits; else it queues
//! the job as usual and the direct run stops. So the submit's round trip and fsync are off the
//! waiting client's path, and the entry is in a pending list from the start, claimed after the
//! lease like any other if this replica dies. Its record is not published inline (the watcher is
//! here; another replica's reads it on the `u:` message), so it is not passed to the finish
//! script either: a plain `SET NX` writes it in the same `MULTI`, right after the script, which
//! saves redis-server copying it through Lua. Workers and direct runs share the slots,
//! `QUAYPLAN_WORKERS` of them: a worker that took an entry while direct runs hold every slot
//! waits for one (at most one plan). A direct run frees its slot when its plan is done, before
//! its client is answered.
//! Progress is written at most every [`PROGRESS_EVERY`] per replica (newest per job).
//!
//! Polls: a queued or running job's state read from Redis answers further reads on the same
//! replica until a message about the job arrives or [`LIVE_KEEP`] passes ([`Live`]), so clients
//! polling a waiting job cost no Redis round trip.

use super::{BoxFut, JobStore, NewJob, Unavailable};
use crate::cancel::Cancel;
use crate::pipeline::{self, ComparisonResult, PlanError, PlanResult, Stage};
use crate::request::{CompareRequest, PlanRequest};
use crate::scene::Scene;
use crate::service::budget::{self, Budget, Permit};
use crate::service::error::Problem;
use crate::service::jobs::{
    JobConfig, JobKind, JobStatus, Output, Progress, Snapshot, StoredOutput, SubmitError, Work,
    outcome, run_work,
};
use crate::service::metrics::Metrics;
use axum::http::StatusCode;
use redis::aio::{ConnectionManager, ConnectionManagerConfig};
use redis::{Client, Value};
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, VecDeque};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, RwLock, Weak};
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, watch};

/// Runs of one job at most; the next claim fails it as "worker lost".
pub const MAX_ATTEMPTS: i64 = 3;
const GROUP: &str = "workers";
/// How long a worker's `XREADGROUP` blocks (it re-checks for claims and shutdown in between).
const BLOCK_MS: u64 = 1000;
const PING_EVERY: Duration = Duration::from_millis(200);
const PING_TIMEOUT: Duration = Duration::from_millis(500);
/// How often a worker looks for entries whose lease expired (`XAUTOCLAIM`), at most.
const CLAIM_EVERY: Duration = Duration::from_secs(1);
/// Progress reports of this replica's jobs reach Redis at most this often (the newest per job).
pub const PROGRESS_EVERY: Duration = Duration::from_millis(100);
/// A final record up to this size travels in the pub/sub message itself.
const INLINE_RECORD_BYTES: usize = 512 * 1024;
/// Final records received by pub/sub are kept this long for the local `?wait` and SSE readers.
const FINAL_KEEP: Duration = Duration::from_secs(5);
const FINALS_MAX: usize = 64;
/// A queued or running job's state read from Redis answers the next reads here for at most this
/// long, unless a message about the job arrives first (see [`Live`]).
const LIVE_KEEP: Duration = Duration::from_secs(1);
const LIVE_MAX: usize = 4096;
/// A job's prepared work kept for this replica's own worker at most this long.
const LOCAL_KEEP: Duration = Duration::from_secs(10);
/// Inputs above this are not kept locally (the worker parses the stored request instead).
const LOCAL_MAX_BYTES: usize = 2 * budget::JOB_INPUT_FIXED_BYTES;
/// A worker that had to hand a job back for want of memory waits this long before reading again.
const BUSY_PAUSE: Duration = Duration::from_millis(250);
/// How often the background sweep deletes consumers of dead replicas.
const CONSUMER_SWEEP_TICKS: u64 = 25;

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

/// A final record as one JSON document: the format of the replicas before the header and the
/// result were split ([`RedisStore::record_bytes`]), still read so that a rolling upgrade loses no result.
#[derive(Deserialize)]
struct Record {
    kind: JobKind,
    status: JobStatus,
    progress: Progress,
    #[serde(default)]
    plan: Option<PlanResult>,
    #[serde(default)]
    comparison: Option<ComparisonResult>,
    #[serde(default)]
    mission: Option<crate::mission::MissionResult>,
    #[serde(default)]
    error: Option<Problem>,
    #[serde(default)]
    scene: Option<Scene>,
}

/// A final record's header, as written ([`RedisStore::record_bytes`]): everything but the result, and which
/// result follows it.
#[derive(Serialize)]
struct HeaderRef<'a> {
    kind: JobKind,
    status: JobStatus,
    progress: &'a Progress,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<&'a Problem>,
    #[serde(skip_serializing_if = "Option::is_none")]
    scene: Option<&'a Scene>,
    /// The kind of the result after the newline; none: nothing follows.
    #[serde(skip_serializing_if = "Option::is_none")]
    result: Option<JobKind>,
}

/// A final record's header, as read.
#[derive(Deserialize)]
struct Header {
    kind: JobKind,
    status: JobStatus,
    progress: Progress,
    #[serde(default)]
    error: Option<Problem>,
    #[serde(default)]
    scene: Option<Scene>,
    #[serde(default)]
    result: Option<JobKind>,
}

/// Queue a job atomically: idempotency key, cluster-wide bound, job hash, stream entry.
/// KEYS: queue, job hash, idem key. ARGV: group, bound, id, kind, request, job ttl, use key, key ttl,
/// direct consumer ('' for none).
/// With a direct consumer and no job waiting, the new entry is delivered to that consumer in the
/// same step and the job is marked running with its first attempt counted (what [`START_LUA`]
/// does): the replica that accepted it is already running it.
/// Answers {3, id, entry} delivered to the direct consumer, {1, id, ''} queued, {2, id, ''} an
/// existing job for the key, {0, '', ''} the queue is full.
const SUBMIT_LUA: &str = r#"
if ARGV[7] == '1' then
  local prev = redis.call('GET', KEYS[3])
  if prev then return {2, prev, ''} end
end
local len = redis.call('XLEN', KEYS[1])
local pending = 0
local ok, info = pcall(redis.call, 'XPENDING', KEYS[1], ARGV[1])
if ok and type(info) == 'table' then pending = tonumber(info[1]) or 0 end
if len - pending >= tonumber(ARGV[2]) then return {0, '', ''} end
redis.call('HSET', KEYS[2], 'kind', ARGV[4], 'request', ARGV[5], 'status', 'queued', 'attempts', 0)
redis.call('EXPIRE', KEYS[2], tonumber(ARGV[6]))
local e = redis.call('XADD', KEYS[1], '*', 'id', ARGV[3])
if ARGV[7] == '1' then redis.call('SET', KEYS[3], ARGV[3], 'EX', tonumber(ARGV[8])) end
if ARGV[9] ~= '' and ok and len - pending == 0 then
  -- Nothing else waits, so the one entry a read delivers is this one.
  local rok, r = pcall(redis.call, 'XREADGROUP', 'GROUP', ARGV[1], ARGV[9], 'COUNT', 1, 'STREAMS', KEYS[1], '>')
  if rok and type(r) == 'table' and r[1] and r[1][2][1] and r[1][2][1][1] == e then
    redis.call('HSET', KEYS[2], 'status', 'running', 'attempts', 1)
    return {3, ARGV[3], e}
  end
end
return {1, ARGV[3], ''}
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

/// Writes a final record once, and in the same step counts it against the budget, marks the job
/// hash final (a replica killed in between must not leave a record the sweep cannot see),
/// acknowledges and deletes the stream entry (if any) and tells every replica: `r:<id>:<record>`
/// when this call wrote the record and it is small enough to travel, else `u:<id>`.
/// KEYS: result, results, sizes, bytes, job hash, queue. ARGV: record, ttl, now ms, id, status,
/// entry id ('' for none), group, channel, inline ('1' or '0'), the record's length in bytes.
/// With ARGV[1] empty the record is not passed in: the script runs in a `MULTI` just before a
/// `SET NX` of it, and "this call writes it" is "no record is there now" (nothing can come
/// between the two). That is how a record that does not travel is written: a 53 KB string
/// copied into Lua and out again costs the server about 0.2 ms more than the plain `SET`.
/// Answers 1 if this call wrote (or, without the record, is about to write) the record, 0 if
/// one was there.
const FINISH_LUA: &str = r#"
local w = 0
if ARGV[1] == '' then
  if redis.call('EXISTS', KEYS[1]) == 0 then w = 1 end
elseif redis.call('SET', KEYS[1], ARGV[1], 'NX', 'EX', tonumber(ARGV[2])) then
  w = 1
end
if w == 1 then
  local n = tonumber(ARGV[10])
  redis.call('ZADD', KEYS[2], tonumber(ARGV[3]), ARGV[4])
  redis.call('HSET', KEYS[3], ARGV[4], n)
  redis.call('INCRBY', KEYS[4], n)
  redis.call('HSET', KEYS[5], 'status', ARGV[5])
  redis.call('HDEL', KEYS[5], 'request')
  redis.call('EXPIRE', KEYS[5], tonumber(ARGV[2]))
end
if ARGV[6] ~= '' then
  pcall(redis.call, 'XACK', KEYS[6], ARGV[7], ARGV[6])
  pcall(redis.call, 'XDEL', KEYS[6], ARGV[6])
end
if w == 1 and ARGV[9] == '1' then
  redis.call('PUBLISH', ARGV[8], 'r:' .. ARGV[4] .. ':' .. ARGV[1])
else
  redis.call('PUBLISH', ARGV[8], 'u:' .. ARGV[4])
end
return w
"#;

/// A worker took an entry: reads the job, counts the attempt and, unless the job is over its
/// attempts or cancelled, marks it running and tells every replica, in one step.
/// KEYS: job hash, result, cancel. ARGV: id, max attempts, want the request ('1'/'0'), channel.
/// Answers {run, kind, request, attempts, cancelled}; run = 0 when there is nothing to run (the
/// job finished already, was cancelled while queued, or expired).
const START_LUA: &str = r#"
local f = redis.call('HMGET', KEYS[1], 'kind', 'request')
if not f[1] or not f[2] or redis.call('EXISTS', KEYS[2]) == 1 then return {0, '', '', 0, 0} end
local a = redis.call('HINCRBY', KEYS[1], 'attempts', 1)
local c = redis.call('EXISTS', KEYS[3])
if a <= tonumber(ARGV[2]) and c == 0 then
  redis.call('HSET', KEYS[1], 'status', 'running')
  redis.call('PUBLISH', ARGV[4], 'u:' .. ARGV[1])
end
local req = ''
if ARGV[3] == '1' then req = f[2] end
return {1, f[1], req, a, c}
"#;

/// Deletes the consumers of dead replicas: idle longer than the lease with no pending entries
/// (a dead replica's pending entries are claimed first, by `XAUTOCLAIM`). Checked and deleted in
/// one step, so an entry delivered in between cannot be lost with its consumer. A live worker
/// reads at least every second, and one that is deleted anyway is made again by its next read.
/// KEYS: queue. ARGV: group, min idle ms. Answers how many were deleted.
const CONSUMERS_LUA: &str = r#"
local ok, list = pcall(redis.call, 'XINFO', 'CONSUMERS', KEYS[1], ARGV[1])
if not ok then return 0 end
local n = 0
for _, c in ipairs(list) do
  local f = {}
  for i = 1, #c, 2 do f[c[i]] = c[i + 1] end
  if tonumber(f['pending']) == 0 and tonumber(f['idle']) > tonumber(ARGV[2]) then
    redis.call('XGROUP', 'DELCONSUMER', KEYS[1], ARGV[1], f['name'])
    n = n + 1
  end
end
return n
"#;

/// One stream entry: (entry id, job id).
type Entry = (String, String);

/// What [`START_LUA`] answers: run, kind, request, attempts, cancelled.
type Start = (i64, String, Vec<u8>, i64, i64);

/// The work a handler of this replica prepared for a job it queued, with its memory permit.
struct LocalWork {
    id: String,
    work: Work,
    hold: Option<Permit>,
    at: Instant,
}

impl LocalWork {
    fn work_kind(&self) -> JobKind {
        Self::kind_of(&self.work)
    }

    fn kind_of(work: &Work) -> JobKind {
        match work {
            Work::Plan(_) => JobKind::Plan,
            Work::Comparison(_) => JobKind::Comparison,
            Work::Mission(_) => JobKind::Mission,
        }
    }
}

/// A worker slot a worker holds ([`RedisStore::take_slot`]), freed once.
struct SlotHeld<'a>(Option<&'a RedisStore>);

impl SlotHeld<'_> {
    fn release(&mut self) {
        if let Some(s) = self.0.take() {
            s.free_slot();
        }
    }
}

impl Drop for SlotHeld<'_> {
    fn drop(&mut self) {
        self.release();
    }
}

/// A direct run handed to a direct-run thread: the job id, its prepared work and permit, its
/// cancel token, and where the submit script's answer comes (the entry, or `None`: not ours).
type DirectRun = (
    String,
    Work,
    Option<Permit>,
    Cancel,
    std::sync::mpsc::Receiver<Option<String>>,
);

/// A final record received by pub/sub, with the budget it holds.
struct Final {
    snap: Snapshot,
    at: Instant,
    _hold: Permit,
}

/// Queued and running jobs' states as last read from Redis, so that a client polling a job that
/// has not changed is answered without a round trip. Every change of a job's hash is followed by
/// a message on the events channel, which drops the job's entry here before its watchers are
/// woken; the entries are used only while the subscription is up. A read that was under way
/// while any message arrived (`epoch` moved) is not kept, so a message that overtakes the reply
/// of the read it makes stale cannot leave that stale reply behind.
#[derive(Default)]
struct Live {
    epoch: u64,
    subscribed: bool,
    map: HashMap<String, (Snapshot, Instant)>,
}

impl Live {
    /// The subscription came up or went down: nothing kept so far can be trusted.
    fn reset(&mut self, subscribed: bool) {
        self.epoch += 1;
        self.subscribed = subscribed;
        self.map.clear();
    }

    /// A message about `id` arrived (or `None`: anything may have changed).
    fn forget(&mut self, id: Option<&str>) {
        self.epoch += 1;
        match id {
            Some(id) => {
                self.map.remove(id);
            }
            None => self.map.clear(),
        }
    }

    fn get(&self, id: &str) -> Option<Snapshot> {
        if !self.subscribed {
            return None;
        }
        self.map
            .get(id)
            .filter(|(_, at)| at.elapsed() < LIVE_KEEP)
            .map(|(s, _)| s.clone())
    }

    /// The epoch before a read, if its answer may be kept.
    fn epoch(&self) -> Option<u64> {
        self.subscribed.then_some(self.epoch)
    }

    /// Keeps a queued or running job's state read since `epoch`, if no message came meanwhile.
    fn put(&mut self, epoch: Option<u64>, snap: &Snapshot) {
        if !self.subscribed || epoch != Some(self.epoch) || snap.status.is_final() {
            return;
        }
        if self.map.len() >= LIVE_MAX {
            self.map.retain(|_, (_, at)| at.elapsed() < LIVE_KEEP);
            if self.map.len() >= LIVE_MAX {
                self.map.clear();
            }
        }
        self.map
            .insert(snap.id.clone(), (snap.clone(), Instant::now()));
    }
}

/// A worker's own blocking connection, made again after an error.
type SyncSlot = Option<redis::Connection>;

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
    deferred: AtomicU64,
    consumers_deleted: AtomicU64,
    /// The process's memory budget: a worker parses a stored request under a permit.
    budget: Arc<Budget>,
    /// Work prepared by this replica's handlers, for its own workers (newest last).
    local: Mutex<VecDeque<LocalWork>>,
    /// Final records received by pub/sub for local watchers.
    finals: Mutex<HashMap<String, Final>>,
    /// Non-final states for repeated reads ([`Live`]).
    live: Mutex<Live>,
    /// Local `?wait` / SSE watchers by job id.
    watchers: Mutex<HashMap<String, watch::Sender<u64>>>,
    /// Jobs running on this replica, so a `c:<id>` message cancels them.
    tokens: Mutex<HashMap<String, Cancel>>,
    progress_tx: mpsc::UnboundedSender<(String, Progress)>,
    threads: Mutex<Vec<std::thread::JoinHandle<()>>>,
    /// Plans running on this replica, its workers' and direct runs', at most `cfg.workers`
    /// ([`RedisStore::try_slot`]).
    slots: Mutex<usize>,
    slot_freed: Condvar,
    /// To this replica's direct-run threads, one per worker ([`RedisStore::run_direct`]).
    direct_tx: Mutex<std::sync::mpsc::Sender<DirectRun>>,
    /// `?wait` jobs this replica started at once, before the queue's answer.
    direct: AtomicU64,
    /// The store itself, for the threads of direct runs.
    me: Weak<RedisStore>,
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

/// A final record read back ([`RedisStore::record_bytes`]): the header parsed, the result kept as
/// its JSON ([`Output::Stored`]). A record without a newline is one JSON document (a header with
/// no result, or a record of an older replica with its result inside) and is parsed whole.
fn record_snapshot(id: &str, mut bytes: Vec<u8>) -> Result<Snapshot, serde_json::Error> {
    let Some(nl) = bytes.iter().position(|&b| b == b'\n') else {
        // A header with nothing after it (a job without a result) reads as such a record too.
        let r: Record = serde_json::from_slice(&bytes)?;
        let output = match (r.plan, r.comparison, r.mission) {
            (Some(p), _, _) => Some(Output::Plan(Arc::new(p))),
            (None, Some(c), _) => Some(Output::Comparison(Arc::new(c))),
            (None, None, Some(m)) => Some(Output::Mission(Arc::new(m))),
            _ => None,
        };
        let h = Header {
            kind: r.kind,
            status: r.status,
            progress: r.progress,
            error: r.error,
            scene: r.scene,
            result: None,
        };
        return Ok(header_snapshot(id, h, output));
    };
    let h: Header = serde_json::from_slice(&bytes[..nl])?;
    let output = h.result.map(|kind| {
        bytes.drain(..=nl);
        Output::Stored(Arc::new(StoredOutput { kind, json: bytes }))
    });
    Ok(header_snapshot(id, h, output))
}

/// `output` as the result part of its just-written `record` ([`RedisStore::record_bytes`]: the
/// JSON after the header's newline), so that a view of it splices those bytes in instead of
/// serializing the result again; `output` itself if it is stored already or the record has no
/// result part.
fn stored_copy(output: &Output, record: &[u8]) -> Output {
    if matches!(output, Output::Stored(_)) {
        return output.clone();
    }
    match record.iter().position(|&b| b == b'\n') {
        Some(at) => Output::Stored(Arc::new(StoredOutput {
            kind: output.kind(),
            json: record[at + 1..].to_vec(),
        })),
        None => output.clone(),
    }
}

fn header_snapshot(id: &str, h: Header, output: Option<Output>) -> Snapshot {
    Snapshot {
        id: id.to_string(),
        kind: h.kind,
        status: h.status,
        progress: h.progress,
        output,
        error: h.error,
        scene: h.scene.map(Arc::new),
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

/// The [`FINISH_LUA`] call for one record (`entry` empty: no stream entry to acknowledge;
/// `publish`: the record travels in the message when it is small enough). A record that does not
/// travel is written by a plain `SET NX` after the script, in one `MULTI`. The answer is the
/// script's either way: one integer, 1 if this call wrote the record.
fn finish_cmd(
    keys: &Keys,
    (ttl_s, now_ms): (u64, u64),
    (id, status): (&str, JobStatus),
    bytes: &[u8],
    entry: &str,
    publish: bool,
) -> redis::Pipeline {
    let inline = publish && bytes.len() <= INLINE_RECORD_BYTES;
    let mut p = redis::pipe();
    if !inline {
        p.atomic();
    }
    p.cmd("EVAL")
        .arg(FINISH_LUA)
        .arg(6)
        .arg(keys.result(id))
        .arg(&keys.results)
        .arg(&keys.sizes)
        .arg(&keys.bytes)
        .arg(keys.job(id))
        .arg(&keys.queue)
        .arg(if inline { bytes } else { &[][..] })
        .arg(ttl_s)
        .arg(now_ms)
        .arg(id)
        .arg(status.as_str())
        .arg(entry)
        .arg(GROUP)
        .arg(&keys.channel)
        .arg(if inline { "1" } else { "0" })
        .arg(bytes.len());
    if !inline {
        p.cmd("SET")
            .arg(keys.result(id))
            .arg(bytes)
            .arg("NX")
            .arg("EX")
            .arg(ttl_s)
            .ignore();
    }
    p
}

impl RedisStore {
    /// Connects lazily (an unreachable Redis at start is not an error: the store waits for it),
    /// starts the background tasks and the worker threads. Must run inside a tokio runtime.
    pub fn start(
        cfg: JobConfig,
        rcfg: RedisConfig,
        metrics: Arc<Metrics>,
        budget: Arc<Budget>,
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
        let (direct_tx, direct_rx) = std::sync::mpsc::channel::<DirectRun>();
        let direct_rx = Arc::new(Mutex::new(direct_rx));
        let host = std::env::var("HOSTNAME").unwrap_or_else(|_| "quayplan".into());
        let store = Arc::new_cyclic(|me| RedisStore {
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
            deferred: AtomicU64::new(0),
            consumers_deleted: AtomicU64::new(0),
            budget,
            local: Mutex::new(VecDeque::new()),
            finals: Mutex::new(HashMap::new()),
            live: Mutex::new(Live::default()),
            watchers: Mutex::new(HashMap::new()),
            tokens: Mutex::new(HashMap::new()),
            progress_tx,
            threads: Mutex::new(Vec::new()),
            slots: Mutex::new(0),
            slot_freed: Condvar::new(),
            direct_tx: Mutex::new(direct_tx),
            direct: AtomicU64::new(0),
            me: me.clone(),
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
            // Long-lived like the workers (a thread made per job would start on a cold heap).
            let (s, rx) = (store.clone(), direct_rx.clone());
            let h = std::thread::Builder::new()
                .name(format!("quayplan-redis-direct-{w}"))
                .spawn(move || s.direct_thread(&rx))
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
                if tick.is_multiple_of(CONSUMER_SWEEP_TICKS) {
                    self.sweep_consumers(&mut conn).await;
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

    /// Deletes the consumers of dead replicas ([`CONSUMERS_LUA`]).
    async fn sweep_consumers(&self, conn: &mut ConnectionManager) {
        let r: redis::RedisResult<u64> = redis::cmd("EVAL")
            .arg(CONSUMERS_LUA)
            .arg(1)
            .arg(&self.keys.queue)
            .arg(GROUP)
            .arg(self.lease.as_millis() as u64)
            .query_async(conn)
            .await;
        match r {
            Ok(0) => {}
            Ok(n) => {
                tracing::info!(consumers = n, "deleted the consumers of dead replicas");
                self.consumers_deleted.fetch_add(n, Ordering::Relaxed);
            }
            Err(e) => tracing::warn!(error = %e, "could not sweep the consumer group"),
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
                self.live_reset(true);
                // Anything missed while unsubscribed: let every watcher look again.
                self.wake_all();
                let mut msgs = ps.on_message();
                while let Some(m) = msgs.next().await {
                    self.on_event(m.get_payload_bytes());
                }
                self.live_reset(false);
                tracing::warn!("Redis subscription dropped; re-subscribing");
                self.reconnects.fetch_add(1, Ordering::Relaxed);
            }
            tokio::time::sleep(backoff).await;
            backoff = (backoff * 2).min(Duration::from_secs(2));
        }
    }

    fn on_event(&self, payload: &[u8]) {
        if let Some(rest) = payload.strip_prefix(b"r:")
            && let Some(colon) = rest.iter().position(|&b| b == b':')
        {
            let (id, record) = (String::from_utf8_lossy(&rest[..colon]), &rest[colon + 1..]);
            self.live_forget(&id);
            self.on_final(&id, record);
            return;
        }
        let s = String::from_utf8_lossy(payload);
        let (tag, id) = s.split_once(':').unwrap_or(("u", &s));
        // Before the watchers are woken: their re-read must reach Redis.
        self.live_forget(id);
        if tag == "c"
            && let Some(t) = self.tokens.lock().unwrap().get(id)
        {
            t.cancel();
        }
        if let Some(tx) = self.watchers.lock().unwrap().get(id) {
            tx.send_modify(|v| *v += 1);
        }
    }

    /// A job's final record, published by the replica that wrote it: kept a moment for this
    /// replica's watchers of the job (if it has any, and the budget has room), who are woken.
    fn on_final(&self, id: &str, record: &[u8]) {
        timing(id, "woken");
        // Another replica ran it: this one's prepared copy is not needed any more.
        let _ = self.take_local(id);
        let watched = self
            .watchers
            .lock()
            .unwrap()
            .get(id)
            .is_some_and(|tx| tx.receiver_count() > 0);
        if !watched {
            return;
        }
        // Kept already when this replica's worker stored it (`keep_final`); else parsed outside
        // the watchers' lock (a record that does not parse is read from Redis).
        let kept = self.finals.lock().unwrap().contains_key(id);
        if !kept
            && let Ok(hold) = self.budget.try_acquire(record.len().saturating_mul(2))
            && let Ok(snap) = record_snapshot(id, record.to_vec())
        {
            self.insert_final(id, snap, hold);
        }
        if let Some(tx) = self.watchers.lock().unwrap().get(id) {
            tx.send_modify(|v| *v += 1);
        }
    }

    fn insert_final(&self, id: &str, snap: Snapshot, hold: Permit) {
        let mut f = self.finals.lock().unwrap();
        f.retain(|_, f| f.at.elapsed() < FINAL_KEEP);
        if f.len() >= FINALS_MAX
            && let Some(oldest) = f.iter().min_by_key(|(_, f)| f.at).map(|(k, _)| k.clone())
        {
            f.remove(&oldest);
        }
        f.insert(
            id.to_string(),
            Final {
                snap,
                at: Instant::now(),
                _hold: hold,
            },
        );
    }

    /// A final record this replica's worker has just stored (`len` bytes as JSON): kept for its
    /// local watchers, if it has any, who are woken at once.
    fn keep_final(&self, id: &str, len: usize, snap: impl FnOnce() -> Snapshot) {
        let watched = self
            .watchers
            .lock()
            .unwrap()
            .get(id)
            .is_some_and(|tx| tx.receiver_count() > 0);
        if !watched {
            return;
        }
        if let Ok(hold) = self.budget.try_acquire(len) {
            self.insert_final(id, snap(), hold);
            timing(id, "woken");
        }
        if let Some(tx) = self.watchers.lock().unwrap().get(id) {
            tx.send_modify(|v| *v += 1);
        }
    }

    fn live_reset(&self, subscribed: bool) {
        self.live.lock().unwrap().reset(subscribed);
    }

    fn live_forget(&self, id: &str) {
        self.live.lock().unwrap().forget(Some(id));
    }

    fn wake_all(&self) {
        self.live.lock().unwrap().forget(None);
        let mut w = self.watchers.lock().unwrap();
        w.retain(|_, tx| tx.receiver_count() > 0);
        for tx in w.values() {
            tx.send_modify(|v| *v += 1);
        }
    }

    /// Writes progress reports, keeping only the newest per job when they pile up.
    async fn progress_loop(self: Arc<Self>, mut rx: mpsc::UnboundedReceiver<(String, Progress)>) {
        while let Some((id, p)) = rx.recv().await {
            let mut latest = HashMap::from([(id, p)]);
            while let Ok((id, p)) = rx.try_recv() {
                latest.insert(id, p);
            }
            let mut conn = self.conn();
            let batch = tokio::time::Instant::now();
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
            // At most one write per job per PROGRESS_EVERY: what comes meanwhile is folded into
            // the next batch (newest per job). Every write is fsynced when the AOF says
            // `always`, and every write wakes each watcher's re-read.
            tokio::time::sleep_until(batch + PROGRESS_EVERY).await;
        }
    }

    /// A final record that came by pub/sub a moment ago (final records never change).
    fn cached_final(&self, id: &str) -> Option<Snapshot> {
        let f = self.finals.lock().unwrap();
        f.get(id)
            .filter(|f| f.at.elapsed() < FINAL_KEEP)
            .map(|f| f.snap.clone())
    }

    async fn fetch_async(&self, id: &str) -> Result<Option<Snapshot>, Unavailable> {
        self.fetch_from(id, true).await
    }

    /// The job's snapshot; `live`: a queued or running state kept from an earlier read may
    /// answer ([`Live`]), else Redis is read.
    async fn fetch_from(&self, id: &str, live: bool) -> Result<Option<Snapshot>, Unavailable> {
        if let Some(s) = self.cached_final(id) {
            return Ok(Some(s));
        }
        if !self.up.load(Ordering::SeqCst) {
            return Err(Unavailable);
        }
        if live && let Some(s) = self.live.lock().unwrap().get(id) {
            return Ok(Some(s));
        }
        let epoch = self.live.lock().unwrap().epoch();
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
            return match record_snapshot(id, bytes) {
                Ok(snap) => Ok(Some(snap)),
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
            let snap = Snapshot {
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
            };
            self.live.lock().unwrap().put(epoch, &snap);
            return Ok(Some(snap));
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

    /// The final record as stored.
    /// A final record: its header as JSON, and, when the job produced a result, a newline and the
    /// result's JSON (compact JSON has no raw newline, so the first one ends the header). Readers
    /// parse the header only ([`record_snapshot`]).
    fn record_bytes(
        kind: JobKind,
        status: JobStatus,
        progress: &Progress,
        output: Option<&Output>,
        error: Option<&Problem>,
        scene: Option<&Scene>,
    ) -> redis::RedisResult<Vec<u8>> {
        let fail = |e: serde_json::Error| {
            redis::RedisError::from((redis::ErrorKind::Client, "serialize", e.to_string()))
        };
        let result = match output {
            Some(Output::Plan(p)) => Some((JobKind::Plan, serde_json::to_vec(&**p))),
            Some(Output::Comparison(c)) => Some((JobKind::Comparison, serde_json::to_vec(&**c))),
            Some(Output::Mission(m)) => Some((JobKind::Mission, serde_json::to_vec(&**m))),
            Some(Output::Stored(j)) => Some((j.kind, Ok(j.json.clone()))),
            None => None,
        };
        let header = HeaderRef {
            kind,
            status,
            progress,
            error,
            scene: if status == JobStatus::Succeeded {
                scene
            } else {
                None
            },
            result: result.as_ref().map(|(k, _)| *k),
        };
        let mut bytes = serde_json::to_vec(&header).map_err(fail)?;
        if let Some((_, json)) = result {
            bytes.push(b'\n');
            bytes.extend_from_slice(&json.map_err(fail)?);
        }
        Ok(bytes)
    }

    /// [`finish_cmd`] with this store's keys, TTL and clock.
    fn finish_cmd(
        &self,
        id: &str,
        status: JobStatus,
        bytes: &[u8],
        entry: &str,
        publish: bool,
    ) -> redis::Pipeline {
        finish_cmd(
            &self.keys,
            (self.result_ttl_s(), now_ms()),
            (id, status),
            bytes,
            entry,
            publish,
        )
    }

    fn stored_progress(p: Option<String>) -> Progress {
        p.and_then(|p| serde_json::from_str(&p).ok())
            .unwrap_or_else(queued_progress)
    }

    /// Writes the final record once (`SET NX`) from an async caller (a cancel of a queued job);
    /// true if this call wrote it.
    async fn finish(
        &self,
        conn: &mut ConnectionManager,
        id: &str,
        kind: JobKind,
        status: JobStatus,
    ) -> redis::RedisResult<bool> {
        // Keep the stage it reached, as the memory store does.
        let p: Option<String> = redis::cmd("HGET")
            .arg(self.keys.job(id))
            .arg("progress")
            .query_async(conn)
            .await?;
        let bytes = Self::record_bytes(kind, status, &Self::stored_progress(p), None, None, None)?;
        let (written,): (i64,) = self
            .finish_cmd(id, status, &bytes, "", true)
            .query_async(conn)
            .await?;
        if written == 1 {
            self.metrics.job_finished(kind, status);
        }
        Ok(written == 1)
    }

    /// Runs `f` on the worker's own connection, connecting first if needed; a broken connection
    /// is dropped so that the next call makes a new one.
    fn sync_call<T>(
        &self,
        slot: &mut SyncSlot,
        f: impl FnOnce(&mut redis::Connection) -> redis::RedisResult<T>,
    ) -> redis::RedisResult<T> {
        let conn = match slot {
            Some(c) => c,
            None => {
                let c = self
                    .client
                    .get_connection_with_timeout(Duration::from_millis(500))?;
                // Longer than a blocking read of the queue.
                c.set_read_timeout(Some(
                    Duration::from_millis(BLOCK_MS) + Duration::from_secs(2),
                ))?;
                c.set_write_timeout(Some(Duration::from_secs(2)))?;
                slot.insert(c)
            }
        };
        let r = f(conn);
        if let Err(e) = &r
            && (e.is_io_error()
                || e.is_timeout()
                || e.is_connection_dropped()
                || e.is_unrecoverable_error())
        {
            *slot = None;
        }
        r
    }

    fn ensure_group_sync(&self, slot: &mut SyncSlot) {
        let r: redis::RedisResult<Value> = self.sync_call(slot, |c| {
            redis::cmd("XGROUP")
                .arg("CREATE")
                .arg(&self.keys.queue)
                .arg(GROUP)
                .arg("0")
                .arg("MKSTREAM")
                .query(c)
        });
        if let Err(e) = r
            && e.code() != Some("BUSYGROUP")
        {
            tracing::warn!(error = %e, "could not create the Redis consumer group");
        }
    }

    /// Writes the final record and acknowledges the entry in one step (the worker's side); true if
    /// this call wrote the record.
    fn finish_sync(
        &self,
        slot: &mut SyncSlot,
        entry: &str,
        (id, kind): (&str, JobKind),
        status: JobStatus,
        (output, error, scene): (Option<&Output>, Option<&Problem>, Option<&Scene>),
        publish: bool,
    ) -> redis::RedisResult<bool> {
        let progress = if status == JobStatus::Succeeded {
            done_progress()
        } else {
            let p: Option<String> = self.sync_call(slot, |c| {
                redis::cmd("HGET")
                    .arg(self.keys.job(id))
                    .arg("progress")
                    .query(c)
            })?;
            Self::stored_progress(p)
        };
        let bytes = Self::record_bytes(kind, status, &progress, output, error, scene)?;
        let len = bytes.len();
        timing(id, "serialized");
        let cmd = self.finish_cmd(id, status, &bytes, entry, publish);
        let (written,): (i64,) = self.sync_call(slot, |c| cmd.query(c))?;
        timing(id, "evaled");
        if written == 1 {
            self.metrics.job_finished(kind, status);
            // This replica's own watchers answer from the record as it is in memory here (the
            // one just stored), without parsing the copy that comes back by pub/sub. The result
            // is kept as the JSON just written, so the view they send splices it in instead of
            // serializing the result a second time (as the memory store's view does once).
            let snap = || Snapshot {
                id: id.to_string(),
                kind,
                status,
                progress,
                output: output.map(|o| stored_copy(o, &bytes)),
                error: error.cloned(),
                scene: scene
                    .filter(|_| status == JobStatus::Succeeded)
                    .map(|s| Arc::new(s.clone())),
            };
            self.keep_final(id, len, snap);
        }
        Ok(written == 1)
    }

    fn ack_sync(&self, slot: &mut SyncSlot, entry: &str) -> redis::RedisResult<()> {
        self.sync_call(slot, |c| {
            redis::pipe()
                .cmd("XACK")
                .arg(&self.keys.queue)
                .arg(GROUP)
                .arg(entry)
                .ignore()
                .cmd("XDEL")
                .arg(&self.keys.queue)
                .arg(entry)
                .ignore()
                .query::<()>(c)
        })
    }

    /// Gives a job this worker took back to the queue at once (this replica is shutting down, or
    /// has no memory for it now): a new entry, the attempt not counted (`counted`: the start
    /// script counted it, so it is taken back).
    fn hand_back(&self, slot: &mut SyncSlot, entry: &str, id: &str, counted: bool) -> bool {
        let r: redis::RedisResult<()> = self.sync_call(slot, |c| {
            redis::pipe()
                .atomic()
                .cmd("XADD")
                .arg(&self.keys.queue)
                .arg("*")
                .arg("id")
                .arg(id)
                .ignore()
                .cmd("HINCRBY")
                .arg(self.keys.job(id))
                .arg("attempts")
                .arg(if counted { -1 } else { 0 })
                .ignore()
                .cmd("HSET")
                .arg(self.keys.job(id))
                .arg("status")
                .arg("queued")
                .ignore()
                .cmd("XACK")
                .arg(&self.keys.queue)
                .arg(GROUP)
                .arg(entry)
                .ignore()
                .cmd("XDEL")
                .arg(&self.keys.queue)
                .arg(entry)
                .ignore()
                .cmd("PUBLISH")
                .arg(&self.keys.channel)
                .arg(format!("u:{id}"))
                .ignore()
                .query(c)
        });
        r.is_ok()
    }

    /// A job whose lease expired (looked for at most every [`CLAIM_EVERY`]), else a new one
    /// (blocking up to a second).
    fn next_entry(
        &self,
        slot: &mut SyncSlot,
        consumer: &str,
        last_claim: &mut Instant,
    ) -> redis::RedisResult<Option<(Entry, bool)>> {
        let mut found = Vec::new();
        if last_claim.elapsed() >= CLAIM_EVERY {
            *last_claim = Instant::now();
            let claimed: Value = self.sync_call(slot, |c| {
                redis::cmd("XAUTOCLAIM")
                    .arg(&self.keys.queue)
                    .arg(GROUP)
                    .arg(consumer)
                    .arg(self.lease.as_millis() as u64)
                    .arg("0-0")
                    .arg("COUNT")
                    .arg(1)
                    .query(c)
            })?;
            if let Value::Array(parts) = &claimed
                && let Some(list) = parts.get(1)
            {
                entries(list, &mut found);
            }
            if let Some(e) = found.pop() {
                self.claims.fetch_add(1, Ordering::Relaxed);
                return Ok(Some((e, true)));
            }
        }
        let read: Value = self.sync_call(slot, |c| {
            redis::cmd("XREADGROUP")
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
                .query(c)
        })?;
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
        // As the memory store's workers: planning yields the cores to the async threads (probes,
        // small requests) when they need them.
        budget::lower_thread_priority();
        let consumer = format!("{}-w{n}", self.consumer);
        let mut slot: SyncSlot = None;
        let mut backoff = Duration::from_millis(50);
        let mut last_claim = Instant::now() - CLAIM_EVERY;
        while !self.draining.load(Ordering::SeqCst) {
            if !self.up.load(Ordering::SeqCst) {
                std::thread::sleep(PING_EVERY);
                continue;
            }
            match self.next_entry(&mut slot, &consumer, &mut last_claim) {
                Ok(Some((entry, claimed))) => {
                    backoff = Duration::from_millis(50);
                    if claimed {
                        tracing::warn!(job = %entry.1, "lease expired: taking the job over");
                    }
                    timing(&entry.1, "taken");
                    let mut plan = self.take_slot();
                    self.run_entry(&mut slot, entry, &mut plan);
                }
                Ok(None) => backoff = Duration::from_millis(50),
                Err(e) => {
                    if e.code() == Some("NOGROUP") {
                        self.ensure_group_sync(&mut slot);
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
        slot: &mut SyncSlot,
        entry: &str,
        job: (&str, JobKind),
        status: JobStatus,
        output: Option<&Output>,
        error: Option<&Problem>,
        scene: Option<&Scene>,
    ) {
        self.finish_publishing(slot, entry, job, status, (output, error, scene), true);
    }

    /// [`Self::finish_retrying`], saying whether the record may travel in the pub/sub message.
    fn finish_publishing(
        &self,
        slot: &mut SyncSlot,
        entry: &str,
        job: (&str, JobKind),
        status: JobStatus,
        (output, error, scene): (Option<&Output>, Option<&Problem>, Option<&Scene>),
        publish: bool,
    ) {
        let until = Instant::now() + self.lease;
        let mut wait = Duration::from_millis(50);
        loop {
            match self.finish_sync(slot, entry, job, status, (output, error, scene), publish) {
                Ok(_) => return,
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

    /// This replica's prepared work for `id`, if its handler queued the job (dropping stale ones).
    fn take_local(&self, id: &str) -> Option<LocalWork> {
        let mut l = self.local.lock().unwrap();
        l.retain(|w| w.at.elapsed() < LOCAL_KEEP);
        let i = l.iter().position(|w| w.id == id)?;
        l.remove(i)
    }

    /// A permit for parsing and preparing a stored request of `len` bytes (its peak); `Err(true)`
    /// if it could never fit.
    fn parse_permit(&self, len: usize) -> Result<Permit, bool> {
        self.budget
            .try_acquire(len.saturating_mul(budget::PARSE_FACTOR))
            .map_err(|e| e.never)
    }

    /// The [`START_LUA`] call for a job.
    fn start_cmd(&self, id: &str, want_request: bool) -> redis::Cmd {
        let mut c = redis::cmd("EVAL");
        c.arg(START_LUA)
            .arg(3)
            .arg(self.keys.job(id))
            .arg(self.keys.result(id))
            .arg(self.keys.cancel(id))
            .arg(id)
            .arg(MAX_ATTEMPTS)
            .arg(if want_request { "1" } else { "0" })
            .arg(&self.keys.channel);
        c
    }

    /// What [`START_LUA`] answered decides whether the job runs (or its result is stored): the
    /// job's kind if so; otherwise the entry is dealt with here (acknowledged when there is
    /// nothing to run, failed as "worker lost" after its attempts, finished as cancelled).
    fn gate(&self, slot: &mut SyncSlot, entry: &str, id: &str, start: &Start) -> Option<JobKind> {
        let (run, kind, _, attempts, cancelled) = start;
        let (1, Some(kind)) = (*run, parse_kind(kind)) else {
            // Finished already (its worker died between the result and the ack), cancelled while
            // queued, or expired: nothing to run.
            let _ = self.ack_sync(slot, entry);
            return None;
        };
        let job = (id, kind);
        if *attempts > MAX_ATTEMPTS {
            self.lost.fetch_add(1, Ordering::Relaxed);
            tracing::error!(job = %id, "job lost its worker {MAX_ATTEMPTS} times: failing it");
            let p = worker_lost_problem();
            self.finish_retrying(slot, entry, job, JobStatus::Failed, None, Some(&p), None);
            return None;
        }
        if *cancelled == 1 {
            self.finish_retrying(slot, entry, job, JobStatus::Cancelled, None, None, None);
            return None;
        }
        Some(kind)
    }

    /// Runs one entry. A job this replica's handler queued (its prepared work kept here) starts
    /// at once: its start script is sent before the plan and its answer read after it, so that
    /// round trip (and its fsync) is not on the job's path; the answer still decides whether the
    /// result is stored (a job cancelled meanwhile has its final record already, which the
    /// result script never overwrites). A job from elsewhere is read by the start script first.
    fn run_entry(&self, slot: &mut SyncSlot, (entry, id): Entry, plan: &mut SlotHeld<'_>) {
        let local = self.take_local(&id);
        let (kind, request) = match &local {
            Some(l) => (l.work_kind(), Vec::new()),
            None => {
                let start: Start = match self
                    .sync_call(slot, |c| self.start_cmd(&id, true).query(c))
                {
                    Ok(p) => p,
                    Err(e) => {
                        // Unreadable now: the entry stays pending and is claimed after the lease.
                        tracing::warn!(job = %id, error = %e, "could not read the job; it is retried after the lease");
                        return;
                    }
                };
                timing(&id, "started");
                let Some(kind) = self.gate(slot, &entry, &id, &start) else {
                    return;
                };
                (kind, start.2)
            }
        };
        let job = (id.as_str(), kind);
        // The input's memory: this replica's handler holds it for its own job; a stored request
        // is parsed and prepared under a permit of its own, and handed back to the queue when
        // the budget is spent now.
        let (local_work, mut hold) = match local {
            Some(l) => (Some(l.work), l.hold),
            None => match self.parse_permit(request.len()) {
                Ok(p) => (None, Some(p)),
                Err(false) => {
                    self.defer(slot, &entry, &id, true);
                    return;
                }
                Err(true) => {
                    let p = Problem::new(
                        StatusCode::SERVICE_UNAVAILABLE,
                        "memory-budget",
                        "The job does not fit this replica's memory budget",
                        format!(
                            "parsing the stored request of {} bytes needs more than this replica's whole memory budget",
                            request.len()
                        ),
                    );
                    self.finish_retrying(
                        slot,
                        &entry,
                        job,
                        JobStatus::Failed,
                        None,
                        Some(&p),
                        None,
                    );
                    return;
                }
            },
        };
        let is_local = local_work.is_some();
        let token = Cancel::new();
        self.tokens
            .lock()
            .unwrap()
            .insert(id.clone(), token.clone());
        self.running.fetch_add(1, Ordering::SeqCst);
        let deadline = token.and_deadline(Instant::now() + self.cfg.job_timeout);
        let mut scene: Option<Scene> = None;
        // Whether the start script of a local job was sent and its answer is still to be read.
        let mut start_sent = false;
        let prepared = match local_work {
            Some(w) => Ok(Ok(w)),
            None => catch_unwind(AssertUnwindSafe(|| prepare(kind, &request))),
        };
        let result = match prepared {
            Ok(Ok(work)) => {
                let need = work_input_bytes(&work).saturating_add(request.len());
                if let Some(h) = hold.as_mut()
                    && h.bytes() < need
                    && h.resize(need).is_err()
                {
                    drop(work);
                    self.tokens.lock().unwrap().remove(&id);
                    self.running.fetch_sub(1, Ordering::SeqCst);
                    // A local job's attempt was not counted yet (its start is not sent).
                    self.defer(slot, &entry, &id, !is_local);
                    return;
                }
                if is_local {
                    let packed = self.start_cmd(&id, false).get_packed_command();
                    if let Err(e) = self.sync_call(slot, |c| c.send_packed_command(&packed)) {
                        drop(work);
                        self.tokens.lock().unwrap().remove(&id);
                        self.running.fetch_sub(1, Ordering::SeqCst);
                        tracing::warn!(job = %id, error = %e, "could not start the job; it is retried after the lease");
                        return;
                    }
                    start_sent = true;
                    timing(&id, "started");
                }
                timing(&id, "prepared");
                scene = Some(match &work {
                    Work::Plan(p) => p.scene.clone(),
                    Work::Comparison(c) => c.scene.clone(),
                    Work::Mission(m) => m.scene().clone(),
                });
                let tx = self.progress_tx.clone();
                let progress = |stage: Stage, fraction: f64| {
                    let _ = tx.send((id.clone(), Progress { stage, fraction }));
                };
                catch_unwind(AssertUnwindSafe(|| {
                    run_work(&work, &progress, &self.metrics, &deadline)
                }))
            }
            Ok(Err(e)) => Ok(Err(e)),
            Err(panic) => Err(panic),
        };
        timing(&id, "computed");
        // The plan is done: its slot is free before its client is answered.
        plan.release();
        // The local job's start answer, before anything else is sent on this connection.
        let start: Option<redis::RedisResult<Start>> = start_sent.then(|| {
            self.sync_call(slot, |c| c.recv_response())
                .and_then(|v| redis::from_redis_value(v).map_err(Into::into))
        });
        self.tokens.lock().unwrap().remove(&id);
        self.running.fetch_sub(1, Ordering::SeqCst);
        match &start {
            Some(Ok(s)) => {
                timing(&id, "start-answered");
                if self.gate(slot, &entry, &id, s).is_none() {
                    return;
                }
            }
            // Not known whether it counted: the result is stored anyway (written once, never
            // overwritten, and the same on a re-run).
            Some(Err(e)) => {
                tracing::warn!(job = %id, error = %e, "no answer to the job's start; storing its result")
            }
            None => {}
        }
        let counted = !matches!(start, Some(Err(_)));
        self.store_result(slot, &entry, job, result, scene.as_ref(), counted, true);
        drop(hold);
        self.metrics.set_queue(self.queued(), self.running());
    }

    /// Stores what a run of a job came to: its final record, or, for a run stopped by this
    /// replica's shutdown (not by a client), the job handed back to the queue (`counted`: its
    /// attempt was counted, so it is taken back). `publish`: the record may travel in the
    /// pub/sub message ([`FINISH_LUA`]).
    #[allow(clippy::too_many_arguments)]
    fn store_result(
        &self,
        slot: &mut SyncSlot,
        entry: &str,
        job: (&str, JobKind),
        result: std::thread::Result<Result<Output, PlanError>>,
        scene: Option<&Scene>,
        counted: bool,
        publish: bool,
    ) {
        let id = job.0;
        let (status, output, error) = outcome(id, result);
        if status == JobStatus::Cancelled && self.draining.load(Ordering::SeqCst) {
            let user: bool = self
                .sync_call(slot, |c| {
                    redis::cmd("EXISTS").arg(self.keys.cancel(id)).query(c)
                })
                .unwrap_or(false);
            if !user {
                // Stopped by this replica's shutdown, not by a client: hand the job back at once
                // (a shutdown is not a lost worker).
                if self.hand_back(slot, entry, id, counted) {
                    self.requeued.fetch_add(1, Ordering::Relaxed);
                }
                return;
            }
        }
        self.finish_publishing(
            slot,
            entry,
            job,
            status,
            (output.as_ref(), error.as_ref(), scene),
            publish,
        );
        timing(id, "stored");
    }

    /// No memory for the job now: back to the queue, and a pause before this worker reads again
    /// (another replica, or this one a moment later, takes it).
    fn defer(&self, slot: &mut SyncSlot, entry: &str, id: &str, counted: bool) {
        tracing::warn!(job = %id, "memory budget spent: handing the job back to the queue");
        if self.hand_back(slot, entry, id, counted) {
            self.deferred.fetch_add(1, Ordering::Relaxed);
        }
        std::thread::sleep(BUSY_PAUSE);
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
        timing(&id, "accepted");
        let key = job.idempotency_key.unwrap_or_default();
        // A client waits and a worker slot of this replica is free: the plan starts now, beside
        // the submit script, whose round trip (and fsync) is then off the client's path. The
        // script delivers the entry to this replica's direct consumer in the same step, or
        // answers that it did not (a job was waiting, the queue is full, the key is known).
        let direct = match (job.wait && self.try_slot(), self.me.upgrade()) {
            (true, Some(me)) => {
                let token = Cancel::new();
                let (tx, rx) = std::sync::mpsc::channel();
                let run = (id.clone(), job.work, job.hold, token.clone(), rx);
                if self.direct_tx.lock().unwrap().send(run).is_err() {
                    // The direct threads have stopped: this replica is shutting down.
                    self.free_slot();
                    return Err(SubmitError::ShuttingDown);
                }
                Some((me, token, tx))
            }
            (slot, _) => {
                if slot {
                    self.free_slot();
                }
                // Kept for this replica's own worker, before the entry exists (the worker may
                // take it before the script's answer is back here).
                if job
                    .hold
                    .as_ref()
                    .is_none_or(|h| h.bytes() <= LOCAL_MAX_BYTES)
                {
                    let mut l = self.local.lock().unwrap();
                    l.retain(|w| w.at.elapsed() < LOCAL_KEEP);
                    while l.len() >= self.cfg.workers.max(1) * 2 {
                        l.pop_front();
                    }
                    l.push_back(LocalWork {
                        id: id.clone(),
                        work: job.work,
                        hold: job.hold,
                        at: Instant::now(),
                    });
                }
                None
            }
        };
        let mut cmd = redis::cmd("EVAL");
        cmd.arg(SUBMIT_LUA)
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
            .arg(match direct {
                Some(_) => self.direct_consumer(),
                None => String::new(),
            });
        type Answer = redis::RedisResult<(i64, String, String)>;
        let r: Answer = match direct {
            Some((me, token, tx)) => {
                // In a task of its own, so that the direct run learns the answer even if this
                // request is dropped meanwhile (its client gone): had the entry been delivered
                // to this replica with nobody told, it would wait for the lease.
                let run = id.clone();
                let task = self.rt.spawn(async move {
                    let mut conn = me.conn();
                    let r: Answer = cmd.query_async(&mut conn).await;
                    if let Ok((3, _, entry)) = &r {
                        // Cancellable by a client from now on (nobody knew the id before).
                        me.tokens.lock().unwrap().insert(run, token);
                        me.direct.fetch_add(1, Ordering::Relaxed);
                        let _ = tx.send(Some(entry.clone()));
                    } else {
                        // Not this replica's to run: the direct run stops. A worker takes the
                        // entry if it was queued, and parses the stored request.
                        token.cancel();
                        let _ = tx.send(None);
                    }
                    r
                });
                task.await.unwrap_or_else(|_| {
                    Err(redis::RedisError::from((
                        redis::ErrorKind::Client,
                        "the submit task did not finish",
                    )))
                })
            }
            None => {
                let mut conn = self.conn();
                let r: Answer = cmd.query_async(&mut conn).await;
                if !matches!(r, Ok((1, _, _))) {
                    // Not queued, or an existing job answered: no worker will ask for it.
                    let _ = self.take_local(&id);
                }
                r
            }
        };
        match r {
            Ok((0, _, _)) => Err(SubmitError::QueueFull),
            Ok((3, id, _)) => {
                timing(&id, "queued");
                Ok(id)
            }
            Ok((_, id, _)) => {
                timing(&id, "queued");
                self.waiting.fetch_add(1, Ordering::Relaxed);
                Ok(id)
            }
            Err(e) => {
                tracing::warn!(error = %e, "could not queue the job on Redis");
                Err(SubmitError::Unavailable)
            }
        }
    }

    /// The consumer that direct runs of this replica take their entries as.
    fn direct_consumer(&self) -> String {
        format!("{}-d", self.consumer)
    }

    /// A worker slot for a direct run, if one is free now.
    fn try_slot(&self) -> bool {
        let mut n = self.slots.lock().unwrap();
        if *n < self.cfg.workers.max(1) {
            *n += 1;
            true
        } else {
            false
        }
    }

    /// A worker slot for an entry a worker took: waits while direct runs hold them all (at most
    /// one plan's time; the entry stays this worker's meanwhile). Held until released or dropped.
    fn take_slot(&self) -> SlotHeld<'_> {
        let mut n = self.slots.lock().unwrap();
        while *n >= self.cfg.workers.max(1) {
            n = self.slot_freed.wait(n).unwrap();
        }
        *n += 1;
        SlotHeld(Some(self))
    }

    fn free_slot(&self) {
        let mut n = self.slots.lock().unwrap();
        *n = n.saturating_sub(1);
        self.slot_freed.notify_one();
    }

    /// A direct run ([`Self::enqueue_async`]): plans at once on the slot taken for it, then, once
    /// the submit script said the entry is this replica's (`Some(entry)`), stores the result as
    /// a worker would. The job hash was made with its first attempt counted and the job marked
    /// running, so there is no start script. Progress is written only once the job exists. The
    /// replica's own watchers are answered from memory ([`Self::finish_sync`]), so the record is
    /// not published inline: a watcher elsewhere reads it on the `u:` message.
    /// A direct-run thread: runs what [`Self::enqueue_async`] hands it, until the replica drains.
    fn direct_thread(&self, rx: &Mutex<std::sync::mpsc::Receiver<DirectRun>>) {
        budget::lower_thread_priority();
        let mut slot: SyncSlot = None;
        loop {
            let next = rx.lock().unwrap().recv_timeout(PING_EVERY);
            match next {
                Ok(run) => self.run_direct(&mut slot, run),
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                    if self.draining.load(Ordering::SeqCst) && self.running() == 0 {
                        return;
                    }
                }
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => return,
            }
        }
    }

    fn run_direct(&self, slot: &mut SyncSlot, (id, work, hold, token, entry): DirectRun) {
        let kind = LocalWork::kind_of(&work);
        self.running.fetch_add(1, Ordering::SeqCst);
        let deadline = token.and_deadline(Instant::now() + self.cfg.job_timeout);
        timing(&id, "started");
        timing(&id, "prepared");
        let scene = match &work {
            Work::Plan(p) => p.scene.clone(),
            Work::Comparison(c) => c.scene.clone(),
            Work::Mission(m) => m.scene().clone(),
        };
        // The entry, once the submit script answered (before the plan ends, nearly always).
        let mut known: Option<Option<String>> = None;
        let tx = self.progress_tx.clone();
        let result = {
            let known = std::cell::RefCell::new(&mut known);
            let progress = |stage: Stage, fraction: f64| {
                let mut k = known.borrow_mut();
                if k.is_none() {
                    match entry.try_recv() {
                        Ok(e) => **k = Some(e),
                        Err(_) => return,
                    }
                }
                if matches!(**k, Some(Some(_))) {
                    let _ = tx.send((id.clone(), Progress { stage, fraction }));
                }
            };
            catch_unwind(AssertUnwindSafe(|| {
                run_work(&work, &progress, &self.metrics, &deadline)
            }))
        };
        timing(&id, "computed");
        drop(work);
        // The plan is done: its slot is free before its waiting client is answered, so that
        // client's next job can run at once too.
        self.running.fetch_sub(1, Ordering::SeqCst);
        self.free_slot();
        let entry = known.unwrap_or_else(|| entry.recv().ok().flatten());
        if let Some(entry) = entry {
            self.tokens.lock().unwrap().remove(&id);
            self.store_result(slot, &entry, (&id, kind), result, Some(&scene), true, false);
        }
        drop(hold);
        self.metrics.set_queue(self.queued(), self.running());
    }

    async fn cancel_async(
        &self,
        id: &str,
    ) -> Result<Option<Result<Snapshot, JobStatus>>, Unavailable> {
        // Read from Redis itself: whether the job is still queued decides what is written.
        let Some(snap) = self.fetch_from(id, false).await? else {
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
            self.finish(&mut conn, id, snap.kind, JobStatus::Cancelled)
                .await
                .map_err(|_| Unavailable)?;
            return match self.fetch_from(id, false).await? {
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

/// The memory a prepared job's input holds (as the handler counts it; the default scene's own
/// share is counted too, a slight over-estimate).
fn work_input_bytes(work: &Work) -> usize {
    match work {
        Work::Plan(p) => budget::job_input_bytes(Some(&p.scene), 1),
        Work::Comparison(c) => budget::job_input_bytes(Some(&c.scene), c.runs.len()),
        Work::Mission(m) => budget::job_input_bytes(Some(m.scene()), budget::MISSION_RUNS),
    }
}

/// A step of a job on its way through the store, for the per-step latency figures of
/// BENCHMARKS.md (`RUST_LOG=quayplan::store::timing=debug`): wall-clock microseconds, so that
/// steps logged by different threads line up.
fn timing(id: &str, step: &'static str) {
    tracing::debug!(target: "quayplan::store::timing", job = %id, step, t_us = now_us());
}

fn now_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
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
        o += &g(
            "quayplan_store_deferred_total",
            "Jobs this replica's workers handed back to the queue for want of memory budget.",
            "counter",
            self.deferred.load(Ordering::Relaxed),
        );
        o += &g(
            "quayplan_store_consumers_deleted_total",
            "Consumers of dead replicas this replica deleted from the group.",
            "counter",
            self.consumers_deleted.load(Ordering::Relaxed),
        );
        o += &g(
            "quayplan_store_direct_total",
            "?wait jobs this replica started at once on an idle worker slot, before the queue answered.",
            "counter",
            self.direct.load(Ordering::Relaxed),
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

    fn live_snap(id: &str, status: JobStatus) -> Snapshot {
        Snapshot {
            id: id.to_string(),
            kind: JobKind::Plan,
            status,
            progress: queued_progress(),
            output: None,
            error: None,
            scene: None,
        }
    }

    #[test]
    fn a_kept_state_answers_only_until_a_message_about_it() {
        let mut l = Live::default();
        // Not subscribed: nothing is kept.
        let e = l.epoch();
        l.put(e, &live_snap("a", JobStatus::Queued));
        assert!(l.get("a").is_none());
        l.reset(true);
        // A read with no message meanwhile is kept and answers again.
        let e = l.epoch();
        l.put(e, &live_snap("a", JobStatus::Queued));
        assert_eq!(l.get("a").unwrap().status, JobStatus::Queued);
        // A message about the job drops it; one about another job does not.
        let e = l.epoch();
        l.put(e, &live_snap("b", JobStatus::Running));
        l.forget(Some("a"));
        assert!(l.get("a").is_none());
        assert!(l.get("b").is_some());
        // A read during which any message arrived is not kept (the message may be about a
        // change the read's answer predates).
        let e = l.epoch();
        l.forget(Some("c"));
        l.put(e, &live_snap("a", JobStatus::Queued));
        assert!(l.get("a").is_none());
        // Final states are never kept here; a lost subscription drops everything.
        let e = l.epoch();
        l.put(e, &live_snap("d", JobStatus::Succeeded));
        assert!(l.get("d").is_none());
        l.reset(false);
        assert!(l.get("b").is_none());
        let e = l.epoch();
        l.put(e, &live_snap("b", JobStatus::Running));
        assert!(l.get("b").is_none());
    }

    #[test]
    fn a_record_round_trips_to_the_same_snapshot() {
        let p = Progress {
            stage: Stage::Done,
            fraction: 1.0,
        };
        let err = worker_lost_problem();
        let bytes =
            RedisStore::record_bytes(JobKind::Plan, JobStatus::Failed, &p, None, Some(&err), None)
                .unwrap();
        // No result: the header alone, one JSON document.
        assert!(!bytes.contains(&b'\n'));
        let s = record_snapshot("x", bytes).unwrap();
        assert_eq!(s.status, JobStatus::Failed);
        assert_eq!(s.error.unwrap().type_uri, err.type_uri);
        assert!(s.output.is_none());
    }

    fn uqp_plan() -> PlanResult {
        let req: PlanRequest = serde_json::from_str(r#"{"method":"uqp","simulate":true}"#).unwrap();
        pipeline::plan(&req, &|_, _| {}, &Cancel::new()).unwrap()
    }

    #[test]
    fn a_stored_plan_stays_its_json_and_parses_back_to_the_same_plan() {
        let plan = uqp_plan();
        let output = Output::Plan(Arc::new(plan.clone()));
        let bytes = RedisStore::record_bytes(
            JobKind::Plan,
            JobStatus::Succeeded,
            &done_progress(),
            Some(&output),
            None,
            None,
        )
        .unwrap();
        let s = record_snapshot("x", bytes).unwrap();
        assert_eq!(s.status, JobStatus::Succeeded);
        let Some(Output::Stored(j)) = &s.output else {
            panic!("a read-back plan is kept as its JSON");
        };
        assert_eq!(j.kind, JobKind::Plan);
        // The JSON is the serialization of the typed plan, byte for byte.
        assert_eq!(j.json, serde_json::to_vec(&plan).unwrap());
        // Parsed, it is the same plan (f64 round-trips exactly through serde_json).
        let Some(Output::Plan(back)) = s.output.as_ref().and_then(Output::typed) else {
            panic!("a stored plan parses as a plan");
        };
        assert_eq!(back.trajectory.segments, plan.trajectory.segments);
        assert_eq!(
            serde_json::to_value(&*back).unwrap(),
            serde_json::to_value(&plan).unwrap()
        );
        // Written again (a stored output is written as it is), it reads back the same.
        let again = RedisStore::record_bytes(
            JobKind::Plan,
            JobStatus::Succeeded,
            &done_progress(),
            s.output.as_ref(),
            None,
            None,
        )
        .unwrap();
        let Some(Output::Stored(j2)) = record_snapshot("x", again.clone()).unwrap().output else {
            panic!("stored again");
        };
        assert_eq!(j2.json, j.json);
        // The local watchers' copy (`stored_copy`) is the same result part, without a parse.
        let Output::Stored(local) = stored_copy(&output, &again) else {
            panic!("the local copy is kept as JSON");
        };
        assert_eq!((local.kind, &local.json), (JobKind::Plan, &j.json));
        assert!(
            matches!(stored_copy(&s.output.clone().unwrap(), &again), Output::Stored(k) if Arc::ptr_eq(&k, j))
        );
        // Stored JSON that is not its kind's result does not parse (the route answers 503).
        let wrong = Output::Stored(Arc::new(StoredOutput {
            kind: JobKind::Mission,
            json: j.json.clone(),
        }));
        assert!(wrong.typed().is_none());
    }

    #[test]
    fn a_record_of_one_json_document_still_reads() {
        // The format before the header and the result were split: the result inside the record.
        let plan = uqp_plan();
        let old = serde_json::to_vec(&serde_json::json!({
            "kind": "plan",
            "status": "succeeded",
            "progress": done_progress(),
            "plan": plan,
        }))
        .unwrap();
        let s = record_snapshot("x", old).unwrap();
        let Some(Output::Plan(p)) = s.output else {
            panic!("an old record's plan is read typed");
        };
        assert_eq!(p.trajectory.segments, plan.trajectory.segments);
        assert!(record_snapshot("x", b"{not json".to_vec()).is_err());
        assert!(record_snapshot("x", b"{\"kind\":1}\n{}".to_vec()).is_err());
    }

    /// Stops its redis-server when the test ends, failed or not.
    struct Server(std::process::Child);
    impl Drop for Server {
        fn drop(&mut self) {
            self.0.kill().ok();
            self.0.wait().ok();
        }
    }

    /// A redis-server of its own on a free port (no persistence), or None when none is
    /// installed outside CI (the integration tests in `tests/redis_store.rs` say so loudly).
    fn scratch_redis() -> Option<(Server, redis::Client)> {
        let ci = std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "0" && v != "false");
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .ok()?
            .local_addr()
            .ok()?
            .port();
        let child = std::process::Command::new("redis-server")
            .args([
                "--port",
                &port.to_string(),
                "--save",
                "",
                "--appendonly",
                "no",
            ])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn();
        let server = match child {
            Ok(c) => Server(c),
            Err(e) if !ci => {
                eprintln!("redis-server not started ({e}): the finish script test did not run");
                return None;
            }
            Err(e) => panic!("CI must have redis-server: {e}"),
        };
        let client = redis::Client::open(format!("redis://127.0.0.1:{port}")).unwrap();
        for _ in 0..100 {
            if let Ok(mut c) = client.get_connection()
                && redis::cmd("PING").query::<String>(&mut c).is_ok()
            {
                return Some((server, client));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        panic!("redis-server on port {port} did not answer");
    }

    #[test]
    fn the_finish_script_writes_a_record_once_in_both_of_its_forms() {
        let Some((_server, client)) = scratch_redis() else {
            return;
        };
        let mut c = client.get_connection().unwrap();
        let mut sub = client.get_connection().unwrap();
        let keys = Keys::new("t");
        let mut ps = sub.as_pubsub();
        ps.subscribe(&keys.channel).unwrap();
        ps.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let mut message = || -> String { ps.get_message().unwrap().get_payload().unwrap() };
        let finish = |c: &mut redis::Connection, id: &str, rec: &[u8], publish: bool| -> i64 {
            let (w,): (i64,) = finish_cmd(
                &keys,
                (60, 1_000),
                (id, JobStatus::Succeeded),
                rec,
                "",
                publish,
            )
            .query(c)
            .unwrap();
            w
        };
        let get = |c: &mut redis::Connection, k: &str| -> Option<Vec<u8>> {
            redis::cmd("GET").arg(k).query(c).unwrap()
        };
        let counted = |c: &mut redis::Connection| -> (i64, Option<i64>, Option<i64>) {
            let b: Option<i64> = redis::cmd("GET").arg(&keys.bytes).query(c).unwrap();
            let (a, z): (Option<i64>, Option<i64>) = redis::cmd("HMGET")
                .arg(&keys.sizes)
                .arg("a")
                .arg("b")
                .query(c)
                .unwrap();
            (b.unwrap_or(0), a, z)
        };
        redis::cmd("HSET")
            .arg(keys.job("a"))
            .arg("status")
            .arg("running")
            .arg("request")
            .arg("{}")
            .query::<()>(&mut c)
            .unwrap();

        // Not travelling (the MULTI form): written, counted, the hash final, `u:` sent.
        let first = b"{\"kind\":\"plan\"}\n{\"first\":1}".to_vec();
        assert_eq!(finish(&mut c, "a", &first, false), 1);
        assert_eq!(get(&mut c, &keys.result("a")), Some(first.clone()));
        assert_eq!(
            counted(&mut c),
            (first.len() as i64, Some(first.len() as i64), None)
        );
        let h: (Option<String>, Option<String>) = redis::cmd("HMGET")
            .arg(keys.job("a"))
            .arg("status")
            .arg("request")
            .query(&mut c)
            .unwrap();
        assert_eq!(h, (Some("succeeded".into()), None));
        let ttl: i64 = redis::cmd("TTL")
            .arg(keys.result("a"))
            .query(&mut c)
            .unwrap();
        assert!(
            (1..=60).contains(&ttl),
            "the record expires with the result TTL: {ttl}"
        );
        assert_eq!(message(), "u:a");

        // A second finish of the same id, in either form, changes nothing and says so.
        let other = b"{\"kind\":\"plan\"}\n{\"second\":2}".to_vec();
        assert_eq!(finish(&mut c, "a", &other, false), 0);
        assert_eq!(finish(&mut c, "a", &other, true), 0);
        assert_eq!(get(&mut c, &keys.result("a")), Some(first.clone()));
        assert_eq!(counted(&mut c).0, first.len() as i64);
        // Neither second call sent the record that lost: only `u:` messages.
        assert_eq!(message(), "u:a");
        assert_eq!(message(), "u:a");

        // Travelling (the record passed to the script): written once, the record in the message.
        assert_eq!(finish(&mut c, "b", &other, true), 1);
        assert_eq!(
            message(),
            format!("r:b:{}", String::from_utf8(other.clone()).unwrap())
        );
        assert_eq!(finish(&mut c, "b", &first, false), 0);
        assert_eq!(message(), "u:b");
        assert_eq!(get(&mut c, &keys.result("b")), Some(other.clone()));
        assert_eq!(
            counted(&mut c),
            (
                (first.len() + other.len()) as i64,
                Some(first.len() as i64),
                Some(other.len() as i64)
            )
        );
        let listed: Vec<String> = redis::cmd("ZRANGE")
            .arg(&keys.results)
            .arg(0)
            .arg(-1)
            .query(&mut c)
            .unwrap();
        assert_eq!(listed, vec!["a".to_string(), "b".to_string()]);
    }
}
