//! The end of a run: its final record written once (retried until it lands or the lease is
//! over; refused for a stale attempt; a `store-full` failure at once when Redis is out of
//! memory), or the job handed back to the queue (at shutdown, or for want of memory).

use super::conn::BlockingConn;
use super::keys::GROUP;
use super::record::{FinalState, done_progress, record_bytes, stored_copy, stored_progress};
use super::scripts::{FinishCall, finish_cmd};
use super::store::RedisStore;
use super::timing::{self, now_ms};
use super::turns::handback_cmd;
use crate::pipeline::PlanError;
use crate::scene::Scene;
use crate::service::job::{JobKind, JobStatus, Output, Snapshot};
use crate::service::run::outcome;
use redis::aio::ConnectionManager;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// A worker that had to hand a job back for want of memory waits this long before reading again.
const BUSY_PAUSE: Duration = Duration::from_millis(250);

/// A final record to write for a job taken from the queue.
#[derive(Clone, Copy)]
pub struct FinalWrite<'a> {
    /// The job's stream entry, acknowledged in the same step (empty for none).
    pub entry: &'a str,
    pub id: &'a str,
    pub state: FinalState<'a>,
    /// The record may travel in the pub/sub message (`FINISH_LUA`).
    pub publish: bool,
    /// The run's attempt, its fencing token (`None`: unfenced).
    pub attempt: Option<i64>,
}

/// What a final write did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Written {
    /// This call wrote the record.
    Wrote,
    /// A record was there already.
    Existing,
    /// The attempt is stale (another replica took the job over): nothing written.
    Stale,
}

/// Redis refused a write for want of memory (`maxmemory`), as a command's or a pipeline's
/// error (a pipeline names the failed command's error inside its own).
pub fn is_oom(e: &redis::RedisError) -> bool {
    e.code() == Some("OOM")
        || e.to_string()
            .contains("command not allowed when used memory")
}

/// The problem of a job whose result Redis refused for want of memory.
pub fn store_full_problem() -> crate::service::error::Problem {
    crate::service::error::Problem::new(
        axum::http::StatusCode::SERVICE_UNAVAILABLE,
        "store-full",
        "The job store is full",
        "Redis refused to store the job's result: it is out of memory (maxmemory); the job was \
         failed rather than retried. Retry once the store has room.",
    )
}

/// How a run of a job came out, to be stored ([`RedisStore::store_result`]).
pub struct RunEnd<'a> {
    pub entry: &'a str,
    pub id: &'a str,
    pub kind: JobKind,
    pub result: std::thread::Result<Result<Output, PlanError>>,
    pub scene: Option<&'a Scene>,
    /// The run's attempt was counted (by the start or submit script), so a hand-back takes it back.
    pub attempt_counted: bool,
    pub publish: bool,
    /// The run's attempt, its fencing token (`None`: unknown, written unfenced).
    pub attempt: Option<i64>,
}

impl RedisStore {
    /// The [`finish_cmd`] pipeline for one record, with this store's keys, TTL and clock.
    fn finish_pipeline(
        &self,
        w: &FinalWrite<'_>,
        record: &[u8],
        store_full: bool,
    ) -> redis::Pipeline {
        let call = FinishCall {
            id: w.id,
            status: w.state.status,
            record,
            entry: w.entry,
            publish: w.publish,
            ttl_s: self.result_ttl_s(),
            now_ms: now_ms(),
            attempt: w.attempt,
            store_full,
        };
        finish_cmd(&self.keys, &call)
    }

    /// Writes the final record once (`SET NX`) from an async caller (a cancel of a queued job);
    /// true if this call wrote it.
    pub(super) async fn write_final_async(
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
        let w = FinalWrite {
            entry: "",
            id,
            state: FinalState::bare(kind, status),
            publish: true,
            attempt: None,
        };
        let bytes = record_bytes(&w.state, &stored_progress(p))?;
        let (written,): (i64,) = self
            .finish_pipeline(&w, &bytes, false)
            .query_async(conn)
            .await?;
        if written == 1 {
            self.metrics.job_finished(kind, status);
        }
        Ok(written == 1)
    }

    /// Writes the final record and acknowledges the entry in one step (the worker's side); true if
    /// this call wrote the record.
    fn write_final(
        &self,
        conn: &mut BlockingConn,
        w: &FinalWrite<'_>,
        store_full: bool,
    ) -> redis::RedisResult<Written> {
        let st = FinalState {
            attempts: w.attempt.map_or(w.state.attempts, |a| a.max(0) as u32),
            ..w.state
        };
        let (id, st) = (w.id, &st);
        let progress = if st.status == JobStatus::Succeeded {
            done_progress()
        } else {
            let p: Option<String> = conn.call(|c| {
                redis::cmd("HGET")
                    .arg(self.keys.job(id))
                    .arg("progress")
                    .query(c)
            })?;
            stored_progress(p)
        };
        let bytes = record_bytes(st, &progress)?;
        let len = bytes.len();
        timing::step(id, "serialized");
        let cmd = self.finish_pipeline(w, &bytes, store_full);
        let (written,): (i64,) = conn.call(|c| cmd.query(c))?;
        timing::step(id, "evaled");
        if written < 0 {
            self.stats.stale_writes.fetch_add(1, Ordering::Relaxed);
            tracing::warn!(job = %id, attempt = ?w.attempt, "stale attempt: another replica took the job over; its result was not written");
            return Ok(Written::Stale);
        }
        if written == 1 {
            self.metrics.job_finished(st.kind, st.status);
            // This replica's own watchers answer from the record as it is in memory here (the
            // one just stored), without parsing the copy that comes back by pub/sub. The result
            // is kept as the JSON just written, so the view they send splices it in instead of
            // serializing the result a second time (as the memory store's view does once).
            let snap = || Snapshot {
                id: id.to_string(),
                kind: st.kind,
                status: st.status,
                progress,
                output: st.output.map(|o| stored_copy(o, &bytes)),
                error: st.error.cloned(),
                scene: st
                    .scene
                    .filter(|_| st.status == JobStatus::Succeeded)
                    .map(|s| Arc::new(s.clone())),
                attempts: st.attempts,
            };
            self.keep_final(id, len, snap);
        }
        Ok(if written == 1 {
            Written::Wrote
        } else {
            Written::Existing
        })
    }

    /// Fails the job with [`store_full_problem`] through the script allowed to run while Redis
    /// is out of memory (the record is small), so that it ends now instead of after leases.
    pub(super) fn write_store_full(&self, conn: &mut BlockingConn, w: &FinalWrite<'_>) {
        self.mark_full();
        self.stats
            .store_full_failures
            .fetch_add(1, Ordering::Relaxed);
        let problem = store_full_problem();
        let failed = FinalWrite {
            state: FinalState {
                error: Some(&problem),
                output: None,
                scene: None,
                status: JobStatus::Failed,
                ..w.state
            },
            publish: true,
            ..*w
        };
        tracing::error!(job = %w.id, "Redis is out of memory: failing the job as store-full");
        if let Err(e) = self.write_final(conn, &failed, true) {
            tracing::error!(job = %w.id, error = %e, "could not store the store-full failure either");
        }
    }

    /// Retries a final write until it lands or the lease is over (then another replica re-runs the
    /// job, which computes the same result).
    pub(super) fn write_final_retrying(&self, conn: &mut BlockingConn, w: &FinalWrite<'_>) {
        let until = Instant::now() + self.lease;
        let mut wait = Duration::from_millis(50);
        loop {
            match self.write_final(conn, w, false) {
                Ok(_) => return,
                Err(e) if is_oom(&e) => {
                    self.write_store_full(conn, w);
                    return;
                }
                Err(e) if Instant::now() < until => {
                    tracing::warn!(job = %w.id, error = %e, "could not store the result yet; retrying");
                    std::thread::sleep(wait);
                    wait = (wait * 2).min(Duration::from_secs(1));
                }
                Err(e) => {
                    tracing::error!(job = %w.id, error = %e, "gave up storing the result; another replica will re-run the job");
                    return;
                }
            }
        }
    }

    /// Stores what a run of a job came to: its final record, or, for a run stopped by this
    /// replica's shutdown (not by a client), the job handed back to the queue.
    pub(super) fn store_result(&self, conn: &mut BlockingConn, end: RunEnd<'_>) {
        let id = end.id;
        let (status, output, error) = outcome(id, end.result);
        if status == JobStatus::Cancelled && self.draining.load(Ordering::SeqCst) {
            let user: bool = conn
                .call(|c| redis::cmd("EXISTS").arg(self.keys.cancel(id)).query(c))
                .unwrap_or(false);
            if !user {
                // Stopped by this replica's shutdown, not by a client: hand the job back at once
                // (a shutdown is not a lost worker).
                if self.hand_back(conn, end.entry, id, end.attempt_counted) {
                    self.stats.requeued.fetch_add(1, Ordering::Relaxed);
                }
                return;
            }
        }
        let w = FinalWrite {
            entry: end.entry,
            id,
            state: FinalState {
                kind: end.kind,
                status,
                output: output.as_ref(),
                error: error.as_ref(),
                scene: end.scene,
                attempts: 0,
            },
            publish: end.publish,
            attempt: end.attempt,
        };
        self.write_final_retrying(conn, &w);
        timing::step(id, "stored");
    }

    /// Acknowledges and deletes a stream entry, and its binding to a job.
    pub(super) fn ack(&self, conn: &mut BlockingConn, entry: &str) -> redis::RedisResult<()> {
        conn.call(|c| {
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
                .cmd("HDEL")
                .arg(&self.keys.bound)
                .arg(entry)
                .ignore()
                .query::<()>(c)
        })
    }

    /// Gives a job this worker took back to the queue at once (this replica is shutting down, or
    /// has no memory for it now): a new entry, the job first in its tenant's queue, the attempt
    /// not counted (`counted`: the start script counted it, so it is taken back).
    fn hand_back(&self, conn: &mut BlockingConn, entry: &str, id: &str, counted: bool) -> bool {
        let r: redis::RedisResult<i64> =
            conn.call(|c| handback_cmd(&self.keys, entry, id, counted).query(c));
        r.is_ok()
    }

    /// No memory for the job now: back to the queue, and a pause before this worker reads again
    /// (another replica, or this one a moment later, takes it).
    pub(super) fn defer(&self, conn: &mut BlockingConn, entry: &str, id: &str, counted: bool) {
        tracing::warn!(job = %id, "memory budget spent: handing the job back to the queue");
        if self.hand_back(conn, entry, id, counted) {
            self.stats.deferred.fetch_add(1, Ordering::Relaxed);
        }
        std::thread::sleep(BUSY_PAUSE);
    }
}
