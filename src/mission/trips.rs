//! The estimated schedule, before any sortie is planned: travel times between bases and points
//! (estimate), the candidate orders of the points with their leg times (order), and each order
//! cut into trips and assigned to drones under several caps, the best estimated makespan kept
//! (assign). The estimates are point-mass lower bounds, scaled by `ESTIMATE_FACTOR` before they
//! are held against a battery.

use super::assign;
use super::estimate::{self, Paths};
use super::minmax::{self, Goal, SearchDrone};
use super::prepare::PreparedMission;
use super::tour;
use super::types::{MissionObjective, MissionOrder};
use crate::cancel::Cancel;
use crate::math::Vec3;
use crate::pipeline::PlanError;

/// Planned sortie time over the point-mass estimate that the split plans for: the engine keeps
/// continuity up to snap, so it flies slower than the point mass. Sorties that still come out over
/// budget are repaired. Calibration: docs/missions.md.
pub const ESTIMATE_FACTOR: f64 = 1.3;

/// What the estimate step learns: paths between the nodes, and per drone the times of the legs
/// between its base and every point.
pub(super) struct Estimates<'p> {
    paths: Paths<'p>,
    /// Speed profiles: distinct (vmax, amax) among the drones.
    profiles: Vec<(f64, f64)>,
    /// Per drone: the index of its speed profile.
    profile_of: Vec<usize>,
    /// Per drone and point: the rest-to-rest time of the leg from the drone's base, seconds.
    base_leg: Vec<Vec<f64>>,
}

/// Estimates for one tour: per drone, the estimated airborne time of a trip over tour positions
/// i..j, scaled by `ESTIMATE_FACTOR`, with the dwell.
pub(super) struct TourCost {
    tour: Vec<usize>,
    /// Per speed profile of the drones: prefix sums of the tour's leg times.
    prefix: Vec<Vec<f64>>,
}

/// The estimated plan of one tour: trips (point indices, in flight order) and their drones,
/// scored.
pub(super) struct Assignment {
    pub(super) trips: Vec<Vec<usize>>,
    pub(super) drones: Vec<usize>,
    makespan_s: f64,
    total_s: f64,
}

impl Assignment {
    /// With the makespan objective a smaller makespan wins, then (within 1e-9 s) a smaller
    /// total; with `total_flight` the reverse.
    fn beats(&self, other: &Assignment, objective: MissionObjective) -> bool {
        let (a, b, c, d) = match objective {
            MissionObjective::Makespan => (
                self.makespan_s,
                self.total_s,
                other.makespan_s,
                other.total_s,
            ),
            MissionObjective::TotalFlight => (
                self.total_s,
                self.makespan_s,
                other.total_s,
                other.makespan_s,
            ),
        };
        a < c - 1e-9 || (a <= c + 1e-9 && b < d - 1e-9)
    }
}

/// The search's objective for the mission's.
fn goal(objective: MissionObjective) -> Goal {
    match objective {
        MissionObjective::Makespan => Goal::Makespan,
        MissionObjective::TotalFlight => Goal::TotalFlight,
    }
}

/// The speed at which a drone is taken to pass a point between two legs: the reference's cap on
/// a right-angle corner within the corridor, sqrt(amax r) with r = delta (1 + sqrt 2), at most
/// vmax.
fn corner_speed_mps(vmax: f64, amax: f64, corridor_width_m: f64) -> f64 {
    (amax * corridor_width_m.max(0.0) * (1.0 + std::f64::consts::SQRT_2))
        .sqrt()
        .min(vmax)
}

/// The search's view of the fleet: base legs, limits, budgets.
pub(super) fn search_drones(p: &PreparedMission, est: &Estimates<'_>) -> Vec<SearchDrone> {
    p.drones
        .iter()
        .enumerate()
        .map(|(k, d)| SearchDrone {
            base_leg: est.base_leg[k].clone(),
            vmax_mps: d.params.vmax_mps,
            amax_mps2: d.params.amax_mps2,
            corner_mps: corner_speed_mps(
                d.params.vmax_mps,
                d.params.amax_mps2,
                p.params.corridor_width_m,
            ),
            usable_s: d.usable_s,
            swap_s: d.swap_s,
        })
        .collect()
}

/// The improve step: the assignment's trips, per drone, improved by the local search of
/// `minmax` under the mission's objective.
pub(super) fn improve_assignment(
    p: &PreparedMission,
    est: &mut Estimates<'_>,
    a: Assignment,
    cancel: &Cancel,
) -> Result<Assignment, PlanError> {
    // `expert` keeps the experts' sequence: its trips are the split's, never reordered.
    if p.order == MissionOrder::Expert {
        return Ok(a);
    }
    let nd = p.drones.len();
    let mut start: minmax::Trips = vec![Vec::new(); nd];
    for (t, &d) in a.trips.into_iter().zip(&a.drones) {
        start[d].push(t);
    }
    let drones = search_drones(p, est);
    let problem = minmax::Problem {
        paths: &mut est.paths,
        drones: &drones,
        n: p.points.len(),
        dwell_s: p.dwell_s,
        factor: ESTIMATE_FACTOR,
        goal: goal(p.objective),
    };
    let better = minmax::improve(problem, start, cancel)?;
    let score = minmax::score(
        minmax::Problem {
            paths: &mut est.paths,
            drones: &drones,
            n: p.points.len(),
            dwell_s: p.dwell_s,
            factor: ESTIMATE_FACTOR,
            goal: goal(p.objective),
        },
        better.clone(),
        cancel,
    );
    let mut trips = Vec::new();
    let mut of = Vec::new();
    for (d, ts) in better.into_iter().enumerate() {
        for t in ts.into_iter().filter(|t| !t.is_empty()) {
            trips.push(t);
            of.push(d);
        }
    }
    Ok(Assignment {
        trips,
        drones: of,
        makespan_s: score.makespan_s,
        total_s: score.total_s,
    })
}

fn unreachable_point(p: &PreparedMission, i: usize) -> PlanError {
    PlanError::Infeasible {
        pointer: Some(p.pointers[i].clone()),
        message: format!(
            "point {} is farther than the usable endurance allows from every base (or cannot be \
             reached from any base)",
            p.points[i].0
        ),
    }
}

/// The estimate step: lazy paths between points and bases, the drones' speed profiles, and the
/// legs from every base.
pub(super) fn estimate<'p>(
    p: &'p PreparedMission,
    cancel: &Cancel,
) -> Result<Estimates<'p>, PlanError> {
    let n = p.points.len();
    let nd = p.drones.len();
    let mut pos: Vec<Vec3> = p.points.iter().map(|(_, q)| *q).collect();
    pos.extend(p.bases.iter().copied());
    let mut paths = estimate::Paths::new(
        &p.world,
        &p.scene.volume,
        p.params.safety_margin_m,
        p.params.grid_resolution_m,
        pos,
    );
    // Speed profiles: distinct (vmax, amax) among the drones.
    let mut profiles: Vec<(f64, f64)> = Vec::new();
    let mut profile_of = Vec::with_capacity(nd);
    for d in &p.drones {
        let key = (d.params.vmax_mps, d.params.amax_mps2);
        let k = match profiles.iter().position(|q| *q == key) {
            Some(k) => k,
            None => {
                profiles.push(key);
                profiles.len() - 1
            }
        };
        profile_of.push(k);
    }
    // Base legs, per drone and point (rest to rest: the drone takes off and lands at rest).
    let mut base_leg: Vec<Vec<f64>> = Vec::with_capacity(nd);
    for (k, d) in p.drones.iter().enumerate() {
        if let Some(j) =
            (0..k).find(|&j| p.drones[j].base_node == d.base_node && profile_of[j] == profile_of[k])
        {
            base_leg.push(base_leg[j].clone());
            continue;
        }
        let (v, a) = profiles[profile_of[k]];
        // Rest to rest over the quick length: straight when clear, else a detour factor (the
        // sortie's real route is planned anyway, and the repair loop catches an underestimate).
        let mut legs = Vec::with_capacity(n);
        for i in 0..n {
            let l = paths.quick_length(d.base_node, i, cancel)?;
            legs.push(crate::traj::reference::leg_time(l, 0.0, 0.0, v, a));
        }
        base_leg.push(legs);
    }
    Ok(Estimates {
        paths,
        profiles,
        profile_of,
        base_leg,
    })
}

/// The order step: the expert order and, for `optimized`, the improved one when it differs;
/// each with the prefix sums of its leg times per speed profile.
pub(super) fn tour_costs(
    p: &PreparedMission,
    est: &mut Estimates<'_>,
    cancel: &Cancel,
) -> Result<Vec<TourCost>, PlanError> {
    let n = p.points.len();
    let delta = p.params.corridor_width_m;
    let paths = &mut est.paths;
    let expert: Vec<usize> = (0..n).collect();
    let mut tours = vec![expert.clone()];
    if p.order == MissionOrder::Optimized {
        let better = tour::improve(paths, &expert, cancel)?;
        if better != expert {
            tours.push(better);
        }
    }
    let mut costs = Vec::new();
    for t in &tours {
        let mut prefix = Vec::with_capacity(est.profiles.len());
        for &(v, a) in &est.profiles {
            let Some(legs) = estimate::leg_times(paths, t, delta, v, a, cancel)? else {
                // Two points with no path between them: name the later one.
                for w in t.windows(2) {
                    if paths.length(w[0], w[1], cancel)?.is_infinite() {
                        return Err(unreachable_point(p, w[1]));
                    }
                }
                return Err(unreachable_point(p, t[0]));
            };
            let mut s = vec![0.0];
            for l in legs {
                s.push(s.last().copied().unwrap_or(0.0) + l);
            }
            prefix.push(s);
        }
        costs.push(TourCost {
            tour: t.clone(),
            prefix,
        });
    }
    Ok(costs)
}

/// The assign step: every tour cut by Prins' split under the caps of `caps`, the trips given to
/// drones, and the assignment with the best estimated schedule kept.
pub(super) fn best_assignment(
    p: &PreparedMission,
    est: &Estimates<'_>,
    costs: &[TourCost],
    cancel: &Cancel,
) -> Result<Assignment, PlanError> {
    let swap: Vec<f64> = p.drones.iter().map(|d| d.swap_s).collect();
    let mut best: Option<Assignment> = None;
    for tc in costs {
        let prices = TripPrices { p, est, tc };
        let full = prices
            .split(f64::INFINITY)
            .map_err(|i| unreachable_point(p, tc.tour[i]))?;
        let total: f64 = full.iter().map(|t| prices.cheapest(t.start, t.end)).sum();
        for cap in caps(total, p.drones.len()) {
            cancel.check()?;
            let Some(c) = prices.assignment(cap, &swap) else {
                continue;
            };
            if best.as_ref().is_none_or(|b| c.beats(b, p.objective)) {
                best = Some(c);
            }
        }
    }
    best.ok_or_else(|| PlanError::Infeasible {
        pointer: Some("/fleet".into()),
        message: "no drone of the fleet can fly the trips this mission needs".into(),
    })
}

/// The caps on a trip's scaled time that the split tries: none, then shares of the whole tour's
/// time that balance the fleet (1 to 4 trips a drone, with some slack).
fn caps(total: f64, nd: usize) -> Vec<f64> {
    let mut caps = vec![f64::INFINITY];
    for k in 1..=4 {
        for slack in [1.0, 1.05, 1.1, 1.2, 1.3] {
            caps.push(total / (nd * k) as f64 * slack);
        }
    }
    caps
}

/// The prices of the trips of one tour.
struct TripPrices<'a> {
    p: &'a PreparedMission,
    est: &'a Estimates<'a>,
    tc: &'a TourCost,
}

impl TripPrices<'_> {
    /// (scaled airborne time, unscaled) of tour positions i..j flown by drone d.
    fn cost(&self, d: usize, i: usize, j: usize) -> (f64, f64) {
        let (p, tc) = (self.p, self.tc);
        let base_leg = &self.est.base_leg;
        let pr = &tc.prefix[self.est.profile_of[d]];
        let flight = base_leg[d][tc.tour[i]] + (pr[j - 1] - pr[i]) + base_leg[d][tc.tour[j - 1]];
        let dwell = p.dwell_s * (j - i) as f64;
        (ESTIMATE_FACTOR * flight + dwell, flight + dwell)
    }

    /// The scaled time when drone d may fly positions i..j under `cap`. A single point only needs
    /// to fit unscaled.
    fn allowed(&self, d: usize, i: usize, j: usize, cap: f64) -> Option<f64> {
        let (scaled, raw) = self.cost(d, i, j);
        let usable = self.p.drones[d].usable_s;
        if j == i + 1 {
            (raw <= usable).then_some(scaled)
        } else {
            (scaled <= usable.min(cap)).then_some(scaled)
        }
    }

    /// The scaled time of positions i..j by the drone that flies them fastest, uncapped.
    fn cheapest(&self, i: usize, j: usize) -> f64 {
        (0..self.p.drones.len())
            .filter_map(|d| self.allowed(d, i, j, f64::INFINITY))
            .fold(f64::INFINITY, f64::min)
    }

    /// Prins' split under `cap`, each trip priced by its cheapest allowed drone.
    fn split(&self, cap: f64) -> Result<Vec<tour::Trip>, usize> {
        tour::split(self.p.points.len(), |i, j| {
            (0..self.p.drones.len())
                .filter_map(|d| self.allowed(d, i, j, cap))
                .fold(None, |m: Option<f64>, c| Some(m.map_or(c, |m| m.min(c))))
        })
    }

    /// The trips of the split under `cap`, assigned to drones and scored; None when the split or
    /// the assignment fails.
    fn assignment(&self, cap: f64, swap: &[f64]) -> Option<Assignment> {
        let nd = self.p.drones.len();
        let tc = self.tc;
        let Ok(trips) = self.split(cap) else {
            return None;
        };
        let cost: Vec<Vec<Option<f64>>> = trips
            .iter()
            .map(|t| {
                (0..nd)
                    .map(|d| self.allowed(d, t.start, t.end, f64::INFINITY))
                    .collect()
            })
            .collect();
        let of = assign::assign(&cost, swap)?;
        let fin = assign::finishes(&cost, swap, &of);
        let makespan_s = fin.iter().copied().fold(0.0, f64::max);
        let total_s: f64 = of
            .iter()
            .enumerate()
            .map(|(t, &d)| cost[t][d].unwrap_or(f64::INFINITY))
            .sum();
        Some(Assignment {
            trips: trips
                .iter()
                .map(|t| tc.tour[t.start..t.end].to_vec())
                .collect(),
            drones: of,
            makespan_s,
            total_s,
        })
    }
}

/// The estimated schedule of a mission and the travel times it was found on, for comparisons
/// with other solvers (benches/mission_ortools.rs): no sortie is planned.
pub struct EstimatedSchedule {
    /// Per drone: its trips, point indices in the given order.
    pub trips: Vec<Vec<Vec<usize>>>,
    pub makespan_s: f64,
    pub total_s: f64,
    /// Per drone and point: the base leg, rest to rest, seconds (unscaled).
    pub base_leg_s: Vec<Vec<f64>>,
    /// Per drone: row-major n x n legs between points, flown through, seconds (unscaled).
    pub leg_s: Vec<Vec<f64>>,
    pub dwell_s: f64,
    /// A trip costs `factor` times its legs plus the dwell per point.
    pub factor: f64,
    pub usable_s: Vec<f64>,
    pub swap_s: Vec<f64>,
}

/// Estimate, order, assign and improve, as `run` does, without planning the sorties.
pub fn estimated_schedule(
    p: &PreparedMission,
    cancel: &Cancel,
) -> Result<EstimatedSchedule, PlanError> {
    let mut est = estimate(p, cancel)?;
    let costs = tour_costs(p, &mut est, cancel)?;
    let a = best_assignment(p, &est, &costs, cancel)?;
    let a = improve_assignment(p, &mut est, a, cancel)?;
    let nd = p.drones.len();
    let n = p.points.len();
    let mut trips = vec![Vec::new(); nd];
    for (t, &d) in a.trips.iter().zip(&a.drones) {
        trips[d].push(t.clone());
    }
    let drones = search_drones(p, &est);
    let mut leg_s = Vec::with_capacity(nd);
    for d in &drones {
        let mut m = vec![0.0; n * n];
        for i in 0..n {
            for j in i + 1..n {
                let l = est.paths.quick_length(i, j, cancel)?;
                let t = crate::traj::reference::leg_time(
                    l,
                    d.corner_mps,
                    d.corner_mps,
                    d.vmax_mps,
                    d.amax_mps2,
                );
                m[i * n + j] = t;
                m[j * n + i] = t;
            }
        }
        leg_s.push(m);
    }
    Ok(EstimatedSchedule {
        trips,
        makespan_s: a.makespan_s,
        total_s: a.total_s,
        base_leg_s: drones.iter().map(|d| d.base_leg.clone()).collect(),
        leg_s,
        dwell_s: p.dwell_s,
        factor: ESTIMATE_FACTOR,
        usable_s: drones.iter().map(|d| d.usable_s).collect(),
        swap_s: drones.iter().map(|d| d.swap_s).collect(),
    })
}
