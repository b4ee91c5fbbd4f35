//! The joint unconstrained minimum-snap QP (UQP), solved in time linear in the number of segments.
//!
//! Formulation (free-derivative form, after Richter, Bry and Roy): every segment is the degree-7
//! Hermite interpolant of derivatives 0..3 at its two ends. Positions are fixed at the waypoints; the
//! ends carry the boundary velocity and acceleration (jerk 0); dwell joints are at rest. The unknowns
//! are (v, a, j) at every other joint. The cost sum_i integral |p_i''''|^2 is a sum of per-segment
//! quadratics in [d_i; d_{i+1}], so its stationarity conditions form a block-tridiagonal SPD system
//! with 3x3 blocks, the same for x, y and z: it is factored once (block Cholesky) and solved for the
//! three right-hand sides. The optimum is the true minimum snap and is C6 at free joints.
//!
//! Each segment's cost is T^-7 h^T K h with h the tau-endpoint derivatives (see [`super::basis`]),
//! so raw-time matrices never appear. [`Solver::Dense`] is the paper's literal substitution with
//! dense matrices (O(M^3)), kept as a reference for tests and the benchmark.

#![allow(clippy::needless_range_loop)] // index-heavy small linear algebra reads best with indices

use super::basis::{Basis, basis};
use super::error::TrajError;
use super::poly::{Coeffs, NCOEF, Poly, Segment, Trajectory, falling};
use super::types::{Boundary, Solver};
use crate::math::Vec3;

/// Result of the UQP: the trajectory (yaw zero) and its snap cost.
#[derive(Clone, Debug, PartialEq)]
pub struct MinSnap {
    pub trajectory: Trajectory,
    pub cost: f64,
}

/// Derivatives (v, a, j) at one joint, per axis.
pub type JointDerivs<const D: usize> = [[f64; D]; 3];

/// Reusable buffers of the banded solve (no per-segment allocation).
#[derive(Clone, Debug, Default)]
pub struct Banded<const D: usize> {
    /// F_j = L_j^-T L_j^-1 E_j (row-major), with L_j the Cholesky factor of the Schur complement at
    /// joint j and E_j its coupling to joint j + 1, so that x_j = w_j - F_j x_{j+1}. Storing F and w
    /// instead of L, G and y is 18 numbers per joint instead of 24: less memory traffic at large M.
    f: Vec<[f64; 9]>,
    /// w_j = L_j^-T y_j after the forward pass, then the solution (v, a, j) per joint.
    pub x: Vec<JointDerivs<D>>,
}

/// The constraints of one banded problem besides the positions.
#[derive(Clone, Copy, Debug)]
pub struct Ends<'a, const D: usize> {
    pub start: JointDerivs<D>,
    pub end: JointDerivs<D>,
    /// Sorted interior joint indices held at rest.
    pub dwell: &'a [usize],
}

#[inline]
fn powers(t: f64) -> [f64; 7] {
    // tp[m] = T^(m - 7), m = 0..6.
    let inv = 1.0 / t;
    let mut tp = [0.0; 7];
    let mut p = inv;
    for k in (0..7).rev() {
        tp[k] = p;
        p *= inv;
    }
    // tp[6] = T^-1, tp[0] = T^-7.
    tp
}

impl<const D: usize> Banded<D> {
    pub fn new() -> Self {
        Self {
            f: Vec::new(),
            x: Vec::new(),
        }
    }

    /// Solves for the free joint derivatives. `pos` has M + 1 entries, `durations` M (validated by
    /// the caller: finite, positive). Afterwards `self.x[j]` holds (v, a, j) at every joint.
    pub fn solve(
        &mut self,
        pos: &[[f64; D]],
        durations: &[f64],
        ends: &Ends<'_, D>,
    ) -> Result<(), TrajError> {
        self.solve_with(pos, durations, ends, |_, _| {})
    }

    /// [`Banded::solve`], calling `on_segment(i, h)` with each segment's [`Banded::hermite`] vector
    /// as soon as the back substitution has finished it (in order M-1, ..., 0). Fusing the output
    /// into the back substitution saves a pass over memory at large M.
    pub fn solve_with(
        &mut self,
        pos: &[[f64; D]],
        durations: &[f64],
        ends: &Ends<'_, D>,
        mut on_segment: impl FnMut(usize, &[[f64; NCOEF]; D]),
    ) -> Result<(), TrajError> {
        let m = durations.len();
        debug_assert_eq!(pos.len(), m + 1);
        let k = &basis().k;
        let n = m + 1;
        // Every entry is written below before it is read: resize only when the length changes.
        if self.x.len() != n {
            self.f.clear();
            self.x.clear();
            self.f.resize(n, [0.0; 9]);
            self.x.resize(n, [[0.0; D]; 3]);
        }
        // G and y of the previous joint, for its Schur complement on this one.
        let mut prev_g = [0.0; 9];
        let mut prev_y = [[0.0; D]; 3];
        let mut dw = 0usize;
        let is_dwell = |j: usize, dw: &mut usize| -> bool {
            while *dw < ends.dwell.len() && ends.dwell[*dw] < j {
                *dw += 1;
            }
            *dw < ends.dwell.len() && ends.dwell[*dw] == j
        };
        // fixed value of joint j if fixed
        let zero = [[0.0; D]; 3];
        let mut fixed_next: Option<JointDerivs<D>> = Some(ends.start);
        let mut prev_tp = [0.0; 7];
        let mut prev_fixed: Option<JointDerivs<D>> = None;
        for j in 0..n {
            let fixed_here = fixed_next;
            // Is joint j + 1 fixed?
            fixed_next = if j + 1 == m {
                Some(ends.end)
            } else if j + 1 < m && is_dwell(j + 1, &mut dw) {
                Some(zero)
            } else {
                None
            };
            let tp = if j < m {
                powers(durations[j])
            } else {
                [0.0; 7]
            };
            if let Some(v) = fixed_here {
                self.f[j] = [0.0; 9];
                self.x[j] = v;
                prev_tp = tp;
                prev_fixed = Some(v);
                continue;
            }
            // Assemble the 3x3 diagonal block and the right-hand side.
            let mut a = [[0.0; 3]; 3];
            let mut rhs = [[0.0; D]; 3];
            // From segment j - 1 (joint j is its right end, rows 4 + 1..=3).
            {
                let tp = &prev_tp;
                for r in 1..4 {
                    for c in 1..4 {
                        a[r - 1][c - 1] += k[4 + r][4 + c] * tp[r + c];
                    }
                    // K[r][0] = -K[r][4] for r >= 1 (constants have no snap): use the leg vector,
                    // not absolute positions, so the rounding scales with the leg, not the origin.
                    let w0 = k[4 + r][0] * tp[r];
                    for ax in 0..D {
                        rhs[r - 1][ax] -= w0 * (pos[j - 1][ax] - pos[j][ax]);
                    }
                    if let Some(u) = prev_fixed {
                        for c in 1..4 {
                            let w = k[4 + r][c] * tp[r + c];
                            for ax in 0..D {
                                rhs[r - 1][ax] -= w * u[c - 1][ax];
                            }
                        }
                    }
                }
            }
            // From segment j (joint j is its left end, rows 1..=3).
            let mut e = [[0.0; 3]; 3];
            {
                for r in 1..4 {
                    for c in 1..4 {
                        a[r - 1][c - 1] += k[r][c] * tp[r + c];
                    }
                    let w4 = k[r][4] * tp[r];
                    for ax in 0..D {
                        rhs[r - 1][ax] -= w4 * (pos[j + 1][ax] - pos[j][ax]);
                    }
                    for c in 1..4 {
                        let w = k[r][4 + c] * tp[r + c];
                        match fixed_next {
                            Some(u) => {
                                for ax in 0..D {
                                    rhs[r - 1][ax] -= w * u[c - 1][ax];
                                }
                            }
                            None => e[r - 1][c - 1] = w,
                        }
                    }
                }
            }
            // Schur complement with the previous (free) joint: S = A - G^T G, r = rhs - G^T y.
            if prev_fixed.is_none() {
                let g = &prev_g;
                let y = &prev_y;
                for r in 0..3 {
                    for c in 0..3 {
                        a[r][c] -= g[r] * g[c] + g[3 + r] * g[3 + c] + g[6 + r] * g[6 + c];
                    }
                    for ax in 0..D {
                        rhs[r][ax] -= g[r] * y[0][ax] + g[3 + r] * y[1][ax] + g[6 + r] * y[2][ax];
                    }
                }
            }
            // 3x3 Cholesky.
            let l00 = a[0][0];
            if l00.is_nan() || l00 <= 0.0 {
                return Err(not_spd(j));
            }
            let l00 = l00.sqrt();
            let l10 = a[1][0] / l00;
            let l20 = a[2][0] / l00;
            let d1 = a[1][1] - l10 * l10;
            if d1.is_nan() || d1 <= 0.0 {
                return Err(not_spd(j));
            }
            let l11 = d1.sqrt();
            let l21 = (a[2][1] - l20 * l10) / l11;
            let d2 = a[2][2] - l20 * l20 - l21 * l21;
            if d2.is_nan() || d2 <= 0.0 {
                return Err(not_spd(j));
            }
            let l22 = d2.sqrt();
            // y = L^-1 rhs
            let mut y = [[0.0; D]; 3];
            for ax in 0..D {
                let y0 = rhs[0][ax] / l00;
                let y1 = (rhs[1][ax] - l10 * y0) / l11;
                let y2 = (rhs[2][ax] - l20 * y0 - l21 * y1) / l22;
                y[0][ax] = y0;
                y[1][ax] = y1;
                y[2][ax] = y2;
            }
            // G = L^-1 E, row-major (g[3 r + c]).
            let mut g = [0.0; 9];
            for c in 0..3 {
                let g0 = e[0][c] / l00;
                let g1 = (e[1][c] - l10 * g0) / l11;
                let g2 = (e[2][c] - l20 * g0 - l21 * g1) / l22;
                g[c] = g0;
                g[3 + c] = g1;
                g[6 + c] = g2;
            }
            // w = L^-T y and F = L^-T G (back substitution with L^T, column by column).
            let mut w = y;
            for ax in 0..D {
                let x2 = y[2][ax] / l22;
                let x1 = (y[1][ax] - l21 * x2) / l11;
                let x0 = (y[0][ax] - l10 * x1 - l20 * x2) / l00;
                w[0][ax] = x0;
                w[1][ax] = x1;
                w[2][ax] = x2;
            }
            let mut f = [0.0; 9];
            for c in 0..3 {
                let f2 = g[6 + c] / l22;
                let f1 = (g[3 + c] - l21 * f2) / l11;
                let f0 = (g[c] - l10 * f1 - l20 * f2) / l00;
                f[c] = f0;
                f[3 + c] = f1;
                f[6 + c] = f2;
            }
            self.x[j] = w;
            self.f[j] = f;
            prev_g = g;
            prev_y = y;
            prev_tp = tp;
            prev_fixed = None;
        }
        // Back substitution: x_j = w_j - F_j x_{j+1} at free joints (F_j = 0 when j + 1 is fixed,
        // its contribution having gone to the right-hand side).
        for j in (0..n).rev() {
            let free = j != 0 && j != m && ends.dwell.binary_search(&j).is_err();
            if free {
                let f = self.f[j];
                let xn = self.x[j + 1];
                let x = &mut self.x[j];
                for r in 0..3 {
                    for ax in 0..D {
                        x[r][ax] -= f[3 * r] * xn[0][ax]
                            + f[3 * r + 1] * xn[1][ax]
                            + f[3 * r + 2] * xn[2][ax];
                    }
                }
            }
            if j < m {
                on_segment(j, &self.hermite(pos, durations, j));
            }
        }
        Ok(())
    }

    /// The tau-endpoint derivative vector of segment i per axis, positions relative to its start:
    /// h = [0, T v_i, T^2 a_i, T^3 j_i, p_{i+1} - p_i, T v_{i+1}, T^2 a_{i+1}, T^3 j_{i+1}].
    #[inline]
    pub fn hermite(&self, pos: &[[f64; D]], durations: &[f64], i: usize) -> [[f64; NCOEF]; D] {
        let t = durations[i];
        let s = [t, t * t, t * t * t];
        let (a, b) = (&self.x[i], &self.x[i + 1]);
        let mut h = [[0.0; NCOEF]; D];
        for ax in 0..D {
            h[ax] = [
                0.0,
                s[0] * a[0][ax],
                s[1] * a[1][ax],
                s[2] * a[2][ax],
                pos[i + 1][ax] - pos[i][ax],
                s[0] * b[0][ax],
                s[1] * b[1][ax],
                s[2] * b[2][ax],
            ];
        }
        h
    }
}

fn not_spd(j: usize) -> TrajError {
    TrajError::Solver {
        detail: format!("banded system not positive definite at joint {j}"),
    }
}

/// x^T K x for an 8x8 symmetric matrix.
#[inline]
pub(crate) fn quad8(k: &[[f64; NCOEF]; NCOEF], h: &[f64; NCOEF]) -> f64 {
    let mut s = 0.0;
    for r in 0..NCOEF {
        let mut row = 0.0;
        for c in 0..NCOEF {
            row += k[r][c] * h[c];
        }
        s += h[r] * row;
    }
    s
}

/// Hermite tau-derivatives -> physical power coefficients (relative to `origin`, which is added).
#[inline]
pub(crate) fn hermite_to_poly(bs: &Basis, h: &[f64; NCOEF], t: f64, origin: f64) -> Poly {
    let mut c = [0.0; NCOEF];
    let inv = 1.0 / t;
    let mut s = 1.0;
    for (k, ck) in c.iter_mut().enumerate() {
        let mut v = 0.0;
        for (col, hv) in h.iter().enumerate() {
            v += bs.h[k][col] * hv;
        }
        *ck = v * s;
        s *= inv;
    }
    c[0] += origin;
    c
}

/// The snap cost sum_i integral |p_i''''|^2 dt of the x, y, z axes (computed in normalised time).
pub fn snap_cost(traj: &Trajectory) -> f64 {
    let q = &basis().q;
    traj.segments
        .iter()
        .map(|s| {
            let t = s.duration_s;
            [&s.coeffs.x, &s.coeffs.y, &s.coeffs.z]
                .iter()
                .map(|c| quad8(q, &unit_coeffs(c, t)))
                .sum::<f64>()
                * t.powi(-7)
        })
        .sum()
}

/// Physical power coefficients -> coefficients in tau = t / T.
#[inline]
pub(crate) fn unit_coeffs(c: &Poly, t: f64) -> Poly {
    let mut out = *c;
    let mut s = 1.0;
    for v in out.iter_mut() {
        *v *= s;
        s *= t;
    }
    out
}

/// Checks durations: finite and positive.
pub fn check_durations(durations: &[f64]) -> Result<(), TrajError> {
    for (index, &value) in durations.iter().enumerate() {
        if !(value.is_finite() && value > 0.0) {
            return Err(TrajError::BadDuration { index, value });
        }
    }
    Ok(())
}

/// Validates waypoints, durations and dwell indices; returns the sorted, deduplicated dwell list.
pub(crate) fn check_problem(
    waypoints: &[Vec3],
    durations: &[f64],
    dwell: &[usize],
) -> Result<Vec<usize>, TrajError> {
    if waypoints.len() < 2 {
        return Err(TrajError::TooFewWaypoints {
            got: waypoints.len(),
        });
    }
    if durations.len() + 1 != waypoints.len() {
        return Err(TrajError::LengthMismatch {
            what: "durations",
            expected: waypoints.len() - 1,
            got: durations.len(),
        });
    }
    for (index, w) in waypoints.iter().enumerate() {
        if !w.iter().all(|c| c.is_finite()) {
            return Err(TrajError::NonFinite { index });
        }
    }
    check_durations(durations)?;
    let mut d = dwell.to_vec();
    d.sort_unstable();
    d.dedup();
    if let Some(&bad) = d.iter().find(|&&i| i == 0 || i >= durations.len()) {
        return Err(TrajError::BadParameter {
            name: "dwell",
            detail: format!(
                "index {bad} is not an interior waypoint (1..{})",
                durations.len()
            ),
        });
    }
    Ok(d)
}

pub(crate) fn boundary_ends(b: &Boundary) -> (JointDerivs<3>, JointDerivs<3>) {
    let v = |a: &Vec3| [a.x, a.y, a.z];
    (
        [v(&b.start_vel), v(&b.start_acc), [0.0; 3]],
        [v(&b.end_vel), v(&b.end_acc), [0.0; 3]],
    )
}

/// Whether the boundary is at rest at both ends.
pub fn boundary_at_rest(b: &Boundary) -> bool {
    *b == Boundary::default()
}

/// Solves the UQP at given durations. Yaw coefficients are zero.
pub fn solve(
    waypoints: &[Vec3],
    durations: &[f64],
    boundary: &Boundary,
    dwell: &[usize],
    solver: Solver,
) -> Result<MinSnap, TrajError> {
    let dwell = check_problem(waypoints, durations, dwell)?;
    let (start, end) = boundary_ends(boundary);
    for (name, v) in [("boundary", start), ("boundary", end)] {
        if !v.iter().flatten().all(|c| c.is_finite()) {
            return Err(TrajError::BadParameter {
                name,
                detail: "non-finite boundary velocity or acceleration".into(),
            });
        }
    }
    let pos: Vec<[f64; 3]> = waypoints.iter().map(|w| [w.x, w.y, w.z]).collect();
    let ends = Ends {
        start,
        end,
        dwell: &dwell,
    };
    match solver {
        Solver::Banded => {
            let mut ws = Banded::<3>::new();
            let mut out = Vec::with_capacity(durations.len());
            let cost = solve_banded_into(&mut ws, &pos, durations, &ends, &mut out)?;
            Ok(MinSnap {
                trajectory: Trajectory { segments: out },
                cost,
            })
        }
        Solver::Dense => dense(&pos, durations, &ends),
    }
}

/// The banded solve into reusable buffers: `out` is cleared and filled with the segments (yaw zero).
/// Returns the snap cost.
pub fn solve_banded_into(
    ws: &mut Banded<3>,
    pos: &[[f64; 3]],
    durations: &[f64],
    ends: &Ends<'_, 3>,
    out: &mut Vec<Segment>,
) -> Result<f64, TrajError> {
    let bs = basis();
    let m = durations.len();
    // Overwritten in place below; only (re)initialised when the length changes.
    if out.len() != m {
        out.clear();
        out.resize(
            m,
            Segment {
                duration_s: 0.0,
                coeffs: Coeffs {
                    x: [0.0; NCOEF],
                    y: [0.0; NCOEF],
                    z: [0.0; NCOEF],
                    yaw: [0.0; NCOEF],
                },
            },
        );
    }
    let mut cost = 0.0;
    ws.solve_with(pos, durations, ends, |i, h| {
        let t = durations[i];
        let tp7 = powers(t)[0];
        cost += (quad8(&bs.k, &h[0]) + quad8(&bs.k, &h[1]) + quad8(&bs.k, &h[2])) * tp7;
        let s = &mut out[i];
        s.duration_s = t;
        s.coeffs.x = hermite_to_poly(bs, &h[0], t, pos[i][0]);
        s.coeffs.y = hermite_to_poly(bs, &h[1], t, pos[i][1]);
        s.coeffs.z = hermite_to_poly(bs, &h[2], t, pos[i][2]);
        s.coeffs.yaw = [0.0; NCOEF];
    })?;
    Ok(cost)
}

/// The optimal cost J*(T) and its gradient dJ*/dT_i (envelope theorem: the partial derivative of
/// each segment's cost at the optimal joint derivatives). Inputs must already be validated.
pub fn cost_and_gradient<const D: usize>(
    ws: &mut Banded<D>,
    pos: &[[f64; D]],
    durations: &[f64],
    ends: &Ends<'_, D>,
    grad: &mut Vec<f64>,
) -> Result<f64, TrajError> {
    let bs = basis();
    grad.clear();
    grad.resize(durations.len(), 0.0);
    let mut cost = 0.0;
    ws.solve_with(pos, durations, ends, |i, h| {
        let t = durations[i];
        let tp7 = powers(t)[0];
        let (mut c, mut g) = (0.0, 0.0);
        for hx in h {
            c += quad8(&bs.k, hx);
            g += quad8(&bs.dk, hx);
        }
        cost += c * tp7;
        // d/dT [T^-7 S(T) K S(T)] with h = S d: sum K_rc (s_r + s_c - 7) T^(s_r+s_c-8) d_r d_c.
        grad[i] = g * tp7 / t;
    })?;
    Ok(cost)
}

/// The paper's substitution, literally, with dense matrices: per segment A_i maps the coefficients
/// to the endpoint derivatives in physical time, R = C^T A^-T Q A^-1 C over all joint derivatives,
/// d_P* = -R_PP^-1 R_FP^T d_F. O(M^3); tests and benchmark only.
fn dense(pos: &[[f64; 3]], durations: &[f64], ends: &Ends<'_, 3>) -> Result<MinSnap, TrajError> {
    use nalgebra::{DMatrix, SMatrix};
    let m = durations.len();
    let nd = 4 * (m + 1);
    // Index of joint derivative (joint j, order r) in d: 4 j + r.
    let free = |j: usize| j != 0 && j != m && ends.dwell.binary_search(&j).is_err();
    let mut pidx = vec![usize::MAX; nd];
    let mut fidx = vec![usize::MAX; nd];
    let (mut np, mut nf) = (0, 0);
    for j in 0..=m {
        for r in 0..4 {
            if r > 0 && free(j) {
                pidx[4 * j + r] = np;
                np += 1;
            } else {
                fidx[4 * j + r] = nf;
                nf += 1;
            }
        }
    }
    let mut rpp = DMatrix::<f64>::zeros(np, np);
    let mut rfp = DMatrix::<f64>::zeros(nf, np);
    let mut ainvs = Vec::with_capacity(m);
    let mut qs = Vec::with_capacity(m);
    for &t in durations {
        let mut a = SMatrix::<f64, 8, 8>::zeros();
        let mut q = SMatrix::<f64, 8, 8>::zeros();
        for r in 0..4 {
            a[(r, r)] = falling(r, r);
            for k in r..NCOEF {
                a[(4 + r, k)] = falling(k, r) * t.powi((k - r) as i32);
            }
        }
        for i in 4..NCOEF {
            for j in 4..NCOEF {
                let e = (i + j - 7) as i32;
                q[(i, j)] = falling(i, 4) * falling(j, 4) * t.powi(e) / e as f64;
            }
        }
        let ainv = a.try_inverse().ok_or_else(|| TrajError::Solver {
            detail: "singular endpoint map".into(),
        })?;
        ainvs.push(ainv);
        qs.push(q);
    }
    for (i, (ainv, q)) in ainvs.iter().zip(&qs).enumerate() {
        let r = ainv.transpose() * q * ainv;
        // C selects [d_i; d_{i+1}] = d[4 i .. 4 i + 8].
        for a in 0..8 {
            let ga = 4 * i + a;
            for b in 0..8 {
                let gb = 4 * i + b;
                if pidx[gb] != usize::MAX {
                    if pidx[ga] != usize::MAX {
                        rpp[(pidx[ga], pidx[gb])] += r[(a, b)];
                    } else {
                        rfp[(fidx[ga], pidx[gb])] += r[(a, b)];
                    }
                }
            }
        }
    }
    // d_F per axis.
    let mut df = DMatrix::<f64>::zeros(nf, 3);
    for j in 0..=m {
        for r in 0..4 {
            let f = fidx[4 * j + r];
            if f == usize::MAX {
                continue;
            }
            for ax in 0..3 {
                df[(f, ax)] = match r {
                    0 => pos[j][ax],
                    _ if j == 0 => ends.start[r - 1][ax],
                    _ if j == m => ends.end[r - 1][ax],
                    _ => 0.0,
                };
            }
        }
    }
    let dp = if np > 0 {
        let chol = rpp.cholesky().ok_or_else(|| TrajError::Solver {
            detail: "R_PP is not positive definite".into(),
        })?;
        let rhs = -(rfp.transpose() * &df);
        chol.solve(&rhs)
    } else {
        DMatrix::<f64>::zeros(0, 3)
    };
    let get = |g: usize, ax: usize| {
        if pidx[g] != usize::MAX {
            dp[(pidx[g], ax)]
        } else {
            df[(fidx[g], ax)]
        }
    };
    let mut segments = Vec::with_capacity(m);
    let mut cost = 0.0;
    for (i, (ainv, q)) in ainvs.iter().zip(&qs).enumerate() {
        let mut c = [[0.0; NCOEF]; 3];
        for (ax, cax) in c.iter_mut().enumerate() {
            let mut d = nalgebra::SVector::<f64, 8>::zeros();
            for a in 0..8 {
                d[a] = get(4 * i + a, ax);
            }
            let p = ainv * d;
            cost += (p.transpose() * q * p)[(0, 0)];
            for k in 0..NCOEF {
                cax[k] = p[k];
            }
        }
        segments.push(Segment {
            duration_s: durations[i],
            coeffs: Coeffs {
                x: c[0],
                y: c[1],
                z: c[2],
                yaw: [0.0; NCOEF],
            },
        });
    }
    Ok(MinSnap {
        trajectory: Trajectory { segments },
        cost,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    pub(crate) fn random_case(m: usize, seed: u64) -> (Vec<Vec3>, Vec<f64>) {
        let mut rng = SplitMix64::new(seed);
        let mut p = Vec3::zeros();
        let mut w = vec![p];
        for _ in 0..m {
            p += Vec3::new(
                rng.uniform(-10.0, 10.0),
                rng.uniform(-10.0, 10.0),
                rng.uniform(-3.0, 3.0),
            );
            w.push(p);
        }
        let t = (0..m).map(|_| rng.uniform(0.5, 3.0)).collect();
        (w, t)
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / a.abs().max(b.abs()).max(1e-300)
    }

    #[test]
    fn two_waypoints_rest_to_rest_is_the_closed_form() {
        let a = Vec3::new(1.0, -2.0, 3.0);
        let b = Vec3::new(4.0, 2.0, 3.5);
        let t = 2.5;
        for solver in [Solver::Banded, Solver::Dense] {
            let ms = solve(&[a, b], &[t], &Boundary::default(), &[], solver).unwrap();
            let s = &ms.trajectory.segments[0];
            for i in 0..=20 {
                let tau = i as f64 / 20.0;
                let shape = 35.0 * tau.powi(4) - 84.0 * tau.powi(5) + 70.0 * tau.powi(6)
                    - 20.0 * tau.powi(7);
                let want = a + (b - a) * shape;
                assert!((s.eval(tau * t, 0) - want).norm() < 1e-12, "{solver:?}");
            }
            // integral of (840 (35 - 84*... )'''' )^2: the closed-form cost is 100800 |b-a|^2 / T^7.
            let want = 100_800.0 * (b - a).norm_squared() / t.powi(7);
            assert!(rel(ms.cost, want) < 1e-10, "{} {want}", ms.cost);
            assert!(rel(snap_cost(&ms.trajectory), want) < 1e-10);
        }
    }

    #[test]
    fn continuous_through_the_waypoints() {
        for seed in 0..5 {
            let (w, t) = random_case(25, seed);
            let ms = solve(&w, &t, &Boundary::default(), &[], Solver::Banded).unwrap();
            let tr = &ms.trajectory;
            for k in 0..=4 {
                assert!(
                    tr.continuity_jump(k) < 1e-9,
                    "order {k}: {}",
                    tr.continuity_jump(k)
                );
            }
            // The optimum is C6 at free joints (looser: higher derivatives are larger).
            for k in 5..=6 {
                assert!(
                    tr.continuity_jump(k) < 1e-7,
                    "order {k}: {}",
                    tr.continuity_jump(k)
                );
            }
            for (p, q) in tr.joints().iter().zip(&w) {
                assert!((p - q).norm() < 1e-9);
            }
            let s = &tr.segments[0];
            let e = tr.segments.last().unwrap();
            for k in 1..=3 {
                assert!(s.eval(0.0, k).norm() < 1e-9 && e.eval(e.duration_s, k).norm() < 1e-9);
            }
            assert!(rel(ms.cost, snap_cost(tr)) < 1e-9);
        }
    }

    #[test]
    fn banded_matches_dense() {
        let mut rng = SplitMix64::new(99);
        for case in 0..12 {
            let m = 1 + (rng.next_u64() % 40) as usize;
            let (w, t) = random_case(m, 1000 + case);
            let dwell: Vec<usize> = (1..m).filter(|_| rng.next_f64() < 0.15).collect();
            let boundary = Boundary {
                start_vel: Vec3::new(1.0, -0.5, 0.2),
                start_acc: Vec3::new(0.1, 0.3, 0.0),
                end_vel: Vec3::new(-0.4, 0.0, 0.1),
                end_acc: Vec3::zeros(),
            };
            let b = if case % 2 == 0 {
                boundary
            } else {
                Boundary::default()
            };
            let x = solve(&w, &t, &b, &dwell, Solver::Banded).unwrap();
            let y = solve(&w, &t, &b, &dwell, Solver::Dense).unwrap();
            assert!(
                rel(x.cost, y.cost) < 1e-8,
                "m {m}: {} vs {}",
                x.cost,
                y.cost
            );
            for (s, d) in x.trajectory.segments.iter().zip(&y.trajectory.segments) {
                for (cs, cd) in [
                    (&s.coeffs.x, &d.coeffs.x),
                    (&s.coeffs.y, &d.coeffs.y),
                    (&s.coeffs.z, &d.coeffs.z),
                ] {
                    // Compare in normalised time, relative to the segment's coefficient scale.
                    let us = unit_coeffs(cs, s.duration_s);
                    let ud = unit_coeffs(cd, s.duration_s);
                    let scale = us.iter().fold(1.0f64, |a, v| a.max(v.abs()));
                    for k in 0..NCOEF {
                        assert!((us[k] - ud[k]).abs() < 1e-8 * scale, "m {m} k {k}");
                    }
                }
            }
        }
    }

    #[test]
    fn feasible_perturbations_only_raise_the_cost() {
        let (w, t) = random_case(12, 7);
        let ms = solve(&w, &t, &Boundary::default(), &[], Solver::Banded).unwrap();
        let pos: Vec<[f64; 3]> = w.iter().map(|p| [p.x, p.y, p.z]).collect();
        let mut ws = Banded::<3>::new();
        let ends = Ends {
            start: [[0.0; 3]; 3],
            end: [[0.0; 3]; 3],
            dwell: &[],
        };
        ws.solve(&pos, &t, &ends).unwrap();
        let mut rng = SplitMix64::new(3);
        let bs = basis();
        for trial in 0..50 {
            let mut p = ws.clone();
            let scale = 10f64.powi(-(trial % 6));
            for j in 1..t.len() {
                for r in 0..3 {
                    for ax in 0..3 {
                        p.x[j][r][ax] += scale * rng.normal();
                    }
                }
            }
            let mut cost = 0.0;
            for i in 0..t.len() {
                let h = p.hermite(&pos, &t, i);
                cost += h.iter().map(|hx| quad8(&bs.k, hx)).sum::<f64>() * t[i].powi(-7);
            }
            assert!(cost >= ms.cost * (1.0 - 1e-12), "{cost} < {}", ms.cost);
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let (w, t) = random_case(8, 11);
        let pos: Vec<[f64; 3]> = w.iter().map(|p| [p.x, p.y, p.z]).collect();
        let dwell = [3usize];
        let ends = Ends {
            start: [[0.5, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0; 3]],
            end: [[0.0; 3]; 3],
            dwell: &dwell,
        };
        let mut ws = Banded::<3>::new();
        let mut g = Vec::new();
        cost_and_gradient(&mut ws, &pos, &t, &ends, &mut g).unwrap();
        let mut scratch = Vec::new();
        for i in 0..t.len() {
            let h = 1e-6 * t[i];
            let mut tp = t.clone();
            tp[i] += h;
            let jp = cost_and_gradient(&mut ws, &pos, &tp, &ends, &mut scratch).unwrap();
            tp[i] -= 2.0 * h;
            let jm = cost_and_gradient(&mut ws, &pos, &tp, &ends, &mut scratch).unwrap();
            let fd = (jp - jm) / (2.0 * h);
            assert!(rel(fd, g[i]) < 1e-5, "segment {i}: fd {fd} vs {}", g[i]);
        }
    }

    #[test]
    fn dwell_points_are_at_rest() {
        let (w, t) = random_case(10, 5);
        let ms = solve(&w, &t, &Boundary::default(), &[2, 7, 7], Solver::Banded).unwrap();
        let tr = &ms.trajectory;
        for &j in &[2usize, 7] {
            for k in 1..=3 {
                assert!(tr.segments[j].eval(0.0, k).norm() < 1e-9);
                let s = &tr.segments[j - 1];
                assert!(s.eval(s.duration_s, k).norm() < 1e-9);
            }
        }
        assert!(tr.continuity_jump(3) < 1e-9);
    }

    #[test]
    fn boundary_velocity_and_acceleration_are_met() {
        let (w, t) = random_case(6, 8);
        let b = Boundary {
            start_vel: Vec3::new(1.0, 2.0, 0.0),
            start_acc: Vec3::new(0.0, 0.0, -1.0),
            end_vel: Vec3::new(0.0, -1.0, 0.5),
            end_acc: Vec3::new(0.2, 0.0, 0.0),
        };
        let tr = solve(&w, &t, &b, &[], Solver::Banded).unwrap().trajectory;
        let (s, e) = (&tr.segments[0], tr.segments.last().unwrap());
        assert!((s.eval(0.0, 1) - b.start_vel).norm() < 1e-12);
        assert!((s.eval(0.0, 2) - b.start_acc).norm() < 1e-12);
        assert!(s.eval(0.0, 3).norm() < 1e-12);
        assert!((e.eval(e.duration_s, 1) - b.end_vel).norm() < 1e-9);
        assert!((e.eval(e.duration_s, 2) - b.end_acc).norm() < 1e-9);
        assert!(e.eval(e.duration_s, 3).norm() < 1e-9);
    }

    #[test]
    fn typed_errors() {
        let (w, t) = random_case(3, 1);
        let b = Boundary::default();
        let e =
            |w: &[Vec3], t: &[f64], d: &[usize]| solve(w, t, &b, d, Solver::Banded).unwrap_err();
        assert_eq!(e(&w[..1], &[], &[]), TrajError::TooFewWaypoints { got: 1 });
        assert!(matches!(
            e(&w, &t[..2], &[]),
            TrajError::LengthMismatch { .. }
        ));
        let mut bad = w.clone();
        bad[2].y = f64::NAN;
        assert_eq!(e(&bad, &t, &[]), TrajError::NonFinite { index: 2 });
        for v in [0.0, -1.0, f64::INFINITY, f64::NAN] {
            let mut tt = t.clone();
            tt[1] = v;
            assert!(matches!(
                e(&w, &tt, &[]),
                TrajError::BadDuration { index: 1, .. }
            ));
        }
        assert!(matches!(e(&w, &t, &[0]), TrajError::BadParameter { .. }));
        assert!(matches!(e(&w, &t, &[3]), TrajError::BadParameter { .. }));
    }
}
