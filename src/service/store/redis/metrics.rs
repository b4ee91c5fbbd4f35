//! The Redis store's own Prometheus series, appended to `/metrics`, and the counters and gauges
//! behind them.

use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, AtomicUsize, Ordering};

/// The queue's gauges (refreshed by the health loop) and this replica's counters.
/// The outcomes of a withdrawal, as `quayplan_store_withdrawals_total` labels them: the
/// withdraw script's answers 1, 2, 3 and 0, then a withdrawal that never reached Redis.
pub const WITHDRAW_OUTCOMES: [&str; 5] = ["deleted", "cancelled", "final", "absent", "failed"];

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
    /// Finish and progress writes refused because their attempt was stale.
    pub stale_writes: AtomicU64,
    /// Jobs failed as `store-full` (Redis refused their result for want of memory).
    pub store_full_failures: AtomicU64,
    /// Submissions refused with 503 `store-full`.
    pub store_full_refusals: AtomicU64,
    /// Submissions whose script ran past their deadline (the client was answered 503).
    pub late_submits: AtomicU64,
    /// Withdrawals of submits answered 503, by outcome: [`WITHDRAW_OUTCOMES`] in order.
    pub withdrawn: [AtomicU64; 5],
    /// 1 while Redis refuses writes for want of memory.
    pub full: AtomicBool,
    /// Redis's persistence: 1 AOF on, 0 off, -1 not known (CONFIG GET refused or not read yet).
    pub durable: AtomicI64,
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
        o += &g(
            "quayplan_store_stale_writes_total",
            "Finish and progress writes refused because another replica had taken the job over (fencing).",
            "counter",
            self.stale_writes.load(Ordering::Relaxed),
        );
        o += &g(
            "quayplan_store_full",
            "1 while Redis refuses writes for want of memory (maxmemory reached).",
            "gauge",
            self.full.load(Ordering::Relaxed) as u64,
        );
        o += &g(
            "quayplan_store_full_failures_total",
            "Jobs this replica failed as store-full because Redis refused their result.",
            "counter",
            self.store_full_failures.load(Ordering::Relaxed),
        );
        o += &g(
            "quayplan_store_full_refusals_total",
            "Submissions this replica refused with 503 store-full.",
            "counter",
            self.store_full_refusals.load(Ordering::Relaxed),
        );
        o += &g(
            "quayplan_store_late_submits_total",
            "Submissions Redis refused because they reached it after their deadline.",
            "counter",
            self.late_submits.load(Ordering::Relaxed),
        );
        o += "# HELP quayplan_store_withdrawals_total Submits answered 503 that this replica withdrew, by what it found: the job deleted while queued, cancelled after a worker had started it, final already, never queued, or not withdrawn (Redis did not answer for 2 minutes).\n# TYPE quayplan_store_withdrawals_total counter\n";
        for (outcome, n) in WITHDRAW_OUTCOMES.iter().zip(&self.withdrawn) {
            o += &format!(
                "quayplan_store_withdrawals_total{{outcome=\"{outcome}\"}} {}\n",
                n.load(Ordering::Relaxed)
            );
        }
        o += &format!(
            "# HELP quayplan_store_durable 1 when Redis has AOF on (accepted jobs survive a Redis restart), 0 when off, -1 unknown.\n# TYPE quayplan_store_durable gauge\nquayplan_store_durable {}\n",
            self.durable.load(Ordering::Relaxed)
        );
        o
    }
}
