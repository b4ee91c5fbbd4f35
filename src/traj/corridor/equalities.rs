//! The equality rows: continuity of derivatives 1..4 at every joint (4 omitted where
//! [`continuity_orders`] says so), rest at dwell joints, and the boundary velocity, acceleration
//! and jerk at both ends. All are rows over the control points in normalised time.

#![allow(clippy::needless_range_loop)] // index-heavy assembly reads best with indices

use super::problem::Setup;
use super::sparse::Rows;
use crate::math::Vec3;
use crate::traj::bernstein::binom;
use crate::traj::minsnap;
use crate::traj::poly::{DEGREE, NCOEF};
use crate::traj::types::{Corridor, CorridorMode};

/// The highest derivative kept continuous at each joint (index j = 1..M-1; entry 0 unused): 3 (jerk)
/// at dwell joints and, in `Exact` mode, at corners too sharp for the two tubes to share a snap; 4
/// (snap) elsewhere.
///
/// Why: near a corner every derivative must be nearly perpendicular-free for both legs, and a
/// degree-7 piece has only 8 control points, so it cannot start and end with derivatives 1..4 all
/// pinned (that needs 10). Through jerk, the rest-to-rest piece (4 control points at each end) always
/// fits any tube, so the `Exact` QP is always feasible. A corner counts as sharp when it turns by
/// more than 90 degrees, or when the shorter leg's offset across the other leg, L sin(theta), exceeds
/// a quarter of the narrower delta: then a shared snap would have to leave one of the tubes.
pub fn continuity_orders(
    waypoints: &[Vec3],
    dwell: &[usize],
    corridor: Option<&Corridor>,
) -> Vec<usize> {
    let m = waypoints.len().saturating_sub(1);
    let mut orders = vec![4; m.max(1)];
    for j in 1..m {
        if dwell.contains(&j) {
            orders[j] = 3;
            continue;
        }
        let Some(c) = corridor.filter(|c| c.mode == CorridorMode::Exact) else {
            continue;
        };
        let (u, v) = (
            waypoints[j] - waypoints[j - 1],
            waypoints[j + 1] - waypoints[j],
        );
        let (lu, lv) = (u.norm(), v.norm());
        if lu <= 0.0 || lv <= 0.0 {
            continue;
        }
        let (cos, sin) = (u.dot(&v) / (lu * lv), u.cross(&v).norm() / (lu * lv));
        let delta = c.deltas_m[j - 1].min(c.deltas_m[j]);
        if cos < 0.0 || lu.min(lv) * sin > 0.25 * delta {
            orders[j] = 3;
        }
    }
    orders
}

/// Coefficients over the control points of the k-th tau-derivative at tau = 0 (`end` false) or 1,
/// divided by n!/(n-k)!.
fn deriv_row(k: usize, end: bool) -> [f64; NCOEF] {
    // The k-th forward difference; the derivative is n!/(n-k)! times it. The factor is left out so
    // the rows are O(1) (it is put back on the right-hand sides that carry physical values).
    let n = DEGREE;
    let mut r = [0.0; NCOEF];
    for m in 0..=k {
        let sign = if (k - m).is_multiple_of(2) { 1.0 } else { -1.0 };
        let idx = if end { n - k + m } else { m };
        r[idx] += sign * binom(k, m);
    }
    r
}

/// n!/(n-k)! for the degree n = 7.
fn dfac(k: usize) -> f64 {
    (0..k).map(|j| (DEGREE - j) as f64).product()
}

/// Per derivative order k = 0..4, its row at the start and at the end of a piece.
type DerivRows = Vec<([f64; NCOEF], [f64; NCOEF])>;

/// Every equality row, joint by joint (continuity, then rest at a dwell joint), then the boundary.
pub fn equality_rows(s: &Setup) -> Rows {
    let mut eq = Rows::default();
    let drow: DerivRows = (0..=4)
        .map(|k| (deriv_row(k, false), deriv_row(k, true)))
        .collect();
    let p = s.problem;
    let orders = continuity_orders(p.waypoints, &s.dwell, Some(p.corridor));
    for j in 1..s.m {
        continuity_rows(&mut eq, s, &drow, j, orders[j]);
        if s.is_dwell(j) {
            dwell_rows(&mut eq, s, &drow, j);
        }
    }
    boundary_rows(&mut eq, s, &drow);
    eq
}

/// Joint j between segment j - 1 (end) and j (start): derivatives 1..=`kmax` equal, per axis.
fn continuity_rows(eq: &mut Rows, s: &Setup, drow: &DerivRows, j: usize, kmax: usize) {
    let durations = s.problem.durations;
    let (rel, jv) = (&s.rel, &s.layout.jv);
    let (ta, tb) = (durations[j - 1], durations[j]);
    for k in 1..=kmax {
        // (T_a / T_b)^k, with the row divided by max(1, ratio) so its entries stay O(1).
        let ratio = (ta / tb).powi(k as i32);
        let norm = 1.0 / ratio.max(1.0);
        for a in 0..3 {
            let row = eq.next_row();
            let mut c0 = drow[k].1;
            c0.iter_mut().for_each(|v| *v *= norm);
            let fixed = eq.push_ctrl(row, j - 1, a, &c0, rel[j - 1][a]);
            eq.push_joints(row, j - 1, a, &c0, jv);
            let mut c = drow[k].0;
            c.iter_mut().for_each(|v| *v *= -ratio * norm);
            let fixed2 = eq.push_ctrl(row, j, a, &c, rel[j][a]);
            eq.push_joints(row, j, a, &c, jv);
            eq.b.push(-fixed - fixed2);
        }
    }
}

/// Dwell joint j: velocity, acceleration and jerk zero at the end of segment j - 1 (continuity
/// carries them to the start of j).
fn dwell_rows(eq: &mut Rows, s: &Setup, drow: &DerivRows, j: usize) {
    let (rel, jv) = (&s.rel, &s.layout.jv);
    for k in 1..=3 {
        for a in 0..3 {
            let row = eq.next_row();
            let fixed = eq.push_ctrl(row, j - 1, a, &drow[k].1, rel[j - 1][a]);
            eq.push_joints(row, j - 1, a, &drow[k].1, jv);
            eq.b.push(-fixed);
        }
    }
}

/// The boundary's velocity, acceleration and (zero) jerk at the start of the first piece and the
/// end of the last, per order and axis, start row first.
fn boundary_rows(eq: &mut Rows, s: &Setup, drow: &DerivRows) {
    let (durations, m) = (s.problem.durations, s.m);
    let (rel, jv) = (&s.rel, &s.layout.jv);
    let (start, end) = minsnap::boundary_ends(s.problem.boundary);
    for k in 1..=3 {
        for a in 0..3 {
            let row = eq.next_row();
            let fixed = eq.push_ctrl(row, 0, a, &drow[k].0, rel[0][a]);
            eq.push_joints(row, 0, a, &drow[k].0, jv);
            eq.b.push(start[k - 1][a] * durations[0].powi(k as i32) / dfac(k) - fixed);
            let row = eq.next_row();
            let fixed = eq.push_ctrl(row, m - 1, a, &drow[k].1, rel[m - 1][a]);
            eq.push_joints(row, m - 1, a, &drow[k].1, jv);
            eq.b.push(end[k - 1][a] * durations[m - 1].powi(k as i32) / dfac(k) - fixed);
        }
    }
}
