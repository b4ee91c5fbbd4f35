//! Time allocation: the initial durations, the gradient descent on J(T) + rho * sum(T), and the final
//! uniform rescaling to the vehicle's limits.
//!
//! The descent works on the UQP's optimal cost J*(T). In the free-derivative form the gradient is
//! explicit: by the envelope theorem dJ*/dT_i is the partial derivative of segment i's cost at the
//! optimal joint derivatives ([`minsnap::cost_and_gradient`]). It descends in u = ln T (so durations
//! stay positive), clamped to [1e-3 s, 1e4 s], with an Armijo backtracking line search, so the
//! objective decreases monotonically. J is homogeneous of degree -7 in T (at rest at both ends), so
//! rho only fixes the overall time scale; the final rescale sets it to the vehicle's limits anyway.

use super::minsnap::{self, Banded, Ends};
use super::{Boundary, TimeAllocation, TrajError, Trajectory};
use crate::cancel::Cancel;
use crate::math::Vec3;
use crate::rng::SplitMix64;

/// Rest-to-rest trapezoidal (or triangular) velocity profile over `len` metres.
pub fn trapezoid(len: f64, vmax: f64, amax: f64) -> f64 {
    if len * amax >= vmax * vmax {
        len / vmax + vmax / amax
    } else {
        2.0 * (len / amax).sqrt()
    }
}

/// The initial durations: `Random` U(1, 4) s per leg from SplitMix64(seed) (the paper's), or
/// `Heuristic`: a trapezoidal profile per leg from its length, vmax and amax.
pub fn allocate(
    waypoints: &[Vec3],
    how: TimeAllocation,
    seed: u64,
    vmax: f64,
    amax: f64,
) -> Vec<f64> {
    match how {
        TimeAllocation::Random => {
            let mut rng = SplitMix64::new(seed);
            waypoints
                .windows(2)
                .map(|_| rng.uniform(1.0, 4.0))
                .collect()
        }
        TimeAllocation::Heuristic => waypoints
            .windows(2)
            .map(|w| trapezoid((w[1] - w[0]).norm(), vmax, amax))
            .collect(),
    }
}

/// What the descent did.
#[derive(Clone, Debug, PartialEq)]
pub struct Descent {
    pub durations: Vec<f64>,
    pub iterations: usize,
    /// J + rho * sum(T) at the start and at the end.
    pub objective_start: f64,
    pub objective_end: f64,
    /// The objective after every accepted step (first entry: the start).
    pub history: Vec<f64>,
}

/// Durations are clamped to this range during the descent.
pub const T_MIN: f64 = 1e-3;
pub const T_MAX: f64 = 1e4;
/// Stop when an accepted step lowers the objective by less than this fraction.
pub const REL_TOL: f64 = 1e-6;

/// Gradient descent on J*(T) + rho * sum(T) from `durations` (validated inputs). At most `max_iters`
/// accepted steps.
#[allow(clippy::too_many_arguments)]
pub fn descend(
    waypoints: &[Vec3],
    durations: &[f64],
    boundary: &Boundary,
    dwell: &[usize],
    rho: f64,
    max_iters: usize,
    cancel: &Cancel,
) -> Result<Descent, TrajError> {
    let dwell = minsnap::check_problem(waypoints, durations, dwell)?;
    let pos: Vec<[f64; 3]> = waypoints.iter().map(|w| [w.x, w.y, w.z]).collect();
    let (start, end) = minsnap::boundary_ends(boundary);
    let ends = Ends {
        start,
        end,
        dwell: &dwell,
    };
    let mut ws = Banded::<3>::new();
    let mut grad = Vec::new();
    let mut scratch = Vec::new();
    let mut t: Vec<f64> = durations.to_vec();
    let objective = |j: f64, t: &[f64]| j + rho * t.iter().sum::<f64>();
    let j0 = minsnap::cost_and_gradient(&mut ws, &pos, &t, &ends, &mut grad)?;
    let mut f = objective(j0, &t);
    let mut history = vec![f];
    let objective_start = f;
    let mut iterations = 0;
    let mut step = f64::NAN;
    let mut trial = vec![0.0; t.len()];
    let (umin, umax) = (T_MIN.ln(), T_MAX.ln());
    while iterations < max_iters {
        cancel.check()?;
        // Gradient in u = ln T: g_i = T_i (dJ/dT_i + rho).
        let g: Vec<f64> = t
            .iter()
            .zip(&grad)
            .map(|(ti, gi)| ti * (gi + rho))
            .collect();
        let gmax = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let gnorm2: f64 = g.iter().map(|v| v * v).sum();
        if gmax.is_nan() || gmax <= 0.0 || !gnorm2.is_finite() {
            break;
        }
        // First trial step: change ln T by at most 0.5; afterwards grow the last accepted step.
        if step.is_nan() {
            step = 0.5 / gmax;
        } else {
            step = (2.0 * step).min(1.0 / gmax);
        }
        let mut accepted = None;
        for _ in 0..50 {
            for i in 0..t.len() {
                trial[i] = (t[i].ln() - step * g[i]).clamp(umin, umax).exp();
            }
            let jt = minsnap::cost_and_gradient(&mut ws, &pos, &trial, &ends, &mut scratch)?;
            let ft = objective(jt, &trial);
            // Armijo on the actual (projected) step.
            let decrease: f64 = t
                .iter()
                .zip(&trial)
                .zip(&g)
                .map(|((a, b), gi)| gi * (a.ln() - b.ln()))
                .sum();
            if ft.is_finite() && ft <= f - 1e-4 * decrease && ft < f {
                accepted = Some(ft);
                break;
            }
            step *= 0.5;
        }
        let Some(ft) = accepted else { break };
        std::mem::swap(&mut t, &mut trial);
        std::mem::swap(&mut grad, &mut scratch);
        iterations += 1;
        let rel = (f - ft) / f.abs().max(f64::MIN_POSITIVE);
        f = ft;
        history.push(f);
        if rel < REL_TOL {
            break;
        }
    }
    Ok(Descent {
        durations: t,
        iterations,
        objective_start,
        objective_end: f,
        history,
    })
}

/// The uniform time stretch k (durations become k T) that makes the proven maxima meet the limits
/// with the tighter one active: max|v| / k <= vmax and max|a| / k^2 <= amax. k > 1 slows the
/// trajectory down, k < 1 speeds up a needlessly slow one so the plan uses the vehicle's limits.
pub fn limit_scale(traj: &Trajectory, vmax: f64, amax: f64) -> f64 {
    let v = traj.max_speed();
    let a = traj.max_accel();
    let k = (v / vmax).max((a / amax).sqrt());
    if k.is_finite() && k > 0.0 { k } else { 1.0 }
}

/// How many times slower one segment must fly to meet vmax and amax (below 1: it could go faster).
pub fn segment_limit_ratio(seg: &crate::traj::Segment, vmax: f64, amax: f64) -> f64 {
    let v = seg.max_norm(1).upper;
    let a = seg.max_norm(2).upper;
    let k = (v / vmax).max((a / amax).sqrt());
    if k.is_finite() && k > 0.0 { k } else { 1.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::traj::minsnap::tests::random_case;

    #[test]
    fn trapezoid_profiles() {
        // Long leg: cruise at vmax. 100 m at 5 m/s, 2 m/s^2: 20 + 2.5 s.
        assert!((trapezoid(100.0, 5.0, 2.0) - 22.5).abs() < 1e-12);
        // Short leg: triangular. 2 m at 2 m/s^2: 2 s.
        assert!((trapezoid(2.0, 5.0, 2.0) - 2.0).abs() < 1e-12);
        let w = [Vec3::zeros(), Vec3::new(3.0, 4.0, 0.0)];
        let r = allocate(&w, TimeAllocation::Random, 7, 5.0, 2.0);
        assert_eq!(r, allocate(&w, TimeAllocation::Random, 7, 5.0, 2.0));
        assert!((1.0..4.0).contains(&r[0]));
    }

    #[test]
    fn descent_decreases_monotonically() {
        let (w, _) = random_case(15, 31);
        let t = allocate(&w, TimeAllocation::Random, 3, 6.0, 3.0);
        let d = descend(&w, &t, &Boundary::default(), &[5], 1.0, 40, &Cancel::new()).unwrap();
        assert!(d.iterations > 0);
        assert!(d.objective_end < d.objective_start);
        for p in d.history.windows(2) {
            assert!(p[1] < p[0], "{p:?}");
        }
        assert!(d.durations.iter().all(|&x| x > 0.0 && x.is_finite()));
    }

    #[test]
    fn descent_approaches_the_stationary_point() {
        // Two segments, rest to rest: with many iterations the gradient of J + rho sum T vanishes.
        let (w, _) = random_case(3, 32);
        let t = vec![2.0; 3];
        let d = descend(&w, &t, &Boundary::default(), &[], 1.0, 2000, &Cancel::new()).unwrap();
        let pos: Vec<[f64; 3]> = w.iter().map(|p| [p.x, p.y, p.z]).collect();
        let ends = Ends {
            start: [[0.0; 3]; 3],
            end: [[0.0; 3]; 3],
            dwell: &[],
        };
        let mut g = Vec::new();
        minsnap::cost_and_gradient(&mut Banded::new(), &pos, &d.durations, &ends, &mut g).unwrap();
        // Plain gradient descent stops on a 1e-6 relative decrease, so only near stationarity.
        for gi in g {
            assert!((gi + 1.0).abs() < 5e-2, "dJ/dT = {gi}, expected -rho");
        }
    }

    #[test]
    fn cancellation_stops_the_descent() {
        let (w, t) = random_case(5, 33);
        let c = Cancel::new();
        c.cancel();
        let e = descend(&w, &t, &Boundary::default(), &[], 1.0, 10, &c).unwrap_err();
        assert!(matches!(e, TrajError::Stopped(_)));
    }
}
