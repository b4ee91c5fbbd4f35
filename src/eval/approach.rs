//! Closest approach of a trajectory to a point, and the inspections of the vulnerable points
//! built from it.

use super::dense::DenseSamples;
use super::metrics::Inspection;
use crate::math::Vec3;
use crate::traj::Trajectory;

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::testing::{traj, wiggly};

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
}
