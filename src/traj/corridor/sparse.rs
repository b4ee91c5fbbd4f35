//! Sparse rows under construction ([`Rows`]: triplets and right-hand sides) and the CSC helpers the
//! QP needs: building the matrix from row-ordered triplets, b - A y, and a subset of the rows.

#![allow(clippy::needless_range_loop)] // index-heavy assembly reads best with indices

use super::layout::{NI, var};
use crate::traj::poly::{DEGREE, NCOEF};
use clarabel::algebra::CscMatrix;

/// Rows of a sparse system under construction (triplets + right-hand side).
#[derive(Default)]
pub struct Rows {
    pub i: Vec<usize>,
    pub j: Vec<usize>,
    pub v: Vec<f64>,
    pub b: Vec<f64>,
}

impl Rows {
    /// Adds the row sum_m coef[m] x_{seg,axis,m} (+ other parts) = / <= rhs. Terms on the fixed
    /// control points (m = 0 is 0, m = 7 is `last`) move to the right-hand side.
    pub fn push_ctrl(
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

    pub fn next_row(&self) -> usize {
        self.b.len()
    }

    /// Adds the terms of a row over the control points 0 and 7 of `seg` that are free joints
    /// (`jv`, see [`joint_vars`](super::layout::joint_vars)); the fixed ones are in
    /// [`Rows::push_ctrl`]'s right-hand side.
    pub fn push_joints(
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

    /// Adds the row `sign` x_col <= `bound` over one variable.
    pub fn push_single(&mut self, col: usize, sign: f64, bound: f64) {
        let row = self.next_row();
        self.i.push(row);
        self.j.push(col);
        self.v.push(sign);
        self.b.push(bound);
    }

    /// Sums repeated (row, column) entries (a free joint is the last control point of one piece and
    /// the first of the next, so a continuity row names it twice) and leaves the triplets in
    /// ascending (row, column) order.
    pub fn merge_duplicates(&mut self) {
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

/// b - A y.
pub fn row_slack(a: &CscMatrix<f64>, b: &[f64], y: &[f64]) -> Vec<f64> {
    let mut s = b.to_vec();
    for (c, &yc) in y.iter().enumerate().take(a.n) {
        for k in a.colptr[c]..a.colptr[c + 1] {
            s[a.rowval[k]] -= a.nzval[k] * yc;
        }
    }
    s
}

/// The rows of A (and b) where `keep` is true, in their order.
pub fn select_rows(a: &CscMatrix<f64>, b: &[f64], keep: &[bool]) -> (CscMatrix<f64>, Vec<f64>) {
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
/// all the triplets. Triplets out of that order fall back to `new_from_triplets`.
pub fn csc_from_row_ordered(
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
