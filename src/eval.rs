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
///
/// "Dense" below means the samples of [`DenseSamples`], spaced at most [`DENSE_SPACING_M`] (5 cm)
/// apart along the path (proven with each segment's exact speed bound): a sampled extremum is then
/// within half that spacing of the true one.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Metrics {
    /// The paper's "Number of Collisions Detected": the segments the collision loop found too close to
    /// an obstacle or outside the flight volume, summed over its rounds (each was repaired by
    /// inserting its leg's midpoint). Includes `volume_exits`.
    pub collisions_detected: u32,
    /// The paper's delta_dF: mean distance between paired points. Between consecutive joints of the
    /// trajectory that lie on the route, trajectory and route are each resampled by arc length with
    /// as many points as the trajectory has samples at `sample_dt_s` there (see `deviation_pairs`).
    pub mean_deviation_m: f64,
    /// Mean distance from the trajectory to the nearest point of the route, weighted by arc length
    /// (trapezoidal rule over the dense samples).
    pub mean_perpendicular_deviation_m: f64,
    /// Largest distance from the dense samples to the nearest point of the route (the true maximum is
    /// at most 2.5 cm more).
    pub max_deviation_m: f64,
    /// Length of the trajectory (adaptive quadrature of the speed), metres.
    pub length_m: f64,
    /// Length of the straight route (inspection points and A* detours), metres.
    pub route_length_m: f64,
    pub duration_s: f64,
    /// The time-optimal reference over the route at the same vmax, amax and corridor half-width
    /// (`traj::reference`), so `duration_s / reference_duration_s` says how close to minimum time
    /// the flight is. Set by the pipeline (0 from `evaluate_with` alone).
    #[serde(default)]
    pub reference_duration_s: f64,
    /// Smallest distance from the dense samples to any obstacle (the true minimum is at least this
    /// minus 2.5 cm; the collision loop keeps it at or above the margin); `null` when the scene has
    /// no obstacle.
    #[schema(required = true)]
    pub min_clearance_m: Option<f64>,
    /// Smallest signed distance from the trajectory to the flight volume's six faces over every
    /// instant, proven by Bernstein branch and bound on each axis polynomial (not sampled): negative
    /// means outside (then minus the largest excess over a face). Within 1e-9 m of the true value.
    #[serde(default)]
    pub min_volume_clearance_m: f64,
    /// Segments the collision loop found leaving the flight volume, summed over its rounds (each
    /// repaired like an obstacle hit; also counted in `collisions_detected`).
    #[serde(default)]
    pub volume_exits: u32,
    /// Vulnerable points on the route that the trajectory passes within `params.inspection_tolerance_m`
    /// of (see `PlanResult.inspections`).
    #[serde(default)]
    pub points_inspected: u32,
    /// Vulnerable points on the route that it does not.
    #[serde(default)]
    pub points_missed: u32,
    /// Proven upper bound on the speed (Bernstein bound of |v|^2 per segment).
    pub max_speed_mps: f64,
    /// Proven upper bound on |acceleration|.
    pub max_accel_mps2: f64,
    /// Polynomial pieces of the trajectory.
    pub segments: usize,
    /// Shares of the delta_dF pairs per bin of `params.histogram_edges_m`.
    pub deviation_histogram: Vec<HistogramBin>,
}

/// How close the trajectory comes to one vulnerable point's inspection position.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Inspection {
    /// The vulnerable point's id.
    pub id: String,
    /// Where the vehicle should inspect it from (the route waypoint labelled with `id`), [x, y, z] m.
    pub position: [f64; 3],
    /// Smallest distance from the trajectory to `position` over the whole flight, metres (dense
    /// samples refined on the polynomial; accurate to well under 1 mm).
    pub closest_approach_m: f64,
    /// When that closest approach happens, seconds from take-off.
    pub time_s: f64,
    /// `closest_approach_m <= params.inspection_tolerance_m`.
    pub inspected: bool,
}

use crate::math::{Vec3, point_segment_distance};
use crate::scene::FlightVolume;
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
    // Consecutive samples mostly share their nearest obstacle: each query starts from the last one's.
    let mut hint = 0;
    let mut clearance = |p: &Vec3| {
        let (c, h) = world.clearance_from(p, hint);
        hint = h;
        c
    };
    // A coarse first pass bounds the minimum from above, so the skipping below bites early.
    for p in s.pos.iter().step_by(COARSE_STRIDE) {
        best = best.min(clearance(p));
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
        let c = clearance(&s.pos[k]);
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
            0 => f64::INFINITY,
            1 => (p - self.pts[0]).norm(),
            _ => self.nearest(p).0,
        }
    }

    fn leg_distance(&self, p: &Vec3, k: usize) -> f64 {
        point_segment_distance(p, &self.pts[k], &self.pts[k + 1]).0
    }

    /// [`Self::distance`] of every point of `pts`, which are consecutive samples of a path: each
    /// query starts from the distance r to the leg nearest the previous point, and only the cells
    /// that meet the cube of half-width r around the point can hold a nearer leg (a leg nearer than r
    /// has its nearest point, hence part of its box, inside that cube). The values are the same
    /// minima over the same leg distances as `distance` gives, with a search of a few cells instead
    /// of a cube of at least 3 x 3 x 3 cells.
    pub fn distances(&self, pts: &[Vec3]) -> Vec<f64> {
        if self.pts.len() < 2 {
            return pts.iter().map(|p| self.distance(p)).collect();
        }
        let mut hint: Option<usize> = None;
        pts.iter()
            .map(|p| {
                let Some(h) = hint else {
                    let (d, k) = self.nearest(p);
                    hint = Some(k);
                    return d;
                };
                let (mut best, mut bk) = (self.leg_distance(p, h), h);
                // Widened a little so that round-off at the cube's faces cannot hide a leg.
                let r = best * (1.0 + 1e-9) + 1e-9;
                if !r.is_finite() {
                    let (d, k) = self.nearest(p);
                    hint = Some(k);
                    return d;
                }
                let lo = self.cell_of(&(p - Vec3::repeat(r)));
                let hi = self.cell_of(&(p + Vec3::repeat(r)));
                for i in lo[0]..=hi[0] {
                    for j in lo[1]..=hi[1] {
                        for l in lo[2]..=hi[2] {
                            for &k in &self.cells[self.flat([i, j, l])] {
                                let d = self.leg_distance(p, k as usize);
                                if d < best {
                                    best = d;
                                    bk = k as usize;
                                }
                            }
                        }
                    }
                }
                hint = Some(bk);
                best
            })
            .collect()
    }

    /// The nearest leg of a polyline of at least two points: (distance, leg index).
    fn nearest(&self, p: &Vec3) -> (f64, usize) {
        let mut r = self.cell;
        loop {
            let lo = self.cell_of(&(p - Vec3::repeat(r)));
            let hi = self.cell_of(&(p + Vec3::repeat(r)));
            let mut best = f64::INFINITY;
            let mut best_k = 0;
            for i in lo[0]..=hi[0] {
                for j in lo[1]..=hi[1] {
                    for l in lo[2]..=hi[2] {
                        for &k in &self.cells[self.flat([i, j, l])] {
                            let d = self.leg_distance(p, k as usize);
                            if d < best {
                                best = d;
                                best_k = k as usize;
                            }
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
                return (best, best_k);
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

/// Exits below this depth (metres) are solver round-off, not exits: an exact corridor answer meets
/// its bounds to about 1e-9 m.
pub const VOLUME_TOL_M: f64 = 1e-6;

/// What the proven walk over the volume's faces found.
#[derive(Clone, Debug, PartialEq)]
pub struct VolumeReport {
    /// Smallest signed distance to the six faces over every instant (negative outside), a proven
    /// lower bound within 1e-9 m of the true minimum; infinite for an empty trajectory.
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
        min_clearance_m: best,
        at_s,
        exiting_segments: exiting,
    }
}

/// Closest approach of the trajectory to `p`: (distance, time). The dense samples bound it to half
/// their spacing; every sample that could hold the minimum is then refined by golden-section search
/// on the polynomial between its neighbours.
pub fn closest_approach(traj: &Trajectory, dense: &DenseSamples, p: &Vec3) -> (f64, f64) {
    closest_approach_in(traj, dense, &SampleRuns::new(dense), p)
}

/// The dense samples grouped by segment, with each group's bounding box: a box's distance to a
/// point is a lower bound on the distance of each of its samples, so [`closest_approach_in`] only
/// measures the samples of the few segments near the point.
struct SampleRuns {
    /// Sample index range [start, end) of each run.
    range: Vec<(usize, usize)>,
    lo: Vec<Vec3>,
    hi: Vec<Vec3>,
    /// The largest step bound of all samples.
    step: f64,
}

impl SampleRuns {
    fn new(dense: &DenseSamples) -> Self {
        let mut runs = SampleRuns {
            range: Vec::new(),
            lo: Vec::new(),
            hi: Vec::new(),
            step: dense.step_bound_m.iter().cloned().fold(0.0, f64::max),
        };
        let mut k = 0;
        while k < dense.len() {
            let seg = dense.segment[k];
            let start = k;
            let (mut lo, mut hi) = (dense.pos[k], dense.pos[k]);
            while k < dense.len() && dense.segment[k] == seg {
                lo = lo.inf(&dense.pos[k]);
                hi = hi.sup(&dense.pos[k]);
                k += 1;
            }
            runs.range.push((start, k));
            runs.lo.push(lo);
            runs.hi.push(hi);
        }
        runs
    }

    /// A lower bound on |q - p| over the samples q of run `r` (the same subtractions, squares and
    /// sums as the norm, each monotone, on per-axis gaps no larger than the samples' own).
    fn lower_bound(&self, r: usize, p: &Vec3) -> f64 {
        let g = |a: usize| (self.lo[r][a] - p[a]).max(p[a] - self.hi[r][a]).max(0.0);
        let (x, y, z) = (g(0), g(1), g(2));
        (x * x + y * y + z * z).sqrt() * (1.0 - 1e-12)
    }
}

/// Golden-section search of `dist` on [lo, hi] down to 1e-9 s (at most 60 steps): the better of
/// the last two probes, as (t, value). The probe order is fixed, so the answer is deterministic.
fn golden_min(mut lo: f64, mut hi: f64, dist: &impl Fn(f64) -> f64) -> (f64, f64) {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut f1, mut f2) = (dist(x1), dist(x2));
    for _ in 0..60 {
        if hi - lo <= 1e-9 {
            break;
        }
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = dist(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = dist(x2);
        }
    }
    if f1 <= f2 { (x1, f1) } else { (x2, f2) }
}

/// [`closest_approach`] with the samples' runs already built. The same result as measuring every
/// sample: the samples it skips are provably farther than `best + step`, so they could neither be
/// the nearest sample nor a candidate for refinement, and the candidates are refined in the same
/// order.
fn closest_approach_in(
    traj: &Trajectory,
    dense: &DenseSamples,
    runs: &SampleRuns,
    p: &Vec3,
) -> (f64, f64) {
    if dense.is_empty() {
        return (f64::INFINITY, 0.0);
    }
    let n = dense.len();
    let d = |k: usize| (dense.pos[k] - p).norm();
    let bounds: Vec<f64> = (0..runs.range.len())
        .map(|r| runs.lower_bound(r, p))
        .collect();
    let mut order: Vec<usize> = (0..runs.range.len()).collect();
    order.sort_by(|&a, &b| bounds[a].total_cmp(&bounds[b]).then(a.cmp(&b)));
    // The nearest sample (the first one on ties), from the runs nearest first.
    let (mut best, mut best_k) = (f64::INFINITY, 0);
    for &r in &order {
        if bounds[r] > best {
            break;
        }
        for k in runs.range[r].0..runs.range[r].1 {
            let v = d(k);
            if v < best || (v == best && k < best_k) {
                best = v;
                best_k = k;
            }
        }
    }
    let step = runs.step;
    let mut out = (best, dense.t[best_k]);
    let dist = |t: f64| (traj.position(t) - p).norm();
    for (&(start, end), &bound) in runs.range.iter().zip(&bounds) {
        if bound > best + step {
            continue;
        }
        for k in start..end {
            // The true minimum is within step / 2 of some sample, so only samples this close can
            // hold it; and only local minima of the samples (a minimum between k and k + 1 shows at
            // one of them).
            let dk = d(k);
            if dk > best + step {
                continue;
            }
            let local = (k == 0 || dk <= d(k - 1)) && (k + 1 == n || dk <= d(k + 1));
            if !local {
                continue;
            }
            let (lo, hi) = (dense.t[k.saturating_sub(1)], dense.t[(k + 1).min(n - 1)]);
            let (t, v) = golden_min(lo, hi, &dist);
            if v < out.0 {
                out = (v, t);
            }
        }
    }
    out
}

/// One [`Inspection`] per route waypoint whose label `is_point` accepts (the vulnerable points), in
/// route order, and the counts (inspected, missed).
pub fn inspections(
    traj: &Trajectory,
    dense: &DenseSamples,
    route: &[Vec3],
    labels: &[Option<String>],
    is_point: &dyn Fn(&str) -> bool,
    tolerance_m: f64,
) -> (Vec<Inspection>, u32, u32) {
    let mut out = Vec::new();
    let runs = SampleRuns::new(dense);
    for (p, l) in route.iter().zip(labels) {
        let Some(id) = l.as_deref().filter(|id| is_point(id)) else {
            continue;
        };
        let (d, t) = closest_approach_in(traj, dense, &runs, p);
        out.push(Inspection {
            id: id.to_string(),
            position: [p.x, p.y, p.z],
            closest_approach_m: d,
            time_s: t,
            inspected: d <= tolerance_m,
        });
    }
    let hit = out.iter().filter(|i| i.inspected).count() as u32;
    let missed = out.len() as u32 - hit;
    (out, hit, missed)
}

/// Spacing of the dense samples used for max deviation and clearance, in metres.
pub const DENSE_SPACING_M: f64 = 0.05;

/// Everything in [`Metrics`] but the volume and coverage figures (see [`volume_clearance`] and
/// [`inspections`]) for a finished trajectory, from dense samples the caller already has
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
    let perp = index.distances(&dense.pos);
    let max_dev = perp.iter().cloned().fold(0.0, f64::max);
    let mean_perp = arc_length_mean(&dense.pos, &perp);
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
        // Filled in by the pipeline, which knows the volume and the vulnerable points.
        ..Default::default()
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

    /// One segment per (power coefficients on each axis, duration).
    fn traj(segs: &[([[f64; 8]; 3], f64)]) -> Trajectory {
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

    /// A wiggly trajectory through random points (cubic pieces), for the pruned searches below.
    fn wiggly(seed: u64, pieces: usize) -> (Trajectory, Vec<Vec3>) {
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

    #[test]
    fn batched_distances_are_the_single_queries_bit_for_bit() {
        let (t, pts) = wiggly(11, 25);
        let dense = DenseSamples::new(&t, 0.05);
        let idx = PolylineIndex::new(&pts);
        let batch = idx.distances(&dense.pos);
        assert_eq!(batch.len(), dense.len());
        for (p, d) in dense.pos.iter().zip(&batch) {
            assert_eq!(d.to_bits(), idx.distance(p).to_bits(), "{p:?}");
        }
    }

    /// The search of `closest_approach` over every sample, without pruning.
    fn closest_approach_brute(traj: &Trajectory, dense: &DenseSamples, p: &Vec3) -> (f64, f64) {
        let d: Vec<f64> = dense.pos.iter().map(|q| (q - p).norm()).collect();
        let (mut best_k, mut best) = (0, f64::INFINITY);
        for (k, &v) in d.iter().enumerate() {
            if v < best {
                best = v;
                best_k = k;
            }
        }
        let step = dense.step_bound_m.iter().cloned().fold(0.0, f64::max);
        let mut out = (best, dense.t[best_k]);
        let n = d.len();
        let dist = |t: f64| (traj.position(t) - p).norm();
        for k in 0..n {
            let local = (k == 0 || d[k] <= d[k - 1]) && (k + 1 == n || d[k] <= d[k + 1]);
            if !local || d[k] > best + step {
                continue;
            }
            let (lo, hi) = (dense.t[k.saturating_sub(1)], dense.t[(k + 1).min(n - 1)]);
            let (t, v) = golden_min(lo, hi, &dist);
            if v < out.0 {
                out = (v, t);
            }
        }
        out
    }

    #[test]
    fn pruned_closest_approach_is_the_full_search_bit_for_bit() {
        let (t, pts) = wiggly(12, 20);
        let dense = DenseSamples::new(&t, 0.05);
        let mut rng = crate::rng::SplitMix64::new(13);
        // The waypoints themselves (approach ~0), and points around the path.
        let mut queries = pts.clone();
        queries.extend((0..40).map(|_| {
            Vec3::new(
                rng.uniform(-10.0, 130.0),
                rng.uniform(-10.0, 50.0),
                rng.uniform(-10.0, 60.0),
            )
        }));
        for p in &queries {
            let (d, at) = closest_approach(&t, &dense, p);
            let (bd, bat) = closest_approach_brute(&t, &dense, p);
            assert_eq!(
                (d.to_bits(), at.to_bits()),
                (bd.to_bits(), bat.to_bits()),
                "{p:?}"
            );
        }
    }

    #[test]
    fn closest_approach_is_refined_between_the_samples() {
        // A straight line at 2 m/s along x, passing 0.3 m from p at t = 3.7 s.
        let mut a = [[0.0; 8]; 3];
        a[0][1] = 2.0;
        let t = traj(&[(a, 10.0)]);
        let p = Vec3::new(7.4, 0.3, 0.0);
        // Coarse samples (1 m apart): the refinement still finds the exact approach.
        let dense = DenseSamples::new(&t, 1.0);
        let (d, at) = closest_approach(&t, &dense, &p);
        assert!((d - 0.3).abs() < 1e-9, "{d}");
        assert!((at - 3.7).abs() < 1e-6, "{at}");
        let labels = vec![Some("P".to_string()), Some("Q".to_string()), None];
        let route = vec![p, Vec3::new(20.0, 0.0, 0.0), Vec3::new(0.0, 5.0, 0.0)];
        let (ins, hit, missed) =
            inspections(&t, &dense, &route, &labels, &|id| id != "start", 0.25);
        assert_eq!((hit, missed), (1, 1));
        assert_eq!(ins.len(), 2);
        assert!(!ins[0].inspected && ins[1].inspected);
        assert!(ins[1].closest_approach_m < 1e-9 && (ins[1].time_s - 10.0).abs() < 1e-6);
    }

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
