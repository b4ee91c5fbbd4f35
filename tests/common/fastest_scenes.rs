//! The scenes of the `fastest` comparison, shared by `tests/fastest.rs` (the assertions) and
//! `benches/fastest.rs` (the flight-time table of BENCHMARKS.md): the default crane, three other
//! cranes, and random scenes of a few boxes with a mission through the free space.

use quayplan::cancel::Cancel;
use quayplan::math::v3;
use quayplan::pipeline::{self, Method, PlanResult};
use quayplan::request::{ParamsInput, PlanRequest, SceneInput};
use quayplan::rng::SplitMix64;
use quayplan::scene::quay_crane::{QuayCraneParams, quay};
use quayplan::scene::{FlightVolume, Obstacle, Scene};
use quayplan::traj::Objective;

/// The quayplan plan of a scene (default: the default crane) and mission (default: the scene's),
/// with the given objective.
pub fn run(
    scene: Option<Scene>,
    waypoints: Option<Vec<[f64; 3]>>,
    objective: Objective,
) -> PlanResult {
    let req = PlanRequest {
        scene: scene.map(|s| SceneInput::Full(Box::new(s))),
        waypoints: waypoints.map(|w| {
            w.into_iter()
                .map(quayplan::request::WaypointInput::Point)
                .collect()
        }),
        method: Some(Method::Quayplan),
        params: Some(ParamsInput {
            objective: Some(objective),
            ..Default::default()
        }),
        ..Default::default()
    };
    pipeline::plan(&req, &|_, _| {}, &Cancel::new())
        .unwrap_or_else(|e| panic!("{objective:?}: {e}"))
}

/// Flight time over the time-optimal reference.
pub fn ratio(r: &PlanResult) -> f64 {
    r.metrics.duration_s / r.metrics.reference_duration_s
}

pub fn other_cranes() -> Vec<(&'static str, Scene)> {
    let small = QuayCraneParams {
        outreach_m: 50.0,
        backreach_m: 30.0,
        apex_height_m: 60.0,
        boom_height_m: 40.0,
        ..Default::default()
    };
    let big = QuayCraneParams {
        outreach_m: 75.0,
        rail_gauge_m: 35.0,
        boom_height_m: 52.0,
        apex_height_m: 80.0,
        width_m: 26.0,
        ..Default::default()
    };
    vec![
        ("small", small.scene()),
        ("big", big.scene()),
        (
            "three cranes",
            quay(&QuayCraneParams::default().row(3, 60.0)),
        ),
    ]
}

/// A 60 x 60 x 30 m volume with a few random boxes and a random mission through the free space.
pub fn random_scene(seed: u64) -> (Scene, Vec<[f64; 3]>) {
    let mut rng = SplitMix64::new(seed);
    let obstacles: Vec<Obstacle> = (0..4)
        .map(|_| Obstacle::Box {
            name: None,
            center: [
                rng.uniform(10.0, 50.0),
                rng.uniform(10.0, 50.0),
                rng.uniform(3.0, 15.0),
            ],
            half_extents: [
                rng.uniform(1.0, 5.0),
                rng.uniform(1.0, 5.0),
                rng.uniform(2.0, 12.0),
            ],
            yaw_deg: Some(rng.uniform(0.0, 90.0)),
            quaternion: None,
        })
        .collect();
    let scene = Scene {
        name: Some(format!("random {seed}")),
        obstacles,
        vulnerable_points: vec![],
        start: [2.0, 2.0, 2.0],
        end: [58.0, 58.0, 2.0],
        expert_order: None,
        volume: FlightVolume {
            min: [0.0; 3],
            max: [60.0, 60.0, 30.0],
        },
        safety_margin_m: 1.0,
        geo_origin: None,
    };
    let world = quayplan::scene::collision::CollisionWorld::new(&scene).unwrap();
    let mut pts = vec![scene.start];
    while pts.len() < 7 {
        let p = [
            rng.uniform(2.0, 58.0),
            rng.uniform(2.0, 58.0),
            rng.uniform(2.0, 28.0),
        ];
        if world.clearance(&v3(p)) > 2.0 {
            pts.push(p);
        }
    }
    pts.push(scene.end);
    (scene, pts)
}
