//! The giant tour (one order through every point) and its optimal cut into battery-sized trips.
//!
//! `improve` is a deterministic 2-opt and or-opt descent on path lengths over neighbour lists
//! (the `NEIGHBOURS` nearest points by straight-line distance), first improvement, scanning in
//! index order: no randomness, so the same request gives the same tour. A candidate move is only
//! priced on real paths (possibly A*) when its straight-line lower bound could gain.
//!
//! `split` is Prins' split: a shortest path over the tour where an arc i -> j is the trip that
//! inspects tour[i..j] from the best drone's base, allowed when its estimate fits that drone's
//! battery and a cap. O(n L D) for trips of at most L points and D drones.

use super::estimate::Paths;
use crate::cancel::{Cancel, Stop};

const NEIGHBOURS: usize = 10;
/// Bound on improvement passes (each pass is O(n K)); the descent usually stops well before.
const MAX_PASSES: usize = 50;

/// Length of the open path through `tour`.
fn path_length(paths: &mut Paths, tour: &[usize], cancel: &Cancel) -> Result<f64, Stop> {
    let mut l = 0.0;
    for w in tour.windows(2) {
        l += paths.quick_length(w[0], w[1], cancel)?;
    }
    Ok(l)
}

/// Improves an open path through the points `tour` (node indices into `paths`) by 2-opt and
/// or-opt moves; returns a tour never longer than the input.
pub fn improve(paths: &mut Paths, tour: &[usize], cancel: &Cancel) -> Result<Vec<usize>, Stop> {
    let n = tour.len();
    let mut t = tour.to_vec();
    if n < 4 {
        return Ok(t);
    }
    // Neighbour lists by straight-line distance, ties by index.
    let nbrs: Vec<Vec<usize>> = tour
        .iter()
        .map(|&a| {
            let mut v: Vec<(f64, usize)> = tour
                .iter()
                .filter(|&&b| b != a)
                .map(|&b| (paths.euclid(a, b), b))
                .collect();
            v.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
            v.truncate(NEIGHBOURS);
            v.into_iter().map(|(_, b)| b).collect()
        })
        .collect();
    // Node -> its slot in `tour` (neighbour lists are per slot of the input).
    let max_node = *tour.iter().max().expect("non-empty");
    let mut slot_of = vec![usize::MAX; max_node + 1];
    for (k, &a) in tour.iter().enumerate() {
        slot_of[a] = k;
    }
    let mut pos = vec![0usize; max_node + 1];
    let eps = 1e-9;
    for _ in 0..MAX_PASSES {
        cancel.check()?;
        let mut improved = false;
        // 2-opt: reverse t[i+1..=j], replacing (t[i], t[i+1]) and (t[j], t[j+1]) by (t[i], t[j])
        // and (t[i+1], t[j+1]); at the path's end only one edge changes.
        for i in 0..n - 1 {
            for (k, &a) in t.iter().enumerate() {
                pos[a] = k;
            }
            let (a, b) = (t[i], t[i + 1]);
            let d_ab = paths.quick_length(a, b, cancel)?;
            for &c in &nbrs[slot_of[a]] {
                let j = pos[c];
                if j <= i + 1 {
                    continue;
                }
                let d_end = if j + 1 < n {
                    let d = t[j + 1];
                    // Lower bound first: straight lines never beat real paths.
                    if paths.euclid(a, c) + paths.euclid(b, d)
                        >= d_ab + paths.quick_length(c, d, cancel)? - eps
                    {
                        continue;
                    }
                    paths.quick_length(b, d, cancel)? - paths.quick_length(c, d, cancel)?
                } else {
                    if paths.euclid(a, c) >= d_ab - eps {
                        continue;
                    }
                    0.0
                };
                let gain = d_ab - paths.quick_length(a, c, cancel)? - d_end;
                if gain > eps {
                    t[i + 1..=j].reverse();
                    improved = true;
                    break;
                }
            }
        }
        // Or-opt: move a run of 1..=3 points (either way round) next to a neighbour.
        for len in 1..=3usize {
            let mut s = 0;
            while s + len <= n {
                let e = s + len - 1;
                let before = if s > 0 { Some(t[s - 1]) } else { None };
                let after = if e + 1 < n { Some(t[e + 1]) } else { None };
                let (first, last) = (t[s], t[e]);
                let mut removed = 0.0;
                if let Some(p) = before {
                    removed += paths.quick_length(p, first, cancel)?;
                }
                if let Some(q) = after {
                    removed += paths.quick_length(last, q, cancel)?;
                }
                if let (Some(p), Some(q)) = (before, after) {
                    removed -= paths.quick_length(p, q, cancel)?;
                }
                let mut best: Option<(f64, usize, bool)> = None;
                for (k, &x) in t.iter().enumerate() {
                    pos[x] = k;
                }
                // Insert between t[g] and t[g + 1] (g outside the run), next to a neighbour.
                for &c in &nbrs[slot_of[first]] {
                    let g0 = pos[c];
                    for g in [g0.wrapping_sub(1), g0] {
                        if g >= n - 1 || (g + 1 >= s && g <= e) {
                            continue;
                        }
                        let (u, v) = (t[g], t[g + 1]);
                        let d_uv = paths.quick_length(u, v, cancel)?;
                        for rev in [false, true] {
                            let (h, k) = if rev { (last, first) } else { (first, last) };
                            if paths.euclid(u, h) + paths.euclid(k, v) - d_uv >= removed - eps {
                                continue;
                            }
                            let added = paths.quick_length(u, h, cancel)?
                                + paths.quick_length(k, v, cancel)?
                                - d_uv;
                            let gain = removed - added;
                            if gain > eps && best.is_none_or(|b| gain > b.0 + eps) {
                                best = Some((gain, g, rev));
                            }
                        }
                    }
                }
                if let Some((_, g, rev)) = best {
                    let mut run: Vec<usize> = t[s..=e].to_vec();
                    if rev {
                        run.reverse();
                    }
                    let (u, v) = (t[g], t[g + 1]);
                    let mut rest: Vec<usize> = t[..s].iter().chain(&t[e + 1..]).copied().collect();
                    let at = rest
                        .windows(2)
                        .position(|w| w[0] == u && w[1] == v)
                        .expect("the insertion edge survives the removal");
                    rest.splice(at + 1..at + 1, run);
                    t = rest;
                    improved = true;
                }
                s += 1;
            }
        }
        if !improved {
            break;
        }
    }
    // Never longer than the input (each move gains, but guard against round-off).
    if path_length(paths, &t, cancel)? <= path_length(paths, tour, cancel)? {
        Ok(t)
    } else {
        Ok(tour.to_vec())
    }
}

/// A trip: the points at tour positions `start..end`.
#[derive(Clone, Debug, PartialEq)]
pub struct Trip {
    pub start: usize,
    pub end: usize,
}

/// Prins' split of a tour of `n` points into trips. `cost(i, j)` is the estimated airborne time
/// of a trip over tour positions i..j (exclusive end) from the best drone allowed to fly it, or
/// `None` when no drone may (over battery or `cap`); it must be allowed for j = i + 1 or the
/// point is unreachable, and the split fails with that point's position.
pub fn split(
    n: usize,
    mut cost: impl FnMut(usize, usize) -> Option<f64>,
) -> Result<Vec<Trip>, usize> {
    let mut best = vec![f64::INFINITY; n + 1];
    let mut from = vec![usize::MAX; n + 1];
    best[0] = 0.0;
    for i in 0..n {
        if !best[i].is_finite() {
            return Err(i.saturating_sub(1));
        }
        for j in i + 1..=n {
            match cost(i, j) {
                Some(c) => {
                    let v = best[i] + c;
                    if v < best[j] {
                        best[j] = v;
                        from[j] = i;
                    }
                }
                // Longer trips only cost more: stop at the first that does not fit.
                None => {
                    if j == i + 1 {
                        return Err(i);
                    }
                    break;
                }
            }
        }
    }
    let mut trips = Vec::new();
    let mut j = n;
    while j > 0 {
        let i = from[j];
        trips.push(Trip { start: i, end: j });
        j = i;
    }
    trips.reverse();
    Ok(trips)
}
