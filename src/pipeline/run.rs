//! The stage runner: route, preprocess, optimize with the collision loop, evaluate, simulate,
//! each a named step, timed and reported as progress.

use super::captures::{capture_instants, refuse_failed_captures, speed_caps, waypoint_targets};
use super::clock::StageClock;
use super::error::PlanError;
use super::flight::FlightProblem;
use super::optimize::{ClearPlan, optimize_until_clear};
use super::prepare::Prepared;
use super::preprocess::preprocess;
use super::resolve::{grid_too_large, mission_pointer};
use super::types::{PlanResult, RouteOut, Stage};
use crate::cancel::Cancel;
use crate::eval::{
    Capture, CaptureView, EvalInput, Inspection, Metrics, capture_figures, capture_metrics,
    evaluate_with, inspections,
};
use crate::math::{Vec3, arr};
use crate::params::Method;
use crate::route::{self, RouteOptions};
use crate::sim::Tracking;
use crate::traj::Trajectory;

/// The route the trajectory follows: the A* route through the points, duplicates merged.
struct MergedRoute {
    points: Vec<Vec3>,
    labels: Vec<Option<String>>,
}

/// Runs a prepared plan: route, preprocess, optimize, collision loop, evaluate, simulate.
pub fn run(
    p: &Prepared,
    progress: &dyn Fn(Stage, f64),
    cancel: &Cancel,
) -> Result<PlanResult, PlanError> {
    run_flight(&FlightProblem::from(p), progress, cancel)
}

/// Plans one flight (labelled points in flight order) with the given method and parameters: the
/// same stages, metrics and checks as `POST /v1/plans`. Missions plan every sortie through this,
/// with points already checked (in the volume, clear of the margin).
pub fn run_flight(
    p: &FlightProblem<'_>,
    progress: &dyn Fn(Stage, f64),
    cancel: &Cancel,
) -> Result<PlanResult, PlanError> {
    let mut clock = StageClock::start();

    progress(Stage::Route, 0.05);
    cancel.check()?;
    let route = merged_route(p, cancel)?;
    clock.lap("route");

    progress(Stage::Preprocess, 0.15);
    cancel.check()?;
    let waypoints = preprocess(p, &route.points, &route.labels);
    clock.lap("preprocess");

    let clear = optimize_until_clear(p, waypoints, progress, &mut clock, cancel)?;

    progress(Stage::Evaluate, 0.8);
    cancel.check()?;
    let (mut metrics, inspections) = evaluate(p, &route, &clear);
    let captures = captures(p, &clear, &inspections);
    capture_metrics(&captures, &mut metrics);
    refuse_failed_captures(p.scene, p.params, p.points, p.waypoints_given, &captures)?;
    clock.lap("evaluate");

    let tracking = if p.simulate {
        progress(Stage::Simulate, 0.9);
        let t = simulate(p, &clear.plan.trajectory, cancel)?;
        clock.lap("simulate");
        Some(t)
    } else {
        None
    };
    progress(Stage::Done, 1.0);
    let timing_ms = clock.finish();
    Ok(PlanResult {
        method: p.method,
        params: p.params.clone(),
        route: RouteOut {
            waypoints: route.points.iter().map(arr).collect(),
            labels: route.labels,
        },
        trajectory: clear.plan.trajectory,
        metrics,
        inspections,
        captures,
        solver: clear.plan.report,
        timing_ms,
        tracking,
    })
}

/// The route stage: A* between consecutive points where the straight leg is blocked, then
/// points within 1 mm merged.
fn merged_route(p: &FlightProblem<'_>, cancel: &Cancel) -> Result<MergedRoute, PlanError> {
    let opts = RouteOptions {
        resolution_m: p.params.grid_resolution_m,
        margin_m: p.params.safety_margin_m,
        ..RouteOptions::default()
    };
    let route = route::plan_route(p.world, &p.scene.volume, p.points, &opts, cancel)
        .map_err(|e| route_error(e, p))?;
    let (points, labels) =
        route::preprocess::merge_duplicates(&route.waypoints, &route.labels, 1e-3);
    Ok(MergedRoute { points, labels })
}

/// The evaluate stage: the paper's metrics against the route, the volume clearance, the
/// inspections and the time of the point-mass reference.
fn evaluate(
    p: &FlightProblem<'_>,
    route: &MergedRoute,
    clear: &ClearPlan,
) -> (Metrics, Vec<Inspection>) {
    let (route_pts, route_labels) = (&route.points, &route.labels);
    let (plan, dense, vol) = (&clear.plan, &clear.dense, &clear.volume);
    let mut metrics = evaluate_with(&EvalInput {
        traj: &plan.trajectory,
        dense,
        route: route_pts,
        world: p.world,
        margin_m: p.params.safety_margin_m,
        sample_dt_s: p.params.sample_dt_s,
        histogram_edges_m: &p.params.histogram_edges_m,
        collisions_detected: clear.collisions,
    });
    metrics.volume_exits = clear.volume_exits;
    metrics.min_volume_clearance_m = if vol.min_clearance_m.is_finite() {
        vol.min_clearance_m
    } else {
        0.0
    };
    let is_point = |id: &str| p.scene.vulnerable_points.iter().any(|v| v.id == id);
    let (inspections, inspected, missed) = inspections(
        &plan.trajectory,
        dense,
        route_pts,
        route_labels,
        &is_point,
        p.params.inspection_tolerance_m,
    );
    metrics.points_inspected = inspected;
    metrics.points_missed = missed;
    metrics.reference_duration_s = crate::traj::reference::reference_capped(
        route_pts,
        p.params.corridor_width_m,
        p.params.vmax_mps,
        p.params.amax_mps2,
        &reference_caps(p, route),
    )
    .duration_s;
    let energy = crate::energy::flight::plan_energy(&plan.trajectory, p.params);
    metrics.energy_wh = energy.energy_wh;
    metrics.mean_power_w = energy.mean_power_w;
    metrics.peak_power_w = energy.peak_power_w;
    (metrics, inspections)
}

/// The speed caps the point-mass reference holds at the route's vertices: the plan's own capture
/// caps (zero where the capture hovers) for `quayplan`, none for the paper's methods, so that
/// `reference_duration_s` is the time-optimal flight under the same photo constraints.
fn reference_caps(p: &FlightProblem<'_>, route: &MergedRoute) -> Vec<f64> {
    if p.method != Method::Quayplan {
        return Vec::new();
    }
    let targets = waypoint_targets(p.scene, &route.labels);
    let caps = speed_caps(p.params, &route.points, &targets);
    caps.cap_mps
        .iter()
        .zip(&caps.hover)
        .map(|(&c, &h)| if h { 0.0 } else { c })
        .collect()
}

/// The photo of every vulnerable point on the route, at its capture instant, in flight order.
fn captures(p: &FlightProblem<'_>, clear: &ClearPlan, inspections: &[Inspection]) -> Vec<Capture> {
    let traj = &clear.plan.trajectory;
    let instants = capture_instants(traj, &clear.labels, inspections);
    let view = CaptureView {
        scene: p.scene,
        world: p.world,
        camera: &p.params.camera,
        requirements: &p.params.capture,
    };
    capture_figures(traj, &view, &instants)
}

/// The simulate stage: the trajectory flown by the quadrotor model of the plan's drone, with the
/// request's disturbances and wind, seeded by `params.seed`.
fn simulate(
    p: &FlightProblem<'_>,
    trajectory: &Trajectory,
    cancel: &Cancel,
) -> Result<Tracking, PlanError> {
    let opts = crate::energy::flight::sim_options(p.params);
    crate::sim::simulate(trajectory, &opts, cancel).map_err(|e| match e {
        crate::sim::SimError::Stopped(s) => PlanError::Stopped(s),
        other => PlanError::Infeasible {
            pointer: Some("/simulate".into()),
            message: other.to_string(),
        },
    })
}

/// A routing failure as a plan error, naming the request field of the point or the grid.
fn route_error(e: route::RouteError, p: &FlightProblem<'_>) -> PlanError {
    use route::RouteError as R;
    match e {
        R::Stopped(s) => PlanError::Stopped(s),
        R::PointInObstacle { id, clearance_m } => PlanError::Infeasible {
            pointer: mission_pointer(p.waypoints_given, p.scene, p.points, &id),
            message: format!("point {id} is inside an obstacle (clearance {clearance_m:.2} m)"),
        },
        R::OutOfVolume { id } => PlanError::Infeasible {
            pointer: mission_pointer(p.waypoints_given, p.scene, p.points, &id),
            message: format!("point {id} is outside the flight volume"),
        },
        R::Unreachable { from, to } => PlanError::Infeasible {
            pointer: mission_pointer(p.waypoints_given, p.scene, p.points, &to),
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
        e @ R::SearchTooLarge { .. } => PlanError::Infeasible {
            pointer: Some("/params/grid_resolution_m".into()),
            message: format!(
                "{e}: the points may be walled in, or the grid too fine for the detour; \
                 check the obstacles around them or use a coarser grid_resolution_m"
            ),
        },
    }
}
