//! The bounded queue, the worker pool, job states and their TTL.
//!
//! Jobs run on plain OS threads (the work is CPU-bound), fed by a bounded channel. The table is
//! bounded in time (TTL), in count and in the (estimated) bytes its finished jobs hold, and an
//! expired id leaves a small tombstone (also bounded) so a client learns "expired" rather than
//! "never existed".

use super::error::Problem;
use super::metrics::Metrics;
use crate::cancel::{Cancel, Stop};
use crate::mission::{MissionResult, PreparedMission};
use crate::pipeline::{
    self, ComparisonResult, PlanError, PlanResult, Prepared, PreparedCompare, Stage,
};
use crate::scene::Scene;
use axum::http::StatusCode;
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, HashSet, VecDeque};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::watch;
use utoipa::ToSchema;

/// Where a job is in its life.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobStatus {
    Queued,
    Running,
    Succeeded,
    Failed,
    Cancelled,
    Expired,
}

impl JobStatus {
    pub fn is_final(self) -> bool {
        !matches!(self, JobStatus::Queued | JobStatus::Running)
    }
    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Queued => "queued",
            JobStatus::Running => "running",
            JobStatus::Succeeded => "succeeded",
            JobStatus::Failed => "failed",
            JobStatus::Cancelled => "cancelled",
            JobStatus::Expired => "expired",
        }
    }
}

/// Which resource a job belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobKind {
    Plan,
    Comparison,
    Mission,
}

impl JobKind {
    pub fn collection(self) -> &'static str {
        match self {
            JobKind::Plan => "plans",
            JobKind::Comparison => "comparisons",
            JobKind::Mission => "missions",
        }
    }

    /// The singular name, for labels and messages ("plan", "comparison", "mission").
    pub fn as_str(self) -> &'static str {
        match self {
            JobKind::Plan => "plan",
            JobKind::Comparison => "comparison",
            JobKind::Mission => "mission",
        }
    }
}

/// The stage and the fraction done, 0..1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Progress {
    pub stage: Stage,
    pub fraction: f64,
}

/// What a finished job produced.
#[derive(Clone, Debug)]
pub enum Output {
    Plan(Arc<PlanResult>),
    Comparison(Arc<ComparisonResult>),
    Mission(Arc<MissionResult>),
    /// A result read back from a shared store (Redis) and kept as the JSON it was stored as: the
    /// job's view sends it as it is, and only a route that needs its fields (exports, plots,
    /// events) parses it ([`Output::typed`]).
    Stored(Arc<StoredOutput>),
}

/// A stored result's JSON, as written by the replica that ran the job: the serialization of its
/// typed result, so the view built from it is byte for byte the one that replica would send.
#[derive(Debug)]
pub struct StoredOutput {
    pub kind: JobKind,
    pub json: Vec<u8>,
}

impl Output {
    /// The kind of job whose result this is.
    pub fn kind(&self) -> JobKind {
        match self {
            Output::Plan(_) => JobKind::Plan,
            Output::Comparison(_) => JobKind::Comparison,
            Output::Mission(_) => JobKind::Mission,
            Output::Stored(s) => s.kind,
        }
    }

    /// The typed result: itself, or a stored one parsed (`None` when its JSON does not parse as
    /// its kind's result).
    pub fn typed(&self) -> Option<Output> {
        let Output::Stored(s) = self else {
            return Some(self.clone());
        };
        let text = &s.json;
        let parsed = match s.kind {
            JobKind::Plan => serde_json::from_slice(text).map(|p| Output::Plan(Arc::new(p))),
            JobKind::Comparison => {
                serde_json::from_slice(text).map(|c| Output::Comparison(Arc::new(c)))
            }
            JobKind::Mission => serde_json::from_slice(text).map(|m| Output::Mission(Arc::new(m))),
        };
        parsed
            .map_err(|e| tracing::error!(error = %e, "a stored result does not parse"))
            .ok()
    }
}

/// The work itself.
pub enum Work {
    Plan(Box<Prepared>),
    Comparison(Box<PreparedCompare>),
    Mission(Box<PreparedMission>),
}

/// A snapshot of one job.
#[derive(Clone, Debug)]
pub struct Snapshot {
    pub id: String,
    pub kind: JobKind,
    pub status: JobStatus,
    pub progress: Progress,
    pub output: Option<Output>,
    pub error: Option<Problem>,
    pub scene: Option<Arc<Scene>>,
}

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
    hold: Option<super::budget::Permit>,
}

/// Pool and table settings.
#[derive(Clone, Debug)]
pub struct JobConfig {
    pub workers: usize,
    pub queue: usize,
    pub job_timeout: Duration,
    pub result_ttl: Duration,
    /// Finished jobs kept at most (oldest evicted first).
    pub max_finished: usize,
    /// Estimated bytes the finished jobs (results and scenes) may hold together; past it the oldest
    /// are evicted, as for `max_finished`. The newest finished job is always kept.
    pub max_retained_bytes: usize,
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

/// The shared job system.
pub struct Jobs {
    cfg: JobConfig,
    table: Mutex<Table>,
    tx: Mutex<Option<SyncSender<(String, Work)>>>,
    queued: AtomicUsize,
    running: AtomicUsize,
    workers_alive: AtomicUsize,
    draining: AtomicBool,
    metrics: Arc<Metrics>,
    threads: Mutex<Vec<std::thread::JoinHandle<()>>>,
}

/// Why a job was not accepted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SubmitError {
    QueueFull,
    ShuttingDown,
    /// The shared store (Redis) cannot be reached: retry later.
    Unavailable,
}

impl Jobs {
    /// Starts the worker pool.
    pub fn start(cfg: JobConfig, metrics: Arc<Metrics>) -> Arc<Jobs> {
        let (tx, rx) = std::sync::mpsc::sync_channel::<(String, Work)>(cfg.queue.max(1));
        let jobs = Arc::new(Jobs {
            table: Mutex::new(Table {
                jobs: HashMap::new(),
                finished: VecDeque::new(),
                retained_bytes: 0,
                tombstones: HashSet::new(),
                tomb_order: VecDeque::new(),
            }),
            tx: Mutex::new(Some(tx)),
            queued: AtomicUsize::new(0),
            running: AtomicUsize::new(0),
            workers_alive: AtomicUsize::new(0),
            draining: AtomicBool::new(false),
            metrics,
            threads: Mutex::new(Vec::new()),
            cfg,
        });
        let rx = Arc::new(Mutex::new(rx));
        for w in 0..jobs.cfg.workers.max(1) {
            let (jobs2, rx) = (jobs.clone(), rx.clone());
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
        work: Work,
        scene: Option<Arc<Scene>>,
    ) -> Result<String, SubmitError> {
        self.submit_held(kind, work, scene, Instant::now(), None)
    }

    /// [`Jobs::submit`] with the instant the job's clock started (the time limit counts from it)
    /// and the budget permit its input holds until the job ends.
    pub fn submit_held(
        &self,
        kind: JobKind,
        work: Work,
        scene: Option<Arc<Scene>>,
        started: Instant,
        hold: Option<super::budget::Permit>,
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
        let sent = match self.tx.lock().unwrap().as_ref() {
            Some(tx) => tx.try_send((id.clone(), work)),
            None => return self.refuse(&id, SubmitError::ShuttingDown),
        };
        match sent {
            Ok(()) => {
                self.metrics.set_queue(
                    self.queued.load(Ordering::SeqCst),
                    self.running.load(Ordering::SeqCst),
                );
                Ok(id)
            }
            Err(TrySendError::Full(_)) => self.refuse(&id, SubmitError::QueueFull),
            Err(TrySendError::Disconnected(_)) => self.refuse(&id, SubmitError::ShuttingDown),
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
        // Closing the channel ends the workers once they finish their current job.
        self.tx.lock().unwrap().take();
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

/// A cheap estimate of the heap a finished snapshot holds: its result (trajectory segments, route,
/// simulated samples, comparison trials) and its scene (obstacles, meshes, points). Within a small
/// factor of the truth, which is all the byte budget needs.
pub fn snapshot_bytes(s: &Snapshot) -> usize {
    use std::mem::size_of;
    let metrics = |m: &crate::eval::Metrics| {
        size_of::<crate::eval::Metrics>()
            + m.deviation_histogram.len() * size_of::<crate::eval::HistogramBin>()
    };
    let params = |p: &crate::pipeline::PlanParams| {
        size_of::<crate::pipeline::PlanParams>()
            + p.histogram_edges_m.len() * 8
            + p.dwell.iter().map(|d| d.len() + 24).sum::<usize>()
    };
    let plan = |p: &PlanResult| {
        size_of::<PlanResult>()
            + params(&p.params)
            + metrics(&p.metrics)
            + p.trajectory.segments.len() * size_of::<crate::traj::Segment>()
            + p.route.waypoints.len() * 24
            + p.route
                .labels
                .iter()
                .map(|l| 24 + l.as_ref().map_or(0, |l| l.len()))
                .sum::<usize>()
            + p.inspections
                .iter()
                .map(|i| size_of::<crate::eval::Inspection>() + i.id.len())
                .sum::<usize>()
            + p.tracking.as_ref().map_or(0, |t| {
                t.samples.len() * size_of::<crate::sim::TrackingSample>()
            })
            + p.timing_ms.keys().map(|k| k.len() + 64).sum::<usize>()
    };
    let output = match &s.output {
        None => 0,
        Some(Output::Plan(p)) => plan(p),
        Some(Output::Stored(j)) => size_of::<StoredOutput>() + j.json.len(),
        // A mission holds one full plan per sortie, plus the sortie's names and points.
        Some(Output::Mission(m)) => {
            size_of::<MissionResult>()
                + m.sorties
                    .iter()
                    .map(|s| {
                        size_of::<crate::mission::Sortie>()
                            + s.drone.len()
                            + s.points.iter().map(|p| p.len() + 24).sum::<usize>()
                            + plan(&s.plan)
                    })
                    .sum::<usize>()
                + m.timing_ms.keys().map(|k| k.len() + 64).sum::<usize>()
        }
        Some(Output::Comparison(c)) => {
            size_of::<ComparisonResult>()
                + params(&c.params)
                + c.methods
                    .iter()
                    .flat_map(|m| &m.trials)
                    .map(|t| {
                        size_of::<crate::pipeline::Trial>()
                            + t.metrics.as_ref().map_or(0, metrics)
                            + t.error.as_ref().map_or(0, |e| e.len())
                    })
                    .sum::<usize>()
        }
    };
    let error = s.error.as_ref().map_or(0, |p| {
        size_of::<Problem>()
            + p.detail.len()
            + p.title.len()
            + p.type_uri.len()
            + p.errors
                .iter()
                .map(|f| 48 + f.pointer.len() + f.message.len())
                .sum::<usize>()
    });
    let scene = s.scene.as_ref().map_or(0, |sc| {
        use crate::scene::Obstacle;
        size_of::<Scene>()
            + sc.obstacles
                .iter()
                .map(|o| {
                    size_of::<Obstacle>()
                        + match o {
                            Obstacle::Mesh {
                                vertices,
                                triangles,
                                ..
                            } => vertices.len() * 24 + triangles.len() * 12,
                            _ => 0,
                        }
                })
                .sum::<usize>()
            + sc.vulnerable_points.len() * (size_of::<crate::scene::VulnerablePoint>() + 8)
    });
    size_of::<Snapshot>() + s.id.len() + output + error + scene
}

/// The problem a failed job carries.
pub fn plan_error_problem(e: &PlanError) -> Problem {
    use super::error::{ApiError, FieldProblem};
    match e {
        PlanError::Invalid(issues) => ApiError::Validation(
            issues
                .iter()
                .map(|i| FieldProblem {
                    pointer: i.pointer.clone(),
                    message: i.message.clone(),
                })
                .collect(),
        )
        .problem(),
        PlanError::Infeasible { pointer, message } => {
            let p = Problem::new(
                StatusCode::UNPROCESSABLE_ENTITY,
                "infeasible",
                "The plan is not feasible",
                message.clone(),
            );
            match pointer {
                Some(ptr) => p.with_errors(vec![FieldProblem {
                    pointer: ptr.clone(),
                    message: message.clone(),
                }]),
                None => p,
            }
        }
        PlanError::Stopped(Stop::TimedOut) => Problem::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            "time-limit",
            "The job ran out of time",
            "the job exceeded the per-job time limit; simplify the request (fewer points, coarser grid)",
        ),
        PlanError::Stopped(Stop::Cancelled) => Problem::new(
            StatusCode::CONFLICT,
            "cancelled",
            "The job was cancelled",
            "cancelled by request",
        ),
    }
}

/// Test-only fault injection: a scene with this name panics inside the job.
#[cfg(test)]
pub const PANIC_SCENE: &str = "__quayplan_test_panic__";

fn execute(jobs: &Jobs, id: &str, work: &Work, cancel: &Cancel) -> Result<Output, PlanError> {
    run_work(
        work,
        &|s: Stage, f: f64| jobs.progress(id, s, f),
        &jobs.metrics,
        cancel,
    )
}

/// Runs one job's work on this thread, reporting progress; the body every store's workers share.
pub(crate) fn run_work(
    work: &Work,
    progress: &dyn Fn(Stage, f64),
    metrics: &Metrics,
    cancel: &Cancel,
) -> Result<Output, PlanError> {
    let started = Instant::now();
    let out = match work {
        Work::Plan(p) => {
            #[cfg(test)]
            if p.scene.name.as_deref() == Some(PANIC_SCENE) {
                panic!("injected fault");
            }
            let r = pipeline::run(p, progress, cancel)?;
            for (stage, ms) in &r.timing_ms {
                if stage != "total" {
                    metrics.stage_duration(stage, ms / 1e3);
                }
            }
            Output::Plan(Arc::new(r))
        }
        Work::Comparison(c) => {
            Output::Comparison(Arc::new(pipeline::run_compare(c, progress, cancel)?))
        }
        Work::Mission(m) => Output::Mission(Arc::new(crate::mission::run(m, progress, cancel)?)),
    };
    metrics.stage_duration("job", started.elapsed().as_secs_f64());
    Ok(out)
}

/// A job's final status, output and problem from what its run returned (or how it panicked).
pub(crate) fn outcome(
    id: &str,
    result: std::thread::Result<Result<Output, PlanError>>,
) -> (JobStatus, Option<Output>, Option<Problem>) {
    match result {
        Ok(Ok(o)) => (JobStatus::Succeeded, Some(o), None),
        Ok(Err(PlanError::Stopped(Stop::Cancelled))) => (JobStatus::Cancelled, None, None),
        Ok(Err(e)) => (JobStatus::Failed, None, Some(plan_error_problem(&e))),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            tracing::error!(job = %id, panic = %msg, "job panicked; the worker carries on");
            (
                JobStatus::Failed,
                None,
                Some(super::error::ApiError::Internal.problem()),
            )
        }
    }
}

fn worker(jobs: Arc<Jobs>, rx: Arc<Mutex<Receiver<(String, Work)>>>) {
    // Planning yields the cores to the async threads (probes, small requests) when they need them.
    super::budget::lower_thread_priority();
    loop {
        let next = { rx.lock().unwrap().recv() };
        let Ok((id, work)) = next else { break };
        jobs.queued.fetch_sub(1, Ordering::SeqCst);
        let cancel = {
            let mut t = jobs.table.lock().unwrap();
            match t.jobs.get_mut(&id) {
                Some(e) if e.snap.status == JobStatus::Queued => {
                    e.snap.status = JobStatus::Running;
                    e.tx.send_modify(|v| *v += 1);
                    Some((e.cancel.clone(), e.spent_before))
                }
                _ => None, // cancelled while queued, or evicted
            }
        };
        let Some((token, spent_before)) = cancel else {
            continue;
        };
        jobs.running.fetch_add(1, Ordering::SeqCst);
        jobs.metrics.set_queue(jobs.queued(), jobs.running());
        // The time limit rides on the same token as cancellation; the request's reading, parsing
        // and validation count against it (the wait in the queue does not).
        let token =
            token.and_deadline(Instant::now() + jobs.cfg.job_timeout.saturating_sub(spent_before));
        let result = catch_unwind(AssertUnwindSafe(|| execute(&jobs, &id, &work, &token)));
        let (status, output, error) = outcome(&id, result);
        jobs.running.fetch_sub(1, Ordering::SeqCst);
        jobs.update(&id, |e| {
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
    jobs.workers_alive.fetch_sub(1, Ordering::SeqCst);
}

/// A job id: a UUID v4, 122 random bits from the operating system's generator (getrandom), in
/// its hyphenated lowercase form. The id is the only thing between a client and another's
/// results, so it must not be guessable from the time, a counter or the pid.
pub fn new_job_id() -> String {
    uuid::Uuid::new_v4().hyphenated().to_string()
}

#[cfg(test)]
mod id_tests {
    use super::new_job_id;

    #[test]
    fn job_ids_are_uuid_v4_and_unique() {
        let mut seen = std::collections::HashSet::new();
        for _ in 0..10_000 {
            let id = new_job_id();
            let u = uuid::Uuid::parse_str(&id).expect("a UUID");
            assert_eq!(u.get_version(), Some(uuid::Version::Random), "{id}");
            assert_eq!(u.get_variant(), uuid::Variant::RFC4122, "{id}");
            assert_eq!(id, u.hyphenated().to_string(), "canonical lowercase form");
            assert!(seen.insert(id), "duplicate id");
        }
        // Consecutive ids share no long prefix (no counter or clock in them).
        let (a, b) = (new_job_id(), new_job_id());
        assert_ne!(a[..8], b[..8]);
    }
}
