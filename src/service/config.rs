//! The service's settings, from flags and the environment (`quayplan serve --help`).

use super::auth::ApiKeys;
use super::budget::{DEFAULT_MEMORY_LIMIT_BYTES, Limits};
use super::middleware::cors::Cors;
use std::time::Duration;

/// Service settings (from flags and environment, see `quayplan serve --help`).
#[derive(Clone, Debug)]
pub struct ServiceConfig {
    pub workers: usize,
    pub queue: usize,
    pub job_timeout: Duration,
    pub result_ttl: Duration,
    pub max_finished: usize,
    /// Estimated bytes finished jobs may hold together (results, scenes); oldest evicted first.
    pub max_retained_bytes: usize,
    pub max_body_bytes: usize,
    pub shutdown_grace: Duration,
    /// API keys; empty (the default) leaves the API open.
    pub api_keys: ApiKeys,
    /// Origins allowed to call the API from a browser; off by default.
    pub cors: Cors,
    /// Serve `/metrics` on this address only (not on the main listener).
    pub metrics_addr: Option<String>,
    /// The memory bound the process must stay under (VmHWM); the in-flight budget derives from it
    /// (see [`Limits::derive`]). `budget_bytes` overrides the derived budget when set.
    pub memory_limit_bytes: usize,
    pub budget_bytes: Option<usize>,
    /// `QUAYPLAN_REDIS_URL`: keep jobs on Redis (any replica answers any job); None = in memory.
    pub redis_url: Option<String>,
    /// Added to `job_timeout` to make the Redis lease after which another replica takes a job.
    pub lease_margin: Duration,
    /// Queued plus running jobs one tenant may have at once (0: no cap).
    pub tenant_quota: usize,
    /// How long the last free worker stays reserved for a tenant after it was last active, while
    /// another tenant's work runs (see `service::reserve`); zero turns it off.
    pub reserve_window: Duration,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        Self {
            workers: std::thread::available_parallelism().map_or(1, |n| n.get()),
            queue: 64,
            job_timeout: Duration::from_secs(60),
            result_ttl: Duration::from_secs(900),
            max_finished: 1000,
            max_retained_bytes: Limits::derive(DEFAULT_MEMORY_LIMIT_BYTES, 1).max_retained_bytes,
            max_body_bytes: 8 * 1024 * 1024,
            shutdown_grace: Duration::from_secs(20),
            api_keys: ApiKeys::default(),
            cors: Cors::Off,
            metrics_addr: None,
            memory_limit_bytes: DEFAULT_MEMORY_LIMIT_BYTES,
            budget_bytes: None,
            redis_url: None,
            lease_margin: Duration::from_secs(10),
            tenant_quota: 0,
            reserve_window: Duration::from_secs(5),
        }
    }
}
