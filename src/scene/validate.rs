//! Scene validation: every problem as an RFC 6901 JSON pointer (relative to the scene root) and a
//! message, so the API can answer with one problem+json listing them all.
//!
//! Order: counts against the limits first (a scene over a limit is not inspected further), then
//! each field in document order, then the checks that need geometry (mission points within the
//! safety margin of an obstacle), which only run when everything else is valid.

use super::collision::{CollisionWorld, QUATERNION_TOLERANCE};
use super::{Obstacle, Scene};
use crate::math::v3;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use utoipa::ToSchema;

/// One problem with one field.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
pub struct FieldError {
    /// RFC 6901 JSON pointer into the scene, such as "/obstacles/3/radius".
    pub pointer: String,
    pub message: String,
}

/// Resource limits on a scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Limits {
    pub max_obstacles: usize,
    pub max_vulnerable_points: usize,
    /// Over all meshes together.
    pub max_mesh_triangles: usize,
    /// Cells of the flight volume at `grid_resolution_m` (the A* grid).
    pub max_volume_cells: u64,
    pub grid_resolution_m: f64,
    /// Validation stops collecting after this many errors.
    pub max_errors: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_obstacles: 2000,
            max_vulnerable_points: 2000,
            max_mesh_triangles: 200_000,
            // The route grid's index bound (`route::grid::MAX_GRID_CELLS`; a test keeps them equal).
            max_volume_cells: 250_000_000,
            grid_resolution_m: 1.0,
            max_errors: 100,
        }
    }
}

struct Errors {
    list: Vec<FieldError>,
    max: usize,
}

impl Errors {
    fn push(&mut self, pointer: impl Into<String>, message: impl Into<String>) {
        if self.list.len() < self.max {
            self.list.push(FieldError {
                pointer: pointer.into(),
                message: message.into(),
            });
        }
    }
    fn full(&self) -> bool {
        self.list.len() >= self.max
    }
    fn finite3(&mut self, ptr: &str, a: &[f64; 3]) {
        for (k, v) in a.iter().enumerate() {
            if !v.is_finite() {
                self.push(format!("{ptr}/{k}"), "must be a finite number");
            }
        }
    }
    fn positive(&mut self, ptr: &str, v: f64) {
        if !v.is_finite() {
            self.push(ptr, "must be a finite number");
        } else if v <= 0.0 {
            self.push(ptr, "must be positive");
        }
    }
}

/// Every problem of `scene` under `limits`; empty when the scene is valid.
pub fn validate(scene: &Scene, limits: &Limits) -> Vec<FieldError> {
    let mut e = Errors {
        list: Vec::new(),
        max: limits.max_errors.max(1),
    };
    if scene.obstacles.len() > limits.max_obstacles {
        e.push(
            "/obstacles",
            format!(
                "{} obstacles, more than the limit of {}",
                scene.obstacles.len(),
                limits.max_obstacles
            ),
        );
    }
    if scene.vulnerable_points.len() > limits.max_vulnerable_points {
        e.push(
            "/vulnerable_points",
            format!(
                "{} vulnerable points, more than the limit of {}",
                scene.vulnerable_points.len(),
                limits.max_vulnerable_points
            ),
        );
    }
    let triangles: usize = scene
        .obstacles
        .iter()
        .map(|o| match o {
            Obstacle::Mesh { triangles, .. } => triangles.len(),
            _ => 0,
        })
        .sum();
    if triangles > limits.max_mesh_triangles {
        e.push(
            "/obstacles",
            format!(
                "{triangles} mesh triangles in all, more than the limit of {}",
                limits.max_mesh_triangles
            ),
        );
    }
    if !e.list.is_empty() {
        return e.list;
    }

    for (i, o) in scene.obstacles.iter().enumerate() {
        if e.full() {
            return e.list;
        }
        obstacle(&mut e, &format!("/obstacles/{i}"), o);
    }

    let mut seen: HashMap<&str, usize> = HashMap::new();
    for (j, p) in scene.vulnerable_points.iter().enumerate() {
        let ptr = format!("/vulnerable_points/{j}");
        if p.id.is_empty() {
            e.push(format!("{ptr}/id"), "must not be empty");
        } else if let Some(first) = seen.insert(p.id.as_str(), j) {
            seen.insert(p.id.as_str(), first);
            e.push(
                format!("{ptr}/id"),
                format!(
                    "duplicate id \"{}\" (also /vulnerable_points/{first})",
                    p.id
                ),
            );
        }
        e.finite3(&format!("{ptr}/position"), &p.position);
        if let Some(n) = &p.normal {
            e.finite3(&format!("{ptr}/normal"), n);
            if n.iter().all(|c| c.is_finite()) && v3(*n).norm() < 1e-9 {
                e.push(format!("{ptr}/normal"), "must not be the zero vector");
            }
        }
        if let Some(s) = p.standoff_m {
            if !s.is_finite() {
                e.push(format!("{ptr}/standoff_m"), "must be a finite number");
            } else if s < 0.0 {
                e.push(format!("{ptr}/standoff_m"), "must not be negative");
            }
        }
    }

    e.finite3("/start", &scene.start);
    e.finite3("/end", &scene.end);

    let mut order_ok = true;
    if let Some(order) = &scene.expert_order {
        for (k, id) in order.iter().enumerate() {
            if !seen.contains_key(id.as_str()) {
                order_ok = false;
                e.push(
                    format!("/expert_order/{k}"),
                    format!("unknown vulnerable point id \"{id}\""),
                );
            }
        }
    }

    let v = &scene.volume;
    e.finite3("/volume/min", &v.min);
    e.finite3("/volume/max", &v.max);
    let volume_ok = (0..3).all(|k| v.min[k].is_finite() && v.max[k].is_finite());
    let mut volume_ok = volume_ok;
    if volume_ok {
        for k in 0..3 {
            if v.min[k] >= v.max[k] {
                volume_ok = false;
                e.push(format!("/volume/max/{k}"), "must be greater than min");
            }
        }
    }
    if volume_ok && limits.grid_resolution_m > 0.0 {
        let cells: f64 = (0..3)
            .map(|k| {
                ((v.max[k] - v.min[k]) / limits.grid_resolution_m)
                    .floor()
                    .max(1.0)
            })
            .product();
        if cells > limits.max_volume_cells as f64 {
            e.push(
                "/volume",
                format!(
                    "{cells:.0} grid cells at {} m, more than the limit of {}",
                    limits.grid_resolution_m, limits.max_volume_cells
                ),
            );
        }
    }

    let margin = scene.safety_margin_m;
    if !margin.is_finite() {
        e.push("/safety_margin_m", "must be a finite number");
    } else if margin < 0.0 {
        e.push("/safety_margin_m", "must not be negative");
    }

    // Mission points: inside the volume, and (with valid geometry) outside every obstacle + margin.
    if !e.list.is_empty() || !order_ok {
        return e.list;
    }
    let mission = mission_pointers(scene);
    for (ptr, id, p) in &mission {
        if !v.contains(p, 1e-9) {
            e.push(ptr.clone(), format!("{id} lies outside the flight volume"));
        }
    }
    let world = match CollisionWorld::new(scene) {
        Ok(w) => w,
        Err(g) => {
            e.push(format!("/obstacles/{}", g.index), g.message);
            return e.list;
        }
    };
    for (ptr, id, p) in &mission {
        if let Some((d, i)) = world.nearest_obstacle(p)
            && d < margin
        {
            let name = scene.obstacles[i]
                .name()
                .map(|n| format!(" ({n})"))
                .unwrap_or_default();
            let what = if d == 0.0 {
                "inside".to_string()
            } else {
                format!("{d:.3} m from")
            };
            e.push(
                ptr.clone(),
                format!(
                    "{id} is {what} obstacle {i}{name}, within the safety margin of {margin} m"
                ),
            );
        }
    }
    e.list
}

/// The mission's points with the pointer that names each: "/start", "/end", or the vulnerable
/// point (a point listed twice in the order is reported once).
fn mission_pointers(scene: &Scene) -> Vec<(String, String, crate::math::Vec3)> {
    let mut out = vec![("/start".to_string(), "start".to_string(), v3(scene.start))];
    let index: HashMap<&str, usize> = scene
        .vulnerable_points
        .iter()
        .enumerate()
        .map(|(j, p)| (p.id.as_str(), j))
        .collect();
    let ids: Vec<usize> = match &scene.expert_order {
        Some(order) => {
            let mut v: Vec<usize> = order
                .iter()
                .filter_map(|id| index.get(id.as_str()).copied())
                .collect();
            v.sort_unstable();
            v.dedup();
            v
        }
        None => (0..scene.vulnerable_points.len()).collect(),
    };
    for j in ids {
        let p = &scene.vulnerable_points[j];
        out.push((
            format!("/vulnerable_points/{j}"),
            format!("inspection point of {}", p.id),
            p.inspection_point(),
        ));
    }
    out.push(("/end".to_string(), "end".to_string(), v3(scene.end)));
    out
}

fn obstacle(e: &mut Errors, ptr: &str, o: &Obstacle) {
    match o {
        Obstacle::Box {
            center,
            half_extents,
            yaw_deg,
            quaternion,
            ..
        } => {
            e.finite3(&format!("{ptr}/center"), center);
            for (k, h) in half_extents.iter().enumerate() {
                e.positive(&format!("{ptr}/half_extents/{k}"), *h);
            }
            if let Some(y) = yaw_deg
                && !y.is_finite()
            {
                e.push(format!("{ptr}/yaw_deg"), "must be a finite number");
            }
            if let Some(q) = quaternion {
                if yaw_deg.is_some() {
                    e.push(
                        format!("{ptr}/quaternion"),
                        "both yaw_deg and quaternion given; give one",
                    );
                }
                let mut finite = true;
                for (k, c) in q.iter().enumerate() {
                    if !c.is_finite() {
                        finite = false;
                        e.push(format!("{ptr}/quaternion/{k}"), "must be a finite number");
                    }
                }
                let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
                if finite && (n - 1.0).abs() > QUATERNION_TOLERANCE {
                    e.push(
                        format!("{ptr}/quaternion"),
                        format!(
                            "must be a unit quaternion [x, y, z, w] (norm {n:.6}, tolerance {QUATERNION_TOLERANCE})"
                        ),
                    );
                }
            }
        }
        Obstacle::Cylinder {
            base_center,
            axis,
            radius,
            height,
            ..
        } => {
            e.finite3(&format!("{ptr}/base_center"), base_center);
            e.finite3(&format!("{ptr}/axis"), axis);
            if axis.iter().all(|c| c.is_finite()) && v3(*axis).norm() < 1e-12 {
                e.push(format!("{ptr}/axis"), "must not be the zero vector");
            }
            e.positive(&format!("{ptr}/radius"), *radius);
            e.positive(&format!("{ptr}/height"), *height);
        }
        Obstacle::Capsule { a, b, radius, .. } => {
            e.finite3(&format!("{ptr}/a"), a);
            e.finite3(&format!("{ptr}/b"), b);
            e.positive(&format!("{ptr}/radius"), *radius);
        }
        Obstacle::Mesh {
            vertices,
            triangles,
            ..
        } => {
            if vertices.is_empty() {
                e.push(format!("{ptr}/vertices"), "a mesh needs vertices");
            }
            for (j, v) in vertices.iter().enumerate() {
                if e.full() {
                    return;
                }
                e.finite3(&format!("{ptr}/vertices/{j}"), v);
            }
            if triangles.is_empty() {
                e.push(
                    format!("{ptr}/triangles"),
                    "a mesh needs at least one triangle",
                );
            }
            for (t, tri) in triangles.iter().enumerate() {
                for (k, &idx) in tri.iter().enumerate() {
                    if idx as usize >= vertices.len() {
                        if e.full() {
                            return;
                        }
                        e.push(
                            format!("{ptr}/triangles/{t}/{k}"),
                            format!(
                                "vertex index {idx} out of range ({} vertices)",
                                vertices.len()
                            ),
                        );
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::quay_crane::{QuayCraneParams, default_scene, quay};

    fn pointers(s: &Scene) -> Vec<String> {
        validate(s, &Limits::default())
            .into_iter()
            .map(|e| e.pointer)
            .collect()
    }

    #[test]
    fn built_in_scenes_are_valid() {
        assert_eq!(validate(&default_scene(), &Limits::default()), vec![]);
        let q = quay(&QuayCraneParams::default().row(2, 40.0));
        assert_eq!(validate(&q, &Limits::default()), vec![]);
    }

    #[test]
    fn field_errors_point_at_the_field() {
        let mut s = default_scene();
        if let Obstacle::Capsule { radius, .. } = &mut s.obstacles[5] {
            *radius = -1.0;
        } else {
            panic!("obstacle 5 is a capsule");
        }
        if let Obstacle::Box {
            quaternion,
            yaw_deg,
            center,
            ..
        } = &mut s.obstacles[0]
        {
            *quaternion = Some([0.0, 0.0, 0.0, 2.0]);
            *yaw_deg = Some(10.0);
            center[2] = f64::NAN;
        }
        s.vulnerable_points[7].position[1] = f64::INFINITY;
        s.vulnerable_points[9].id = "L1".into();
        s.expert_order.as_mut().unwrap()[4] = "X99".into();
        s.volume.min[2] = 200.0;
        s.safety_margin_m = -0.5;
        let p = pointers(&s);
        for want in [
            "/obstacles/0/center/2",
            "/obstacles/0/quaternion",
            "/obstacles/5/radius",
            "/vulnerable_points/7/position/1",
            "/vulnerable_points/9/id",
            "/expert_order/4",
            "/volume/max/2",
            "/safety_margin_m",
        ] {
            assert!(p.iter().any(|x| x == want), "{want} missing from {p:?}");
        }
        // Both the double rotation and the non-unit quaternion are reported.
        assert_eq!(
            p.iter().filter(|x| *x == "/obstacles/0/quaternion").count(),
            2
        );
    }

    #[test]
    fn shapes_meshes_and_limits() {
        let mut s = default_scene();
        s.obstacles = vec![
            Obstacle::Cylinder {
                name: None,
                base_center: [0.0; 3],
                axis: [0.0; 3],
                radius: 1.0,
                height: 0.0,
            },
            Obstacle::Mesh {
                name: None,
                vertices: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                triangles: vec![[0, 1, 2], [0, 1, 3]],
            },
            Obstacle::Mesh {
                name: None,
                vertices: vec![],
                triangles: vec![],
            },
            Obstacle::Box {
                name: None,
                center: [0.0; 3],
                half_extents: [1.0, 0.0, 1.0],
                yaw_deg: None,
                quaternion: None,
            },
        ];
        let p = pointers(&s);
        for want in [
            "/obstacles/0/axis",
            "/obstacles/0/height",
            "/obstacles/1/triangles/1/2",
            "/obstacles/2/triangles",
            "/obstacles/3/half_extents/1",
        ] {
            assert!(p.iter().any(|x| x == want), "{want} missing from {p:?}");
        }
        let small = Limits {
            max_obstacles: 10,
            ..Default::default()
        };
        let e = validate(&default_scene(), &small);
        assert_eq!(e.len(), 1);
        assert_eq!(e[0].pointer, "/obstacles");
        let cells = Limits {
            max_volume_cells: 1000,
            ..Default::default()
        };
        assert_eq!(validate(&default_scene(), &cells)[0].pointer, "/volume");
    }

    #[test]
    fn mission_points_outside_the_volume_or_too_close() {
        let mut s = default_scene();
        s.start = [0.0, 0.0, 0.0];
        // L5's inspection point 0.5 m off the boom.
        let j = s
            .vulnerable_points
            .iter()
            .position(|p| p.id == "L5")
            .unwrap();
        s.vulnerable_points[j].standoff_m = Some(0.5);
        let e = validate(&s, &Limits::default());
        assert_eq!(e.len(), 2, "{e:?}");
        assert_eq!(e[0].pointer, "/start");
        assert!(e[0].message.contains("outside"));
        assert_eq!(e[1].pointer, format!("/vulnerable_points/{j}"));
        assert!(e[1].message.contains("L5") && e[1].message.contains("L boom"));
        let mut s = default_scene();
        s.end = [120.0, 84.5, 10.0];
        let e = validate(&s, &Limits::default());
        assert_eq!(e[0].pointer, "/end");
        assert!(e[0].message.contains("inside"));
    }
}
