//! The largest constraint violation of a trajectory against its corridor problem: what every
//! answer is judged by, and what the report's `residual` says.

use super::equalities::continuity_orders;
use super::volume::leg_bounds;
use crate::math::Vec3;
use crate::traj::bernstein::power_to_bernstein;
use crate::traj::minsnap::unit_coeffs;
use crate::traj::poly::{NCOEF, Trajectory};
use crate::traj::types::{Boundary, Corridor, CorridorMode};

/// The largest constraint violation of a trajectory: waypoints, continuity of orders 0..4 (4 skipped
/// at dwell joints), boundary and dwell derivatives, and the corridor (on the Bernstein control points
/// in `Exact` mode, at the samples in `Sampled` mode; skipped for `None`), and in `Exact` mode the
/// volume bounds of [`leg_bounds`] on the control points. In metres or the derivative's unit.
pub fn residual(
    traj: &Trajectory,
    waypoints: &[Vec3],
    boundary: &Boundary,
    dwell: &[usize],
    corridor: Option<&Corridor>,
) -> f64 {
    let segs = &traj.segments;
    let m = segs.len();
    // The freedom of joint j, when it may move off its waypoint (see [`joint_vars`](super::layout::joint_vars)).
    let free = |j: usize| -> Option<f64> {
        let c = corridor.filter(|c| c.mode == CorridorMode::Exact)?;
        let f = *c.joint_box_m.get(j)?;
        (j > 0 && j < m && !dwell.contains(&j) && f > 0.0).then_some(f)
    };
    // How far a point is off waypoint j's box (0 inside it).
    let off = |p: Vec3, j: usize| -> f64 {
        let d = p - waypoints[j];
        match free(j) {
            Some(f) => d.map(|x| (x.abs() - f).max(0.0)).norm(),
            None => d.norm(),
        }
    };
    let mut r: f64 = 0.0;
    for (i, s) in segs.iter().enumerate() {
        r = r.max(off(s.eval(0.0, 0), i));
        r = r.max(off(s.eval(s.duration_s, 0), i + 1));
    }
    let orders = continuity_orders(waypoints, dwell, corridor);
    for j in 1..segs.len() {
        let (a, b) = (&segs[j - 1], &segs[j]);
        let kmax = orders[j];
        // A fixed joint's position is continuous through its waypoint, a free one is checked.
        let k0 = if free(j).is_some() { 0 } else { 1 };
        for k in k0..=kmax {
            r = r.max((a.eval(a.duration_s, k) - b.eval(0.0, k)).norm());
        }
        if dwell.contains(&j) {
            for k in 1..=3 {
                r = r.max(a.eval(a.duration_s, k).norm());
            }
        }
    }
    if let (Some(s), Some(e)) = (segs.first(), segs.last()) {
        let z = Vec3::zeros();
        for (k, (vs, ve)) in [
            (boundary.start_vel, boundary.end_vel),
            (boundary.start_acc, boundary.end_acc),
            (z, z),
        ]
        .iter()
        .enumerate()
        {
            r = r.max((s.eval(0.0, k + 1) - vs).norm());
            r = r.max((e.eval(e.duration_s, k + 1) - ve).norm());
        }
    }
    let Some(corridor) = corridor else {
        return r.max(0.0);
    };
    for (i, s) in segs.iter().enumerate() {
        let (r0, r1) = (waypoints[i], waypoints[i + 1]);
        let len = (r1 - r0).norm();
        let t = (r1 - r0) / len;
        let delta = corridor.deltas_m[i];
        let pts: Vec<Vec3> = match corridor.mode {
            CorridorMode::Exact => {
                let ctrl: Vec<Vec<f64>> = [&s.coeffs.x, &s.coeffs.y, &s.coeffs.z]
                    .iter()
                    .zip([r0.x, r0.y, r0.z])
                    .map(|(c, o)| {
                        let mut u = unit_coeffs(c, s.duration_s);
                        u[0] -= o;
                        power_to_bernstein(&u)
                    })
                    .collect();
                (0..NCOEF)
                    .map(|mm| Vec3::new(ctrl[0][mm], ctrl[1][mm], ctrl[2][mm]))
                    .collect()
            }
            CorridorMode::Sampled => {
                let nc = corridor.samples_per_segment;
                (1..=nc)
                    .map(|j| s.eval(s.duration_s * j as f64 / (nc + 1) as f64, 0) - r0)
                    .collect()
            }
        };
        if let (Some(v), CorridorMode::Exact) = (&corridor.volume, corridor.mode) {
            let b = leg_bounds(&waypoints[i..i + 2], v)[0];
            for p in &pts {
                for a in 0..3 {
                    let x = r0[a] + p[a];
                    r = r.max(b[a].0 - x).max(x - b[a].1);
                }
            }
        }
        for p in pts {
            let along = p.dot(&t);
            let d = p - t * along;
            r = r.max(d.amax() - delta);
            if corridor.mode == CorridorMode::Exact {
                r = r.max(along - len - delta).max(-along - delta);
            }
        }
    }
    r.max(0.0)
}
