//! The worker slots of this replica: plans running at once, its workers' and direct runs',
//! at most `QUAYPLAN_WORKERS`, with each tenant's share of them and when each tenant was last
//! active here, so that the last free slot keeps the reserve of [`crate::service::reserve`].

use crate::service::reserve::{Activity, Reserve};
use std::collections::HashMap;
use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

struct Inner {
    taken: usize,
    /// Per tenant, the slots its runs hold.
    working: HashMap<String, usize>,
    activity: Activity,
}

pub struct Slots {
    max: usize,
    inner: Mutex<Inner>,
    /// A slot was freed, or a tenant was active (a held worker looks again).
    changed: Condvar,
    /// Held by a worker from its reserve's reading to its job's binding, so that the next
    /// worker's reserve counts the bound job.
    binding: Mutex<()>,
}

impl Slots {
    pub fn new(max: usize, reserve_window: Duration) -> Slots {
        Slots {
            max,
            inner: Mutex::new(Inner {
                taken: 0,
                working: HashMap::new(),
                activity: Activity::new(reserve_window),
            }),
            changed: Condvar::new(),
            binding: Mutex::new(()),
        }
    }

    /// A slot for a direct run of `tenant`, if one is free now and the reserve does not keep it
    /// for another tenant (freed with [`Slots::free`]).
    pub fn try_take(&self, tenant: &str) -> bool {
        let mut g = self.inner.lock().unwrap();
        if g.taken >= self.max {
            return false;
        }
        let reserve = g
            .activity
            .reserve(self.max - g.taken, &g.working, Instant::now());
        if reserve.is_some_and(|r| r.skips(tenant)) {
            return false;
        }
        g.taken += 1;
        *g.working.entry(tenant.to_string()).or_default() += 1;
        true
    }

    /// A slot for an entry a worker took: waits while direct runs hold them all (at most one
    /// plan's time; the entry stays this worker's meanwhile). Held until released or dropped.
    pub fn take(&self) -> SlotGuard<'_> {
        let mut g = self.inner.lock().unwrap();
        while g.taken >= self.max {
            g = self.changed.wait(g).unwrap();
        }
        g.taken += 1;
        SlotGuard {
            slots: Some(self),
            tenant: None,
        }
    }

    /// Held while a worker reads its slot's reserve ([`SlotGuard::skip`]) and binds its job
    /// ([`SlotGuard::assign`]): one worker at a time.
    pub fn binding(&self) -> std::sync::MutexGuard<'_, ()> {
        self.binding.lock().unwrap()
    }

    /// A direct run's slot of `tenant` is free.
    pub fn free(&self, tenant: &str) {
        self.release(Some(tenant));
    }

    fn release(&self, tenant: Option<&str>) {
        let mut g = self.inner.lock().unwrap();
        g.taken = g.taken.saturating_sub(1);
        if let Some(t) = tenant {
            if let Some(n) = g.working.get_mut(t) {
                *n -= 1;
                if *n == 0 {
                    g.working.remove(t);
                }
            }
            g.activity.touch(t, Instant::now());
        }
        drop(g);
        self.changed.notify_all();
    }

    /// `tenant` queued a job on this replica.
    pub fn touch(&self, tenant: &str) {
        self.inner
            .lock()
            .unwrap()
            .activity
            .touch(tenant, Instant::now());
        self.changed.notify_all();
    }

    /// Whether a tenant other than `tenant` was active here within the reserve's window.
    pub fn others_active(&self, tenant: &str) -> bool {
        self.inner
            .lock()
            .unwrap()
            .activity
            .others_active(tenant, Instant::now())
    }

    /// Waits up to `timeout` for a slot to be freed or a tenant to be active here.
    pub fn wait_change(&self, timeout: Duration) {
        let g = self.inner.lock().unwrap();
        let _ = self.changed.wait_timeout(g, timeout).unwrap();
    }
}

/// A slot a worker holds ([`Slots::take`]), freed once.
pub struct SlotGuard<'a> {
    slots: Option<&'a Slots>,
    /// The tenant whose job runs on it, once bound.
    tenant: Option<String>,
}

impl SlotGuard<'_> {
    /// The tenants this slot's job must not be of now (the reserve, when it is the last free
    /// slot), empty for none. Read under [`Slots::binding`].
    pub fn skip(&self) -> Vec<String> {
        let Some(s) = self.slots else {
            return Vec::new();
        };
        let g = s.inner.lock().unwrap();
        // This slot is free for the reserve's count until it is bound.
        let free = s.max.saturating_sub(g.taken) + 1;
        let r: Option<Reserve> = g.activity.reserve(free, &g.working, Instant::now());
        r.map_or_else(Vec::new, |r| r.skip)
    }

    /// The slot runs a job of `tenant`.
    pub fn assign(&mut self, tenant: &str) {
        if let Some(s) = self.slots
            && self.tenant.is_none()
        {
            let mut g = s.inner.lock().unwrap();
            *g.working.entry(tenant.to_string()).or_default() += 1;
            self.tenant = Some(tenant.to_string());
        }
    }

    pub fn release(&mut self) {
        if let Some(s) = self.slots.take() {
            s.release(self.tenant.as_deref());
        }
    }
}

impl Drop for SlotGuard<'_> {
    fn drop(&mut self) {
        self.release();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_last_slot_is_kept_for_a_tenant_active_lately() {
        let s = Slots::new(2, Duration::from_secs(30));
        assert!(s.try_take("b"));
        s.free("b");
        assert!(s.try_take("a"), "two free slots: a takes one");
        assert!(!s.try_take("a"), "the last is b's while b was active");
        let mut w = s.take();
        assert_eq!(w.skip(), ["a"], "a worker on it passes over a");
        w.assign("b");
        drop(w);
        assert!(s.try_take("b"));
        assert!(!s.try_take("a"), "every slot taken");
        s.free("b");
        s.free("a");
        let mut w = s.take();
        assert!(w.skip().is_empty(), "nothing running: no reserve");
        w.assign("a");
        assert_eq!(s.take().skip(), ["a"]);
    }

    #[test]
    fn a_tenant_alone_takes_every_slot() {
        let s = Slots::new(2, Duration::from_secs(30));
        s.touch("a");
        assert!(s.try_take("a") && s.try_take("a"));
    }
}
