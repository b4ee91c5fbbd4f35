//! The worker threads: each takes one entry at a time on its own blocking connection (a job
//! whose lease expired first, else a new one), runs it on a worker slot and stores its result.
//! The start script's place on the path: docs/redis-store.md ("The `?wait` path").

use super::config::{BLOCK_MS, MAX_ATTEMPTS, PING_EVERY};
use super::conn::BlockingConn;
use super::finish::{FinalWrite, RunEnd, is_oom};
use super::keys::GROUP;
use super::record::{FinalState, parse_kind};
use super::reply::{StreamEntry, entries};
use super::scripts::{StartAnswer, start_cmd};
use super::slots::SlotGuard;
use super::store::RedisStore;
use super::timing;
use super::turns::{Claimed, claim_cmd};
use super::work::ProgressReport;
use super::work::{kind_of, prepare, scene_of, work_input_bytes};
use crate::cancel::Cancel;
use crate::pipeline::Stage;
use crate::scene::Scene;
use crate::service::budget::{self, Permit};
use crate::service::error::Problem;
use crate::service::job::{JobKind, JobStatus, Progress};
use crate::service::priority::run_at_share;
use crate::service::run::run_work;
use crate::service::store::JobStore;
use axum::http::StatusCode;
use redis::Value;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// How often a worker looks for entries whose lease expired (`XAUTOCLAIM`), at most.
const CLAIM_EVERY: Duration = Duration::from_secs(1);
/// How often a worker the reserve holds asks again at most, for jobs queued by other replicas
/// (this replica's own submits and ends wake it at once).
const HELD_LOOK_EVERY: Duration = Duration::from_millis(20);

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

/// A stream entry a worker took, and whether it was claimed from another consumer.
struct Taken {
    entry: StreamEntry,
    claimed: bool,
}

/// A taken entry with the job it runs, and whether this worker bound it (else it was bound
/// before: a takeover, whose prepared work is not this replica's to use).
struct BoundEntry {
    entry: StreamEntry,
    fresh: bool,
    /// Its tenant's running jobs across the replicas, this one included, while another tenant
    /// was active here lately; else 1 (its CPU share: [`crate::service::priority::run_at_share`]).
    running: usize,
}

impl RedisStore {
    pub(super) fn worker(self: Arc<Self>, n: usize) {
        // As the memory store's workers: planning yields the cores to the async threads (probes,
        // small requests) when they need them.
        crate::service::priority::lower_thread_priority();
        let consumer = format!("{}-w{n}", self.consumer);
        let mut conn = BlockingConn::new(&self.client);
        let mut backoff = Duration::from_millis(50);
        let mut last_claim = Instant::now() - CLAIM_EVERY;
        while !self.draining.load(Ordering::SeqCst) {
            if !self.up.load(Ordering::SeqCst) {
                std::thread::sleep(PING_EVERY);
                continue;
            }
            match self.next_entry(&mut conn, &consumer, &mut last_claim) {
                Ok(Some(Taken { entry, claimed })) => {
                    backoff = Duration::from_millis(50);
                    let Some((bound, mut slot)) = self.bind(&mut conn, &consumer, entry) else {
                        continue;
                    };
                    if claimed {
                        tracing::warn!(job = %bound.entry.job_id, "lease expired: taking the job over");
                    }
                    timing::step(&bound.entry.job_id, "taken");
                    self.run_entry(&mut conn, bound, &mut slot);
                }
                Ok(None) => backoff = Duration::from_millis(50),
                Err(e) => {
                    if e.code() == Some("NOGROUP") {
                        self.ensure_group_blocking(&mut conn);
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

    fn ensure_group_blocking(&self, conn: &mut BlockingConn) {
        let r: redis::RedisResult<Value> = conn.call(|c| {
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

    /// A job whose lease expired (looked for at most every [`CLAIM_EVERY`]), else a new one
    /// (blocking up to a second).
    fn next_entry(
        &self,
        conn: &mut BlockingConn,
        consumer: &str,
        last_claim: &mut Instant,
    ) -> redis::RedisResult<Option<Taken>> {
        let mut found = Vec::new();
        if last_claim.elapsed() >= CLAIM_EVERY {
            *last_claim = Instant::now();
            let claimed: Value = conn.call(|c| {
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
            if let Some(entry) = found.pop() {
                self.stats.claims.fetch_add(1, Ordering::Relaxed);
                return Ok(Some(Taken {
                    entry,
                    claimed: true,
                }));
            }
        }
        let read: Value = conn.call(|c| {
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
        Ok(found.pop().map(|entry| Taken {
            entry,
            claimed: false,
        }))
    }

    /// The job a delivered entry runs ([`super::turns::CLAIM_LUA`]), with the slot it runs on:
    /// the next one in the tenants' turns, or the one it was bound to before (a takeover). The
    /// entry is bound only once a slot can run it, so that the turns are taken when the work
    /// starts. On the last free slot, the reserve passes over the tenants at work here; while
    /// only they wait, the worker keeps the entry and looks again when a slot is freed, a
    /// tenant is active here, or after [`HELD_LOOK_EVERY`]. None when there is nothing to run
    /// (the entry is acknowledged) or Redis did not answer (it stays pending, claimed after
    /// the lease).
    fn bind<'s>(
        &'s self,
        conn: &mut BlockingConn,
        consumer: &str,
        entry: StreamEntry,
    ) -> Option<(BoundEntry, SlotGuard<'s>)> {
        loop {
            let mut slot = self.slots.take();
            let binding = self.slots.binding();
            let skip = if self.draining.load(Ordering::SeqCst) {
                Vec::new()
            } else {
                slot.skip()
            };
            let claimed: redis::RedisResult<Claimed> = conn.call(|c| {
                claim_cmd(
                    &self.keys,
                    &entry.entry_id,
                    self.job_ttl_s(),
                    consumer,
                    &skip,
                )
                .query(c)
            });
            if let Ok(c) = &claimed
                && !c.job.is_empty()
            {
                slot.assign(&c.tenant);
            }
            drop(binding);
            match claimed {
                Ok(c) if c.held => {
                    slot.release();
                    self.slots.wait_change(HELD_LOOK_EVERY);
                }
                Ok(c) if c.job.is_empty() => {
                    let _ = self.ack(conn, &entry.entry_id);
                    return None;
                }
                Ok(c) => {
                    let bound = BoundEntry {
                        entry: StreamEntry {
                            entry_id: entry.entry_id,
                            job_id: c.job,
                        },
                        fresh: c.fresh,
                        // A tenant alone keeps its jobs at the worker's priority.
                        running: if self.slots.others_active(&c.tenant) {
                            c.running
                        } else {
                            1
                        },
                    };
                    return Some((bound, slot));
                }
                Err(e) => {
                    tracing::warn!(error = %e, "could not claim a job for a queue entry; it is retried after the lease");
                    return None;
                }
            }
        }
    }

    /// A permit for parsing and preparing a stored request of `len` bytes (its peak); `Err(true)`
    /// if it could never fit.
    fn parse_permit(&self, len: usize) -> Result<Permit, bool> {
        self.budget
            .try_acquire(len.saturating_mul(budget::PARSE_FACTOR))
            .map_err(|e| e.never)
    }

    /// What [`super::scripts::START_LUA`] answered decides whether the job runs (or its result is
    /// stored): the job's kind if so; otherwise the entry is dealt with here (acknowledged when
    /// there is nothing to run, failed as "worker lost" after its attempts, finished as
    /// cancelled).
    fn kind_to_run(
        &self,
        conn: &mut BlockingConn,
        entry: &str,
        id: &str,
        start: &StartAnswer,
    ) -> Option<JobKind> {
        let (true, Some(kind)) = (start.run, parse_kind(&start.kind)) else {
            // Finished already (its worker died between the result and the ack), cancelled while
            // queued, or expired: nothing to run.
            let _ = self.ack(conn, entry);
            return None;
        };
        let status = if start.attempts > MAX_ATTEMPTS {
            JobStatus::Failed
        } else if start.cancelled {
            JobStatus::Cancelled
        } else {
            return Some(kind);
        };
        let lost = (status == JobStatus::Failed).then(|| {
            self.stats.workers_lost.fetch_add(1, Ordering::Relaxed);
            tracing::error!(job = %id, "job lost its worker {MAX_ATTEMPTS} times: failing it");
            worker_lost_problem()
        });
        let w = FinalWrite {
            entry,
            id,
            state: FinalState {
                error: lost.as_ref(),
                ..FinalState::bare(kind, status)
            },
            publish: true,
            attempt: Some(start.attempts),
        };
        self.write_final_retrying(conn, &w);
        None
    }

    /// Runs one entry. A job this replica's handler queued (its prepared work kept here) starts
    /// at once: its start script is sent before the plan and its answer read after it; a job
    /// from elsewhere is read by the start script first. Why: docs/redis-store.md.
    fn run_entry(&self, conn: &mut BlockingConn, bound: BoundEntry, slot: &mut SlotGuard<'_>) {
        let BoundEntry {
            entry:
                StreamEntry {
                    entry_id: entry,
                    job_id: id,
                },
            fresh,
            running,
        } = bound;
        let local = if fresh {
            self.prepared.lock().unwrap().take(&id)
        } else {
            None
        };
        // The run's attempt, its fencing token: from the start script's answer (a local job's
        // comes after its run).
        let (kind, request, mut attempt) = match &local {
            Some(l) => (kind_of(&l.work), Vec::new(), None),
            None => {
                let start: StartAnswer = match conn
                    .call(|c| start_cmd(&self.keys, &id, true).query(c))
                {
                    Ok(p) => p,
                    Err(e) if is_oom(&e) => {
                        self.fail_store_full(conn, &entry, &id);
                        return;
                    }
                    Err(e) => {
                        // Unreadable now: the entry stays pending and is claimed after the lease.
                        tracing::warn!(job = %id, error = %e, "could not read the job; it is retried after the lease");
                        return;
                    }
                };
                timing::step(&id, "started");
                let Some(kind) = self.kind_to_run(conn, &entry, &id, &start) else {
                    return;
                };
                (kind, start.request, Some(start.attempts))
            }
        };
        // The input's memory: this replica's handler holds it for its own job; a stored request
        // is parsed and prepared under a permit of its own, and handed back to the queue when
        // the budget is spent now.
        let (local_work, mut hold) = match local {
            Some(l) => (Some(l.work), l.hold),
            None => match self.parse_permit(request.len()) {
                Ok(p) => (None, Some(p)),
                Err(false) => {
                    self.defer(conn, &entry, &id, true);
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
                    let w = FinalWrite {
                        entry: &entry,
                        id: &id,
                        state: FinalState {
                            error: Some(&p),
                            ..FinalState::bare(kind, JobStatus::Failed)
                        },
                        publish: true,
                        attempt,
                    };
                    self.write_final_retrying(conn, &w);
                    return;
                }
            },
        };
        let is_local = local_work.is_some();
        let token = Cancel::new();
        self.cancels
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
                    self.cancels.lock().unwrap().remove(&id);
                    self.running.fetch_sub(1, Ordering::SeqCst);
                    // A local job's attempt was not counted yet (its start is not sent).
                    self.defer(conn, &entry, &id, !is_local);
                    return;
                }
                if is_local {
                    let packed = start_cmd(&self.keys, &id, false).get_packed_command();
                    if let Err(e) = conn.call(|c| c.send_packed_command(&packed)) {
                        drop(work);
                        self.cancels.lock().unwrap().remove(&id);
                        self.running.fetch_sub(1, Ordering::SeqCst);
                        tracing::warn!(job = %id, error = %e, "could not start the job; it is retried after the lease");
                        return;
                    }
                    start_sent = true;
                    timing::step(&id, "started");
                }
                timing::step(&id, "prepared");
                scene = Some(scene_of(&work));
                let tx = self.progress_tx.clone();
                // A local job was delivered fresh, so its start counts its first attempt.
                let run_attempt = attempt.unwrap_or(1);
                let progress = |stage: Stage, fraction: f64| {
                    let _ = tx.send(ProgressReport {
                        id: id.clone(),
                        attempt: run_attempt,
                        progress: Progress { stage, fraction },
                    });
                };
                catch_unwind(AssertUnwindSafe(|| {
                    run_at_share(running, || {
                        run_work(&work, &progress, &self.metrics, &deadline)
                    })
                }))
            }
            Ok(Err(e)) => Ok(Err(e)),
            Err(panic) => Err(panic),
        };
        timing::step(&id, "computed");
        // The plan is done: its slot is free before its client is answered.
        slot.release();
        // The local job's start answer, before anything else is sent on this connection.
        let start: Option<redis::RedisResult<StartAnswer>> = start_sent.then(|| {
            conn.call(|c| c.recv_response())
                .and_then(|v| redis::from_redis_value(v).map_err(Into::into))
        });
        self.cancels.lock().unwrap().remove(&id);
        self.running.fetch_sub(1, Ordering::SeqCst);
        match &start {
            Some(Ok(s)) => {
                timing::step(&id, "start-answered");
                if self.kind_to_run(conn, &entry, &id, s).is_none() {
                    return;
                }
                attempt = Some(s.attempts);
            }
            // Not known whether it counted: the result is stored anyway (written once, never
            // overwritten, and the same on a re-run).
            // A local job was delivered fresh, so its start counted attempt 1: the write stays
            // fenced by it.
            Some(Err(e)) => {
                attempt = Some(1);
                tracing::warn!(job = %id, error = %e, "no answer to the job's start; storing its result")
            }
            None => {}
        }
        let end = RunEnd {
            entry: &entry,
            id: &id,
            kind,
            result,
            scene: scene.as_ref(),
            attempt_counted: !matches!(start, Some(Err(_))),
            publish: true,
            attempt,
        };
        self.store_result(conn, end);
        drop(hold);
        self.metrics.set_queue(self.queued(), self.running());
    }

    /// Redis refused even the start of a job for want of memory: the job fails as `store-full`
    /// at once (unfenced: its attempt was not counted).
    fn fail_store_full(&self, conn: &mut BlockingConn, entry: &str, id: &str) {
        let kind: Option<String> = conn
            .call(|c| {
                redis::cmd("HGET")
                    .arg(self.keys.job(id))
                    .arg("kind")
                    .query(c)
            })
            .unwrap_or(None);
        let kind = kind
            .as_deref()
            .and_then(parse_kind)
            .unwrap_or(JobKind::Plan);
        let w = FinalWrite {
            entry,
            id,
            state: FinalState::bare(kind, JobStatus::Failed),
            publish: true,
            attempt: None,
        };
        self.write_store_full(conn, &w);
    }
}
