//! Yaw: a one-axis minimum-snap through the yaw at each waypoint, on the same banded machinery.
//!
//! The yaws are unwrapped first so that each turn takes the short way round: consecutive differences
//! are mapped into (-pi, pi]. The polynomial is at rest (rate, acceleration, jerk zero) at both ends
//! and at dwell waypoints, and C6 elsewhere.

use super::basis::basis;
use super::error::TrajError;
use super::minsnap::{Banded, Ends, hermite_to_poly};
use super::poly::Poly;
use std::f64::consts::{PI, TAU};

/// Maps an angle difference into (-pi, pi].
pub fn wrap_diff(d: f64) -> f64 {
    let mut r = d.rem_euclid(TAU);
    if r > PI {
        r -= TAU;
    }
    r
}

/// Unwraps yaws so consecutive values differ by at most pi (the short way round).
pub fn unwrap(yaws: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(yaws.len());
    let mut prev: Option<f64> = None;
    for &y in yaws {
        let v = match prev {
            None => y,
            Some(p) => p + wrap_diff(y - p),
        };
        out.push(v);
        prev = Some(v);
    }
    out
}

/// The yaw polynomials (degree 7, physical local time) per segment, through the unwrapped yaws.
/// `durations` must be validated; `dwell` sorted interior indices.
pub fn solve(yaws: &[f64], durations: &[f64], dwell: &[usize]) -> Result<Vec<Poly>, TrajError> {
    if yaws.len() != durations.len() + 1 {
        return Err(TrajError::LengthMismatch {
            what: "yaws",
            expected: durations.len() + 1,
            got: yaws.len(),
        });
    }
    if let Some(index) = yaws.iter().position(|y| !y.is_finite()) {
        return Err(TrajError::BadParameter {
            name: "yaws",
            detail: format!("yaw {index} is not finite"),
        });
    }
    let u = unwrap(yaws);
    let pos: Vec<[f64; 1]> = u.iter().map(|&y| [y]).collect();
    let mut ws = Banded::<1>::new();
    let ends = Ends {
        start: [[0.0]; 3],
        end: [[0.0]; 3],
        dwell,
    };
    ws.solve(&pos, durations, &ends)?;
    let bs = basis();
    Ok((0..durations.len())
        .map(|i| {
            let h = ws.hermite(&pos, durations, i);
            hermite_to_poly(bs, &h[0], durations[i], u[i])
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::traj::poly::eval_poly;

    #[test]
    fn unwrapping_takes_the_short_way() {
        let u = unwrap(&[3.0, -3.0, 0.0, PI, -PI]);
        assert!((u[1] - (TAU - 3.0)).abs() < 1e-12, "{u:?}");
        for w in u.windows(2) {
            assert!((w[1] - w[0]).abs() <= PI + 1e-12);
        }
        assert!((wrap_diff(PI) - PI).abs() < 1e-12);
        assert!((wrap_diff(-PI) - PI).abs() < 1e-12);
    }

    #[test]
    fn yaw_interpolates_and_rests_at_the_ends() {
        let yaws = [0.1, 3.0, -3.0, 1.0];
        let t = [1.0, 2.0, 1.5];
        let p = solve(&yaws, &t, &[]).unwrap();
        let u = unwrap(&yaws);
        for i in 0..3 {
            assert!((eval_poly(&p[i], 0.0, 0) - u[i]).abs() < 1e-12);
            assert!((eval_poly(&p[i], t[i], 0) - u[i + 1]).abs() < 1e-9);
        }
        for k in 1..=3 {
            assert!(eval_poly(&p[0], 0.0, k).abs() < 1e-12);
            assert!(eval_poly(&p[2], t[2], k).abs() < 1e-9);
        }
        for j in 0..2 {
            for k in 0..=4 {
                let a = eval_poly(&p[j], t[j], k);
                let b = eval_poly(&p[j + 1], 0.0, k);
                assert!((a - b).abs() < 1e-9 * a.abs().max(1.0));
            }
        }
        // The 3.0 -> -3.0 turn goes through pi (3.28 unwrapped), not back through 0.
        assert!((u[2] - (TAU - 3.0)).abs() < 1e-12);
        // Same machinery as the position axes: equal to the x axis of the 3-axis UQP.
        let w: Vec<crate::math::Vec3> = u
            .iter()
            .map(|&y| crate::math::Vec3::new(y, 0.0, 0.0))
            .collect();
        let ms = crate::traj::minsnap::solve(
            &w,
            &t,
            &Default::default(),
            &[],
            crate::traj::Solver::Banded,
        )
        .unwrap();
        for (a, s) in p.iter().zip(&ms.trajectory.segments) {
            for (ak, xk) in a.iter().zip(&s.coeffs.x) {
                assert!((ak - xk).abs() < 1e-9 * xk.abs().max(1.0));
            }
        }
        assert!(matches!(
            solve(&yaws[..3], &t, &[]),
            Err(TrajError::LengthMismatch { .. })
        ));
    }
}
