//! A proven lower bound on the makespan of any schedule of the mission's points with its fleet.
//!
//! Every figure is a relaxation of what any sortie must fly: straight lines (shortened by the
//! inspection tolerance at each point), at the drone's speed limit, from rest at the base; the
//! dwell at every point; the swaps that the batteries force. The bound is the largest of the
//! farthest point's out-and-back and the total work shared by the drones. It holds for the
//! flown trajectories and for the travel-time estimates, which only add to these figures.
//! Derivation: docs/missions.md.

use super::prepare::PreparedMission;
use crate::math::Vec3;

/// Least time to cover `len` metres from rest under `vmax` and `amax` (free speed at the end).
fn from_rest_s(len: f64, vmax: f64, amax: f64) -> f64 {
    if len <= 0.0 {
        return 0.0;
    }
    let ramp = vmax * vmax / (2.0 * amax);
    if len >= ramp {
        vmax / amax + (len - ramp) / vmax
    } else {
        (2.0 * len / amax).sqrt()
    }
}

/// The bound, seconds (0 without points).
pub(super) fn lower_bound_s(p: &PreparedMission) -> f64 {
    let n = p.points.len();
    let nd = p.drones.len();
    if n == 0 || nd == 0 {
        return 0.0;
    }
    let pos: Vec<Vec3> = p.points.iter().map(|(_, q)| *q).collect();
    let vfast = p
        .drones
        .iter()
        .map(|d| d.params.vmax_mps)
        .fold(0.0, f64::max);
    let tol = p
        .drones
        .iter()
        .map(|d| d.params.inspection_tolerance_m)
        .fold(0.0, f64::max);
    // Per point: the cheapest leg from any base (over the drones), and the cheapest out-and-back.
    let base_leg = |q: &Vec3| {
        p.drones
            .iter()
            .map(|d| {
                let l = ((q - d.base).norm() - tol).max(0.0);
                from_rest_s(l, d.params.vmax_mps, d.params.amax_mps2)
            })
            .fold(f64::INFINITY, f64::min)
    };
    let mut farthest: f64 = 0.0;
    let mut work = 0.0;
    for (i, q) in pos.iter().enumerate() {
        let b = base_leg(q);
        farthest = farthest.max(2.0 * b + p.dwell_s);
        // Each point has two legs in its sortie (to the base or to another point; a single-point
        // sortie uses the base leg twice). Half of the two cheapest counts every leg at most once.
        let (mut c1, mut c2) = (b, b);
        for (j, r) in pos.iter().enumerate() {
            if j == i {
                continue;
            }
            let t = ((q - r).norm() - 2.0 * tol).max(0.0) / vfast;
            if t < c1 {
                c2 = c1;
                c1 = t;
            } else if t < c2 {
                c2 = t;
            }
        }
        work += 0.5 * (c1 + c2) + p.dwell_s;
    }
    // Sorties the batteries force: each lasts at most its drone's usable endurance (proven only
    // for drones given by endurance_s), and a drone swaps between two of its own.
    let swaps = if p.drones.iter().all(|d| d.battery.is_none()) {
        let longest = p.drones.iter().map(|d| d.usable_s).fold(0.0, f64::max);
        let swap = p
            .drones
            .iter()
            .map(|d| d.swap_s)
            .fold(f64::INFINITY, f64::min);
        let sorties = (work / longest - 1e-9).ceil().max(1.0);
        (sorties - nd as f64).max(0.0) * swap
    } else {
        0.0
    };
    farthest.max((work + swaps) / nd as f64)
}
