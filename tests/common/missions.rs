//! The two acceptance instances of the fleet missions, shared by tests/missions.rs and
//! benches/mission_vrp.rs so that the vrp-core comparison runs on exactly the instances the
//! acceptance tests check.
#![allow(dead_code)]

use quayplan::mission::{BaseInput, DroneInput, MissionOrder, MissionRequest};
use quayplan::request::SceneInput;
use quayplan::scene::Scene;
use quayplan::scene::quay_crane::{QuayCraneParams, quay};

/// A drone with the acceptance instances' reserve (0.2) and swap (180 s).
pub fn drone(id: &str, base: BaseInput, endurance_s: f64) -> DroneInput {
    DroneInput::with_endurance(id, base, endurance_s)
}

/// The 8-crane quay of `POST /v1/scenes/quay` (cranes 40 m apart along y from 95 m).
pub fn quay8() -> Scene {
    quay(&QuayCraneParams::default().row(8, 40.0))
}

/// Four pads on the deck between cranes 1-2, 3-4, 5-6 and 7-8, between the rails.
pub fn quay8_fleet() -> Vec<DroneInput> {
    (0..4)
        .map(|k| {
            drone(
                &format!("uav-{}", k + 1),
                BaseInput::Point([135.5, 115.0 + 80.0 * k as f64, 0.0]),
                1200.0,
            )
        })
        .collect()
}

/// The 8-crane quay, 4 drones, 1200 s.
pub fn quay8_request(order: MissionOrder) -> MissionRequest {
    MissionRequest {
        scene: Some(SceneInput::Full(Box::new(quay8()))),
        order: Some(order),
        fleet: quay8_fleet(),
        ..Default::default()
    }
}

/// The default crane, one drone at "start", 300 s.
pub fn crane_request(order: MissionOrder) -> MissionRequest {
    MissionRequest {
        order: Some(order),
        fleet: vec![drone("uav-1", BaseInput::Named("start".into()), 300.0)],
        ..Default::default()
    }
}
