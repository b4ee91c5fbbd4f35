//! A synthetic inspection flight for tests and benchmarks (the planner's real plans are flown by the
//! pipeline; this one needs no scene).

use crate::traj::{Coeffs, Poly, Segment, Trajectory};
use std::f64::consts::{FRAC_PI_2, TAU};

/// Rest-to-rest minimum-snap-style blend s(tau) = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7: velocity,
/// acceleration and jerk vanish at both ends, snap does not (840 / T^4 per metre). Peak rates:
/// s' = 2.1875 at tau = 1/2, s'' = 7.513.
pub const BLEND: [f64; 8] = [0.0, 0.0, 0.0, 0.0, 35.0, -84.0, 70.0, -20.0];

/// `a + (b - a) s(t / dur)` in ascending powers of t.
pub fn blend(a: f64, b: f64, dur: f64) -> Poly {
    let mut c = [0.0; 8];
    let mut scale = 1.0;
    for (k, ck) in c.iter_mut().enumerate() {
        *ck = (b - a) * BLEND[k] / scale;
        scale *= dur;
    }
    c[0] += a;
    c
}

/// A rest-to-rest segment from `a` to `b` ([x, y, z, yaw]).
pub fn leg(a: [f64; 4], b: [f64; 4], dur: f64) -> Segment {
    Segment {
        duration_s: dur,
        coeffs: Coeffs {
            x: blend(a[0], b[0], dur),
            y: blend(a[1], b[1], dur),
            z: blend(a[2], b[2], dur),
            yaw: blend(a[3], b[3], dur),
        },
    }
}

/// A hover at `p` ([x, y, z, yaw]).
pub fn hold(p: [f64; 4], dur: f64) -> Segment {
    leg(p, p, dur)
}

/// `laps` rounds of an inspection-like flight, 35.15 s each after a 1 s hover: five legs along
/// (19 m), up (12 m), across (14 m), diagonally down (18 m) and back (9.4 m) to the start, each a
/// rest-to-rest [`blend`] followed by a 1 s dwell, with a quarter yaw turn on four legs (one full
/// turn per lap). Peak speed 6.0 m/s, peak acceleration 3.0 m/s^2 (v = 2.1875 L / T, a = 7.513 L /
/// T^2). C3 at the joints (snap jumps there: degree 7 cannot be rest-to-rest and C4).
pub fn inspection_flight(laps: usize) -> Trajectory {
    let q = FRAC_PI_2;
    let pts = [
        [0.0, 0.0, 10.0, 0.0],
        [19.0, 0.0, 10.0, q],
        [19.0, 0.0, 22.0, q],
        [19.0, 14.0, 22.0, 2.0 * q],
        [4.0, 6.0, 16.0, 3.0 * q],
        [0.0, 0.0, 10.0, 4.0 * q],
    ];
    let durs = [6.95, 5.5, 6.0, 6.8, 4.9];
    let mut segments = vec![hold(pts[0], 1.0)];
    for lap in 0..laps {
        let turn = lap as f64 * TAU;
        let at = |i: usize| {
            let p: [f64; 4] = pts[i];
            [p[0], p[1], p[2], p[3] + turn]
        };
        for (i, &d) in durs.iter().enumerate() {
            segments.push(leg(at(i), at(i + 1), d));
            segments.push(hold(at(i + 1), 1.0));
        }
    }
    Trajectory { segments }
}
