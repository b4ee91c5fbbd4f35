//! A deterministic local search over every drone's trips on the travel-time estimates: relocate a
//! point next to one of its nearest neighbours (in any trip of any drone) or into a trip of its
//! own, move a whole trip to another drone, and 2-opt within a trip; each point takes its best
//! improving move, scanned in index order, so the same request gives the same trips.
//!
//! The score is the objective's pair: (makespan, total airborne time) or the reverse. A trip costs
//! `factor` times its legs plus the dwell per point and fits a drone when that is within its
//! usable endurance (a single point: unscaled), as in `trips`. Base legs are timed rest to rest;
//! a leg between two points is flown through at a corner speed (docs/missions.md).

use super::estimate::Paths;
use crate::cancel::{Cancel, Stop};
use crate::traj::reference::leg_time;

/// Nearest points (by straight-line distance) a point may be moved next to.
const NEIGHBOURS: usize = 12;
/// Bound on passes; every applied move lowers the score, so the search stops well before.
const MAX_PASSES: usize = 400;
/// The marker of a drone's base in a trip's node sequence.
const BASE: usize = usize::MAX;

/// Which figure the search lowers first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Goal {
    Makespan,
    TotalFlight,
}

/// One drone as the search sees it.
pub struct SearchDrone {
    /// Per point: the leg from the base, rest to rest, seconds (the same both ways).
    pub base_leg: Vec<f64>,
    pub vmax_mps: f64,
    pub amax_mps2: f64,
    /// The speed at which it passes a point between two legs, m/s.
    pub corner_mps: f64,
    pub usable_s: f64,
    pub swap_s: f64,
}

/// The fixed inputs of a search.
pub struct Problem<'a, 'p> {
    pub paths: &'a mut Paths<'p>,
    pub drones: &'a [SearchDrone],
    pub n: usize,
    pub dwell_s: f64,
    pub factor: f64,
    pub goal: Goal,
}

/// Per drone: its trips, each the point indices in flight order.
pub type Trips = Vec<Vec<Vec<usize>>>;

/// The makespan and total airborne time of a schedule, as the search scores it.
#[derive(Clone, Copy, Debug)]
pub struct Score {
    pub makespan_s: f64,
    pub total_s: f64,
    /// The sum of the drones' squared spans, s^2: among schedules of one makespan, the more
    /// even one, so that work can flow from a loaded drone through its neighbours to an idle one.
    pub spread_s2: f64,
}

impl Score {
    fn beats(&self, other: &Score, goal: Goal) -> bool {
        let eps = 1e-9;
        let (a, b, c, d) = match goal {
            Goal::Makespan => (
                self.makespan_s,
                self.total_s,
                other.makespan_s,
                other.total_s,
            ),
            Goal::TotalFlight => (
                self.total_s,
                self.makespan_s,
                other.total_s,
                other.makespan_s,
            ),
        };
        a < c - eps || (a <= c + eps && b < d - eps)
    }
}

/// Where a point is: drone, trip, position.
#[derive(Clone, Copy)]
struct Slot {
    drone: usize,
    trip: usize,
    pos: usize,
}

/// A candidate relocation of one point.
#[derive(Clone, Copy)]
struct Move {
    drone: usize,
    /// Target trip, or `None` for a new trip of its own.
    trip: Option<usize>,
    /// Insert before this position of the target trip.
    at: usize,
    score: Score,
}

/// Trip `from_trip` of `from_drone` joined to trip `trip` of `drone`.
struct Merge {
    drone: usize,
    trip: usize,
    from_drone: usize,
    from_trip: usize,
    joined: Vec<usize>,
}

struct Search<'a, 'p, 'c> {
    pb: Problem<'a, 'p>,
    cancel: &'c Cancel,
    nbrs: Vec<Vec<usize>>,
    trips: Trips,
    /// Per drone and trip: the unscaled flight time.
    flight: Vec<Vec<f64>>,
    span: Vec<f64>,
    slot: Vec<Slot>,
}

/// Improves `start` (per drone, its trips) and returns trips never scored worse.
pub fn improve(pb: Problem<'_, '_>, start: Trips, cancel: &Cancel) -> Result<Trips, Stop> {
    let n = pb.n;
    let nbrs: Vec<Vec<usize>> = (0..n)
        .map(|a| {
            let mut v: Vec<(f64, usize)> = (0..n)
                .filter(|&b| b != a)
                .map(|b| (pb.paths.euclid(a, b), b))
                .collect();
            v.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
            v.truncate(NEIGHBOURS);
            v.into_iter().map(|(_, b)| b).collect()
        })
        .collect();
    let nd = pb.drones.len();
    let mut s = Search {
        pb,
        cancel,
        nbrs,
        trips: start,
        flight: vec![Vec::new(); nd],
        span: vec![0.0; nd],
        slot: Vec::new(),
    };
    for d in 0..nd {
        s.trips[d].retain(|t| !t.is_empty());
        s.refresh(d);
    }
    s.locate();
    for _ in 0..MAX_PASSES {
        cancel.check()?;
        let mut improved = s.two_opt_pass();
        improved |= s.relocate_pass()?;
        improved |= s.trip_pass();
        improved |= s.merge_pass();
        if !improved {
            break;
        }
    }
    Ok(s.trips)
}

impl Search<'_, '_, '_> {
    /// Time of the leg x -> y for drone d (either may be `BASE`).
    fn edge(&mut self, d: usize, x: usize, y: usize) -> f64 {
        let dr = &self.pb.drones[d];
        match (x == BASE, y == BASE) {
            (true, true) => 0.0,
            (true, false) => dr.base_leg[y],
            (false, true) => dr.base_leg[x],
            (false, false) => {
                let (v, a, c) = (dr.vmax_mps, dr.amax_mps2, dr.corner_mps);
                let l = self
                    .pb
                    .paths
                    .quick_length(x, y, self.cancel)
                    .unwrap_or(f64::INFINITY);
                if l.is_finite() {
                    leg_time(l, c, c, v, a)
                } else {
                    f64::INFINITY
                }
            }
        }
    }

    fn node(trip: &[usize], k: isize) -> usize {
        if k < 0 || k as usize >= trip.len() {
            BASE
        } else {
            trip[k as usize]
        }
    }

    fn flight_of(&mut self, d: usize, trip: &[usize]) -> f64 {
        let mut f = 0.0;
        let mut prev = BASE;
        for &x in trip.iter().chain(std::iter::once(&BASE)) {
            f += self.edge(d, prev, x);
            prev = x;
        }
        f
    }

    fn cost(&self, flight: f64, len: usize) -> f64 {
        self.pb.factor * flight + self.pb.dwell_s * len as f64
    }

    fn fits(&self, d: usize, flight: f64, len: usize) -> bool {
        let usable = self.pb.drones[d].usable_s;
        match len {
            0 => true,
            1 => flight + self.pb.dwell_s <= usable,
            _ => self.cost(flight, len) <= usable,
        }
    }

    /// A drone's span from its trips' flights and lengths.
    fn span_from(&self, d: usize, trips: impl Iterator<Item = (f64, usize)>) -> f64 {
        let mut s = 0.0;
        let mut count = 0usize;
        for (f, len) in trips {
            if len > 0 {
                s += self.cost(f, len);
                count += 1;
            }
        }
        s + self.pb.drones[d].swap_s * count.saturating_sub(1) as f64
    }

    fn refresh(&mut self, d: usize) {
        let trips = std::mem::take(&mut self.trips[d]);
        let flights: Vec<f64> = trips.iter().map(|t| self.flight_of(d, t)).collect();
        self.span[d] = self.span_from(d, flights.iter().copied().zip(trips.iter().map(Vec::len)));
        self.flight[d] = flights;
        self.trips[d] = trips;
    }

    fn locate(&mut self) {
        self.slot = vec![
            Slot {
                drone: 0,
                trip: 0,
                pos: 0
            };
            self.pb.n
        ];
        for (d, ts) in self.trips.iter().enumerate() {
            for (t, trip) in ts.iter().enumerate() {
                for (k, &i) in trip.iter().enumerate() {
                    self.slot[i] = Slot {
                        drone: d,
                        trip: t,
                        pos: k,
                    };
                }
            }
        }
    }

    fn total(&self) -> f64 {
        let mut t = 0.0;
        for d in 0..self.trips.len() {
            for (k, trip) in self.trips[d].iter().enumerate() {
                t += self.cost(self.flight[d][k], trip.len());
            }
        }
        t
    }

    fn score(&self) -> Score {
        Score {
            makespan_s: self.span.iter().copied().fold(0.0, f64::max),
            total_s: self.total(),
            spread_s2: self.span.iter().map(|s| s * s).sum(),
        }
    }

    /// The score with the spans of drones in `changed` replaced, and the total changed by
    /// `total_delta`.
    fn score_with(&self, changed: &[(usize, f64)], base_total: f64, total_delta: f64) -> Score {
        let mut m: f64 = 0.0;
        let mut spread = 0.0;
        for (d, &s) in self.span.iter().enumerate() {
            let s = changed.iter().rev().find(|c| c.0 == d).map_or(s, |c| c.1);
            m = m.max(s);
            spread += s * s;
        }
        Score {
            makespan_s: m,
            total_s: base_total + total_delta,
            spread_s2: spread,
        }
    }

    /// 2-opt within every trip: reverse a run when it shortens the trip (never worse for
    /// either objective). Legs are symmetric, so only the two end edges change.
    fn two_opt_pass(&mut self) -> bool {
        let mut improved = false;
        for d in 0..self.trips.len() {
            for t in 0..self.trips[d].len() {
                let mut changed = true;
                let mut rounds = 0;
                while changed && rounds < 50 {
                    changed = false;
                    rounds += 1;
                    let len = self.trips[d][t].len();
                    for i in 0..len {
                        for j in i + 1..len {
                            let trip = &self.trips[d][t];
                            let prev = Self::node(trip, i as isize - 1);
                            let next = Self::node(trip, j as isize + 1);
                            let (a, b) = (trip[i], trip[j]);
                            // Only runs whose new first edge joins near points (or the base).
                            if prev != BASE && !self.nbrs[prev].contains(&b) {
                                continue;
                            }
                            let delta = self.edge(d, prev, b) + self.edge(d, a, next)
                                - self.edge(d, prev, a)
                                - self.edge(d, b, next);
                            if delta < -1e-9 {
                                self.trips[d][t][i..=j].reverse();
                                changed = true;
                                improved = true;
                            }
                        }
                    }
                }
            }
            if improved {
                self.refresh(d);
            }
        }
        if improved {
            self.locate();
        }
        improved
    }

    /// Every point, in index order, takes its best improving relocation.
    fn relocate_pass(&mut self) -> Result<bool, Stop> {
        let mut improved = false;
        for i in 0..self.pb.n {
            if i % 64 == 0 {
                self.cancel.check()?;
            }
            if let Some(m) = self.best_relocation(i) {
                self.apply(i, m);
                improved = true;
            }
        }
        Ok(improved)
    }

    fn best_relocation(&mut self, i: usize) -> Option<Move> {
        let cur = self.score();
        let Slot {
            drone: s,
            trip: ts,
            pos: ps,
        } = self.slot[i];
        let src = self.trips[s][ts].clone();
        let prev = Self::node(&src, ps as isize - 1);
        let next = Self::node(&src, ps as isize + 1);
        let removed_flight = self.flight[s][ts] + self.edge(s, prev, next)
            - self.edge(s, prev, i)
            - self.edge(s, i, next);
        let old_src_cost = self.cost(self.flight[s][ts], src.len());
        let new_src_cost = if src.len() == 1 {
            0.0
        } else {
            self.cost(removed_flight, src.len() - 1)
        };
        // The source drone's trips with i removed.
        let src_trips: Vec<(f64, usize)> = (0..self.trips[s].len())
            .map(|k| {
                if k == ts {
                    (removed_flight, src.len() - 1)
                } else {
                    (self.flight[s][k], self.trips[s][k].len())
                }
            })
            .collect();
        let base_total = cur.total_s;
        let mut best: Option<Move> = None;
        let goal = self.pb.goal;
        let consider = |best: &mut Option<Move>, m: Move| {
            if m.score.beats(&cur, goal) && best.is_none_or(|b| m.score.beats(&b.score, goal)) {
                *best = Some(m);
            }
        };
        // Next to a neighbour, in another trip.
        let nbrs = self.nbrs[i].clone();
        for j in nbrs {
            let Slot {
                drone: d,
                trip: t,
                pos: pj,
            } = self.slot[j];
            if d == s && t == ts {
                continue;
            }
            for at in [pj, pj + 1] {
                let dst = &self.trips[d][t];
                let (u, v) = (
                    Self::node(dst, at as isize - 1),
                    Self::node(dst, at as isize),
                );
                let len = dst.len();
                let f = self.flight[d][t] + self.edge(d, u, i) + self.edge(d, i, v)
                    - self.edge(d, u, v);
                if !self.fits(d, f, len + 1) {
                    continue;
                }
                let old_dst_cost = self.cost(self.flight[d][t], len);
                let new_dst_cost = self.cost(f, len + 1);
                let delta = new_dst_cost - old_dst_cost + new_src_cost - old_src_cost;
                let score = if d == s {
                    let span = self.span_from(
                        s,
                        src_trips.iter().enumerate().map(
                            |(k, &x)| {
                                if k == t { (f, len + 1) } else { x }
                            },
                        ),
                    );
                    self.score_with(&[(s, span)], base_total, delta)
                } else {
                    let src_span = self.span_from(s, src_trips.iter().copied());
                    let dst_span = self.span[d] + new_dst_cost - old_dst_cost;
                    self.score_with(&[(s, src_span), (d, dst_span)], base_total, delta)
                };
                consider(
                    &mut best,
                    Move {
                        drone: d,
                        trip: Some(t),
                        at,
                        score,
                    },
                );
            }
        }
        // A trip of its own, for any drone.
        for d in 0..self.trips.len() {
            if d == s && src.len() == 1 {
                continue;
            }
            let f = 2.0 * self.pb.drones[d].base_leg[i];
            if !self.fits(d, f, 1) {
                continue;
            }
            let c = self.cost(f, 1);
            let delta = c + new_src_cost - old_src_cost;
            let score = if d == s {
                let span =
                    self.span_from(s, src_trips.iter().copied().chain(std::iter::once((f, 1))));
                self.score_with(&[(s, span)], base_total, delta)
            } else {
                let src_span = self.span_from(s, src_trips.iter().copied());
                let extra = if self.trips[d].is_empty() {
                    0.0
                } else {
                    self.pb.drones[d].swap_s
                };
                let dst_span = self.span[d] + c + extra;
                self.score_with(&[(s, src_span), (d, dst_span)], base_total, delta)
            };
            consider(
                &mut best,
                Move {
                    drone: d,
                    trip: None,
                    at: 0,
                    score,
                },
            );
        }
        best
    }

    /// Moves point i as `m` says; insertion first, so the source trip's index stays valid.
    fn apply(&mut self, i: usize, m: Move) {
        let Slot {
            drone: s,
            trip: ts,
            pos: ps,
        } = self.slot[i];
        match m.trip {
            Some(t) => self.trips[m.drone][t].insert(m.at, i),
            None => self.trips[m.drone].push(vec![i]),
        }
        let from = &mut self.trips[s][ts];
        let k = if m.drone == s && m.trip == Some(ts) && m.at <= ps {
            ps + 1
        } else {
            ps
        };
        from.remove(k);
        if from.is_empty() {
            self.trips[s].remove(ts);
        }
        self.refresh(s);
        if m.drone != s {
            self.refresh(m.drone);
        }
        self.locate();
    }

    /// Two trips joined into one, end to end either way round, when the joined trip fits and
    /// scores better (it saves a swap and two base legs); the first improving join is taken, in
    /// index order, until none is left. Each join removes a trip, so this ends.
    fn merge_pass(&mut self) -> bool {
        let mut improved = false;
        while let Some(m) = self.first_merge() {
            self.trips[m.drone][m.trip] = m.joined;
            self.trips[m.from_drone].remove(m.from_trip);
            self.refresh(m.drone);
            if m.from_drone != m.drone {
                self.refresh(m.from_drone);
            }
            self.locate();
            improved = true;
        }
        improved
    }

    fn first_merge(&mut self) -> Option<Merge> {
        let cur = self.score();
        let nd = self.trips.len();
        for s in 0..nd {
            for t in 0..self.trips[s].len() {
                for d in 0..nd {
                    for u in 0..self.trips[d].len() {
                        if d == s && u == t {
                            continue;
                        }
                        let (a, b) = (&self.trips[d][u], &self.trips[s][t]);
                        let rev_b: Vec<usize> = b.iter().rev().copied().collect();
                        let joins = [
                            [a.as_slice(), b.as_slice()].concat(),
                            [a.as_slice(), rev_b.as_slice()].concat(),
                            [b.as_slice(), a.as_slice()].concat(),
                            [rev_b.as_slice(), a.as_slice()].concat(),
                        ];
                        let (len_a, len_b) = (a.len(), b.len());
                        let old_a = self.cost(self.flight[d][u], len_a);
                        let old_b = self.cost(self.flight[s][t], len_b);
                        for joined in joins {
                            let f = self.flight_of(d, &joined);
                            if !self.fits(d, f, joined.len()) {
                                continue;
                            }
                            let c = self.cost(f, joined.len());
                            let trips_of =
                                |k: usize, x: &Self| (x.flight[s][k], x.trips[s][k].len());
                            let score = if d == s {
                                let span = self.span_from(
                                    s,
                                    (0..self.trips[s].len()).filter(|&k| k != t).map(|k| {
                                        if k == u {
                                            (f, joined.len())
                                        } else {
                                            trips_of(k, self)
                                        }
                                    }),
                                );
                                self.score_with(&[(s, span)], cur.total_s, c - old_a - old_b)
                            } else {
                                let src = self.span_from(
                                    s,
                                    (0..self.trips[s].len())
                                        .filter(|&k| k != t)
                                        .map(|k| trips_of(k, self)),
                                );
                                let dst = self.span[d] - old_a + c;
                                self.score_with(
                                    &[(s, src), (d, dst)],
                                    cur.total_s,
                                    c - old_a - old_b,
                                )
                            };
                            if score.beats(&cur, self.pb.goal) {
                                return Some(Merge {
                                    drone: d,
                                    trip: u,
                                    from_drone: s,
                                    from_trip: t,
                                    joined,
                                });
                            }
                        }
                    }
                }
            }
        }
        None
    }

    /// Every trip, in order, may move whole to another drone when that scores better.
    fn trip_pass(&mut self) -> bool {
        let mut improved = false;
        let nd = self.trips.len();
        let mut s = 0;
        while s < nd {
            let mut t = 0;
            while t < self.trips[s].len() {
                let cur = self.score();
                let trip = self.trips[s][t].clone();
                let len = trip.len();
                let old_cost = self.cost(self.flight[s][t], len);
                let src_span = self.span_from(
                    s,
                    (0..self.trips[s].len())
                        .filter(|&k| k != t)
                        .map(|k| (self.flight[s][k], self.trips[s][k].len())),
                );
                let mut best: Option<(usize, Score)> = None;
                for d in 0..nd {
                    if d == s {
                        continue;
                    }
                    let f = self.flight_of(d, &trip);
                    if !self.fits(d, f, len) {
                        continue;
                    }
                    let c = self.cost(f, len);
                    let extra = if self.trips[d].is_empty() {
                        0.0
                    } else {
                        self.pb.drones[d].swap_s
                    };
                    let score = self.score_with(
                        &[(s, src_span), (d, self.span[d] + c + extra)],
                        cur.total_s,
                        c - old_cost,
                    );
                    if score.beats(&cur, self.pb.goal)
                        && best.is_none_or(|b| score.beats(&b.1, self.pb.goal))
                    {
                        best = Some((d, score));
                    }
                }
                if let Some((d, _)) = best {
                    let trip = self.trips[s].remove(t);
                    self.trips[d].push(trip);
                    self.refresh(s);
                    self.refresh(d);
                    self.locate();
                    improved = true;
                } else {
                    t += 1;
                }
            }
            s += 1;
        }
        improved
    }
}

/// The score of `trips` on the same model as the search (for the comparisons of tests and
/// benchmarks).
pub fn score(pb: Problem<'_, '_>, trips: Trips, cancel: &Cancel) -> Score {
    let nd = pb.drones.len();
    let mut s = Search {
        pb,
        cancel,
        nbrs: Vec::new(),
        trips,
        flight: vec![Vec::new(); nd],
        span: vec![0.0; nd],
        slot: Vec::new(),
    };
    for d in 0..nd {
        s.refresh(d);
    }
    s.score()
}
