//! The worker slots of this replica: plans running at once, its workers' and direct runs',
//! at most `QUAYPLAN_WORKERS`.

use std::sync::{Condvar, Mutex};

pub struct Slots {
    max: usize,
    taken: Mutex<usize>,
    freed: Condvar,
}

impl Slots {
    pub fn new(max: usize) -> Slots {
        Slots {
            max,
            taken: Mutex::new(0),
            freed: Condvar::new(),
        }
    }

    /// A slot for a direct run, if one is free now (freed with [`Slots::free`]).
    pub fn try_take(&self) -> bool {
        let mut n = self.taken.lock().unwrap();
        if *n < self.max {
            *n += 1;
            true
        } else {
            false
        }
    }

    /// A slot for an entry a worker took: waits while direct runs hold them all (at most one
    /// plan's time; the entry stays this worker's meanwhile). Held until released or dropped.
    pub fn take(&self) -> SlotGuard<'_> {
        let mut n = self.taken.lock().unwrap();
        while *n >= self.max {
            n = self.freed.wait(n).unwrap();
        }
        *n += 1;
        SlotGuard(Some(self))
    }

    pub fn free(&self) {
        let mut n = self.taken.lock().unwrap();
        *n = n.saturating_sub(1);
        self.freed.notify_one();
    }
}

/// A slot a worker holds ([`Slots::take`]), freed once.
pub struct SlotGuard<'a>(Option<&'a Slots>);

impl SlotGuard<'_> {
    pub fn release(&mut self) {
        if let Some(s) = self.0.take() {
            s.free();
        }
    }
}

impl Drop for SlotGuard<'_> {
    fn drop(&mut self) {
        self.release();
    }
}
