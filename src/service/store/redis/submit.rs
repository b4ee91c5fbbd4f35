//! Submitting a job (one script queues it, or also delivers it to this replica's direct run)
//! and cancelling one. A submit carries a deadline on Redis's own clock: a script that reaches
//! Redis after it (a stalled Redis) queues nothing, so a client answered 503 has no job.

use super::finish::is_oom;
use super::record::kind_str;
use super::scripts::{SubmitAnswer, SubmitCall, Submitted, submit_cmd};
use super::store::RedisStore;
use super::timing;
use super::work::{DirectRun, PREPARED_MAX_BYTES, PreparedWork};
use crate::cancel::Cancel;
use crate::service::job::{JobStatus, Snapshot, SubmitError};
use crate::service::store::{NewJob, Unavailable};
use redis::Value;
use std::sync::Arc;
use std::sync::atomic::{AtomicU8, Ordering};
use std::time::{Duration, Instant};

/// How long a submission waits for Redis before answering 503.
pub const SUBMIT_TIMEOUT: Duration = Duration::from_millis(1000);
/// The submit script refuses to run this long after it was sent (on Redis's clock): shorter
/// than [`SUBMIT_TIMEOUT`] by the time its answer needs to come back.
pub const SUBMIT_DEADLINE: Duration = Duration::from_millis(750);

impl RedisStore {
    pub(super) async fn enqueue_async(&self, job: NewJob) -> Result<String, SubmitError> {
        if self.draining.load(Ordering::SeqCst) {
            return Err(SubmitError::ShuttingDown);
        }
        if !self.up.load(Ordering::SeqCst) {
            return Err(SubmitError::Unavailable);
        }
        if self.stats.full.load(Ordering::SeqCst) {
            self.stats
                .store_full_refusals
                .fetch_add(1, Ordering::Relaxed);
            return Err(SubmitError::StoreFull);
        }
        let Some(request) = job.request else {
            // Another replica could not run it: this store needs the request body.
            return Err(SubmitError::Unavailable);
        };
        let id = uuid::Uuid::new_v4().simple().to_string();
        timing::step(&id, "accepted");
        let key = job.idempotency_key.unwrap_or_default();
        let deadline_ms = (timing::now_ms() as i64
            + self.clock_offset_ms.load(Ordering::Relaxed)
            + SUBMIT_DEADLINE.as_millis() as i64)
            .max(1) as u64;
        // A client waits and a worker slot of this replica is free: the plan starts now, beside
        // the submit script, whose round trip (and fsync) is then off the client's path. The
        // script delivers the entry to this replica's direct consumer in the same step, or
        // answers that it did not (a job was waiting, the queue is full, the key is known).
        let (tenant, body_hash) = (job.tenant, job.body_hash);
        let direct = match (job.wait && self.slots.try_take(&tenant), self.me.upgrade()) {
            (true, Some(me)) => {
                let cancel = Cancel::new();
                let (tx, rx) = std::sync::mpsc::channel();
                let run = DirectRun {
                    id: id.clone(),
                    tenant: tenant.clone(),
                    work: job.work,
                    hold: job.hold,
                    cancel: cancel.clone(),
                    entry: rx,
                };
                if self.to_direct.lock().unwrap().send(run).is_err() {
                    // The direct threads have stopped: this replica is shutting down.
                    self.slots.free(&tenant);
                    return Err(SubmitError::ShuttingDown);
                }
                Some((me, cancel, tx))
            }
            (slot, _) => {
                if slot {
                    self.slots.free(&tenant);
                }
                // Kept for this replica's own worker, before the entry exists (the worker may
                // take it before the script's answer is back here).
                if job
                    .hold
                    .as_ref()
                    .is_none_or(|h| h.bytes() <= PREPARED_MAX_BYTES)
                {
                    let work = PreparedWork {
                        id: id.clone(),
                        work: job.work,
                        hold: job.hold,
                        at: Instant::now(),
                    };
                    let max = self.cfg.workers.max(1) * 2;
                    self.prepared.lock().unwrap().keep(work, max);
                }
                None
            }
        };
        let cmd = submit_cmd(
            &self.keys,
            SubmitCall {
                id: &id,
                kind: kind_str(job.kind),
                request,
                key: &key,
                bound: self.cfg.queue.max(1),
                job_ttl_s: self.job_ttl_s(),
                // Until the job ends; then the finish script gives the key the result's TTL.
                key_ttl_s: self.job_ttl_s(),
                direct_consumer: match direct {
                    Some(_) => self.direct_consumer(),
                    None => String::new(),
                },
                tenant: &tenant,
                body_hash: &body_hash,
                deadline_ms,
                quota: self.cfg.tenant_quota,
            },
        );
        // The script's reply and this replica's timeout race for the answer (`Decided`): a reply
        // that loses (the client was told 503) has its job withdrawn, and so has a submit whose
        // reply never comes (its script may have run before Redis stalled).
        let decided = Arc::new(AtomicU8::new(Decided::PENDING));
        let run = id.clone();
        let r: Answer = match (direct, self.me.upgrade()) {
            (Some((me, cancel, tx)), _) => {
                // In a task of its own, so that the direct run learns the answer even if this
                // request is dropped meanwhile (its client gone): had the entry been delivered
                // to this replica with nobody told, it would wait for the lease.
                let race = decided.clone();
                let task = self.rt.spawn(async move {
                    let mut conn = me.conn();
                    let r: Answer = cmd.query_async(&mut conn).await;
                    let in_time = Decided::take(&race, Decided::ANSWERED);
                    match &r {
                        Ok(a) if a.outcome == Submitted::Delivered && in_time => {
                            // Cancellable by a client from now on (nobody knew the id before).
                            me.cancels.lock().unwrap().insert(run, cancel);
                            me.stats.direct_runs.fetch_add(1, Ordering::Relaxed);
                            let _ = tx.send(Some(a.entry.clone()));
                        }
                        _ => {
                            // Not this replica's to run: the direct run stops. A worker takes
                            // the entry if it was queued, and parses the stored request.
                            cancel.cancel();
                            let _ = tx.send(None);
                            if !in_time {
                                me.clone().after_timeout(run, &r).await;
                            }
                        }
                    }
                    r
                });
                self.await_submit(task, &decided).await
            }
            (None, Some(me)) => {
                let race = decided.clone();
                let task = self.rt.spawn(async move {
                    let mut conn = me.conn();
                    let r: Answer = cmd.query_async(&mut conn).await;
                    if !Decided::take(&race, Decided::ANSWERED) {
                        me.clone().after_timeout(run, &r).await;
                    }
                    r
                });
                self.await_submit(task, &decided).await
            }
            (None, None) => Err(redis::RedisError::from((
                redis::ErrorKind::Client,
                "the store is shutting down",
            ))),
        };
        if !matches!(&r, Ok(a) if a.outcome == Submitted::Queued) {
            // Not queued, or an existing job answered: no worker will ask for it.
            let _ = self.prepared.lock().unwrap().take(&id);
        }
        match r {
            Ok(a) => match a.outcome {
                Submitted::QueueFull => Err(SubmitError::QueueFull),
                Submitted::KeyReused => Err(SubmitError::KeyReused),
                Submitted::TenantQuota => Err(SubmitError::TenantQuota {
                    limit: self.cfg.tenant_quota,
                }),
                Submitted::Late => {
                    self.stats.late_submits.fetch_add(1, Ordering::Relaxed);
                    tracing::warn!("the submit reached Redis after its deadline: nothing queued");
                    Err(SubmitError::Unavailable)
                }
                Submitted::Delivered => {
                    timing::step(&a.id, "queued");
                    self.remember_owner(&a.id, &tenant);
                    Ok(a.id)
                }
                Submitted::Queued | Submitted::Existing => {
                    timing::step(&a.id, "queued");
                    self.remember_owner(&a.id, &tenant);
                    // A worker the reserve holds may take it now.
                    self.slots.touch(&tenant);
                    self.stats.waiting.fetch_add(1, Ordering::Relaxed);
                    Ok(a.id)
                }
            },
            Err(e) if is_oom(&e) => {
                self.mark_full();
                self.stats
                    .store_full_refusals
                    .fetch_add(1, Ordering::Relaxed);
                Err(SubmitError::StoreFull)
            }
            Err(e) => {
                tracing::warn!(error = %e, "could not queue the job on Redis");
                Err(SubmitError::Unavailable)
            }
        }
    }

    pub(super) async fn cancel_async(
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
            self.write_final_async(&mut conn, id, snap.kind, JobStatus::Cancelled)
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
}

type Answer = redis::RedisResult<SubmitAnswer>;

/// Whether a submit's job may exist although its client was told 503: its script queued it, or
/// its reply never came.
fn may_be_queued(r: &Answer) -> bool {
    match r {
        Ok(a) => matches!(a.outcome, Submitted::Queued | Submitted::Delivered),
        Err(_) => true,
    }
}

/// Who decided a submit's answer: its script's reply or this replica's timeout, whichever came
/// first (the other learns it lost).
struct Decided;

impl Decided {
    const PENDING: u8 = 0;
    const ANSWERED: u8 = 1;
    const GAVE_UP: u8 = 2;

    /// Decides as `who` unless the other decided first.
    fn take(state: &AtomicU8, who: u8) -> bool {
        state
            .compare_exchange(Self::PENDING, who, Ordering::SeqCst, Ordering::SeqCst)
            .is_ok()
    }
}

impl RedisStore {
    /// A submit's answer that came after its client was told 503: a job that may be queued is
    /// withdrawn; a script that ran past its deadline is counted (it queued nothing).
    async fn after_timeout(self: Arc<Self>, id: String, r: &Answer) {
        if may_be_queued(r) {
            self.withdraw(id).await;
        } else if matches!(r, Ok(a) if a.outcome == Submitted::Late) {
            self.stats.late_submits.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// The submit task's answer, or a timeout after [`SUBMIT_TIMEOUT`] unless its reply decided
    /// first (then that reply).
    async fn await_submit(
        &self,
        mut task: tokio::task::JoinHandle<Answer>,
        decided: &AtomicU8,
    ) -> Answer {
        let joined = match tokio::time::timeout(SUBMIT_TIMEOUT, &mut task).await {
            Ok(j) => j,
            Err(_) if Decided::take(decided, Decided::GAVE_UP) => return Err(submit_timeout()),
            Err(_) => task.await,
        };
        joined.unwrap_or_else(|_| {
            Err(redis::RedisError::from((
                redis::ErrorKind::Client,
                "the submit task did not finish",
            )))
        })
    }
}

fn submit_timeout() -> redis::RedisError {
    redis::RedisError::from((redis::ErrorKind::Io, "the submit timed out"))
}
