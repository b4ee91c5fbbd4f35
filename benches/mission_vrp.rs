//! Our mission heuristic against a maintained VRP solver (vrp-core) on the two acceptance
//! instances, for BENCHMARKS.md ("Fleet missions"): `cargo bench --bench mission_vrp`.
//!
//! The common ground is one travel-time matrix over the mission's nodes (points, then bases):
//! the estimator's `quick_length` flown rest to rest at the drone's vmax/amax. A trip costs
//! `ESTIMATE_FACTOR` x its legs plus the dwell per point, as our heuristic prices trips; vrp-core
//! gets the unscaled legs, a service time of dwell / factor per point and a tour duration limit of
//! usable endurance / factor, the same budget. Multi-trip: several virtual vehicles per drone,
//! flown one after another with `swap_s` between them. Both schedules are re-priced on this
//! matrix; our planned figures are printed too.
//!
//! vrp-core's search is randomised (a thread-local RNG), so its figures vary from run to run;
//! the run asserts only what holds for any valid answer (every point served, every trip within
//! budget on the matrix).

#[path = "../tests/common/missions.rs"]
mod instances;

use instances::{crane_request, quay8_request};
use quayplan::cancel::Cancel;
use quayplan::mission::{self, ESTIMATE_FACTOR, MissionOrder, MissionRequest};
use std::sync::Arc;
use std::time::Instant;
use vrp_core::construction::features::{
    create_duration_balanced_feature, create_travel_limit_feature,
};
use vrp_core::models::problem::Actor;
use vrp_core::prelude::*;

/// The common instance: matrix and fleet.
struct Instance {
    /// Number of points (nodes 0..n); bases follow.
    n: usize,
    /// Row-major rest-to-rest leg times over all nodes, seconds (unscaled).
    time_s: Vec<f64>,
    nodes: usize,
    dwell_s: f64,
    /// Per drone: (base node, usable endurance s, swap s).
    drones: Vec<(usize, f64, f64)>,
}

impl Instance {
    fn leg(&self, a: usize, b: usize) -> f64 {
        self.time_s[a * self.nodes + b]
    }

    /// Estimated airborne time of a trip from drone d's base over `points`, as our heuristic
    /// prices it (factor on flight, dwell added).
    fn trip_s(&self, d: usize, points: &[usize]) -> f64 {
        let base = self.drones[d].0;
        let mut flight = 0.0;
        let mut at = base;
        for &p in points {
            flight += self.leg(at, p);
            at = p;
        }
        flight += self.leg(at, base);
        ESTIMATE_FACTOR * flight + self.dwell_s * points.len() as f64
    }
}

/// Trips, each with its drone and its points in order.
type Schedule = Vec<(usize, Vec<usize>)>;

/// Figures of one schedule (trips with their drone), priced on the instance.
struct Figures {
    total_s: f64,
    makespan_s: f64,
    trips: usize,
    max_trip_s: f64,
}

fn figures(inst: &Instance, trips: &[(usize, Vec<usize>)]) -> Figures {
    let mut load = vec![0.0; inst.drones.len()];
    let mut count = vec![0usize; inst.drones.len()];
    let mut total_s = 0.0;
    let mut max_trip_s: f64 = 0.0;
    for (d, pts) in trips {
        let t = inst.trip_s(*d, pts);
        total_s += t;
        max_trip_s = max_trip_s.max(t);
        if count[*d] > 0 {
            load[*d] += inst.drones[*d].2;
        }
        load[*d] += t;
        count[*d] += 1;
    }
    Figures {
        total_s,
        makespan_s: load.iter().copied().fold(0.0, f64::max),
        trips: trips.len(),
        max_trip_s,
    }
}

fn solve_vrp(
    inst: &Instance,
    trips_per_drone: usize,
    balanced: bool,
    quota_s: usize,
) -> GenericResult<Option<Schedule>> {
    let transport: Arc<dyn TransportCost> = Arc::new(SimpleTransportCost::new(
        inst.time_s.clone(),
        inst.time_s.clone(),
    )?);
    let jobs = (0..inst.n)
        .map(|i| {
            SingleBuilder::default()
                .id(&format!("p{i}"))
                .location(i)?
                .duration(inst.dwell_s / ESTIMATE_FACTOR)?
                .build_as_job()
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut vehicles = Vec::new();
    let mut limits = Vec::new();
    for (d, &(base, usable_s, _)) in inst.drones.iter().enumerate() {
        for k in 0..trips_per_drone {
            vehicles.push(
                VehicleBuilder::default()
                    .id(&format!("d{d}-t{k}"))
                    .add_detail(
                        VehicleDetailBuilder::default()
                            .set_start_location(base)
                            .set_end_location(base)
                            .set_start_time(0.0)
                            .build()?,
                    )
                    .build()?,
            );
        }
        limits.push((base, usable_s / ESTIMATE_FACTOR));
    }
    let limit_of = limits.clone();
    let travel_limit = create_travel_limit_feature(
        "battery",
        transport.clone(),
        ViolationCode(1),
        ViolationCode(2),
        Arc::new(|_| None),
        Arc::new(move |actor: &Actor| {
            let start = actor.detail.start.as_ref()?.location;
            limit_of.iter().find(|l| l.0 == start).map(|l| l.1)
        }),
    )?;
    let min_unassigned = MinimizeUnassignedBuilder::new("min-unassigned").build()?;
    let min_duration = TransportFeatureBuilder::new("min-duration")
        .set_transport_cost(transport.clone())
        .build_minimize_duration()?;
    let features = if balanced {
        let balance = create_duration_balanced_feature("balance")?;
        vec![min_unassigned, balance, min_duration, travel_limit]
    } else {
        vec![min_unassigned, min_duration, travel_limit]
    };
    let goal = GoalContextBuilder::with_features(&features)?.build()?;
    let problem = Arc::new(
        ProblemBuilder::default()
            .add_jobs(jobs.into_iter())
            .add_vehicles(vehicles.into_iter())
            .with_goal(goal)
            .with_transport_cost(transport)
            .build()?,
    );
    let config = VrpConfigBuilder::new(problem.clone())
        .prebuild()?
        .with_max_time(Some(quota_s))
        .build()?;
    let solution = Solver::new(problem, config).solve()?;
    if !solution.unassigned.is_empty() {
        println!(
            "  vrp-core left {} points unassigned with {trips_per_drone} trips per drone",
            solution.unassigned.len()
        );
        return Ok(None);
    }
    let mut trips = Vec::new();
    for locs in solution.get_locations() {
        let locs: Vec<usize> = locs.collect();
        let d = inst
            .drones
            .iter()
            .position(|x| x.0 == locs[0])
            .expect("a route starts at a drone's base");
        let pts: Vec<usize> = locs.into_iter().filter(|&l| l < inst.n).collect();
        if !pts.is_empty() {
            trips.push((d, pts));
        }
    }
    Ok(Some(trips))
}

fn compare(name: &str, req: &MissionRequest, trips_per_drone: usize) {
    let prepared = mission::prepare(req).unwrap();
    // Our heuristic, the whole mission (estimate, tour, split, assign, sortie planning, repair).
    let t0 = Instant::now();
    let result = mission::run(&prepared, &|_, _| {}, &Cancel::new()).unwrap();
    let ours_wall_s = t0.elapsed().as_secs_f64();
    let ours_search_ms = result.timing_ms.get("estimate").copied().unwrap_or(0.0)
        + result.timing_ms.get("assign").copied().unwrap_or(0.0);

    // The common matrix.
    let t0 = Instant::now();
    let (mut paths, labels, dwell_s, drones) = prepared.estimator();
    let (vmax, amax) = (drones[0].3, drones[0].4);
    assert!(
        drones.iter().all(|d| d.3 == vmax && d.4 == amax),
        "one speed profile assumed"
    );
    let bases: std::collections::BTreeSet<usize> = drones.iter().map(|d| d.0).collect();
    assert_eq!(bases.len(), drones.len(), "distinct bases assumed");
    let n = labels.len();
    let nodes = paths.pos.len();
    let cancel = Cancel::new();
    let mut time_s = vec![0.0; nodes * nodes];
    for a in 0..nodes {
        for b in a + 1..nodes {
            let l = paths.quick_length(a, b, &cancel).unwrap();
            let t = quayplan::traj::reference::leg_time(l, 0.0, 0.0, vmax, amax);
            time_s[a * nodes + b] = t;
            time_s[b * nodes + a] = t;
        }
    }
    let matrix_s = t0.elapsed().as_secs_f64();
    let inst = Instance {
        n,
        time_s,
        nodes,
        dwell_s,
        drones: drones.iter().map(|d| (d.0, d.1, d.2)).collect(),
    };

    // Our schedule, re-priced on the matrix.
    let drone_ids: Vec<&str> = req.fleet.iter().map(|d| d.id.as_str()).collect();
    let ours: Schedule = result
        .sorties
        .iter()
        .map(|s| {
            let d = drone_ids.iter().position(|&i| i == s.drone).unwrap();
            let pts = s
                .points
                .iter()
                .map(|p| labels.iter().position(|l| l == p).unwrap())
                .collect();
            (d, pts)
        })
        .collect();
    let fo = figures(&inst, &ours);

    println!(
        "{name}: {n} points, {} drones, matrix {nodes}x{nodes} built in {matrix_s:.2} s",
        drones.len()
    );
    println!(
        "  ours (on matrix): total {:.1} s, makespan {:.1} s, {} trips, max trip {:.1} s; \
         search (estimate+assign) {:.0} ms, whole mission wall {:.2} s; planned: total {:.1} s, \
         makespan {:.1} s",
        fo.total_s,
        fo.makespan_s,
        fo.trips,
        fo.max_trip_s,
        ours_search_ms,
        ours_wall_s,
        result.metrics.total_flight_s,
        result.metrics.makespan_s
    );
    // Variant A: total duration, `trips_per_drone` virtual vehicles per drone. Variant B: tour
    // durations balanced first, with the fewest virtual vehicles per drone that variant A's total
    // allows (one more while points stay unassigned).
    let nd = inst.drones.len();
    let usable = inst
        .drones
        .iter()
        .map(|d| d.1)
        .fold(f64::INFINITY, f64::min);
    let mut total_a: Option<f64> = None;
    for (variant, balanced) in [("min-duration", false), ("balanced", true)] {
        let mut k = match total_a {
            Some(t) if balanced => ((t / (nd as f64 * usable)).ceil() as usize).max(1),
            _ => trips_per_drone,
        };
        let (theirs, wall_s) = loop {
            let t0 = Instant::now();
            let r = solve_vrp(&inst, k, balanced, 5).unwrap();
            let wall_s = t0.elapsed().as_secs_f64();
            match r {
                Some(t) => break (t, wall_s),
                None => {
                    assert!(k < 8, "vrp-core found no complete answer");
                    k += 1;
                }
            }
        };
        let fv = figures(&inst, &theirs);
        total_a.get_or_insert(fv.total_s);
        let mut served: Vec<usize> = theirs.iter().flat_map(|t| t.1.clone()).collect();
        served.sort_unstable();
        assert_eq!(
            served,
            (0..n).collect::<Vec<_>>(),
            "every point exactly once"
        );
        for (d, pts) in &theirs {
            assert!(inst.trip_s(*d, pts) <= inst.drones[*d].1 + 1e-6);
        }
        println!(
            "  vrp-core {variant} (on matrix, {k} virtual vehicles per drone, 5 s quota): total \
             {:.1} s, makespan {:.1} s, {} trips, max trip {:.1} s; solve wall {:.2} s; \
             vrp-core / ours: total {:.3}, makespan {:.3}",
            fv.total_s,
            fv.makespan_s,
            fv.trips,
            fv.max_trip_s,
            wall_s,
            fv.total_s / fo.total_s,
            fv.makespan_s / fo.makespan_s
        );
    }
}

fn main() {
    compare(
        "default crane, 1 drone at start, 300 s",
        &crane_request(MissionOrder::Optimized),
        4,
    );
    compare(
        "8-crane quay, 4 drones, 1200 s",
        &quay8_request(MissionOrder::Optimized),
        3,
    );
}
