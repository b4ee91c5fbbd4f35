//! Wall time per stage, in milliseconds, as plans and missions report it in `timing_ms`.

use std::collections::BTreeMap;
use std::time::Instant;

/// Adds the time since the last lap to a stage's total; `finish` adds the `total` entry.
pub struct StageClock {
    timing: BTreeMap<String, f64>,
    clock: Instant,
}

impl StageClock {
    pub fn start() -> Self {
        StageClock {
            timing: BTreeMap::new(),
            clock: Instant::now(),
        }
    }

    /// Charges the time since the previous lap (or the start) to stage `name`.
    pub fn lap(&mut self, name: &str) {
        let now = Instant::now();
        *self.timing.entry(name.to_string()).or_insert(0.0) +=
            (now - self.clock).as_secs_f64() * 1e3;
        self.clock = now;
    }

    /// The time per stage, with `total` the sum of the stages.
    pub fn finish(mut self) -> BTreeMap<String, f64> {
        let total = self.timing.values().sum();
        self.timing.insert("total".into(), total);
        self.timing
    }
}
