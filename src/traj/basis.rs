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
    /// `qb_order[r]` = B^T Q_r B with Q_r[i][j] = integral_0^1 (tau^i)^(r) (tau^j)^(r) dtau: the cost
    /// of the r-th derivative (r = 0..4) in terms of the control values (`qb_order[4]` is `qb`).
    pub qb_order: [M8; 5],
}

/// An exact rational (small numbers only: the 8x8 unit-interval matrices).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Q128 {
    n: i128,
    d: i128,
}

fn gcd(a: i128, b: i128) -> i128 {
    let (mut a, mut b) = (a.abs(), b.abs());
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a.max(1)
}

impl Q128 {
    fn new(n: i128, d: i128) -> Self {
        let g = gcd(n, d) * d.signum();
        Self { n: n / g, d: d / g }
    }
    fn int(n: i128) -> Self {
        Self { n, d: 1 }
    }
    fn add(self, o: Self) -> Self {
        Self::new(self.n * o.d + o.n * self.d, self.d * o.d)
    }
    fn sub(self, o: Self) -> Self {
        self.add(Self::new(-o.n, o.d))
    }
    fn mul(self, o: Self) -> Self {
        Self::new(self.n * o.n, self.d * o.d)
    }
    fn div(self, o: Self) -> Self {
        Self::new(self.n * o.d, self.d * o.n)
    }
    fn f64(self) -> f64 {
        self.n as f64 / self.d as f64
    }
}

type QM = [[Q128; NCOEF]; NCOEF];

fn q_zero() -> QM {
    [[Q128::int(0); NCOEF]; NCOEF]
}

fn q_mul(a: &QM, b: &QM) -> QM {
    let mut r = q_zero();
    for i in 0..NCOEF {
        for j in 0..NCOEF {
            let mut acc = Q128::int(0);
            for k in 0..NCOEF {
                acc = acc.add(a[i][k].mul(b[k][j]));
            }
            r[i][j] = acc;
        }
    }
    r
}

fn q_transpose(a: &QM) -> QM {
    let mut r = q_zero();
    for i in 0..NCOEF {
        for j in 0..NCOEF {
            r[i][j] = a[j][i];
        }
    }
    r
}

/// Gauss-Jordan inverse in exact arithmetic (the matrix is invertible by construction).
fn q_inverse(a: &QM) -> QM {
    let mut m = *a;
    let mut inv = q_zero();
    for (i, row) in inv.iter_mut().enumerate() {
        row[i] = Q128::int(1);
    }
    for col in 0..NCOEF {
        let piv = (col..NCOEF)
            .find(|&r| m[r][col].n != 0)
            .expect("the Hermite map is invertible");
        m.swap(col, piv);
        inv.swap(col, piv);
        let p = m[col][col];
        for j in 0..NCOEF {
            m[col][j] = m[col][j].div(p);
            inv[col][j] = inv[col][j].div(p);
        }
        for r in 0..NCOEF {
            if r != col && m[r][col].n != 0 {
                let f = m[r][col];
                for j in 0..NCOEF {
                    m[r][j] = m[r][j].sub(f.mul(m[col][j]));
                    inv[r][j] = inv[r][j].sub(f.mul(inv[col][j]));
                }
            }
        }
    }
    inv
}

fn to_f64(a: &QM) -> M8 {
    let mut r = [[0.0; NCOEF]; NCOEF];
    for i in 0..NCOEF {
        for j in 0..NCOEF {
            r[i][j] = a[i][j].f64();
        }
    }
    r
}

/// Built in exact rational arithmetic and rounded once: K = H^T Q H suffers heavy cancellation in
/// floating point (entries of H^T Q H reach 1e9 for results of 1e3), which would show up as
/// snap jumps at the joints of the optimum.
fn build() -> Basis {
    let n = NCOEF;
    let fall = |i: usize, k: usize| falling(i, k) as i128;
    let mut qq = q_zero();
    for i in 4..n {
        for j in 4..n {
            qq[i][j] = Q128::new(fall(i, 4) * fall(j, 4), (i + j - 7) as i128);
        }
    }
    // Endpoint-derivative map of the monomials on [0, 1].
    let mut a = q_zero();
    for r in 0..4 {
        a[r][r] = Q128::int(fall(r, r));
        for k in r..n {
            a[4 + r][k] = Q128::int(fall(k, r));
        }
    }
    let hq = q_inverse(&a);
    let kq = q_mul(&q_transpose(&hq), &q_mul(&qq, &hq));
    let q = to_f64(&qq);
    let h = to_f64(&hq);
    let k = to_f64(&kq);
    let mut dk = k;
    for (r, row) in dk.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v *= (r % 4 + c % 4) as f64 - 7.0;
        }
    }
    let deg = n - 1;
    let mut bq = q_zero();
    for j in 0..n {
        for kk in j..n {
            let sign = if (kk - j).is_multiple_of(2) { 1 } else { -1 };
            bq[kk][j] = Q128::int(sign * (binom(deg, j) * binom(deg - j, kk - j)) as i128);
        }
    }
    let b = to_f64(&bq);
    let qb = to_f64(&q_mul(&q_transpose(&bq), &q_mul(&qq, &bq)));
    let qb_order = [0, 1, 2, 3, 4].map(|r| {
        let mut qr = q_zero();
        for i in r..n {
            for j in r..n {
                qr[i][j] = Q128::new(fall(i, r) * fall(j, r), (i + j + 1 - 2 * r) as i128);
            }
        }
        to_f64(&q_mul(&q_transpose(&bq), &q_mul(&qr, &bq)))
    });
    Basis {
        q,
        h,
        k,
        dk,
        b,
        qb,
        qb_order,
    }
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
    fn the_order_four_cost_is_the_snap_cost_and_lower_orders_integrate_exactly() {
        let bs = basis();
        assert_eq!(bs.qb_order[4], bs.qb);
        // p(tau) = tau^2 (control values of tau^2 in degree 7: m (m - 1) / 42): integral of
        // p'' ^2 = 4, of p'^2 = 4 / 3, of p^2 = 1 / 5, and no jerk.
        let ctrl: Vec<f64> = (0..8).map(|m| (m * (m.max(1) - 1)) as f64 / 42.0).collect();
        let quad = |q: &M8| -> f64 {
            (0..8)
                .map(|i| (0..8).map(|j| ctrl[i] * q[i][j] * ctrl[j]).sum::<f64>())
                .sum()
        };
        for (r, want) in [(0, 0.2), (1, 4.0 / 3.0), (2, 4.0), (3, 0.0)] {
            assert!((quad(&bs.qb_order[r]) - want).abs() < 1e-10, "order {r}");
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
