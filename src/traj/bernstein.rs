//! Bernstein (Bezier) form of a polynomial on an interval, and the rigorous bounds it gives.
//!
//! On [0, 1] a degree-n polynomial is sum_j b_j B_{j,n}(tau). The curve lies in the convex hull of its
//! control values, so `min b_j <= f <= max b_j`; de Casteljau subdivision tightens this to any
//! tolerance. That is how the exact maxima of |v| and |a| are found without sampling, and how the
//! `exact` corridor bounds a whole segment.

/// Binomial coefficient as f64 (small n only).
pub fn binom(n: usize, k: usize) -> f64 {
    if k > n {
        return 0.0;
    }
    let k = k.min(n - k);
    let mut r = 1.0;
    for i in 0..k {
        r = r * (n - i) as f64 / (i + 1) as f64;
    }
    r
}

/// Power coefficients in local time t on [0, duration] -> power coefficients in tau = t / duration.
pub fn to_unit_time(c: &[f64], duration: f64) -> Vec<f64> {
    let mut s = 1.0;
    c.iter()
        .map(|&ck| {
            let v = ck * s;
            s *= duration;
            v
        })
        .collect()
}

/// Power coefficients on [0, 1] (ascending) -> Bernstein control values of the same degree.
/// b_j = sum_{k<=j} C(j,k)/C(n,k) a_k.
pub fn power_to_bernstein(a: &[f64]) -> Vec<f64> {
    let n = a.len().saturating_sub(1);
    (0..=n)
        .map(|j| (0..=j).map(|k| binom(j, k) / binom(n, k) * a[k]).sum())
        .collect()
}

/// The row of the linear map power -> Bernstein for control value j (degree n): b_j = row . a.
pub fn bernstein_row(n: usize, j: usize) -> Vec<f64> {
    (0..=n)
        .map(|k| {
            if k <= j {
                binom(j, k) / binom(n, k)
            } else {
                0.0
            }
        })
        .collect()
}

/// Splits Bernstein control values at tau = 1/2 into the left and right halves.
pub fn subdivide_half(b: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = b.len();
    let mut work = b.to_vec();
    let mut left = Vec::with_capacity(n);
    let mut right = vec![0.0; n];
    for r in 0..n {
        left.push(work[0]);
        right[n - 1 - r] = work[n - 1 - r];
        for i in 0..n - 1 - r {
            work[i] = 0.5 * (work[i] + work[i + 1]);
        }
    }
    (left, right)
}

/// Multiplies two polynomials in power form.
pub fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    if a.is_empty() || b.is_empty() {
        return Vec::new();
    }
    let mut r = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            r[i + j] += x * y;
        }
    }
    r
}

/// A proven enclosure of the maximum of a polynomial over an interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MaxBound {
    /// A value the polynomial attains (at `at`, in the polynomial's own time unit).
    pub lower: f64,
    /// A value the polynomial provably never exceeds on the interval.
    pub upper: f64,
    /// Where `lower` is attained.
    pub at: f64,
}

/// Maximum of the power-form polynomial `c` over t in [0, duration], by Bernstein branch and bound.
/// Stops when `upper - lower <= rel_tol * max(1, |lower|)`.
#[allow(clippy::needless_range_loop)] // de Casteljau reads best with indices
pub fn max_on_interval(c: &[f64], duration: f64, rel_tol: f64) -> MaxBound {
    let unit = to_unit_time(c, duration);
    let b0 = power_to_bernstein(&unit);
    let n = b0.len();
    if n == 0 {
        return MaxBound {
            lower: 0.0,
            upper: 0.0,
            at: 0.0,
        };
    }
    let eval_unit = |tau: f64| unit.iter().rev().fold(0.0, |acc, &k| acc * tau + k);
    // (upper bound, lo, hi, offset of the control values in `arena`) on a max-heap by upper bound.
    // The control values of every piece live in one growing arena rather than a `Vec` each, so a
    // subdivision allocates nothing.
    struct Item(f64, f64, f64, usize);
    impl PartialEq for Item {
        fn eq(&self, o: &Self) -> bool {
            self.0.total_cmp(&o.0).is_eq()
        }
    }
    impl Eq for Item {}
    impl PartialOrd for Item {
        fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for Item {
        fn cmp(&self, o: &Self) -> std::cmp::Ordering {
            self.0.total_cmp(&o.0)
        }
    }
    let ub = |b: &[f64]| b.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let (mut best, mut best_at) = if b0[0] >= b0[n - 1] {
        (b0[0], 0.0)
    } else {
        (b0[n - 1], 1.0)
    };
    let mut heap = std::collections::BinaryHeap::new();
    heap.push(Item(ub(&b0), 0.0, 1.0, 0));
    let mut arena = b0;
    let mut work = vec![0.0; n];
    let mut upper = best;
    for _ in 0..20_000 {
        let Some(Item(u, lo, hi, off)) = heap.pop() else {
            break;
        };
        upper = u;
        if u - best <= rel_tol * best.abs().max(1.0) {
            break;
        }
        let mid = 0.5 * (lo + hi);
        let fm = eval_unit(mid);
        if fm > best {
            best = fm;
            best_at = mid;
        }
        // The halves at `l_off` and `l_off + n`, as `subdivide_half` computes them.
        work.copy_from_slice(&arena[off..off + n]);
        let l_off = arena.len();
        arena.resize(l_off + 2 * n, 0.0);
        {
            let (left, right) = arena[l_off..].split_at_mut(n);
            for r in 0..n {
                left[r] = work[0];
                right[n - 1 - r] = work[n - 1 - r];
                for i in 0..n - 1 - r {
                    work[i] = 0.5 * (work[i] + work[i + 1]);
                }
            }
        }
        let r_off = l_off + n;
        let (ul, ur) = (ub(&arena[l_off..r_off]), ub(&arena[r_off..r_off + n]));
        if ul > best {
            heap.push(Item(ul, lo, mid, l_off));
        }
        if ur > best {
            heap.push(Item(ur, mid, hi, r_off));
        } else if ul <= best {
            arena.truncate(l_off);
        }
        upper = heap.peek().map_or(best, |i| i.0.max(best));
    }
    MaxBound {
        lower: best,
        upper: upper.max(best),
        at: best_at * duration,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(c: &[f64], t: f64) -> f64 {
        c.iter().rev().fold(0.0, |acc, &k| acc * t + k)
    }

    #[test]
    fn bernstein_endpoints_and_hull() {
        let c = [1.0, -2.0, 0.5, 3.0, -1.0];
        let b = power_to_bernstein(&c);
        assert!((b[0] - eval(&c, 0.0)).abs() < 1e-12);
        assert!((b[4] - eval(&c, 1.0)).abs() < 1e-12);
        let (lo, hi) = b
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
        for i in 0..=1000 {
            let v = eval(&c, i as f64 / 1000.0);
            assert!(v >= lo - 1e-12 && v <= hi + 1e-12);
        }
    }

    #[test]
    fn subdivision_reproduces_halves() {
        let c = [0.3, 1.0, -4.0, 2.0, 0.7, -0.2];
        let b = power_to_bernstein(&c);
        let (l, r) = subdivide_half(&b);
        assert!((l[0] - eval(&c, 0.0)).abs() < 1e-12);
        assert!((l[5] - eval(&c, 0.5)).abs() < 1e-12);
        assert!((r[0] - eval(&c, 0.5)).abs() < 1e-12);
        assert!((r[5] - eval(&c, 1.0)).abs() < 1e-12);
    }

    #[test]
    fn max_matches_dense_scan() {
        // -(t-1.3)^2 + 2 on [0, 3]: max 2 at 1.3.
        let c = [2.0 - 1.69, 2.6, -1.0];
        let m = max_on_interval(&c, 3.0, 1e-12);
        assert!((m.lower - 2.0).abs() < 1e-9, "{m:?}");
        assert!(m.upper >= m.lower && m.upper - 2.0 < 1e-9);
        assert!((m.at - 1.3).abs() < 1e-3);
        let c = [0.1, -3.0, 4.0, 2.0, -5.0, 1.0, 0.3];
        let scan = (0..=200_000)
            .map(|i| eval(&c, 2.0 * i as f64 / 200_000.0))
            .fold(f64::MIN, f64::max);
        let m = max_on_interval(&c, 2.0, 1e-12);
        assert!(
            m.upper >= scan - 1e-9 && m.lower <= scan + 1e-9,
            "{m:?} vs {scan}"
        );
        assert!(m.upper - m.lower < 1e-9);
    }
}
