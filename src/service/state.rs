//! What every handler shares: the job store, the metrics registry, the settings and the memory
//! budget, started together from a [`ServiceConfig`].

use super::budget::{Budget, Limits};
use super::config::ServiceConfig;
use super::job::JobConfig;
use super::metrics::Registry;
use super::store::JobStore;
use super::store::memory::MemoryStore;
use super::store::redis::{RedisConfig, RedisStore};
use std::sync::Arc;

/// What every handler shares.
#[derive(Clone)]
pub struct AppState {
    /// The job store (memory or Redis): handlers and workers go through it only.
    pub jobs: Arc<dyn JobStore>,
    pub metrics: Arc<Registry>,
    pub cfg: Arc<ServiceConfig>,
    /// The memory budget request bodies, parses, job inputs and heavy responses borrow from.
    pub budget: Arc<Budget>,
}

impl AppState {
    /// Starts the worker pool on the memory store. With `redis_url` set, use [`AppState::try_new`]
    /// (this panics if the Redis store cannot start: a malformed URL or no tokio runtime).
    pub fn new(cfg: ServiceConfig) -> Self {
        match Self::try_new(cfg) {
            Ok(s) => s,
            Err(e) => panic!("{e}"),
        }
    }

    /// Starts the store the configuration names and its workers. A Redis that is down at start is
    /// not an error: the store waits for it (503 on new work meanwhile).
    pub fn try_new(cfg: ServiceConfig) -> Result<Self, String> {
        let metrics = Arc::new(Registry::default());
        let job_cfg = JobConfig {
            workers: cfg.workers,
            queue: cfg.queue,
            job_timeout: cfg.job_timeout,
            result_ttl: cfg.result_ttl,
            max_finished: cfg.max_finished,
            max_retained_bytes: cfg.max_retained_bytes,
            tenant_quota: cfg.tenant_quota,
            reserve_window: cfg.reserve_window,
        };
        let budget = Budget::new(
            cfg.budget_bytes
                .unwrap_or(Limits::derive(cfg.memory_limit_bytes, cfg.workers).budget_bytes),
        );
        let jobs: Arc<dyn JobStore> = match &cfg.redis_url {
            None => MemoryStore::start(job_cfg, metrics.clone()),
            Some(url) => RedisStore::start(
                job_cfg,
                RedisConfig {
                    url: url.clone(),
                    prefix: "quayplan".into(),
                    lease_margin: cfg.lease_margin,
                },
                metrics.clone(),
                budget.clone(),
            )?,
        };
        Ok(AppState {
            jobs,
            metrics,
            cfg: Arc::new(cfg),
            budget,
        })
    }
}
