//! Everything an export is made from: the plan, its scene, the scene's place on Earth and the
//! waypoint mission drawn from them.

use super::error::ExportError;
use super::mission;
use crate::geo::GeoOrigin;
use crate::pipeline::PlanResult;
use crate::scene::Scene;

/// Everything an export needs: the plan, its scene, the frame and the mission drawn from them.
pub struct ExportInput<'a> {
    pub result: &'a PlanResult,
    pub scene: &'a Scene,
    pub origin: GeoOrigin,
    pub mission: mission::Mission,
}

impl<'a> ExportInput<'a> {
    /// Fails without an origin (the scene's) or without a trajectory.
    pub fn new(result: &'a PlanResult, scene: &'a Scene) -> Result<Self, ExportError> {
        let origin = scene.geo_origin.ok_or(ExportError::NoOrigin)?;
        if result.trajectory.is_empty() {
            return Err(ExportError::Empty);
        }
        Ok(ExportInput {
            result,
            scene,
            origin,
            mission: mission::build(result, scene),
        })
    }
}

impl ExportInput<'_> {
    /// The inspected points of the mission: (id, inspection position, time), in flight order.
    pub fn inspections(&self) -> Vec<(String, crate::math::Vec3, f64)> {
        self.mission
            .vertices
            .iter()
            .filter_map(|v| match &v.kind {
                mission::VertexKind::Inspection { id, .. } => Some((id.clone(), v.position, v.t_s)),
                _ => None,
            })
            .collect()
    }
}
