//! The Redis store itself: what it holds, and how it starts (its background tasks, worker and
//! direct-run threads). The store's work lives in the files beside this one, one idea a file.

use super::cache::{FinalCache, StateCache};
use super::config::{MAX_ATTEMPTS, RedisConfig};
use super::conn::manager;
use super::keys::Keys;
use super::metrics::StoreStats;
use super::slots::Slots;
use super::work::ProgressReport;
use super::work::{DirectRun, PreparedCache};
use crate::cancel::Cancel;
use crate::service::budget::Budget;
use crate::service::job::JobConfig;
use crate::service::metrics::Registry;
use redis::Client;
use redis::aio::ConnectionManager;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, RwLock, Weak};
use std::time::Duration;
use tokio::sync::{mpsc, watch};

/// The Redis store.
pub struct RedisStore {
    pub(super) cfg: JobConfig,
    /// How long an entry stays with the consumer it was delivered to before another takes it.
    pub(super) lease: Duration,
    pub(super) keys: Keys,
    pub(super) client: Client,
    /// The shared async connection ([`RedisStore::conn`]), replaced after a long outage.
    pub(super) manager: RwLock<ConnectionManager>,
    pub(super) rt: tokio::runtime::Handle,
    /// This replica's name in the consumer group (its workers and direct runs add a suffix).
    pub(super) consumer: String,
    pub(super) metrics: Arc<Registry>,
    /// Redis answered the last ping.
    pub(super) up: AtomicBool,
    pub(super) draining: AtomicBool,
    /// Jobs running on this replica.
    pub(super) running: AtomicUsize,
    pub(super) workers_alive: AtomicUsize,
    pub(super) stats: StoreStats,
    /// The process's memory budget: a worker parses a stored request under a permit.
    pub(super) budget: Arc<Budget>,
    /// Work prepared by this replica's handlers, for its own workers.
    pub(super) prepared: Mutex<PreparedCache>,
    /// Final records for local watchers.
    pub(super) finals: Mutex<FinalCache>,
    /// Non-final states for repeated reads.
    pub(super) states: Mutex<StateCache>,
    /// Local `?wait` / SSE watchers by job id.
    pub(super) watchers: Mutex<HashMap<String, watch::Sender<u64>>>,
    /// The cancel tokens of jobs running on this replica, so a `c:<id>` message cancels them.
    pub(super) cancels: Mutex<HashMap<String, Cancel>>,
    pub(super) progress_tx: mpsc::UnboundedSender<ProgressReport>,
    pub(super) threads: Mutex<Vec<std::thread::JoinHandle<()>>>,
    /// Plans running on this replica, its workers' and direct runs'.
    pub(super) slots: Slots,
    /// To this replica's direct-run threads, one per worker.
    pub(super) to_direct: Mutex<std::sync::mpsc::Sender<DirectRun>>,
    /// The store itself, for the tasks of direct runs.
    pub(super) me: Weak<RedisStore>,
    /// Redis's clock minus this host's, in ms (measured with `TIME` by the health loop): the
    /// submit script's deadline is set on Redis's clock.
    pub(super) clock_offset_ms: AtomicI64,
    /// Jobs' owners this replica has seen (an owner never changes).
    pub(super) owners: Mutex<HashMap<String, String>>,
    /// What `/readyz` says of Redis's persistence, once read.
    pub(super) durability: Mutex<Option<String>>,
}

impl RedisStore {
    /// Connects lazily (an unreachable Redis at start is not an error: the store waits for it),
    /// starts the background tasks and the worker threads. Must run inside a tokio runtime.
    pub fn start(
        cfg: JobConfig,
        rcfg: RedisConfig,
        metrics: Arc<Registry>,
        budget: Arc<Budget>,
    ) -> Result<Arc<RedisStore>, String> {
        // TCP_NODELAY: without it Nagle's algorithm holds a pipelined command back until the
        // previous reply's delayed ACK, tens of milliseconds per job.
        let info = redis::IntoConnectionInfo::into_connection_info(rcfg.url.as_str())
            .map_err(|e| format!("QUAYPLAN_REDIS_URL is not a Redis URL: {e}"))?
            .set_tcp_settings(redis::io::tcp::TcpSettings::default().set_nodelay(true));
        let client = Client::open(info)
            .map_err(|e| format!("QUAYPLAN_REDIS_URL is not a Redis URL: {e}"))?;
        let rt = tokio::runtime::Handle::try_current()
            .map_err(|_| "the Redis store needs a tokio runtime".to_string())?;
        let conn = {
            let _g = rt.enter();
            manager(&client, Duration::from_secs(2)).map_err(|e| e.to_string())?
        };
        let (progress_tx, progress_rx) = mpsc::unbounded_channel();
        let (to_direct, direct_rx) = std::sync::mpsc::channel::<DirectRun>();
        let direct_rx = Arc::new(Mutex::new(direct_rx));
        let host = std::env::var("HOSTNAME").unwrap_or_else(|_| "quayplan".into());
        let store = Arc::new_cyclic(|me| RedisStore {
            lease: cfg.job_timeout + rcfg.lease_margin,
            keys: Keys::new(&rcfg.prefix),
            client,
            manager: RwLock::new(conn),
            rt: rt.clone(),
            consumer: format!("{host}-{}", uuid::Uuid::new_v4().simple()),
            metrics,
            up: AtomicBool::new(false),
            draining: AtomicBool::new(false),
            running: AtomicUsize::new(0),
            workers_alive: AtomicUsize::new(0),
            stats: StoreStats::default(),
            budget,
            prepared: Mutex::new(PreparedCache::default()),
            finals: Mutex::new(FinalCache::default()),
            states: Mutex::new(StateCache::default()),
            watchers: Mutex::new(HashMap::new()),
            cancels: Mutex::new(HashMap::new()),
            progress_tx,
            threads: Mutex::new(Vec::new()),
            slots: Slots::new(cfg.workers.max(1), cfg.reserve_window),
            to_direct: Mutex::new(to_direct),
            me: me.clone(),
            clock_offset_ms: AtomicI64::new(0),
            owners: Mutex::new(HashMap::new()),
            durability: Mutex::new(None),
            cfg,
        });
        store.stats.durable.store(-1, Ordering::Relaxed);
        rt.spawn(store.clone().health_loop());
        rt.spawn(store.clone().pubsub_loop());
        rt.spawn(store.clone().progress_loop(progress_rx));
        for w in 0..store.cfg.workers.max(1) {
            let s = store.clone();
            store.workers_alive.fetch_add(1, Ordering::SeqCst);
            let h = std::thread::Builder::new()
                .name(format!("quayplan-redis-worker-{w}"))
                .spawn(move || s.worker(w))
                .map_err(|e| e.to_string())?;
            store.threads.lock().unwrap().push(h);
            // Long-lived like the workers (a thread made per job would start on a cold heap).
            let (s, rx) = (store.clone(), direct_rx.clone());
            let h = std::thread::Builder::new()
                .name(format!("quayplan-redis-direct-{w}"))
                .spawn(move || s.direct_thread(&rx))
                .map_err(|e| e.to_string())?;
            store.threads.lock().unwrap().push(h);
        }
        Ok(store)
    }

    /// Redis refused a write for want of memory: new work is refused with `store-full` until
    /// the health loop sees room again.
    pub(super) fn mark_full(&self) {
        if !self.stats.full.swap(true, Ordering::SeqCst) {
            tracing::error!(
                "Redis is out of memory (maxmemory): refusing new work until it has room"
            );
        }
    }

    /// Remembers a job's owner (bounded: past the bound the map starts over).
    pub(super) fn remember_owner(&self, id: &str, tenant: &str) {
        let mut o = self.owners.lock().unwrap();
        if o.len() >= 100_000 {
            o.clear();
        }
        o.insert(id.to_string(), tenant.to_string());
    }

    pub(super) fn conn(&self) -> ConnectionManager {
        self.manager.read().unwrap().clone()
    }

    pub(super) fn result_ttl_s(&self) -> u64 {
        self.cfg.result_ttl.as_secs().max(1)
    }

    /// How long a job's hash lives while it waits or runs.
    pub(super) fn job_ttl_s(&self) -> u64 {
        self.result_ttl_s().max(3600) + (self.lease.as_secs() + 1) * (MAX_ATTEMPTS as u64 + 1)
    }

    /// The consumer that direct runs of this replica take their entries as.
    pub(super) fn direct_consumer(&self) -> String {
        format!("{}-d", self.consumer)
    }
}
