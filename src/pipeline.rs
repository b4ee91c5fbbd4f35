//! The stages in order: route, preprocess, optimize, collision loop, evaluate, simulate.

use crate::eval::{Inspection, Metrics};
use crate::sim::Tracking;
use crate::traj::{Objective, SolveReport, TimeAllocation, Trajectory};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use utoipa::ToSchema;

/// Which planner to run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Ours: exact corridor sized to the free clearance, heuristic times, collision loop as a net.
    #[default]
    Quayplan,
    /// The paper's proposed method: corner cutting, sampled corridor, random times, collision loop.
    Corridor,
    /// The paper's baseline: unconstrained QP, random times, collision loop.
    Uqp,
}

impl Method {
    pub const ALL: [Method; 3] = [Method::Quayplan, Method::Corridor, Method::Uqp];
    pub fn as_str(&self) -> &'static str {
        match self {
            Method::Quayplan => "quayplan",
            Method::Corridor => "corridor",
            Method::Uqp => "uqp",
        }
    }
}

/// The effective parameters of a plan, defaults filled in, so any result can be reproduced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PlanParams {
    /// Corridor half-width delta in metres (upper bound; `quayplan` narrows it per leg to the clearance).
    pub corridor_width_m: f64,
    /// Base length d of the corner-cutting triangle, metres.
    pub preprocess_d_m: f64,
    pub safety_margin_m: f64,
    pub vmax_mps: f64,
    pub amax_mps2: f64,
    pub seed: u64,
    pub sample_dt_s: f64,
    pub time_allocation: TimeAllocation,
    /// What the time allocation aims for: `fastest` (quayplan's default) or `balanced` (the
    /// paper's methods' default: the descent on snap plus time).
    #[serde(default)]
    pub objective: Objective,
    /// Vulnerable-point ids to hover at.
    pub dwell: Vec<String>,
    /// Histogram bin edges in metres, ascending; the last bin is open.
    pub histogram_edges_m: Vec<f64>,
    /// A* grid resolution, metres.
    pub grid_resolution_m: f64,
    /// n_c, corridor samples per segment for `sampled` mode.
    pub corridor_samples: usize,
    /// Weight rho of total time in the descent.
    pub time_weight: f64,
    /// Bound on collision-loop rounds.
    pub max_collision_rounds: u32,
    /// A vulnerable point counts as inspected when the trajectory passes within this distance of
    /// its inspection position, metres.
    #[serde(default = "default_inspection_tolerance_m")]
    pub inspection_tolerance_m: f64,
    /// Most distance, metres, between the straight legs of a mission export and the trajectory
    /// (the exports use at most `corridor_width_m`).
    #[serde(default = "default_export_tolerance_m")]
    pub export_tolerance_m: f64,
    /// The disturbances the simulated flight had, when it had any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simulation: Option<crate::request::SimulationInput>,
}

/// The default of [`PlanParams::inspection_tolerance_m`], metres.
pub const DEFAULT_INSPECTION_TOLERANCE_M: f64 = 0.5;

fn default_inspection_tolerance_m() -> f64 {
    DEFAULT_INSPECTION_TOLERANCE_M
}

fn default_export_tolerance_m() -> f64 {
    crate::request::DEFAULT_EXPORT_TOLERANCE_M
}

/// The route the trajectory follows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct RouteOut {
    /// The reference polyline [x, y, z] in metres: inspection points plus the A* detours.
    pub waypoints: Vec<[f64; 3]>,
    /// Per waypoint: the vulnerable-point id ("start", "L7", "end") or null for A* corners.
    pub labels: Vec<Option<String>>,
}

/// A finished plan: exactly what `quayplan plan --json` prints and `GET /v1/plans/{id}` returns.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct PlanResult {
    pub method: Method,
    pub params: PlanParams,
    pub route: RouteOut,
    pub trajectory: Trajectory,
    pub metrics: Metrics,
    /// One entry per vulnerable point on the route, in route order: how close the trajectory comes
    /// to its inspection position, and whether that is within `params.inspection_tolerance_m`.
    #[serde(default)]
    pub inspections: Vec<Inspection>,
    pub solver: SolveReport,
    /// Wall time per stage in milliseconds.
    pub timing_ms: BTreeMap<String, f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracking: Option<Tracking>,
}

/// Averages or maxima of the paper's four columns (Table 3) plus ours, over a method's trials.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Summary {
    pub collisions_detected: f64,
    pub mean_deviation_m: f64,
    pub max_deviation_m: f64,
    pub length_m: f64,
    pub duration_s: f64,
    /// `null` when no trial had an obstacle to measure to.
    #[schema(required = true)]
    pub min_clearance_m: Option<f64>,
    /// Share of samples in the first histogram bin (0-5 m by default).
    pub share_first_bin: f64,
    /// Vulnerable points passed within the inspection tolerance.
    #[serde(default)]
    pub points_inspected: f64,
    /// Vulnerable points on the route missed by more than the tolerance.
    #[serde(default)]
    pub points_missed: f64,
}

/// One trial of one method in a comparison.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Trial {
    pub seed: u64,
    /// Present when the trial planned.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metrics: Option<Metrics>,
    /// Present when it failed: why.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// Every trial of one method, with its average and maximum (over successful trials).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct MethodComparison {
    pub method: Method,
    pub trials: Vec<Trial>,
    pub average: Summary,
    pub maximum: Summary,
}

/// The result of `quayplan compare` and `POST /v1/comparisons`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ComparisonResult {
    pub trials: u32,
    /// Trial k uses seed + k.
    pub seed: u64,
    pub params: PlanParams,
    pub methods: Vec<MethodComparison>,
}

use crate::cancel::{Cancel, Stop};
use crate::eval::{
    DENSE_SPACING_M, DenseSamples, EvalInput, clearance_along, evaluate_with, inspections,
    volume_clearance,
};
use crate::math::{Vec3, arr, v3};
use crate::request::{
    CompareRequest, FieldIssue, PlanRequest, SceneInput, WaypointInput, resolve_params,
};
use crate::route::{self, RouteOptions};
use crate::scene::Scene;
use crate::scene::collision::CollisionWorld;
use crate::traj::corridor::VolumeBound;
use crate::traj::{Corridor, CorridorMode, TrajError, TrajOptions};
use std::time::Instant;

/// A pipeline stage, reported as progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    Queued,
    Route,
    Preprocess,
    Optimize,
    CollisionCheck,
    Evaluate,
    Simulate,
    /// Missions: travel-time estimates between bases and points.
    Estimate,
    /// Missions: ordering, cutting into sorties and assigning them to drones.
    Assign,
    /// Missions: planning every sortie (and repairing any over budget).
    Sorties,
    /// Missions: departure times that keep airborne drones apart.
    Deconflict,
    Done,
}

impl Stage {
    pub fn as_str(&self) -> &'static str {
        match self {
            Stage::Queued => "queued",
            Stage::Route => "route",
            Stage::Preprocess => "preprocess",
            Stage::Optimize => "optimize",
            Stage::CollisionCheck => "collision_check",
            Stage::Evaluate => "evaluate",
            Stage::Simulate => "simulate",
            Stage::Estimate => "estimate",
            Stage::Assign => "assign",
            Stage::Sorties => "sorties",
            Stage::Deconflict => "deconflict",
            Stage::Done => "done",
        }
    }
}

/// Why a plan did not come out.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The request is wrong: one issue per field (HTTP 422).
    #[error("invalid request: {}", .0.iter().map(|i| format!("{}: {}", i.pointer, i.message)).collect::<Vec<_>>().join("; "))]
    Invalid(Vec<FieldIssue>),
    /// The request is well-formed but cannot be planned (unreachable pair, infeasible corridor,
    /// still colliding after the last round). Also HTTP 422, naming the field where one applies.
    #[error("cannot plan: {message}")]
    Infeasible {
        pointer: Option<String>,
        message: String,
    },
    #[error("stopped: {0:?}")]
    Stopped(Stop),
}

impl From<Stop> for PlanError {
    fn from(s: Stop) -> Self {
        PlanError::Stopped(s)
    }
}

fn invalid(pointer: impl Into<String>, message: impl Into<String>) -> PlanError {
    PlanError::Invalid(vec![FieldIssue::new(pointer, message)])
}

/// A request checked and ready to run: everything cheap is validated here, before queueing.
pub struct Prepared {
    pub scene: Scene,
    pub world: CollisionWorld,
    pub mission: Vec<(String, Vec3)>,
    pub method: Method,
    pub params: PlanParams,
    pub simulate: bool,
    /// Whether the request listed `waypoints` (errors about a mission point then name
    /// `/waypoints/N`, else the scene's field).
    pub waypoints_given: bool,
}

/// The scene of a request: the built-in crane, or a full scene checked by the validator (errors
/// under `/scene`). Shared by plans, comparisons and missions.
pub fn resolve_scene(input: Option<&SceneInput>) -> Result<Scene, PlanError> {
    match input {
        None => Ok(crate::scene::quay_crane::default_scene()),
        Some(SceneInput::Named(n)) if n == "default" => {
            Ok(crate::scene::quay_crane::default_scene())
        }
        Some(SceneInput::Named(n)) => Err(invalid(
            "/scene",
            format!("unknown scene {n:?}; use \"default\" or a scene object"),
        )),
        Some(SceneInput::Full(s)) => {
            let mut issues: Vec<FieldIssue> =
                crate::scene::validate::validate(s, &Default::default())
                    .into_iter()
                    .map(|e| FieldIssue::new(format!("/scene{}", e.pointer), e.message))
                    .collect();
            if let Some(o) = &s.geo_origin {
                issues.extend(
                    o.check()
                        .into_iter()
                        .map(|(f, m)| FieldIssue::new(format!("/scene/geo_origin/{f}"), m)),
                );
            }
            if issues.is_empty() {
                Ok((**s).clone())
            } else {
                Err(PlanError::Invalid(issues))
            }
        }
    }
}

fn resolve_mission(
    scene: &Scene,
    waypoints: Option<&Vec<WaypointInput>>,
) -> Result<Vec<(String, Vec3)>, PlanError> {
    let Some(list) = waypoints else {
        return scene.mission().map_err(|id| {
            invalid(
                "/scene/expert_order",
                format!("names unknown vulnerable point {id:?}"),
            )
        });
    };
    if list.len() < 2 || list.len() > crate::request::limits::MAX_WAYPOINTS {
        return Err(invalid(
            "/waypoints",
            format!(
                "needs 2 to {} entries, got {}",
                crate::request::limits::MAX_WAYPOINTS,
                list.len()
            ),
        ));
    }
    resolve_points(scene, list, "/waypoints")
}

/// Resolves listed points (ids, local or geodetic positions) into labelled positions; errors name
/// `{field}/N`. Positions are labelled `wpN`. Shared by plans (`/waypoints`) and missions
/// (`/points`); no length check.
pub fn resolve_points(
    scene: &Scene,
    list: &[WaypointInput],
    field: &str,
) -> Result<Vec<(String, Vec3)>, PlanError> {
    let mut issues = Vec::new();
    let mut out = Vec::with_capacity(list.len());
    for (k, w) in list.iter().enumerate() {
        match w {
            WaypointInput::Id(id) if id.is_empty() => issues.push(FieldIssue::new(
                format!("{field}/{k}"),
                "must not be empty: a vulnerable-point id, \"start\" or \"end\"",
            )),
            WaypointInput::Id(id) if id == "start" => out.push((id.clone(), v3(scene.start))),
            WaypointInput::Id(id) if id == "end" => out.push((id.clone(), v3(scene.end))),
            WaypointInput::Id(id) => match scene.vulnerable_points.iter().find(|v| &v.id == id) {
                Some(v) => out.push((id.clone(), v.inspection_point())),
                None => issues.push(FieldIssue::new(
                    format!("{field}/{k}"),
                    format!("no vulnerable point has id {id:?}"),
                )),
            },
            WaypointInput::Point(p) => {
                if p.iter().all(|c| c.is_finite()) {
                    out.push((format!("wp{k}"), v3(*p)));
                } else {
                    issues.push(FieldIssue::new(
                        format!("{field}/{k}"),
                        "coordinates must be finite",
                    ));
                }
            }
            WaypointInput::Geodetic(g) => match geodetic_waypoint(scene, g) {
                Ok(p) => out.push((format!("wp{k}"), p)),
                Err((sub, message)) => issues.push(FieldIssue::new(
                    match sub {
                        Some(f) => format!("{field}/{k}/{f}"),
                        None => format!("{field}/{k}"),
                    },
                    message,
                )),
            },
        }
    }
    if issues.is_empty() {
        Ok(out)
    } else {
        Err(PlanError::Invalid(issues))
    }
}

/// A WGS84 waypoint in the scene's local frame, or (field, why not).
fn geodetic_waypoint(
    scene: &Scene,
    g: &crate::geo::Geodetic,
) -> Result<Vec3, (Option<&'static str>, String)> {
    let Some(origin) = &scene.geo_origin else {
        return Err((
            None,
            "a geodetic waypoint needs the scene's geo_origin, and this scene has none: give \
             scene.geo_origin or use local [x, y, z] coordinates"
                .into(),
        ));
    };
    let lim = crate::geo::MAX_ABS_LAT_DEG;
    for (f, v, lo, hi) in [
        ("lat_deg", g.lat_deg, -lim, lim),
        ("lon_deg", g.lon_deg, -180.0, 180.0),
        ("alt_m", g.alt_m, -1e4, 1e5),
    ] {
        if !(v.is_finite() && (lo..=hi).contains(&v)) {
            return Err((
                Some(f),
                format!("must be a finite number in [{lo}, {hi}], got {v}"),
            ));
        }
    }
    let p = origin.to_local(g);
    if p.iter().all(|c| c.is_finite()) {
        Ok(p)
    } else {
        Err((None, "does not convert to a finite local point".into()))
    }
}

/// Pointer of mission entry `id` for error messages: `/waypoints/N` when the request listed the
/// waypoints, else `/scene/start`, `/scene/end` or `/scene/vulnerable_points/J`.
fn mission_pointer(
    req_has_waypoints: bool,
    scene: &Scene,
    mission: &[(String, Vec3)],
    id: &str,
) -> Option<String> {
    let k = mission.iter().position(|(m, _)| m == id)?;
    Some(if req_has_waypoints {
        format!("/waypoints/{k}")
    } else if id == "start" || id == "end" {
        format!("/scene/{id}")
    } else {
        match scene.vulnerable_points.iter().position(|v| v.id == id) {
            Some(j) => format!("/scene/vulnerable_points/{j}"),
            None => "/scene/vulnerable_points".to_string(),
        }
    })
}

/// Checks a plan request and builds what the run needs. Cheap: no routing or optimization.
pub fn prepare(req: &PlanRequest) -> Result<Prepared, PlanError> {
    let scene = resolve_scene(req.scene.as_ref())?;
    let method = req.method.unwrap_or_default();
    let mut p = prepare_with(
        scene,
        req.waypoints.as_ref(),
        method,
        req.params.as_ref(),
        req.simulate.unwrap_or(false) || req.simulation.is_some(),
    )?;
    if let Some(sim) = &req.simulation {
        let issues = sim.check("/simulation");
        if !issues.is_empty() {
            return Err(PlanError::Invalid(issues));
        }
        p.params.simulation = Some(sim.clone());
    }
    Ok(p)
}

fn prepare_with(
    scene: Scene,
    waypoints: Option<&Vec<WaypointInput>>,
    method: Method,
    params: Option<&crate::request::ParamsInput>,
    simulate: bool,
) -> Result<Prepared, PlanError> {
    let params = resolve_params(params, method, &scene, "/params").map_err(PlanError::Invalid)?;
    // Refuse a grid too fine for the volume here, at the POST, rather than in the job when the
    // first blocked leg needs it: the client learns it at once, whatever the legs turn out to be.
    let max_cells = RouteOptions::default().max_cells;
    if let Err(e) = route::grid::Grid::new(&scene.volume, params.grid_resolution_m, max_cells) {
        return Err(invalid(
            "/params/grid_resolution_m",
            grid_too_large(e.cells, max_cells, &scene),
        ));
    }
    let mission = resolve_mission(&scene, waypoints)?;
    // Every point of the flight lies in the volume: refused here, naming the waypoint, rather than
    // in the job.
    let outside: Vec<FieldIssue> = mission
        .iter()
        .filter(|(_, p)| !scene.volume.contains(p, 1e-9))
        .map(|(id, p)| {
            let ptr = mission_pointer(waypoints.is_some(), &scene, &mission, id)
                .unwrap_or_else(|| "/waypoints".into());
            FieldIssue::new(
                ptr,
                format!(
                    "point {id} at [{}, {}, {}] lies outside the flight volume {:?} .. {:?}",
                    p.x, p.y, p.z, scene.volume.min, scene.volume.max
                ),
            )
        })
        .collect();
    if !outside.is_empty() {
        return Err(PlanError::Invalid(outside));
    }
    // Points closer than 1 mm are one point; a mission needs two distinct ones.
    let (pts, labels): (Vec<Vec3>, Vec<Option<String>>) =
        mission.iter().map(|(id, p)| (*p, Some(id.clone()))).unzip();
    if route::preprocess::merge_duplicates(&pts, &labels, route::preprocess::DUPLICATE_TOL_M)
        .0
        .len()
        < 2
    {
        let pointer = if waypoints.is_some() {
            "/waypoints"
        } else {
            "/scene"
        };
        return Err(invalid(
            pointer,
            "all points coincide (within 1 mm): a flight needs two distinct points",
        ));
    }
    let world = CollisionWorld::new(&scene)
        .map_err(|e| invalid(format!("/scene/obstacles/{}", e.index), e.message))?;
    // A point inside an obstacle (with the margin) is a request error, named, before any work.
    let mut issues = Vec::new();
    for (id, p) in &mission {
        let c = world.clearance(p);
        if c < params.safety_margin_m {
            let ptr = mission_pointer(waypoints.is_some(), &scene, &mission, id)
                .unwrap_or_else(|| "/scene".into());
            issues.push(FieldIssue::new(
                ptr,
                format!(
                    "point {id} is {c:.2} m from an obstacle, inside the safety margin of {} m",
                    params.safety_margin_m
                ),
            ));
        }
    }
    if !issues.is_empty() {
        return Err(PlanError::Invalid(issues));
    }
    Ok(Prepared {
        scene,
        world,
        mission,
        method,
        params,
        simulate,
        waypoints_given: waypoints.is_some(),
    })
}

/// Yaw per waypoint: at a vulnerable point with a normal, face the structure; elsewhere interpolate
/// (unwrapped, by arc length) between the neighbouring known yaws; 0 when nothing is known.
fn waypoint_yaws(scene: &Scene, wps: &[Vec3], labels: &[Option<String>]) -> Vec<f64> {
    let known: Vec<Option<f64>> = labels
        .iter()
        .map(|l| {
            let id = l.as_deref()?;
            let vp = scene.vulnerable_points.iter().find(|v| v.id == id)?;
            let n = v3(vp.normal?);
            (n.x.hypot(n.y) > 1e-9).then(|| (-n.y).atan2(-n.x))
        })
        .collect();
    let mut s = vec![0.0; wps.len()];
    for k in 1..wps.len() {
        s[k] = s[k - 1] + (wps[k] - wps[k - 1]).norm();
    }
    let idx: Vec<usize> = (0..wps.len()).filter(|&k| known[k].is_some()).collect();
    if idx.is_empty() {
        return vec![0.0; wps.len()];
    }
    (0..wps.len())
        .map(|k| {
            let after = idx.iter().copied().find(|&j| j >= k);
            let before = idx.iter().copied().rev().find(|&j| j <= k);
            match (before, after) {
                (Some(b), Some(a)) if a != b => {
                    let (yb, ya) = (known[b].unwrap(), known[a].unwrap());
                    let d = (ya - yb + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                        - std::f64::consts::PI;
                    let u = if s[a] > s[b] {
                        (s[k] - s[b]) / (s[a] - s[b])
                    } else {
                        0.0
                    };
                    yb + d * u
                }
                (Some(b), _) => known[b].unwrap(),
                (None, Some(a)) => known[a].unwrap(),
                (None, None) => 0.0,
            }
        })
        .collect()
}

fn traj_error(e: TrajError) -> PlanError {
    match e {
        TrajError::Stopped(s) => PlanError::Stopped(s),
        TrajError::CorridorInfeasible { detail } => PlanError::Infeasible {
            pointer: Some("/params/corridor_width_m".into()),
            message: format!("the corridor is infeasible: {detail}"),
        },
        TrajError::BadParameter { name, detail } => PlanError::Infeasible {
            pointer: Some(format!("/params/{name}")),
            message: detail,
        },
        other => PlanError::Infeasible {
            pointer: None,
            message: other.to_string(),
        },
    }
}

/// What one flight needs, borrowed: the shared core of a plan (`run`) and of a mission's sortie
/// (`plan_legs`).
pub struct Legs<'a> {
    pub scene: &'a Scene,
    pub world: &'a CollisionWorld,
    /// The points in flight order, labelled.
    pub mission: &'a [(String, Vec3)],
    pub method: Method,
    pub params: &'a PlanParams,
    pub simulate: bool,
    /// Whether errors about a mission point name `/waypoints/N` (else the scene's field).
    pub waypoints_given: bool,
}

impl<'a> From<&'a Prepared> for Legs<'a> {
    fn from(p: &'a Prepared) -> Self {
        Legs {
            scene: &p.scene,
            world: &p.world,
            mission: &p.mission,
            method: p.method,
            params: &p.params,
            simulate: p.simulate,
            waypoints_given: p.waypoints_given,
        }
    }
}

/// Runs a prepared plan: route, preprocess, optimize, collision loop, evaluate, simulate.
pub fn run(
    p: &Prepared,
    progress: &dyn Fn(Stage, f64),
    cancel: &Cancel,
) -> Result<PlanResult, PlanError> {
    run_legs(&Legs::from(p), progress, cancel)
}

/// Plans one leg sequence (labelled points in flight order) with the given method and parameters:
/// the same stages, metrics and checks as `POST /v1/plans`. The points are assumed checked (in
/// the volume, clear of the margin). Missions plan every sortie through this.
pub fn plan_legs(
    scene: &Scene,
    world: &CollisionWorld,
    mission: &[(String, Vec3)],
    method: Method,
    params: &PlanParams,
    cancel: &Cancel,
) -> Result<PlanResult, PlanError> {
    let legs = Legs {
        scene,
        world,
        mission,
        method,
        params,
        simulate: false,
        waypoints_given: false,
    };
    run_legs(&legs, &|_, _| {}, cancel)
}

fn run_legs(
    p: &Legs<'_>,
    progress: &dyn Fn(Stage, f64),
    cancel: &Cancel,
) -> Result<PlanResult, PlanError> {
    let mut timing = BTreeMap::new();
    let margin = p.params.safety_margin_m;
    let mut clock = Instant::now();
    let mut lap = |name: &str, timing: &mut BTreeMap<String, f64>| {
        let now = Instant::now();
        *timing.entry(name.to_string()).or_insert(0.0) += (now - clock).as_secs_f64() * 1e3;
        clock = now;
    };

    progress(Stage::Route, 0.05);
    cancel.check()?;
    let opts = RouteOptions {
        resolution_m: p.params.grid_resolution_m,
        margin_m: margin,
        ..RouteOptions::default()
    };
    let route = route::plan_route(p.world, &p.scene.volume, p.mission, &opts, cancel)
        .map_err(|e| route_error(e, p))?;
    let (route_pts, route_labels) =
        route::preprocess::merge_duplicates(&route.waypoints, &route.labels, 1e-3);
    lap("route", &mut timing);

    progress(Stage::Preprocess, 0.15);
    cancel.check()?;
    let is_dwell = |l: &Option<String>| l.as_ref().is_some_and(|id| p.params.dwell.contains(id));
    let (mut wps, mut labels) = match p.method {
        Method::Corridor => {
            let keep: Vec<bool> = route_labels.iter().map(is_dwell).collect();
            route::preprocess::preprocess(
                p.world,
                &route_pts,
                &route_labels,
                &keep,
                p.params.preprocess_d_m,
                margin,
            )
        }
        Method::Quayplan => {
            let m = split_length_m(&route_pts, p.params.vmax_mps, p.params.amax_mps2);
            split_long_legs(&route_pts, &route_labels, m)
        }
        Method::Uqp => (route_pts.clone(), route_labels.clone()),
    };
    let (w2, l2) = route::preprocess::merge_duplicates(&wps, &labels, 1e-3);
    wps = w2;
    labels = l2;
    // Per-leg corridor widths.
    let mut deltas: Vec<f64> = match p.method {
        Method::Uqp => Vec::new(),
        Method::Corridor => vec![p.params.corridor_width_m; wps.len().saturating_sub(1)],
        // Every point of segment i lies within 2 delta_i of leg i (exact mode), so delta_i <=
        // (clearance_i - margin) / 2 keeps it clear of every obstacle by the margin. Under
        // `fastest` the tube is also kept no wider than an axis-aligned leg's ([`tube_cap_m`]).
        Method::Quayplan => wps
            .windows(2)
            .map(|w| {
                let free = p.world.segment_clearance(&w[0], &w[1]) - margin;
                (0.5 * free)
                    .min(tube_cap_m(p.params, &(w[1] - w[0])))
                    .max(MIN_DELTA_M)
            })
            .collect(),
    };
    let mut yaws = waypoint_yaws(p.scene, &wps, &labels);
    lap("preprocess", &mut timing);

    let mut collisions = 0u32;
    let mut volume_exits = 0u32;
    let mut round = 0u32;
    let (plan, dense, vol) = loop {
        progress(
            Stage::Optimize,
            0.2 + 0.5 * (round as f64 / (p.params.max_collision_rounds as f64 + 1.0)),
        );
        cancel.check()?;
        let dwell: Vec<usize> = (1..wps.len().saturating_sub(1))
            .filter(|&k| is_dwell(&labels[k]))
            .collect();
        let topts = TrajOptions {
            vmax_mps: p.params.vmax_mps,
            amax_mps2: p.params.amax_mps2,
            time_allocation: p.params.time_allocation,
            seed: p.params.seed,
            rho: p.params.time_weight,
            corridor: match p.method {
                Method::Uqp => None,
                Method::Corridor => Some(Corridor {
                    mode: CorridorMode::Sampled,
                    deltas_m: deltas.clone(),
                    samples_per_segment: p.params.corridor_samples,
                    joint_box_m: Vec::new(),
                    volume: None,
                }),
                Method::Quayplan => Some(Corridor {
                    mode: CorridorMode::Exact,
                    deltas_m: deltas.clone(),
                    samples_per_segment: p.params.corridor_samples,
                    volume: Some(VolumeBound {
                        min: v3(p.scene.volume.min),
                        max: v3(p.scene.volume.max),
                        margin_m: margin,
                    }),
                    joint_box_m: joint_boxes(p.params, &wps, &labels),
                }),
            },
            dwell,
            objective: p.params.objective,
            ..TrajOptions::default()
        };
        let plan = crate::traj::plan(&wps, &yaws, &topts, cancel).map_err(traj_error)?;
        lap("optimize", &mut timing);
        progress(
            Stage::CollisionCheck,
            0.2 + 0.5 * ((round as f64 + 0.5) / (p.params.max_collision_rounds as f64 + 1.0)),
        );
        let dense = DenseSamples::new(&plan.trajectory, DENSE_SPACING_M);
        let obstacle_hits = clearance_along(p.world, &dense, margin).colliding_segments;
        // The floor and the walls are obstacles too: a segment that leaves the volume (proven per
        // axis polynomial, not sampled) is repaired like a hit.
        let vol = volume_clearance(&plan.trajectory, &p.scene.volume);
        let mut hits: Vec<usize> = obstacle_hits
            .iter()
            .chain(&vol.exiting_segments)
            .copied()
            .collect();
        hits.sort_unstable();
        hits.dedup();
        lap("collision_check", &mut timing);
        if hits.is_empty() {
            break (plan, dense, vol);
        }
        collisions += hits.len() as u32;
        volume_exits += vol.exiting_segments.len() as u32;
        round += 1;
        if round > p.params.max_collision_rounds {
            let what = match (obstacle_hits.is_empty(), vol.exiting_segments.is_empty()) {
                (false, true) => "still hits the structure".to_string(),
                (true, false) => format!(
                    "still leaves the flight volume (by {:.3} m)",
                    -vol.min_clearance_m
                ),
                _ => format!(
                    "still hits the structure and leaves the flight volume (by {:.3} m)",
                    -vol.min_clearance_m
                ),
            };
            return Err(PlanError::Infeasible {
                pointer: Some("/params/max_collision_rounds".into()),
                message: format!(
                    "the trajectory {what} after {} collision rounds",
                    p.params.max_collision_rounds
                ),
            });
        }
        // Insert the midpoint of every offending leg, last first so indices stay valid.
        for &k in hits.iter().rev() {
            let mid = 0.5 * (wps[k] + wps[k + 1]);
            if (wps[k + 1] - wps[k]).norm() < 4e-3 {
                return Err(PlanError::Infeasible {
                    pointer: None,
                    message: format!(
                        "leg {k} collides or leaves the flight volume but is too short to split"
                    ),
                });
            }
            wps.insert(k + 1, mid);
            labels.insert(k + 1, None);
            yaws.insert(k + 1, 0.5 * (yaws[k] + yaws[k + 1]));
            if !deltas.is_empty() {
                deltas.insert(k + 1, deltas[k]);
            }
        }
    };

    progress(Stage::Evaluate, 0.8);
    cancel.check()?;
    let mut metrics = evaluate_with(&EvalInput {
        traj: &plan.trajectory,
        dense: &dense,
        route: &route_pts,
        world: p.world,
        margin_m: margin,
        sample_dt_s: p.params.sample_dt_s,
        histogram_edges_m: &p.params.histogram_edges_m,
        collisions_detected: collisions,
    });
    metrics.volume_exits = volume_exits;
    metrics.min_volume_clearance_m = if vol.min_clearance_m.is_finite() {
        vol.min_clearance_m
    } else {
        0.0
    };
    let is_point = |id: &str| p.scene.vulnerable_points.iter().any(|v| v.id == id);
    let (inspections, inspected, missed) = inspections(
        &plan.trajectory,
        &dense,
        &route_pts,
        &route_labels,
        &is_point,
        p.params.inspection_tolerance_m,
    );
    metrics.points_inspected = inspected;
    metrics.points_missed = missed;
    metrics.reference_duration_s = crate::traj::reference::reference(
        &route_pts,
        p.params.corridor_width_m,
        p.params.vmax_mps,
        p.params.amax_mps2,
    )
    .duration_s;
    lap("evaluate", &mut timing);

    let tracking = if p.simulate {
        progress(Stage::Simulate, 0.9);
        let opts = crate::sim::SimOptions {
            sample_dt_s: p.params.sample_dt_s.max(0.01),
            seed: p.params.seed,
            disturbances: p
                .params
                .simulation
                .as_ref()
                .map(|s| s.disturbances())
                .unwrap_or_default(),
            ..Default::default()
        };
        let t = crate::sim::simulate(&plan.trajectory, &opts, cancel).map_err(|e| match e {
            crate::sim::SimError::Stopped(s) => PlanError::Stopped(s),
            other => PlanError::Infeasible {
                pointer: Some("/simulate".into()),
                message: other.to_string(),
            },
        })?;
        lap("simulate", &mut timing);
        Some(t)
    } else {
        None
    };
    progress(Stage::Done, 1.0);
    timing.insert("total".into(), timing.values().sum());
    Ok(PlanResult {
        method: p.method,
        params: p.params.clone(),
        route: RouteOut {
            waypoints: route_pts.iter().map(arr).collect(),
            labels: route_labels,
        },
        trajectory: plan.trajectory,
        metrics,
        inspections,
        solver: plan.report,
        timing_ms: timing,
        tracking,
    })
}

/// The narrowest corridor `quayplan` uses, in metres, where a leg's clearance leaves less.
const MIN_DELTA_M: f64 = 0.02;

/// The largest Euclidean length of a vector perpendicular to the unit direction `t` whose world
/// components are all at most 1 in magnitude: the exact tube's perpendicular reach per metre of
/// delta (sqrt(2) for a leg along an axis, up to sqrt(3) on a diagonal). The vectors form the cross
/// section of the unit cube by the plane through 0 normal to t, a polygon whose corners lie on the
/// cube's edges: on the edge with the other two components at +-1, the free one is fixed by
/// p . t = 0.
fn perp_box_reach(t: &Vec3) -> f64 {
    let mut best: f64 = 2.0;
    for a in 0..3 {
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        for (sb, sc) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let r = sb * t[b] + sc * t[c];
            if t[a].abs() > 1e-12 {
                let x = -r / t[a];
                if x.abs() <= 1.0 + 1e-12 {
                    best = best.max(x * x + 2.0);
                }
            } else if r.abs() <= 1e-12 {
                best = best.max(3.0);
            }
        }
    }
    best.sqrt()
}

/// The exact tube bounds each world component of the perpendicular offset by delta, so on a
/// diagonal leg it reaches farther (up to sqrt(3) delta) than on a leg along an axis (sqrt(2)
/// delta). Under `fastest`, whose free corners ([`joint_boxes`]) use the tube to its edge, a leg's
/// delta is capped so that its tube reaches no farther than an axis-aligned leg's:
/// `corridor_width_m` sqrt(2) / [`perp_box_reach`]. On the default crane this keeps the max
/// deviation at 0.47 m (0.535 m without the cap) for 0.3 % more flight. `balanced` keeps
/// `corridor_width_m` on every leg (the paper's corridor).
fn tube_cap_m(params: &PlanParams, leg: &Vec3) -> f64 {
    let w = params.corridor_width_m;
    let len = leg.norm();
    if params.objective != Objective::Fastest || len.is_nan() || len <= 0.0 {
        return w;
    }
    w * std::f64::consts::SQRT_2 / perp_box_reach(&(leg / len))
}

/// Share of the inspection tolerance (as a Euclidean distance) that an inspection point's joint
/// may move off its point.
const JOINT_INSPECT_SHARE: f64 = 0.95;

/// How far the `fastest` corridor QP may move each joint of the quayplan pieces off its waypoint
/// ([`Corridor::joint_box_m`]); `balanced` keeps every joint fixed (the paper's).
///
/// Passing exactly through a corner forces an S-bend: the path must curve outwards on the way in
/// to reach the vertex with a tangent between the two legs, then inwards. A free corner lets the
/// QP round it on the inside, as the time-optimal reference's arc does (issue 16: 209.8 s to
/// 195.8 s on the default crane, 195.9 s with the two re-timing rounds of today). Chosen:
/// - a corner may move within `corridor_width_m` of its waypoint per axis, and it stays inside
///   both legs' tubes;
/// - an inspection point stays within `JOINT_INSPECT_SHARE` of `inspection_tolerance_m` of its
///   point (box half-width share * tol / sqrt(3)), so it is still inspected;
/// - the ends, dwell points and the points that split a straight leg stay fixed. Letting split
///   points slide along their leg was measured and is slower (226 s on the default crane): the
///   objective then trades the sliding for a lower jerk, not for a shorter flight.
fn joint_boxes(params: &PlanParams, wps: &[Vec3], labels: &[Option<String>]) -> Vec<f64> {
    let n = wps.len();
    let mut out = vec![0.0; n];
    if params.objective != Objective::Fastest {
        return out;
    }
    let inspect_box = JOINT_INSPECT_SHARE * params.inspection_tolerance_m / 3f64.sqrt();
    for j in 1..n.saturating_sub(1) {
        let label = labels.get(j).cloned().flatten();
        if label.as_ref().is_some_and(|id| params.dwell.contains(id)) {
            continue;
        }
        let (u, v) = (wps[j] - wps[j - 1], wps[j + 1] - wps[j]);
        let (lu, lv) = (u.norm(), v.norm());
        let straight = u.cross(&v).norm() <= 1e-9 * lu * lv && u.dot(&v) > 0.0;
        if !(lu > 0.0 && lv > 0.0) || straight {
            continue;
        }
        let mut b = params.corridor_width_m;
        if label.is_some() {
            b = b.min(inspect_box);
        }
        if b.is_finite() && b > 0.0 {
            out[j] = b;
        }
    }
    out
}

fn route_error(e: route::RouteError, p: &Legs<'_>) -> PlanError {
    use route::RouteError as R;
    match e {
        R::Stopped(s) => PlanError::Stopped(s),
        R::PointInObstacle { id, clearance_m } => PlanError::Infeasible {
            pointer: mission_pointer(p.waypoints_given, p.scene, p.mission, &id),
            message: format!("point {id} is inside an obstacle (clearance {clearance_m:.2} m)"),
        },
        R::OutOfVolume { id } => PlanError::Infeasible {
            pointer: mission_pointer(p.waypoints_given, p.scene, p.mission, &id),
            message: format!("point {id} is outside the flight volume"),
        },
        R::Unreachable { from, to } => PlanError::Infeasible {
            pointer: mission_pointer(p.waypoints_given, p.scene, p.mission, &to),
            message: format!("no collision-free path from {from} to {to}"),
        },
        R::InvalidOptions(message) => PlanError::Infeasible {
            pointer: Some("/params/grid_resolution_m".into()),
            message,
        },
        R::TooLarge { cells, max_cells } => PlanError::Infeasible {
            pointer: Some("/params/grid_resolution_m".into()),
            message: grid_too_large(cells, max_cells, p.scene),
        },
    }
}

/// How long a `quayplan` piece may be, in units of vmax^2 / amax (12 m at 6 m/s and 3 m/s^2).
///
/// One degree-7 piece that starts and ends slow peaks at 35/16 of its mean speed, so it cannot
/// cruise: a 38 m leg took 13.8 s where a trapezoid at vmax takes 8.3 s. Pieces joined on the
/// straight leg can, and the exact corridor keeps them on it. On the default crane, 1.25 (15 m,
/// 84 pieces) cut the flight from 299 s to 225 s at the same deviation; shorter pieces gained
/// little more (217 s at 10 m, 110 pieces) for a much larger QP, because the sharp corners then
/// set the pace. (Measured with three re-timing rounds; with the two of `traj::plan` now, 227 s.)
const SPLIT_LENGTH_ACCEL_UNITS: f64 = 1.25;
/// The split adds at most as many pieces as the route has legs, but at least `SPLIT_MIN_ADDED`
/// and at most `SPLIT_MAX_ADDED`, so the QP grows by a bounded amount whatever the route's size
/// and the limits, while a short mission of long legs can still cruise.
const SPLIT_MIN_ADDED: usize = 64;
const SPLIT_MAX_ADDED: usize = 256;
/// No piece is made shorter than this, whatever the limits: slow, agile vehicles gain nothing from
/// pieces of millimetres, and the engine refuses legs under 1 mm.
const SPLIT_MIN_PIECE_M: f64 = 1.0;

/// The piece length for `split_long_legs`: `SPLIT_LENGTH_ACCEL_UNITS` vmax^2/amax, at least
/// `SPLIT_MIN_PIECE_M`, lengthened (doubled) until the split adds no more than its budget of pieces.
fn split_length_m(pts: &[Vec3], vmax_mps: f64, amax_mps2: f64) -> f64 {
    let legs = pts.len().saturating_sub(1);
    let budget = legs + legs.clamp(SPLIT_MIN_ADDED, SPLIT_MAX_ADDED);
    let pieces = |m: f64| -> f64 {
        pts.windows(2)
            .map(|w| ((w[1] - w[0]).norm() / m).ceil().max(1.0))
            .sum()
    };
    let mut m = (SPLIT_LENGTH_ACCEL_UNITS * vmax_mps * vmax_mps / amax_mps2).max(SPLIT_MIN_PIECE_M);
    // Each doubling about halves the pieces; 64 doublings outgrow any finite leg.
    for _ in 0..64 {
        if !(m.is_finite() && m > 0.0) || pieces(m) <= budget as f64 {
            break;
        }
        m *= 2.0;
    }
    if m.is_finite() && m > 0.0 {
        m
    } else {
        f64::INFINITY
    }
}

/// Splits every leg longer than `max_m` into equal pieces joined by unlabelled points on the leg.
fn split_long_legs(
    pts: &[Vec3],
    labels: &[Option<String>],
    max_m: f64,
) -> (Vec<Vec3>, Vec<Option<String>>) {
    let mut out = Vec::with_capacity(pts.len());
    let mut out_labels = Vec::with_capacity(pts.len());
    for (k, p) in pts.iter().enumerate() {
        if k > 0 {
            let a = pts[k - 1];
            let n = ((p - a).norm() / max_m).ceil();
            if n.is_finite() && n > 1.0 {
                for j in 1..n as usize {
                    out.push(a + (p - a) * (j as f64 / n));
                    out_labels.push(None);
                }
            }
        }
        out.push(*p);
        out_labels.push(labels[k].clone());
    }
    (out, out_labels)
}

/// What to tell a client whose A* grid is too fine, with the finest resolution that would do.
pub(crate) fn grid_too_large(cells: u64, max_cells: u64, scene: &Scene) -> String {
    let (lo, hi) = scene.volume.bounds();
    let v = (hi - lo).map(|e| e.max(0.0)).product();
    // n cells of side r fill about v / r^3; round up to the centimetre so the advice holds.
    let finest = ((v / max_cells as f64).cbrt() * 100.0).ceil() / 100.0;
    format!(
        "the A* grid over the flight volume would have {cells} cells, more than the limit of \
         {max_cells}; use grid_resolution_m >= {finest:.2}"
    )
}

/// Plans a request end to end (prepare + run).
pub fn plan(
    req: &PlanRequest,
    progress: &dyn Fn(Stage, f64),
    cancel: &Cancel,
) -> Result<PlanResult, PlanError> {
    run(&prepare(req)?, progress, cancel)
}

/// A comparison checked and ready to run.
pub struct PreparedCompare {
    pub scene: Scene,
    pub runs: Vec<Prepared>,
    pub trials: u32,
    pub seed: u64,
    pub params: PlanParams,
}

/// Checks a comparison request.
pub fn prepare_compare(req: &CompareRequest) -> Result<PreparedCompare, PlanError> {
    let scene = resolve_scene(req.scene.as_ref())?;
    let trials = req.trials.unwrap_or(crate::request::limits::DEFAULT_TRIALS);
    if trials == 0 || trials > crate::request::limits::MAX_TRIALS {
        return Err(invalid(
            "/trials",
            format!(
                "must be in [1, {}], got {trials}",
                crate::request::limits::MAX_TRIALS
            ),
        ));
    }
    let methods = req.methods.clone().unwrap_or_else(|| Method::ALL.to_vec());
    if methods.is_empty() {
        return Err(invalid("/methods", "name at least one method"));
    }
    let mut runs = Vec::new();
    for m in methods {
        runs.push(prepare_with(
            scene.clone(),
            req.waypoints.as_ref(),
            m,
            req.params.as_ref(),
            false,
        )?);
    }
    let params = runs[0].params.clone();
    Ok(PreparedCompare {
        scene,
        trials,
        seed: params.seed,
        params,
        runs,
    })
}

fn summarize(ms: &[&Metrics], pick: fn(f64, f64) -> f64, mean: bool) -> Summary {
    let n = ms.len().max(1) as f64;
    let fold = |f: &dyn Fn(&Metrics) -> f64| {
        if ms.is_empty() {
            return 0.0;
        }
        let v = ms.iter().map(|m| f(m));
        if mean {
            v.sum::<f64>() / n
        } else {
            v.fold(f64::NEG_INFINITY, pick)
        }
    };
    Summary {
        collisions_detected: fold(&|m| m.collisions_detected as f64),
        mean_deviation_m: fold(&|m| m.mean_deviation_m),
        max_deviation_m: fold(&|m| m.max_deviation_m),
        length_m: fold(&|m| m.length_m),
        duration_s: fold(&|m| m.duration_s),
        min_clearance_m: {
            let c: Vec<f64> = ms.iter().filter_map(|m| m.min_clearance_m).collect();
            (!c.is_empty()).then(|| {
                if mean {
                    c.iter().sum::<f64>() / c.len() as f64
                } else {
                    c.into_iter().fold(f64::NEG_INFINITY, pick)
                }
            })
        },
        share_first_bin: fold(&|m| m.deviation_histogram.first().map_or(0.0, |b| b.share)),
        points_inspected: fold(&|m| m.points_inspected as f64),
        points_missed: fold(&|m| m.points_missed as f64),
    }
}

/// Runs every method over the trials; trial k uses seed + k.
pub fn run_compare(
    c: &PreparedCompare,
    progress: &dyn Fn(Stage, f64),
    cancel: &Cancel,
) -> Result<ComparisonResult, PlanError> {
    let total = (c.runs.len() as u32 * c.trials).max(1) as f64;
    let mut done = 0.0;
    let mut methods = Vec::new();
    for base in &c.runs {
        let mut trials = Vec::new();
        for k in 0..c.trials {
            cancel.check()?;
            let seed = base.params.seed.wrapping_add(k as u64);
            let mut params = base.params.clone();
            params.seed = seed;
            let prepared = Prepared {
                scene: base.scene.clone(),
                world: CollisionWorld::new(&base.scene)
                    .map_err(|e| invalid(format!("/scene/obstacles/{}", e.index), e.message))?,
                mission: base.mission.clone(),
                method: base.method,
                params,
                simulate: false,
                waypoints_given: base.waypoints_given,
            };
            let stage = |s: Stage, f: f64| {
                if s != Stage::Done {
                    progress(s, (done + f) / total)
                }
            };
            match run(&prepared, &stage, cancel) {
                Ok(r) => trials.push(Trial {
                    seed,
                    metrics: Some(r.metrics),
                    error: None,
                }),
                Err(PlanError::Stopped(s)) => return Err(PlanError::Stopped(s)),
                Err(e) => trials.push(Trial {
                    seed,
                    metrics: None,
                    error: Some(e.to_string()),
                }),
            }
            done += 1.0;
        }
        let ok: Vec<&Metrics> = trials.iter().filter_map(|t| t.metrics.as_ref()).collect();
        methods.push(MethodComparison {
            method: base.method,
            average: summarize(&ok, f64::max, true),
            maximum: summarize(&ok, f64::max, false),
            trials,
        });
    }
    progress(Stage::Done, 1.0);
    Ok(ComparisonResult {
        trials: c.trials,
        seed: c.seed,
        params: c.params.clone(),
        methods,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tube_reach_is_the_cross_section_of_the_cube() {
        let r2 = std::f64::consts::SQRT_2;
        assert!((perp_box_reach(&Vec3::x()) - r2).abs() < 1e-12);
        let face = Vec3::new(1.0, 1.0, 0.0).normalize();
        assert!((perp_box_reach(&face) - 3f64.sqrt()).abs() < 1e-12);
        let body = Vec3::new(1.0, 1.0, 1.0).normalize();
        assert!((perp_box_reach(&body) - r2).abs() < 1e-12);
        // Any direction: the largest of 20,000 perpendicular directions scaled to the cube's
        // surface, from below (the corners are between the samples).
        let mut rng = crate::rng::SplitMix64::new(5);
        for _ in 0..50 {
            let t = Vec3::new(
                rng.next_f64() - 0.5,
                rng.next_f64() - 0.5,
                rng.next_f64() - 0.5,
            )
            .normalize();
            let u = t.cross(&Vec3::new(0.3, -0.7, 0.2)).normalize();
            let w = t.cross(&u);
            let scan = (0..20_000)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 20_000.0;
                    let d = u * a.cos() + w * a.sin();
                    1.0 / d.amax()
                })
                .fold(0.0, f64::max);
            let exact = perp_box_reach(&t);
            assert!(
                scan <= exact + 1e-9 && scan >= exact - 1e-3,
                "{t:?}: {scan} {exact}"
            );
        }
    }

    #[test]
    fn long_legs_split_into_equal_pieces_on_the_leg() {
        let pts = vec![
            Vec3::new(0.0, 0.0, 5.0),
            Vec3::new(30.0, 0.0, 5.0),
            Vec3::new(30.0, 4.0, 5.0),
        ];
        let labels = vec![Some("A".into()), Some("B".into()), None];
        let (out, l) = split_long_legs(&pts, &labels, 12.0);
        // 30 m becomes three 10 m pieces; the 4 m leg stays whole.
        assert_eq!(out.len(), 5);
        assert_eq!(
            l,
            vec![Some("A".into()), None, None, Some("B".into()), None]
        );
        for (k, p) in out[..4].iter().enumerate() {
            assert!((p - Vec3::new(10.0 * k as f64, 0.0, 5.0)).norm() < 1e-12);
        }
        assert_eq!(out[4], pts[2]);
        // No split when nothing is longer than the piece length, or when it is infinite.
        assert_eq!(split_long_legs(&pts, &labels, 30.0).0, pts);
        assert_eq!(split_long_legs(&pts, &labels, f64::INFINITY).0, pts);
    }

    #[test]
    fn the_split_length_follows_the_limits_and_keeps_to_its_budget() {
        let pts = vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(100.0, 0.0, 0.0)];
        // 1.25 vmax^2/amax: 15 m at 6 m/s and 3 m/s^2.
        assert_eq!(split_length_m(&pts, 6.0, 3.0), 15.0);
        // ... unless that adds more pieces than the budget: 1 km at 15 m is 67 pieces, 66 more
        // than the one leg, over the 64 a route may always add; 30 m makes 34.
        let km = vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(1000.0, 0.0, 0.0)];
        assert_eq!(split_length_m(&km, 6.0, 3.0), 30.0);
        // A huge route or tiny limits: lengthened until the pieces fit the budget.
        let huge: Vec<Vec3> = (0..2000)
            .map(|k| Vec3::new(1e6 * (k % 2) as f64, k as f64, 0.0))
            .collect();
        let m = split_length_m(&huge, 0.1, 100.0);
        let (out, _) = split_long_legs(&huge, &vec![None; huge.len()], m);
        assert!(out.len() <= huge.len() + SPLIT_MAX_ADDED, "{}", out.len());
        assert!(m.is_finite());
        // A slow, agile vehicle (1.25 x 0.01 / 100 = 0.125 mm): no piece under 1 m, so a route of
        // 2 mm legs stays as it is rather than being cut below the engine's 1 mm minimum leg.
        let tiny: Vec<Vec3> = (0..100)
            .map(|k| Vec3::new(0.002 * k as f64, 0.0, 0.0))
            .collect();
        let m = split_length_m(&tiny, 0.1, 100.0);
        assert_eq!(m, SPLIT_MIN_PIECE_M);
        assert_eq!(split_long_legs(&tiny, &vec![None; tiny.len()], m).0, tiny);
        let (out, _) = split_long_legs(&pts, &[None, None], split_length_m(&pts, 0.1, 100.0));
        // 100 m in 1 m pieces would be 100, over the 65 the budget allows: 2 m pieces, 50 of them.
        assert_eq!(out.len(), 51);
    }
}
