//! Departure times that keep drones `separation_m` apart at every instant, proven.
//!
//! Every sortie is sampled at `dt` in its own mission time (the dwell inserted as hovers), and
//! departures are whole multiples of `dt`, so two sorties' samples fall on the same instants.
//! Between two samples each drone moves at most `v dt / 2` from the nearer one (`v` its proven
//! speed bound), so the distance is at least min(d_k, d_k+1) - (v1 + v2) dt / 2: that bound is
//! what must reach the separation. A parked drone is on its pad whenever it is not flying; every
//! sortie is planned around the other pads, so `pad_distance` proves it once, for all times.
//!
//! The schedule is greedy and deterministic: the drone whose next sortie is ready first (ties: the
//! lower drone index) takes off at the first instant, in steps of `STEP_S`, at which that sortie
//! keeps the separation from every sortie already scheduled. It terminates: once it departs after
//! every scheduled landing nothing overlaps. Derivation: docs/missions.md.

use crate::cancel::{Cancel, Stop};
use crate::math::Vec3;
use crate::traj::Trajectory;

/// How far a departure moves per try, seconds.
pub const STEP_S: f64 = 1.0;

/// One sortie as the scheduler sees it.
pub struct Flight {
    /// Positions at local times k dt, k = 0..=ceil(duration / dt) (the last clamped at landing).
    pub samples: Vec<Vec3>,
    /// Proven bound on its speed, m/s.
    pub vmax_mps: f64,
    pub duration_s: f64,
}

/// Samples a trajectory in mission time: the vehicle hovers `dwell_s` at each trajectory time of
/// `passages_s` (ascending), so after the k-th passage its trajectory runs k dwell late.
pub fn sample(
    traj: &Trajectory,
    passages_s: &[f64],
    dwell_s: f64,
    dt: f64,
    vmax_mps: f64,
) -> Flight {
    let t_end = traj.duration_s();
    let duration_s = t_end + dwell_s * passages_s.len() as f64;
    let n = (duration_s / dt - 1e-9).ceil().max(0.0) as usize;
    let ev = traj.evaluator();
    let mut samples = Vec::with_capacity(n + 1);
    let mut done = 0usize;
    for k in 0..=n {
        let t = k as f64 * dt;
        while done < passages_s.len() && t >= passages_s[done] + (done + 1) as f64 * dwell_s {
            done += 1;
        }
        let tau = if done < passages_s.len() && t >= passages_s[done] + done as f64 * dwell_s {
            passages_s[done]
        } else {
            t - done as f64 * dwell_s
        };
        samples.push(ev.eval(tau.clamp(0.0, t_end), 0));
    }
    Flight {
        samples,
        vmax_mps,
        duration_s,
    }
}

/// The proven least distance between flights `a` and `b` departing at ticks `a0` and `b0` (of
/// `dt`) while both are airborne, or `None` when they are never airborne together.
pub fn min_distance(a: &Flight, a0: i64, b: &Flight, b0: i64, dt: f64) -> Option<f64> {
    let lo = a0.max(b0);
    let hi = (a0 + a.samples.len() as i64 - 1).min(b0 + b.samples.len() as i64 - 1);
    if lo > hi {
        return None;
    }
    let d = |g: i64| (a.samples[(g - a0) as usize] - b.samples[(g - b0) as usize]).norm();
    if lo == hi {
        return Some(d(lo));
    }
    let slack = (a.vmax_mps + b.vmax_mps) * dt / 2.0;
    let mut best = f64::INFINITY;
    let mut prev = d(lo);
    for g in lo + 1..=hi {
        let cur = d(g);
        best = best.min(prev.min(cur) - slack);
        prev = cur;
    }
    Some(best.max(0.0))
}

/// The proven least distance between flight `a` and a drone parked at `pad`, at any departure.
pub fn pad_distance(a: &Flight, pad: &Vec3, dt: f64) -> f64 {
    let slack = a.vmax_mps * dt / 2.0;
    let d = |q: &Vec3| (q - pad).norm();
    match a.samples.as_slice() {
        [] => f64::INFINITY,
        [only] => d(only),
        s => s
            .windows(2)
            .map(|w| d(&w[0]).min(d(&w[1])) - slack)
            .fold(f64::INFINITY, f64::min)
            .max(0.0),
    }
}

/// Departure tick of every flight. `per_drone[d]` lists drone d's flights in flying order; a drone
/// waits `swap_s[d]` on the ground between two of them.
pub fn schedule(
    flights: &[Flight],
    per_drone: &[Vec<usize>],
    swap_s: &[f64],
    dt: f64,
    separation_m: f64,
    cancel: &Cancel,
) -> Result<Vec<i64>, Stop> {
    let mut depart = vec![i64::MIN; flights.len()];
    let mut scheduled: Vec<usize> = Vec::new();
    let mut next = vec![0usize; per_drone.len()];
    let mut ready = vec![0i64; per_drone.len()];
    let step = ((STEP_S / dt).round() as i64).max(1);
    while let Some(d) = (0..per_drone.len())
        .filter(|&d| next[d] < per_drone[d].len())
        .min_by_key(|&d| (ready[d], d))
    {
        cancel.check()?;
        let f = per_drone[d][next[d]];
        let last_end = scheduled
            .iter()
            .map(|&q| depart[q] + flights[q].samples.len() as i64)
            .max()
            .unwrap_or(i64::MIN);
        let mut t = ready[d];
        while t <= last_end
            && scheduled.iter().any(|&q| {
                min_distance(&flights[f], t, &flights[q], depart[q], dt)
                    .is_some_and(|m| m < separation_m)
            })
        {
            t += step;
        }
        depart[f] = t;
        scheduled.push(f);
        next[d] += 1;
        let land = t as f64 * dt + flights[f].duration_s + swap_s[d];
        ready[d] = (land / dt - 1e-9).ceil() as i64;
    }
    Ok(depart)
}
