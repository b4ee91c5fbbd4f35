//! What the world is: obstacles, vulnerable points, start and end, the flight volume and the margin.
//! These serde types are also the API's wire types for scenes.

pub mod collision;
pub mod quay_crane;
pub mod schema;
pub mod validate;

use crate::math::{Vec3, v3};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// A scene: one or more cranes (as obstacles) and the points to inspect.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({
    "name": "one leg and a stay",
    "obstacles": [
        {"type": "box", "name": "leg", "center": [0.0, 0.0, 20.0], "half_extents": [1.0, 1.0, 20.0], "yaw_deg": 0.0},
        {"type": "capsule", "name": "stay", "a": [0.0, 0.0, 40.0], "b": [30.0, 0.0, 20.0], "radius": 0.4}
    ],
    "vulnerable_points": [
        {"id": "L1", "position": [1.0, 0.0, 10.0], "normal": [1.0, 0.0, 0.0], "standoff_m": 4.0},
        {"id": "L2", "position": [1.0, 0.0, 30.0], "normal": [1.0, 0.0, 0.0], "standoff_m": 4.0}
    ],
    "start": [10.0, -10.0, 0.0],
    "end": [10.0, 10.0, 0.0],
    "volume": {"min": [-20.0, -30.0, 0.0], "max": [50.0, 30.0, 60.0]},
    "safety_margin_m": 1.0
}))]
pub struct Scene {
    /// A name for people.
    #[serde(default)]
    pub name: Option<String>,
    /// At most 2000 (and 200,000 mesh triangles in all).
    #[schema(max_items = 2000)]
    pub obstacles: Vec<Obstacle>,
    /// At most 2000, ids unique.
    #[schema(max_items = 2000)]
    pub vulnerable_points: Vec<VulnerablePoint>,
    /// Take-off point [x, y, z] in metres.
    #[schema(min_items = 3, max_items = 3)]
    pub start: [f64; 3],
    /// Landing point [x, y, z] in metres.
    #[schema(min_items = 3, max_items = 3)]
    pub end: [f64; 3],
    /// The inspection order as vulnerable-point ids. Omitted: the order of `vulnerable_points`.
    #[serde(default)]
    pub expert_order: Option<Vec<String>>,
    pub volume: FlightVolume,
    /// Minimum distance the vehicle keeps from every obstacle, in metres.
    #[schema(minimum = 0.0)]
    pub safety_margin_m: f64,
    /// Where the local frame is on Earth. Needed for geodetic waypoints and the mission exports.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub geo_origin: Option<crate::geo::GeoOrigin>,
}

/// The box the vehicle may fly in. The ground is z = 0 (`min[2]` is usually 0).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct FlightVolume {
    /// The low corner [x, y, z] in metres.
    #[schema(min_items = 3, max_items = 3)]
    pub min: [f64; 3],
    /// The high corner [x, y, z] in metres, above `min` on every axis.
    #[schema(min_items = 3, max_items = 3)]
    pub max: [f64; 3],
}

/// A solid obstacle. Its OpenAPI schema (a `oneOf` of named variants with a discriminator on
/// `type`) is written by hand in `schema.rs`, which tests it against these serde types.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Obstacle {
    /// An oriented box. Rotation: `yaw_deg` about +z, or a unit quaternion `[x, y, z, w]`; not both.
    Box {
        #[serde(default)]
        name: Option<String>,
        center: [f64; 3],
        half_extents: [f64; 3],
        #[serde(default)]
        yaw_deg: Option<f64>,
        #[serde(default)]
        quaternion: Option<[f64; 4]>,
    },
    /// A right circular cylinder from `base_center` along `axis` (any length, normalised) for `height`.
    Cylinder {
        #[serde(default)]
        name: Option<String>,
        base_center: [f64; 3],
        axis: [f64; 3],
        radius: f64,
        height: f64,
    },
    /// All points within `radius` of the segment `a`-`b` (stays, cables, struts).
    Capsule {
        #[serde(default)]
        name: Option<String>,
        a: [f64; 3],
        b: [f64; 3],
        radius: f64,
    },
    /// A triangle mesh (closed or not); triangles index into `vertices`.
    Mesh {
        #[serde(default)]
        name: Option<String>,
        vertices: Vec<[f64; 3]>,
        triangles: Vec<[u32; 3]>,
    },
}

impl FlightVolume {
    /// Whether `p` lies in the volume, boundary included, up to `tol` metres.
    pub fn contains(&self, p: &Vec3, tol: f64) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] - tol && p[i] <= self.max[i] + tol)
    }

    /// The corners as vectors.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        (v3(self.min), v3(self.max))
    }
}

impl Obstacle {
    pub fn name(&self) -> Option<&str> {
        match self {
            Obstacle::Box { name, .. }
            | Obstacle::Cylinder { name, .. }
            | Obstacle::Capsule { name, .. }
            | Obstacle::Mesh { name, .. } => name.as_deref(),
        }
    }
}

/// A point of the structure that experts want inspected.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct VulnerablePoint {
    /// Such as "L7" or "R12"; unique in the scene.
    #[schema(min_length = 1)]
    pub id: String,
    /// The point on the structure, [x, y, z] in metres.
    #[schema(min_items = 3, max_items = 3)]
    pub position: [f64; 3],
    /// Outward unit normal of the structure there (normalised on use; not the zero vector).
    #[serde(default)]
    #[schema(min_items = 3, max_items = 3)]
    pub normal: Option<[f64; 3]>,
    /// How far out along the normal to inspect from, in metres.
    #[serde(default)]
    #[schema(minimum = 0.0)]
    pub standoff_m: Option<f64>,
}

impl VulnerablePoint {
    /// Where the vehicle flies to inspect this point: `position + standoff * normal`, or `position`.
    pub fn inspection_point(&self) -> Vec3 {
        let p = v3(self.position);
        match (self.normal, self.standoff_m) {
            (Some(n), Some(s)) => {
                let n = v3(n);
                let len = n.norm();
                if len > 0.0 && len.is_finite() {
                    p + n * (s / len)
                } else {
                    p
                }
            }
            _ => p,
        }
    }
}

impl Scene {
    /// The inspection points in flight order, labelled by id: start, the points, end.
    /// Fails with the id that `expert_order` names but the scene lacks.
    pub fn mission(&self) -> Result<Vec<(String, Vec3)>, String> {
        let mut out = vec![("start".to_string(), v3(self.start))];
        match &self.expert_order {
            Some(order) => {
                for id in order {
                    let vp = self
                        .vulnerable_points
                        .iter()
                        .find(|p| &p.id == id)
                        .ok_or_else(|| id.clone())?;
                    out.push((vp.id.clone(), vp.inspection_point()));
                }
            }
            None => {
                for vp in &self.vulnerable_points {
                    out.push((vp.id.clone(), vp.inspection_point()));
                }
            }
        }
        out.push(("end".to_string(), v3(self.end)));
        Ok(out)
    }
}
