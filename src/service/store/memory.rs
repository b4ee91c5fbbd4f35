//! The embedded store: the in-process queue, worker threads and job table ([`MemoryQueue`])
//! behind [`JobStore`], plus the `Idempotency-Key` table.

use super::{BoxFut, JobStore, NewJob, Unavailable};
use crate::scene::Scene;
use crate::service::job::{JobConfig, JobKind, JobStatus, PreparedJob, Snapshot, SubmitError};
use crate::service::metrics::Registry;
use crate::service::queue::MemoryQueue;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::watch;

/// Keys remembered at most; past it the oldest half is forgotten.
const MAX_KEYS: usize = 100_000;

pub struct MemoryStore {
    jobs: Arc<MemoryQueue>,
    /// Idempotency key -> (job id, when first seen).
    keys: Arc<Keys>,
}

type Keys = Mutex<HashMap<String, (String, Instant)>>;

impl MemoryStore {
    /// Starts the worker pool.
    pub fn start(cfg: JobConfig, metrics: Arc<Registry>) -> Arc<MemoryStore> {
        Arc::new(MemoryStore {
            jobs: MemoryQueue::start(cfg, metrics),
            keys: Arc::new(Mutex::new(HashMap::new())),
        })
    }

    /// The engine underneath.
    pub fn jobs(&self) -> &Arc<MemoryQueue> {
        &self.jobs
    }
}

fn submit_keyed(jobs: &MemoryQueue, keys: &Keys, job: NewJob) -> Result<String, SubmitError> {
    let Some(key) = job.idempotency_key else {
        return jobs.submit_held(job.kind, job.work, job.scene, job.started, job.hold);
    };
    let ttl = jobs.config().result_ttl;
    // Held across the submission so two requests with one key make one job.
    let mut keys = keys.lock().unwrap();
    if let Some((id, at)) = keys.get(&key)
        && at.elapsed() < ttl
    {
        return Ok(id.clone());
    }
    if keys.len() >= MAX_KEYS {
        let mut ages: Vec<Instant> = keys.values().map(|(_, t)| *t).collect();
        ages.sort();
        let cut = ages[ages.len() / 2];
        keys.retain(|_, (_, t)| *t > cut && t.elapsed() < ttl);
    }
    let id = jobs.submit_held(job.kind, job.work, job.scene, job.started, job.hold)?;
    keys.insert(key, (id.clone(), Instant::now()));
    Ok(id)
}

impl JobStore for MemoryStore {
    fn backend(&self) -> &'static str {
        "memory"
    }
    fn config(&self) -> &JobConfig {
        self.jobs.config()
    }
    fn wants_request(&self) -> bool {
        false
    }

    fn enqueue(&self, job: NewJob) -> BoxFut<'_, Result<String, SubmitError>> {
        let (jobs, keys) = (self.jobs.clone(), self.keys.clone());
        Box::pin(async move {
            // A refused submission drops its (possibly large) prepared work, and dropping it is work
            // done off the async threads.
            tokio::task::spawn_blocking(move || submit_keyed(&jobs, &keys, job))
                .await
                .unwrap_or(Err(SubmitError::ShuttingDown))
        })
    }

    fn fetch<'a>(&'a self, id: &'a str) -> BoxFut<'a, Result<Option<Snapshot>, Unavailable>> {
        Box::pin(std::future::ready(Ok(self.jobs.get(id))))
    }

    fn cancel_job<'a>(
        &'a self,
        id: &'a str,
    ) -> BoxFut<'a, Result<Option<Result<Snapshot, JobStatus>>, Unavailable>> {
        Box::pin(std::future::ready(Ok(self.jobs.cancel(id))))
    }

    fn subscribe(&self, id: &str) -> Option<watch::Receiver<u64>> {
        self.jobs.subscribe(id)
    }
    fn ready(&self) -> bool {
        self.jobs.ready()
    }
    fn queued(&self) -> usize {
        self.jobs.queued()
    }
    fn running(&self) -> usize {
        self.jobs.running()
    }
    fn is_draining(&self) -> bool {
        self.jobs.is_draining()
    }
    fn drain(&self, grace: Duration) {
        self.jobs.drain(grace)
    }
    fn sweep(&self) {
        self.jobs.sweep()
    }
    fn retained_bytes(&self) -> usize {
        self.jobs.retained_bytes()
    }
    fn render_metrics(&self) -> String {
        let keys = self.keys.lock().unwrap().len();
        format!(
            "# HELP quayplan_store_info The job store in use.\n# TYPE quayplan_store_info gauge\nquayplan_store_info{{backend=\"memory\"}} 1\n\
             # HELP quayplan_store_retained_bytes Estimated bytes held by finished jobs.\n# TYPE quayplan_store_retained_bytes gauge\nquayplan_store_retained_bytes {}\n\
             # HELP quayplan_store_idempotency_keys Idempotency keys remembered.\n# TYPE quayplan_store_idempotency_keys gauge\nquayplan_store_idempotency_keys {keys}\n",
            self.jobs.retained_bytes()
        )
    }

    fn get(&self, id: &str) -> Option<Snapshot> {
        self.jobs.get(id)
    }
    fn submit(
        &self,
        kind: JobKind,
        work: PreparedJob,
        scene: Option<Arc<Scene>>,
    ) -> Result<String, SubmitError> {
        self.jobs.submit(kind, work, scene)
    }
}
