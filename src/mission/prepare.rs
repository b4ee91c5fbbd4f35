//! A mission request checked before it is queued: the fleet, the points and their clearances,
//! every field named by its pointer. No routing or planning.

use super::energy::{Battery, planning_power_w, usable_seconds};
use super::estimate;
use super::pads::{Pad, pad_issues};
use super::types::{BaseInput, DroneInput, MissionObjective, MissionOrder, MissionRequest};
use crate::energy::wind::{Wind, plan_wind};
use crate::math::{Vec3, v3};
use crate::params::{FieldIssue, Method, PlanParams};
use crate::pipeline::{PlanError, grid_too_large, invalid, resolve_points, resolve_scene};
use crate::request::{WaypointInput, resolve_params};
use crate::scene::Scene;
use crate::scene::collision::CollisionWorld;

/// Fleet size limit.
pub const MAX_DRONES: usize = 16;

/// One drone, resolved.
#[derive(Clone, Debug)]
pub(super) struct Drone {
    pub(super) id: String,
    pub(super) base: Vec3,
    /// Node index of its base in the estimator.
    pub(super) base_node: usize,
    pub(super) usable_s: f64,
    /// The battery in Wh, when the drone was given by `battery_wh`.
    pub(super) battery: Option<Battery>,
    pub(super) swap_s: f64,
    /// The mission's parameters with this drone's limits.
    pub(super) params: PlanParams,
}

/// A mission checked and ready to run.
pub struct PreparedMission {
    pub(super) scene: Scene,
    pub(super) world: CollisionWorld,
    /// The points to inspect, labelled, in the given (expert) order.
    pub(super) points: Vec<(String, Vec3)>,
    /// Per point: the request field naming it.
    pub(super) pointers: Vec<String>,
    pub(super) order: MissionOrder,
    pub(super) objective: MissionObjective,
    pub(super) drones: Vec<Drone>,
    /// Distinct base positions (estimator nodes n.. n + bases).
    pub(super) bases: Vec<Vec3>,
    pub(super) separation_m: f64,
    pub(super) dwell_s: f64,
    pub(super) params: PlanParams,
    /// The wind every sortie's energy is counted in.
    pub(super) wind: Wind,
    /// The request's `start_time` in UTC, RFC 3339 with `Z`.
    pub(super) start_time: Option<String>,
    pub(super) intent_buffer_m: f64,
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
    let scene = resolve_scene(req.scene.as_ref())?;
    let params = resolve_params(req.params.as_ref(), Method::Quayplan, &scene, "/params")
        .map_err(PlanError::Invalid)?;
    let max_cells = crate::route::RouteOptions::default().max_cells;
    if let Err(e) =
        crate::route::grid::Grid::new(&scene.volume, params.grid_resolution_m, max_cells)
    {
        return Err(invalid(
            "/params/grid_resolution_m",
            grid_too_large(e.cells, max_cells, &scene),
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
    let intent_buffer_m = range(
        &mut issues,
        "/intent_buffer_m".into(),
        req.intent_buffer_m,
        0.0,
        100.0,
        super::types::DEFAULT_INTENT_BUFFER_M,
    );
    let start_time = match req.start_time.as_deref().map(super::start_time::parse) {
        None => None,
        Some(Ok(t)) => Some(t),
        Some(Err(why)) => {
            issues.push(FieldIssue::new("/start_time", why));
            None
        }
    };
    let mut drones = resolve_fleet(&req.fleet, &scene, &params, &mut issues);
    let PointsToInspect { points, pointers } =
        points_to_inspect(req.points.as_deref(), &scene, &mut issues)?;
    if !issues.is_empty() {
        return Err(PlanError::Invalid(issues));
    }
    let world = CollisionWorld::new(&scene)
        .map_err(|e| invalid(format!("/scene/obstacles/{}", e.index), e.message))?;
    // Every point photographed from a viewpoint that sees it, as a plan's.
    let points = crate::pipeline::repair_viewpoints(&scene, &world, &params, &points);
    let mut issues = clearance_issues(
        &scene,
        &world,
        &points,
        &pointers,
        &drones,
        params.safety_margin_m,
    );
    let pads: Vec<Pad<'_>> = drones
        .iter()
        .map(|d| Pad {
            id: &d.id,
            base: d.base,
        })
        .collect();
    issues.extend(pad_issues(
        &points,
        &pointers,
        &pads,
        separation_m,
        params.safety_margin_m,
    ));
    if !issues.is_empty() {
        return Err(PlanError::Invalid(issues));
    }
    let wind = plan_wind(params.wind.as_ref(), None);
    let top_z = points.iter().map(|(_, q)| q.z).fold(0.0, f64::max);
    for d in drones.iter_mut() {
        if let Some(b) = &d.battery {
            let w = planning_power_w(&d.params.drone, &wind, d.params.vmax_mps, top_z);
            d.usable_s = usable_seconds(b, w);
        }
    }
    check_reachable(&points, &pointers, &drones, dwell_s)?;
    let bases = number_bases(&mut drones, points.len());
    Ok(PreparedMission {
        scene,
        world,
        points,
        pointers,
        order: req.order.unwrap_or_default(),
        objective: req.objective.unwrap_or_default(),
        drones,
        bases,
        separation_m,
        dwell_s,
        params,
        wind,
        start_time,
        intent_buffer_m,
    })
}

/// The drones of the fleet, each with its usable endurance and limits; an issue per bad field.
fn resolve_fleet(
    fleet: &[DroneInput],
    scene: &Scene,
    params: &PlanParams,
    issues: &mut Vec<FieldIssue>,
) -> Vec<Drone> {
    if fleet.is_empty() {
        issues.push(FieldIssue::new(
            "/fleet",
            "no base given: the fleet needs at least one drone (with its base)",
        ));
    } else if fleet.len() > MAX_DRONES {
        issues.push(FieldIssue::new(
            "/fleet",
            format!("at most {MAX_DRONES} drones, got {}", fleet.len()),
        ));
    }
    let mut drones = Vec::new();
    for (k, d) in fleet.iter().enumerate().take(MAX_DRONES) {
        let ptr = |f: &str| format!("/fleet/{k}/{f}");
        if d.id.is_empty() || d.id.len() > 64 || !d.id.bytes().all(|b| b.is_ascii_graphic()) {
            issues.push(FieldIssue::new(
                ptr("id"),
                "must be 1 to 64 visible ASCII characters",
            ));
        } else if let Some(j) = fleet[..k].iter().position(|o| o.id == d.id) {
            issues.push(FieldIssue::new(
                ptr("id"),
                format!("duplicate drone id {:?} (also /fleet/{j}/id)", d.id),
            ));
        }
        let endurance = match (d.endurance_s, d.battery_wh) {
            (Some(_), Some(_)) => {
                issues.push(FieldIssue::new(
                    ptr("battery_wh"),
                    "give the battery as endurance_s or as battery_wh, not both",
                ));
                10.0
            }
            (None, None) => {
                issues.push(FieldIssue::new(
                    ptr("endurance_s"),
                    "give the battery as endurance_s (seconds) or battery_wh (Wh)",
                ));
                10.0
            }
            (e, _) => range(issues, ptr("endurance_s"), e, 10.0, 36000.0, 10.0),
        };
        let battery_wh = d
            .battery_wh
            .map(|_| range(issues, ptr("battery_wh"), d.battery_wh, 1.0, 1e5, 1.0));
        let reserve = range(
            issues,
            ptr("reserve_fraction"),
            d.reserve_fraction,
            0.0,
            0.9,
            0.2,
        );
        let swap_s = range(issues, ptr("swap_s"), d.swap_s, 0.0, 36000.0, 180.0);
        let mut p = params.clone();
        if let Some(m) = &d.model {
            match crate::energy::drone_input::resolve_drone(Some(m), &ptr("model")) {
                Ok(m) => p.drone = m,
                Err(e) => issues.extend(e),
            }
        }
        p.vmax_mps = range(
            issues,
            ptr("vmax_mps"),
            d.vmax_mps,
            0.1,
            100.0,
            params.vmax_mps,
        );
        p.amax_mps2 = range(
            issues,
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
            battery: battery_wh.map(|b| Battery {
                battery_wh: b,
                usable_wh: b * (1.0 - reserve),
            }),
            swap_s,
            params: p,
        });
    }
    drones
}

/// The points a mission inspects, in the given order.
struct PointsToInspect {
    /// Labelled positions.
    points: Vec<(String, Vec3)>,
    /// Per point: the request field that names it.
    pointers: Vec<String>,
}

/// The points to inspect: the listed `points`, or every vulnerable point in expert order. An
/// issue per bad entry (and no points).
fn points_to_inspect(
    listed: Option<&[WaypointInput]>,
    scene: &Scene,
    issues: &mut Vec<FieldIssue>,
) -> Result<PointsToInspect, PlanError> {
    let (points, pointers) = match listed {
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
                match resolve_points(scene, list, "/points") {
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
    Ok(PointsToInspect { points, pointers })
}

/// Every point outside the volume or inside the safety margin, and every base inside it.
fn clearance_issues(
    scene: &Scene,
    world: &CollisionWorld,
    points: &[(String, Vec3)],
    pointers: &[String],
    drones: &[Drone],
    margin: f64,
) -> Vec<FieldIssue> {
    let mut issues = Vec::new();
    for ((id, p), ptr) in points.iter().zip(pointers) {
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
    issues
}

/// A point that even a straight flight there and back, at rest at both ends, cannot reach
/// within any drone's usable endurance is infeasible whatever the routes turn out to be.
fn check_reachable(
    points: &[(String, Vec3)],
    pointers: &[String],
    drones: &[Drone],
    dwell_s: f64,
) -> Result<(), PlanError> {
    for ((id, p), ptr) in points.iter().zip(pointers) {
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
    Ok(())
}

/// The distinct bases, in fleet order; each drone learns the estimator node of its base (after
/// the `n` points).
fn number_bases(drones: &mut [Drone], n: usize) -> Vec<Vec3> {
    let mut bases: Vec<Vec3> = Vec::new();
    for d in drones.iter_mut() {
        let k = match bases.iter().position(|b| *b == d.base) {
            Some(k) => k,
            None => {
                bases.push(d.base);
                bases.len() - 1
            }
        };
        d.base_node = n + k;
    }
    bases
}
