//! The proven signed clearance of a trajectory to the flight volume's six faces.

use crate::scene::FlightVolume;
use crate::traj::Trajectory;

/// Exits below this depth (metres) are solver round-off, not exits: an exact corridor answer meets
/// its bounds to about 1e-9 m.
pub const VOLUME_TOL_M: f64 = 1e-6;

/// A reported clearance closer to zero than [`VOLUME_TOL_M`] reads as exactly 0: it is the
/// round-off of a path that touches the bound (the Bernstein bound is good to about 1e-12 m, the
/// solver meets its bounds to about 1e-9 m), and a signed -5e-13 m would read as "outside". A
/// micrometre is far below any clearance that matters, and the same depth is not an exit.
pub fn zero_within_round_off(clearance_m: f64) -> f64 {
    if clearance_m.abs() < VOLUME_TOL_M {
        0.0
    } else {
        clearance_m
    }
}

/// What the proven walk over the volume's faces found.
#[derive(Clone, Debug, PartialEq)]
pub struct VolumeReport {
    /// Smallest signed distance to the six faces over every instant (negative outside), a proven
    /// lower bound within 1e-9 m of the true minimum, read through [`zero_within_round_off`];
    /// infinite for an empty trajectory.
    pub min_clearance_m: f64,
    /// When it happens, seconds from the start.
    pub at_s: f64,
    /// Segments that go more than [`VOLUME_TOL_M`] outside, ascending.
    pub exiting_segments: Vec<usize>,
}

/// Signed clearance of the trajectory to the flight volume, proven: for every segment and face, the
/// minimum over the segment of `x_a(t) - min_a` (or `max_a - x_a(t)`) by Bernstein branch and bound,
/// after a cheap control-point bound skips the faces that cannot matter.
pub fn volume_clearance(traj: &Trajectory, volume: &FlightVolume) -> VolumeReport {
    use crate::traj::bernstein::{max_on_interval, power_to_bernstein, to_unit_time};
    let mut best = f64::INFINITY;
    let mut at_s = 0.0;
    let mut exiting = Vec::new();
    let mut t0 = 0.0;
    for (k, seg) in traj.segments.iter().enumerate() {
        let mut exits = false;
        for (a, c) in [&seg.coeffs.x, &seg.coeffs.y, &seg.coeffs.z]
            .into_iter()
            .enumerate()
        {
            for side in [1.0, -1.0] {
                // f(t) = side * (x_a(t) - bound) >= 0 inside.
                let bound = if side > 0.0 {
                    volume.min[a]
                } else {
                    volume.max[a]
                };
                let mut f: Vec<f64> = c.iter().map(|v| side * v).collect();
                f[0] -= side * bound;
                let ctrl = power_to_bernstein(&to_unit_time(&f, seg.duration_s));
                let hull_min = ctrl.iter().cloned().fold(f64::INFINITY, f64::min);
                if hull_min >= best && hull_min >= -VOLUME_TOL_M {
                    continue;
                }
                let neg: Vec<f64> = f.iter().map(|v| -v).collect();
                let m = max_on_interval(&neg, seg.duration_s, 1e-12);
                let lower = -m.upper;
                if lower < best {
                    best = lower;
                    at_s = t0 + m.at;
                }
                if -m.lower < -VOLUME_TOL_M {
                    exits = true;
                }
            }
        }
        if exits {
            exiting.push(k);
        }
        t0 += seg.duration_s;
    }
    VolumeReport {
        min_clearance_m: zero_within_round_off(best),
        at_s,
        exiting_segments: exiting,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::testing::traj;

    #[test]
    fn volume_clearance_is_the_exact_signed_minimum_and_names_the_exiting_segments() {
        // Segment 0: z = 1 - 4 t + 2 t^2 on [0, 2]: minimum -1 at t = 1 (1 m underground).
        // Segment 1: x = 5 + t^3 on [0, 1.5], up to 8.375 against a wall at x = 8.
        // Segment 2: well inside, 3 m from the nearest face.
        let mut a = [[0.0; 8]; 3];
        a[0][0] = 5.0;
        a[1][0] = 5.0;
        a[2][..3].copy_from_slice(&[1.0, -4.0, 2.0]);
        let mut b = [[0.0; 8]; 3];
        b[0][0] = 5.0;
        b[0][3] = 1.0;
        b[1][0] = 5.0;
        b[2][0] = 5.0;
        let mut c = [[0.0; 8]; 3];
        c[0][0] = 5.0;
        c[1][0] = 5.0;
        c[2][0] = 5.0;
        c[0][1] = 0.1;
        let v = FlightVolume {
            min: [0.0, 0.0, 0.0],
            max: [8.0, 10.0, 10.0],
        };
        let t = traj(&[(a, 2.0), (b, 1.5), (c, 1.0)]);
        let r = volume_clearance(&t, &v);
        assert!((r.min_clearance_m + 1.0).abs() < 1e-9, "{r:?}");
        assert!((r.at_s - 1.0).abs() < 1e-3, "{r:?}");
        assert_eq!(r.exiting_segments, vec![0, 1]);
        // Inside only: the smallest distance to a face, 3 m (x = 5.1 .. 5 from 8: 2.9 m at the end).
        let inside = volume_clearance(&traj(&[(c, 1.0)]), &v);
        assert!((inside.min_clearance_m - 2.9).abs() < 1e-9, "{inside:?}");
        assert!(inside.exiting_segments.is_empty());
        // Against a dense scan of the three segments.
        let mut scan = f64::INFINITY;
        for s in &t.segments {
            for k in 0..=20_000 {
                let p = s.eval(s.duration_s * k as f64 / 20_000.0, 0);
                for i in 0..3 {
                    scan = scan.min(p[i] - v.min[i]).min(v.max[i] - p[i]);
                }
            }
        }
        assert!(r.min_clearance_m <= scan + 1e-12 && scan - r.min_clearance_m < 1e-6);
    }

    #[test]
    fn a_path_that_touches_a_face_reads_exactly_zero() {
        // z = k (t - t0)^2 on [0, 1] touches the floor z = 0 at t0: the proven bound lands a
        // round-off below or above 0, which must read as 0 (not -0.000 m, "outside").
        let v = FlightVolume {
            min: [0.0, 0.0, 0.0],
            max: [10.0, 10.0, 10.0],
        };
        for (k, t0) in [(2.0, 0.3), (3.0, 0.7), (1.7, 0.41), (0.9, 0.5337)] {
            let mut c = [[0.0; 8]; 3];
            c[0][0] = 5.0;
            c[1][0] = 5.0;
            c[2][..3].copy_from_slice(&[k * t0 * t0, -2.0 * k * t0, k]);
            let r = volume_clearance(&traj(&[(c, 1.0)]), &v);
            assert_eq!(
                r.min_clearance_m.to_bits(),
                0.0f64.to_bits(),
                "{k} {t0}: {r:?}"
            );
            assert!(r.exiting_segments.is_empty());
        }
        assert_eq!(zero_within_round_off(-5.2027328061102e-13).to_bits(), 0);
        assert_eq!(zero_within_round_off(-2e-6), -2e-6);
        assert_eq!(zero_within_round_off(0.25), 0.25);
    }
}
