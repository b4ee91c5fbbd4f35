//! The parts of a request turned into what the planner works on: the scene, and the points to
//! visit as labelled positions; and the request fields that name a point or a grid in errors.
//! Shared by plans, comparisons and missions.

use super::error::{PlanError, invalid};
use crate::math::{Vec3, v3};
use crate::params::FieldIssue;
use crate::request::{SceneInput, WaypointInput};
use crate::scene::Scene;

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

/// The points of a plan: the listed waypoints, or the scene's own mission (start, the vulnerable
/// points in expert order, end).
pub(super) fn resolve_mission(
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
pub(super) fn mission_pointer(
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
