use super::*;
use crate::scene::quay_crane::{QuayCraneParams, default_scene, quay};
use crate::scene::{Obstacle, Scene};

fn opts_for(scene: &Scene) -> RouteOptions {
    RouteOptions::for_scene(scene)
}

fn route_scene(scene: &Scene) -> Result<Route, RouteError> {
    let world = CollisionWorld::new(scene).unwrap();
    let mission = scene.mission().unwrap();
    plan_route(
        &world,
        &scene.volume,
        &mission,
        &opts_for(scene),
        &Cancel::new(),
    )
}

fn check_route(scene: &Scene, r: &Route) {
    let world = CollisionWorld::new(scene).unwrap();
    let mission = scene.mission().unwrap();
    assert_eq!(r.waypoints.len(), r.labels.len());
    let labelled: Vec<(String, Vec3)> = r
        .waypoints
        .iter()
        .zip(&r.labels)
        .filter_map(|(p, l)| l.clone().map(|l| (l, *p)))
        .collect();
    assert_eq!(labelled, mission);
    for (k, leg) in r.waypoints.windows(2).enumerate() {
        let c = world.segment_clearance(&leg[0], &leg[1]);
        assert!(c >= scene.safety_margin_m - 1e-9, "leg {k}: clearance {c}");
    }
    for p in &r.waypoints {
        assert!(scene.volume.contains(p, 1e-9));
    }
    assert!(r.min_clearance_m >= scene.safety_margin_m - 1e-9);
}

#[test]
fn default_mission_routes_around_the_blocked_legs() {
    let s = default_scene();
    let r = route_scene(&s).unwrap();
    check_route(&s, &r);
    assert_eq!(r.astar_legs, 4);
    assert!(r.waypoints.len() > 42, "A* adds corners");
    let straight: f64 = s
        .mission()
        .unwrap()
        .windows(2)
        .map(|w| (w[1].1 - w[0].1).norm())
        .sum();
    let len = r.length();
    assert!(
        len > straight && len < straight * 1.15,
        "{len} vs {straight}"
    );
    println!(
        "default route: straight {straight:.1} m, routed {len:.1} m, {} waypoints, {} A* legs, \
         {} expansions, min clearance {:.2} m",
        r.waypoints.len(),
        r.astar_legs,
        r.expanded_nodes,
        r.min_clearance_m
    );
}

#[test]
fn routing_is_deterministic() {
    let s = default_scene();
    assert_eq!(route_scene(&s).unwrap(), route_scene(&s).unwrap());
}

#[test]
fn other_crane_and_two_crane_quay_route_cleanly() {
    let small = crate::scene::quay_crane::small_crane();
    let s = small.scene();
    let r = route_scene(&s).unwrap();
    check_route(&s, &r);
    let q = quay(&QuayCraneParams::default().row(2, 40.0));
    let rq = route_scene(&q).unwrap();
    check_route(&q, &rq);
    assert_eq!(rq.astar_legs, 7);
}

#[test]
fn point_inside_an_obstacle_is_named() {
    let mut s = default_scene();
    // Move L5's inspection point onto the boom.
    let vp = s
        .vulnerable_points
        .iter_mut()
        .find(|p| p.id == "L5")
        .unwrap();
    vp.standoff_m = Some(0.5);
    match route_scene(&s) {
        Err(RouteError::PointInObstacle { id, clearance_m }) => {
            assert_eq!(id, "L5");
            assert!((clearance_m - 0.5).abs() < 1e-9);
        }
        other => panic!("{other:?}"),
    }
    let mut s = default_scene();
    s.end = [151.0, 95.0, -1.0];
    assert_eq!(
        route_scene(&s).unwrap_err(),
        RouteError::OutOfVolume { id: "end".into() }
    );
}

/// A hollow box shell (inside 6 m wide) around `c`, walls 1 m thick.
fn shell(c: [f64; 3]) -> Vec<Obstacle> {
    let mut out = Vec::new();
    for axis in 0..3 {
        for s in [-1.0, 1.0] {
            let mut center = c;
            center[axis] += s * 3.5;
            let mut half = [4.0; 3];
            half[axis] = 0.5;
            out.push(Obstacle::Box {
                name: Some(format!("wall {axis} {s}")),
                center,
                half_extents: half,
                yaw_deg: None,
                quaternion: None,
            });
        }
    }
    out
}

fn small_scene(obstacles: Vec<Obstacle>, start: [f64; 3], end: [f64; 3]) -> Scene {
    Scene {
        name: None,
        obstacles,
        vulnerable_points: vec![],
        start,
        end,
        expert_order: None,
        volume: crate::scene::FlightVolume {
            min: [0.0, 0.0, 0.0],
            max: [30.0, 20.0, 20.0],
        },
        safety_margin_m: 1.0,
        geo_origin: None,
    }
}

#[test]
fn enclosed_goal_is_unreachable_naming_both_points() {
    let s = small_scene(
        shell([20.0, 10.0, 10.0]),
        [3.0, 10.0, 10.0],
        [20.0, 10.0, 10.0],
    );
    assert_eq!(
        route_scene(&s).unwrap_err(),
        RouteError::Unreachable {
            from: "start".into(),
            to: "end".into()
        }
    );
}

/// A 1 m thick, 20 m tall wall at x = 15 spanning y0..y1 (two of them leave a slot).
fn wall_at_x15(y0: f64, y1: f64) -> Obstacle {
    Obstacle::Box {
        name: None,
        center: [15.0, (y0 + y1) / 2.0, 10.0],
        half_extents: [0.5, (y1 - y0) / 2.0, 10.0],
        yaw_deg: None,
        quaternion: None,
    }
}

#[test]
fn narrow_slot_falls_back_to_the_bare_margin() {
    // A wall at x = 15 across the whole volume with a 6 m slot (3 m clearance at its centre):
    // too narrow for margin + bonus (2.5 m plus the grid's half diagonal), wide enough for 1 m.
    let s = small_scene(
        vec![wall_at_x15(0.0, 7.0), wall_at_x15(13.0, 20.0)],
        [3.0, 3.0, 10.0],
        [27.0, 3.0, 10.0],
    );
    let r = route_scene(&s).unwrap();
    check_route(&s, &r);
    assert_eq!(r.astar_legs, 1);
    assert!(r.min_clearance_m < 2.5);
}

#[test]
fn grid_over_the_limit_is_too_large() {
    let s = default_scene();
    let world = CollisionWorld::new(&s).unwrap();
    let mission = s.mission().unwrap();
    let opts = RouteOptions {
        max_cells: 10_000,
        ..opts_for(&s)
    };
    match plan_route(&world, &s.volume, &mission, &opts, &Cancel::new()) {
        Err(RouteError::TooLarge { cells, max_cells }) => {
            assert!(cells > max_cells);
            assert_eq!(max_cells, 10_000);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn cancelled_routing_stops() {
    let s = default_scene();
    let world = CollisionWorld::new(&s).unwrap();
    let cancel = Cancel::new();
    cancel.cancel();
    let r = plan_route(
        &world,
        &s.volume,
        &s.mission().unwrap(),
        &opts_for(&s),
        &cancel,
    );
    assert_eq!(r.unwrap_err(), RouteError::Stopped(Stop::Cancelled));
}

#[test]
fn very_narrow_slot_needs_the_exact_edge_attempt() {
    // A 3.4 m slot: 1.7 m clearance at its centre, under the margin plus half a cell diagonal
    // (1.87 m) but over the bare 1 m margin.
    let s = small_scene(
        vec![wall_at_x15(0.0, 8.3), wall_at_x15(11.7, 20.0)],
        [3.0, 3.0, 10.0],
        [27.0, 3.0, 10.0],
    );
    let r = route_scene(&s).unwrap();
    check_route(&s, &r);
    assert!(r.min_clearance_m < 1.87);
}

#[test]
fn tight_legs_can_be_rerouted_with_the_bonus() {
    let s = default_scene();
    let world = CollisionWorld::new(&s).unwrap();
    let mission = s.mission().unwrap();
    let opts = RouteOptions {
        reroute_tight_legs: true,
        ..opts_for(&s)
    };
    let r = plan_route(&world, &s.volume, &mission, &opts, &Cancel::new()).unwrap();
    check_route(&s, &r);
    assert!(r.astar_legs > 4);
    // Each leg keeps the bonus unless one of its end points is itself closer.
    for w in r.waypoints.windows(2) {
        let need = 2.5f64
            .min(world.clearance(&w[0]))
            .min(world.clearance(&w[1]));
        assert!(world.segment_clearance(&w[0], &w[1]) >= need - 1e-6);
    }
    println!(
        "rerouting tight legs: {} A* legs, {} waypoints, min clearance {:.2} m, {:.1} m",
        r.astar_legs,
        r.waypoints.len(),
        r.min_clearance_m,
        r.length()
    );
}

#[test]
fn a_walled_in_goal_in_a_terminal_sized_volume_stops_at_the_search_bound() {
    // 600 x 400 x 100 m at 1 m: 24 million cells, far more than one search may record.
    let mut s = small_scene(
        shell([300.0, 200.0, 50.0]),
        [3.0, 3.0, 3.0],
        [300.0, 200.0, 50.0],
    );
    s.volume.max = [600.0, 400.0, 100.0];
    match route_scene(&s) {
        Err(RouteError::SearchTooLarge {
            from,
            to,
            max_nodes,
        }) => {
            assert_eq!((from.as_str(), to.as_str()), ("start", "end"));
            assert_eq!(max_nodes, astar::MAX_SEARCH_NODES);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_grid_bound_is_the_scene_validators() {
    assert_eq!(
        grid::MAX_GRID_CELLS,
        crate::scene::validate::Limits::default().max_volume_cells
    );
    assert_eq!(RouteOptions::default().max_cells, grid::MAX_GRID_CELLS);
    // An absurd volume is refused before anything is stored.
    let v = crate::scene::FlightVolume {
        min: [0.0, 0.0, 0.0],
        max: [1e5, 1e5, 1e3],
    };
    assert!(grid::Grid::new(&v, 1.0, grid::MAX_GRID_CELLS).is_err());
}

#[test]
fn a_transit_along_a_32_crane_quay_stores_only_the_blocks_it_visits() {
    let s = quay(&QuayCraneParams::default().row(32, 40.0));
    let world = CollisionWorld::new(&s).unwrap();
    let g = grid::Grid::new(&s.volume, 1.0, grid::MAX_GRID_CELLS).unwrap();
    assert!(g.cells() > 8_000_000, "{}", g.cells());
    // From a pad at the first crane to the first point of the last crane, 1.2 km along the quay,
    // whose straight leg some crane blocks.
    let pad = ("pad".to_string(), Vec3::new(135.5, 115.0, 0.0));
    let far = s
        .mission()
        .unwrap()
        .into_iter()
        .filter(|(id, _)| id.starts_with("C32-"))
        .find(|(_, p)| !world.segment_clearance_at_least(&pad.1, p, s.safety_margin_m))
        .expect("a blocked transit");
    let mission = vec![pad, far];
    let straight = (mission[1].1 - mission[0].1).norm();
    let r = plan_route(&world, &s.volume, &mission, &opts_for(&s), &Cancel::new()).unwrap();
    assert_eq!(r.astar_legs, 1);
    assert!(
        r.length() < 1.2 * straight,
        "{} against {straight}",
        r.length()
    );
    assert!(world.polyline_clearance(&r.waypoints) >= s.safety_margin_m - 1e-9);
    let mut occ = grid::Occupancy::new(&world, g.clone(), 2.0);
    let _ = occ.is_free(occ.grid.cells() / 2);
    assert_eq!(occ.evaluated(), 1);
    assert_eq!(occ.stored_blocks(), 1);
}
