//! The time of the default mission's route and of its preprocessing, for `quayplan bench`.

use super::preprocess::preprocess;
use super::{RouteOptions, plan_route};
use crate::cancel::Cancel;
use crate::scene::collision::CollisionWorld;
use crate::scene::quay_crane::default_scene;
use serde::Serialize;
use std::time::Instant;

/// What [`route_timing`] measured on the default scene.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RouteTiming {
    /// How many routes were planned; `route_ms` is their mean.
    pub repeats: usize,
    /// Mean time of one `plan_route` of the default mission, milliseconds.
    pub route_ms: f64,
    /// Waypoints of the route.
    pub waypoints: usize,
    /// A* nodes expanded for it.
    pub expanded_nodes: usize,
    /// Time of one `preprocess` of the route (4 m corner cuts), milliseconds.
    pub preprocess_ms: f64,
    /// Points after preprocessing.
    pub preprocessed_points: usize,
}

/// Plans the default mission's route `repeats` times (at least once) on this thread, then
/// preprocesses it once, and reports the times and sizes.
pub fn route_timing(repeats: usize) -> Result<RouteTiming, String> {
    let scene = default_scene();
    let world = CollisionWorld::new(&scene).map_err(|e| e.to_string())?;
    let mission = scene.mission()?;
    let opts = RouteOptions::for_scene(&scene);
    let repeats = repeats.max(1);
    let t = Instant::now();
    let mut route = None;
    for _ in 0..repeats {
        route = Some(
            plan_route(&world, &scene.volume, &mission, &opts, &Cancel::new())
                .map_err(|e| e.to_string())?,
        );
    }
    let route_ms = t.elapsed().as_secs_f64() * 1e3 / repeats as f64;
    let route = route.expect("at least one route is planned");
    let t = Instant::now();
    let (points, _) = preprocess(
        &world,
        &route.waypoints,
        &route.labels,
        &[],
        4.0,
        opts.margin_m,
    );
    let preprocess_ms = t.elapsed().as_secs_f64() * 1e3;
    Ok(RouteTiming {
        repeats,
        route_ms,
        waypoints: route.waypoints.len(),
        expanded_nodes: route.expanded_nodes,
        preprocess_ms,
        preprocessed_points: points.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_route_is_timed_and_measured() {
        let t = route_timing(1).unwrap();
        assert_eq!(t.repeats, 1);
        assert!(t.route_ms >= 0.0 && t.preprocess_ms >= 0.0);
        assert!(t.waypoints >= 42, "{t:?}");
        assert!(t.preprocessed_points > 0, "{t:?}");
    }
}
