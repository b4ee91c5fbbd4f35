//! Evaluation (paper 5.4, Tables 2-5): deviation, histogram, length, clearance.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// One histogram bin of the deviation distribution. `hi_m` is null for the open last bin.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct HistogramBin {
    pub lo_m: f64,
    pub hi_m: Option<f64>,
    /// Share of samples in [lo_m, hi_m), 0..1.
    pub share: f64,
}

/// The figures of one plan. These names are the API contract.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Metrics {
    /// The paper's "Number of Collisions Detected": hits found and repaired by the collision loop.
    pub collisions_detected: u32,
    /// The paper's delta_dF: point-to-point mean distance after resampling both by arc length.
    pub mean_deviation_m: f64,
    /// Mean distance from trajectory samples to the nearest point of the route.
    pub mean_perpendicular_deviation_m: f64,
    /// Largest distance from the trajectory to the nearest point of the route (dense).
    pub max_deviation_m: f64,
    pub length_m: f64,
    pub route_length_m: f64,
    pub duration_s: f64,
    /// The time-optimal reference over the route at the same vmax, amax and corridor half-width
    /// (`traj::reference`), so `duration_s / reference_duration_s` says how close to minimum time
    /// the flight is. Set by the pipeline (0 from `evaluate_with` alone).
    #[serde(default)]
    pub reference_duration_s: f64,
    /// Smallest distance from the trajectory to any obstacle; `null` when the scene has none.
    #[schema(required = true)]
    pub min_clearance_m: Option<f64>,
    pub max_speed_mps: f64,
    pub max_accel_mps2: f64,
    pub segments: usize,
    pub deviation_histogram: Vec<HistogramBin>,
}

use crate::math::{Vec3, point_segment_distance};
use crate::scene::collision::CollisionWorld;
use crate::traj::Trajectory;

/// Dense samples of a trajectory, spaced at most `spacing_m` apart along the path (proven with the
/// exact speed bound of each segment), with the arc length up to each sample.
#[derive(Clone, Debug, Default)]
pub struct DenseSamples {
    pub t: Vec<f64>,
    pub segment: Vec<usize>,
    pub pos: Vec<Vec3>,
    /// Upper bound on the path length between sample k-1 and k (0 for k = 0).
    pub step_bound_m: Vec<f64>,
}

impl DenseSamples {
    /// Samples every segment at a time step of `spacing_m / max|v|` (at least 4 steps per segment).
    pub fn new(traj: &Trajectory, spacing_m: f64) -> Self {
        let mut out = DenseSamples::default();
        let mut t0 = 0.0;
        for (k, seg) in traj.segments.iter().enumerate() {
            let vmax = seg.max_norm(1).upper;
            let n = ((vmax * seg.duration_s / spacing_m).ceil() as usize).clamp(4, 2_000_000);
            let dt = seg.duration_s / n as f64;
            let first = if k == 0 { 0 } else { 1 };
            for i in first..=n {
                let lt = i as f64 * dt;
                out.t.push(t0 + lt);
                out.segment.push(k);
                out.pos.push(seg.eval(lt, 0));
                out.step_bound_m
                    .push(if out.pos.len() == 1 { 0.0 } else { vmax * dt });
            }
            t0 += seg.duration_s;
        }
        out
    }

    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
}

const COARSE_STRIDE: usize = 20;

/// What the dense clearance walk found.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ClearanceReport {
    /// Smallest clearance over the samples (infinite without obstacles). The true minimum is at
    /// least this minus half the spacing.
    pub min_clearance_m: f64,
    /// Segments with a sample closer than the margin, ascending.
    pub colliding_segments: Vec<usize>,
}

/// Clearance along the trajectory. Samples whose clearance provably exceeds both the running minimum
/// and the margin (Lipschitz bound: clearance changes no faster than the path moves) are skipped, so
/// only the samples that could matter are queried exactly.
pub fn clearance_along(world: &CollisionWorld, s: &DenseSamples, margin_m: f64) -> ClearanceReport {
    let mut best = f64::INFINITY;
    // A coarse first pass bounds the minimum from above, so the skipping below bites early.
    for p in s.pos.iter().step_by(COARSE_STRIDE) {
        best = best.min(world.clearance(p));
    }
    let mut colliding = Vec::new();
    let mut last_c = f64::NEG_INFINITY;
    let mut since = 0.0;
    for k in 0..s.len() {
        since += s.step_bound_m[k];
        let lower = last_c - since;
        if lower > best.max(margin_m) {
            continue;
        }
        let c = world.clearance(&s.pos[k]);
        last_c = c;
        since = 0.0;
        best = best.min(c);
        if c < margin_m && colliding.last() != Some(&s.segment[k]) {
            colliding.push(s.segment[k]);
        }
    }
    colliding.dedup();
    ClearanceReport {
        min_clearance_m: best,
        colliding_segments: colliding,
    }
}

/// Nearest-point queries against a polyline, through a uniform grid of its legs.
pub struct PolylineIndex {
    pts: Vec<Vec3>,
    origin: Vec3,
    cell: f64,
    dims: [usize; 3],
    cells: Vec<Vec<u32>>,
}

impl PolylineIndex {
    pub fn new(pts: &[Vec3]) -> Self {
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        for p in pts {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if pts.is_empty() {
            lo = Vec3::zeros();
            hi = Vec3::zeros();
        }
        let ext = hi - lo;
        // About 4 m cells, but never more than ~64^3 of them.
        let cell = (ext.max() / 64.0).max(4.0);
        let dims = [0, 1, 2].map(|i| ((ext[i] / cell).floor() as usize + 1).min(1024));
        let mut cells = vec![Vec::new(); dims[0] * dims[1] * dims[2]];
        let mut idx = PolylineIndex {
            pts: pts.to_vec(),
            origin: lo,
            cell,
            dims,
            cells: Vec::new(),
        };
        for (k, w) in pts.windows(2).enumerate() {
            let (a, b) = (w[0].inf(&w[1]), w[0].sup(&w[1]));
            let (ca, cb) = (idx.cell_of(&a), idx.cell_of(&b));
            for i in ca[0]..=cb[0] {
                for j in ca[1]..=cb[1] {
                    for l in ca[2]..=cb[2] {
                        cells[idx.flat([i, j, l])].push(k as u32);
                    }
                }
            }
        }
        idx.cells = cells;
        idx
    }

    fn cell_of(&self, p: &Vec3) -> [usize; 3] {
        [0, 1, 2].map(|i| {
            let c = ((p[i] - self.origin[i]) / self.cell).floor();
            (c.max(0.0) as usize).min(self.dims[i] - 1)
        })
    }

    fn flat(&self, c: [usize; 3]) -> usize {
        (c[0] * self.dims[1] + c[1]) * self.dims[2] + c[2]
    }

    /// Distance from `p` to the nearest point of the polyline.
    pub fn distance(&self, p: &Vec3) -> f64 {
        match self.pts.len() {
            0 => return f64::INFINITY,
            1 => return (p - self.pts[0]).norm(),
            _ => {}
        }
        let mut r = self.cell;
        loop {
            let lo = self.cell_of(&(p - Vec3::repeat(r)));
            let hi = self.cell_of(&(p + Vec3::repeat(r)));
            let mut best = f64::INFINITY;
            for i in lo[0]..=hi[0] {
                for j in lo[1]..=hi[1] {
                    for l in lo[2]..=hi[2] {
                        for &k in &self.cells[self.flat([i, j, l])] {
                            let k = k as usize;
                            best = best
                                .min(point_segment_distance(p, &self.pts[k], &self.pts[k + 1]).0);
                        }
                    }
                }
            }
            // Every leg within `best` of p has its box inside the searched cube when best <= r; and
            // once the cube covers the whole grid, everything was searched.
            let covers_all = lo.iter().all(|&c| c == 0)
                && (0..3).all(|i| hi[i] == self.dims[i] - 1)
                && (0..3).all(|i| {
                    p[i] - r <= self.origin[i]
                        && p[i] + r >= self.origin[i] + self.cell * self.dims[i] as f64
                });
            if best <= r || covers_all {
                return best;
            }
            r *= 2.0;
        }
    }
}

/// Total length of a polyline.
pub fn polyline_length(pts: &[Vec3]) -> f64 {
    pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// `n` points spaced evenly by arc length along a polyline (both ends included).
pub fn resample_by_arc_length(pts: &[Vec3], n: usize) -> Vec<Vec3> {
    if pts.is_empty() || n == 0 {
        return Vec::new();
    }
    if n == 1 || pts.len() == 1 {
        return vec![pts[0]; n];
    }
    let mut cum = Vec::with_capacity(pts.len());
    cum.push(0.0);
    for w in pts.windows(2) {
        cum.push(cum.last().unwrap() + (w[1] - w[0]).norm());
    }
    let total = *cum.last().unwrap();
    let mut out = Vec::with_capacity(n);
    let mut k = 0;
    for i in 0..n {
        let s = total * i as f64 / (n - 1) as f64;
        while k + 2 < cum.len() && cum[k + 1] < s {
            k += 1;
        }
        let len = cum[k + 1] - cum[k];
        let u = if len > 0.0 {
            ((s - cum[k]) / len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(pts[k] + (pts[k + 1] - pts[k]) * u);
    }
    out
}

/// Shares of `values` in the bins given by ascending `edges` (the last bin is open above).
pub fn histogram(values: &[f64], edges: &[f64]) -> Vec<HistogramBin> {
    let n = values.len().max(1) as f64;
    (0..edges.len())
        .map(|b| {
            let lo = edges[b];
            let hi = edges.get(b + 1).copied();
            let count = values
                .iter()
                .filter(|&&v| v >= lo && hi.is_none_or(|h| v < h))
                .count();
            HistogramBin {
                lo_m: lo,
                hi_m: hi,
                share: count as f64 / n,
            }
        })
        .collect()
}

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

/// Spacing of the dense samples used for max deviation and clearance, in metres.
pub const DENSE_SPACING_M: f64 = 0.05;

/// Everything in [`Metrics`] for a finished trajectory, from dense samples the caller already has
/// (the collision loop makes them, spaced by [`DENSE_SPACING_M`]).
#[allow(clippy::too_many_arguments)]
pub fn evaluate_with(
    traj: &Trajectory,
    dense: &DenseSamples,
    route: &[Vec3],
    world: &CollisionWorld,
    margin_m: f64,
    sample_dt_s: f64,
    edges_m: &[f64],
    collisions_detected: u32,
) -> Metrics {
    let index = PolylineIndex::new(route);
    let perp: Vec<f64> = dense.pos.iter().map(|p| index.distance(p)).collect();
    let max_dev = perp.iter().cloned().fold(0.0, f64::max);
    // Arc-length weighted mean: the dense samples are (nearly) evenly spaced along the path.
    let mean_perp = perp.iter().sum::<f64>() / perp.len().max(1) as f64;
    let duration = traj.duration_s();
    let dt = sample_dt_s.max(duration / 1_000_000.0);
    let pairs = deviation_pairs(traj, dense, route, dt);
    let mean_dev = pairs.iter().sum::<f64>() / pairs.len().max(1) as f64;
    let clearance = clearance_along(world, dense, margin_m);
    Metrics {
        collisions_detected,
        mean_deviation_m: mean_dev,
        mean_perpendicular_deviation_m: mean_perp,
        max_deviation_m: max_dev,
        length_m: traj.arc_length(),
        route_length_m: polyline_length(route),
        duration_s: duration,
        reference_duration_s: 0.0,
        min_clearance_m: Some(clearance.min_clearance_m).filter(|c| c.is_finite()),
        max_speed_mps: traj.max_speed(),
        max_accel_mps2: traj.max_accel(),
        segments: traj.len(),
        deviation_histogram: histogram(&pairs, edges_m),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polyline_index_matches_brute_force() {
        let mut rng = crate::rng::SplitMix64::new(7);
        let pts: Vec<Vec3> = (0..60)
            .map(|_| {
                Vec3::new(
                    rng.uniform(0.0, 200.0),
                    rng.uniform(80.0, 110.0),
                    rng.uniform(0.0, 70.0),
                )
            })
            .collect();
        let idx = PolylineIndex::new(&pts);
        for _ in 0..500 {
            let p = Vec3::new(
                rng.uniform(-50.0, 250.0),
                rng.uniform(0.0, 200.0),
                rng.uniform(-10.0, 90.0),
            );
            let brute = pts
                .windows(2)
                .map(|w| point_segment_distance(&p, &w[0], &w[1]).0)
                .fold(f64::INFINITY, f64::min);
            assert!((idx.distance(&p) - brute).abs() < 1e-12, "{p:?}");
        }
    }

    #[test]
    fn resampling_is_even_and_keeps_the_ends() {
        let pts = [
            Vec3::zeros(),
            Vec3::new(10.0, 0.0, 0.0),
            Vec3::new(10.0, 30.0, 0.0),
        ];
        let r = resample_by_arc_length(&pts, 5);
        assert_eq!(r.len(), 5);
        assert!((r[0] - pts[0]).norm() < 1e-12 && (r[4] - pts[2]).norm() < 1e-12);
        assert!((r[1] - Vec3::new(10.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((r[2] - Vec3::new(10.0, 10.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn histogram_shares_sum_to_one_and_the_last_bin_is_open() {
        let h = histogram(
            &[0.0, 4.9, 5.0, 12.0, 25.0, 99.0],
            &[0.0, 5.0, 10.0, 15.0, 20.0],
        );
        assert_eq!(h.len(), 5);
        assert_eq!(h[4].hi_m, None);
        assert!((h[0].share - 2.0 / 6.0).abs() < 1e-12);
        assert!((h[4].share - 2.0 / 6.0).abs() < 1e-12);
        assert!((h.iter().map(|b| b.share).sum::<f64>() - 1.0).abs() < 1e-12);
    }
}
