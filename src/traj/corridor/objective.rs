//! The QP's objective 1/2 y^T P y + q^T y over the offsets y = x - xref: per piece the weighted
//! cost matrix over its control values, divided by a reference cost so that the solver's
//! tolerances are relative, plus the terms of the free joints.

#![allow(clippy::needless_range_loop)] // index-heavy assembly reads best with indices

use super::layout::{NI, var};
use super::problem::{SNAP, Setup};
use super::sparse::csc_from_row_ordered;
use crate::traj::basis::basis;
use crate::traj::poly::{DEGREE, NCOEF};
use clarabel::algebra::CscMatrix;

type M8 = [[f64; NCOEF]; NCOEF];

/// P (upper triangle) and q of the shifted objective.
pub struct Cost {
    pub p: CscMatrix<f64>,
    pub q: Vec<f64>,
}

/// Per segment, the cost matrix over its control values, sum_r w_r T^(1 - 2r) Q_r (empty for
/// minimum snap, which uses T^-7 Q_b directly).
fn segment_matrices(s: &Setup) -> Vec<M8> {
    let weights = &s.problem.weights;
    if *weights == SNAP {
        return Vec::new();
    }
    let bs = basis();
    s.problem
        .durations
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
}

/// The reference cost the objective is divided by: for minimum snap the UQP optimum's cost,
/// otherwise the weighted cost of that same UQP optimum (1 if that is not positive).
fn reference_cost(s: &Setup, seg_q: &[M8]) -> f64 {
    if s.problem.weights == SNAP {
        return s.uqp_cost;
    }
    let mut j = 0.0;
    for i in 0..s.m {
        for a in 0..3 {
            let mut b = [0.0; NCOEF];
            for mm in 1..=NI {
                b[mm] = s.xref[var(i, a, mm)];
            }
            b[DEGREE] = s.rel[i][a];
            for r in 0..NCOEF {
                for c in 0..NCOEF {
                    j += b[r] * seg_q[i][r][c] * b[c];
                }
            }
        }
    }
    if j.is_finite() && j > 1e-12 { j } else { 1.0 }
}

/// Piece i's scale and cost matrix.
struct PieceCost<'a> {
    snap: bool,
    durations: &'a [f64],
    jref: f64,
    qb: &'a M8,
    seg_q: &'a [M8],
}

impl PieceCost<'_> {
    /// Minimum snap keeps its own arithmetic, T^-7 Q_b / jref; other weights 1 / jref times their
    /// summed matrix.
    fn at(&self, i: usize) -> (f64, &M8) {
        if self.snap {
            (self.durations[i].powi(-7) / self.jref, self.qb)
        } else {
            (1.0 / self.jref, &self.seg_q[i])
        }
    }
}

/// The objective: P's upper triangle over the inner control points, then the free joints' terms,
/// and q shifted to the offsets from xref.
pub fn objective(s: &Setup) -> Cost {
    let bs = basis();
    let durations = s.problem.durations;
    let snap = s.problem.weights == SNAP;
    let seg_q = segment_matrices(s);
    let jref = reference_cost(s, &seg_q);
    let scaled = PieceCost {
        snap,
        durations,
        jref,
        qb: &bs.qb,
        seg_q: &seg_q,
    };
    let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    let mut q = vec![0.0; s.layout.nvar];
    for i in 0..s.m {
        let (w, qs) = scaled.at(i);
        for a in 0..3 {
            for r in 1..=NI {
                for c in r..=NI {
                    pi.push(var(i, a, r));
                    pj.push(var(i, a, c));
                    pv.push(2.0 * w * qs[r][c]);
                }
                q[var(i, a, r)] += 2.0 * w * qs[r][DEGREE] * s.rel[i][a];
            }
        }
    }
    if s.layout.n_joint_vars > 0 {
        for ((r, c), v) in joint_terms(s, &scaled, &mut q) {
            pi.push(r);
            pj.push(c);
            pv.push(v);
        }
    }
    // Shift to y = x - xref: q <- q + P xref (P symmetric; the triplets hold its upper triangle).
    for ((&r, &c), &v) in pi.iter().zip(&pj).zip(&pv) {
        q[r] += v * s.xref[c];
        if r != c {
            q[c] += v * s.xref[r];
        }
    }
    let nvar = s.layout.nvar;
    Cost {
        p: csc_from_row_ordered(nvar, nvar, pi, pj, pv),
        q,
    }
}

/// Free joints: a joint is control point 7 of one piece and 0 of the next. Their entries of P
/// (upper triangle: a joint's variables come after every inner one), summed per entry, in
/// (row, column) order; their linear terms go into `q`.
fn joint_terms(
    s: &Setup,
    scaled: &PieceCost,
    q: &mut [f64],
) -> std::collections::BTreeMap<(usize, usize), f64> {
    let jv = &s.layout.jv;
    let mut extra: std::collections::BTreeMap<(usize, usize), f64> = Default::default();
    for i in 0..s.m {
        let (w, qs) = scaled.at(i);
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
                q[u] += 2.0 * w * qs[e][DEGREE] * s.rel[i][a];
            }
            if let [(e0, u0), (e1, u1)] = ends[..] {
                *extra.entry((u0.min(u1), u0.max(u1))).or_default() += 2.0 * w * qs[e0][e1];
            }
        }
    }
    extra
}
