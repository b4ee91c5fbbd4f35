//! The corridor's inequality rows: the tube of each leg on its inner control points (`Exact`) or
//! at its samples (`Sampled`), the flight volume after each `Exact` piece's tube, and each free
//! joint's box and both adjacent tubes.

#![allow(clippy::needless_range_loop)] // index-heavy assembly reads best with indices

use super::layout::{NI, var};
use super::problem::Setup;
use super::sparse::Rows;
use super::volume::Volume;
use crate::math::Vec3;
use crate::traj::bernstein::binom;
use crate::traj::poly::{DEGREE, NCOEF};
use crate::traj::types::CorridorMode;
use nalgebra::Matrix3;

/// One leg's tube: its unit direction, the projection onto the plane across it, its half-width and
/// its length.
struct LegTube {
    t: Vec3,
    perp: Matrix3<f64>,
    delta: f64,
    len: f64,
}

impl LegTube {
    fn new(s: &Setup, leg: usize) -> Self {
        let t = s.dirs[leg];
        Self {
            t,
            perp: Matrix3::identity() - t * t.transpose(),
            delta: s.problem.corridor.deltas_m[leg],
            len: s.lens[leg],
        }
    }

    /// Does the perpendicular offset have no component on world axis a (a leg along that axis)?
    fn along_axis(&self, a: usize) -> bool {
        (0..3).all(|bax| self.perp[(a, bax)] == 0.0)
    }

    /// The rows for one control point P = `offset` + x, x its 3 variables (`cols`, x y z), relative
    /// to the leg's start: each world component of P's perpendicular offset within +-delta, and its
    /// along-track coordinate in [-delta, len + delta]. On a leg along a world axis the offset has
    /// no component on that axis: its rows would be the empty 0 <= delta, which only enlarge the KKT
    /// system, so they are left out.
    fn point_rows(&self, rows: &mut Rows, cols: [usize; 3], offset: &Vec3) {
        let (perp, t, delta) = (&self.perp, &self.t, self.delta);
        for a in 0..3 {
            if self.along_axis(a) {
                continue;
            }
            let fixed: f64 = (0..3).map(|bax| perp[(a, bax)] * offset[bax]).sum();
            for sign in [1.0, -1.0] {
                let row = rows.next_row();
                for bax in 0..3 {
                    if perp[(a, bax)] != 0.0 {
                        rows.i.push(row);
                        rows.j.push(cols[bax]);
                        rows.v.push(sign * perp[(a, bax)]);
                    }
                }
                rows.b.push(delta - sign * fixed);
            }
        }
        let fixed = t.dot(offset);
        for (sign, bound) in [(1.0, self.len + delta), (-1.0, delta)] {
            let row = rows.next_row();
            for bax in 0..3 {
                if t[bax] != 0.0 {
                    rows.i.push(row);
                    rows.j.push(cols[bax]);
                    rows.v.push(sign * t[bax]);
                }
            }
            rows.b.push(bound - sign * fixed);
        }
    }
}

/// Every inequality row but the cones, appended to `rows`: piece by piece its tube (and, `Exact`,
/// its volume rows), then the free joints.
pub fn bound_rows(rows: &mut Rows, s: &Setup, volume: Option<&Volume>) {
    for i in 0..s.m {
        let tube = LegTube::new(s, i);
        match s.problem.corridor.mode {
            CorridorMode::Exact => {
                exact_rows(rows, i, &tube);
                if let Some(v) = volume {
                    v.segment_rows(rows, s, i, &tube.t, tube.delta);
                }
            }
            CorridorMode::Sampled => sampled_rows(rows, s, i, &tube),
        }
    }
    joint_rows(rows, s, volume);
}

/// `Exact`: the tube on every inner control point of segment i. They are offsets from the leg's
/// start already (offset 0: the right-hand sides are delta and len + delta exactly).
fn exact_rows(rows: &mut Rows, i: usize, tube: &LegTube) {
    for mm in 1..=NI {
        let cols = [var(i, 0, mm), var(i, 1, mm), var(i, 2, mm)];
        tube.point_rows(rows, cols, &Vec3::zeros());
    }
}

/// Bernstein basis values at tau.
fn bernstein_at(tau: f64) -> [f64; NCOEF] {
    let n = DEGREE;
    let mut r = [0.0; NCOEF];
    for (m, v) in r.iter_mut().enumerate() {
        *v = binom(n, m) * tau.powi(m as i32) * (1.0 - tau).powi((n - m) as i32);
    }
    r
}

/// `Sampled`, the paper's: the perpendicular offset of segment i within +-delta per world axis at
/// tau = j / (n_c + 1), j = 1..n_c.
fn sampled_rows(rows: &mut Rows, s: &Setup, i: usize, tube: &LegTube) {
    let nc = s.problem.corridor.samples_per_segment;
    let (perp, delta, rel) = (&tube.perp, tube.delta, &s.rel);
    for smp in 1..=nc {
        let bern = bernstein_at(smp as f64 / (nc + 1) as f64);
        for a in 0..3 {
            // As in `Exact`: no row for the axis a leg runs along (it would be empty).
            if tube.along_axis(a) {
                continue;
            }
            // d_a = sum_b perp[a][b] sum_m B_m x_{m,b}; the m = 7 term is fixed.
            let fixed: f64 = (0..3)
                .map(|bax| perp[(a, bax)] * bern[DEGREE] * rel[i][bax])
                .sum();
            for sign in [1.0, -1.0] {
                let row = rows.next_row();
                for bax in 0..3 {
                    if perp[(a, bax)] == 0.0 {
                        continue;
                    }
                    for mm in 1..=NI {
                        rows.i.push(row);
                        rows.j.push(var(i, bax, mm));
                        rows.v.push(sign * perp[(a, bax)] * bern[mm]);
                    }
                }
                rows.b.push(delta - sign * fixed);
            }
        }
    }
}

/// Free joints: inside the box around the waypoint (cut to both legs' volume bounds), and, as the
/// last control point of leg j - 1 and the first of leg j, inside both tubes.
fn joint_rows(rows: &mut Rows, s: &Setup, volume: Option<&Volume>) {
    for j in 1..s.m {
        let Some(base) = s.layout.jv[j] else { continue };
        let f = s.problem.corridor.joint_box_m[j];
        for a in 0..3 {
            let (lo, hi) = match volume {
                Some(v) => v.cut_joint_box(s, j, a, -f, f),
                None => (-f, f),
            };
            // The waypoint itself is inside its legs' bounds, so 0 stays feasible.
            for (sign, bound) in [(1.0, hi.max(0.0)), (-1.0, (-lo).max(0.0))] {
                rows.push_single(base + a, sign, bound);
            }
        }
        // Leg j - 1 sees the joint at rel[j - 1] + o, leg j at o.
        for (leg, offset) in [(j - 1, s.rel[j - 1]), (j, Vec3::zeros())] {
            let cols = [base, base + 1, base + 2];
            LegTube::new(s, leg).point_rows(rows, cols, &offset);
        }
    }
}
