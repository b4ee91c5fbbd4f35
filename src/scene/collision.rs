//! The only user of parry3d: clearance, segment and swept tests. (Filled in by the scene work.)

use super::Scene;
use crate::math::Vec3;

/// The obstacles of a scene, ready for distance queries.
pub struct CollisionWorld {}

/// A scene that cannot be turned into geometry (degenerate shape, bad mesh index...).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("obstacle {index}: {message}")]
pub struct GeometryError {
    pub index: usize,
    pub message: String,
}

impl CollisionWorld {
    pub fn new(_scene: &Scene) -> Result<Self, GeometryError> {
        todo!()
    }
    /// Euclidean distance from `p` to the nearest obstacle (0 inside one).
    pub fn clearance(&self, _p: &Vec3) -> f64 {
        todo!()
    }
    /// Smallest distance from the segment a-b to any obstacle (0 if it touches one).
    pub fn segment_clearance(&self, _a: &Vec3, _b: &Vec3) -> f64 {
        todo!()
    }
}
