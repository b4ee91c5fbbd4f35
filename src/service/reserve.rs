//! The reserved worker: while another tenant has been active within a window, the last free
//! worker of a pool does not take a job of a tenant that already has work running in that pool.
//! So a tenant that floods the queue holds every worker but one, and another tenant's next job
//! starts at once instead of waiting for one of the flood's plans to end. A tenant alone keeps
//! every worker; the reserve costs the flooding tenant one worker for at most the window after
//! the other tenant was last seen. The memory queue and the Redis store's worker slots both
//! keep an [`Activity`] and ask it which tenants the last free worker passes over.

use std::collections::HashMap;
use std::time::{Duration, Instant};

/// Entries kept before the ones older than the window are dropped.
const PRUNE_AT: usize = 256;

/// When each tenant was last active in a pool (a job queued, started or ended there).
#[derive(Debug)]
pub struct Activity {
    window: Duration,
    last: HashMap<String, Instant>,
}

/// What the last free worker must pass over: the tenants with work running, until `until`
/// (when the other tenants' activity falls out of the window), unless something changes first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reserve {
    pub skip: Vec<String>,
    pub until: Instant,
}

impl Reserve {
    pub fn skips(&self, tenant: &str) -> bool {
        self.skip.iter().any(|t| t == tenant)
    }
}

impl Activity {
    /// A zero window turns the reserve off.
    pub fn new(window: Duration) -> Activity {
        Activity {
            window,
            last: HashMap::new(),
        }
    }

    /// `tenant` was active at `now`.
    pub fn touch(&mut self, tenant: &str, now: Instant) {
        if self.window.is_zero() {
            return;
        }
        if self.last.len() >= PRUNE_AT {
            let window = self.window;
            self.last
                .retain(|_, t| now.saturating_duration_since(*t) < window);
        }
        match self.last.get_mut(tenant) {
            Some(t) => *t = now,
            None => {
                self.last.insert(tenant.to_string(), now);
            }
        }
    }

    /// Whether a tenant other than `tenant` was active within the window.
    pub fn others_active(&self, tenant: &str, now: Instant) -> bool {
        self.last
            .iter()
            .any(|(t, &at)| t != tenant && now.saturating_duration_since(at) < self.window)
    }

    /// The reserve a worker must keep when `free` workers (itself included) are free and
    /// `working` counts each tenant's running jobs: none unless it is the last free worker, some
    /// tenant has work running, and a tenant without running work was active within the window.
    pub fn reserve(
        &self,
        free: usize,
        working: &HashMap<String, usize>,
        now: Instant,
    ) -> Option<Reserve> {
        if self.window.is_zero() || free != 1 {
            return None;
        }
        let at_work = |t: &str| working.get(t).is_some_and(|&n| n > 0);
        let until = self
            .last
            .iter()
            .filter(|(t, _)| !at_work(t))
            .map(|(_, &at)| at + self.window)
            .filter(|&u| u > now)
            .max()?;
        let mut skip: Vec<String> = working
            .iter()
            .filter(|&(_, &n)| n > 0)
            .map(|(t, _)| t.clone())
            .collect();
        if skip.is_empty() {
            return None;
        }
        skip.sort();
        Some(Reserve { skip, until })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn working(pairs: &[(&str, usize)]) -> HashMap<String, usize> {
        pairs.iter().map(|&(t, n)| (t.to_string(), n)).collect()
    }

    #[test]
    fn the_last_free_worker_passes_over_busy_tenants_while_another_was_active() {
        let t0 = Instant::now();
        let mut a = Activity::new(Duration::from_secs(5));
        a.touch("a", t0);
        a.touch("b", t0);
        let w = working(&[("a", 1)]);
        let r = a.reserve(1, &w, t0 + Duration::from_secs(1)).unwrap();
        assert_eq!(r.skip, ["a"]);
        assert_eq!(r.until, t0 + Duration::from_secs(5));
        assert!(r.skips("a") && !r.skips("b"));
        // Not the last free worker, or b's activity out of the window: no reserve.
        assert_eq!(a.reserve(2, &w, t0), None);
        assert_eq!(a.reserve(1, &w, t0 + Duration::from_secs(5)), None);
        // b at work too: nobody else is waiting for a worker.
        assert_eq!(a.reserve(1, &working(&[("a", 1), ("b", 1)]), t0), None);
        // Nothing running: the worker may take anything.
        assert_eq!(a.reserve(1, &working(&[]), t0), None);
        assert!(a.others_active("a", t0 + Duration::from_secs(1)));
        assert!(!a.others_active("a", t0 + Duration::from_secs(5)));
    }

    #[test]
    fn a_tenant_alone_or_a_zero_window_keeps_every_worker() {
        let t0 = Instant::now();
        let mut alone = Activity::new(Duration::from_secs(5));
        alone.touch("a", t0);
        assert_eq!(alone.reserve(1, &working(&[("a", 3)]), t0), None);
        let mut off = Activity::new(Duration::ZERO);
        off.touch("a", t0);
        off.touch("b", t0);
        assert_eq!(off.reserve(1, &working(&[("a", 1)]), t0), None);
    }

    #[test]
    fn old_entries_are_pruned() {
        let t0 = Instant::now();
        let mut a = Activity::new(Duration::from_secs(1));
        for i in 0..PRUNE_AT {
            a.touch(&format!("t{i}"), t0);
        }
        a.touch("late", t0 + Duration::from_secs(2));
        assert_eq!(a.last.len(), 1);
    }
}
