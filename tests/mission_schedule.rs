//! The fleet's schedule: no idle drone when using it finishes sooner, pads as places on the
//! ground (no two drones on one pad, no drone within the separation of a parked one, proven on
//! a 0.05 s grid over the whole mission), a lower bound never above a makespan, the objectives,
//! determinism.

#[path = "common/missions.rs"]
mod instances;

use instances::{crane_request, drone, quay8};
use quayplan::cancel::Cancel;
use quayplan::math::Vec3;
use quayplan::mission::{
    self, BaseInput, MissionObjective, MissionOrder, MissionRequest, MissionResult, Sortie,
};
use quayplan::pipeline::PlanError;
use quayplan::request::{SceneInput, WaypointInput};
use quayplan::scene::quay_crane::{QuayCraneParams, default_scene, quay};

fn run(req: &MissionRequest) -> Result<MissionResult, PlanError> {
    let p = mission::prepare(req)?;
    mission::run(&p, &|_, _| {}, &Cancel::new())
}

fn show(name: &str, r: &MissionResult) {
    let m = &r.metrics;
    println!(
        "{name}: makespan {:.1} s, lower bound {:.1} s (ratio {:.3}), balanced {:.1} s, {} \
         sorties, total {:.1} s, least separation {:?}",
        m.makespan_s,
        m.lower_bound_s,
        m.makespan_s / m.lower_bound_s,
        m.balanced_bound_s,
        m.sorties,
        m.total_flight_s,
        m.min_separation_m
    );
    for s in &r.sorties {
        println!(
            "  {} #{}: {:.1} -> {:.1} s, {} points",
            s.drone,
            s.index,
            s.depart_s,
            s.land_s,
            s.points.len()
        );
    }
}

/// The first eight points of the default crane, a drone at the scene's start and one at its end.
fn crane8(fleet: &[&str]) -> MissionRequest {
    let ids: Vec<String> = default_scene()
        .vulnerable_points
        .iter()
        .map(|v| v.id.clone())
        .collect();
    MissionRequest {
        points: Some(
            ids[..8]
                .iter()
                .map(|i| WaypointInput::Id(i.clone()))
                .collect(),
        ),
        fleet: fleet
            .iter()
            .map(|b| drone(&format!("uav-{b}"), BaseInput::Named(b.to_string()), 1200.0))
            .collect(),
        ..Default::default()
    }
}

/// A quay of `cranes` with `drones` pads spread along it, 1200 s each.
fn quay_spread(cranes: usize, drones: usize) -> MissionRequest {
    let scene = if cranes == 8 {
        quay8()
    } else {
        quay(&QuayCraneParams::default().row(cranes, 40.0))
    };
    let length = 40.0 * (cranes - 1) as f64;
    MissionRequest {
        scene: Some(SceneInput::Full(Box::new(scene))),
        fleet: (0..drones)
            .map(|k| {
                let y = 95.0 + length * k as f64 / (drones - 1).max(1) as f64;
                drone(
                    &format!("uav-{}", k + 1),
                    BaseInput::Point([135.5, y, 0.0]),
                    1200.0,
                )
            })
            .collect(),
        ..Default::default()
    }
}

fn drones_used(r: &MissionResult) -> std::collections::BTreeSet<String> {
    r.sorties.iter().map(|s| s.drone.clone()).collect()
}

/// Where a sortie's drone is at mission time `t`, the dwell inserted as hovers at its points.
fn airborne_at(s: &Sortie, dwell_s: f64, t: f64) -> Option<Vec3> {
    if t < s.depart_s || t > s.land_s {
        return None;
    }
    let mut passes: Vec<f64> = s
        .points
        .iter()
        .map(|id| {
            let i = s.plan.inspections.iter().find(|i| &i.id == id);
            i.expect("an inspection per point").time_s
        })
        .collect();
    passes.sort_by(f64::total_cmp);
    let mut local = t - s.depart_s;
    for q in passes {
        if local <= q {
            break;
        }
        local = (local - dwell_s).max(q);
    }
    let traj = &s.plan.trajectory;
    Some(traj.position(local.min(traj.duration_s())))
}

/// The least distance between two drones at every 0.05 s of the mission, a drone that is not
/// airborne counted on its pad.
fn sampled_separation(r: &MissionResult, pads: &[(String, Vec3)], dwell_s: f64) -> f64 {
    let end = r.sorties.iter().map(|s| s.land_s).fold(0.0, f64::max);
    let mut least = f64::INFINITY;
    let mut k = 0;
    loop {
        let t = k as f64 * 0.05;
        if t > end + 1.0 {
            break;
        }
        let at: Vec<Vec3> = pads
            .iter()
            .map(|(id, pad)| {
                r.sorties
                    .iter()
                    .filter(|s| &s.drone == id)
                    .find_map(|s| airborne_at(s, dwell_s, t))
                    .unwrap_or(*pad)
            })
            .collect();
        for a in 0..at.len() {
            for b in a + 1..at.len() {
                least = least.min((at[a] - at[b]).norm());
            }
        }
        k += 1;
    }
    least
}

fn pads_of(r: &MissionResult) -> Vec<(String, Vec3)> {
    let mut pads: Vec<(String, Vec3)> = Vec::new();
    for s in &r.sorties {
        if !pads.iter().any(|p| p.0 == s.drone) {
            pads.push((s.drone.clone(), Vec3::new(s.base[0], s.base[1], s.base[2])));
        }
    }
    pads
}

#[test]
fn two_drones_at_both_ends_share_eight_points() {
    let one = run(&crane8(&["start"])).unwrap();
    let two = run(&crane8(&["start", "end"])).unwrap();
    show("crane, 8 points, 1 drone", &one);
    show("crane, 8 points, 2 drones", &two);
    assert_eq!(drones_used(&two).len(), 2, "both drones fly");
    assert!(two.metrics.makespan_s <= 0.75 * one.metrics.makespan_s);
    assert!(two.metrics.makespan_s <= 1.1 * two.metrics.balanced_bound_s);
    assert!(two.metrics.makespan_s <= 1.8 * two.metrics.lower_bound_s);
    assert!(two.metrics.lower_bound_s <= two.metrics.makespan_s);
    let sep = sampled_separation(&two, &pads_of(&two), 2.0);
    assert!(sep >= 5.0, "sampled separation {sep}");
    assert!(two.metrics.min_separation_m.unwrap() >= 5.0);
}

#[test]
fn four_drones_spread_along_the_eight_crane_quay_all_fly_and_keep_apart() {
    let r = run(&quay_spread(8, 4)).unwrap();
    show("8-crane quay, 4 drones spread", &r);
    assert_eq!(drones_used(&r).len(), 4, "every drone flies");
    assert!(r.metrics.points_missed == 0);
    assert!(r.metrics.lower_bound_s <= r.metrics.makespan_s);
    // The sorties are spread evenly over the drones, and the makespan is within a small factor of
    // the proven bound (straight lines at the speed limit: the engine flies slower, and the
    // estimates are scaled by 1.3 before a battery is held against them).
    assert!(r.metrics.makespan_s <= 1.05 * r.metrics.balanced_bound_s);
    assert!(r.metrics.makespan_s <= 2.3 * r.metrics.lower_bound_s);
    // Parked drones count: every instant, every pair, on a 0.05 s grid.
    let sep = sampled_separation(&r, &pads_of(&r), 2.0);
    println!("least sampled separation, parked drones included: {sep:.2} m");
    assert!(sep >= 5.0, "sampled separation {sep}");
    assert!(r.metrics.min_separation_m.unwrap() >= 5.0);
}

#[test]
fn a_shared_pad_is_refused_naming_the_other_drone() {
    for (a, b) in [
        (
            BaseInput::Named("start".into()),
            BaseInput::Named("start".into()),
        ),
        (
            BaseInput::Point([120.0, 95.0, 0.0]),
            BaseInput::Point([123.0, 95.0, 0.0]),
        ),
    ] {
        let req = MissionRequest {
            fleet: vec![drone("uav-1", a, 300.0), drone("uav-2", b, 300.0)],
            ..Default::default()
        };
        let Err(PlanError::Invalid(issues)) = mission::prepare(&req) else {
            panic!("a shared pad must be refused");
        };
        assert_eq!(issues[0].pointer, "/fleet/1/base");
        assert!(issues[0].message.contains("uav-1"), "{}", issues[0].message);
    }
}

#[test]
fn the_lower_bound_never_exceeds_a_makespan() {
    for (name, req) in [
        (
            "crane, 1 drone 300 s",
            crane_request(MissionOrder::Optimized),
        ),
        ("3-crane quay, 2 drones", quay_spread(3, 2)),
        ("5-crane quay, 3 drones", quay_spread(5, 3)),
    ] {
        let p = mission::prepare(&req).unwrap();
        let est = mission::estimated_schedule(&p, &Cancel::new()).unwrap();
        let r = mission::run(&p, &|_, _| {}, &Cancel::new()).unwrap();
        show(name, &r);
        println!("  estimated makespan {:.1} s", est.makespan_s);
        assert!(r.metrics.lower_bound_s > 0.0);
        assert!(r.metrics.lower_bound_s <= r.metrics.makespan_s);
        assert!(r.metrics.lower_bound_s <= est.makespan_s);
        let idle = req.fleet.len() - drones_used(&r).len();
        assert_eq!(idle, 0, "{name}: {idle} idle drones");
    }
}

#[test]
fn the_objectives_trade_makespan_for_total_flight() {
    let mut req = quay_spread(5, 3);
    let p = mission::prepare(&req).unwrap();
    let fast = mission::estimated_schedule(&p, &Cancel::new()).unwrap();
    req.objective = Some(MissionObjective::TotalFlight);
    let p = mission::prepare(&req).unwrap();
    let short = mission::estimated_schedule(&p, &Cancel::new()).unwrap();
    println!(
        "makespan objective: {:.1} s makespan, {:.1} s total; total_flight: {:.1} s, {:.1} s",
        fast.makespan_s, fast.total_s, short.makespan_s, short.total_s
    );
    assert!(fast.makespan_s <= short.makespan_s + 1e-6);
    assert!(short.total_s <= fast.total_s + 1e-6);
}

#[test]
fn the_same_schedule_every_time() {
    let req = crane8(&["start", "end"]);
    let a = run(&req).unwrap();
    let b = run(&req).unwrap();
    let strip = |r: &MissionResult| {
        let mut v = serde_json::to_value(&r.sorties).unwrap();
        for s in v.as_array_mut().unwrap() {
            s["plan"]["timing_ms"] = serde_json::Value::Null;
        }
        (v, serde_json::to_value(&r.metrics).unwrap())
    };
    assert_eq!(strip(&a), strip(&b));
    let p = mission::prepare(&quay_spread(6, 4)).unwrap();
    let x = mission::estimated_schedule(&p, &Cancel::new()).unwrap();
    let y = mission::estimated_schedule(&p, &Cancel::new()).unwrap();
    assert_eq!(x.trips, y.trips);
    assert_eq!(x.makespan_s.to_bits(), y.makespan_s.to_bits());
}
