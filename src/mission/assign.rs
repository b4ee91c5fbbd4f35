//! Trips to drones, minimising the makespan: longest processing time first, then a descent of
//! single moves and pairwise swaps of trips between the busiest drone and the others.
//!
//! A trip's time depends on the drone (it is flown from that drone's base, at its limits), and a
//! drone spends `swap_s` on the ground between two of its trips. Deterministic: ties go to the
//! lower index.

/// `cost[t][d]`: airborne time of trip t flown by drone d, `None` when it does not fit d's battery.
/// Returns the drone of every trip, or `None` when some trip fits no drone.
pub fn assign(cost: &[Vec<Option<f64>>], swap_s: &[f64]) -> Option<Vec<usize>> {
    let drones = swap_s.len();
    let trips = cost.len();
    let min_cost = |t: usize| {
        cost[t]
            .iter()
            .flatten()
            .copied()
            .fold(f64::INFINITY, f64::min)
    };
    let mut order: Vec<usize> = (0..trips).collect();
    order.sort_by(|&a, &b| min_cost(b).total_cmp(&min_cost(a)).then(a.cmp(&b)));
    let mut of = vec![usize::MAX; trips];
    let mut load = vec![0.0; drones];
    let mut count = vec![0usize; drones];
    for &t in &order {
        let mut best: Option<(f64, usize)> = None;
        for d in 0..drones {
            if let Some(c) = cost[t][d] {
                let f = load[d] + c + if count[d] > 0 { swap_s[d] } else { 0.0 };
                if best.is_none_or(|b| f < b.0) {
                    best = Some((f, d));
                }
            }
        }
        let (f, d) = best?;
        of[t] = d;
        load[d] = f;
        count[d] += 1;
    }
    improve(cost, swap_s, &mut of);
    Some(of)
}

/// Finish time of every drone under `of`.
pub fn finishes(cost: &[Vec<Option<f64>>], swap_s: &[f64], of: &[usize]) -> Vec<f64> {
    let mut load = vec![0.0; swap_s.len()];
    let mut count = vec![0usize; swap_s.len()];
    for (t, &d) in of.iter().enumerate() {
        load[d] += cost[t][d].unwrap_or(f64::INFINITY);
        count[d] += 1;
    }
    for d in 0..swap_s.len() {
        if count[d] > 1 {
            load[d] += swap_s[d] * (count[d] - 1) as f64;
        }
    }
    load
}

/// (makespan, total) of an assignment: what the descent lowers, in that order.
fn score(cost: &[Vec<Option<f64>>], swap_s: &[f64], of: &[usize]) -> (f64, f64) {
    let f = finishes(cost, swap_s, of);
    let total: f64 = of
        .iter()
        .enumerate()
        .map(|(t, &d)| cost[t][d].unwrap_or(f64::INFINITY))
        .sum();
    (f.iter().copied().fold(0.0, f64::max), total)
}

fn better(a: (f64, f64), b: (f64, f64)) -> bool {
    a.0 < b.0 - 1e-9 || (a.0 <= b.0 + 1e-9 && a.1 < b.1 - 1e-9)
}

fn improve(cost: &[Vec<Option<f64>>], swap_s: &[f64], of: &mut [usize]) {
    let trips = of.len();
    let drones = swap_s.len();
    let mut cur = score(cost, swap_s, of);
    for _ in 0..200 {
        let f = finishes(cost, swap_s, of);
        let busiest = (0..drones)
            .max_by(|&a, &b| f[a].total_cmp(&f[b]).then(b.cmp(&a)))
            .unwrap_or(0);
        let mut found = false;
        'search: for t in 0..trips {
            if of[t] != busiest {
                continue;
            }
            // Move t elsewhere.
            for d in 0..drones {
                if d == busiest || cost[t][d].is_none() {
                    continue;
                }
                of[t] = d;
                let s = score(cost, swap_s, of);
                if better(s, cur) {
                    cur = s;
                    found = true;
                    break 'search;
                }
                of[t] = busiest;
            }
            // Swap t with a trip u of another drone.
            for u in 0..trips {
                let d = of[u];
                if d == busiest || cost[t][d].is_none() || cost[u][busiest].is_none() {
                    continue;
                }
                of[t] = d;
                of[u] = busiest;
                let s = score(cost, swap_s, of);
                if better(s, cur) {
                    cur = s;
                    found = true;
                    break 'search;
                }
                of[t] = busiest;
                of[u] = d;
            }
        }
        if !found {
            break;
        }
    }
}
