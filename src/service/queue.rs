//! The in-memory job queue: a bounded queue that serves tenants in turn ([`FairQueue`]) feeding
//! a pool of worker threads, and the job table with its TTL.
//!
//! Jobs run on plain OS threads (the work is CPU-bound). The table is bounded in time (TTL), in
//! count and in the (estimated) bytes its finished jobs hold, and an expired id leaves a small
//! tombstone (also bounded) so a client learns "expired" rather than "never existed".

use super::budget::Permit;
use super::fair::{FairQueue, PushError, Turn};
use super::job::{
    JobConfig, JobKind, JobStatus, Output, PreparedJob, Progress, Snapshot, SubmitError,
    new_job_id, snapshot_bytes,
};
use super::metrics::Registry;
use super::priority::{lower_thread_priority, run_at_share};
use super::run::{outcome, run_work};
use super::tenant::ANONYMOUS;
use crate::cancel::Cancel;
use crate::pipeline::{PlanError, Stage};
use crate::scene::Scene;
use std::collections::{HashMap, HashSet, VecDeque};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::watch;

struct Entry {
    snap: Snapshot,
    cancel: Cancel,
    finished_at: Option<Instant>,
    tx: watch::Sender<u64>,
    /// Estimated heap bytes of the finished snapshot (0 until final).
    bytes: usize,
    /// Time the job's clock had run before it was queued (reading, parsing, validation).
    spent_before: Duration,
    /// The job input's share of the memory budget, given back when the job ends.
    hold: Option<Permit>,
}

struct Table {
    jobs: HashMap<String, Entry>,
    finished: VecDeque<String>,
    /// Sum of `Entry::bytes` over the table.
    retained_bytes: usize,
    tombstones: HashSet<String>,
    tomb_order: VecDeque<String>,
}

const MAX_TOMBSTONES: usize = 100_000;

/// The in-memory queue, its worker pool and its job table.
pub struct MemoryQueue {
    cfg: JobConfig,
    table: Mutex<Table>,
    waiting: Arc<FairQueue<(String, PreparedJob)>>,
    queued: AtomicUsize,
    running: AtomicUsize,
    workers_alive: AtomicUsize,
    draining: AtomicBool,
    metrics: Arc<Registry>,
    threads: Mutex<Vec<std::thread::JoinHandle<()>>>,
}

impl MemoryQueue {
    /// Starts the worker pool.
    pub fn start(cfg: JobConfig, metrics: Arc<Registry>) -> Arc<MemoryQueue> {
        let waiting = Arc::new(FairQueue::with_reserve(
            cfg.queue.max(1),
            cfg.workers.max(1),
            cfg.reserve_window,
        ));
        let jobs = Arc::new(MemoryQueue {
            table: Mutex::new(Table {
                jobs: HashMap::new(),
                finished: VecDeque::new(),
                retained_bytes: 0,
                tombstones: HashSet::new(),
                tomb_order: VecDeque::new(),
            }),
            waiting: waiting.clone(),
            queued: AtomicUsize::new(0),
            running: AtomicUsize::new(0),
            workers_alive: AtomicUsize::new(0),
            draining: AtomicBool::new(false),
            metrics,
            threads: Mutex::new(Vec::new()),
            cfg,
        });
        for w in 0..jobs.cfg.workers.max(1) {
            let (jobs2, rx) = (jobs.clone(), waiting.clone());
            // Counted when spawned, so readiness does not race the thread's start.
            jobs.workers_alive.fetch_add(1, Ordering::SeqCst);
            let h = std::thread::Builder::new()
                .name(format!("quayplan-worker-{w}"))
                .spawn(move || worker(jobs2, rx))
                .expect("spawn worker thread");
            jobs.threads.lock().unwrap().push(h);
        }
        jobs
    }

    pub fn config(&self) -> &JobConfig {
        &self.cfg
    }

    fn new_id(&self) -> String {
        new_job_id()
    }

    /// Queues work; answers the new id.
    pub fn submit(
        &self,
        kind: JobKind,
        work: PreparedJob,
        scene: Option<Arc<Scene>>,
    ) -> Result<String, SubmitError> {
        self.submit_held(kind, work, scene, Instant::now(), None)
    }

    /// [`MemoryQueue::submit_for`] of the anonymous tenant.
    pub fn submit_held(
        &self,
        kind: JobKind,
        work: PreparedJob,
        scene: Option<Arc<Scene>>,
        started: Instant,
        hold: Option<Permit>,
    ) -> Result<String, SubmitError> {
        self.submit_for(ANONYMOUS, kind, work, scene, started, hold)
    }

    /// [`MemoryQueue::submit`] for a tenant (the queue serves tenants in turn), with the instant
    /// the job's clock started (the time limit counts from it) and the budget permit its input
    /// holds until the job ends.
    pub fn submit_for(
        &self,
        tenant: &str,
        kind: JobKind,
        work: PreparedJob,
        scene: Option<Arc<Scene>>,
        started: Instant,
        hold: Option<Permit>,
    ) -> Result<String, SubmitError> {
        if self.draining.load(Ordering::SeqCst) {
            return Err(SubmitError::ShuttingDown);
        }
        self.sweep();
        let id = self.new_id();
        let (tx, _) = watch::channel(0u64);
        let entry = Entry {
            snap: Snapshot {
                id: id.clone(),
                kind,
                status: JobStatus::Queued,
                progress: Progress {
                    stage: Stage::Queued,
                    fraction: 0.0,
                },
                output: None,
                error: None,
                scene,
                attempts: 0,
            },
            cancel: Cancel::new(),
            finished_at: None,
            tx,
            bytes: 0,
            spent_before: started.elapsed(),
            hold,
        };
        // Insert first so a fast worker finds the entry; remove again if the queue refuses.
        self.table.lock().unwrap().jobs.insert(id.clone(), entry);
        self.queued.fetch_add(1, Ordering::SeqCst);
        match self.waiting.try_push(tenant, (id.clone(), work)) {
            Ok(()) => {
                self.metrics.set_queue(
                    self.queued.load(Ordering::SeqCst),
                    self.running.load(Ordering::SeqCst),
                );
                Ok(id)
            }
            Err(PushError::Full) => self.refuse(&id, SubmitError::QueueFull),
            Err(PushError::Closed) => self.refuse(&id, SubmitError::ShuttingDown),
        }
    }

    fn refuse(&self, id: &str, e: SubmitError) -> Result<String, SubmitError> {
        self.queued.fetch_sub(1, Ordering::SeqCst);
        self.table.lock().unwrap().jobs.remove(id);
        Err(e)
    }

    /// The job's snapshot, `Expired` for an evicted id, None for an unknown one.
    pub fn get(&self, id: &str) -> Option<Snapshot> {
        self.sweep();
        let t = self.table.lock().unwrap();
        if let Some(e) = t.jobs.get(id) {
            return Some(e.snap.clone());
        }
        t.tombstones.contains(id).then(|| Snapshot {
            id: id.to_string(),
            kind: JobKind::Plan,
            status: JobStatus::Expired,
            progress: Progress {
                stage: Stage::Done,
                fraction: 1.0,
            },
            output: None,
            error: None,
            scene: None,
            attempts: 0,
        })
    }

    /// A receiver that changes whenever the job does.
    pub fn subscribe(&self, id: &str) -> Option<watch::Receiver<u64>> {
        self.table
            .lock()
            .unwrap()
            .jobs
            .get(id)
            .map(|e| e.tx.subscribe())
    }

    /// Cancels a queued or running job. Ok(snapshot) after the request; Err(status) if already final.
    pub fn cancel(&self, id: &str) -> Option<Result<Snapshot, JobStatus>> {
        let mut t = self.table.lock().unwrap();
        let e = t.jobs.get_mut(id)?;
        if e.snap.status.is_final() {
            return Some(Err(e.snap.status));
        }
        e.cancel.cancel();
        if e.snap.status == JobStatus::Queued {
            // The worker will skip it; mark it now so the client sees it at once.
            e.snap.status = JobStatus::Cancelled;
            e.finished_at = Some(Instant::now());
            e.hold = None;
            e.bytes = snapshot_bytes(&e.snap);
            let (snap, bytes) = (e.snap.clone(), e.bytes);
            e.tx.send_modify(|v| *v += 1);
            t.retained_bytes += bytes;
            t.finished.push_back(id.to_string());
            self.metrics.job_finished(snap.kind, JobStatus::Cancelled);
            return Some(Ok(snap));
        }
        Some(Ok(e.snap.clone()))
    }

    /// Whether the service can take work: workers alive and the queue not full.
    pub fn ready(&self) -> bool {
        !self.draining.load(Ordering::SeqCst)
            && self.workers_alive.load(Ordering::SeqCst) > 0
            && self.queued.load(Ordering::SeqCst) < self.cfg.queue.max(1)
    }

    pub fn queued(&self) -> usize {
        self.queued.load(Ordering::SeqCst)
    }

    pub fn running(&self) -> usize {
        self.running.load(Ordering::SeqCst)
    }

    pub fn is_draining(&self) -> bool {
        self.draining.load(Ordering::SeqCst)
    }

    /// Stops taking work, waits up to `grace` for queued and running jobs, then cancels the rest and
    /// waits for the workers to stop.
    pub fn drain(&self, grace: Duration) {
        self.draining.store(true, Ordering::SeqCst);
        self.waiting.end_reserve();
        let until = Instant::now() + grace;
        while Instant::now() < until && self.queued() + self.running() > 0 {
            std::thread::sleep(Duration::from_millis(20));
        }
        {
            let t = self.table.lock().unwrap();
            for e in t.jobs.values() {
                if !e.snap.status.is_final() {
                    e.cancel.cancel();
                }
            }
        }
        // Closing the queue ends the workers once they finish their current job.
        self.waiting.close();
        let handles: Vec<_> = self.threads.lock().unwrap().drain(..).collect();
        for h in handles {
            let _ = h.join();
        }
    }

    /// Estimated bytes the finished jobs hold now (see [`JobConfig::max_retained_bytes`]).
    pub fn retained_bytes(&self) -> usize {
        self.table.lock().unwrap().retained_bytes
    }

    /// Evicts finished jobs past the TTL, over the count, or over the byte budget.
    pub fn sweep(&self) {
        let mut t = self.table.lock().unwrap();
        let now = Instant::now();
        while let Some(id) = t.finished.front().cloned() {
            let expired = t
                .jobs
                .get(&id)
                .and_then(|e| e.finished_at)
                .is_none_or(|f| now.duration_since(f) >= self.cfg.result_ttl);
            let over_bytes = t.finished.len() > 1 && t.retained_bytes > self.cfg.max_retained_bytes;
            if !(expired || over_bytes || t.finished.len() > self.cfg.max_finished) {
                break;
            }
            t.finished.pop_front();
            if let Some(e) = t.jobs.remove(&id) {
                t.retained_bytes -= e.bytes;
                if t.tomb_order.len() >= MAX_TOMBSTONES
                    && let Some(old) = t.tomb_order.pop_front()
                {
                    t.tombstones.remove(&old);
                }
                t.tombstones.insert(id.clone());
                t.tomb_order.push_back(id);
            }
        }
    }

    fn update(&self, id: &str, f: impl FnOnce(&mut Entry)) {
        let mut t = self.table.lock().unwrap();
        let mut finished = None;
        if let Some(e) = t.jobs.get_mut(id) {
            let was_final = e.snap.status.is_final();
            f(e);
            if !was_final && e.snap.status.is_final() {
                e.finished_at = Some(Instant::now());
                e.hold = None;
                e.bytes = snapshot_bytes(&e.snap);
                finished = Some(e.bytes);
                self.metrics.job_finished(e.snap.kind, e.snap.status);
            }
            e.tx.send_modify(|v| *v += 1);
        }
        if let Some(bytes) = finished {
            t.retained_bytes += bytes;
            t.finished.push_back(id.to_string());
        }
    }

    fn progress(&self, id: &str, stage: Stage, fraction: f64) {
        self.update(id, |e| {
            if !e.snap.status.is_final() {
                e.snap.progress = Progress { stage, fraction };
            }
        });
    }
}

fn execute(
    jobs: &MemoryQueue,
    id: &str,
    work: &PreparedJob,
    cancel: &Cancel,
) -> Result<Output, PlanError> {
    run_work(
        work,
        &|s: Stage, f: f64| jobs.progress(id, s, f),
        &jobs.metrics,
        cancel,
    )
}

fn worker(jobs: Arc<MemoryQueue>, rx: Arc<FairQueue<(String, PreparedJob)>>) {
    // Planning yields the cores to the async threads (probes, small requests) when they need them.
    lower_thread_priority();
    while let Some(Turn {
        tenant,
        item: (id, work),
        working,
    }) = rx.pop()
    {
        run_one(&jobs, &id, &work, working);
        drop(work);
        rx.done(&tenant);
    }
    jobs.workers_alive.fetch_sub(1, Ordering::SeqCst);
}

/// Runs one job the queue gave (skipped when cancelled while queued or evicted), its tenant
/// having `working` jobs at work with it (its CPU share: [`run_at_share`]).
fn run_one(jobs: &MemoryQueue, id: &str, work: &PreparedJob, working: usize) {
    jobs.queued.fetch_sub(1, Ordering::SeqCst);
    let cancel = {
        let mut t = jobs.table.lock().unwrap();
        match t.jobs.get_mut(id) {
            Some(e) if e.snap.status == JobStatus::Queued => {
                e.snap.status = JobStatus::Running;
                e.snap.attempts = 1;
                e.tx.send_modify(|v| *v += 1);
                Some((e.cancel.clone(), e.spent_before))
            }
            _ => None, // cancelled while queued, or evicted
        }
    };
    let Some((token, spent_before)) = cancel else {
        return;
    };
    jobs.running.fetch_add(1, Ordering::SeqCst);
    jobs.metrics.set_queue(jobs.queued(), jobs.running());
    // The time limit rides on the same token as cancellation; the request's reading, parsing
    // and validation count against it (the wait in the queue does not).
    let token =
        token.and_deadline(Instant::now() + jobs.cfg.job_timeout.saturating_sub(spent_before));
    let result = catch_unwind(AssertUnwindSafe(|| {
        run_at_share(working, || execute(jobs, id, work, &token))
    }));
    let (status, output, error) = outcome(id, result);
    jobs.running.fetch_sub(1, Ordering::SeqCst);
    jobs.update(id, |e| {
        e.snap.status = status;
        e.snap.output = output;
        e.snap.error = error;
        if status == JobStatus::Succeeded {
            e.snap.progress = Progress {
                stage: Stage::Done,
                fraction: 1.0,
            };
        }
    });
    jobs.metrics.set_queue(jobs.queued(), jobs.running());
}
