//! Fleets at terminal scale: quays of 16 and 32 cranes planned as missions with every point
//! inspected and every sortie valid, the mission's params in every sortie's plan, and absurd grids
//! still refused at the field that asks for them.

use quayplan::cancel::Cancel;
use quayplan::math::Vec3;
use quayplan::mission::bench::{terminal_fleet, terminal_request, terminal_scene};
use quayplan::mission::{self, MissionRequest, MissionResult};
use quayplan::pipeline::PlanError;
use quayplan::request::{ParamsInput, SceneInput, WaypointInput};
use quayplan::scene::collision::CollisionWorld;
use std::collections::BTreeMap;

fn run(req: &MissionRequest) -> Result<MissionResult, PlanError> {
    let p = mission::prepare(req)?;
    mission::run(&p, &|_, _| {}, &Cancel::new())
}

/// Every point of the scene inspected exactly once, and every sortie a valid flight: clear of the
/// cranes by the margin (re-measured here on the trajectory, every 0.2 s), inside the volume,
/// within vmax and amax, within its drone's usable endurance, from its base back to it.
fn check_terminal(r: &MissionResult, cranes: usize) {
    let scene = terminal_scene(cranes);
    let world = CollisionWorld::new(&scene).unwrap();
    let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
    for s in &r.sorties {
        for id in &s.points {
            *seen.entry(id.as_str()).or_default() += 1;
        }
        let plan = &s.plan;
        let t = &plan.trajectory;
        let m = &plan.metrics;
        assert_eq!(m.points_missed, 0, "{} #{}", s.drone, s.index);
        assert_eq!(m.volume_exits, 0);
        assert!(m.min_volume_clearance_m >= -1e-6);
        assert!(m.max_speed_mps <= plan.params.vmax_mps * (1.0 + 1e-6));
        assert!(m.max_accel_mps2 <= plan.params.amax_mps2 * (1.0 + 1e-6));
        assert!(s.duration_s <= 1200.0 * 0.8 + 1e-9, "{}", s.duration_s);
        let base = Vec3::new(s.base[0], s.base[1], s.base[2]);
        assert!((t.position(0.0) - base).norm() < 1e-6);
        assert!((t.position(t.duration_s()) - base).norm() < 1e-6);
        let steps = (t.duration_s() / 0.2).ceil() as usize;
        for k in 0..=steps {
            let p = t.position((k as f64 * 0.2).min(t.duration_s()));
            let c = world.clearance(&p);
            assert!(
                c >= scene.safety_margin_m - 0.05,
                "{} #{} at {:.1} s: {c} m from a crane",
                s.drone,
                s.index,
                k as f64 * 0.2
            );
        }
    }
    assert_eq!(seen.len(), scene.vulnerable_points.len());
    assert!(seen.values().all(|&n| n == 1), "a point in two sorties");
    assert_eq!(r.metrics.points_inspected, scene.vulnerable_points.len());
    assert_eq!(r.metrics.points_missed, 0);
}

#[test]
fn a_16_crane_quay_with_8_drones_is_planned_with_every_point_inspected() {
    let r = run(&terminal_request(16, 8)).unwrap();
    check_terminal(&r, 16);
    assert!(r.sorties.len() >= 8, "{}", r.sorties.len());
}

#[test]
fn a_32_crane_quay_with_16_drones_is_planned_with_every_point_inspected() {
    let r = run(&terminal_request(32, 16)).unwrap();
    check_terminal(&r, 32);
    assert_eq!(r.metrics.points_total, 32 * 40);
}

/// The points of cranes `ks` (1-based) on the quay of `cranes`.
fn points_of(cranes: usize, ks: &[usize]) -> Vec<WaypointInput> {
    terminal_scene(cranes)
        .vulnerable_points
        .iter()
        .filter(|v| ks.iter().any(|k| v.id.starts_with(&format!("C{k}-"))))
        .map(|v| WaypointInput::Id(v.id.clone()))
        .collect()
}

#[test]
fn the_mission_params_reach_every_sortie_plan() {
    let mut req = terminal_request(16, 2);
    req.points = Some(points_of(16, &[1, 16]));
    req.params = Some(ParamsInput {
        grid_resolution_m: Some(2.0),
        corridor_width_m: Some(2.5),
        ..Default::default()
    });
    let r = run(&req).unwrap();
    assert!(!r.sorties.is_empty());
    for s in &r.sorties {
        assert_eq!(s.plan.params.grid_resolution_m, 2.0);
        assert_eq!(s.plan.params.corridor_width_m, 2.5);
    }
    assert_eq!(r.metrics.points_inspected, 80);
    // A finer grid than the 1 m default is accepted on the 16-crane quay too.
    req.params = Some(ParamsInput {
        grid_resolution_m: Some(0.5),
        ..Default::default()
    });
    req.points = Some(points_of(16, &[8]));
    let r = run(&req).unwrap();
    assert!(
        r.sorties
            .iter()
            .all(|s| s.plan.params.grid_resolution_m == 0.5)
    );
    assert_eq!(r.metrics.points_inspected, 40);
}

fn pointers(e: PlanError) -> Vec<String> {
    match e {
        PlanError::Invalid(issues) => issues.into_iter().map(|i| i.pointer).collect(),
        PlanError::Infeasible { pointer, .. } => pointer.into_iter().collect(),
        other => panic!("{other:?}"),
    }
}

#[test]
fn absurd_grids_are_refused_naming_the_field() {
    // 32 cranes at 0.1 m: about 1.6e10 cells.
    let mut req = terminal_request(32, 4);
    req.params = Some(ParamsInput {
        grid_resolution_m: Some(0.1),
        ..Default::default()
    });
    let e = mission::prepare(&req).err().expect("refused");
    let text = e.to_string();
    assert_eq!(pointers(e), ["/params/grid_resolution_m"]);
    assert!(text.contains("use grid_resolution_m >="), "{text}");
    // A volume of 100 km x 100 km x 1 km is refused with the scene.
    let mut scene = terminal_scene(2);
    scene.volume.max = [1e5, 1e5, 1e3];
    let req = MissionRequest {
        scene: Some(SceneInput::Full(Box::new(scene))),
        fleet: terminal_fleet(2, 1),
        ..Default::default()
    };
    let e = mission::prepare(&req).err().expect("refused");
    assert_eq!(pointers(e), ["/scene/volume"]);
}
