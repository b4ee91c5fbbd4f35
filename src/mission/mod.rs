//! Fleet missions (issue 14): battery-limited sorties over several drones, without conflicts.
//!
//! Our own deterministic heuristic (vrp-core was tried first: its thread-local RNG made results
//! differ run to run; see BENCHMARKS.md, "Fleet missions"):
//! 1. Estimate (`estimate`): lazy paths between points and bases (straight when clear, else A*),
//!    timed by the point-mass reference.
//! 2. Order (`tour`): `expert` keeps the given order; `optimized` also improves it by 2-opt and
//!    or-opt and keeps whichever order gives the better schedule estimate.
//! 3. Cut and assign (`tour::split`, `assign`): Prins' split of the tour into trips, each flown from
//!    a drone's base, under several caps on a trip's length (the battery, and shares of the work
//!    that balance the fleet); each split's trips go to drones by LPT plus a move/swap descent, and
//!    the split with the smallest estimated makespan wins. The estimate is a point-mass lower bound,
//!    so it is scaled by `ESTIMATE_FACTOR` before it is held against a battery.
//! 4. Plan every sortie with the real pipeline (`pipeline::plan_legs`: base, points, base; method
//!    quayplan), in parallel, collected in order. A sortie over `endurance_s (1 - reserve)`
//!    (measured: its trajectory plus the dwell) is cut in two at half its flight time and both
//!    halves are replanned, until every sortie fits.
//! 5. Deconflict (`deconflict`): departure delays, proven with the speed bound between samples.
//!
//! Dwell: the drone hovers `dwell_s` at each point it inspects. The hover is not drawn into the
//! trajectory (a sortie's `plan.trajectory` runs without pauses); the mission inserts it by a time
//! mapping: at mission time `depart_s + t` the drone is where its trajectory is at
//! `t - k dwell_s` after k passages, and stays at the k-th point for `dwell_s`. That mapped motion
//! is what the separation is proven on and what `duration_s` counts. The trajectory passes the
//! points without stopping unless `params.dwell` lists them (then it stops there, v = a = j = 0).

pub mod assign;
pub mod deconflict;
pub mod estimate;
pub mod tour;
pub mod types;

pub use types::*;

use crate::cancel::Cancel;
use crate::eval::{DENSE_SPACING_M, DenseSamples, closest_approach};
use crate::math::{Vec3, arr, v3};
use crate::pipeline::{Method, PlanError, PlanParams, PlanResult, Stage};
use crate::request::{FieldIssue, WaypointInput, resolve_params};
use crate::scene::Scene;
use crate::scene::collision::CollisionWorld;
use std::collections::BTreeMap;
use std::time::Instant;

/// Planned sortie time over the point-mass estimate that the split plans for. The engine keeps
/// continuity up to snap, so it flies slower than the point mass: on the default crane the plan
/// takes 216 s where the reference takes 175 s (1.235). Sorties that still come out over budget
/// are repaired.
pub const ESTIMATE_FACTOR: f64 = 1.3;
/// Sampling step of the separation proof and grid of departure times, seconds.
pub const SEPARATION_DT_S: f64 = 0.1;
/// Bound on repair rounds (each halves at least one sortie).
const MAX_REPAIR_ROUNDS: usize = 24;
/// Fleet size limit.
pub const MAX_DRONES: usize = 16;

/// One drone, resolved.
#[derive(Clone, Debug)]
struct Drone {
    id: String,
    base: Vec3,
    /// Node index of its base in the estimator.
    base_node: usize,
    usable_s: f64,
    swap_s: f64,
    /// The mission's parameters with this drone's limits.
    params: PlanParams,
}

/// A mission checked and ready to run.
pub struct PreparedMission {
    scene: Scene,
    world: CollisionWorld,
    /// The points to inspect, labelled, in the given (expert) order.
    points: Vec<(String, Vec3)>,
    /// Per point: the request field naming it.
    pointers: Vec<String>,
    order: MissionOrder,
    drones: Vec<Drone>,
    /// Distinct base positions (estimator nodes n.. n + bases).
    bases: Vec<Vec3>,
    separation_m: f64,
    dwell_s: f64,
    params: PlanParams,
}

impl PreparedMission {
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The estimator `run` starts from (nodes: points in the given order, then distinct bases),
    /// with the point labels, the dwell, and per drone (base node, usable endurance s, swap s,
    /// vmax, amax). For comparisons against other solvers (tests/mission_vrp_compare.rs).
    #[allow(clippy::type_complexity)]
    pub fn estimator(
        &self,
    ) -> (
        estimate::Paths<'_>,
        Vec<String>,
        f64,
        Vec<(usize, f64, f64, f64, f64)>,
    ) {
        let mut pos: Vec<Vec3> = self.points.iter().map(|(_, q)| *q).collect();
        pos.extend(self.bases.iter().copied());
        let paths = estimate::Paths::new(
            &self.world,
            &self.scene.volume,
            self.params.safety_margin_m,
            self.params.grid_resolution_m,
            pos,
        );
        let labels = self.points.iter().map(|(l, _)| l.clone()).collect();
        let drones = self
            .drones
            .iter()
            .map(|d| {
                (
                    d.base_node,
                    d.usable_s,
                    d.swap_s,
                    d.params.vmax_mps,
                    d.params.amax_mps2,
                )
            })
            .collect();
        (paths, labels, self.dwell_s, drones)
    }
}

fn invalid(pointer: impl Into<String>, message: impl Into<String>) -> PlanError {
    PlanError::Invalid(vec![FieldIssue::new(pointer, message)])
}

fn range(
    issues: &mut Vec<FieldIssue>,
    ptr: String,
    v: Option<f64>,
    lo: f64,
    hi: f64,
    default: f64,
) -> f64 {
    match v {
        None => default,
        Some(x) if x.is_finite() && (lo..=hi).contains(&x) => x,
        Some(x) => {
            issues.push(FieldIssue::new(
                ptr,
                format!("must be a finite number in [{lo}, {hi}], got {x}"),
            ));
            default
        }
    }
}

/// Cheap validation before queueing: every field named by its pointer. No routing or planning.
pub fn prepare(req: &MissionRequest) -> Result<PreparedMission, PlanError> {
    let scene = crate::pipeline::resolve_scene(req.scene.as_ref())?;
    let params = resolve_params(req.params.as_ref(), Method::Quayplan, &scene, "/params")
        .map_err(PlanError::Invalid)?;
    let max_cells = crate::route::RouteOptions::default().max_cells;
    if let Err(e) =
        crate::route::grid::Grid::new(&scene.volume, params.grid_resolution_m, max_cells)
    {
        return Err(invalid(
            "/params/grid_resolution_m",
            crate::pipeline::grid_too_large(e.cells, max_cells, &scene),
        ));
    }
    let mut issues = Vec::new();
    let separation_m = range(
        &mut issues,
        "/separation_m".into(),
        req.separation_m,
        0.0,
        100.0,
        5.0,
    );
    let dwell_s = range(&mut issues, "/dwell_s".into(), req.dwell_s, 0.0, 600.0, 2.0);
    if req.fleet.is_empty() {
        issues.push(FieldIssue::new(
            "/fleet",
            "no base given: the fleet needs at least one drone (with its base)",
        ));
    } else if req.fleet.len() > MAX_DRONES {
        issues.push(FieldIssue::new(
            "/fleet",
            format!("at most {MAX_DRONES} drones, got {}", req.fleet.len()),
        ));
    }
    let mut drones = Vec::new();
    for (k, d) in req.fleet.iter().enumerate().take(MAX_DRONES) {
        let ptr = |f: &str| format!("/fleet/{k}/{f}");
        if d.id.is_empty() || d.id.len() > 64 || !d.id.bytes().all(|b| b.is_ascii_graphic()) {
            issues.push(FieldIssue::new(
                ptr("id"),
                "must be 1 to 64 visible ASCII characters",
            ));
        } else if let Some(j) = req.fleet[..k].iter().position(|o| o.id == d.id) {
            issues.push(FieldIssue::new(
                ptr("id"),
                format!("duplicate drone id {:?} (also /fleet/{j}/id)", d.id),
            ));
        }
        let endurance = range(
            &mut issues,
            ptr("endurance_s"),
            Some(d.endurance_s),
            10.0,
            36000.0,
            10.0,
        );
        let reserve = range(
            &mut issues,
            ptr("reserve_fraction"),
            d.reserve_fraction,
            0.0,
            0.9,
            0.2,
        );
        let swap_s = range(&mut issues, ptr("swap_s"), d.swap_s, 0.0, 36000.0, 180.0);
        let mut p = params.clone();
        p.vmax_mps = range(
            &mut issues,
            ptr("vmax_mps"),
            d.vmax_mps,
            0.1,
            100.0,
            params.vmax_mps,
        );
        p.amax_mps2 = range(
            &mut issues,
            ptr("amax_mps2"),
            d.amax_mps2,
            0.1,
            100.0,
            params.amax_mps2,
        );
        let base = match &d.base {
            BaseInput::Named(n) if n == "start" => Some(v3(scene.start)),
            BaseInput::Named(n) if n == "end" => Some(v3(scene.end)),
            BaseInput::Named(n) => {
                issues.push(FieldIssue::new(
                    ptr("base"),
                    format!("unknown base {n:?}: use \"start\", \"end\" or [x, y, z]"),
                ));
                None
            }
            BaseInput::Point(p) if p.iter().all(|c| c.is_finite()) => Some(v3(*p)),
            BaseInput::Point(_) => {
                issues.push(FieldIssue::new(ptr("base"), "coordinates must be finite"));
                None
            }
        };
        if let Some(b) = base
            && !scene.volume.contains(&b, 1e-9)
        {
            issues.push(FieldIssue::new(
                ptr("base"),
                format!(
                    "base [{}, {}, {}] lies outside the flight volume {:?} .. {:?}",
                    b.x, b.y, b.z, scene.volume.min, scene.volume.max
                ),
            ));
        }
        drones.push(Drone {
            id: d.id.clone(),
            base: base.unwrap_or_else(Vec3::zeros),
            base_node: 0,
            usable_s: endurance * (1.0 - reserve),
            swap_s,
            params: p,
        });
    }
    // The points: listed, or every vulnerable point in expert order.
    let (points, pointers): (Vec<(String, Vec3)>, Vec<String>) = match &req.points {
        Some(list) => {
            if list.is_empty() || list.len() > crate::request::limits::MAX_WAYPOINTS {
                issues.push(FieldIssue::new(
                    "/points",
                    format!(
                        "needs 1 to {} entries, got {}",
                        crate::request::limits::MAX_WAYPOINTS,
                        list.len()
                    ),
                ));
                (Vec::new(), Vec::new())
            } else {
                match crate::pipeline::resolve_points(&scene, list, "/points") {
                    Ok(p) => {
                        let ptrs = (0..p.len()).map(|k| format!("/points/{k}")).collect();
                        for (k, w) in list.iter().enumerate() {
                            if let WaypointInput::Id(id) = w
                                && let Some(j) = list[..k].iter().position(|o| o == w)
                            {
                                issues.push(FieldIssue::new(
                                    format!("/points/{k}"),
                                    format!("point {id:?} is listed twice (also /points/{j})"),
                                ));
                            }
                        }
                        (p, ptrs)
                    }
                    Err(PlanError::Invalid(i)) => {
                        issues.extend(i);
                        (Vec::new(), Vec::new())
                    }
                    Err(e) => return Err(e),
                }
            }
        }
        None => match scene.mission() {
            Ok(m) => {
                let inner: Vec<(String, Vec3)> = m[1..m.len() - 1].to_vec();
                if inner.is_empty() {
                    issues.push(FieldIssue::new(
                        "/points",
                        "the scene has no vulnerable points: list the points to inspect",
                    ));
                }
                let ptrs = inner
                    .iter()
                    .map(
                        |(id, _)| match scene.vulnerable_points.iter().position(|v| &v.id == id) {
                            Some(j) => format!("/scene/vulnerable_points/{j}"),
                            None => "/scene/vulnerable_points".into(),
                        },
                    )
                    .collect();
                let mut seen = std::collections::BTreeSet::new();
                for (id, _) in &inner {
                    if !seen.insert(id.clone()) {
                        issues.push(FieldIssue::new(
                            "/scene/expert_order",
                            format!("names {id:?} twice: every point is inspected once"),
                        ));
                    }
                }
                (inner, ptrs)
            }
            Err(id) => {
                issues.push(FieldIssue::new(
                    "/scene/expert_order",
                    format!("names unknown vulnerable point {id:?}"),
                ));
                (Vec::new(), Vec::new())
            }
        },
    };
    if !issues.is_empty() {
        return Err(PlanError::Invalid(issues));
    }
    let world = CollisionWorld::new(&scene)
        .map_err(|e| invalid(format!("/scene/obstacles/{}", e.index), e.message))?;
    let margin = params.safety_margin_m;
    for ((id, p), ptr) in points.iter().zip(&pointers) {
        if !scene.volume.contains(p, 1e-9) {
            issues.push(FieldIssue::new(
                ptr.clone(),
                format!(
                    "point {id} at [{}, {}, {}] lies outside the flight volume",
                    p.x, p.y, p.z
                ),
            ));
            continue;
        }
        let c = world.clearance(p);
        if c < margin {
            issues.push(FieldIssue::new(
                ptr.clone(),
                format!("point {id} is {c:.2} m from an obstacle, inside the safety margin of {margin} m"),
            ));
        }
    }
    for (k, d) in drones.iter().enumerate() {
        let c = world.clearance(&d.base);
        if c < margin {
            issues.push(FieldIssue::new(
                format!("/fleet/{k}/base"),
                format!(
                    "the base of {} is inside an obstacle: {c:.2} m from it, inside the safety \
                     margin of {margin} m",
                    d.id
                ),
            ));
        }
    }
    if !issues.is_empty() {
        return Err(PlanError::Invalid(issues));
    }
    // A point that even a straight flight there and back, at rest at both ends, cannot reach
    // within any drone's usable endurance is infeasible whatever the routes turn out to be.
    for ((id, p), ptr) in points.iter().zip(&pointers) {
        let fits = drones.iter().any(|d| {
            let l = (p - d.base).norm();
            let t =
                2.0 * crate::traj::reference::leg_time(
                    l,
                    0.0,
                    0.0,
                    d.params.vmax_mps,
                    d.params.amax_mps2,
                ) + dwell_s;
            t <= d.usable_s
        });
        if !fits {
            return Err(PlanError::Infeasible {
                pointer: Some(ptr.clone()),
                message: format!(
                    "point {id} is farther than the usable endurance allows from every base: \
                     even a straight flight there and back takes longer than \
                     endurance_s * (1 - reserve_fraction)"
                ),
            });
        }
    }
    let n = points.len();
    let mut bases: Vec<Vec3> = Vec::new();
    for d in &mut drones {
        let k = match bases.iter().position(|b| *b == d.base) {
            Some(k) => k,
            None => {
                bases.push(d.base);
                bases.len() - 1
            }
        };
        d.base_node = n + k;
    }
    Ok(PreparedMission {
        scene,
        world,
        points,
        pointers,
        order: req.order.unwrap_or_default(),
        drones,
        bases,
        separation_m,
        dwell_s,
        params,
    })
}

/// A sortie to plan: a drone and the points (indices into `points`) in flight order.
#[derive(Clone, Debug)]
struct Spec {
    drone: usize,
    points: Vec<usize>,
}

/// A planned sortie.
struct Planned {
    plan: PlanResult,
    duration_s: f64,
    /// Per point of the spec: trajectory time of its closest approach, and whether it is within
    /// the inspection tolerance.
    passages_s: Vec<f64>,
    inspected: Vec<bool>,
}

fn plan_spec(p: &PreparedMission, s: &Spec, cancel: &Cancel) -> Result<Planned, PlanError> {
    let d = &p.drones[s.drone];
    let mut legs = Vec::with_capacity(s.points.len() + 2);
    legs.push(("base".to_string(), d.base));
    legs.extend(s.points.iter().map(|&i| p.points[i].clone()));
    legs.push(("base".to_string(), d.base));
    let flight = crate::pipeline::FlightProblem {
        scene: &p.scene,
        world: &p.world,
        points: &legs,
        method: Method::Quayplan,
        params: &d.params,
        simulate: false,
        waypoints_given: false,
    };
    let plan = crate::pipeline::run_flight(&flight, &|_, _| {}, cancel).map_err(|e| match e {
        PlanError::Infeasible { pointer, message } => PlanError::Infeasible {
            pointer,
            message: format!(
                "sortie of {} over {}: {message}",
                d.id,
                s.points
                    .iter()
                    .map(|&i| p.points[i].0.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        },
        other => other,
    })?;
    let dense = DenseSamples::new(&plan.trajectory, DENSE_SPACING_M);
    let tol = d.params.inspection_tolerance_m;
    let mut passages_s = Vec::with_capacity(s.points.len());
    let mut inspected = Vec::with_capacity(s.points.len());
    for &i in &s.points {
        let (dist, t) = closest_approach(&plan.trajectory, &dense, &p.points[i].1);
        passages_s.push(t);
        inspected.push(dist <= tol);
    }
    let duration_s = plan.trajectory.duration_s() + p.dwell_s * s.points.len() as f64;
    Ok(Planned {
        plan,
        duration_s,
        passages_s,
        inspected,
    })
}

/// Plans every spec, on all cores, each result in its slot: the output does not depend on which
/// thread planned what. The first error in spec order wins.
fn plan_all(
    p: &PreparedMission,
    specs: &[&Spec],
    cancel: &Cancel,
) -> Result<Vec<Planned>, PlanError> {
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(specs.len())
        .max(1);
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<Result<Planned, PlanError>>>> =
        Mutex::new((0..specs.len()).map(|_| None).collect());
    std::thread::scope(|sc| {
        for _ in 0..workers {
            sc.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= specs.len() {
                        break;
                    }
                    let r = plan_spec(p, specs[k], cancel);
                    let failed = r.is_err();
                    slots.lock().unwrap_or_else(|e| e.into_inner())[k] = Some(r);
                    if failed {
                        break;
                    }
                }
            });
        }
    });
    let slots = slots.into_inner().unwrap_or_else(|e| e.into_inner());
    let mut out = Vec::with_capacity(specs.len());
    for s in slots {
        match s {
            Some(Ok(x)) => out.push(x),
            Some(Err(e)) => return Err(e),
            // A worker stopped after an error in a later slot: report that error.
            None => {}
        }
    }
    if out.len() == specs.len() {
        Ok(out)
    } else {
        cancel.check()?;
        Err(PlanError::Infeasible {
            pointer: None,
            message: "a sortie could not be planned".into(),
        })
    }
}

/// The estimated plan of one tour: trips (tour positions) and their drones, scored.
struct Candidate {
    trips: Vec<Vec<usize>>,
    drones: Vec<usize>,
    makespan_s: f64,
    total_s: f64,
}

/// Estimates for one tour: per drone, the estimated airborne time of a trip over tour positions
/// i..j, scaled by `ESTIMATE_FACTOR`, with the dwell.
struct TourCost {
    tour: Vec<usize>,
    /// Per speed profile of the drones: prefix sums of the tour's leg times.
    prefix: Vec<Vec<f64>>,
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

/// Runs the whole mission. Deterministic: the same request gives the same result bit for bit.
pub fn run(
    p: &PreparedMission,
    progress: &dyn Fn(Stage, f64),
    cancel: &Cancel,
) -> Result<MissionResult, PlanError> {
    let mut timing = BTreeMap::new();
    let mut clock = Instant::now();
    let mut lap = |name: &str, timing: &mut BTreeMap<String, f64>| {
        let now = Instant::now();
        *timing.entry(name.to_string()).or_insert(0.0) += (now - clock).as_secs_f64() * 1e3;
        clock = now;
    };
    let n = p.points.len();
    let nd = p.drones.len();
    let delta = p.params.corridor_width_m;

    // 1. Estimates.
    progress(Stage::Estimate, 0.02);
    cancel.check()?;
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
    lap("estimate", &mut timing);

    // 2. Orders.
    progress(Stage::Assign, 0.1);
    let expert: Vec<usize> = (0..n).collect();
    let mut tours = vec![expert.clone()];
    if p.order == MissionOrder::Optimized {
        let better = tour::improve(&mut paths, &expert, cancel)?;
        if better != expert {
            tours.push(better);
        }
    }
    let mut costs = Vec::new();
    for t in &tours {
        let mut prefix = Vec::with_capacity(profiles.len());
        for &(v, a) in &profiles {
            let Some(legs) = estimate::leg_times(&mut paths, t, delta, v, a, cancel)? else {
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
    lap("estimate", &mut timing);

    // 3. Cut and assign, under several caps; keep the best estimated schedule.
    let swap: Vec<f64> = p.drones.iter().map(|d| d.swap_s).collect();
    let trip_cost = |tc: &TourCost, d: usize, i: usize, j: usize| -> (f64, f64) {
        // (scaled airborne time, unscaled) of positions i..j by drone d.
        let pr = &tc.prefix[profile_of[d]];
        let flight = base_leg[d][tc.tour[i]] + (pr[j - 1] - pr[i]) + base_leg[d][tc.tour[j - 1]];
        let dwell = p.dwell_s * (j - i) as f64;
        (ESTIMATE_FACTOR * flight + dwell, flight + dwell)
    };
    // May drone d fly positions i..j under `cap`? A single point only needs to fit unscaled.
    let allowed = |tc: &TourCost, d: usize, i: usize, j: usize, cap: f64| -> Option<f64> {
        let (scaled, raw) = trip_cost(tc, d, i, j);
        let usable = p.drones[d].usable_s;
        if j == i + 1 {
            (raw <= usable).then_some(scaled)
        } else {
            (scaled <= usable.min(cap)).then_some(scaled)
        }
    };
    let mut best: Option<Candidate> = None;
    for tc in &costs {
        let split_with = |cap: f64| {
            tour::split(n, |i, j| {
                (0..nd)
                    .filter_map(|d| allowed(tc, d, i, j, cap))
                    .fold(None, |m: Option<f64>, c| Some(m.map_or(c, |m| m.min(c))))
            })
        };
        let full = split_with(f64::INFINITY).map_err(|i| unreachable_point(p, tc.tour[i]))?;
        let total: f64 = full
            .iter()
            .map(|t| {
                (0..nd)
                    .filter_map(|d| allowed(tc, d, t.start, t.end, f64::INFINITY))
                    .fold(f64::INFINITY, f64::min)
            })
            .sum();
        let mut caps = vec![f64::INFINITY];
        for k in 1..=4 {
            for slack in [1.0, 1.05, 1.1, 1.2, 1.3] {
                caps.push(total / (nd * k) as f64 * slack);
            }
        }
        for cap in caps {
            cancel.check()?;
            let Ok(trips) = split_with(cap) else { continue };
            let cost: Vec<Vec<Option<f64>>> = trips
                .iter()
                .map(|t| {
                    (0..nd)
                        .map(|d| allowed(tc, d, t.start, t.end, f64::INFINITY))
                        .collect()
                })
                .collect();
            let Some(of) = assign::assign(&cost, &swap) else {
                continue;
            };
            let fin = assign::finishes(&cost, &swap, &of);
            let makespan_s = fin.iter().copied().fold(0.0, f64::max);
            let total_s: f64 = of
                .iter()
                .enumerate()
                .map(|(t, &d)| cost[t][d].unwrap_or(f64::INFINITY))
                .sum();
            let c = Candidate {
                trips: trips
                    .iter()
                    .map(|t| tc.tour[t.start..t.end].to_vec())
                    .collect(),
                drones: of,
                makespan_s,
                total_s,
            };
            let wins = best.as_ref().is_none_or(|b| {
                c.makespan_s < b.makespan_s - 1e-9
                    || (c.makespan_s <= b.makespan_s + 1e-9 && c.total_s < b.total_s - 1e-9)
            });
            if wins {
                best = Some(c);
            }
        }
    }
    let Some(best) = best else {
        return Err(PlanError::Infeasible {
            pointer: Some("/fleet".into()),
            message: "no drone of the fleet can fly the trips this mission needs".into(),
        });
    };
    lap("assign", &mut timing);

    // 4. Plan every sortie; repair the ones over budget.
    let mut specs: Vec<Spec> = best
        .trips
        .iter()
        .zip(&best.drones)
        .map(|(pts, &d)| Spec {
            drone: d,
            points: pts.clone(),
        })
        .collect();
    let mut planned: Vec<Option<Planned>> = (0..specs.len()).map(|_| None).collect();
    let mut round = 0;
    loop {
        progress(
            Stage::Sorties,
            0.2 + 0.6 * (round as f64 / MAX_REPAIR_ROUNDS as f64),
        );
        cancel.check()?;
        let todo: Vec<usize> = (0..specs.len()).filter(|&k| planned[k].is_none()).collect();
        if todo.is_empty() {
            break;
        }
        let refs: Vec<&Spec> = todo.iter().map(|&k| &specs[k]).collect();
        let results = plan_all(p, &refs, cancel)?;
        for (k, r) in todo.iter().zip(results) {
            planned[*k] = Some(r);
        }
        // Cut every sortie over budget in two, at half its flight time, last first.
        let over: Vec<usize> = (0..specs.len())
            .filter(|&k| {
                let d = &p.drones[specs[k].drone];
                planned[k]
                    .as_ref()
                    .is_some_and(|x| x.duration_s > d.usable_s)
            })
            .collect();
        if over.is_empty() {
            continue;
        }
        round += 1;
        for &k in over.iter().rev() {
            let x = planned[k].take().expect("planned above");
            if specs[k].points.len() == 1 {
                let i = specs[k].points[0];
                let d = &p.drones[specs[k].drone];
                return Err(PlanError::Infeasible {
                    pointer: Some(p.pointers[i].clone()),
                    message: format!(
                        "point {} is farther than the usable endurance allows from every base: \
                         its sortie from {}'s base takes {:.1} s, over {:.1} s",
                        p.points[i].0, d.id, x.duration_s, d.usable_s
                    ),
                });
            }
            if round > MAX_REPAIR_ROUNDS {
                return Err(PlanError::Infeasible {
                    pointer: Some("/fleet".into()),
                    message: format!(
                        "sorties still over the usable endurance after {MAX_REPAIR_ROUNDS} repair rounds"
                    ),
                });
            }
            let half = 0.5 * x.plan.trajectory.duration_s();
            let cut = x
                .passages_s
                .iter()
                .position(|&t| t > half)
                .unwrap_or(x.passages_s.len() - 1)
                .clamp(1, specs[k].points.len() - 1);
            let tail = specs[k].points.split_off(cut);
            let drone = specs[k].drone;
            specs.insert(
                k + 1,
                Spec {
                    drone,
                    points: tail,
                },
            );
            planned.insert(k + 1, None);
        }
    }
    let planned: Vec<Planned> = planned.into_iter().flatten().collect();
    lap("sorties", &mut timing);

    // 5. Deconflict.
    progress(Stage::Deconflict, 0.9);
    let dt = SEPARATION_DT_S;
    let flights: Vec<deconflict::Flight> = planned
        .iter()
        .map(|x| {
            deconflict::sample(
                &x.plan.trajectory,
                &x.passages_s,
                p.dwell_s,
                dt,
                x.plan.metrics.max_speed_mps,
            )
        })
        .collect();
    let mut per_drone: Vec<Vec<usize>> = vec![Vec::new(); nd];
    for (k, s) in specs.iter().enumerate() {
        per_drone[s.drone].push(k);
    }
    let depart = deconflict::schedule(&flights, &per_drone, &swap, dt, p.separation_m, cancel)
        .map_err(PlanError::Stopped)?;
    let mut min_sep: Option<f64> = None;
    for a in 0..flights.len() {
        for b in a + 1..flights.len() {
            if specs[a].drone == specs[b].drone {
                continue;
            }
            if let Some(m) =
                deconflict::min_distance(&flights[a], depart[a], &flights[b], depart[b], dt)
            {
                min_sep = Some(min_sep.map_or(m, |x| x.min(m)));
            }
        }
    }
    lap("deconflict", &mut timing);

    // 6. The result.
    let mut index_of = vec![0usize; specs.len()];
    for list in &per_drone {
        for (i, &k) in list.iter().enumerate() {
            index_of[k] = i;
        }
    }
    let mut inspected = vec![false; n];
    let mut sorties: Vec<(i64, usize, usize, Sortie)> = Vec::with_capacity(specs.len());
    for (k, (s, x)) in specs.iter().zip(planned).enumerate() {
        for (j, &i) in s.points.iter().enumerate() {
            inspected[i] |= x.inspected[j];
        }
        let d = &p.drones[s.drone];
        let depart_s = depart[k] as f64 * dt;
        sorties.push((
            depart[k],
            s.drone,
            index_of[k],
            Sortie {
                drone: d.id.clone(),
                index: index_of[k],
                depart_s,
                land_s: depart_s + x.duration_s,
                duration_s: x.duration_s,
                base: arr(&d.base),
                points: s.points.iter().map(|&i| p.points[i].0.clone()).collect(),
                plan: x.plan,
            },
        ));
    }
    sorties.sort_by_key(|(t, d, i, _)| (*t, *d, *i));
    let sorties: Vec<Sortie> = sorties.into_iter().map(|(_, _, _, s)| s).collect();
    let first = sorties
        .iter()
        .map(|s| s.depart_s)
        .fold(f64::INFINITY, f64::min);
    let last = sorties.iter().map(|s| s.land_s).fold(0.0, f64::max);
    let total_flight_s: f64 = sorties.iter().map(|s| s.duration_s).sum();
    let swaps: f64 = per_drone
        .iter()
        .enumerate()
        .map(|(d, l)| p.drones[d].swap_s * l.len().saturating_sub(1) as f64)
        .sum();
    let points_inspected = inspected.iter().filter(|&&b| b).count();
    let metrics = MissionMetrics {
        makespan_s: if sorties.is_empty() {
            0.0
        } else {
            last - first
        },
        total_flight_s,
        sorties: sorties.len(),
        max_sortie_s: sorties.iter().map(|s| s.duration_s).fold(0.0, f64::max),
        usable_endurance_s: p
            .drones
            .iter()
            .map(|d| d.usable_s)
            .fold(f64::INFINITY, f64::min),
        balanced_bound_s: (total_flight_s + swaps) / nd as f64,
        min_separation_m: min_sep,
        points_total: n,
        points_inspected,
        points_missed: n - points_inspected,
    };
    progress(Stage::Done, 1.0);
    timing.insert("total".into(), timing.values().sum());
    Ok(MissionResult {
        order: p.order,
        sorties,
        metrics,
        timing_ms: timing,
    })
}
