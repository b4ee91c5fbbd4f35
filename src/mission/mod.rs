// STAND-IN (H1b): replaced by H1a's implementation at merge
//! Fleet missions (issue 14): battery-limited sorties over several drones, without conflicts.
//!
//! This file is a simple but real stand-in that lets the service, the CLI and their tests be
//! built against the contract: it keeps the given order (also for `optimized`), cuts it greedily
//! into sorties that each plan within the usable endurance (every sortie is planned by the real
//! pipeline and measured on its trajectory, dwell included), gives the sorties to the drones in
//! turn and flies them one after another, so no two drones are ever airborne together.

pub mod types;

pub use types::*;

use crate::cancel::Cancel;
use crate::math::{Vec3, v3};
use crate::pipeline::{self, PlanError, Stage};
use crate::request::{FieldIssue, PlanRequest, SceneInput, WaypointInput};
use crate::scene::Scene;
use std::collections::BTreeMap;

/// One drone, checked, defaults filled in.
struct Drone {
    id: String,
    base: [f64; 3],
    usable_s: f64,
    swap_s: f64,
    vmax_mps: Option<f64>,
    amax_mps2: Option<f64>,
}

/// A mission checked and ready to run.
pub struct PreparedMission {
    scene: Scene,
    scene_input: Option<SceneInput>,
    params: Option<crate::request::ParamsInput>,
    order: MissionOrder,
    /// (id, inspection position) in the order they are flown.
    points: Vec<(String, Vec3)>,
    drones: Vec<Drone>,
    dwell_s: f64,
}

impl PreparedMission {
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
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
        Some(v) if v.is_finite() && (lo..=hi).contains(&v) => v,
        Some(v) => {
            issues.push(FieldIssue::new(
                ptr,
                format!("must be a finite number in [{lo}, {hi}], got {v}"),
            ));
            default
        }
    }
}

/// Checks a mission request. Cheap: no planning.
pub fn prepare(req: &MissionRequest) -> Result<PreparedMission, PlanError> {
    // The scene and the parameters are checked as a plan of the scene's own mission checks them.
    let plan = pipeline::prepare(&PlanRequest {
        scene: req.scene.clone(),
        params: req.params.clone(),
        ..Default::default()
    })?;
    let scene = plan.scene;
    let margin = plan.params.safety_margin_m;
    let mut issues = Vec::new();
    if req.fleet.is_empty() || req.fleet.len() > 16 {
        issues.push(FieldIssue::new(
            "/fleet",
            format!("give 1 to 16 drones, got {}", req.fleet.len()),
        ));
    }
    let mut drones = Vec::new();
    for (k, d) in req.fleet.iter().enumerate() {
        let ptr = |f: &str| format!("/fleet/{k}/{f}");
        if d.id.is_empty() || d.id.len() > 64 || !d.id.bytes().all(|b| b.is_ascii_graphic()) {
            issues.push(FieldIssue::new(
                ptr("id"),
                "must be 1 to 64 visible ASCII characters",
            ));
        } else if req.fleet[..k].iter().any(|o| o.id == d.id) {
            issues.push(FieldIssue::new(
                ptr("id"),
                format!("drone id {:?} is given twice", d.id),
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
        let vmax = range(&mut issues, ptr("vmax_mps"), d.vmax_mps, 0.1, 100.0, 0.0);
        let amax = range(&mut issues, ptr("amax_mps2"), d.amax_mps2, 0.1, 100.0, 0.0);
        let base = match &d.base {
            BaseInput::Named(n) if n == "start" => Some(scene.start),
            BaseInput::Named(n) if n == "end" => Some(scene.end),
            BaseInput::Named(n) => {
                issues.push(FieldIssue::new(
                    ptr("base"),
                    format!("unknown base {n:?}: \"start\", \"end\" or [x, y, z]"),
                ));
                None
            }
            BaseInput::Point(p) => {
                let v = v3(*p);
                if !p.iter().all(|c| c.is_finite()) || !scene.volume.contains(&v, 1e-9) {
                    issues.push(FieldIssue::new(
                        ptr("base"),
                        format!(
                            "base {p:?} lies outside the flight volume {:?} .. {:?}",
                            scene.volume.min, scene.volume.max
                        ),
                    ));
                    None
                } else if plan.world.clearance(&v) < margin {
                    issues.push(FieldIssue::new(
                        ptr("base"),
                        format!(
                            "base {p:?} is inside an obstacle or its safety margin of {margin} m"
                        ),
                    ));
                    None
                } else {
                    Some(*p)
                }
            }
        };
        if let Some(base) = base {
            drones.push(Drone {
                id: d.id.clone(),
                base,
                usable_s: endurance * (1.0 - reserve),
                swap_s,
                vmax_mps: d.vmax_mps.map(|_| vmax),
                amax_mps2: d.amax_mps2.map(|_| amax),
            });
        }
    }
    range(
        &mut issues,
        "/separation_m".into(),
        req.separation_m,
        0.0,
        100.0,
        5.0,
    );
    let dwell_s = range(&mut issues, "/dwell_s".into(), req.dwell_s, 0.0, 600.0, 2.0);
    let points = match &req.points {
        None => Vec::new(),
        Some(list) => {
            if list.is_empty() || list.len() > 2000 {
                issues.push(FieldIssue::new(
                    "/points",
                    format!("give 1 to 2000 points, got {}", list.len()),
                ));
            }
            let mut out: Vec<(String, Vec3)> = Vec::new();
            for (k, w) in list.iter().enumerate() {
                let ptr = format!("/points/{k}");
                match w {
                    WaypointInput::Id(id) => {
                        match scene.vulnerable_points.iter().find(|v| &v.id == id) {
                            Some(_) if out.iter().any(|(o, _)| o == id) => issues.push(
                                FieldIssue::new(ptr, format!("point {id:?} is listed twice")),
                            ),
                            Some(v) => out.push((id.clone(), v.inspection_point())),
                            None => issues.push(FieldIssue::new(
                                ptr,
                                format!("no vulnerable point has id {id:?}"),
                            )),
                        }
                    }
                    _ => issues.push(FieldIssue::new(
                        ptr,
                        "this stand-in takes vulnerable-point ids only",
                    )),
                }
            }
            out
        }
    };
    if !issues.is_empty() {
        return Err(PlanError::Invalid(issues));
    }
    // The default: the expert order (scene.mission() without start and end).
    let points = if req.points.is_none() {
        scene
            .mission()
            .map_err(|id| {
                PlanError::Invalid(vec![FieldIssue::new(
                    "/scene/expert_order",
                    format!("names unknown vulnerable point {id:?}"),
                )])
            })?
            .into_iter()
            .filter(|(id, _)| scene.vulnerable_points.iter().any(|v| &v.id == id))
            .collect()
    } else {
        points
    };
    if points.is_empty() {
        return Err(PlanError::Invalid(vec![FieldIssue::new(
            "/points",
            "the scene has no vulnerable point to inspect",
        )]));
    }
    Ok(PreparedMission {
        scene,
        scene_input: req.scene.clone(),
        params: req.params.clone(),
        order: req.order.unwrap_or_default(),
        points,
        drones,
        dwell_s,
    })
}

/// Plans one sortie of `drone` through `points[range]`: (duration with dwell, plan).
fn plan_sortie(
    p: &PreparedMission,
    drone: &Drone,
    ids: &[(String, Vec3)],
    cancel: &Cancel,
) -> Result<(f64, pipeline::PlanResult), PlanError> {
    let mut waypoints = vec![WaypointInput::Point(drone.base)];
    waypoints.extend(ids.iter().map(|(id, _)| WaypointInput::Id(id.clone())));
    waypoints.push(WaypointInput::Point(drone.base));
    let mut params = p.params.clone().unwrap_or_default();
    params.vmax_mps = drone.vmax_mps.or(params.vmax_mps);
    params.amax_mps2 = drone.amax_mps2.or(params.amax_mps2);
    params.dwell = None;
    let req = PlanRequest {
        scene: p.scene_input.clone(),
        waypoints: Some(waypoints),
        params: Some(params),
        ..Default::default()
    };
    let prepared = pipeline::prepare(&req)?;
    let r = pipeline::run(&prepared, &|_, _| {}, cancel)?;
    let duration = r.trajectory.duration_s() + p.dwell_s * ids.len() as f64;
    Ok((duration, r))
}

/// Runs the mission: greedy sorties in the given order, drones in turn, one airborne at a time.
pub fn run(
    p: &PreparedMission,
    progress: &dyn Fn(Stage, f64),
    cancel: &Cancel,
) -> Result<MissionResult, PlanError> {
    let started = std::time::Instant::now();
    let n = p.points.len();
    let mut sorties: Vec<Sortie> = Vec::new();
    let mut next = 0usize;
    let mut clock = 0.0f64;
    let mut last_land: Vec<Option<f64>> = vec![None; p.drones.len()];
    let mut count: Vec<usize> = vec![0; p.drones.len()];
    while next < n {
        cancel.check()?;
        progress(Stage::Optimize, next as f64 / n as f64);
        let d = sorties.len() % p.drones.len();
        let drone = &p.drones[d];
        // Estimate how far this sortie may go (straight legs at vmax, plus dwell), then plan and
        // shorten until the planned sortie fits.
        let vmax = drone.vmax_mps.unwrap_or(6.0);
        let base = v3(drone.base);
        let mut end = next;
        let mut est = 0.0;
        let mut at = base;
        while end < n {
            let q = p.points[end].1;
            let e = est + (q - at).norm() / vmax + p.dwell_s;
            if e + (q - base).norm() / vmax > 0.8 * drone.usable_s && end > next {
                break;
            }
            est = e;
            at = q;
            end += 1;
        }
        let (duration, plan) = loop {
            let (duration, plan) = plan_sortie(p, drone, &p.points[next..end], cancel)?;
            if duration <= drone.usable_s {
                break (duration, plan);
            }
            if end - next == 1 {
                return Err(PlanError::Infeasible {
                    pointer: Some(format!("/points/{next}")),
                    message: format!(
                        "point {} takes {duration:.1} s from drone {}'s base, more than its usable \
                         endurance of {:.1} s",
                        p.points[next].0, drone.id, drone.usable_s
                    ),
                });
            }
            end = next + ((end - next) * 9 / 10).max(1).min(end - next - 1);
        };
        let depart = match last_land[d] {
            Some(l) => clock.max(l + drone.swap_s),
            None => clock,
        };
        let land = depart + duration;
        sorties.push(Sortie {
            drone: drone.id.clone(),
            index: count[d],
            depart_s: depart,
            land_s: land,
            duration_s: duration,
            base: drone.base,
            points: p.points[next..end]
                .iter()
                .map(|(id, _)| id.clone())
                .collect(),
            plan,
        });
        count[d] += 1;
        last_land[d] = Some(land);
        clock = land;
        next = end;
    }
    progress(Stage::Done, 1.0);
    let total_flight_s: f64 = sorties.iter().map(|s| s.duration_s).sum();
    let swaps: f64 = p
        .drones
        .iter()
        .enumerate()
        .map(|(k, d)| count[k].saturating_sub(1) as f64 * d.swap_s)
        .sum();
    let first = sorties.first().map_or(0.0, |s| s.depart_s);
    let last = sorties.iter().map(|s| s.land_s).fold(0.0, f64::max);
    let inspected: std::collections::BTreeSet<&str> = sorties
        .iter()
        .flat_map(|s| &s.plan.inspections)
        .filter(|i| i.inspected)
        .map(|i| i.id.as_str())
        .collect();
    let points_inspected = p
        .points
        .iter()
        .filter(|(id, _)| inspected.contains(id.as_str()))
        .count();
    let mut timing_ms = BTreeMap::new();
    timing_ms.insert("total".into(), started.elapsed().as_secs_f64() * 1e3);
    Ok(MissionResult {
        order: p.order,
        metrics: MissionMetrics {
            makespan_s: last - first,
            total_flight_s,
            sorties: sorties.len(),
            max_sortie_s: sorties.iter().map(|s| s.duration_s).fold(0.0, f64::max),
            usable_endurance_s: p.drones.iter().map(|d| d.usable_s).fold(f64::MAX, f64::min),
            balanced_bound_s: (total_flight_s + swaps) / p.drones.len() as f64,
            min_separation_m: None,
            points_total: n,
            points_inspected,
            points_missed: n - points_inspected,
        },
        sorties,
        timing_ms,
    })
}
