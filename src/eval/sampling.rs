//! A finished plan sampled on a uniform time grid, with the deviation from the route: what the
//! plots draw and the CSV and geographic exports write.

use super::polyline::PolylineIndex;
use crate::math::{Vec3, v3};
use crate::pipeline::PlanResult;

/// Used when neither the caller nor the plan gives a usable sampling step.
pub(crate) const DEFAULT_DT_S: f64 = 0.1;

/// The sampling step: `dt` if positive and finite, else `fallback`, else [`DEFAULT_DT_S`];
/// stretched so that at most `max_samples` samples cover `duration_s` (endpoints included).
pub(crate) fn bounded_dt(dt: f64, fallback: f64, duration_s: f64, max_samples: usize) -> f64 {
    let usable = |v: f64| v.is_finite() && v > 0.0;
    let mut dt = if usable(dt) {
        dt
    } else if usable(fallback) {
        fallback
    } else {
        DEFAULT_DT_S
    };
    if usable(duration_s) {
        let min_dt = duration_s / max_samples.saturating_sub(2).max(1) as f64;
        if dt < min_dt {
            dt = min_dt;
        }
    }
    dt
}

/// The trajectory of a plan sampled on a uniform time grid, with the deviation from the route.
#[derive(Clone, Debug, Default)]
pub(crate) struct PlanSamples {
    pub t: Vec<f64>,
    pub pos: Vec<Vec3>,
    pub vel: Vec<Vec3>,
    pub acc: Vec<Vec3>,
    pub yaw: Vec<f64>,
    /// Distance to the nearest point of the route polyline, NaN when the route is empty.
    pub deviation: Vec<f64>,
}

impl PlanSamples {
    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}

/// Samples `result.trajectory` every `dt` seconds (see [`bounded_dt`]), at most `max_samples`.
pub(crate) fn sample_plan(result: &PlanResult, dt: f64, max_samples: usize) -> PlanSamples {
    let traj = &result.trajectory;
    let duration = traj.duration_s();
    if traj.is_empty() || !duration.is_finite() || duration < 0.0 {
        return PlanSamples::default();
    }
    let dt = bounded_dt(dt, result.params.sample_dt_s, duration, max_samples);
    let route = RouteDistance::new(&result.route.waypoints);
    let mut out = PlanSamples::default();
    for s in traj.sample(dt).into_iter().take(max_samples.max(1)) {
        let st = s.state;
        out.t.push(s.t);
        out.pos.push(st.pos);
        out.vel.push(st.vel);
        out.acc.push(st.acc);
        out.yaw.push(st.yaw);
        out.deviation.push(route.distance(&st.pos));
    }
    out
}

/// Distance queries against the route polyline: the evaluation's own grid index
/// ([`PolylineIndex`]), so plots and metrics measure deviation the same way.
/// Non-finite waypoints are skipped; an empty route gives NaN.
pub(crate) struct RouteDistance {
    index: PolylineIndex,
    empty: bool,
}

impl RouteDistance {
    pub fn new(waypoints: &[[f64; 3]]) -> Self {
        let pts: Vec<Vec3> = waypoints
            .iter()
            .filter(|w| w.iter().all(|c| c.is_finite()))
            .map(|w| v3(*w))
            .collect();
        Self {
            empty: pts.is_empty(),
            index: PolylineIndex::new(&pts),
        }
    }

    /// Distance from `p` to the nearest point of the polyline (NaN for an empty route or point).
    pub fn distance(&self, p: &Vec3) -> f64 {
        if self.empty || !p.iter().all(|c| c.is_finite()) {
            return f64::NAN;
        }
        self.index.distance(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_distance_matches_brute_force() {
        let wps: Vec<[f64; 3]> = (0..200)
            .map(|i| {
                let a = i as f64 * 0.37;
                [10.0 * a.cos() + i as f64, 10.0 * a.sin(), (i % 7) as f64]
            })
            .collect();
        let rd = RouteDistance::new(&wps);
        let pts: Vec<Vec3> = wps.iter().map(|w| v3(*w)).collect();
        let brute = |p: &Vec3| {
            pts.windows(2)
                .map(|w| crate::math::point_segment_distance(p, &w[0], &w[1]).0)
                .fold(f64::INFINITY, f64::min)
        };
        assert!(RouteDistance::new(&[]).distance(&Vec3::zeros()).is_nan());
        for k in 0..500 {
            let p = Vec3::new(
                (k as f64 * 1.7) % 230.0 - 10.0,
                (k as f64 * 3.1) % 60.0 - 30.0,
                (k as f64 * 0.9) % 40.0 - 10.0,
            );
            let (a, b) = (rd.distance(&p), brute(&p));
            assert!((a - b).abs() < 1e-9, "{p:?}: {a} vs {b}");
        }
    }

    #[test]
    fn the_step_is_stretched_to_bound_the_samples() {
        assert!(bounded_dt(0.1, 0.1, 1.0e6, 1000) >= 1.0e6 / 998.0);
    }
}
