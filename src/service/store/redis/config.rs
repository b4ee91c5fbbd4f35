//! The Redis store's settings, and the limits more than one of its files uses.

use std::time::Duration;

/// Settings of the Redis store.
#[derive(Clone, Debug)]
pub struct RedisConfig {
    pub url: String,
    /// Key prefix (several deployments can share one Redis).
    pub prefix: String,
    /// Added to the job time limit to make the lease after which another replica takes a job.
    pub lease_margin: Duration,
}

/// Runs of one job at most; the next claim fails it as "worker lost".
pub const MAX_ATTEMPTS: i64 = 3;
/// Progress reports of this replica's jobs reach Redis at most this often (the newest per job).
pub const PROGRESS_EVERY: Duration = Duration::from_millis(100);
/// How often Redis is pinged; also how often an idle thread re-checks for work or shutdown.
pub const PING_EVERY: Duration = Duration::from_millis(200);
/// How long a worker's `XREADGROUP` blocks (it re-checks for claims and shutdown in between).
pub const BLOCK_MS: u64 = 1000;
