//! Withdrawing a submit whose client was told 503 (no answer within [`SUBMIT_TIMEOUT`]): its
//! script may have run before Redis stalled and sent its answer late, or never. The replica
//! withdraws it until Redis answers: a job still queued (or delivered to this replica's own
//! direct run) is deleted whole, one a worker started meanwhile is cancelled. A script that had
//! not run yet runs after the withdrawal, past its deadline, and queues nothing.
//! What this guarantees and what it does not: docs/redis-store.md ("Submit deadline").

use super::keys::{GROUP, Keys};
use super::store::RedisStore;
use super::submit::SUBMIT_TIMEOUT;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// Deletes a queued job whole (its tenant's queue, listing, quota count, idempotency key, and
/// its entry when that is pending on the withdrawing replica's direct consumer: its own direct
/// run), or cancels one that started. KEYS: job hash, queue, bindings, ring, cancel. ARGV: id,
/// direct consumer, prefix, group, channel, cancel ttl. Answers 1 deleted, 2 cancelled, 3 final
/// already, 0 no such job.
pub const WITHDRAW_LUA: &str = include_str!("scripts/withdraw.lua");

/// How long a replica keeps trying to withdraw a submit.
const WITHDRAW_FOR: Duration = Duration::from_secs(120);

/// The [`WITHDRAW_LUA`] call.
pub fn withdraw_cmd(keys: &Keys, id: &str, direct_consumer: &str, cancel_ttl_s: u64) -> redis::Cmd {
    let mut c = redis::cmd("EVAL");
    c.arg(WITHDRAW_LUA)
        .arg(5)
        .arg(keys.job(id))
        .arg(&keys.queue)
        .arg(&keys.bound)
        .arg(&keys.ring)
        .arg(keys.cancel(id))
        .arg(id)
        .arg(direct_consumer)
        .arg(&keys.prefix)
        .arg(GROUP)
        .arg(&keys.channel)
        .arg(cancel_ttl_s.max(1));
    c
}

impl RedisStore {
    /// Withdraws the submit of `id`, retrying until Redis answers or [`WITHDRAW_FOR`] passed.
    pub(super) async fn withdraw(self: Arc<Self>, id: String) {
        let until = tokio::time::Instant::now() + WITHDRAW_FOR;
        let direct = self.direct_consumer();
        let cmd = withdraw_cmd(&self.keys, &id, &direct, self.job_ttl_s());
        while tokio::time::Instant::now() < until {
            let mut conn = self.conn();
            match cmd.query_async::<i64>(&mut conn).await {
                Ok(n) => {
                    tracing::warn!(job = %id, outcome = n, "a submit answered 503 was withdrawn (1 deleted, 2 cancelled, 3 final already, 0 never queued)");
                    let k = match n {
                        1 => 0,
                        2 => 1,
                        3 => 2,
                        _ => 3,
                    };
                    self.stats.withdrawn[k].fetch_add(1, Ordering::Relaxed);
                    return;
                }
                Err(_) => tokio::time::sleep(SUBMIT_TIMEOUT / 4).await,
            }
        }
        tracing::error!(job = %id, "a submit answered 503 could not be withdrawn: it may run");
        self.stats.withdrawn[4].fetch_add(1, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::super::scratch::{create_group, scratch_redis};
    use super::super::scripts::{SubmitAnswer, SubmitCall, Submitted, submit_cmd};
    use super::super::turns::{Claimed, claim_cmd};
    use super::*;

    fn submit(c: &mut redis::Connection, keys: &Keys, id: &str, direct: &str) -> SubmitAnswer {
        let call = SubmitCall {
            id,
            kind: "plan",
            request: b"{}".to_vec(),
            key: "k",
            bound: 100,
            job_ttl_s: 600,
            key_ttl_s: 600,
            direct_consumer: direct.to_string(),
            tenant: "a",
            body_hash: "h",
            deadline_ms: 0,
            quota: 0,
        };
        submit_cmd(keys, call).query(c).unwrap()
    }

    fn count(c: &mut redis::Connection, pattern: &str) -> usize {
        let k: Vec<String> = redis::cmd("KEYS").arg(pattern).query(c).unwrap();
        k.len()
    }

    #[test]
    fn a_withdrawn_submit_leaves_no_job_behind() {
        let Some((_server, client)) = scratch_redis() else {
            return;
        };
        let mut c = client.get_connection().unwrap();
        let keys = Keys::new("t");
        create_group(&mut c, &keys);
        // Delivered to this replica's direct run, then withdrawn: nothing is left at all.
        assert_eq!(
            submit(&mut c, &keys, "j1", "r-d").outcome,
            Submitted::Delivered
        );
        let n: i64 = withdraw_cmd(&keys, "j1", "r-d", 60).query(&mut c).unwrap();
        assert_eq!(n, 1);
        assert_eq!(count(&mut c, "t:job:*") + count(&mut c, "t:idem:*"), 0);
        let len: usize = redis::cmd("XLEN").arg(&keys.queue).query(&mut c).unwrap();
        assert_eq!(len, 0, "the direct run's entry goes too");
        // Queued, then withdrawn: gone from its tenant's queue, the ring and the listing; its
        // entry binds nothing and is acknowledged by the worker that reads it.
        assert_eq!(submit(&mut c, &keys, "j2", "").outcome, Submitted::Queued);
        let n: i64 = withdraw_cmd(&keys, "j2", "r-d", 60).query(&mut c).unwrap();
        assert_eq!(n, 1);
        assert_eq!(count(&mut c, "t:job:*") + count(&mut c, "t:idem:*"), 0);
        assert_eq!(count(&mut c, "t:ring") + count(&mut c, "t:tenant:*"), 0);
        let v: redis::Value = redis::cmd("XREADGROUP")
            .arg("GROUP")
            .arg(GROUP)
            .arg("w")
            .arg("COUNT")
            .arg(1)
            .arg("STREAMS")
            .arg(&keys.queue)
            .arg(">")
            .query(&mut c)
            .unwrap();
        let mut found = Vec::new();
        super::super::reply::entries(&v, &mut found);
        let claimed: Claimed = claim_cmd(&keys, &found[0].entry_id, 60, "w", &[])
            .query(&mut c)
            .unwrap();
        assert_eq!(claimed.job, "", "nothing to run");
        // Started by another replica's worker: cancelled, not deleted.
        assert_eq!(submit(&mut c, &keys, "j3", "").outcome, Submitted::Queued);
        redis::cmd("HSET")
            .arg(keys.job("j3"))
            .arg("status")
            .arg("running")
            .query::<()>(&mut c)
            .unwrap();
        let n: i64 = withdraw_cmd(&keys, "j3", "r-d", 60).query(&mut c).unwrap();
        assert_eq!(n, 2);
        assert_eq!(count(&mut c, "t:cancel:j3"), 1);
        // A submit that never ran: nothing to do.
        let n: i64 = withdraw_cmd(&keys, "j4", "r-d", 60).query(&mut c).unwrap();
        assert_eq!(n, 0);
    }
}
