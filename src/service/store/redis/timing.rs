//! Wall-clock times: the finish time a record is filed under, and the per-step timing log.

/// Milliseconds since the Unix epoch.
pub fn now_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

fn now_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

/// A step of a job on its way through the store, for the per-step latency figures of
/// BENCHMARKS.md (`RUST_LOG=quayplan::store::timing=debug`): wall-clock microseconds, so that
/// steps logged by different threads line up.
pub fn step(id: &str, step: &'static str) {
    tracing::debug!(target: "quayplan::store::timing", job = %id, step, t_us = now_us());
}
