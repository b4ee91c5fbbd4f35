//! The piecewise polynomial trajectory: M segments of degree 7 in x, y, z and yaw, each in ascending
//! powers of its local time t in [0, duration_s]. This is also the wire form.

use super::bernstein::{MaxBound, max_on_interval, poly_mul};
use crate::math::Vec3;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Coefficients per segment and axis (degree 7).
pub const NCOEF: usize = 8;
/// Polynomial degree.
pub const DEGREE: usize = NCOEF - 1;

/// One axis of one segment: c0 + c1 t + ... + c7 t^7.
pub type Poly = [f64; NCOEF];

/// The coefficients of one segment, ascending powers of local time in seconds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Coeffs {
    #[schema(value_type = Vec<f64>, min_items = 8, max_items = 8)]
    pub x: Poly,
    #[schema(value_type = Vec<f64>, min_items = 8, max_items = 8)]
    pub y: Poly,
    #[schema(value_type = Vec<f64>, min_items = 8, max_items = 8)]
    pub z: Poly,
    #[schema(value_type = Vec<f64>, min_items = 8, max_items = 8)]
    pub yaw: Poly,
}

/// One polynomial piece.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    pub duration_s: f64,
    pub coeffs: Coeffs,
}

/// A piecewise-polynomial trajectory.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Trajectory {
    pub segments: Vec<Segment>,
}

/// Position and its derivatives, with yaw and its rates, at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FlatState {
    pub pos: Vec3,
    pub vel: Vec3,
    pub acc: Vec3,
    pub jerk: Vec3,
    pub snap: Vec3,
    pub yaw: f64,
    pub yaw_rate: f64,
    pub yaw_acc: f64,
}

/// The k-th derivative of `c` at `t` (Horner on the differentiated coefficients).
#[inline]
pub fn eval_poly(c: &Poly, t: f64, k: usize) -> f64 {
    if k > DEGREE {
        return 0.0;
    }
    let mut acc = 0.0;
    for i in (k..NCOEF).rev() {
        acc = acc * t + c[i] * falling(i, k);
    }
    acc
}

/// i (i-1) ... (i-k+1), the factor of t^(i-k) in the k-th derivative of t^i.
#[inline]
pub fn falling(i: usize, k: usize) -> f64 {
    let mut f = 1.0;
    for j in 0..k {
        f *= (i - j) as f64;
    }
    f
}

/// The coefficients of the k-th derivative (length NCOEF - k).
pub fn derivative(c: &Poly, k: usize) -> Vec<f64> {
    (k..NCOEF).map(|i| c[i] * falling(i, k)).collect()
}

impl Segment {
    /// The k-th derivative of the position at local time t.
    pub fn eval(&self, t: f64, k: usize) -> Vec3 {
        Vec3::new(
            eval_poly(&self.coeffs.x, t, k),
            eval_poly(&self.coeffs.y, t, k),
            eval_poly(&self.coeffs.z, t, k),
        )
    }

    pub fn yaw(&self, t: f64, k: usize) -> f64 {
        eval_poly(&self.coeffs.yaw, t, k)
    }

    pub fn state(&self, t: f64) -> FlatState {
        FlatState {
            pos: self.eval(t, 0),
            vel: self.eval(t, 1),
            acc: self.eval(t, 2),
            jerk: self.eval(t, 3),
            snap: self.eval(t, 4),
            yaw: self.yaw(t, 0),
            yaw_rate: self.yaw(t, 1),
            yaw_acc: self.yaw(t, 2),
        }
    }

    /// A proven enclosure of max |p^(k)(t)| over the segment (k = 1 speed, k = 2 acceleration).
    pub fn max_norm(&self, k: usize) -> MaxBound {
        let dx = derivative(&self.coeffs.x, k);
        let dy = derivative(&self.coeffs.y, k);
        let dz = derivative(&self.coeffs.z, k);
        let mut sq = poly_mul(&dx, &dx);
        for (i, v) in poly_mul(&dy, &dy).into_iter().enumerate() {
            sq[i] += v;
        }
        for (i, v) in poly_mul(&dz, &dz).into_iter().enumerate() {
            sq[i] += v;
        }
        let m = max_on_interval(&sq, self.duration_s, 1e-10);
        MaxBound {
            lower: m.lower.max(0.0).sqrt(),
            upper: m.upper.max(0.0).sqrt(),
            at: m.at,
        }
    }

    /// Arc length by adaptive Simpson quadrature of |v|.
    pub fn arc_length(&self) -> f64 {
        let f = |t: f64| self.eval(t, 1).norm();
        let (a, b) = (0.0, self.duration_s);
        let (fa, fm, fb) = (f(a), f(0.5 * (a + b)), f(b));
        let whole = (b - a) / 6.0 * (fa + 4.0 * fm + fb);
        let panel = SimpsonPanel {
            a,
            b,
            fa,
            fm,
            fb,
            whole,
        };
        adaptive_simpson(&f, panel, 1e-9 * (1.0 + whole), 40)
    }

    /// The same path flown `factor` times slower: p(t) -> p(t / factor).
    pub fn time_scaled(&self, factor: f64) -> Segment {
        let scale = |c: &Poly| {
            let mut out = *c;
            let mut s = 1.0;
            for v in out.iter_mut() {
                *v *= s;
                s /= factor;
            }
            out
        };
        Segment {
            duration_s: self.duration_s * factor,
            coeffs: Coeffs {
                x: scale(&self.coeffs.x),
                y: scale(&self.coeffs.y),
                z: scale(&self.coeffs.z),
                yaw: scale(&self.coeffs.yaw),
            },
        }
    }
}

/// An interval [a, b] of adaptive Simpson quadrature: f at both ends and the midpoint, and the
/// Simpson estimate over it.
#[derive(Clone, Copy)]
struct SimpsonPanel {
    a: f64,
    b: f64,
    fa: f64,
    fm: f64,
    fb: f64,
    whole: f64,
}

fn adaptive_simpson(f: &impl Fn(f64) -> f64, p: SimpsonPanel, tol: f64, depth: u32) -> f64 {
    let SimpsonPanel {
        a,
        b,
        fa,
        fm,
        fb,
        whole,
    } = p;
    let m = 0.5 * (a + b);
    let (lm, rm) = (0.5 * (a + m), 0.5 * (m + b));
    let (flm, frm) = (f(lm), f(rm));
    let left = (m - a) / 6.0 * (fa + 4.0 * flm + fm);
    let right = (b - m) / 6.0 * (fm + 4.0 * frm + fb);
    let delta = left + right - whole;
    if depth == 0 || delta.abs() <= 15.0 * tol {
        return left + right + delta / 15.0;
    }
    let left_panel = SimpsonPanel {
        a,
        b: m,
        fa,
        fm: flm,
        fb: fm,
        whole: left,
    };
    let right_panel = SimpsonPanel {
        a: m,
        b,
        fa: fm,
        fm: frm,
        fb,
        whole: right,
    };
    adaptive_simpson(f, left_panel, 0.5 * tol, depth - 1)
        + adaptive_simpson(f, right_panel, 0.5 * tol, depth - 1)
}

/// One timed sample of a trajectory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub t: f64,
    pub segment: usize,
    pub state: FlatState,
}

impl Trajectory {
    pub fn len(&self) -> usize {
        self.segments.len()
    }

    pub fn is_empty(&self) -> bool {
        self.segments.is_empty()
    }

    /// Total duration in seconds.
    pub fn duration_s(&self) -> f64 {
        self.segments.iter().map(|s| s.duration_s).sum()
    }

    /// Segment start times t_0 = 0, ..., t_M = duration.
    pub fn knots(&self) -> Vec<f64> {
        let mut k = Vec::with_capacity(self.segments.len() + 1);
        let mut t = 0.0;
        k.push(t);
        for s in &self.segments {
            t += s.duration_s;
            k.push(t);
        }
        k
    }

    /// An evaluator with precomputed knots, for many evaluations.
    pub fn evaluator(&self) -> Evaluator<'_> {
        Evaluator {
            traj: self,
            knots: self.knots(),
        }
    }

    /// The state at global time t (clamped to [0, duration]).
    pub fn state(&self, t: f64) -> FlatState {
        self.evaluator().state(t)
    }

    /// The position at global time t.
    pub fn position(&self, t: f64) -> Vec3 {
        self.evaluator().eval(t, 0)
    }

    /// Proven upper bound on the speed over the whole trajectory, and the segment where it occurs.
    pub fn max_speed(&self) -> f64 {
        self.segments
            .iter()
            .map(|s| s.max_norm(1).upper)
            .fold(0.0, f64::max)
    }

    /// Proven upper bound on |acceleration| over the whole trajectory.
    pub fn max_accel(&self) -> f64 {
        self.segments
            .iter()
            .map(|s| s.max_norm(2).upper)
            .fold(0.0, f64::max)
    }

    pub fn arc_length(&self) -> f64 {
        self.segments.iter().map(Segment::arc_length).sum()
    }

    /// Samples at t = 0, dt, 2 dt, ..., always including the final instant.
    pub fn sample(&self, dt: f64) -> Vec<Sample> {
        let ev = self.evaluator();
        let total = self.duration_s();
        if self.segments.is_empty() || dt.is_nan() || dt <= 0.0 {
            return Vec::new();
        }
        let n = (total / dt).floor() as usize;
        let mut out = Vec::with_capacity(n + 2);
        for i in 0..=n {
            let t = i as f64 * dt;
            let (seg, lt) = ev.locate(t);
            out.push(Sample {
                t,
                segment: seg,
                state: self.segments[seg].state(lt),
            });
        }
        if total - n as f64 * dt > 1e-9 * total.max(1.0) {
            let last = self.segments.len() - 1;
            out.push(Sample {
                t: total,
                segment: last,
                state: self.segments[last].state(self.segments[last].duration_s),
            });
        }
        out
    }

    /// The largest jump of derivative `k` over the joints, relative to max(1, |value|).
    pub fn continuity_jump(&self, k: usize) -> f64 {
        self.segments
            .windows(2)
            .map(|w| {
                let a = w[0].eval(w[0].duration_s, k);
                let b = w[1].eval(0.0, k);
                let ya = w[0].yaw(w[0].duration_s, k);
                let yb = w[1].yaw(0.0, k);
                let scale = a.norm().max(b.norm()).max(1.0);
                ((a - b).norm() / scale).max((ya - yb).abs() / ya.abs().max(yb.abs()).max(1.0))
            })
            .fold(0.0, f64::max)
    }

    /// The same path flown `factor` times slower.
    pub fn time_scaled(&self, factor: f64) -> Trajectory {
        Trajectory {
            segments: self
                .segments
                .iter()
                .map(|s| s.time_scaled(factor))
                .collect(),
        }
    }

    /// The positions at the segment joints: the waypoints the trajectory passes.
    pub fn joints(&self) -> Vec<Vec3> {
        let mut v: Vec<Vec3> = self.segments.iter().map(|s| s.eval(0.0, 0)).collect();
        if let Some(last) = self.segments.last() {
            v.push(last.eval(last.duration_s, 0));
        }
        v
    }
}

/// Many evaluations of one trajectory, with a binary search over precomputed knots.
pub struct Evaluator<'a> {
    traj: &'a Trajectory,
    knots: Vec<f64>,
}

impl Evaluator<'_> {
    /// (segment index, local time) for global time t, clamped to the trajectory.
    pub fn locate(&self, t: f64) -> (usize, f64) {
        let m = self.traj.segments.len();
        if m == 0 {
            return (0, 0.0);
        }
        let t = t.clamp(0.0, self.knots[m]);
        // Largest i with knots[i] <= t, capped at m - 1.
        let i = match self.knots.partition_point(|&k| k <= t) {
            0 => 0,
            p => (p - 1).min(m - 1),
        };
        (i, (t - self.knots[i]).min(self.traj.segments[i].duration_s))
    }

    pub fn eval(&self, t: f64, k: usize) -> Vec3 {
        let (i, lt) = self.locate(t);
        self.traj.segments[i].eval(lt, k)
    }

    pub fn state(&self, t: f64) -> FlatState {
        let (i, lt) = self.locate(t);
        self.traj.segments[i].state(lt)
    }

    pub fn knots(&self) -> &[f64] {
        &self.knots
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(t: f64) -> Segment {
        Segment {
            duration_s: t,
            coeffs: Coeffs {
                x: [1.0, 2.0, 0.5, -0.1, 0.01, 0.0, 0.0, 0.0],
                y: [0.0, 1.0, -0.3, 0.02, 0.0, 0.0, 0.0, 0.0],
                z: [5.0, 0.0, 0.2, 0.0, -0.01, 0.0, 0.0, 0.0],
                yaw: [0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            },
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let s = seg(3.0);
        let h = 1e-5;
        for k in 0..4 {
            let fd = (s.eval(1.3 + h, k) - s.eval(1.3 - h, k)) / (2.0 * h);
            assert!((fd - s.eval(1.3, k + 1)).norm() < 1e-6, "order {k}");
        }
    }

    #[test]
    fn max_speed_bounds_dense_samples() {
        let s = seg(3.0);
        let scan = (0..=30_000)
            .map(|i| s.eval(3.0 * i as f64 / 30_000.0, 1).norm())
            .fold(0.0, f64::max);
        let m = s.max_norm(1);
        assert!(
            m.upper >= scan - 1e-12 && m.upper - scan < 1e-6,
            "{m:?} {scan}"
        );
    }

    #[test]
    fn time_scaling_keeps_the_path() {
        let s = seg(2.0);
        let slow = s.time_scaled(2.5);
        assert!((slow.duration_s - 5.0).abs() < 1e-12);
        for i in 0..=10 {
            let u = i as f64 / 10.0;
            assert!((slow.eval(u * 5.0, 0) - s.eval(u * 2.0, 0)).norm() < 1e-12);
            assert!((slow.eval(u * 5.0, 1) * 2.5 - s.eval(u * 2.0, 1)).norm() < 1e-12);
        }
        assert!((slow.arc_length() - s.arc_length()).abs() < 1e-8);
    }

    #[test]
    fn arc_length_of_a_line() {
        let mut s = seg(2.0);
        s.coeffs.x = [0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        s.coeffs.y = [0.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        s.coeffs.z = [0.0; 8];
        assert!((s.arc_length() - 10.0).abs() < 1e-9);
    }

    #[test]
    fn evaluator_locates_segments_and_sampling_ends_at_the_end() {
        let t = Trajectory {
            segments: vec![seg(1.0), seg(2.0), seg(0.5)],
        };
        let ev = t.evaluator();
        assert_eq!(ev.locate(0.0), (0, 0.0));
        assert_eq!(ev.locate(1.5).0, 1);
        assert_eq!(ev.locate(3.2).0, 2);
        assert_eq!(ev.locate(99.0), (2, 0.5));
        let s = t.sample(0.4);
        assert!((s.last().unwrap().t - 3.5).abs() < 1e-12);
        assert_eq!(s[0].t, 0.0);
    }

    #[test]
    fn wire_form_round_trips() {
        let t = Trajectory {
            segments: vec![seg(1.0)],
        };
        let j = serde_json::to_string(&t).unwrap();
        assert!(j.contains("\"duration_s\":1.0") && j.contains("\"yaw\":["));
        let back: Trajectory = serde_json::from_str(&j).unwrap();
        assert_eq!(back, t);
    }
}
