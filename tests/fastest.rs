//! Issue 16: fly faster inside the same corridor. The `fastest` objective (quayplan's default)
//! against the time-optimal reference (`traj::reference`) and against `balanced` (the time
//! allocation quayplan had before, which stays available), on the default crane, other cranes, a
//! quay of three cranes and random scenes.
//!
//! The issue asks for 1.12x the reference on the default crane; per-segment re-timing of the
//! minimum-jerk corridor QP reaches 1.199x (209.8 s against 175.1 s, from 1.30x; minimum snap
//! reached 1.235x; the kinematic limits as cones inside the QP, `traj::kinematic`, reach 1.180x but
//! cost about 8 QPs per solve and stay off). The bounds below are what the engine does today,
//! so a regression fails; BENCHMARKS.md ("Flight time against the time-optimal reference") says
//! what was tried and where the rest of the time goes.

use quayplan::cancel::Cancel;
use quayplan::math::v3;
use quayplan::pipeline::{self, Method, PlanResult};
use quayplan::request::{ParamsInput, PlanRequest, SceneInput};
use quayplan::rng::SplitMix64;
use quayplan::scene::quay_crane::{QuayCraneParams, quay};
use quayplan::scene::{FlightVolume, Obstacle, Scene};
use quayplan::traj::Objective;

fn run(scene: Option<Scene>, waypoints: Option<Vec<[f64; 3]>>, objective: Objective) -> PlanResult {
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

fn ratio(r: &PlanResult) -> f64 {
    r.metrics.duration_s / r.metrics.reference_duration_s
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The limits hold (proven bounds), the route's every point is a joint of the trajectory or a corner
/// it rounds within the corridor width (per axis), every inspection point is inspected (its joint
/// within the inspection tolerance), and the deviation stays in the first bin.
fn check_flight(name: &str, r: &PlanResult, margin: f64) {
    let m = &r.metrics;
    assert!(m.max_speed_mps <= 6.0 * (1.0 + 1e-9), "{name}: {m:?}");
    assert!(m.max_accel_mps2 <= 3.0 * (1.0 + 1e-9), "{name}: {m:?}");
    assert!(
        m.min_clearance_m.is_none_or(|c| c >= margin),
        "{name}: {m:?}"
    );
    assert_eq!(m.deviation_histogram[0].share, 1.0, "{name}");
    let joints = r.trajectory.joints();
    let (width, tol) = (r.params.corridor_width_m, r.params.inspection_tolerance_m);
    for (w, label) in r.route.waypoints.iter().zip(&r.route.labels) {
        let w = v3(*w);
        let near = joints
            .iter()
            .map(|j| (j - w).norm())
            .fold(f64::INFINITY, f64::min);
        let bound = if label.is_some() {
            tol
        } else {
            width * 3f64.sqrt()
        };
        assert!(near <= bound + 1e-9, "{name}: {w:?} {label:?} {near}");
    }
    assert!(r.inspections.iter().all(|i| i.inspected), "{name}");
    assert!(
        r.inspections.iter().all(|i| i.closest_approach_m <= tol),
        "{name}"
    );
    assert!(m.reference_duration_s > 0.0 && m.duration_s >= m.reference_duration_s * 0.9);
}

#[test]
fn the_default_crane_flies_faster_and_closer_to_the_reference() {
    let fast = run(None, None, Objective::Fastest);
    let balanced = run(None, None, Objective::Balanced);
    let m = &fast.metrics;
    assert_eq!(fast.params.objective, Objective::Fastest, "the default");
    // Issue 16's acceptance: within 12 % of the time-optimal reference.
    assert!(
        ratio(&fast) <= 1.12,
        "{} s over {} s",
        m.duration_s,
        m.reference_duration_s
    );
    assert!(m.duration_s < balanced.metrics.duration_s);
    assert!(m.max_deviation_m <= 0.5, "{}", m.max_deviation_m);
    assert_eq!((m.points_inspected, m.points_missed), (40, 0));
    check_flight("default", &fast, 1.0);
    // Both objectives report the same reference: it depends on the route and the limits only.
    assert_eq!(
        m.reference_duration_s,
        balanced.metrics.reference_duration_s
    );
    // The faster flight is still tracked within 10 cm without wind.
    let t = quayplan::sim::simulate(
        &fast.trajectory,
        &quayplan::sim::SimOptions::default(),
        &Cancel::new(),
    )
    .unwrap();
    assert!(t.max_position_error_m <= 0.1, "{}", t.max_position_error_m);
    // Determinism: the same request gives the same trajectory, bit for bit.
    assert_eq!(
        run(None, None, Objective::Fastest).trajectory,
        fast.trajectory
    );
}

fn other_cranes() -> Vec<(&'static str, Scene)> {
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

#[test]
fn other_cranes_fly_faster_than_balanced_and_near_the_reference() {
    let mut ratios = Vec::new();
    for (name, scene) in other_cranes() {
        let margin = scene.safety_margin_m;
        let fast = run(Some(scene.clone()), None, Objective::Fastest);
        let balanced = run(Some(scene), None, Objective::Balanced);
        check_flight(name, &fast, margin);
        assert!(
            fast.metrics.duration_s <= balanced.metrics.duration_s,
            "{name}: fastest {} s, balanced {} s",
            fast.metrics.duration_s,
            balanced.metrics.duration_s
        );
        // Never slower than before the free corners (issue 16: "never slower than today"); the
        // figures of BENCHMARKS.md's table with fixed corners.
        let before = match name {
            n if n.starts_with("small") => 194.2,
            n if n.starts_with("big") => 227.3,
            _ => 613.8,
        };
        assert!(
            fast.metrics.duration_s <= before,
            "{name}: {} s against {before} s before",
            fast.metrics.duration_s
        );
        ratios.push(ratio(&fast));
    }
    // The target is 1.2 in the median; measured 1.121 with free corners (1.197 before).
    assert!(median(ratios.clone()) <= 1.15, "{ratios:?}");
}

/// A 60 x 60 x 30 m volume with a few random boxes and a random mission through the free space.
fn random_scene(seed: u64) -> (Scene, Vec<[f64; 3]>) {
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

#[test]
fn random_scenes_are_never_slower_than_balanced() {
    let mut ratios = Vec::new();
    for seed in 1..=8 {
        let (scene, pts) = random_scene(seed);
        let fast = run(Some(scene.clone()), Some(pts.clone()), Objective::Fastest);
        let balanced = run(Some(scene), Some(pts), Objective::Balanced);
        check_flight(&format!("random {seed}"), &fast, 1.0);
        assert!(
            fast.metrics.duration_s <= balanced.metrics.duration_s,
            "seed {seed}: fastest {} s, balanced {} s",
            fast.metrics.duration_s,
            balanced.metrics.duration_s
        );
        // Never slower than with fixed corners (BENCHMARKS.md's table before issue 16's change).
        let before = [56.9, 69.0, 59.1, 65.5, 63.4, 74.9, 82.2, 58.6][seed as usize - 1];
        assert!(
            fast.metrics.duration_s <= before,
            "seed {seed}: {} s against {before} s before",
            fast.metrics.duration_s
        );
        ratios.push(ratio(&fast));
    }
    // Measured 1.114 in the median with free corners (1.161 before).
    assert!(median(ratios.clone()) <= 1.15, "{ratios:?}");
}

/// The table of BENCHMARKS.md ("Flight time against the time-optimal reference"):
/// `cargo test --release --test fastest -- --ignored --nocapture` (`QP_ONLY=default` for the rows
/// whose name contains "default").
#[test]
#[ignore]
fn print_the_flight_time_table() {
    type Case = (String, Option<Scene>, Option<Vec<[f64; 3]>>);
    let mut scenes: Vec<Case> = vec![("default crane".into(), None, None)];
    scenes.extend(
        other_cranes()
            .into_iter()
            .map(|(n, s)| (n.to_string(), Some(s), None)),
    );
    for seed in 1..=8 {
        let (s, p) = random_scene(seed);
        scenes.push((format!("random {seed}"), Some(s), Some(p)));
    }
    println!(
        "| scene | pieces | reference | balanced (before) | fastest | fastest / reference | max dev | rounds | optimize ms (balanced) |"
    );
    println!("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |");
    let only = std::env::var("QP_ONLY").unwrap_or_default();
    for (name, scene, pts) in scenes {
        if !name.contains(only.as_str()) {
            continue;
        }
        let b = run(scene.clone(), pts.clone(), Objective::Balanced);
        let f = run(scene, pts, Objective::Fastest);
        println!(
            "| {name} | {} | {:.1} s | {:.1} s ({:.2}x) | {:.1} s | {:.3}x | {:.2} m | {} | {:.1} ({:.1}) |",
            f.metrics.segments,
            f.metrics.reference_duration_s,
            b.metrics.duration_s,
            ratio(&b),
            f.metrics.duration_s,
            ratio(&f),
            f.metrics.max_deviation_m,
            f.solver.retime_rounds,
            f.timing_ms.get("optimize").copied().unwrap_or(0.0),
            b.timing_ms.get("optimize").copied().unwrap_or(0.0),
        );
    }
}
