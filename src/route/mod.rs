//! Where to fly. PLACEHOLDER signatures (replaced by the route work at merge).
use crate::cancel::{Cancel, Stop};
use crate::math::Vec3;
use crate::scene::FlightVolume;
use crate::scene::collision::CollisionWorld;

#[derive(Clone, Debug)]
pub struct RouteOptions {
    pub resolution_m: f64,
    pub margin_m: f64,
    pub clearance_bonus_m: f64,
    pub max_cells: usize,
}
#[derive(Clone, Debug)]
pub struct Route {
    pub waypoints: Vec<Vec3>,
    pub labels: Vec<Option<String>>,
    pub astar_legs: usize,
    pub expanded_nodes: usize,
}
#[derive(Clone, Debug, thiserror::Error)]
pub enum RouteError {
    #[error("x")]
    PointInObstacle { id: String, clearance_m: f64 },
    #[error("x")]
    OutOfVolume { id: String },
    #[error("x")]
    Unreachable { from: String, to: String },
    #[error("x")]
    TooLarge { cells: usize, max_cells: usize },
    #[error("x")]
    Stopped(Stop),
}
pub fn plan_route(
    _w: &CollisionWorld,
    _v: &FlightVolume,
    _m: &[(String, Vec3)],
    _o: &RouteOptions,
    _c: &Cancel,
) -> Result<Route, RouteError> {
    todo!()
}
pub fn preprocess(
    _w: &CollisionWorld,
    _p: &[Vec3],
    _l: &[Option<String>],
    _k: &[bool],
    _d: f64,
    _m: f64,
) -> (Vec<Vec3>, Vec<Option<String>>) {
    todo!()
}
pub fn merge_duplicates(
    _p: &[Vec3],
    _l: &[Option<String>],
    _t: f64,
) -> (Vec<Vec3>, Vec<Option<String>>) {
    todo!()
}
