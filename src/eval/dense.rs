//! Dense samples of a trajectory, spaced by a proven bound on the path length between them, and
//! the clearance walk over them that finds the segments too close to an obstacle.

use crate::math::Vec3;
use crate::scene::collision::CollisionWorld;
use crate::traj::Trajectory;

/// Spacing of the dense samples used for max deviation and clearance, in metres.
pub const DENSE_SPACING_M: f64 = 0.05;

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
