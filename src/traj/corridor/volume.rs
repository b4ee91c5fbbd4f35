//! The flight volume in the `Exact` QP: per leg the box every control point must stay in
//! ([`leg_bounds`]), and its rows on the inner control points where the tube alone does not keep the
//! piece inside. Why the bound never makes the straight route infeasible: docs/corridor.md.

use super::layout::{NI, var};
use super::problem::Setup;
use super::sparse::Rows;
use crate::math::Vec3;
use crate::traj::minsnap;
use crate::traj::poly::DEGREE;
use crate::traj::types::{Boundary, CorridorMode, VolumeBound};

/// Per segment and axis, the interval [lo, hi] every control point of that segment must lie in: the
/// volume shrunk by the margin, widened on each face to the leg's nearer endpoint where that endpoint
/// is closer to the face than the margin, and never beyond the volume (unless an endpoint itself is
/// outside it: then to that endpoint, so that the straight leg is always feasible).
pub fn leg_bounds(waypoints: &[Vec3], v: &VolumeBound) -> Vec<[(f64, f64); 3]> {
    let margin = v.margin_m.max(0.0);
    waypoints
        .windows(2)
        .map(|w| {
            [0, 1, 2].map(|a| {
                let (e_lo, e_hi) = (w[0][a].min(w[1][a]), w[0][a].max(w[1][a]));
                let lo = (v.min[a] + margin).max(v.min[a]).min(e_lo);
                let hi = (v.max[a] - margin).min(v.max[a]).max(e_hi);
                (lo, hi)
            })
        })
        .collect()
}

/// Slack below which the tube alone is not trusted to keep a segment inside the volume, metres.
const VOLUME_SLACK_M: f64 = 1e-6;

/// The volume of an `Exact` QP: the bounds of every leg, and which ends are at rest.
pub struct Volume {
    /// [`leg_bounds`] per leg.
    pub bounds: Vec<[(f64, f64); 3]>,
    rest_start: bool,
    rest_end: bool,
}

impl Volume {
    /// The volume of the problem's corridor, if it has one and is `Exact`.
    pub fn of(s: &Setup) -> Option<Self> {
        let p = s.problem;
        let v = match (&p.corridor.volume, p.corridor.mode) {
            (Some(v), CorridorMode::Exact) => v,
            _ => return None,
        };
        let rest_start = minsnap::boundary_at_rest(&Boundary {
            end_vel: Vec3::zeros(),
            end_acc: Vec3::zeros(),
            ..p.boundary.clone()
        });
        let rest_end = minsnap::boundary_at_rest(&Boundary {
            start_vel: Vec3::zeros(),
            start_acc: Vec3::zeros(),
            ..p.boundary.clone()
        });
        Some(Self {
            bounds: leg_bounds(p.waypoints, v),
            rest_start,
            rest_end,
        })
    }

    /// Is control point `mm` of segment `i` pinned to its waypoint by rest (v = a = j = 0 at the
    /// start, the end or a dwell)?
    fn pinned(&self, s: &Setup, i: usize, mm: usize) -> bool {
        let at_start = mm <= 3 && ((i == 0 && self.rest_start) || s.is_dwell(i));
        let at_end = mm >= DEGREE - 3 && ((i + 1 == s.m && self.rest_end) || s.is_dwell(i + 1));
        at_start || at_end
    }

    /// Segment i's rows, on the axes where the tube does not already keep it inside (its control
    /// points lie within delta (1 + |t_a|) of the leg's range on axis a; `t` the leg's direction).
    pub fn segment_rows(&self, rows: &mut Rows, s: &Setup, i: usize, t: &Vec3, delta: f64) {
        let waypoints = s.problem.waypoints;
        for a in 0..3 {
            let (lo, hi) = self.bounds[i][a];
            let reach = delta * (1.0 + t[a].abs());
            let (w0, w1) = (waypoints[i][a], waypoints[i + 1][a]);
            let need_lo = w0.min(w1) - reach < lo + VOLUME_SLACK_M;
            let need_hi = w0.max(w1) + reach > hi - VOLUME_SLACK_M;
            for mm in 1..=NI {
                // A control point pinned to its waypoint is inside its own bounds: a row there
                // would only be a degenerate active constraint.
                if self.pinned(s, i, mm) {
                    continue;
                }
                if need_hi {
                    rows.push_single(var(i, a, mm), 1.0, hi - w0);
                }
                if need_lo {
                    rows.push_single(var(i, a, mm), -1.0, w0 - lo);
                }
            }
        }
    }

    /// Joint j's box [lo, hi] on axis a (offsets from its waypoint) cut to both adjacent legs'
    /// bounds.
    pub fn cut_joint_box(&self, s: &Setup, j: usize, a: usize, lo: f64, hi: f64) -> (f64, f64) {
        let w = s.problem.waypoints[j][a];
        let (mut lo, mut hi) = (lo, hi);
        for leg in [j - 1, j] {
            lo = lo.max(self.bounds[leg][a].0 - w);
            hi = hi.min(self.bounds[leg][a].1 - w);
        }
        (lo, hi)
    }
}
