//! The names of the store's keys, all under one prefix (`quayplan` by default); what each holds:
//! docs/redis-store.md.

/// The consumer group of the queue's stream.
pub const GROUP: &str = "workers";

/// The store's key names under its prefix.
pub struct Keys {
    pub prefix: String,
    /// The job stream.
    pub queue: String,
    /// The pub/sub channel of job events.
    pub channel: String,
    /// Finished jobs by finish time (a sorted set).
    pub results: String,
    /// Each finished job's record size (a hash).
    pub sizes: String,
    /// The bytes all records hold together.
    pub bytes: String,
    /// The last listing position given out (a counter).
    pub seq: String,
    /// Tenants with queued jobs, in their turn order (a list); each tenant's queued jobs are the
    /// list `<prefix>:tenant:<tenant>:queue`, its claimed jobs the set `...:running`.
    pub ring: String,
    /// Each delivered stream entry's job, bound when a worker claims it (a hash).
    pub bound: String,
}

impl Keys {
    pub fn new(p: &str) -> Keys {
        Keys {
            prefix: p.to_string(),
            queue: format!("{p}:queue"),
            channel: format!("{p}:events"),
            results: format!("{p}:results"),
            sizes: format!("{p}:sizes"),
            bytes: format!("{p}:bytes"),
            seq: format!("{p}:seq"),
            ring: format!("{p}:ring"),
            bound: format!("{p}:bound"),
        }
    }
    /// A job's hash.
    pub fn job(&self, id: &str) -> String {
        format!("{}:job:{id}", self.prefix)
    }
    /// A job's final record.
    pub fn result(&self, id: &str) -> String {
        format!("{}:result:{id}", self.prefix)
    }
    /// A job's cancel request.
    pub fn cancel(&self, id: &str) -> String {
        format!("{}:cancel:{id}", self.prefix)
    }
    /// An evicted job's tombstone.
    pub fn tomb(&self, id: &str) -> String {
        format!("{}:tomb:{id}", self.prefix)
    }
    /// The job an idempotency key answers.
    pub fn idem(&self, key: &str) -> String {
        format!("{}:idem:{key}", self.prefix)
    }
    /// A tenant's jobs by listing position (a sorted set).
    pub fn tenant_jobs(&self, tenant: &str) -> String {
        format!("{}:tenant:{tenant}:jobs", self.prefix)
    }
    /// A tenant's jobs that may still be queued or running (a set, pruned by the submit script).
    pub fn tenant_active(&self, tenant: &str) -> String {
        format!("{}:tenant:{tenant}:active", self.prefix)
    }
}
