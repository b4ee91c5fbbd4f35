//! The tenants' turns on Redis: each tenant's queued jobs wait in a list of their own, the
//! tenants with queued jobs in a ring, and a stream entry is a ticket bound to a job only when
//! a worker with a free slot claims it: the next job of the tenant with the fewest running
//! jobs, the earliest in the ring among equals. Why and how: docs/redis-store.md ("Fair share").

use super::keys::{GROUP, Keys};
use redis::{FromRedisValue, ParsingError, Value};

/// Binds a delivered entry to a job, or answers the job it is bound to already (a takeover).
/// Looks at the first `window` tenants of the ring, less the ones the worker's slot passes over
/// (the reserve, [`crate::service::reserve`]); when only those wait, the entry stays the
/// consumer's, unbound, its idle time reset, and the worker asks again. The served tenant goes to the ring's end
/// (or leaves it with its queue empty); the job joins its tenant's running set unless it is
/// final (cancelled while queued), and the job hash names its entry (`entry`). An entry with no
/// job left to bind is bound to the job that added it if no entry was ever bound to that one
/// and it is not final (an entry of the stream's format before the tenants' queues). Allowed
/// while Redis is out of memory (it moves small items), so that the start script's refusal
/// fails the job as `store-full`.
/// KEYS: bindings, queue. ARGV: entry, prefix, running set ttl, window, group, consumer, then
/// the tenants passed over.
/// Answers {job, fresh, tenant, running}: job '' when there is nothing to run (fresh 0) or only
/// passed-over tenants wait (fresh 2), fresh 0 for an existing binding; running: the tenant's
/// running jobs across the replicas, this one included.
pub const CLAIM_LUA: &str = concat!("#!lua flags=allow-oom\n", include_str!("scripts/claim.lua"));

/// Gives a job a worker took back to the queue: a new entry, first in its tenant's queue (the
/// tenant back in the ring), out of the running set, its attempt taken back when counted, the
/// old entry acknowledged and unbound. KEYS: job hash, queue, bindings, ring. ARGV: entry, id,
/// attempts to add (-1 or 0), group, channel, prefix.
pub const HANDBACK_LUA: &str = include_str!("scripts/handback.lua");

/// How many tenants of the ring a claim compares.
const CLAIM_WINDOW: usize = 32;

/// The [`CLAIM_LUA`] call for an entry delivered to `consumer`, passing over the tenants in
/// `skip`.
pub fn claim_cmd(
    keys: &Keys,
    entry: &str,
    running_ttl_s: u64,
    consumer: &str,
    skip: &[String],
) -> redis::Cmd {
    let mut c = redis::cmd("EVAL");
    c.arg(CLAIM_LUA)
        .arg(2)
        .arg(&keys.bound)
        .arg(&keys.queue)
        .arg(entry)
        .arg(&keys.prefix)
        .arg(running_ttl_s.max(1))
        .arg(CLAIM_WINDOW)
        .arg(GROUP)
        .arg(consumer)
        .arg(skip);
    c
}

/// [`CLAIM_LUA`]'s answer.
pub struct Claimed {
    /// The job the entry runs, empty for none.
    pub job: String,
    /// Bound by this call (else a binding made before: the entry was taken over).
    pub fresh: bool,
    /// Nothing bound because only passed-over tenants wait: the entry is still the consumer's.
    pub held: bool,
    /// The job's tenant ('' when not known).
    pub tenant: String,
    /// The tenant's running jobs across the replicas, this one included.
    pub running: usize,
}

impl FromRedisValue for Claimed {
    fn from_redis_value(v: Value) -> Result<Self, ParsingError> {
        let (job, fresh, tenant, running): (String, i64, String, i64) =
            FromRedisValue::from_redis_value(v)?;
        Ok(Claimed {
            job,
            fresh: fresh == 1,
            held: fresh == 2,
            tenant,
            running: running.max(0) as usize,
        })
    }
}

/// The [`HANDBACK_LUA`] call; `counted`: the start script counted the attempt, taken back.
pub fn handback_cmd(keys: &Keys, entry: &str, id: &str, counted: bool) -> redis::Cmd {
    let mut c = redis::cmd("EVAL");
    c.arg(HANDBACK_LUA)
        .arg(4)
        .arg(keys.job(id))
        .arg(&keys.queue)
        .arg(&keys.bound)
        .arg(&keys.ring)
        .arg(entry)
        .arg(id)
        .arg(if counted { -1 } else { 0 })
        .arg(GROUP)
        .arg(&keys.channel)
        .arg(&keys.prefix);
    c
}

#[cfg(test)]
mod tests {
    use super::super::reply::{StreamEntry, entries};
    use super::super::scratch::{create_group, scratch_redis};
    use super::super::scripts::{FinishCall, SubmitAnswer, SubmitCall, Submitted};
    use super::super::scripts::{finish_cmd, submit_cmd};
    use super::*;
    use crate::service::job::JobStatus;

    fn submit(c: &mut redis::Connection, keys: &Keys, tenant: &str, id: &str) {
        let call = SubmitCall {
            id,
            kind: "plan",
            request: b"{}".to_vec(),
            key: "",
            bound: 1000,
            job_ttl_s: 600,
            key_ttl_s: 600,
            direct_consumer: String::new(),
            tenant,
            body_hash: "",
            deadline_ms: 0,
            quota: 0,
        };
        let a: SubmitAnswer = submit_cmd(keys, call).query(c).unwrap();
        assert_eq!(a.outcome, Submitted::Queued);
    }

    /// One worker's read: the next entry delivered to `consumer`, and the job it is bound to.
    fn claim_next(
        c: &mut redis::Connection,
        keys: &Keys,
        consumer: &str,
    ) -> (StreamEntry, Claimed) {
        claim_next_skipping(c, keys, consumer, &[])
    }

    /// [`claim_next`] with the tenants the slot passes over.
    fn claim_next_skipping(
        c: &mut redis::Connection,
        keys: &Keys,
        consumer: &str,
        skip: &[String],
    ) -> (StreamEntry, Claimed) {
        let v: Value = redis::cmd("XREADGROUP")
            .arg("GROUP")
            .arg(GROUP)
            .arg(consumer)
            .arg("COUNT")
            .arg(1)
            .arg("STREAMS")
            .arg(&keys.queue)
            .arg(">")
            .query(c)
            .unwrap();
        let mut found = Vec::new();
        entries(&v, &mut found);
        let entry = found.pop().expect("an entry waits");
        let claimed: Claimed = claim_cmd(keys, &entry.entry_id, 600, consumer, skip)
            .query(c)
            .unwrap();
        (entry, claimed)
    }

    fn finish(c: &mut redis::Connection, keys: &Keys, entry: &str, id: &str) {
        let call = FinishCall {
            id,
            status: JobStatus::Succeeded,
            record: b"{}",
            entry,
            publish: false,
            ttl_s: 60,
            now_ms: 1,
            attempt: None,
            store_full: false,
        };
        let (w,): (i64,) = finish_cmd(keys, &call).query(c).unwrap();
        assert_eq!(w, 1);
    }

    #[test]
    fn a_tenant_arriving_behind_a_flood_is_claimed_before_the_floods_backlog() {
        let Some((_server, client)) = scratch_redis() else {
            return;
        };
        let mut c = client.get_connection().unwrap();
        let keys = Keys::new("t");
        create_group(&mut c, &keys);
        for i in 0..6 {
            submit(&mut c, &keys, "a", &format!("a{i}"));
        }
        // A worker takes a's first job and keeps running it.
        let (e0, first) = claim_next(&mut c, &keys, "w1");
        assert_eq!((first.job.as_str(), first.fresh), ("a0", true));
        // b queues one job behind a's five: it is the next one claimed.
        submit(&mut c, &keys, "b", "b0");
        let (eb, second) = claim_next(&mut c, &keys, "w2");
        assert_eq!(second.job, "b0", "b's job goes before a's backlog");
        // Both run one job: the ring's order decides, a's turn, then b's (none left), then a's.
        submit(&mut c, &keys, "b", "b1");
        let order: Vec<String> = (0..3)
            .map(|k| claim_next(&mut c, &keys, &format!("w{k}")).1.job)
            .collect();
        assert_eq!(order, ["a1", "b1", "a2"]);
        // A taken-over entry keeps its job; a finished job leaves its tenant's running set.
        let again: Claimed = claim_cmd(&keys, &e0.entry_id, 600, "w1", &[])
            .query(&mut c)
            .unwrap();
        assert_eq!((again.job.as_str(), again.fresh), ("a0", false));
        assert_eq!(again.running, 3, "a runs a0, a1 and a2");
        finish(&mut c, &keys, &e0.entry_id, "a0");
        finish(&mut c, &keys, &eb.entry_id, "b0");
        let running: Vec<String> = redis::cmd("SMEMBERS")
            .arg("t:tenant:b:running")
            .query(&mut c)
            .unwrap();
        assert_eq!(running, ["b1"]);
        let bound: bool = redis::cmd("HEXISTS")
            .arg(&keys.bound)
            .arg(&e0.entry_id)
            .query(&mut c)
            .unwrap();
        assert!(!bound, "a finished entry's binding goes");
        // A job handed back is its tenant's next again; a (2 running) still goes after b (1).
        let (eh, handed) = claim_next(&mut c, &keys, "w9");
        assert_eq!(handed.job, "a3");
        let _: i64 = handback_cmd(&keys, &eh.entry_id, "a3", false)
            .query(&mut c)
            .unwrap();
        submit(&mut c, &keys, "b", "b2");
        let order: Vec<String> = (0..3)
            .map(|k| claim_next(&mut c, &keys, &format!("v{k}")).1.job)
            .collect();
        assert_eq!(order, ["b2", "a3", "a4"]);
        let len: usize = redis::cmd("LLEN").arg(&keys.ring).query(&mut c).unwrap();
        assert_eq!(len, 1, "only a still waits: {len}");
    }

    #[test]
    fn a_reserved_claim_keeps_its_entry_until_another_tenant_queues() {
        let Some((_server, client)) = scratch_redis() else {
            return;
        };
        let mut c = client.get_connection().unwrap();
        let keys = Keys::new("r");
        create_group(&mut c, &keys);
        submit(&mut c, &keys, "a", "a0");
        submit(&mut c, &keys, "a", "a1");
        let (_, first) = claim_next(&mut c, &keys, "w1");
        assert_eq!((first.job.as_str(), first.tenant.as_str()), ("a0", "a"));
        assert_eq!(first.running, 1, "a's first running job");
        // The last free slot passes over a: the entry stays w2's, unbound.
        let (e, held) = claim_next_skipping(&mut c, &keys, "w2", &["a".to_string()]);
        assert!(held.held && held.job.is_empty());
        let pending: Value = redis::cmd("XPENDING")
            .arg(&keys.queue)
            .arg(GROUP)
            .arg("-")
            .arg("+")
            .arg(10)
            .arg("w2")
            .query(&mut c)
            .unwrap();
        assert!(
            matches!(&pending, Value::Array(v) if v.len() == 1),
            "{pending:?}"
        );
        // b queues: the held entry binds b's job, not a's older one.
        submit(&mut c, &keys, "b", "b0");
        let again: Claimed = claim_cmd(&keys, &e.entry_id, 600, "w2", &["a".to_string()])
            .query(&mut c)
            .unwrap();
        assert_eq!(
            (again.job.as_str(), again.fresh, again.held),
            ("b0", true, false)
        );
        assert_eq!((again.tenant.as_str(), again.running), ("b", 1));
    }
}
