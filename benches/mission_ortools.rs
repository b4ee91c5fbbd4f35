//! Our fleet schedule against OR-Tools' routing on the same travel times: this writes, per
//! held-out quay, the estimate the schedule was found on and our trips as JSON
//! (`target/mission-ortools/*.json`); `benches/mission_ortools.py` solves each with OR-Tools (30 s of
//! guided local search) and prints both makespans. `cargo bench --bench mission_ortools`.
//!
//! Drones of 7200 s endurance, so that one trip per drone fits (the OR-Tools model has no
//! battery swaps); pads spread along the quay's deck.

use quayplan::cancel::Cancel;
use quayplan::mission::{self, BaseInput, DroneInput, MissionRequest};
use quayplan::request::SceneInput;
use quayplan::scene::quay_crane::{QuayCraneParams, quay};
use std::time::Instant;

fn request(cranes: usize, drones: usize) -> MissionRequest {
    let scene = quay(&QuayCraneParams::default().row(cranes, 40.0));
    let length = 40.0 * (cranes - 1) as f64;
    MissionRequest {
        scene: Some(SceneInput::Full(Box::new(scene))),
        fleet: (0..drones)
            .map(|k| {
                let y = 105.0 + (length - 20.0) * k as f64 / (drones - 1).max(1) as f64;
                DroneInput::with_endurance(
                    format!("uav-{}", k + 1),
                    BaseInput::Point([135.5, y, 0.0]),
                    7200.0,
                )
            })
            .collect(),
        ..Default::default()
    }
}

fn main() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/mission-ortools");
    std::fs::create_dir_all(&dir).unwrap();
    for (cranes, drones) in [
        (3, 2),
        (4, 3),
        (5, 2),
        (5, 5),
        (6, 4),
        (7, 3),
        (8, 2),
        (8, 6),
    ] {
        let name = format!("quay{cranes}-d{drones}");
        let p = match mission::prepare(&request(cranes, drones)) {
            Ok(p) => p,
            Err(e) => {
                println!("{name}: refused: {e:?}");
                continue;
            }
        };
        let t0 = Instant::now();
        let s = mission::estimated_schedule(&p, &Cancel::new()).unwrap();
        let wall_s = t0.elapsed().as_secs_f64();
        let n = s.base_leg_s[0].len();
        println!(
            "{name}: {n} points, ours: makespan {:.1} s, total {:.1} s, {} trips, search wall \
             {wall_s:.2} s",
            s.makespan_s,
            s.total_s,
            s.trips.iter().map(Vec::len).sum::<usize>()
        );
        let json = serde_json::json!({
            "name": name, "n": n, "drones": drones,
            "base_leg_s": s.base_leg_s, "leg_s": s.leg_s, "dwell_s": s.dwell_s,
            "factor": s.factor, "usable_s": s.usable_s, "swap_s": s.swap_s,
            "ours": {"makespan_s": s.makespan_s, "total_s": s.total_s, "trips": s.trips,
                     "wall_s": wall_s},
        });
        std::fs::write(dir.join(format!("{name}.json")), json.to_string()).unwrap();
    }
}
