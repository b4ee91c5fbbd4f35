//! Progress reports of this replica's jobs, written to their hashes at most every
//! [`PROGRESS_EVERY`] (the newest per job), each followed by a `u:<id>` message.

use super::config::PROGRESS_EVERY;
use super::store::RedisStore;
use crate::service::job::Progress;
use redis::Value;
use std::collections::HashMap;
use std::sync::Arc;
use tokio::sync::mpsc;

impl RedisStore {
    /// Writes progress reports, keeping only the newest per job when they pile up.
    pub(super) async fn progress_loop(
        self: Arc<Self>,
        mut rx: mpsc::UnboundedReceiver<(String, Progress)>,
    ) {
        while let Some((id, p)) = rx.recv().await {
            let mut latest = HashMap::from([(id, p)]);
            while let Ok((id, p)) = rx.try_recv() {
                latest.insert(id, p);
            }
            let mut conn = self.conn();
            let batch = tokio::time::Instant::now();
            for (id, p) in latest {
                let json = serde_json::to_string(&p).unwrap_or_default();
                let _: redis::RedisResult<Value> = redis::pipe()
                    .cmd("HSET")
                    .arg(self.keys.job(&id))
                    .arg("progress")
                    .arg(json)
                    .ignore()
                    .cmd("PUBLISH")
                    .arg(&self.keys.channel)
                    .arg(format!("u:{id}"))
                    .ignore()
                    .query_async(&mut conn)
                    .await;
            }
            // At most one write per job per PROGRESS_EVERY: what comes meanwhile is folded into
            // the next batch (newest per job). Every write is fsynced when the AOF says
            // `always`, and every write wakes each watcher's re-read.
            tokio::time::sleep_until(batch + PROGRESS_EVERY).await;
        }
    }
}
