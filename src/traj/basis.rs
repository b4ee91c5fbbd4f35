//! Constant matrices on the unit interval tau in [0, 1], computed once.
//!
//! Everything the optimizers build is expressed in normalised time tau = t / T and scaled back with
//! powers of T, so no raw-time cost matrix (whose entries span ~T^7) is ever formed.

#![allow(clippy::needless_range_loop)] // index-heavy small linear algebra reads best with indices

use super::bernstein::binom;
use super::poly::{NCOEF, falling};
use std::sync::OnceLock;

/// An 8x8 matrix, row-major.
pub type M8 = [[f64; NCOEF]; NCOEF];

/// The constant unit-interval matrices.
#[derive(Debug)]
pub struct Basis {
    /// Snap Gram matrix in power form: Q[i][j] = integral_0^1 (tau^i)'''' (tau^j)'''' dtau.
    pub q: M8,
    /// Hermite map: power coefficients = H * [f(0), f'(0), f''(0), f'''(0), f(1), ..., f'''(1)].
    pub h: M8,
    /// K = H^T Q H: the snap cost of a segment in terms of its tau-endpoint derivatives.
    pub k: M8,
    /// dK[r][c] = K[r][c] * (s_r + s_c - 7), s = derivative order of r, c: d/dT of T^-7 S K S.
    pub dk: M8,
    /// Bernstein to power: power coefficients = B * control values (degree 7, unit interval).
    pub b: M8,
    /// Q_b = B^T Q B: snap cost in terms of the control values.
    pub qb: M8,
}

fn mat_mul(a: &M8, b: &M8) -> M8 {
    let mut r = [[0.0; NCOEF]; NCOEF];
    for i in 0..NCOEF {
        for j in 0..NCOEF {
            r[i][j] = (0..NCOEF).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

fn transpose(a: &M8) -> M8 {
    let mut r = [[0.0; NCOEF]; NCOEF];
    for i in 0..NCOEF {
        for j in 0..NCOEF {
            r[i][j] = a[j][i];
        }
    }
    r
}

fn build() -> Basis {
    let n = NCOEF;
    let mut q = [[0.0; NCOEF]; NCOEF];
    for i in 4..n {
        for j in 4..n {
            q[i][j] = falling(i, 4) * falling(j, 4) / (i + j - 7) as f64;
        }
    }
    // Endpoint-derivative map of the monomials on [0, 1].
    let mut a = nalgebra::SMatrix::<f64, 8, 8>::zeros();
    for r in 0..4 {
        a[(r, r)] = falling(r, r);
        for k in r..n {
            a[(4 + r, k)] = falling(k, r);
        }
    }
    let hinv = a.try_inverse().expect("the Hermite map is invertible");
    let mut h = [[0.0; NCOEF]; NCOEF];
    for i in 0..n {
        for j in 0..n {
            h[i][j] = hinv[(i, j)];
        }
    }
    let k = mat_mul(&transpose(&h), &mat_mul(&q, &h));
    let mut dk = k;
    for (r, row) in dk.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v *= (r % 4 + c % 4) as f64 - 7.0;
        }
    }
    let deg = n - 1;
    let mut b = [[0.0; NCOEF]; NCOEF];
    for j in 0..n {
        for kk in j..n {
            let sign = if (kk - j) % 2 == 0 { 1.0 } else { -1.0 };
            b[kk][j] = binom(deg, j) * binom(deg - j, kk - j) * sign;
        }
    }
    let qb = mat_mul(&transpose(&b), &mat_mul(&q, &b));
    Basis { q, h, k, dk, b, qb }
}

/// The shared constant matrices.
pub fn basis() -> &'static Basis {
    static B: OnceLock<Basis> = OnceLock::new();
    B.get_or_init(build)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_reproduces_endpoint_derivatives() {
        let bs = basis();
        for col in 0..8 {
            let c: Vec<f64> = (0..8).map(|i| bs.h[i][col]).collect();
            for r in 0..4 {
                let at0 = c[r] * falling(r, r);
                let at1: f64 = (r..8).map(|k| c[k] * falling(k, r)).sum();
                let want0 = if col == r { 1.0 } else { 0.0 };
                let want1 = if col == 4 + r { 1.0 } else { 0.0 };
                assert!((at0 - want0).abs() < 1e-10 && (at1 - want1).abs() < 1e-10);
            }
        }
    }

    #[test]
    fn bernstein_map_inverts_power_to_bernstein() {
        let bs = basis();
        let ctrl = [0.3, -1.0, 2.0, 0.5, 4.0, -2.0, 1.0, 0.7];
        let pow: Vec<f64> = (0..8)
            .map(|i| (0..8).map(|j| bs.b[i][j] * ctrl[j]).sum())
            .collect();
        let back = super::super::bernstein::power_to_bernstein(&pow);
        for j in 0..8 {
            assert!((back[j] - ctrl[j]).abs() < 1e-10);
        }
    }
}
