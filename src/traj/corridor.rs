//! The corridor-constrained minimum-snap QP (paper, section 5.3), solved with clarabel.
//!
//! Leg i runs from r_i to r_{i+1} with unit direction t_i and length L_i. The perpendicular offset of
//! the trajectory is d_i(t) = (r(t) - r_i) - ((r(t) - r_i) . t_i) t_i, and the corridor asks
//! ||d_i(t)||_inf <= delta_i (world axes).
//!
//! Variables: the Bernstein control values of each segment and axis in normalised time
//! tau = t / T_i, relative to the leg start r_i, so they are metres of the order of the leg. The
//! first and last are the waypoints, so only the 6 inner ones per axis are variables. clarabel then
//! solves for their offsets from the UQP optimum at the same durations. That optimum satisfies every
//! equality, so the QP's objective is O(1) instead of a large cancellation (with plain control points,
//! clarabel stalled with InsufficientProgress). The snap cost of a segment is T_i^-7 b^T Q_b b, and
//! the objective is divided by the UQP cost so that the solver's tolerances are relative. Continuity of derivatives 1..4 at joints
//! (4 omitted at dwell joints, where the vehicle stops) and the boundary and dwell conditions are
//! sparse equalities.
//!
//! Modes:
//! - [`CorridorMode::Sampled`], the paper's: the bound at tau = j / (n_c + 1), j = 1..n_c.
//! - [`CorridorMode::Exact`], ours: the bound on every control point of the offset. The offset is
//!   linear in the control points, so by the convex hull property it holds for every t. We also bound
//!   the along-track coordinate of every control point, (P - r_i) . t_i in [-delta_i, L_i + delta_i].
//!   The set {||perp||_inf <= delta, along in [-delta, L + delta]} is convex and contains every control
//!   point, hence the whole segment; any of its points is within sqrt(delta^2 + 3 delta^2) = 2 delta_i
//!   of the leg (perpendicular Euclidean part at most sqrt(3) delta, along-track overshoot at most
//!   delta). The pipeline relies on this: a leg whose 2 delta_i tube is free is collision-free by
//!   construction.
//!
//! The flight volume. In `Exact` mode, when [`Corridor::volume`] is set, every inner control point of
//! every segment is also bounded by the volume's six axis-aligned half-spaces, so (convex hull again)
//! the whole trajectory stays inside for every t by construction. The box is shrunk by
//! [`VolumeBound::margin_m`] (the floor and the walls are obstacles like any other), except on the legs
//! that start or end closer to a face than the margin (take-off and landing pads on the ground, points
//! near a wall): there the bound on that face relaxes to the nearer endpoint of the leg, never beyond
//! the volume itself (see [`leg_bounds`]). The straight leg always satisfies its own bounds, so the
//! bound never makes the route itself infeasible. `Sampled` mode (the paper's) ignores the volume;
//! the pipeline's collision loop repairs its exits.
//!
//! Free joints. In `Exact` mode, [`Corridor::joint_box_m`] may let an interior joint move off its
//! waypoint: the joint then gets 3 variables of its own (after every piece's inner control points),
//! shared as control point 7 of the piece before and 0 of the piece after, so position continuity
//! holds by construction and the continuity rows name both. The joint stays in its axis-aligned box
//! (cut to both legs' volume bounds) and in both legs' tubes, so every control point of every piece
//! is still in its own leg's tube and the containment and clearance arguments above are unchanged.
//! The pipeline frees corners under `fastest` (issue 16): a path that must pass through a corner
//! vertex bends outwards first and inwards after, while a free corner is rounded on the inside.
//! The ends, dwell points and every joint of a QP with kinematic cones stay fixed. With no free
//! joint the QP is built exactly as before.
//!
//! How narrow a corridor can be. Snap is continuous (C4) at gentle joints; at dwell joints and, in
//! `Exact` mode, at sharp corners only jerk is (C3, see [`continuity_orders`]). The bound is on the
//! control polygon, so each problem has a smallest feasible delta. That delta grows with the turn
//! angle and the leg length, and it depends on the ratios of the durations (not on their overall
//! scale, since J is homogeneous). Measured with `Exact` on three equal legs with C4 at every joint,
//! heuristic (trapezoidal) times and equal deltas, it was 0.08 / 0.17 / 0.32 m for turns of 15 / 45 /
//! 90 degrees with 20 m legs, and 0.02 / 0.04 / 0.08 m with 5 m legs; dropping snap continuity at
//! sharp corners is what makes narrower tubes feasible there. The descended times optimise the UQP,
//! not the corridor, and can make it harder. Below the smallest feasible delta the QP is infeasible,
//! and the result is [`TrajError::CorridorInfeasible`], never a panic.

#![allow(clippy::needless_range_loop)] // index-heavy assembly reads best with indices

use super::basis::basis;
use super::bernstein::{binom, power_to_bernstein};
use super::minsnap::{self, unit_coeffs};
use super::poly::{Coeffs, DEGREE, NCOEF, Segment, Trajectory};
use super::{Boundary, Corridor, CorridorMode, SolveReport, Solver, TrajError, TrajPlan};
use crate::math::Vec3;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT,
    SecondOrderConeT, SolverStatus, SupportedConeT, ZeroConeT,
};

/// Largest measured constraint residual (metres, or the derivative's unit) at which an
/// "almost solved" QP result is still returned as a plan.
pub const ALMOST_SOLVED_MAX_RESIDUAL: f64 = 1e-5;
/// Largest relative continuity jump (orders 0..3, see `Trajectory::continuity_jump`) of any answer.
pub const MAX_RELATIVE_JUMP: f64 = 1e-4;

/// The flight volume as the exact corridor bounds it: an axis-aligned box and the margin kept from
/// its faces (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct VolumeBound {
    pub min: Vec3,
    pub max: Vec3,
    /// Distance kept from each face where the leg's endpoints allow it, metres.
    pub margin_m: f64,
}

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

/// Inner control points per axis and segment.
const NI: usize = NCOEF - 2;

/// Index of the variable for inner control point m (1..=6) of segment i, axis a.
#[inline]
pub(super) fn var(i: usize, a: usize, m: usize) -> usize {
    (i * 3 + a) * NI + (m - 1)
}

/// Rows of a sparse system under construction (triplets + right-hand side).
#[derive(Default)]
struct Rows {
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
}

impl Rows {
    /// Adds the row sum_m coef[m] x_{seg,axis,m} (+ other parts) = / <= rhs. Terms on the fixed
    /// control points (m = 0 is 0, m = 7 is `last`) move to the right-hand side.
    fn push_ctrl(
        &mut self,
        row: usize,
        seg: usize,
        axis: usize,
        coef: &[f64; NCOEF],
        last: f64,
    ) -> f64 {
        for m in 1..=NI {
            if coef[m] != 0.0 {
                self.i.push(row);
                self.j.push(var(seg, axis, m));
                self.v.push(coef[m]);
            }
        }
        // Contribution of the fixed last point, to subtract from the right-hand side.
        coef[DEGREE] * last
    }

    fn next_row(&self) -> usize {
        self.b.len()
    }

    /// Adds the terms of a row over the control points 0 and 7 of `seg` that are free joints
    /// (`jv`, see [`joint_vars`]); the fixed ones are in [`Rows::push_ctrl`]'s right-hand side.
    fn push_joints(
        &mut self,
        row: usize,
        seg: usize,
        axis: usize,
        coef: &[f64; NCOEF],
        jv: &[Option<usize>],
    ) {
        for (mm, j) in [(0, seg), (DEGREE, seg + 1)] {
            if let Some(base) = jv[j]
                && coef[mm] != 0.0
            {
                self.i.push(row);
                self.j.push(base + axis);
                self.v.push(coef[mm]);
            }
        }
    }

    /// The exact tube's rows for one control point P = `offset` + x, x its 3 variables (`cols`, x y
    /// z), relative to the leg's start: each world component of P's perpendicular offset within
    /// +-delta, and its along-track coordinate in [-delta, len + delta]. On a leg along a world axis
    /// the perpendicular offset has no component on that axis: its rows would be the empty
    /// 0 <= delta, which only enlarge the KKT system (360 of 4,941 rows on the default crane), so
    /// they are left out.
    #[allow(clippy::too_many_arguments)]
    fn push_tube_point(
        &mut self,
        cols: [usize; 3],
        perp: &nalgebra::Matrix3<f64>,
        t: &Vec3,
        delta: f64,
        len: f64,
        offset: &Vec3,
    ) {
        for a in 0..3 {
            if (0..3).all(|bax| perp[(a, bax)] == 0.0) {
                continue;
            }
            let fixed: f64 = (0..3).map(|bax| perp[(a, bax)] * offset[bax]).sum();
            for sign in [1.0, -1.0] {
                let row = self.next_row();
                for bax in 0..3 {
                    if perp[(a, bax)] != 0.0 {
                        self.i.push(row);
                        self.j.push(cols[bax]);
                        self.v.push(sign * perp[(a, bax)]);
                    }
                }
                self.b.push(delta - sign * fixed);
            }
        }
        let fixed = t.dot(offset);
        for (sign, bound) in [(1.0, len + delta), (-1.0, delta)] {
            let row = self.next_row();
            for bax in 0..3 {
                if t[bax] != 0.0 {
                    self.i.push(row);
                    self.j.push(cols[bax]);
                    self.v.push(sign * t[bax]);
                }
            }
            self.b.push(bound - sign * fixed);
        }
    }

    /// Sums repeated (row, column) entries (a free joint is the last control point of one piece and
    /// the first of the next, so a continuity row names it twice) and leaves the triplets in
    /// ascending (row, column) order.
    fn merge_duplicates(&mut self) {
        let mut idx: Vec<usize> = (0..self.i.len()).collect();
        idx.sort_by_key(|&k| (self.i[k], self.j[k]));
        let (mut i, mut j, mut v) = (Vec::new(), Vec::new(), Vec::<f64>::new());
        for k in idx {
            if i.last() == Some(&self.i[k]) && j.last() == Some(&self.j[k]) {
                *v.last_mut().expect("pushed") += self.v[k];
            } else {
                i.push(self.i[k]);
                j.push(self.j[k]);
                v.push(self.v[k]);
            }
        }
        (self.i, self.j, self.v) = (i, j, v);
    }
}

/// The first QP variable of each waypoint's joint offset (3 variables, x y z, after every piece's
/// inner control points), or `None` where the joint is fixed to its waypoint: the ends, dwell
/// points, joints without freedom, every joint outside `Exact` mode and every joint of a QP with
/// kinematic cones (whose rows assume fixed ends).
fn joint_vars(c: &Corridor, m: usize, dwell: &[usize], limited: bool) -> Vec<Option<usize>> {
    let mut next = 3 * NI * m;
    (0..=m)
        .map(|j| {
            let free = !limited
                && c.mode == CorridorMode::Exact
                && j > 0
                && j < m
                && dwell.binary_search(&j).is_err()
                && c.joint_box_m.get(j).is_some_and(|&f| f > 0.0);
            free.then(|| {
                next += 3;
                next - 3
            })
        })
        .collect()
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

/// Bernstein basis values at tau.
fn bernstein_at(tau: f64) -> [f64; NCOEF] {
    let n = DEGREE;
    let mut r = [0.0; NCOEF];
    for (m, v) in r.iter_mut().enumerate() {
        *v = binom(n, m) * tau.powi(m as i32) * (1.0 - tau).powi((n - m) as i32);
    }
    r
}

fn check_corridor(c: &Corridor, legs: usize) -> Result<(), TrajError> {
    if c.deltas_m.len() != legs {
        return Err(TrajError::LengthMismatch {
            what: "corridor deltas",
            expected: legs,
            got: c.deltas_m.len(),
        });
    }
    for (i, &d) in c.deltas_m.iter().enumerate() {
        if !d.is_finite() {
            return Err(TrajError::BadParameter {
                name: "corridor.deltas_m",
                detail: format!("delta {i} is {d}"),
            });
        }
        if d <= 0.0 {
            return Err(TrajError::CorridorInfeasible {
                detail: format!("delta {i} is {d} m; a corridor needs a positive width"),
            });
        }
    }
    if let Some(v) = &c.volume {
        let finite = v.min.iter().chain(v.max.iter()).all(|x| x.is_finite());
        if !finite || !v.margin_m.is_finite() || (0..3).any(|a| v.min[a] > v.max[a]) {
            return Err(TrajError::BadParameter {
                name: "corridor.volume",
                detail: format!(
                    "the volume {:?} .. {:?} (margin {}) is not a box",
                    v.min, v.max, v.margin_m
                ),
            });
        }
    }
    if c.mode == CorridorMode::Sampled && c.samples_per_segment == 0 {
        return Err(TrajError::BadParameter {
            name: "corridor.samples_per_segment",
            detail: "sampled mode needs at least one sample per segment".into(),
        });
    }
    Ok(())
}

/// Weights w_r of the QP objective sum_i sum_r w_r integral |p_i^(r)|^2 dt over the derivative
/// orders r = 0..4 (a segment's term is w_r T_i^(1 - 2r) b^T Q_r b in its control values b).
pub type CostWeights = [f64; 5];
/// Minimum snap: the paper's objective (and `balanced`'s).
pub const SNAP: CostWeights = [0.0, 0.0, 0.0, 0.0, 1.0];

/// Solves the minimum-snap corridor QP at given durations.
pub fn solve(
    waypoints: &[Vec3],
    durations: &[f64],
    boundary: &Boundary,
    dwell: &[usize],
    corridor: &Corridor,
) -> Result<TrajPlan, TrajError> {
    solve_weighted(waypoints, durations, boundary, dwell, corridor, &SNAP)
}

/// Solves the corridor QP at given durations with the objective `weights` (same constraints as
/// [`solve`]; the report's `cost` is still the snap cost).
pub fn solve_weighted(
    waypoints: &[Vec3],
    durations: &[f64],
    boundary: &Boundary,
    dwell: &[usize],
    corridor: &Corridor,
    weights: &CostWeights,
) -> Result<TrajPlan, TrajError> {
    solve_limited(
        waypoints, durations, boundary, dwell, corridor, weights, None,
    )
}

/// How closely the solver closes the duality gap of a corridor QP (relative and absolute, on the
/// objective divided by the reference cost, so of order 1). Feasibility keeps clarabel's 1e-8
/// either way, and every answer passes the same accuracy checks (residual, continuity jump), so a
/// coarse answer is as feasible as a fine one and differs only in how close to the optimum its
/// cost is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Gap {
    /// 1e-7: `balanced`, the paper's methods and every call that does not ask for less.
    #[default]
    Fine,
    /// 1e-3: `fastest` (issue 16). Its re-timing rounds only read each piece's limit ratios, and
    /// its flight is proven from the answer it gets, not from the optimum's cost. On the default
    /// crane the three QPs take 11 / 11 / 12 interior-point iterations instead of 13 / 13 / 14,
    /// and the flight changes from 195.9489 to 195.9517 s (1e-4: 12 each; 1e-2: as 1e-3).
    Coarse,
}

impl Gap {
    fn tol(self) -> f64 {
        match self {
            Gap::Fine => 1e-7,
            Gap::Coarse => 1e-3,
        }
    }
}

/// Inequality rows a screened solve keeps: those whose slack in the previous answer was below
/// this share of the widest corridor half-width (every row is metres with entries of at most 1:
/// tube, along-track, joint box and volume rows). On the default crane (half-width 0.4 m, so
/// 0.2 m) 190 of the 4,610 rows are active at the optimum, 638 and 659 are kept in the two
/// re-timing rounds, and a screened round solves in 8 iterations and half the time of a whole
/// one. Over the 12 scenes of `tests/fastest.rs` 2 of 50 screened solves found a left-out row
/// broken (a free joint that moved 0.3 m) and solved the whole QP; 0.75 did no better.
pub const SCREEN_SHARE: f64 = 0.5;

/// Every inequality row's slack b - A x at a corridor QP's answer, in the order the QP builds
/// them: what [`solve_screened`] needs from the previous solve of the same problem.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Slack(pub Vec<f64>);

/// [`solve_weighted`] with the duality gap `gap`, and the answer's [`Slack`]. Without a
/// `previous` slack this is the whole QP. Given the slack of a previous answer to the same
/// problem at other durations (the re-timing rounds of `fastest`), it first solves with only
/// the inequality rows whose slack was below [`SCREEN_SHARE`] of the widest corridor half-width.
/// If that answer satisfies every row left out (checked on the full matrix; then no left-out
/// row is active, the answer is a KKT point of the whole QP, and being convex, its optimum), it
/// is the answer. Otherwise, or if it does not solve cleanly, the whole QP is solved as without
/// a screen. Infeasible with fewer rows means infeasible with all of them. A QP with kinematic
/// cones is never screened.
#[allow(clippy::too_many_arguments)]
pub fn solve_screened(
    waypoints: &[Vec3],
    durations: &[f64],
    boundary: &Boundary,
    dwell: &[usize],
    corridor: &Corridor,
    weights: &CostWeights,
    gap: Gap,
    previous: Option<&Slack>,
) -> Result<(TrajPlan, Slack), TrajError> {
    solve_inner(
        waypoints, durations, boundary, dwell, corridor, weights, None, gap, previous,
    )
}

/// [`solve_weighted`] with, when `limits` is given, the kinematic limits as exact convex
/// constraints: second-order cones on the Bernstein control points of every piece's velocity and
/// acceleration ([`super::kinematic`]), so that |v(t)| <= vmax and |a(t)| <= amax hold for every t
/// by the convex hull property. `None` is [`solve_weighted`] exactly.
pub fn solve_limited(
    waypoints: &[Vec3],
    durations: &[f64],
    boundary: &Boundary,
    dwell: &[usize],
    corridor: &Corridor,
    weights: &CostWeights,
    limits: Option<&super::kinematic::Limits>,
) -> Result<TrajPlan, TrajError> {
    solve_inner(
        waypoints,
        durations,
        boundary,
        dwell,
        corridor,
        weights,
        limits,
        Gap::Fine,
        None,
    )
    .map(|(plan, _)| plan)
}

/// The corridor QP, screened by `previous` (see [`solve_screened`]), and the answer's slack.
#[allow(clippy::too_many_arguments)]
fn solve_inner(
    waypoints: &[Vec3],
    durations: &[f64],
    boundary: &Boundary,
    dwell: &[usize],
    corridor: &Corridor,
    weights: &CostWeights,
    limits: Option<&super::kinematic::Limits>,
    gap: Gap,
    previous: Option<&Slack>,
) -> Result<(TrajPlan, Slack), TrajError> {
    if weights.iter().any(|w| !w.is_finite() || *w < 0.0) || weights.iter().all(|w| *w == 0.0) {
        return Err(TrajError::BadParameter {
            name: "cost weights",
            detail: format!("{weights:?}: finite, non-negative and not all zero"),
        });
    }
    let dwell = minsnap::check_problem(waypoints, durations, dwell)?;
    let m = durations.len();
    check_corridor(corridor, m)?;
    let lens: Vec<f64> = waypoints.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
    if let Some((index, &length_m)) = lens.iter().enumerate().find(|(_, l)| **l < 1e-3) {
        return Err(TrajError::ShortLeg { index, length_m });
    }
    // Reference cost for the objective scale: the UQP optimum at the same durations.
    // The UQP optimum at the same durations: its cost scales the objective, and the variables are
    // offsets from its control points (it satisfies every equality, so the QP starts near feasible and
    // its objective is O(1) instead of a large cancellation).
    let uqp = minsnap::solve(waypoints, durations, boundary, &dwell, Solver::Banded)?;
    let jref = uqp.cost.max(1e-12);
    let (start, end) = minsnap::boundary_ends(boundary);
    let rel: Vec<Vec3> = waypoints.windows(2).map(|w| w[1] - w[0]).collect();
    let dirs: Vec<Vec3> = rel.iter().zip(&lens).map(|(d, l)| d / *l).collect();
    let jv = joint_vars(corridor, m, &dwell, limits.is_some());
    let n_joint_vars = 3 * jv.iter().flatten().count();
    let nvar = 3 * NI * m + n_joint_vars;
    let bs = basis();
    let mut xref = vec![0.0; nvar];
    for (i, seg) in uqp.trajectory.segments.iter().enumerate() {
        for (a, c) in [&seg.coeffs.x, &seg.coeffs.y, &seg.coeffs.z]
            .into_iter()
            .enumerate()
        {
            let mut u = unit_coeffs(c, seg.duration_s);
            u[0] -= waypoints[i][a];
            let ctrl = power_to_bernstein(&u);
            for mm in 1..=NI {
                xref[var(i, a, mm)] = ctrl[mm];
            }
        }
    }

    // Per segment, the cost matrix over its control values, sum_r w_r T^(1 - 2r) Q_r, divided by the
    // reference cost so that the solver's tolerances are relative: for minimum snap the UQP optimum's
    // cost, otherwise the weighted cost of that same UQP optimum.
    let seg_q: Vec<[[f64; NCOEF]; NCOEF]> = if *weights == SNAP {
        Vec::new()
    } else {
        durations
            .iter()
            .map(|&t| {
                let mut mq = [[0.0; NCOEF]; NCOEF];
                for (r, &w) in weights.iter().enumerate() {
                    if w == 0.0 {
                        continue;
                    }
                    let f = w * t.powi(1 - 2 * r as i32);
                    for (row, qrow) in mq.iter_mut().zip(&bs.qb_order[r]) {
                        for (v, qv) in row.iter_mut().zip(qrow) {
                            *v += f * qv;
                        }
                    }
                }
                mq
            })
            .collect()
    };
    let jref = if *weights == SNAP {
        jref
    } else {
        let mut j = 0.0;
        for i in 0..m {
            for a in 0..3 {
                let mut b = [0.0; NCOEF];
                for mm in 1..=NI {
                    b[mm] = xref[var(i, a, mm)];
                }
                b[DEGREE] = rel[i][a];
                for r in 0..NCOEF {
                    for c in 0..NCOEF {
                        j += b[r] * seg_q[i][r][c] * b[c];
                    }
                }
            }
        }
        if j.is_finite() && j > 1e-12 { j } else { 1.0 }
    };

    // Objective: 1/2 y^T P y + q^T y, upper triangle of P.
    let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    let mut q = vec![0.0; nvar];
    for i in 0..m {
        // Minimum snap keeps its original arithmetic (bit for bit); other weights their sum.
        let (w, qs) = if *weights == SNAP {
            (durations[i].powi(-7) / jref, &bs.qb)
        } else {
            (1.0 / jref, &seg_q[i])
        };
        for a in 0..3 {
            for r in 1..=NI {
                for c in r..=NI {
                    pi.push(var(i, a, r));
                    pj.push(var(i, a, c));
                    pv.push(2.0 * w * qs[r][c]);
                }
                q[var(i, a, r)] += 2.0 * w * qs[r][DEGREE] * rel[i][a];
            }
        }
    }
    // Free joints: a joint is control point 7 of one piece and 0 of the next. Their cost terms
    // (upper triangle: a joint's variables come after every inner one), summed per entry.
    if n_joint_vars > 0 {
        let mut extra: std::collections::BTreeMap<(usize, usize), f64> = Default::default();
        for i in 0..m {
            let (w, qs) = if *weights == SNAP {
                (durations[i].powi(-7) / jref, &bs.qb)
            } else {
                (1.0 / jref, &seg_q[i])
            };
            for a in 0..3 {
                let ends: Vec<(usize, usize)> = [(0, jv[i]), (DEGREE, jv[i + 1])]
                    .into_iter()
                    .filter_map(|(mm, b)| b.map(|b| (mm, b + a)))
                    .collect();
                for &(e, u) in &ends {
                    for r in 1..=NI {
                        *extra.entry((var(i, a, r), u)).or_default() += 2.0 * w * qs[r][e];
                    }
                    *extra.entry((u, u)).or_default() += 2.0 * w * qs[e][e];
                    // The fixed part of control point 7 (the leg) couples linearly.
                    q[u] += 2.0 * w * qs[e][DEGREE] * rel[i][a];
                }
                if let [(e0, u0), (e1, u1)] = ends[..] {
                    *extra.entry((u0.min(u1), u0.max(u1))).or_default() += 2.0 * w * qs[e0][e1];
                }
            }
        }
        for ((r, c), v) in extra {
            pi.push(r);
            pj.push(c);
            pv.push(v);
        }
    }
    // Shift to y = x - xref: q <- q + P xref (P symmetric; the triplets hold its upper triangle).
    for ((&r, &c), &v) in pi.iter().zip(&pj).zip(&pv) {
        q[r] += v * xref[c];
        if r != c {
            q[c] += v * xref[r];
        }
    }
    let p = csc_from_row_ordered(nvar, nvar, pi, pj, pv);

    // Equalities.
    let mut eq = Rows::default();
    let drow: Vec<([f64; NCOEF], [f64; NCOEF])> = (0..=4)
        .map(|k| (deriv_row(k, false), deriv_row(k, true)))
        .collect();
    let is_dwell = |j: usize| dwell.binary_search(&j).is_ok();
    let orders = continuity_orders(waypoints, &dwell, Some(corridor));
    for j in 1..m {
        // Joint j between segment j - 1 (end) and j (start).
        let (ta, tb) = (durations[j - 1], durations[j]);
        let kmax = orders[j];
        for k in 1..=kmax {
            // (T_a / T_b)^k, with the row divided by max(1, ratio) so its entries stay O(1).
            let ratio = (ta / tb).powi(k as i32);
            let norm = 1.0 / ratio.max(1.0);
            for a in 0..3 {
                let row = eq.next_row();
                let mut c0 = drow[k].1;
                c0.iter_mut().for_each(|v| *v *= norm);
                let fixed = eq.push_ctrl(row, j - 1, a, &c0, rel[j - 1][a]);
                eq.push_joints(row, j - 1, a, &c0, &jv);
                let mut c = drow[k].0;
                c.iter_mut().for_each(|v| *v *= -ratio * norm);
                let fixed2 = eq.push_ctrl(row, j, a, &c, rel[j][a]);
                eq.push_joints(row, j, a, &c, &jv);
                eq.b.push(-fixed - fixed2);
            }
        }
        if is_dwell(j) {
            for k in 1..=3 {
                for a in 0..3 {
                    let row = eq.next_row();
                    let fixed = eq.push_ctrl(row, j - 1, a, &drow[k].1, rel[j - 1][a]);
                    eq.push_joints(row, j - 1, a, &drow[k].1, &jv);
                    eq.b.push(-fixed);
                }
            }
        }
    }
    for k in 1..=3 {
        for a in 0..3 {
            let row = eq.next_row();
            let fixed = eq.push_ctrl(row, 0, a, &drow[k].0, rel[0][a]);
            eq.push_joints(row, 0, a, &drow[k].0, &jv);
            eq.b.push(start[k - 1][a] * durations[0].powi(k as i32) / dfac(k) - fixed);
            let row = eq.next_row();
            let fixed = eq.push_ctrl(row, m - 1, a, &drow[k].1, rel[m - 1][a]);
            eq.push_joints(row, m - 1, a, &drow[k].1, &jv);
            eq.b.push(end[k - 1][a] * durations[m - 1].powi(k as i32) / dfac(k) - fixed);
        }
    }
    let n_eq = eq.b.len();

    // Inequalities, appended after the equalities (A x + s = b, s >= 0 means A x <= b).
    let mut all = eq;
    let vol_bounds = match (&corridor.volume, corridor.mode) {
        (Some(v), CorridorMode::Exact) => Some(leg_bounds(waypoints, v)),
        _ => None,
    };
    let rest_start = minsnap::boundary_at_rest(&Boundary {
        end_vel: Vec3::zeros(),
        end_acc: Vec3::zeros(),
        ..boundary.clone()
    });
    let rest_end = minsnap::boundary_at_rest(&Boundary {
        start_vel: Vec3::zeros(),
        start_acc: Vec3::zeros(),
        ..boundary.clone()
    });
    let pinned = |i: usize, mm: usize| {
        let at_start = mm <= 3 && ((i == 0 && rest_start) || is_dwell(i));
        let at_end = mm >= DEGREE - 3 && ((i + 1 == m && rest_end) || is_dwell(i + 1));
        at_start || at_end
    };
    for i in 0..m {
        let t = dirs[i];
        let perp = nalgebra::Matrix3::identity() - t * t.transpose();
        let delta = corridor.deltas_m[i];
        match corridor.mode {
            CorridorMode::Exact => {
                // Inner control points are offsets from the leg's start already (offset 0: the
                // right-hand sides are delta and len + delta exactly, as before).
                for mm in 1..=NI {
                    let cols = [var(i, 0, mm), var(i, 1, mm), var(i, 2, mm)];
                    all.push_tube_point(cols, &perp, &t, delta, lens[i], &Vec3::zeros());
                }
                // The volume, on the axes where the tube does not already keep the segment inside
                // (its control points lie within delta (1 + |t_a|) of the leg's range on axis a).
                if let Some(bounds) = &vol_bounds {
                    for a in 0..3 {
                        let (lo, hi) = bounds[i][a];
                        let reach = delta * (1.0 + t[a].abs());
                        let (w0, w1) = (waypoints[i][a], waypoints[i + 1][a]);
                        let need_lo = w0.min(w1) - reach < lo + VOLUME_SLACK_M;
                        let need_hi = w0.max(w1) + reach > hi - VOLUME_SLACK_M;
                        for mm in 1..=NI {
                            // A control point pinned to the waypoint by rest (v = a = j = 0 at the
                            // start, the end or a dwell) is the waypoint, inside its own bounds: a
                            // row there would only be a degenerate active constraint.
                            if pinned(i, mm) {
                                continue;
                            }
                            if need_hi {
                                let row = all.next_row();
                                all.i.push(row);
                                all.j.push(var(i, a, mm));
                                all.v.push(1.0);
                                all.b.push(hi - w0);
                            }
                            if need_lo {
                                let row = all.next_row();
                                all.i.push(row);
                                all.j.push(var(i, a, mm));
                                all.v.push(-1.0);
                                all.b.push(w0 - lo);
                            }
                        }
                    }
                }
            }
            CorridorMode::Sampled => {
                let nc = corridor.samples_per_segment;
                for s in 1..=nc {
                    let bern = bernstein_at(s as f64 / (nc + 1) as f64);
                    for a in 0..3 {
                        // As in `Exact`: no row for the axis a leg runs along (it would be empty).
                        if (0..3).all(|bax| perp[(a, bax)] == 0.0) {
                            continue;
                        }
                        // d_a = sum_b perp[a][b] sum_m B_m x_{m,b}; the m = 7 term is fixed.
                        let fixed: f64 = (0..3)
                            .map(|bax| perp[(a, bax)] * bern[DEGREE] * rel[i][bax])
                            .sum();
                        for sign in [1.0, -1.0] {
                            let row = all.next_row();
                            for bax in 0..3 {
                                if perp[(a, bax)] == 0.0 {
                                    continue;
                                }
                                for mm in 1..=NI {
                                    all.i.push(row);
                                    all.j.push(var(i, bax, mm));
                                    all.v.push(sign * perp[(a, bax)] * bern[mm]);
                                }
                            }
                            all.b.push(delta - sign * fixed);
                        }
                    }
                }
            }
        }
    }
    // Free joints: inside the box around the waypoint (cut to both legs' volume bounds), and, as
    // the last control point of leg j - 1 and the first of leg j, inside both tubes.
    for j in 1..m {
        let Some(base) = jv[j] else { continue };
        let f = corridor.joint_box_m[j];
        for a in 0..3 {
            let (mut lo, mut hi) = (-f, f);
            if let Some(bounds) = &vol_bounds {
                for leg in [j - 1, j] {
                    lo = lo.max(bounds[leg][a].0 - waypoints[j][a]);
                    hi = hi.min(bounds[leg][a].1 - waypoints[j][a]);
                }
            }
            // The waypoint itself is inside its legs' bounds, so 0 stays feasible.
            for (sign, bound) in [(1.0, hi.max(0.0)), (-1.0, (-lo).max(0.0))] {
                let row = all.next_row();
                all.i.push(row);
                all.j.push(base + a);
                all.v.push(sign);
                all.b.push(bound);
            }
        }
        // Leg j - 1 sees the joint at rel[j - 1] + o, leg j at o.
        for (leg, offset) in [(j - 1, rel[j - 1]), (j, Vec3::zeros())] {
            let t = dirs[leg];
            let perp = nalgebra::Matrix3::identity() - t * t.transpose();
            let cols = [base, base + 1, base + 2];
            all.push_tube_point(cols, &perp, &t, corridor.deltas_m[leg], lens[leg], &offset);
        }
    }
    let n_ineq = all.b.len() - n_eq;
    // The kinematic cones, after every other row (4 rows each).
    let n_soc = match limits {
        Some(l) => {
            let at_rest = super::kinematic::at_rest_pieces(m, boundary, &dwell);
            let mut rows = super::kinematic::cone_rows(durations, &rel, l, &at_rest);
            let base = all.next_row();
            all.i.extend(rows.i.iter().map(|r| r + base));
            all.j.append(&mut rows.j);
            all.v.append(&mut rows.v);
            all.b.append(&mut rows.b);
            rows.cones
        }
        None => 0,
    };
    // Shift to y = x - xref: b <- b - A xref.
    for ((&r, &c), &v) in all.i.iter().zip(&all.j).zip(&all.v) {
        all.b[r] -= v * xref[c];
    }
    if n_joint_vars > 0 {
        all.merge_duplicates();
    }
    let a_mat = csc_from_row_ordered(all.b.len(), nvar, all.i, all.j, all.v);
    let b = all.b;
    let mut cones = vec![ZeroConeT(n_eq), NonnegativeConeT(n_ineq)];
    cones.extend((0..n_soc).map(|_| SecondOrderConeT(4)));
    // First the fast settings on the thread's cached solver (see `solve_qp`); if that does not end
    // cleanly, or its answer fails the accuracy checks below, once more from scratch with
    // clarabel's defaults (equilibration and iterative refinement on).
    let run = |a: &CscMatrix<f64>, b: &[f64], cones: &[SupportedConeT<f64>]| {
        let mut answer = solve_qp(&p, &q, a, b, cones, Some(gap))?;
        if !matches!(
            answer.status,
            SolverStatus::Solved | SolverStatus::PrimalInfeasible
        ) {
            answer = solve_qp(&p, &q, a, b, cones, None)?;
        }
        let mut finished = finish_plan(
            &answer, &xref, &rel, &jv, waypoints, durations, boundary, &dwell, corridor, m,
        );
        if answer.fast
            && finished
                .as_ref()
                .is_err_and(|e| matches!(e, TrajError::Solver { .. }))
        {
            answer = solve_qp(&p, &q, a, b, cones, None)?;
            finished = finish_plan(
                &answer, &xref, &rel, &jv, waypoints, durations, boundary, &dwell, corridor, m,
            );
        }
        Ok::<_, TrajError>((answer.x, finished))
    };
    let ineq_slack = |y: &[f64]| Slack(row_slack(&a_mat, &b, y)[n_eq..n_eq + n_ineq].to_vec());
    if let Some(previous) = previous
        && n_soc == 0
        && previous.0.len() == n_ineq
    {
        let widest = corridor.deltas_m.iter().cloned().fold(0.0, f64::max);
        let thr = SCREEN_SHARE * widest;
        let keep: Vec<bool> = (0..b.len())
            .map(|r| r < n_eq || previous.0[r - n_eq] < thr)
            .collect();
        let kept = keep.iter().filter(|k| **k).count() - n_eq;
        let (a_kept, b_kept) = select_rows(&a_mat, &b, &keep);
        let (y, finished) = run(&a_kept, &b_kept, &[ZeroConeT(n_eq), NonnegativeConeT(kept)])?;
        match finished {
            Ok(mut plan) => {
                plan.report.qp_rows = n_ineq;
                plan.report.qp_rows_screened_out = n_ineq - kept;
                let slack = ineq_slack(&y);
                let left_out_hold = slack
                    .0
                    .iter()
                    .zip(&keep[n_eq..])
                    .all(|(s, k)| *k || *s >= 0.0);
                if left_out_hold {
                    return Ok((plan, slack));
                }
            }
            Err(e @ TrajError::CorridorInfeasible { .. }) => return Err(e),
            Err(_) => {}
        }
    }
    let (y, finished) = run(&a_mat, &b, &cones)?;
    let mut plan = finished?;
    plan.report.qp_rows = n_ineq;
    Ok((plan, ineq_slack(&y)))
}

/// b - A y.
fn row_slack(a: &CscMatrix<f64>, b: &[f64], y: &[f64]) -> Vec<f64> {
    let mut s = b.to_vec();
    for (c, &yc) in y.iter().enumerate().take(a.n) {
        for k in a.colptr[c]..a.colptr[c + 1] {
            s[a.rowval[k]] -= a.nzval[k] * yc;
        }
    }
    s
}

/// The rows of A (and b) where `keep` is true, in their order.
fn select_rows(a: &CscMatrix<f64>, b: &[f64], keep: &[bool]) -> (CscMatrix<f64>, Vec<f64>) {
    let mut index = vec![usize::MAX; a.m];
    let mut rows = 0;
    for (r, k) in keep.iter().enumerate() {
        if *k {
            index[r] = rows;
            rows += 1;
        }
    }
    let mut colptr = Vec::with_capacity(a.n + 1);
    colptr.push(0);
    let (mut rowval, mut nzval) = (Vec::new(), Vec::new());
    for c in 0..a.n {
        for k in a.colptr[c]..a.colptr[c + 1] {
            let r = a.rowval[k];
            if keep[r] {
                rowval.push(index[r]);
                nzval.push(a.nzval[k]);
            }
        }
        colptr.push(rowval.len());
    }
    let b_kept = b
        .iter()
        .zip(keep)
        .filter(|(_, k)| **k)
        .map(|(v, _)| *v)
        .collect();
    (CscMatrix::new(rows, a.n, colptr, rowval, nzval), b_kept)
}

/// The CSC matrix of triplets pushed in ascending row order with no repeated (row, column), as the
/// assembly pushes them: a counting sort by column keeps each column's rows ascending, so the result
/// is the matrix `CscMatrix::new_from_triplets` builds, in O(nnz) instead of a comparison sort of
/// all the triplets (3 % of a whole plan). Triplets out of that order fall back to
/// `new_from_triplets`.
fn csc_from_row_ordered(
    m: usize,
    n: usize,
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
) -> CscMatrix<f64> {
    let mut last_row = vec![usize::MAX; n];
    let mut ordered = i.windows(2).all(|w| w[0] <= w[1]);
    let mut colptr = vec![0usize; n + 1];
    if ordered {
        for (&r, &c) in i.iter().zip(&j) {
            if c >= n || r >= m || last_row[c] == r {
                ordered = false;
                break;
            }
            last_row[c] = r;
            colptr[c + 1] += 1;
        }
    }
    if !ordered {
        return CscMatrix::new_from_triplets(m, n, i, j, v);
    }
    for c in 0..n {
        colptr[c + 1] += colptr[c];
    }
    let mut next = colptr.clone();
    let mut rowval = vec![0usize; v.len()];
    let mut nzval = vec![0.0; v.len()];
    for ((&r, &c), &x) in i.iter().zip(&j).zip(&v) {
        rowval[next[c]] = r;
        nzval[next[c]] = x;
        next[c] += 1;
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// What one clarabel run returned.
struct QpAnswer {
    status: SolverStatus,
    x: Vec<f64>,
    iterations: u32,
    /// Solved with the fast settings (so a failed accuracy check may retry with the defaults).
    fast: bool,
}

/// The fast settings: no equilibration, no presolve, no iterative refinement, and a relative and
/// absolute duality gap of `gap` (1e-7 for [`Gap::Fine`]) instead of 1e-8.
///
/// Why each is safe here. The problem is scaled by construction (variables are metres of offset
/// from the UQP optimum, the objective is divided by the UQP cost, every constraint row has entries
/// of at most 1 in magnitude), so equilibration only moved the iterates; on the default crane the
/// four `fastest` QPs took 14/14/14/13 iterations with it and 13/14/13/13 without. Presolve only
/// removes rows with infinite bounds, and there are none. The gap tolerance is on an objective of
/// order 1, where 1e-7 changes the optimum's cost by about 1e-8 relative (measured 3e-9 to 6e-9) and
/// saves about one iteration in 13; feasibility (`tol_feas`, the corridor and continuity rows) keeps
/// clarabel's 1e-8, and the result is still checked below (residual, continuity jump).
///
/// Without equilibration and presolve clarabel accepts new data for the same sparsity pattern, and
/// a solve after `update_data` is then bit for bit the solve of a fresh solver (the scaling is the
/// identity, and every iterate starts from the data; checked by a test): the AMD ordering, the
/// symbolic factorisation and the KKT assembly (about 15 % of a solve) are done once per pattern.
fn fast_settings(gap: Gap) -> Result<DefaultSettings<f64>, TrajError> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .equilibrate_enable(false)
        .presolve_enable(false)
        .iterative_refinement_enable(false)
        .tol_gap_abs(gap.tol())
        .tol_gap_rel(gap.tol())
        .build()
        .map_err(|e| TrajError::Solver {
            detail: format!("settings: {e}"),
        })
}

/// A solver kept for the next QP of the same sparsity pattern and cones on this thread (the
/// re-timing rounds solve the same pattern with new durations).
struct CachedSolver {
    p_colptr: Vec<usize>,
    p_rowval: Vec<usize>,
    a_colptr: Vec<usize>,
    a_rowval: Vec<usize>,
    cones: Vec<SupportedConeT<f64>>,
    solver: DefaultSolver<f64>,
}

impl CachedSolver {
    fn fits(&self, p: &CscMatrix<f64>, a: &CscMatrix<f64>, cones: &[SupportedConeT<f64>]) -> bool {
        self.p_colptr == p.colptr
            && self.p_rowval == p.rowval
            && self.a_colptr == a.colptr
            && self.a_rowval == a.rowval
            && self.cones == cones
    }
}

/// The largest QP (nonzeros of P and A together) whose solver a thread keeps for the next solve.
/// A kept solver outlives its job and is not counted in the service's memory budget, so only
/// problems of the size of a few cranes are kept (the default crane's 84 pieces give roughly
/// 30,000 nonzeros, counted from the rows, and a solver of a few MB); a client's larger scene gets
/// a fresh solver per solve, freed with it.
const CACHE_MAX_NNZ: usize = 200_000;

thread_local! {
    static CACHED: std::cell::RefCell<Option<CachedSolver>> = const { std::cell::RefCell::new(None) };
}

/// Runs clarabel on 1/2 y^T P y + q^T y subject to A y + s = b, s in `cones`: with the fast settings
/// and the duality gap `fast` on the thread's cached solver, or (`None`) on a fresh solver with
/// clarabel's defaults.
fn solve_qp(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    fast: Option<Gap>,
) -> Result<QpAnswer, TrajError> {
    let answer = |s: &DefaultSolver<f64>| QpAnswer {
        status: s.solution.status,
        x: s.solution.x.clone(),
        iterations: s.solution.iterations,
        fast: fast.is_some(),
    };
    let setup = |e: clarabel::solver::SolverError| TrajError::Solver {
        detail: format!("setup: {e:?}"),
    };
    let Some(gap) = fast else {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .build()
            .map_err(|e| TrajError::Solver {
                detail: format!("settings: {e}"),
            })?;
        let mut solver = DefaultSolver::new(p, q, a, b, cones, settings).map_err(setup)?;
        solver.solve();
        return Ok(answer(&solver));
    };
    if p.nnz() + a.nnz() > CACHE_MAX_NNZ {
        // Too big to keep past this solve (see `CACHE_MAX_NNZ`): a fresh solver with the same
        // settings, dropped at the end; the same bits as a cached one.
        let mut solver =
            DefaultSolver::new(p, q, a, b, cones, fast_settings(gap)?).map_err(setup)?;
        solver.solve();
        return Ok(answer(&solver));
    }
    CACHED.with(|cell| {
        let mut slot = cell.borrow_mut();
        // Reuse the cached solver when the pattern matches and clarabel takes the new data.
        let reused = match slot.as_mut() {
            Some(c) if c.fits(p, a, cones) => {
                c.solver.update_data(p, &q.to_vec(), a, &b.to_vec()).is_ok()
            }
            _ => false,
        };
        if !reused {
            *slot = None;
            let solver =
                DefaultSolver::new(p, q, a, b, cones, fast_settings(gap)?).map_err(setup)?;
            *slot = Some(CachedSolver {
                p_colptr: p.colptr.clone(),
                p_rowval: p.rowval.clone(),
                a_colptr: a.colptr.clone(),
                a_rowval: a.rowval.clone(),
                cones: cones.to_vec(),
                solver,
            });
        }
        let c = slot.as_mut().expect("just filled");
        // The kept solver may come from a solve at the other gap.
        if c.solver.settings().tol_gap_rel != gap.tol() {
            c.solver
                .update_settings(fast_settings(gap)?)
                .map_err(|e| TrajError::Solver {
                    detail: format!("settings: {e:?}"),
                })?;
        }
        c.solver.solve();
        Ok(answer(&c.solver))
    })
}

/// Turns clarabel's answer (offsets from `xref`) into the plan, and judges its accuracy.
#[allow(clippy::too_many_arguments)]
fn finish_plan(
    sol: &QpAnswer,
    xref: &[f64],
    rel: &[Vec3],
    jv: &[Option<usize>],
    waypoints: &[Vec3],
    durations: &[f64],
    boundary: &Boundary,
    dwell: &[usize],
    corridor: &Corridor,
    m: usize,
) -> Result<TrajPlan, TrajError> {
    let bs = basis();
    let status = match sol.status {
        SolverStatus::Solved => "solved",
        SolverStatus::AlmostSolved => "almost_solved",
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            return Err(TrajError::CorridorInfeasible {
                detail: format!(
                    "the QP solver proved the {:?} corridor infeasible at these durations",
                    corridor.mode
                ),
            });
        }
        other => {
            return Err(TrajError::Solver {
                detail: format!("clarabel stopped with {other:?}"),
            });
        }
    };
    if sol.x.iter().any(|v| !v.is_finite()) {
        return Err(TrajError::Solver {
            detail: "non-finite solution".into(),
        });
    }
    // Back to physical-time power form.
    let mut segments = Vec::with_capacity(m);
    for i in 0..m {
        let t = durations[i];
        let mut polys = [[0.0; NCOEF]; 3];
        for a in 0..3 {
            let mut ctrl = [0.0; NCOEF];
            for mm in 1..=NI {
                ctrl[mm] = xref[var(i, a, mm)] + sol.x[var(i, a, mm)];
            }
            ctrl[DEGREE] = rel[i][a];
            if let Some(b) = jv[i] {
                ctrl[0] = sol.x[b + a];
            }
            if let Some(b) = jv[i + 1] {
                ctrl[DEGREE] += sol.x[b + a];
            }
            let mut c = [0.0; NCOEF];
            let mut s = 1.0;
            for k in 0..NCOEF {
                c[k] = (0..NCOEF).map(|mm| bs.b[k][mm] * ctrl[mm]).sum::<f64>() * s;
                s /= t;
            }
            c[0] += waypoints[i][a];
            polys[a] = c;
        }
        segments.push(Segment {
            duration_s: t,
            coeffs: Coeffs {
                x: polys[0],
                y: polys[1],
                z: polys[2],
                yaw: [0.0; NCOEF],
            },
        });
    }
    let trajectory = Trajectory { segments };
    let residual = residual(&trajectory, waypoints, boundary, dwell, Some(corridor));
    // An inaccurate solution is not a plan: clarabel's "almost solved" is accepted only when the
    // constraints measured on the result still hold to a tight tolerance.
    if status != "solved" && (residual.is_nan() || residual > ALMOST_SOLVED_MAX_RESIDUAL) {
        return Err(TrajError::Solver {
            detail: format!(
                "the corridor QP stopped {status} with constraint residual {residual:.3e} (limit {ALMOST_SOLVED_MAX_RESIDUAL:e})"
            ),
        });
    }
    // Even a "solved" interior-point answer can be inaccurate on a badly scaled problem (a 1 mm leg
    // in a 1 mm tube); judge the result itself: the joints must be continuous to a relative 1e-4.
    let jump = (0..=3)
        .map(|k| trajectory.continuity_jump(k))
        .fold(0.0, f64::max);
    if jump.is_nan() || jump > MAX_RELATIVE_JUMP {
        return Err(TrajError::Solver {
            detail: format!(
                "the corridor QP answer is inaccurate: a joint jumps by {jump:.3e} (relative; limit {MAX_RELATIVE_JUMP:e}); the corridor or the legs are too small for the solver's precision"
            ),
        });
    }
    let report = SolveReport {
        mode: match corridor.mode {
            CorridorMode::Exact => "exact",
            CorridorMode::Sampled => "sampled",
        }
        .into(),
        status: status.into(),
        iterations: sol.iterations,
        residual,
        cost: minsnap::snap_cost(&trajectory),
        time_scale: 1.0,
        ..Default::default()
    };
    Ok(TrajPlan { trajectory, report })
}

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

/// The largest constraint violation of a trajectory: waypoints, continuity of orders 0..4 (4 skipped
/// at dwell joints), boundary and dwell derivatives, and the corridor (on the Bernstein control points
/// in `Exact` mode, at the samples in `Sampled` mode; skipped for `None`), and in `Exact` mode the
/// volume bounds of [`leg_bounds`] on the control points. In metres or the derivative's unit.
pub fn residual(
    traj: &Trajectory,
    waypoints: &[Vec3],
    boundary: &Boundary,
    dwell: &[usize],
    corridor: Option<&Corridor>,
) -> f64 {
    let segs = &traj.segments;
    let m = segs.len();
    // The freedom of joint j, when it may move off its waypoint (see `joint_vars`).
    let free = |j: usize| -> Option<f64> {
        let c = corridor.filter(|c| c.mode == CorridorMode::Exact)?;
        let f = *c.joint_box_m.get(j)?;
        (j > 0 && j < m && !dwell.contains(&j) && f > 0.0).then_some(f)
    };
    // How far a point is off waypoint j's box (0 inside it).
    let off = |p: Vec3, j: usize| -> f64 {
        let d = p - waypoints[j];
        match free(j) {
            Some(f) => d.map(|x| (x.abs() - f).max(0.0)).norm(),
            None => d.norm(),
        }
    };
    let mut r: f64 = 0.0;
    for (i, s) in segs.iter().enumerate() {
        r = r.max(off(s.eval(0.0, 0), i));
        r = r.max(off(s.eval(s.duration_s, 0), i + 1));
    }
    let orders = continuity_orders(waypoints, dwell, corridor);
    for j in 1..segs.len() {
        let (a, b) = (&segs[j - 1], &segs[j]);
        let kmax = orders[j];
        // A fixed joint's position is continuous through its waypoint, a free one is checked.
        let k0 = if free(j).is_some() { 0 } else { 1 };
        for k in k0..=kmax {
            r = r.max((a.eval(a.duration_s, k) - b.eval(0.0, k)).norm());
        }
        if dwell.contains(&j) {
            for k in 1..=3 {
                r = r.max(a.eval(a.duration_s, k).norm());
            }
        }
    }
    if let (Some(s), Some(e)) = (segs.first(), segs.last()) {
        let z = Vec3::zeros();
        for (k, (vs, ve)) in [
            (boundary.start_vel, boundary.end_vel),
            (boundary.start_acc, boundary.end_acc),
            (z, z),
        ]
        .iter()
        .enumerate()
        {
            r = r.max((s.eval(0.0, k + 1) - vs).norm());
            r = r.max((e.eval(e.duration_s, k + 1) - ve).norm());
        }
    }
    let Some(corridor) = corridor else {
        return r.max(0.0);
    };
    for (i, s) in segs.iter().enumerate() {
        let (r0, r1) = (waypoints[i], waypoints[i + 1]);
        let len = (r1 - r0).norm();
        let t = (r1 - r0) / len;
        let delta = corridor.deltas_m[i];
        let pts: Vec<Vec3> = match corridor.mode {
            CorridorMode::Exact => {
                let ctrl: Vec<Vec<f64>> = [&s.coeffs.x, &s.coeffs.y, &s.coeffs.z]
                    .iter()
                    .zip([r0.x, r0.y, r0.z])
                    .map(|(c, o)| {
                        let mut u = unit_coeffs(c, s.duration_s);
                        u[0] -= o;
                        power_to_bernstein(&u)
                    })
                    .collect();
                (0..NCOEF)
                    .map(|mm| Vec3::new(ctrl[0][mm], ctrl[1][mm], ctrl[2][mm]))
                    .collect()
            }
            CorridorMode::Sampled => {
                let nc = corridor.samples_per_segment;
                (1..=nc)
                    .map(|j| s.eval(s.duration_s * j as f64 / (nc + 1) as f64, 0) - r0)
                    .collect()
            }
        };
        if let (Some(v), CorridorMode::Exact) = (&corridor.volume, corridor.mode) {
            let b = leg_bounds(&waypoints[i..i + 2], v)[0];
            for p in &pts {
                for a in 0..3 {
                    let x = r0[a] + p[a];
                    r = r.max(b[a].0 - x).max(x - b[a].1);
                }
            }
        }
        for p in pts {
            let along = p.dot(&t);
            let d = p - t * along;
            r = r.max(d.amax() - delta);
            if corridor.mode == CorridorMode::Exact {
                r = r.max(along - len - delta).max(-along - delta);
            }
        }
    }
    r.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::traj::minsnap::tests::random_case;

    fn corridor(mode: CorridorMode, m: usize, delta: f64) -> Corridor {
        Corridor {
            mode,
            deltas_m: vec![delta; m],
            samples_per_segment: 6,
            joint_box_m: Vec::new(),
            volume: None,
        }
    }

    /// Largest perpendicular offset (inf-norm) and distance to the leg over `n` samples per segment.
    fn deviation(tr: &Trajectory, w: &[Vec3], leg: usize, n: usize) -> (f64, f64) {
        let s = &tr.segments[leg];
        let (r0, r1) = (w[leg], w[leg + 1]);
        let t = (r1 - r0).normalize();
        let (mut dinf, mut dist) = (0.0f64, 0.0f64);
        for k in 0..=n {
            let p = s.eval(s.duration_s * k as f64 / n as f64, 0);
            let rel = p - r0;
            dinf = dinf.max((rel - t * rel.dot(&t)).amax());
            dist = dist.max(crate::math::point_segment_distance(&p, &r0, &r1).0);
        }
        (dinf, dist)
    }

    #[test]
    fn the_counting_sort_builds_the_triplet_matrix() {
        let mut rng = crate::rng::SplitMix64::new(5);
        let (m, n) = (40, 25);
        let (mut i, mut j, mut v) = (Vec::new(), Vec::new(), Vec::new());
        for r in 0..m {
            // A few distinct columns per row, in no particular order.
            let mut cols: Vec<usize> = (0..n).filter(|_| rng.uniform(0.0, 1.0) < 0.2).collect();
            cols.reverse();
            for c in cols {
                i.push(r);
                j.push(c);
                v.push(rng.uniform(-1.0, 1.0));
            }
        }
        let fast = csc_from_row_ordered(m, n, i.clone(), j.clone(), v.clone());
        let slow = CscMatrix::new_from_triplets(m, n, i.clone(), j.clone(), v.clone());
        assert_eq!(
            (&fast.colptr, &fast.rowval, &fast.nzval),
            (&slow.colptr, &slow.rowval, &slow.nzval)
        );
        // Out of order or repeated: the same as the triplet constructor (which sums repeats).
        let (mut i2, mut j2, mut v2) = (i.clone(), j.clone(), v.clone());
        i2.push(0);
        j2.push(0);
        v2.push(2.0);
        i2.push(0);
        j2.push(0);
        v2.push(3.0);
        let fast = csc_from_row_ordered(m, n, i2.clone(), j2.clone(), v2.clone());
        let slow = CscMatrix::new_from_triplets(m, n, i2, j2, v2);
        assert_eq!(
            (&fast.colptr, &fast.rowval, &fast.nzval),
            (&slow.colptr, &slow.rowval, &slow.nzval)
        );
    }

    #[test]
    fn the_cached_solver_answers_bit_for_bit_like_a_fresh_one() {
        // Same pattern, new data (the re-timing rounds), a different pattern in between: every
        // answer must be the one a fresh solver gives, whatever this thread solved before.
        let (w, t) = random_case(10, 23);
        let c = corridor(CorridorMode::Exact, 10, 1.0);
        let t2: Vec<f64> = t
            .iter()
            .enumerate()
            .map(|(i, x)| x * (1.0 + 0.05 * (i % 3) as f64))
            .collect();
        let (w3, t3) = random_case(6, 24);
        let c3 = corridor(CorridorMode::Exact, 6, 1.0);
        let fresh = |w: &[Vec3], t: &[f64], c: &Corridor| {
            CACHED.with(|s| *s.borrow_mut() = None);
            solve_weighted(w, t, &Boundary::default(), &[], c, &SNAP).unwrap()
        };
        let (a, b, d) = (fresh(&w, &t, &c), fresh(&w, &t2, &c), fresh(&w3, &t3, &c3));
        CACHED.with(|s| *s.borrow_mut() = None);
        let run = |w: &[Vec3], t: &[f64], c: &Corridor| {
            solve_weighted(w, t, &Boundary::default(), &[], c, &SNAP).unwrap()
        };
        assert_eq!(run(&w, &t, &c), a);
        assert_eq!(run(&w, &t2, &c), b);
        assert_eq!(run(&w3, &t3, &c3), d);
        assert_eq!(run(&w, &t2, &c), b);
        assert_eq!(run(&w, &t, &c), a);
        assert_ne!(a.trajectory, b.trajectory);
    }

    /// Twelve sharp random legs at fixed durations, and a 1 m exact corridor (feasible there).
    fn twelve_legs() -> (Vec<Vec3>, Vec<f64>, Corridor, f64) {
        let (w, t) = random_case(12, 21);
        let delta = 1.0;
        (w, t, corridor(CorridorMode::Exact, 12, delta), delta)
    }

    /// Every leg within `delta` of its straight line (sampled densely), orders 0..3 continuous.
    fn assert_within(tr: &Trajectory, w: &[Vec3], delta: f64) {
        for leg in 0..w.len() - 1 {
            let (dinf, _) = deviation(tr, w, leg, 600);
            assert!(dinf <= delta + 1e-6, "leg {leg}: {dinf}");
        }
        for k in 0..=3 {
            assert!(tr.continuity_jump(k) < 1e-6, "order {k}");
        }
    }

    #[test]
    fn a_coarse_gap_keeps_every_constraint_and_switching_gaps_keeps_the_bits() {
        // Gap::Coarse may stop further from the optimum, never outside the corridor; and a solve
        // at one gap after the thread's solver ran at the other is the fresh solve at that gap.
        let (w, t, c, delta) = twelve_legs();
        let b = Boundary::default();
        let at = |gap: Gap| solve_screened(&w, &t, &b, &[], &c, &SNAP, gap, None).map(|r| r.0);
        CACHED.with(|s| *s.borrow_mut() = None);
        let coarse = at(Gap::Coarse).unwrap();
        CACHED.with(|s| *s.borrow_mut() = None);
        let fine = at(Gap::Fine).unwrap();
        assert!(coarse.report.iterations < fine.report.iterations);
        assert_ne!(coarse.trajectory, fine.trajectory);
        for plan in [&coarse, &fine] {
            assert_within(&plan.trajectory, &w, delta);
        }
        // The gap is on the objective divided by the UQP cost (which is below either answer's),
        // so the coarse answer's snap cost is within about 1e-3 of the fine one's.
        let (jc, jf) = (coarse.report.cost, fine.report.cost);
        assert!(jf <= jc * (1.0 + 1e-9), "fine {jf} coarse {jc}");
        assert!(jc <= jf * (1.0 + 2e-3), "fine {jf} coarse {jc}");
        // Cached solver, alternating gaps: the same bits as the fresh solves.
        assert_eq!(at(Gap::Coarse).unwrap(), coarse);
        assert_eq!(at(Gap::Fine).unwrap(), fine);
        assert_eq!(at(Gap::Coarse).unwrap(), coarse);
    }

    #[test]
    fn a_screened_solve_is_the_whole_qp_or_falls_back_to_it() {
        let (w, t, c, delta) = twelve_legs();
        let b = Boundary::default();
        let at = |t: &[f64], prev: Option<&Slack>| {
            solve_screened(&w, t, &b, &[], &c, &SNAP, Gap::Coarse, prev).unwrap()
        };
        let (first, slack) = at(&t, None);
        // Without a previous slack: the whole QP, and its slack (some rows active, none violated).
        assert_eq!(first.report.qp_rows_screened_out, 0);
        assert_eq!(first.report.qp_rows, slack.0.len());
        assert!(slack.0.iter().all(|s| *s >= -1e-7));
        assert!(slack.0.iter().any(|s| *s < 1e-4));
        assert!(
            slack
                .0
                .iter()
                .filter(|s| **s >= SCREEN_SHARE * delta)
                .count()
                > slack.0.len() / 2
        );
        // Other durations, screened by that slack: the same optimum as the whole QP there.
        let t2: Vec<f64> = t
            .iter()
            .enumerate()
            .map(|(i, x)| x * (1.0 + 0.01 * (i % 3) as f64))
            .collect();
        let (whole2, _) = at(&t2, None);
        let (screened, slack2) = at(&t2, Some(&slack));
        assert_eq!(slack2.0.len(), slack.0.len());
        assert!(slack2.0.iter().all(|s| *s >= -1e-7));
        let (js, jw) = (screened.report.cost, whole2.report.cost);
        assert!((js - jw).abs() <= 2e-3 * jw, "screened {js} whole {jw}");
        let r = &screened.report;
        assert!(r.qp_rows_screened_out > 0 && r.qp_rows_screened_out < r.qp_rows);
        assert_eq!(whole2.report.qp_rows_screened_out, 0);
        assert_within(&screened.trajectory, &w, delta);
        // A slack that leaves every row out: the answer breaks the corridor, the check catches
        // it and the whole QP is solved instead (bit for bit).
        let none = Slack(vec![1.0; slack.0.len()]);
        let (fallback, _) = at(&t2, Some(&none));
        assert_eq!(fallback, whole2);
        assert_eq!(fallback.report.qp_rows, r.qp_rows);
        // A slack of another problem's size is not used.
        let (other, _) = at(&t2, Some(&Slack(vec![0.0; 3])));
        assert_eq!(other, whole2);
    }

    #[test]
    fn exact_mode_bounds_every_instant() {
        let (w, t) = random_case(12, 21);
        // Sharp random turns at fixed durations: 1 m is feasible here, 0.5 m is not (C4 joints).
        let delta = 1.0;
        let c = corridor(CorridorMode::Exact, 12, delta);
        let plan = solve(&w, &t, &Boundary::default(), &[4], &c).unwrap();
        let tr = &plan.trajectory;
        for leg in 0..12 {
            let (dinf, dist) = deviation(tr, &w, leg, 600);
            assert!(dinf <= delta + 1e-6, "leg {leg}: {dinf}");
            assert!(dist <= 2.0 * delta + 1e-6, "leg {leg}: {dist}");
        }
        // Snap may jump at the dwell joint (the vehicle stops there): check orders 0..3 everywhere and
        // 4 away from it.
        for k in 0..=3 {
            assert!(
                tr.continuity_jump(k) < 1e-6,
                "order {k}: {}",
                tr.continuity_jump(k)
            );
        }
        let orders = continuity_orders(&w, &[4], Some(&c));
        assert_eq!(orders[4], 3);
        for (j, pair) in tr.segments.windows(2).enumerate() {
            if orders[j + 1] == 4 {
                let (a, b) = (pair[0].eval(pair[0].duration_s, 4), pair[1].eval(0.0, 4));
                assert!((a - b).norm() < 1e-6 * a.norm().max(1.0), "joint {}", j + 1);
            }
        }
        for (p, q) in tr.joints().iter().zip(&w) {
            assert!((p - q).norm() < 1e-9);
        }
        assert!(plan.report.residual < 1e-6, "{:?}", plan.report);
        assert_eq!(plan.report.mode, "exact");
        assert!(plan.report.iterations > 0);
        let uqp = minsnap::solve(&w, &t, &Boundary::default(), &[4], Solver::Banded).unwrap();
        assert!(plan.report.cost >= uqp.cost * (1.0 - 1e-6));
        // The dwell joint is at rest.
        for k in 1..=3 {
            assert!(tr.segments[4].eval(0.0, k).norm() < 1e-6);
        }
    }

    #[test]
    fn one_segment_is_the_closed_form_in_both_modes() {
        let (a, b) = (Vec3::new(1.0, 2.0, 3.0), Vec3::new(9.0, -4.0, 5.0));
        let t = 3.0;
        for mode in [CorridorMode::Exact, CorridorMode::Sampled] {
            let plan = solve(
                &[a, b],
                &[t],
                &Boundary::default(),
                &[],
                &corridor(mode, 1, 0.05),
            )
            .unwrap();
            let s = &plan.trajectory.segments[0];
            for i in 0..=10 {
                let tau = i as f64 / 10.0;
                let shape = 35.0 * tau.powi(4) - 84.0 * tau.powi(5) + 70.0 * tau.powi(6)
                    - 20.0 * tau.powi(7);
                assert!((s.eval(tau * t, 0) - (a + (b - a) * shape)).norm() < 1e-9);
            }
        }
    }

    #[test]
    fn sampled_mode_bounds_the_samples() {
        let (w, t) = random_case(10, 22);
        let delta = 0.4;
        let c = corridor(CorridorMode::Sampled, 10, delta);
        let plan = solve(&w, &t, &Boundary::default(), &[], &c).unwrap();
        assert_eq!(plan.report.mode, "sampled");
        assert!(plan.report.residual < 1e-6, "{:?}", plan.report);
        for k in 0..=4 {
            assert!(plan.trajectory.continuity_jump(k) < 1e-6);
        }
    }

    #[test]
    fn a_wide_corridor_is_the_uqp() {
        let (w, t) = random_case(8, 23);
        let uqp = minsnap::solve(&w, &t, &Boundary::default(), &[], Solver::Banded).unwrap();
        for mode in [CorridorMode::Exact, CorridorMode::Sampled] {
            let plan = solve(&w, &t, &Boundary::default(), &[], &corridor(mode, 8, 1e4)).unwrap();
            let rel = (plan.report.cost - uqp.cost).abs() / uqp.cost;
            assert!(rel < 1e-5, "{mode:?}: {} vs {}", plan.report.cost, uqp.cost);
        }
    }

    /// integral |p^(r)|^2 dt of a trajectory, from its control values.
    fn order_cost(tr: &Trajectory, r: usize) -> f64 {
        let q = &basis().qb_order[r];
        tr.segments
            .iter()
            .map(|s| {
                [&s.coeffs.x, &s.coeffs.y, &s.coeffs.z]
                    .iter()
                    .map(|c| {
                        let b = power_to_bernstein(&unit_coeffs(c, s.duration_s));
                        let quad: f64 = (0..NCOEF)
                            .map(|i| (0..NCOEF).map(|j| b[i] * q[i][j] * b[j]).sum::<f64>())
                            .sum();
                        quad * s.duration_s.powi(1 - 2 * r as i32)
                    })
                    .sum::<f64>()
            })
            .sum()
    }

    #[test]
    fn weighted_objectives_minimise_their_own_cost_under_the_same_constraints() {
        let (w, t) = random_case(10, 25);
        let c = corridor(CorridorMode::Exact, 10, 1.0);
        let b = Boundary::default();
        let snap = solve(&w, &t, &b, &[3], &c).unwrap();
        let jerk = solve_weighted(&w, &t, &b, &[3], &c, &[0.0, 0.0, 0.0, 1.0, 0.0]).unwrap();
        // Each is (to solver tolerance) the minimiser of its own objective over the same set.
        assert!(order_cost(&jerk.trajectory, 3) < order_cost(&snap.trajectory, 3));
        assert!(order_cost(&snap.trajectory, 4) < order_cost(&jerk.trajectory, 4));
        assert!(jerk.report.residual < 1e-6, "{:?}", jerk.report);
        for k in 0..=3 {
            assert!(jerk.trajectory.continuity_jump(k) < 1e-6, "order {k}");
        }
        for leg in 0..10 {
            assert!(deviation(&jerk.trajectory, &w, leg, 400).0 <= 1.0 + 1e-6);
        }
        // The report's cost is the snap cost whatever the objective.
        assert!(
            (jerk.report.cost - minsnap::snap_cost(&jerk.trajectory)).abs()
                <= 1e-9 * jerk.report.cost
        );
        // Bad weights are a typed error.
        for bad in [
            [0.0; 5],
            [0.0, 0.0, -1.0, 1.0, 0.0],
            [f64::NAN, 0.0, 0.0, 1.0, 0.0],
        ] {
            assert!(matches!(
                solve_weighted(&w, &t, &b, &[3], &c, &bad),
                Err(TrajError::BadParameter { .. })
            ));
        }
    }

    #[test]
    fn infeasible_and_bad_inputs_are_typed() {
        let (w, t) = random_case(4, 24);
        let b = Boundary::default();
        let mut c = corridor(CorridorMode::Exact, 4, 0.5);
        c.deltas_m[2] = 0.0;
        assert!(matches!(
            solve(&w, &t, &b, &[], &c),
            Err(TrajError::CorridorInfeasible { .. })
        ));
        c.deltas_m[2] = f64::NAN;
        assert!(matches!(
            solve(&w, &t, &b, &[], &c),
            Err(TrajError::BadParameter { .. })
        ));
        c.deltas_m.pop();
        assert!(matches!(
            solve(&w, &t, &b, &[], &c),
            Err(TrajError::LengthMismatch { .. })
        ));
        let mut s = corridor(CorridorMode::Sampled, 4, 0.5);
        s.samples_per_segment = 0;
        assert!(matches!(
            solve(&w, &t, &b, &[], &s),
            Err(TrajError::BadParameter { .. })
        ));
        // A start velocity across the first leg cannot stay inside a 1 cm corridor.
        let leg = (w[1] - w[0]).normalize();
        let across = leg.cross(&Vec3::z()).normalize() * 50.0;
        let fast = Boundary {
            start_vel: across,
            ..Default::default()
        };
        let c = corridor(CorridorMode::Exact, 4, 0.01);
        assert!(matches!(
            solve(&w, &t, &fast, &[], &c),
            Err(TrajError::CorridorInfeasible { .. })
        ));
        let mut dup = w.clone();
        dup[2] = dup[1];
        assert!(matches!(
            solve(&dup, &t, &b, &[], &c),
            Err(TrajError::ShortLeg { index: 1, .. })
        ));
    }

    #[test]
    fn free_corners_move_inside_their_box_and_both_tubes_and_lower_the_cost() {
        // A square turn and a climb: each corner may move 0.3 m per axis, the 0.5 m tubes hold.
        let w = vec![
            Vec3::new(0.0, 0.0, 10.0),
            Vec3::new(20.0, 0.0, 10.0),
            Vec3::new(20.0, 15.0, 10.0),
            Vec3::new(32.0, 15.0, 16.0),
        ];
        let t = vec![5.0, 4.0, 4.5];
        let fixed = corridor(CorridorMode::Exact, 3, 0.5);
        let free = Corridor {
            joint_box_m: vec![0.0, 0.3, 0.3, 0.0],
            ..fixed.clone()
        };
        let weights = [0.0, 0.0, 0.5, 1.0, 0.0];
        let b = Boundary::default();
        let pf = solve_weighted(&w, &t, &b, &[], &fixed, &weights).unwrap();
        let pm = solve_weighted(&w, &t, &b, &[], &free, &weights).unwrap();
        let joints = pm.trajectory.joints();
        // The ends stay; both corners moved, inside their boxes.
        assert!((joints[0] - w[0]).norm() < 1e-9 && (joints[3] - w[3]).norm() < 1e-9);
        for j in [1, 2] {
            let d = joints[j] - w[j];
            assert!(d.norm() > 1e-3, "corner {j} did not move: {d:?}");
            assert!(d.amax() <= 0.3 + 1e-7, "corner {j}: {d:?}");
        }
        // Still one continuous trajectory through its own joints, every leg in its tube for every
        // t (control points, `residual`), and sampled too.
        for k in 0..=3 {
            assert!(pm.trajectory.continuity_jump(k) < 1e-6, "order {k}");
        }
        assert!(residual(&pm.trajectory, &w, &b, &[], Some(&free)) < 1e-6);
        for leg in 0..3 {
            let (dinf, _) = deviation(&pm.trajectory, &w, leg, 600);
            assert!(dinf <= 0.5 + 1e-6, "leg {leg}: {dinf}");
        }
        // The fixed problem's answer is feasible for the free one, so the free optimum costs no
        // more (jerk plus half acceleration, the objective solved).
        let cost = |tr: &Trajectory| order_cost(tr, 3) + 0.5 * order_cost(tr, 2);
        assert!(cost(&pm.trajectory) <= cost(&pf.trajectory) * (1.0 + 1e-6));
        // The fixed-corner residual of the moved plan names the move; with kinematic cones the
        // joints stay on their waypoints.
        assert!(residual(&pm.trajectory, &w, &b, &[], Some(&fixed)) > 1e-3);
        let limits = super::super::kinematic::Limits {
            vmax_mps: 50.0,
            amax_mps2: 50.0,
        };
        let pl = solve_limited(&w, &t, &b, &[], &free, &weights, Some(&limits)).unwrap();
        for (p, q) in pl.trajectory.joints().iter().zip(&w) {
            assert!((p - q).norm() < 1e-9);
        }
    }

    #[test]
    fn repeated_entries_are_summed_in_row_and_column_order() {
        let mut r = Rows::default();
        for (i, j, v) in [
            (0, 3, 1.0),
            (0, 1, 2.0),
            (0, 3, -0.25),
            (1, 0, 4.0),
            (1, 0, 1.0),
        ] {
            r.i.push(i);
            r.j.push(j);
            r.v.push(v);
        }
        r.merge_duplicates();
        assert_eq!(r.i, vec![0, 0, 1]);
        assert_eq!(r.j, vec![1, 3, 0]);
        assert_eq!(r.v, vec![2.0, 0.75, 5.0]);
    }

    #[test]
    fn sharp_corners_in_a_tight_tube_are_feasible_through_jerk() {
        // Three 20 m legs turning 90 degrees with delta = 0.1 m: infeasible with snap continuity at
        // the corners (degree 7 has too few control points), feasible through jerk.
        let w = vec![
            Vec3::new(0.0, 0.0, 10.0),
            Vec3::new(20.0, 0.0, 10.0),
            Vec3::new(20.0, 20.0, 10.0),
            Vec3::new(20.0, 20.0, 30.0),
        ];
        let c = corridor(CorridorMode::Exact, 3, 0.1);
        assert_eq!(continuity_orders(&w, &[], Some(&c))[1..], [3, 3]);
        let t =
            crate::traj::timing::allocate(&w, crate::traj::TimeAllocation::Heuristic, 0, 6.0, 3.0);
        let plan = solve(&w, &t, &Boundary::default(), &[], &c).unwrap();
        for leg in 0..3 {
            let (dinf, dist) = deviation(&plan.trajectory, &w, leg, 600);
            assert!(
                dinf <= 0.1 + 1e-6 && dist <= 0.2 + 1e-6,
                "leg {leg}: {dinf} {dist}"
            );
        }
        for k in 0..=3 {
            assert!(plan.trajectory.continuity_jump(k) < 1e-6, "order {k}");
        }
        // A nearly straight joint keeps snap continuity; the sampled mode always does.
        let straight = vec![
            Vec3::zeros(),
            Vec3::new(20.0, 0.0, 0.0),
            Vec3::new(40.0, 0.01, 0.0),
        ];
        assert_eq!(
            continuity_orders(&straight, &[], Some(&corridor(CorridorMode::Exact, 2, 0.1)))[1],
            4
        );
        assert_eq!(
            continuity_orders(&w, &[], Some(&corridor(CorridorMode::Sampled, 3, 0.1)))[1..],
            [4, 4]
        );
    }

    /// Smallest and largest control value of every segment on axis `a`, in world coordinates.
    fn hull(tr: &Trajectory, a: usize) -> Vec<(f64, f64)> {
        tr.segments
            .iter()
            .map(|s| {
                let c = [&s.coeffs.x, &s.coeffs.y, &s.coeffs.z][a];
                let b = power_to_bernstein(&unit_coeffs(c, s.duration_s));
                let lo = b.iter().cloned().fold(f64::INFINITY, f64::min);
                let hi = b.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                (lo, hi)
            })
            .collect()
    }

    #[test]
    fn the_volume_bounds_every_control_point_with_the_margin_relaxed_at_the_pads() {
        // Take off from the ground, dive to 0.2 m, run along a wall 0.5 m away, climb, land on the
        // ground: with a 3 m tube the unconstrained corridor goes underground and through the wall.
        let w = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(10.0, 0.0, 20.0),
            Vec3::new(20.0, 0.0, 0.2),
            Vec3::new(40.0, 9.5, 0.2),
            Vec3::new(50.0, 9.5, 15.0),
            Vec3::new(60.0, 0.0, 0.0),
        ];
        let t =
            crate::traj::timing::allocate(&w, crate::traj::TimeAllocation::Heuristic, 0, 6.0, 3.0);
        let vol = VolumeBound {
            min: Vec3::new(-10.0, -10.0, 0.0),
            max: Vec3::new(70.0, 10.0, 30.0),
            margin_m: 1.0,
        };
        let free = corridor(CorridorMode::Exact, 5, 3.0);
        let plan = solve(&w, &t, &Boundary::default(), &[], &free).unwrap();
        let below = hull(&plan.trajectory, 2)
            .iter()
            .map(|h| h.0)
            .fold(f64::INFINITY, f64::min);
        assert!(
            below < -0.01,
            "the free tube should leave the volume here: {below}"
        );
        let c = Corridor {
            joint_box_m: Vec::new(),
            volume: Some(vol.clone()),
            ..free
        };
        let plan = solve(&w, &t, &Boundary::default(), &[], &c).unwrap();
        assert!(plan.report.residual < 1e-6, "{:?}", plan.report);
        let bounds = leg_bounds(&w, &vol);
        // The pads and the low run relax the floor to them; elsewhere the 1 m margin holds.
        assert_eq!(bounds[0][2].0, 0.0);
        assert_eq!(bounds[1][2].0, 0.2);
        assert_eq!(bounds[2][2].0, 0.2);
        assert_eq!(bounds[2][1].1, 9.5);
        assert_eq!(bounds[4][1].0, -9.0);
        for a in 0..3 {
            for (i, (lo, hi)) in hull(&plan.trajectory, a).into_iter().enumerate() {
                assert!(lo >= bounds[i][a].0 - 1e-7, "segment {i} axis {a}: {lo}");
                assert!(hi <= bounds[i][a].1 + 1e-7, "segment {i} axis {a}: {hi}");
            }
        }
        // And the tube still holds.
        for leg in 0..5 {
            assert!(deviation(&plan.trajectory, &w, leg, 400).0 <= 3.0 + 1e-6);
        }
        // A volume that is not a box is a typed error.
        let bad = Corridor {
            joint_box_m: Vec::new(),
            volume: Some(VolumeBound {
                min: Vec3::new(1.0, 0.0, 0.0),
                max: Vec3::new(0.0, 1.0, 1.0),
                margin_m: 0.0,
            }),
            ..corridor(CorridorMode::Exact, 5, 3.0)
        };
        assert!(matches!(
            solve(&w, &t, &Boundary::default(), &[], &bad),
            Err(TrajError::BadParameter { .. })
        ));
    }

    proptest::proptest! {
        #![proptest_config(crate::testing::proptest_config(16))]
        /// Gentle random routes (turns up to 45 degrees), per-leg deltas: Exact holds at every
        /// sample, the trajectory is continuous to solver tolerance, and it never beats the UQP.
        #[test]
        fn exact_corridor_invariants(
            legs in proptest::collection::vec((5.0f64..20.0, -0.8f64..0.8, -0.2f64..0.2, 0.8f64..2.0), 2..8),
        ) {
            let mut w = vec![Vec3::new(0.0, 0.0, 10.0)];
            let mut heading = 0.0f64;
            let mut deltas = Vec::new();
            for (len, turn, climb, delta) in &legs {
                heading += turn;
                let d = Vec3::new(heading.cos(), heading.sin(), *climb).normalize() * *len;
                let last = *w.last().unwrap();
                w.push(last + d);
                deltas.push(*delta);
            }
            let t = crate::traj::timing::allocate(
                &w, crate::traj::TimeAllocation::Heuristic, 0, 6.0, 3.0);
            let c = Corridor { mode: CorridorMode::Exact, deltas_m: deltas.clone(), samples_per_segment: 5, volume: None, joint_box_m: Vec::new() };
            let plan = solve(&w, &t, &Boundary::default(), &[], &c).unwrap();
            let tr = &plan.trajectory;
            for leg in 0..deltas.len() {
                let (dinf, dist) = deviation(tr, &w, leg, 500);
                proptest::prop_assert!(dinf <= deltas[leg] + 1e-6, "leg {} {}", leg, dinf);
                proptest::prop_assert!(dist <= 2.0 * deltas[leg] + 1e-6);
            }
            for k in 0..=3 {
                proptest::prop_assert!(tr.continuity_jump(k) < 1e-6);
            }
            // Snap is continuous wherever the corner is gentle enough for the tubes to share it.
            let orders = continuity_orders(&w, &[], Some(&c));
            for (j, pair) in tr.segments.windows(2).enumerate() {
                if orders[j + 1] == 4 {
                    let (a, b) = (pair[0].eval(pair[0].duration_s, 4), pair[1].eval(0.0, 4));
                    proptest::prop_assert!((a - b).norm() < 1e-6 * a.norm().max(1.0), "joint {}", j + 1);
                }
            }
            let uqp = minsnap::solve(&w, &t, &Boundary::default(), &[], Solver::Banded).unwrap();
            proptest::prop_assert!(plan.report.cost >= uqp.cost * (1.0 - 1e-6));
        }
    }
}
