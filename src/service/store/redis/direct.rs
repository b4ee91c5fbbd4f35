//! Direct runs: a `?wait` job that finds one of this replica's worker slots free runs at once
//! on a direct-run thread, beside its submit script instead of after it. How the script and the
//! run meet: docs/redis-store.md ("Direct runs").

use super::config::PING_EVERY;
use super::conn::BlockingConn;
use super::finish::RunEnd;
use super::store::RedisStore;
use super::timing;
use super::work::ProgressReport;
use super::work::{DirectRun, kind_of, scene_of};
use crate::pipeline::Stage;
use crate::service::job::Progress;
use crate::service::run::run_work;
use crate::service::store::JobStore;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::Ordering;
use std::sync::{Mutex, mpsc};
use std::time::Instant;

impl RedisStore {
    /// A direct-run thread: runs what [`RedisStore::enqueue_async`] hands it, until the replica
    /// drains.
    pub(super) fn direct_thread(&self, rx: &Mutex<mpsc::Receiver<DirectRun>>) {
        crate::service::priority::lower_thread_priority();
        let mut conn = BlockingConn::new(&self.client);
        loop {
            let next = rx.lock().unwrap().recv_timeout(PING_EVERY);
            match next {
                Ok(run) => self.run_direct(&mut conn, run),
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if self.draining.load(Ordering::SeqCst) && self.running() == 0 {
                        return;
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => return,
            }
        }
    }

    /// Plans at once on the slot taken for it, then, once the submit script said the entry is
    /// this replica's (`Some(entry)`), stores the result as a worker would. The job hash was made
    /// with its first attempt counted and the job marked running, so there is no start script.
    /// Progress is written only once the job exists. The replica's own watchers are answered
    /// from memory, so the record is not published inline: a watcher elsewhere reads it on the
    /// `u:` message.
    fn run_direct(&self, conn: &mut BlockingConn, run: DirectRun) {
        let DirectRun {
            id,
            tenant,
            work,
            hold,
            cancel,
            entry,
        } = run;
        let kind = kind_of(&work);
        self.running.fetch_add(1, Ordering::SeqCst);
        let deadline = cancel.and_deadline(Instant::now() + self.cfg.job_timeout);
        timing::step(&id, "started");
        timing::step(&id, "prepared");
        let scene = scene_of(&work);
        // The entry, once the submit script answered (before the plan ends, nearly always).
        let mut known: Option<Option<String>> = None;
        let tx = self.progress_tx.clone();
        let result = {
            let known = std::cell::RefCell::new(&mut known);
            let progress = |stage: Stage, fraction: f64| {
                let mut k = known.borrow_mut();
                if k.is_none() {
                    match entry.try_recv() {
                        Ok(e) => **k = Some(e),
                        Err(_) => return,
                    }
                }
                if matches!(**k, Some(Some(_))) {
                    // The submit script counted the direct run's first attempt.
                    let _ = tx.send(ProgressReport {
                        id: id.clone(),
                        attempt: 1,
                        progress: Progress { stage, fraction },
                    });
                }
            };
            catch_unwind(AssertUnwindSafe(|| {
                run_work(&work, &progress, &self.metrics, &deadline)
            }))
        };
        timing::step(&id, "computed");
        drop(work);
        // The plan is done: its slot is free before its waiting client is answered, so that
        // client's next job can run at once too.
        self.running.fetch_sub(1, Ordering::SeqCst);
        self.slots.free(&tenant);
        let entry = known.unwrap_or_else(|| entry.recv().ok().flatten());
        if let Some(entry) = entry {
            self.cancels.lock().unwrap().remove(&id);
            let end = RunEnd {
                entry: &entry,
                id: &id,
                kind,
                result,
                scene: Some(&scene),
                attempt_counted: true,
                publish: false,
                attempt: Some(1),
            };
            self.store_result(conn, end);
        }
        drop(hold);
        self.metrics.set_queue(self.queued(), self.running());
    }
}
