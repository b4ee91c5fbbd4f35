//! The events channel: one subscription per replica, re-made with backoff, and what a message
//! does here: `u:<id>` wakes the job's local watchers, `c:<id>` cancels it if it runs here, and
//! `r:<id>:<record>` brings its final record, kept a moment for those watchers.

use super::record::record_snapshot;
use super::store::RedisStore;
use super::timing;
use crate::service::job::Snapshot;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;
use tokio::sync::watch;

impl RedisStore {
    /// One subscription to the events channel, re-made with backoff when it drops.
    pub(super) async fn pubsub_loop(self: Arc<Self>) {
        use futures_util::StreamExt;
        let mut backoff = Duration::from_millis(50);
        loop {
            let ps =
                tokio::time::timeout(Duration::from_secs(1), self.client.get_async_pubsub()).await;
            if let Ok(Ok(mut ps)) = ps
                && ps.subscribe(&self.keys.channel).await.is_ok()
            {
                backoff = Duration::from_millis(50);
                self.states.lock().unwrap().reset(true);
                // Anything missed while unsubscribed: let every watcher look again.
                self.wake_all();
                let mut msgs = ps.on_message();
                while let Some(m) = msgs.next().await {
                    self.on_event(m.get_payload_bytes());
                }
                self.states.lock().unwrap().reset(false);
                tracing::warn!("Redis subscription dropped; re-subscribing");
                self.stats.reconnects.fetch_add(1, Ordering::Relaxed);
            }
            tokio::time::sleep(backoff).await;
            backoff = (backoff * 2).min(Duration::from_secs(2));
        }
    }

    fn on_event(&self, payload: &[u8]) {
        if let Some(rest) = payload.strip_prefix(b"r:")
            && let Some(colon) = rest.iter().position(|&b| b == b':')
        {
            let (id, record) = (String::from_utf8_lossy(&rest[..colon]), &rest[colon + 1..]);
            self.forget_state(&id);
            self.on_final(&id, record);
            return;
        }
        let s = String::from_utf8_lossy(payload);
        let (tag, id) = s.split_once(':').unwrap_or(("u", &s));
        // Before the watchers are woken: their re-read must reach Redis.
        self.forget_state(id);
        if tag == "c"
            && let Some(t) = self.cancels.lock().unwrap().get(id)
        {
            t.cancel();
        }
        self.wake(id);
    }

    /// A job's final record, published by the replica that wrote it: kept a moment for this
    /// replica's watchers of the job (if it has any, and the budget has room), who are woken.
    fn on_final(&self, id: &str, record: &[u8]) {
        timing::step(id, "woken");
        // Another replica ran it: this one's prepared copy is not needed any more.
        let _ = self.prepared.lock().unwrap().take(id);
        if !self.watched(id) {
            return;
        }
        // Kept already when this replica's worker stored it (`keep_final`); else parsed outside
        // the watchers' lock (a record that does not parse is read from Redis).
        let kept = self.finals.lock().unwrap().contains(id);
        if !kept
            && let Ok(hold) = self.budget.try_acquire(record.len().saturating_mul(2))
            && let Ok(snap) = record_snapshot(id, record.to_vec())
        {
            self.finals.lock().unwrap().insert(id, snap, hold);
        }
        self.wake(id);
    }

    /// A final record this replica's worker has just stored (`len` bytes as JSON): kept for its
    /// local watchers, if it has any, who are woken at once.
    pub(super) fn keep_final(&self, id: &str, len: usize, snap: impl FnOnce() -> Snapshot) {
        if !self.watched(id) {
            return;
        }
        if let Ok(hold) = self.budget.try_acquire(len) {
            self.finals.lock().unwrap().insert(id, snap(), hold);
            timing::step(id, "woken");
        }
        self.wake(id);
    }

    /// Whether a local watcher of the job is listening.
    fn watched(&self, id: &str) -> bool {
        self.watchers
            .lock()
            .unwrap()
            .get(id)
            .is_some_and(|tx| tx.receiver_count() > 0)
    }

    /// Wakes the job's local watchers.
    fn wake(&self, id: &str) {
        if let Some(tx) = self.watchers.lock().unwrap().get(id) {
            tx.send_modify(|v| *v += 1);
        }
    }

    fn forget_state(&self, id: &str) {
        self.states.lock().unwrap().forget(Some(id));
    }

    /// Anything may have changed: every watcher looks again.
    pub(super) fn wake_all(&self) {
        self.states.lock().unwrap().forget(None);
        let mut w = self.watchers.lock().unwrap();
        w.retain(|_, tx| tx.receiver_count() > 0);
        for tx in w.values() {
            tx.send_modify(|v| *v += 1);
        }
    }

    /// A receiver that changes whenever the job may have (`JobStore::subscribe`).
    pub(super) fn watch(&self, id: &str) -> watch::Receiver<u64> {
        let mut w = self.watchers.lock().unwrap();
        if w.len() > 4096 {
            w.retain(|_, tx| tx.receiver_count() > 0);
        }
        w.entry(id.to_string())
            .or_insert_with(|| watch::channel(0).0)
            .subscribe()
    }
}
