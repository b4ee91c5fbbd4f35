//! One flight's planning problem, borrowed: what the stage runner needs, whether it comes from a
//! plan request or from one sortie of a mission.

use super::prepare::Prepared;
use crate::math::Vec3;
use crate::params::{Method, PlanParams};
use crate::scene::Scene;
use crate::scene::collision::CollisionWorld;

/// What one flight needs, borrowed: the shared input of a plan (`run`) and of a mission's sortie.
pub struct FlightProblem<'a> {
    pub scene: &'a Scene,
    pub world: &'a CollisionWorld,
    /// The points in flight order, labelled.
    pub points: &'a [(String, Vec3)],
    pub method: Method,
    pub params: &'a PlanParams,
    pub simulate: bool,
    /// Whether errors about a mission point name `/waypoints/N` (else the scene's field).
    pub waypoints_given: bool,
}

impl<'a> From<&'a Prepared> for FlightProblem<'a> {
    fn from(p: &'a Prepared) -> Self {
        FlightProblem {
            scene: &p.scene,
            world: &p.world,
            points: &p.mission,
            method: p.method,
            params: &p.params,
            simulate: p.simulate,
            waypoints_given: p.waypoints_given,
        }
    }
}
