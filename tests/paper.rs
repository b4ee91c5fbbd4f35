//! The paper's pipeline end to end on the default crane, and tracking of the default plan.

use quayplan::cancel::Cancel;
use quayplan::pipeline::{self, Method, PlanResult};
use quayplan::request::{CompareRequest, ParamsInput, PlanRequest, SceneInput};
use quayplan::scene::quay_crane::{QuayCraneParams, quay};
use std::sync::OnceLock;

fn plan(method: Method, seed: u64) -> PlanResult {
    let req = PlanRequest {
        method: Some(method),
        params: Some(ParamsInput {
            seed: Some(seed),
            ..Default::default()
        }),
        ..Default::default()
    };
    pipeline::plan(&req, &|_, _| {}, &Cancel::new())
        .unwrap_or_else(|e| panic!("{method:?} seed {seed}: {e}"))
}

/// The paper's five-trial comparison, computed once for the tests below.
fn comparison() -> &'static pipeline::ComparisonResult {
    static C: OnceLock<pipeline::ComparisonResult> = OnceLock::new();
    C.get_or_init(|| {
        let req = CompareRequest {
            trials: Some(5),
            ..Default::default()
        };
        let p = pipeline::prepare_compare(&req).unwrap();
        pipeline::run_compare(&p, &|_, _| {}, &Cancel::new()).unwrap()
    })
}

fn method(m: Method) -> &'static pipeline::MethodComparison {
    comparison().methods.iter().find(|x| x.method == m).unwrap()
}

#[test]
fn every_trial_of_every_method_plans() {
    for m in &comparison().methods {
        assert_eq!(m.trials.len(), 5);
        for t in &m.trials {
            assert!(
                t.error.is_none(),
                "{:?} seed {}: {:?}",
                m.method,
                t.seed,
                t.error
            );
        }
    }
}

#[test]
fn quayplan_and_corridor_beat_uqp_on_the_five_trial_average() {
    let uqp = &method(Method::Uqp).average;
    for m in [Method::Quayplan, Method::Corridor] {
        let a = &method(m).average;
        assert!(
            a.mean_deviation_m < uqp.mean_deviation_m,
            "{m:?} dF {} vs uqp {}",
            a.mean_deviation_m,
            uqp.mean_deviation_m
        );
        assert!(
            a.max_deviation_m < uqp.max_deviation_m,
            "{m:?} max {} vs uqp {}",
            a.max_deviation_m,
            uqp.max_deviation_m
        );
        assert!(
            a.length_m < uqp.length_m,
            "{m:?} length {} vs uqp {}",
            a.length_m,
            uqp.length_m
        );
    }
    // Ours also flies the route sooner than the baseline: its long legs are split so that it
    // can cruise (the paper's corridor method, held to its sampled corridor, flies longest).
    let q = &method(Method::Quayplan).average;
    assert!(
        q.duration_s < uqp.duration_s,
        "quayplan {} s vs uqp {} s",
        q.duration_s,
        uqp.duration_s
    );
}

#[test]
fn quayplan_meets_our_goals_on_every_trial() {
    let margin = comparison().params.safety_margin_m;
    for t in &method(Method::Quayplan).trials {
        let m = t.metrics.as_ref().unwrap();
        assert!(
            m.max_deviation_m <= 2.0,
            "seed {}: max {}",
            t.seed,
            m.max_deviation_m
        );
        assert!(
            m.mean_deviation_m <= 0.3,
            "seed {}: dF {}",
            t.seed,
            m.mean_deviation_m
        );
        assert_eq!(m.deviation_histogram[0].lo_m, 0.0);
        assert_eq!(m.deviation_histogram[0].hi_m, Some(5.0));
        assert_eq!(m.deviation_histogram[0].share, 1.0, "seed {}", t.seed);
        assert!(
            m.min_clearance_m.unwrap() >= margin,
            "seed {}: clearance {} < {margin}",
            t.seed,
            m.min_clearance_m.unwrap()
        );
        assert!(m.max_speed_mps <= 6.0 * (1.0 + 1e-9) && m.max_accel_mps2 <= 3.0 * (1.0 + 1e-9));
    }
}

#[test]
fn the_final_trajectory_is_collision_free_for_every_method() {
    // The collision loop re-plans until the dense test finds no hit; the final clearance shows it.
    let margin = comparison().params.safety_margin_m;
    for m in &comparison().methods {
        for t in &m.trials {
            let x = t.metrics.as_ref().unwrap();
            // The dense test samples every 5 cm, so the true minimum is within 2.5 cm of the reported one.
            assert!(
                x.min_clearance_m.unwrap() >= margin - 0.025,
                "{:?} seed {}: {}",
                m.method,
                t.seed,
                x.min_clearance_m.unwrap()
            );
        }
    }
}

#[test]
fn same_seed_same_trajectory_bit_for_bit() {
    for m in Method::ALL {
        let (a, b) = (plan(m, 11), plan(m, 11));
        assert_eq!(
            serde_json::to_string(&a.trajectory).unwrap(),
            serde_json::to_string(&b.trajectory).unwrap(),
            "{m:?}"
        );
        assert_eq!(a.metrics, b.metrics);
    }
    // The random allocation really depends on the seed.
    assert_ne!(
        plan(Method::Uqp, 1).trajectory,
        plan(Method::Uqp, 2).trajectory
    );
}

#[test]
fn the_result_reports_effective_params_route_and_solver() {
    let r = plan(Method::Quayplan, 1);
    assert_eq!(r.params.corridor_width_m, 0.4);
    assert_eq!(r.solver.mode, "exact");
    assert_eq!(r.route.waypoints.len(), r.route.labels.len());
    assert_eq!(r.route.labels.first().unwrap().as_deref(), Some("start"));
    assert_eq!(r.route.labels.last().unwrap().as_deref(), Some("end"));
    assert!(r.route.labels.iter().filter(|l| l.is_some()).count() >= 42);
    for stage in [
        "route",
        "preprocess",
        "optimize",
        "collision_check",
        "evaluate",
        "total",
    ] {
        assert!(r.timing_ms.contains_key(stage), "{stage}");
    }
    // Every route waypoint is a joint of the quayplan trajectory or a corner it rounds (`fastest`,
    // the default): the ends exactly, an inspection point within the inspection tolerance, any
    // other corner within the corridor width per axis.
    let joints = r.trajectory.joints();
    let n = r.route.waypoints.len();
    for (k, (w, label)) in r.route.waypoints.iter().zip(&r.route.labels).enumerate() {
        let w = quayplan::math::v3(*w);
        let near = joints
            .iter()
            .map(|j| (j - w).norm())
            .fold(f64::INFINITY, f64::min);
        let bound = if k == 0 || k + 1 == n {
            1e-6
        } else if label.is_some() {
            r.params.inspection_tolerance_m
        } else {
            r.params.corridor_width_m * 3f64.sqrt()
        };
        assert!(near <= bound, "{w:?} {label:?} {near}");
    }
}

fn plan_scene(scene: quayplan::scene::Scene, m: Method) -> PlanResult {
    let req = PlanRequest {
        scene: Some(SceneInput::Full(Box::new(scene))),
        method: Some(m),
        ..Default::default()
    };
    pipeline::plan(&req, &|_, _| {}, &Cancel::new()).unwrap_or_else(|e| panic!("{m:?}: {e}"))
}

#[test]
fn a_differently_sized_crane_and_a_two_crane_quay_plan_cleanly() {
    let small = QuayCraneParams {
        outreach_m: 50.0,
        backreach_m: 30.0,
        apex_height_m: 60.0,
        boom_height_m: 40.0,
        ..Default::default()
    };
    small.check().unwrap();
    let two = quay(&QuayCraneParams::default().row(2, 60.0));
    for (name, scene) in [("small", small.scene()), ("two cranes", two)] {
        let margin = scene.safety_margin_m;
        let r = plan_scene(scene, Method::Quayplan);
        let m = &r.metrics;
        assert!(
            m.max_deviation_m <= 2.0 && m.min_clearance_m.unwrap() >= margin,
            "{name}: {m:?}"
        );
        assert_eq!(m.deviation_histogram[0].share, 1.0, "{name}");
    }
}

#[test]
fn the_default_plan_is_tracked_within_10_cm_without_disturbances() {
    let r = plan(Method::Quayplan, 1);
    let t = quayplan::sim::simulate(
        &r.trajectory,
        &quayplan::sim::SimOptions::default(),
        &Cancel::new(),
    )
    .unwrap();
    assert!(t.max_position_error_m <= 0.1, "{}", t.max_position_error_m);
    assert!(t.max_yaw_error_rad <= 0.01, "{}", t.max_yaw_error_rad);
    // Better on every axis than the paper's 0.5 / 0.2 / 0.3 m.
    assert!(t.max_abs_error_m.x < 0.5 && t.max_abs_error_m.y < 0.2 && t.max_abs_error_m.z < 0.3);
    assert!((t.flight_time_s - r.metrics.duration_s).abs() < 0.01);
}

#[test]
fn the_default_plan_is_tracked_within_1_m_in_8_mps_wind_with_gusts() {
    let r = plan(Method::Quayplan, 1);
    let opts = quayplan::sim::SimOptions {
        seed: 5,
        disturbances: quayplan::sim::Disturbances::windy(8.0, 0.6, 2.0),
        ..Default::default()
    };
    let t = quayplan::sim::simulate(&r.trajectory, &opts, &Cancel::new()).unwrap();
    assert!(t.max_position_error_m <= 1.0, "{}", t.max_position_error_m);
}

/// A route that runs 1.2 m below a box's face and then turns away from it: a smooth curve through
/// the corner bulges out of the turn, into the box's margin, and the collision loop must insert
/// midpoints until it no longer does.
fn corner_scene() -> quayplan::scene::Scene {
    use quayplan::scene::{FlightVolume, Obstacle, Scene, VulnerablePoint};
    let vp = |id: &str, p: [f64; 3]| VulnerablePoint {
        id: id.into(),
        position: p,
        normal: None,
        standoff_m: None,
    };
    Scene {
        name: Some("corner".into()),
        obstacles: vec![Obstacle::Box {
            name: None,
            center: [0.0, 0.0, 10.0],
            half_extents: [5.0, 5.0, 10.0],
            yaw_deg: None,
            quaternion: None,
        }],
        vulnerable_points: vec![vp("B", [0.0, -6.2, 10.0])],
        start: [-30.0, -6.2, 10.0],
        end: [0.0, -40.0, 10.0],
        expert_order: None,
        volume: FlightVolume {
            min: [-40.0, -40.0, 0.0],
            max: [40.0, 40.0, 40.0],
        },
        safety_margin_m: 1.0,
        geo_origin: None,
    }
}

#[test]
fn the_collision_loop_repairs_a_uqp_that_cuts_a_corner() {
    let scene = corner_scene();
    let mut hits = 0;
    for seed in 1..=5 {
        let req = PlanRequest {
            scene: Some(SceneInput::Full(Box::new(scene.clone()))),
            method: Some(Method::Uqp),
            params: Some(ParamsInput {
                seed: Some(seed),
                ..Default::default()
            }),
            ..Default::default()
        };
        let r = pipeline::plan(&req, &|_, _| {}, &Cancel::new()).unwrap();
        hits += r.metrics.collisions_detected;
        // Whatever it hit on the way, the final trajectory keeps the margin (to the 2.5 cm of the
        // dense test) and has more segments than the 2 legs it started from when it had to repair.
        assert!(
            r.metrics.min_clearance_m.unwrap() >= 1.0 - 0.025,
            "seed {seed}: {}",
            r.metrics.min_clearance_m.unwrap()
        );
        if r.metrics.collisions_detected > 0 {
            assert!(r.metrics.segments > 2);
        }
    }
    assert!(
        hits > 0,
        "the unconstrained optimum should cut this corner at least once"
    );
    // The exact corridor is collision-free by construction: nothing to repair.
    let req = PlanRequest {
        scene: Some(SceneInput::Full(Box::new(scene))),
        ..Default::default()
    };
    let r = pipeline::plan(&req, &|_, _| {}, &Cancel::new()).unwrap();
    assert_eq!(r.metrics.collisions_detected, 0);
    assert!(r.metrics.min_clearance_m.unwrap() >= 1.0);
}

#[test]
fn without_obstacles_min_clearance_is_null_not_zero() {
    // Zero would read as "touching the crane" to a client checking the margin.
    let mut scene = corner_scene();
    scene.obstacles.clear();
    let r = plan_scene(scene, Method::Quayplan);
    assert_eq!(r.metrics.min_clearance_m, None);
    let json = serde_json::to_value(&r).unwrap();
    assert!(
        json["metrics"]["min_clearance_m"].is_null(),
        "{}",
        json["metrics"]
    );
    let c = corner_scene();
    assert!(
        plan_scene(c, Method::Quayplan)
            .metrics
            .min_clearance_m
            .unwrap()
            >= 1.0
    );
}

#[test]
fn quayplan_cruises_down_a_long_straight_leg() {
    // One 60 m leg in an empty volume. A single degree-7 piece that starts and ends at rest peaks
    // at 35/16 of its mean speed, so the UQP needs at least 60 / (6 / 2.1875) = 21.875 s; the
    // trapezoid at vmax = 6 m/s and amax = 3 m/s^2 takes 60 / 6 + 2 = 12 s. quayplan splits the
    // leg into pieces on it, which can hold their speed through the joints: 17.5 s, still on the
    // line (minimum snap, not minimum time, shapes the rest).
    let mut scene = corner_scene();
    scene.obstacles.clear();
    scene.vulnerable_points.clear();
    scene.start = [-30.0, 0.0, 10.0];
    scene.end = [30.0, 0.0, 10.0];
    let q = plan_scene(scene.clone(), Method::Quayplan);
    let u = plan_scene(scene, Method::Uqp);
    assert_eq!(u.metrics.segments, 1);
    let single_piece_s = 60.0 * (35.0 / 16.0) / 6.0;
    assert!(
        u.metrics.duration_s >= single_piece_s * (1.0 - 1e-9),
        "uqp {}",
        u.metrics.duration_s
    );
    assert!(q.metrics.segments > 1);
    assert!(
        q.metrics.duration_s < 0.85 * u.metrics.duration_s && q.metrics.duration_s >= 12.0,
        "quayplan {} s, uqp {} s",
        q.metrics.duration_s,
        u.metrics.duration_s
    );
    assert!(
        q.metrics.max_deviation_m < 1e-6,
        "{}",
        q.metrics.max_deviation_m
    );
    assert!(q.metrics.max_speed_mps <= 6.0 * (1.0 + 1e-9));
}

// ---- the flight volume as a hard constraint, and inspection coverage ----

#[test]
fn every_trial_stays_in_the_volume_and_quayplan_inspects_all_40_points() {
    for m in &comparison().methods {
        for t in &m.trials {
            let x = t.metrics.as_ref().unwrap();
            // Proven per axis polynomial; 1 um is solver round-off at the take-off pad on the floor.
            assert!(
                x.min_volume_clearance_m >= -1e-6,
                "{:?} seed {}: {}",
                m.method,
                t.seed,
                x.min_volume_clearance_m
            );
            assert_eq!(x.points_inspected + x.points_missed, 40, "{:?}", m.method);
        }
    }
    for t in &method(Method::Quayplan).trials {
        let x = t.metrics.as_ref().unwrap();
        assert_eq!(x.points_inspected, 40, "seed {}", t.seed);
        assert_eq!(x.volume_exits, 0, "seed {}", t.seed);
        assert!(
            x.max_deviation_m <= 0.5,
            "seed {}: {}",
            t.seed,
            x.max_deviation_m
        );
    }
    // The paper's corner cut moves the path off the vertex: it misses points that quayplan hits.
    let c = &method(Method::Corridor).average;
    assert!(c.points_missed > 0.0, "{c:?}");
    assert_eq!(method(Method::Quayplan).average.points_missed, 0.0);
}

#[test]
fn inspections_agree_with_a_fine_scan_to_1_cm() {
    for m in [Method::Quayplan, Method::Corridor] {
        let r = plan(m, 2);
        assert_eq!(r.inspections.len(), 40);
        // Every 2 ms: at most 6 m/s, so samples 12 mm apart and the scan within 6 mm of the truth.
        let dt = 0.002;
        let n = (r.metrics.duration_s / dt) as usize;
        let pos: Vec<_> = (0..=n)
            .map(|k| {
                r.trajectory
                    .position((k as f64 * dt).min(r.metrics.duration_s))
            })
            .collect();
        for i in &r.inspections {
            let p = quayplan::math::v3(i.position);
            let scan = pos
                .iter()
                .map(|q| (q - p).norm())
                .fold(f64::INFINITY, f64::min);
            // Ours is attained by the trajectory (never below the truth) and at most the scan.
            assert!(
                i.closest_approach_m <= scan + 1e-9,
                "{m:?} {}: {} vs {scan}",
                i.id,
                i.closest_approach_m
            );
            assert!(
                scan - i.closest_approach_m < 0.01,
                "{m:?} {}: {} vs {scan}",
                i.id,
                i.closest_approach_m
            );
            let at = (r.trajectory.position(i.time_s) - p).norm();
            assert!((at - i.closest_approach_m).abs() < 1e-9, "{}", i.id);
            assert_eq!(i.inspected, i.closest_approach_m <= 0.5);
        }
        let hit = r.inspections.iter().filter(|i| i.inspected).count() as u32;
        assert_eq!(hit, r.metrics.points_inspected);
    }
}

/// A dive from 30 m to a point 0.3 m above the ground, a run along the ground and a climb: the
/// unconstrained optimum carries the dive's speed through the low point and goes underground.
fn floor_scene() -> quayplan::scene::Scene {
    use quayplan::scene::{FlightVolume, Scene, VulnerablePoint};
    let vp = |id: &str, p: [f64; 3]| VulnerablePoint {
        id: id.into(),
        position: p,
        normal: None,
        standoff_m: None,
    };
    Scene {
        name: Some("floor".into()),
        obstacles: vec![],
        vulnerable_points: vec![vp("A", [8.0, 0.0, 0.3]), vp("B", [60.0, 0.0, 0.3])],
        start: [0.0, 0.0, 30.0],
        end: [68.0, 0.0, 30.0],
        expert_order: None,
        volume: FlightVolume {
            min: [-20.0, -20.0, 0.0],
            max: [90.0, 20.0, 40.0],
        },
        safety_margin_m: 1.0,
        geo_origin: None,
    }
}

fn floor_plan(
    m: Method,
    seed: u64,
    rounds: Option<u32>,
) -> Result<PlanResult, pipeline::PlanError> {
    let req = PlanRequest {
        scene: Some(SceneInput::Full(Box::new(floor_scene()))),
        method: Some(m),
        params: Some(ParamsInput {
            seed: Some(seed),
            max_collision_rounds: rounds,
            ..Default::default()
        }),
        ..Default::default()
    };
    pipeline::plan(&req, &|_, _| {}, &Cancel::new())
}

#[test]
fn the_floor_forces_the_repair_loop_for_uqp_and_an_unrepaired_exit_is_a_422() {
    let mut exits = 0;
    let mut exiting_seed = None;
    for seed in 1..=5 {
        let r = floor_plan(Method::Uqp, seed, None).unwrap();
        let m = &r.metrics;
        assert!(
            m.min_volume_clearance_m >= -1e-6,
            "seed {seed}: {}",
            m.min_volume_clearance_m
        );
        assert!(m.collisions_detected >= m.volume_exits);
        if m.volume_exits > 0 {
            exits += m.volume_exits;
            exiting_seed.get_or_insert(seed);
            assert!(
                m.segments > 3,
                "seed {seed}: repaired by inserting midpoints"
            );
        }
    }
    assert!(
        exits > 0,
        "the unconstrained dive should go underground at least once"
    );
    // Without rounds to repair it, the same plan is refused, saying why.
    match floor_plan(Method::Uqp, exiting_seed.unwrap(), Some(0)) {
        Err(pipeline::PlanError::Infeasible { pointer, message }) => {
            assert_eq!(pointer.as_deref(), Some("/params/max_collision_rounds"));
            assert!(message.contains("flight volume"), "{message}");
        }
        other => panic!(
            "expected a typed refusal, got {:?}",
            other.map(|r| r.metrics)
        ),
    }
    // quayplan's exact corridor bounds the volume itself: nothing to repair, and on the legs that
    // touch the low points the floor bound relaxes to them (0.3 m), not to the 1 m margin.
    let q = floor_plan(Method::Quayplan, 1, None).unwrap();
    assert_eq!(q.metrics.volume_exits, 0);
    assert!(
        q.metrics.min_volume_clearance_m >= 0.3 - 1e-6,
        "{}",
        q.metrics.min_volume_clearance_m
    );
    assert_eq!(q.metrics.points_inspected, 2);
}

#[test]
fn inspection_tolerance_is_a_checked_parameter() {
    let req = |tol: f64| PlanRequest {
        params: Some(ParamsInput {
            inspection_tolerance_m: Some(tol),
            ..Default::default()
        }),
        ..Default::default()
    };
    for bad in [-0.1, f64::NAN, 101.0] {
        match pipeline::prepare(&req(bad)) {
            Err(pipeline::PlanError::Invalid(issues)) => {
                assert_eq!(issues[0].pointer, "/params/inspection_tolerance_m", "{bad}")
            }
            _ => panic!("{bad} accepted"),
        }
    }
    let p = pipeline::prepare(&req(2.0)).unwrap();
    assert_eq!(p.params.inspection_tolerance_m, 2.0);
    let d = pipeline::prepare(&PlanRequest::default()).unwrap();
    assert_eq!(d.params.inspection_tolerance_m, 0.5);
}

#[test]
fn quayplan_stays_in_the_volume_with_a_wide_corridor_and_at_15_mps() {
    // Both once landed below the ground (z = -0.044 m and -0.012 m) before the volume was bounded.
    for params in [
        ParamsInput {
            corridor_width_m: Some(1.5),
            ..Default::default()
        },
        ParamsInput {
            vmax_mps: Some(15.0),
            ..Default::default()
        },
    ] {
        let req = PlanRequest {
            params: Some(params.clone()),
            ..Default::default()
        };
        let r = pipeline::plan(&req, &|_, _| {}, &Cancel::new()).unwrap();
        assert!(
            r.metrics.min_volume_clearance_m >= -1e-6,
            "{params:?}: {}",
            r.metrics.min_volume_clearance_m
        );
        assert_eq!(r.metrics.volume_exits, 0, "{params:?}");
    }
}
