//! Trajectories made by hand for the evaluation tests.

use crate::math::Vec3;
use crate::traj::Trajectory;

/// One segment per (power coefficients on each axis, duration).
pub(crate) fn traj(segs: &[([[f64; 8]; 3], f64)]) -> Trajectory {
    use crate::traj::poly::{Coeffs, Segment};
    Trajectory {
        segments: segs
            .iter()
            .map(|(c, d)| Segment {
                duration_s: *d,
                coeffs: Coeffs {
                    x: c[0],
                    y: c[1],
                    z: c[2],
                    yaw: [0.0; 8],
                },
            })
            .collect(),
    }
}

/// A wiggly trajectory through random points (cubic pieces), for the pruned searches.
pub(crate) fn wiggly(seed: u64, pieces: usize) -> (Trajectory, Vec<Vec3>) {
    let mut rng = crate::rng::SplitMix64::new(seed);
    let pts: Vec<Vec3> = (0..=pieces)
        .map(|_| {
            Vec3::new(
                rng.uniform(0.0, 120.0),
                rng.uniform(0.0, 40.0),
                rng.uniform(0.0, 50.0),
            )
        })
        .collect();
    let segs: Vec<([[f64; 8]; 3], f64)> = pts
        .windows(2)
        .map(|w| {
            let mut c = [[0.0; 8]; 3];
            for a in 0..3 {
                // p(t) = w0 + (w1 - w0) t / T + a wiggle that vanishes at both ends.
                let t = 5.0;
                c[a][0] = w[0][a];
                c[a][1] = (w[1][a] - w[0][a]) / t + 0.8;
                c[a][2] = -0.8 / t;
            }
            (c, 5.0)
        })
        .collect();
    (traj(&segs), pts)
}
