//! What the fleet exports (`fleet.zip`, `intents.json`) are made from: a mission's sorties as
//! plans with a drone, a slot in mission time and a pad, the scene, and the clock that turns
//! mission seconds into RFC 3339 times. Built by the caller from a mission result, so this layer
//! knows plans, not missions.

use crate::pipeline::PlanResult;
use crate::scene::Scene;

/// One sortie of a mission.
pub struct FleetSortie<'a> {
    pub drone: &'a str,
    /// The sortie's index among its drone's sorties.
    pub index: usize,
    /// Mission time of take-off and landing, seconds.
    pub depart_s: f64,
    pub land_s: f64,
    /// The ids of the points it inspects, in flight order (each held for the mission's dwell).
    pub points: &'a [String],
    /// Its plan: the trajectory starts and ends on the drone's pad.
    pub plan: &'a PlanResult,
}

/// A whole mission for its exports.
pub struct FleetInput<'a> {
    pub mission_id: &'a str,
    pub scene: &'a Scene,
    /// The sorties in the result's order (`k` of `/sorties/{k}`).
    pub sorties: Vec<FleetSortie<'a>>,
    pub clock: MissionClock,
    /// The tracking buffer of a sortie without a tracking simulation, metres.
    pub buffer_m: f64,
}

/// Mission seconds as instants: from the mission's `start_time`, or (relative) from the Unix
/// epoch 1970-01-01T00:00:00Z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MissionClock {
    pub start: jiff::Timestamp,
    pub relative: bool,
}

impl MissionClock {
    /// The clock of a mission's `start_time` (RFC 3339, already checked), or the relative one.
    pub fn new(start_time: Option<&str>) -> Self {
        match start_time.and_then(|s| s.parse::<jiff::Timestamp>().ok()) {
            Some(start) => MissionClock {
                start,
                relative: false,
            },
            None => MissionClock {
                start: jiff::Timestamp::UNIX_EPOCH,
                relative: true,
            },
        }
    }

    /// The instant `mission_s` after the start, rounded to the millisecond towards `round` (down
    /// for a window's start, up for its end, so that the window holds the exact time), in UTC.
    pub fn at(&self, mission_s: f64, round: Round) -> String {
        let ms = mission_s * 1000.0;
        let ms = match round {
            Round::Down => ms.floor(),
            Round::Up => ms.ceil(),
            Round::Nearest => ms.round(),
        };
        let d = jiff::SignedDuration::from_millis(ms.clamp(-1e15, 1e15) as i64);
        self.start.checked_add(d).unwrap_or(self.start).to_string()
    }
}

/// Which way [`MissionClock::at`] rounds to the millisecond.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Round {
    Down,
    Up,
    Nearest,
}

/// A sortie's mission time against its trajectory's time: the drone hovers for the dwell at
/// each inspected point, so after the k-th passage its trajectory runs k dwells late.
pub struct Timeline {
    /// Trajectory times of the passages, ascending.
    passages_s: Vec<f64>,
    dwell_s: f64,
    trajectory_s: f64,
}

impl Timeline {
    /// From the plan's inspections of the sortie's points (their closest approaches) and the
    /// dwell that the sortie's airborne time holds beyond its trajectory.
    pub fn of(s: &FleetSortie<'_>) -> Self {
        let trajectory_s = s.plan.trajectory.duration_s();
        let mut passages_s: Vec<f64> = s
            .points
            .iter()
            .filter_map(|id| s.plan.inspections.iter().find(|i| &i.id == id))
            .map(|i| i.time_s.clamp(0.0, trajectory_s))
            .collect();
        passages_s.sort_by(f64::total_cmp);
        let extra = (s.land_s - s.depart_s - trajectory_s).max(0.0);
        // A point without an inspection record: its hover is put at the landing.
        while passages_s.len() < s.points.len() {
            passages_s.push(trajectory_s);
        }
        let dwell_s = if passages_s.is_empty() {
            0.0
        } else {
            extra / passages_s.len() as f64
        };
        Timeline {
            passages_s,
            dwell_s,
            trajectory_s,
        }
    }

    /// Airborne time, seconds.
    pub fn duration_s(&self) -> f64 {
        self.trajectory_s + self.dwell_s * self.passages_s.len() as f64
    }

    /// The trajectory time at sortie time `t` (from take-off), clamped to the flight.
    pub fn trajectory_time(&self, t: f64) -> f64 {
        let d = self.dwell_s;
        let mut done = 0usize;
        while done < self.passages_s.len() && t >= self.passages_s[done] + (done + 1) as f64 * d {
            done += 1;
        }
        let tau = if done < self.passages_s.len() && t >= self.passages_s[done] + done as f64 * d {
            self.passages_s[done]
        } else {
            t - done as f64 * d
        };
        tau.clamp(0.0, self.trajectory_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clock_counts_from_the_start_or_the_epoch_and_rounds_outwards() {
        let c = MissionClock::new(Some("2026-12-24T08:00:00Z"));
        assert!(!c.relative);
        assert_eq!(c.at(90.0, Round::Nearest), "2026-12-24T08:01:30Z");
        assert_eq!(c.at(1.0001, Round::Down), "2026-12-24T08:00:01Z");
        assert_eq!(c.at(1.0001, Round::Up), "2026-12-24T08:00:01.001Z");
        let r = MissionClock::new(None);
        assert!(r.relative);
        assert_eq!(r.at(61.5, Round::Nearest), "1970-01-01T00:01:01.5Z");
    }

    #[test]
    fn the_timeline_holds_at_every_passage_for_the_dwell() {
        let t = Timeline {
            passages_s: vec![10.0, 20.0],
            dwell_s: 2.0,
            trajectory_s: 30.0,
        };
        assert_eq!(t.duration_s(), 34.0);
        for (at, want) in [
            (5.0, 5.0),
            (11.0, 10.0),
            (12.0, 10.0),
            (13.0, 11.0),
            (22.5, 20.0),
            (25.0, 21.0),
            (34.0, 30.0),
            (40.0, 30.0),
        ] {
            assert_eq!(t.trajectory_time(at), want, "at {at}");
        }
    }
}
