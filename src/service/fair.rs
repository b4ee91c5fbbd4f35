//! A bounded queue that serves tenants in turn: each tenant's items wait in their own FIFO, and
//! a worker takes the next item of the tenant with the fewest items being worked on, the
//! earliest in the ring of turns among equals (served, a tenant goes to the ring's end). So one
//! tenant's flood waits behind itself, and another tenant's job takes the next free worker.
//! The bound counts every tenant's waiting items together. The Redis store's claim script
//! applies the same rule. With a reserve ([`FairQueue::with_reserve`]) the last free worker
//! passes over the tenants already at work while another tenant was active lately
//! ([`super::reserve`]).

use super::reserve::Activity;
use std::collections::{HashMap, VecDeque};
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

/// Why an item was not queued.
#[derive(Debug, PartialEq, Eq)]
pub enum PushError {
    Full,
    Closed,
}

struct Inner<T> {
    /// Per tenant, its waiting items.
    queues: HashMap<String, VecDeque<T>>,
    /// Tenants with waiting items, in the order they are served next.
    turn: VecDeque<String>,
    /// Per tenant, its items taken by [`FairQueue::pop`] and not yet [`FairQueue::done`].
    working: HashMap<String, usize>,
    /// When each tenant last queued an item or ended one.
    activity: Activity,
    len: usize,
    closed: bool,
}

/// An item [`FairQueue::pop`] gave, with its tenant (to report to [`FairQueue::done`]).
pub struct Turn<T> {
    pub tenant: String,
    pub item: T,
    /// The tenant's items at work, this one included, while another tenant was active within
    /// the reserve's window; else 1 (the item's CPU share: `priority::run_at_share`).
    pub working: usize,
}

/// The queue (shared by the submitters and the worker threads).
pub struct FairQueue<T> {
    bound: usize,
    /// The workers that pop (the reserve keeps the last free one).
    workers: usize,
    inner: Mutex<Inner<T>>,
    ready: Condvar,
}

impl<T> FairQueue<T> {
    /// A queue without a reserve.
    pub fn new(bound: usize) -> FairQueue<T> {
        FairQueue::with_reserve(bound, 1, Duration::ZERO)
    }

    /// A queue popped by `workers` workers, whose last free one is reserved for `window` after
    /// a tenant without work running was last active (zero: no reserve).
    pub fn with_reserve(bound: usize, workers: usize, window: Duration) -> FairQueue<T> {
        FairQueue {
            bound: bound.max(1),
            workers: workers.max(1),
            inner: Mutex::new(Inner {
                queues: HashMap::new(),
                turn: VecDeque::new(),
                working: HashMap::new(),
                activity: Activity::new(window),
                len: 0,
                closed: false,
            }),
            ready: Condvar::new(),
        }
    }

    /// Queues `item` for `tenant` unless the queue is full or closed.
    pub fn try_push(&self, tenant: &str, item: T) -> Result<(), PushError> {
        let mut g = self.inner.lock().unwrap();
        if g.closed {
            return Err(PushError::Closed);
        }
        if g.len >= self.bound {
            return Err(PushError::Full);
        }
        let q = g.queues.entry(tenant.to_string()).or_default();
        q.push_back(item);
        if q.len() == 1 {
            g.turn.push_back(tenant.to_string());
        }
        g.len += 1;
        g.activity.touch(tenant, Instant::now());
        drop(g);
        // Every waiter: a reserved worker may be the one free to take it.
        self.ready.notify_all();
        Ok(())
    }

    /// The next item, the tenants served in turn (the one with the fewest items at work first);
    /// blocks while empty, or while the reserve passes over every waiting tenant. `None` once
    /// the queue is closed and empty. The caller reports the item's end with
    /// [`FairQueue::done`].
    pub fn pop(&self) -> Option<Turn<T>> {
        let mut g = self.inner.lock().unwrap();
        loop {
            let now = Instant::now();
            let busy: usize = g.working.values().sum();
            let reserve = if g.closed {
                None
            } else {
                g.activity
                    .reserve(self.workers.saturating_sub(busy), &g.working, now)
            };
            let working = |t: &String| g.working.get(t).copied().unwrap_or(0);
            // `min_by_key` keeps the first of equals: the earliest in the ring.
            let next = (0..g.turn.len())
                .filter(|&i| reserve.as_ref().is_none_or(|r| !r.skips(&g.turn[i])))
                .min_by_key(|&i| working(&g.turn[i]));
            if let Some(tenant) = next.and_then(|i| g.turn.remove(i)) {
                let q = g.queues.get_mut(&tenant)?;
                let item = q.pop_front()?;
                if q.is_empty() {
                    g.queues.remove(&tenant);
                } else {
                    g.turn.push_back(tenant.clone());
                }
                g.len -= 1;
                let shared = g.activity.others_active(&tenant, now);
                let n = g.working.entry(tenant.clone()).or_default();
                *n += 1;
                let working = if shared { *n } else { 1 };
                return Some(Turn {
                    tenant,
                    item,
                    working,
                });
            }
            if g.closed && g.turn.is_empty() {
                return None;
            }
            g = match reserve {
                // Until the reserve lapses, unless an item or an end comes first.
                Some(r) if !g.turn.is_empty() => {
                    self.ready
                        .wait_timeout(g, r.until.saturating_duration_since(now))
                        .unwrap()
                        .0
                }
                _ => self.ready.wait(g).unwrap(),
            };
        }
    }

    /// The work on an item of `tenant` that [`FairQueue::pop`] gave ended.
    pub fn done(&self, tenant: &str) {
        let mut g = self.inner.lock().unwrap();
        if let Some(n) = g.working.get_mut(tenant) {
            *n -= 1;
            if *n == 0 {
                g.working.remove(tenant);
            }
        }
        g.activity.touch(tenant, Instant::now());
        drop(g);
        // A worker held by the reserve may take its tenant's next item now.
        self.ready.notify_all();
    }

    /// The reserve ends (a draining service serves what waits on every worker).
    pub fn end_reserve(&self) {
        self.inner.lock().unwrap().activity = Activity::new(Duration::ZERO);
        self.ready.notify_all();
    }

    /// No more items are accepted; the waiting ones are still served, then `pop` answers `None`.
    pub fn close(&self) {
        self.inner.lock().unwrap().closed = true;
        self.ready.notify_all();
    }

    pub fn is_closed(&self) -> bool {
        self.inner.lock().unwrap().closed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tenants_are_served_in_turn_within_one_bound() {
        let q = FairQueue::new(6);
        for i in 0..4 {
            q.try_push("a", format!("a{i}")).unwrap();
        }
        q.try_push("b", "b0".to_string()).unwrap();
        q.try_push("b", "b1".to_string()).unwrap();
        assert_eq!(q.try_push("c", "c0".to_string()), Err(PushError::Full));
        let order: Vec<String> = (0..6).map(|_| q.pop().unwrap().item).collect();
        assert_eq!(order, ["a0", "b0", "a1", "b1", "a2", "a3"]);
        q.try_push("c", "c0".to_string()).unwrap();
        q.close();
        assert_eq!(q.try_push("c", "c1".to_string()), Err(PushError::Closed));
        assert_eq!(
            q.pop().map(|t| t.item).as_deref(),
            Some("c0"),
            "what waits is still served"
        );
        assert!(q.pop().is_none());
    }

    #[test]
    fn a_tenant_with_fewer_items_at_work_goes_first() {
        let q = FairQueue::new(10);
        for i in 0..5 {
            q.try_push("a", format!("a{i}")).unwrap();
        }
        let a0 = q.pop().unwrap();
        let a1 = q.pop().unwrap();
        assert_eq!((a0.item.as_str(), a1.item.as_str()), ("a0", "a1"));
        // b arrives behind a's backlog while a holds two workers: b's job is the next one.
        q.try_push("b", "b0".to_string()).unwrap();
        q.try_push("b", "b1".to_string()).unwrap();
        assert_eq!(q.pop().unwrap().item, "b0");
        // b at work 1, a at work 2: b again, although a is first in the ring.
        assert_eq!(q.pop().unwrap().item, "b1");
        // a's two end: a at work 0, b at work 2.
        q.done(&a0.tenant);
        q.done(&a1.tenant);
        q.try_push("b", "b2".to_string()).unwrap();
        assert_eq!(q.pop().unwrap().item, "a2", "a at work 0, b at work 2");
        assert_eq!(q.pop().unwrap().item, "a3", "a at work 1, b at work 2");
        assert_eq!(
            q.pop().unwrap().item,
            "b2",
            "equal at work 2: b is earlier in the ring"
        );
    }

    /// A two-worker queue whose reserve lasts `window`, after tenant b's one job ran and ended.
    fn after_b(window: Duration) -> FairQueue<String> {
        let q = FairQueue::with_reserve(10, 2, window);
        q.try_push("b", "b0".to_string()).unwrap();
        let b0 = q.pop().unwrap();
        q.done(&b0.tenant);
        q
    }

    #[test]
    fn the_last_free_worker_waits_for_another_tenant_active_lately() {
        let q = std::sync::Arc::new(after_b(Duration::from_secs(30)));
        for i in 0..3 {
            q.try_push("a", format!("a{i}")).unwrap();
        }
        // Two free workers: a takes one; the last free one is b's while b was active lately.
        assert_eq!(q.pop().unwrap().item, "a0");
        let (q2, (tx, rx)) = (q.clone(), std::sync::mpsc::channel());
        let held = std::thread::spawn(move || tx.send(q2.pop().unwrap().item).unwrap());
        assert!(
            rx.recv_timeout(Duration::from_millis(300)).is_err(),
            "a's backlog does not take the reserved worker"
        );
        q.try_push("b", "b1".to_string()).unwrap();
        assert_eq!(rx.recv_timeout(Duration::from_secs(10)).unwrap(), "b1");
        held.join().unwrap();
        // b at work: the last free worker goes to a again, as a's second job at work while b
        // is active (its CPU share counts both).
        let a1 = q.pop().unwrap();
        assert_eq!((a1.item.as_str(), a1.working), ("a1", 2));
    }

    #[test]
    fn without_another_tenant_or_once_the_window_lapses_every_worker_works() {
        let q = FairQueue::with_reserve(10, 2, Duration::from_millis(200));
        for i in 0..3 {
            q.try_push("a", format!("a{i}")).unwrap();
        }
        assert_eq!(q.pop().unwrap().item, "a0");
        let a1 = q.pop().unwrap();
        assert_eq!(a1.item, "a1", "a alone keeps both workers");
        assert_eq!(a1.working, 1, "and its jobs' priority");
        let ended = Instant::now();
        let q = after_b(Duration::from_millis(200));
        q.try_push("a", "a0".to_string()).unwrap();
        q.try_push("a", "a1".to_string()).unwrap();
        assert_eq!(q.pop().unwrap().item, "a0");
        assert_eq!(q.pop().unwrap().item, "a1", "the reserve lapses");
        // b's activity (its end) came after `ended`: the reserve held at least the window.
        assert!(ended.elapsed() >= Duration::from_millis(200));
        // Closed, what waits is served without a reserve.
        q.try_push("b", "b1".to_string()).unwrap();
        let b1 = q.pop().unwrap();
        q.done(&b1.tenant);
        q.try_push("a", "a2".to_string()).unwrap();
        q.close();
        assert_eq!(q.pop().unwrap().item, "a2");
    }

    #[test]
    fn a_draining_queue_ends_the_reserve() {
        let q = std::sync::Arc::new(after_b(Duration::from_secs(30)));
        q.try_push("a", "a0".to_string()).unwrap();
        q.try_push("a", "a1".to_string()).unwrap();
        assert_eq!(q.pop().unwrap().item, "a0");
        let (q2, (tx, rx)) = (q.clone(), std::sync::mpsc::channel());
        let held = std::thread::spawn(move || tx.send(q2.pop().unwrap().item).unwrap());
        assert!(
            rx.recv_timeout(Duration::from_millis(200)).is_err(),
            "held for b"
        );
        q.end_reserve();
        assert_eq!(rx.recv_timeout(Duration::from_secs(10)).unwrap(), "a1");
        held.join().unwrap();
    }
}
