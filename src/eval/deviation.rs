//! Deviation from the route: where the trajectory's joints sit on the route, the paper's
//! one-to-one deviation pairs, and the arc-length weighted mean.

use super::dense::DenseSamples;
use crate::math::{Vec3, point_segment_distance};
use crate::traj::Trajectory;

/// Where the trajectory's joints sit on the route: (joint index, arc length along the route) for
/// every joint that lies on the route, in order of progress. The first and last joints always anchor
/// to the route's ends.
pub fn route_anchors(joints: &[Vec3], route: &[Vec3]) -> Vec<(usize, f64)> {
    let mut cum = vec![0.0; route.len().max(1)];
    for k in 1..route.len() {
        cum[k] = cum[k - 1] + (route[k] - route[k - 1]).norm();
    }
    let total = *cum.last().unwrap_or(&0.0);
    let mut out = vec![(0, 0.0)];
    if joints.len() < 2 || route.len() < 2 {
        return out;
    }
    let tol = 1e-6 * (1.0 + total);
    let (mut leg, mut last_s) = (0usize, 0.0f64);
    for (j, p) in joints.iter().enumerate().take(joints.len() - 1).skip(1) {
        // Search forward from the current leg; joints only move forward along the route.
        let found = (leg..route.len() - 1).find_map(|l| {
            let (d, u) = point_segment_distance(p, &route[l], &route[l + 1]);
            let s = cum[l] + u * (cum[l + 1] - cum[l]);
            (d <= tol && s >= last_s - tol).then_some((l, s.max(last_s)))
        });
        if let Some((l, s)) = found {
            out.push((j, s));
            leg = l;
            last_s = s;
        }
    }
    out.push((joints.len() - 1, total.max(last_s)));
    out
}

/// The paper's deviation pairs (5.4, Fig. 6): "points inserted in the straight-line segment to
/// correspond one-to-one with the points on the trajectory". The correspondence is made piece by
/// piece between anchors (joints of the trajectory that lie on the route, see [`route_anchors`]):
/// in each piece both the trajectory and the route are resampled by arc length, with as many points
/// as the trajectory has samples at `sample_dt_s` in that piece. Piecewise matching keeps a shorter
/// path (cut corners) from shifting every later pair. Returns the per-pair distances.
pub fn deviation_pairs(
    traj: &Trajectory,
    dense: &DenseSamples,
    route: &[Vec3],
    sample_dt_s: f64,
) -> Vec<f64> {
    if dense.is_empty() || route.is_empty() {
        return Vec::new();
    }
    let joints = traj.joints();
    let anchors = route_anchors(&joints, route);
    let knots = traj.knots();
    // Dense index of each joint: the last sample of the previous segment (or 0).
    let mut joint_idx = vec![0usize; joints.len()];
    for (i, &seg) in dense.segment.iter().enumerate() {
        joint_idx[seg + 1] = i;
    }
    let mut arc = vec![0.0; dense.len()];
    for i in 1..dense.len() {
        arc[i] = arc[i - 1] + (dense.pos[i] - dense.pos[i - 1]).norm();
    }
    let mut rcum = vec![0.0; route.len()];
    for k in 1..route.len() {
        rcum[k] = rcum[k - 1] + (route[k] - route[k - 1]).norm();
    }
    let at = |cum: &[f64], pts: &[Vec3], s: f64| -> Vec3 {
        if pts.len() == 1 {
            return pts[0];
        }
        let k = cum.partition_point(|&c| c <= s).clamp(1, pts.len() - 1);
        let len = cum[k] - cum[k - 1];
        let u = if len > 0.0 {
            ((s - cum[k - 1]) / len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        pts[k - 1] + (pts[k] - pts[k - 1]) * u
    };
    let mut out = Vec::new();
    for w in anchors.windows(2) {
        let ((ja, sa), (jb, sb)) = (w[0], w[1]);
        let n = (((knots[jb] - knots[ja]) / sample_dt_s).round() as usize).max(1);
        let (aa, ab) = (arc[joint_idx[ja]], arc[joint_idx[jb]]);
        for k in 0..n {
            let f = k as f64 / n as f64;
            let p = at(&arc, &dense.pos, aa + f * (ab - aa));
            let r = at(&rcum, route, sa + f * (sb - sa));
            out.push((p - r).norm());
        }
    }
    let last = (dense.pos[dense.len() - 1] - route[route.len() - 1]).norm();
    out.push(last);
    out
}

/// The arc-length weighted mean of `values` taken at the points `pos` of a path (trapezoidal rule on
/// the chords between consecutive points); the plain mean when the path has no length.
pub fn arc_length_mean(pos: &[Vec3], values: &[f64]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for k in 1..pos.len().min(values.len()) {
        let ds = (pos[k] - pos[k - 1]).norm();
        num += 0.5 * (values[k - 1] + values[k]) * ds;
        den += ds;
    }
    if den > 0.0 {
        num / den
    } else {
        values.iter().sum::<f64>() / values.len().max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mean_is_weighted_by_arc_length() {
        // 1 m at value 0, then ten samples crowded into 0.1 m at value 1: by samples the mean is
        // near 1, along the path 0.1 / 1.1 of it (plus the ramp between).
        let mut pos = vec![Vec3::zeros(), Vec3::new(1.0, 0.0, 0.0)];
        let mut vals = vec![0.0, 0.0];
        for k in 1..=10 {
            pos.push(Vec3::new(1.0 + 0.01 * k as f64, 0.0, 0.0));
            vals.push(1.0);
        }
        let m = arc_length_mean(&pos, &vals);
        // Trapezoid: the 0.01 m ramp from 0 to 1 counts half, then 0.09 m at 1.
        let expect = (0.5 * 0.01 + 0.09) / 1.1;
        assert!((m - expect).abs() < 1e-12, "{m} vs {expect}");
        assert_eq!(arc_length_mean(&[Vec3::zeros()], &[2.0]), 2.0);
    }
}
