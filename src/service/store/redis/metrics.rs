//! The Redis store's own Prometheus series, appended to `/metrics`, and the counters and gauges
//! behind them.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

/// The queue's gauges (refreshed by the health loop) and this replica's counters.
#[derive(Default)]
pub struct StoreStats {
    /// Entries in the job stream (waiting + pending).
    pub stream_len: AtomicUsize,
    /// Entries delivered and not yet acknowledged, cluster-wide.
    pub pending: AtomicUsize,
    /// Jobs waiting for a worker, cluster-wide.
    pub waiting: AtomicUsize,
    /// Bytes of stored results, cluster-wide.
    pub retained: AtomicUsize,
    /// Jobs taken over after their lease expired.
    pub claims: AtomicU64,
    pub reconnects: AtomicU64,
    /// Jobs failed after losing their worker too often.
    pub workers_lost: AtomicU64,
    /// Jobs handed back to the queue at shutdown.
    pub requeued: AtomicU64,
    /// Jobs handed back to the queue for want of memory budget.
    pub deferred: AtomicU64,
    pub consumers_deleted: AtomicU64,
    /// `?wait` jobs started at once, before the queue's answer.
    pub direct_runs: AtomicU64,
}

impl StoreStats {
    /// The series in Prometheus text; `up`: Redis answers pings.
    pub fn render(&self, up: bool) -> String {
        let g = |name: &str, help: &str, kind: &str, v: u64| {
            format!("# HELP {name} {help}\n# TYPE {name} {kind}\n{name} {v}\n")
        };
        let mut o = String::from(
            "# HELP quayplan_store_info The job store in use.\n# TYPE quayplan_store_info gauge\nquayplan_store_info{backend=\"redis\"} 1\n",
        );
        o += &g(
            "quayplan_store_up",
            "1 while Redis answers pings.",
            "gauge",
            up as u64,
        );
        o += &g(
            "quayplan_store_stream_length",
            "Entries in the job stream (waiting + pending).",
            "gauge",
            self.stream_len.load(Ordering::Relaxed) as u64,
        );
        o += &g(
            "quayplan_store_pending",
            "Entries delivered to a worker and not yet acknowledged, cluster-wide.",
            "gauge",
            self.pending.load(Ordering::Relaxed) as u64,
        );
        o += &g(
            "quayplan_store_waiting",
            "Jobs waiting for a worker, cluster-wide.",
            "gauge",
            self.waiting.load(Ordering::Relaxed) as u64,
        );
        o += &g(
            "quayplan_store_retained_bytes",
            "Bytes of stored results, cluster-wide.",
            "gauge",
            self.retained.load(Ordering::Relaxed) as u64,
        );
        o += &g(
            "quayplan_store_claims_total",
            "Jobs this replica took over after their lease expired.",
            "counter",
            self.claims.load(Ordering::Relaxed),
        );
        o += &g(
            "quayplan_store_reconnects_total",
            "Times this replica re-established its Redis connections.",
            "counter",
            self.reconnects.load(Ordering::Relaxed),
        );
        o += &g(
            "quayplan_store_worker_lost_total",
            "Jobs this replica failed after losing their worker too often.",
            "counter",
            self.workers_lost.load(Ordering::Relaxed),
        );
        o += &g(
            "quayplan_store_requeued_total",
            "Jobs this replica handed back to the queue when shutting down.",
            "counter",
            self.requeued.load(Ordering::Relaxed),
        );
        o += &g(
            "quayplan_store_deferred_total",
            "Jobs this replica's workers handed back to the queue for want of memory budget.",
            "counter",
            self.deferred.load(Ordering::Relaxed),
        );
        o += &g(
            "quayplan_store_consumers_deleted_total",
            "Consumers of dead replicas this replica deleted from the group.",
            "counter",
            self.consumers_deleted.load(Ordering::Relaxed),
        );
        o += &g(
            "quayplan_store_direct_total",
            "?wait jobs this replica started at once on an idle worker slot, before the queue answered.",
            "counter",
            self.direct_runs.load(Ordering::Relaxed),
        );
        o
    }
}
