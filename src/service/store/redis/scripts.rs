//! The Lua scripts (in `scripts/*.lua`), the commands that call them and what they answer.
//! What each does for the store: docs/redis-store.md.

use super::config::MAX_ATTEMPTS;
use super::keys::{GROUP, Keys};
use crate::service::job::JobStatus;
use redis::{FromRedisValue, ParsingError, Value};

/// Queues a job atomically: the deadline (Redis's own clock, `TIME`), idempotency key (with the
/// body's fingerprint), cluster-wide bound, the tenant's quota, job hash (with its tenant),
/// stream entry, the tenant's listing.
/// KEYS: queue, job hash, idem key, tenant's jobs, tenant's active set, listing counter.
/// ARGV: group, bound, id, kind, request, job ttl, use key, key ttl, direct consumer ('' for
/// none), tenant, body fingerprint, deadline ms on Redis's clock (0: none), quota (0: none),
/// prefix.
/// Queued, the job joins its tenant's queue, and the tenant the ring of turns
/// ([`super::turns::CLAIM_LUA`] binds entries to jobs).
/// With a direct consumer and no job waiting, the new entry is delivered to that consumer in the
/// same step and the job is marked running with its first attempt counted (what [`START_LUA`]
/// does): the replica that accepted it is already running it.
/// Answers {3, id, entry} delivered to the direct consumer, {1, id, ''} queued, {2, id, ''} an
/// existing job for the key, {0, '', ''} the queue is full, {4, '', ''} the key was used with
/// another body, {5, '', ''} past the deadline, {6, '', ''} the tenant's quota is taken
/// ([`SubmitAnswer`]).
pub const SUBMIT_LUA: &str = include_str!("scripts/submit.lua");

/// Drops results past the TTL, over the count or over the byte budget (oldest first, never the
/// newest), leaving tombstones. KEYS: results, sizes, bytes. ARGV: cutoff ms, byte budget, prefix,
/// tombstone ttl, max results. Answers the bytes held after the sweep.
pub const SWEEP_LUA: &str = include_str!("scripts/sweep.lua");

/// Writes a final record once, and in the same step counts it against the budget, marks the job
/// hash final (a replica killed in between must not leave a record the sweep cannot see),
/// acknowledges and deletes the stream entry (if any) and tells every replica: `r:<id>:<record>`
/// when this call wrote the record and it is small enough to travel, else `u:<id>`.
/// Fenced: with an attempt given, a run whose attempt is no longer the job's latest (another
/// replica took the job over) writes nothing and acknowledges nothing.
/// The entry's binding to the job goes, and the job leaves its tenant's running set.
/// KEYS: result, results, sizes, bytes, job hash, queue, bindings. ARGV: record, ttl, now ms,
/// id, status, entry id ('' for none), group, channel, inline ('1' or '0'), the record's length
/// in bytes, attempt ('' for no fence), prefix.
/// Answers 1 if this call wrote the record, 0 if one was there, -1 for a stale attempt.
pub const FINISH_LUA: &str = include_str!("scripts/finish.lua");

/// [`FINISH_LUA`] allowed to run while Redis is out of memory (`allow-oom`): the small
/// `store-full` failure of a job whose result Redis refused, so that the job ends at once.
pub const STORE_FULL_LUA: &str = concat!(
    "#!lua flags=allow-oom\n",
    include_str!("scripts/finish.lua")
);

/// A fenced progress write: the job hash's `progress` and a `u:<id>` message, only while the
/// attempt is the job's latest. KEYS: job hash. ARGV: attempt, progress JSON, channel, id.
/// Answers 1 if written, 0 for a stale attempt.
pub const PROGRESS_LUA: &str = include_str!("scripts/progress.lua");

/// A worker took an entry: reads the job, counts the attempt and, unless the job is over its
/// attempts or cancelled, marks it running and tells every replica, in one step.
/// KEYS: job hash, result, cancel. ARGV: id, max attempts, want the request ('1'/'0'), channel.
/// Answers {run, kind, request, attempts, cancelled} ([`StartAnswer`]).
pub const START_LUA: &str = include_str!("scripts/start.lua");

/// Deletes the consumers of dead replicas: idle longer than the lease with no pending entries
/// (a dead replica's pending entries are claimed first, by `XAUTOCLAIM`). Checked and deleted in
/// one step, so an entry delivered in between cannot be lost with its consumer. A live worker
/// reads at least every second, and one that is deleted anyway is made again by its next read.
/// KEYS: queue. ARGV: group, min idle ms. Answers how many were deleted.
pub const CONSUMERS_LUA: &str = include_str!("scripts/consumers.lua");

/// A final record up to this size travels in the pub/sub message itself.
const INLINE_RECORD_BYTES: usize = 512 * 1024;

/// One submission, as [`SUBMIT_LUA`] takes it.
pub struct SubmitCall<'a> {
    pub id: &'a str,
    pub kind: &'a str,
    pub request: Vec<u8>,
    /// The idempotency key, empty for none.
    pub key: &'a str,
    /// The cluster-wide bound of waiting jobs.
    pub bound: usize,
    pub job_ttl_s: u64,
    pub key_ttl_s: u64,
    /// The consumer to deliver the entry to at once, empty for none.
    pub direct_consumer: String,
    pub tenant: &'a str,
    pub body_hash: &'a str,
    /// Past this instant on Redis's clock (ms since the epoch) the script refuses (0: never).
    pub deadline_ms: u64,
    /// Queued plus running jobs the tenant may have (0: no cap).
    pub quota: usize,
}

/// The [`SUBMIT_LUA`] call.
pub fn submit_cmd(keys: &Keys, call: SubmitCall<'_>) -> redis::Cmd {
    let mut cmd = redis::cmd("EVAL");
    cmd.arg(SUBMIT_LUA)
        .arg(6)
        .arg(&keys.queue)
        .arg(keys.job(call.id))
        .arg(keys.idem(call.key))
        .arg(keys.tenant_jobs(call.tenant))
        .arg(keys.tenant_active(call.tenant))
        .arg(&keys.seq)
        .arg(GROUP)
        .arg(call.bound)
        .arg(call.id)
        .arg(call.kind)
        .arg(call.request)
        .arg(call.job_ttl_s)
        .arg(if call.key.is_empty() { "0" } else { "1" })
        .arg(call.key_ttl_s)
        .arg(call.direct_consumer)
        .arg(call.tenant)
        .arg(call.body_hash)
        .arg(call.deadline_ms)
        .arg(call.quota)
        .arg(&keys.prefix);
    cmd
}

/// What [`SUBMIT_LUA`] did with a job.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Submitted {
    /// 0: the queue is full.
    QueueFull,
    /// 1: queued.
    Queued,
    /// 2: the idempotency key names an existing job.
    Existing,
    /// 3: queued and delivered to the direct consumer.
    Delivered,
    /// 4: the idempotency key names a job made from another body.
    KeyReused,
    /// 5: the script ran past the submit's deadline (the client was told 503).
    Late,
    /// 6: the tenant's quota is taken.
    TenantQuota,
}

/// [`SUBMIT_LUA`]'s answer: what it did, the job's id and (delivered) its stream entry.
pub struct SubmitAnswer {
    pub outcome: Submitted,
    pub id: String,
    pub entry: String,
}

impl FromRedisValue for SubmitAnswer {
    fn from_redis_value(v: Value) -> Result<Self, ParsingError> {
        let (code, id, entry): (i64, String, String) = FromRedisValue::from_redis_value(v)?;
        let outcome = match code {
            0 => Submitted::QueueFull,
            1 => Submitted::Queued,
            3 => Submitted::Delivered,
            4 => Submitted::KeyReused,
            5 => Submitted::Late,
            6 => Submitted::TenantQuota,
            _ => Submitted::Existing,
        };
        Ok(SubmitAnswer { outcome, id, entry })
    }
}

/// The [`START_LUA`] call for a job.
pub fn start_cmd(keys: &Keys, id: &str, want_request: bool) -> redis::Cmd {
    let mut c = redis::cmd("EVAL");
    c.arg(START_LUA)
        .arg(3)
        .arg(keys.job(id))
        .arg(keys.result(id))
        .arg(keys.cancel(id))
        .arg(id)
        .arg(MAX_ATTEMPTS)
        .arg(if want_request { "1" } else { "0" })
        .arg(&keys.channel);
    c
}

/// [`START_LUA`]'s answer.
pub struct StartAnswer {
    /// False when there is nothing to run (the job finished already, was cancelled while
    /// queued, or expired).
    pub run: bool,
    /// The job hash's `kind`.
    pub kind: String,
    /// The stored request body (empty when not asked for).
    pub request: Vec<u8>,
    /// The attempts counted, this one included.
    pub attempts: i64,
    /// A client asked to cancel the job.
    pub cancelled: bool,
}

impl FromRedisValue for StartAnswer {
    fn from_redis_value(v: Value) -> Result<Self, ParsingError> {
        let (run, kind, request, attempts, cancelled): (i64, String, Vec<u8>, i64, i64) =
            FromRedisValue::from_redis_value(v)?;
        Ok(StartAnswer {
            run: run == 1,
            kind,
            request,
            attempts,
            cancelled: cancelled == 1,
        })
    }
}

/// One final record to write with [`FINISH_LUA`].
pub struct FinishCall<'a> {
    pub id: &'a str,
    pub status: JobStatus,
    pub record: &'a [u8],
    /// The stream entry to acknowledge, empty for none.
    pub entry: &'a str,
    /// The record travels in the message when it is small enough.
    pub publish: bool,
    pub ttl_s: u64,
    pub now_ms: u64,
    /// The run's attempt (its fencing token); `None` writes unfenced (a cancel of a queued job).
    pub attempt: Option<i64>,
    /// Runs [`STORE_FULL_LUA`] (allowed while Redis is out of memory).
    pub store_full: bool,
}

/// The [`FINISH_LUA`] call for one record (the record always goes through the script, so that
/// a stale attempt writes nothing). The answer: one integer, 1 if this call wrote the record,
/// 0 if one was there, -1 for a stale attempt.
pub fn finish_cmd(keys: &Keys, call: &FinishCall<'_>) -> redis::Pipeline {
    let (id, bytes) = (call.id, call.record);
    let inline = call.publish && bytes.len() <= INLINE_RECORD_BYTES;
    let mut p = redis::pipe();
    p.cmd("EVAL")
        .arg(if call.store_full {
            STORE_FULL_LUA
        } else {
            FINISH_LUA
        })
        .arg(7)
        .arg(keys.result(id))
        .arg(&keys.results)
        .arg(&keys.sizes)
        .arg(&keys.bytes)
        .arg(keys.job(id))
        .arg(&keys.queue)
        .arg(&keys.bound)
        .arg(bytes)
        .arg(call.ttl_s)
        .arg(call.now_ms)
        .arg(id)
        .arg(call.status.as_str())
        .arg(call.entry)
        .arg(GROUP)
        .arg(&keys.channel)
        .arg(if inline { "1" } else { "0" })
        .arg(bytes.len())
        .arg(call.attempt.map_or(String::new(), |a| a.to_string()))
        .arg(&keys.prefix);
    p
}

/// The [`PROGRESS_LUA`] call.
pub fn progress_cmd(keys: &Keys, id: &str, attempt: i64, json: &str) -> redis::Cmd {
    let mut c = redis::cmd("EVAL");
    c.arg(PROGRESS_LUA)
        .arg(1)
        .arg(keys.job(id))
        .arg(attempt)
        .arg(json)
        .arg(&keys.channel)
        .arg(id);
    c
}

/// The [`SWEEP_LUA`] call: records finished before `cutoff_ms` go, then the oldest while over
/// `max_bytes` or `max_results`; tombstones live `tomb_ttl_s`.
pub fn sweep_cmd(
    keys: &Keys,
    cutoff_ms: u64,
    max_bytes: usize,
    max_results: usize,
    tomb_ttl_s: u64,
) -> redis::Cmd {
    let mut c = redis::cmd("EVAL");
    c.arg(SWEEP_LUA)
        .arg(3)
        .arg(&keys.results)
        .arg(&keys.sizes)
        .arg(&keys.bytes)
        .arg(cutoff_ms)
        .arg(max_bytes)
        .arg(&keys.prefix)
        .arg(tomb_ttl_s)
        .arg(max_results);
    c
}

/// The [`CONSUMERS_LUA`] call: consumers idle longer than `min_idle_ms` with nothing pending go.
pub fn consumers_cmd(keys: &Keys, min_idle_ms: u64) -> redis::Cmd {
    let mut c = redis::cmd("EVAL");
    c.arg(CONSUMERS_LUA)
        .arg(1)
        .arg(&keys.queue)
        .arg(GROUP)
        .arg(min_idle_ms);
    c
}

#[cfg(test)]
mod tests {
    use super::super::scratch::scratch_redis;
    use super::*;
    use std::time::Duration;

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
        let finish = |c: &mut redis::Connection, id: &str, record: &[u8], publish: bool| -> i64 {
            let call = FinishCall {
                id,
                status: JobStatus::Succeeded,
                record,
                entry: "",
                publish,
                ttl_s: 60,
                now_ms: 1_000,
                attempt: None,
                store_full: false,
            };
            let (w,): (i64,) = finish_cmd(&keys, &call).query(c).unwrap();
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
