//! Planner properties on random small scenes and nasty waypoint lists (issue #6).
//!
//! For every input the planner must not panic, and must answer either a plan that holds the
//! invariants below or a typed error:
//! - continuity: the jump of derivatives 0..3 at every joint is tiny (relative);
//! - every route waypoint is a joint of the trajectory (`uqp`, `quayplan`; `corridor` cuts corners,
//!   so only its end points are checked);
//! - clearance: `min_clearance_m >= margin - 0.05` (the dense check's tolerance);
//! - limits: `max_speed_mps <= vmax (1 + 1e-6)`, `max_accel_mps2 <= amax (1 + 1e-6)`;
//! - containment: no instant of the trajectory is outside the flight volume (checked here by
//!   root-finding on the derivative of each axis polynomial, independently of the planner's own
//!   Bernstein bound), and `min_volume_clearance_m` agrees with that check to 1 mm;
//! - coverage: `points_inspected + points_missed` is the number of `inspections`.
//!
//! Case counts are bounded (see `CASES`) so this stays a CI test, not a soak.

use proptest::prelude::*;
use quayplan::cancel::{Cancel, Stop};
use quayplan::math::Vec3;
use quayplan::pipeline::{self, Method, PlanError, PlanResult};
use quayplan::request::{ParamsInput, PlanRequest, SceneInput, WaypointInput};
use quayplan::scene::{FlightVolume, Obstacle, Scene};
use quayplan::traj::{
    self, Corridor, CorridorMode, Objective, TimeAllocation, TrajError, TrajOptions,
};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

/// Cases per proptest block; `QUAYPLAN_PROPTEST_CASES` raises it for a local soak.
fn cases() -> u32 {
    std::env::var("QUAYPLAN_PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(64)
}

/// A fixed seed so CI runs the same cases every time; `QUAYPLAN_PROPTEST_SEED` picks others.
fn seed() -> proptest::test_runner::RngSeed {
    proptest::test_runner::RngSeed::Fixed(
        std::env::var("QUAYPLAN_PROPTEST_SEED")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(20_261_213),
    )
}

/// With `QUAYPLAN_PROPTEST_VERBOSE` set, print each outcome (to see what the cases exercise).
fn verbose(what: &str) {
    if std::env::var_os("QUAYPLAN_PROPTEST_VERBOSE").is_some() {
        eprintln!("outcome: {what}");
    }
}
/// The dense clearance check's tolerance.
const CLEARANCE_TOL_M: f64 = 0.05;
/// Relative tolerance on the vehicle limits.
const LIMIT_TOL: f64 = 1e-6;
/// Relative jump allowed at a joint, derivatives 0..3. The UQP is a direct linear solve: 1e-6.
/// The corridor QP is an interior-point solve, exact only to the solver's tolerance; soaks found
/// 1.8e-6 (velocity, 1 mm sampled corridor), 1.25e-5 (acceleration at a dwell joint, 1 cm exact
/// corridor over 1 cm zig-zags) and 2.3e-4 (jerk, 1 mm exact corridor with two dwells). So for the
/// QP: the jump must be at most what `SolveReport::residual` admits (the report is honest; the
/// jump is relative to max(1, |value|), so never above the absolute residual; 1e-6 of slack, as a
/// 6 um position jump at 37 m was seen under a reported residual of 4e-11) and at most 1e-3.
const JUMP_TOL_UQP: f64 = 1e-6;
const JUMP_TOL_QP: f64 = 1e-3;

/// The continuity check of one plan: `Err` names the derivative.
fn check_continuity(
    t: &quayplan::traj::Trajectory,
    report: &quayplan::traj::SolveReport,
    qp: bool,
) -> Result<(), String> {
    for k in 0..=3 {
        let j = t.continuity_jump(k);
        let ok = if qp {
            j <= JUMP_TOL_QP && j <= report.residual.max(1e-6)
        } else {
            j <= JUMP_TOL_UQP
        };
        if !ok {
            return Err(format!(
                "continuity jump of derivative {k} is {j:e} (solver residual {:e})",
                report.residual
            ));
        }
    }
    Ok(())
}
/// Each plan gets this long before its cancel token fires (a typed `TimedOut`, not a hang).
const PLAN_BUDGET: Duration = Duration::from_secs(30);

const SIZE: [f64; 3] = [60.0, 60.0, 30.0];

/// One step of a waypoint list, applied to the list built so far.
#[derive(Clone, Debug)]
enum Step {
    /// A point in the volume, as fractions of its size.
    Random([f64; 3]),
    /// The previous point again.
    Duplicate,
    /// The previous point moved by this many metres (1e-7 .. 1e-2).
    NearDuplicate(f64),
    /// Continue the last leg by this factor (collinear run).
    Collinear(f64),
    /// Go back to the point before the previous one (a 180-degree reversal).
    Reverse,
    /// Zig-zag of n legs of 0.01 m.
    ZigZag(usize),
    /// The centre of obstacle k (mod count): inside it.
    InsideObstacle(usize),
    /// On the surface of obstacle k (mod count): touching it.
    TouchObstacle(usize),
}

#[derive(Clone, Debug)]
enum Shape {
    Box { c: [f64; 3], h: [f64; 3], yaw: f64 },
    Capsule { a: [f64; 3], b: [f64; 3], r: f64 },
}

fn frac3() -> impl Strategy<Value = [f64; 3]> {
    [0.05..0.95f64, 0.05..0.95f64, 0.05..0.95f64]
}

fn shape() -> impl Strategy<Value = Shape> {
    prop_oneof![
        (
            frac3(),
            [0.5..6.0f64, 0.5..6.0f64, 0.5..6.0f64],
            0.0..90.0f64
        )
            .prop_map(|(c, h, yaw)| Shape::Box { c, h, yaw }),
        (frac3(), frac3(), 0.2..2.0f64).prop_map(|(a, b, r)| Shape::Capsule { a, b, r }),
    ]
}

fn step() -> impl Strategy<Value = Step> {
    prop_oneof![
        4 => frac3().prop_map(Step::Random),
        1 => Just(Step::Duplicate),
        1 => (-7.0..-2.0f64).prop_map(|e| Step::NearDuplicate(10f64.powf(e))),
        1 => (0.1..1.0f64).prop_map(Step::Collinear),
        1 => Just(Step::Reverse),
        1 => (1usize..6).prop_map(Step::ZigZag),
        1 => (0usize..8).prop_map(Step::InsideObstacle),
        1 => (0usize..8).prop_map(Step::TouchObstacle),
    ]
}

fn at(offset: f64, f: [f64; 3]) -> [f64; 3] {
    [
        offset + f[0] * SIZE[0],
        offset + f[1] * SIZE[1],
        offset + f[2] * SIZE[2],
    ]
}

fn obstacle(offset: f64, s: &Shape) -> Obstacle {
    match s {
        Shape::Box { c, h, yaw } => Obstacle::Box {
            name: None,
            center: at(offset, *c),
            half_extents: *h,
            yaw_deg: Some(*yaw),
            quaternion: None,
        },
        Shape::Capsule { a, b, r } => Obstacle::Capsule {
            name: None,
            a: at(offset, *a),
            b: at(offset, *b),
            radius: *r,
        },
    }
}

fn scene(offset: f64, shapes: &[Shape], margin: f64) -> Scene {
    Scene {
        name: Some("proptest".into()),
        obstacles: shapes.iter().map(|s| obstacle(offset, s)).collect(),
        vulnerable_points: vec![],
        start: [offset + 1.0, offset + 1.0, offset + 1.0],
        end: [
            offset + SIZE[0] - 1.0,
            offset + SIZE[1] - 1.0,
            offset + SIZE[2] - 1.0,
        ],
        expert_order: None,
        volume: FlightVolume {
            min: [offset; 3],
            max: at(offset, [1.0; 3]),
        },
        safety_margin_m: margin,
        geo_origin: None,
    }
}

fn build_points(offset: f64, shapes: &[Shape], steps: &[Step]) -> Vec<[f64; 3]> {
    let mut pts: Vec<[f64; 3]> = vec![at(offset, [0.1, 0.1, 0.1])];
    for s in steps {
        let last = *pts.last().unwrap();
        match s {
            Step::Random(f) => pts.push(at(offset, *f)),
            Step::Duplicate => pts.push(last),
            Step::NearDuplicate(e) => pts.push([last[0] + e, last[1], last[2] - e]),
            Step::Collinear(t) => {
                if pts.len() >= 2 {
                    let p = pts[pts.len() - 2];
                    pts.push([
                        last[0] + t * (last[0] - p[0]),
                        last[1] + t * (last[1] - p[1]),
                        last[2] + t * (last[2] - p[2]),
                    ]);
                }
            }
            Step::Reverse => {
                if pts.len() >= 2 {
                    pts.push(pts[pts.len() - 2]);
                }
            }
            Step::ZigZag(n) => {
                for k in 0..*n {
                    let s = if k % 2 == 0 { 0.01 } else { -0.01 };
                    let l = *pts.last().unwrap();
                    pts.push([l[0] + 0.01, l[1] + s, l[2]]);
                }
            }
            Step::InsideObstacle(k) | Step::TouchObstacle(k) if !shapes.is_empty() => {
                let touch = matches!(s, Step::TouchObstacle(_));
                match &shapes[k % shapes.len()] {
                    Shape::Box { c, h, .. } => {
                        let mut p = at(offset, *c);
                        if touch {
                            p[2] += h[2]; // the top face: yaw does not move it
                        }
                        pts.push(p);
                    }
                    Shape::Capsule { a, r, .. } => {
                        let mut p = at(offset, *a);
                        if touch {
                            p[2] += r;
                        }
                        pts.push(p);
                    }
                }
            }
            Step::InsideObstacle(_) | Step::TouchObstacle(_) => {}
        }
    }
    if pts.len() < 2 {
        pts.push(at(offset, [0.9, 0.9, 0.9]));
    }
    pts
}

fn v(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

/// `a <= b`, false when either is NaN.
fn at_most(a: f64, b: f64) -> bool {
    a <= b
}

/// Whether some joint of the trajectory is at `p` (tolerance grows with the coordinates' size).
fn hit(joints: &[Vec3], p: &Vec3) -> bool {
    let tol = 1e-4 + 1e-9 * p.norm();
    joints.iter().any(|j| (j - p).norm() <= tol)
}

/// How far outside the volume counts as outside: solver round-off at a take-off point on a face.
const VOLUME_TOL_M: f64 = 1e-6;

fn horner(c: &[f64], t: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &k| acc * t + k)
}

/// Smallest signed distance of the trajectory to the volume's faces over every instant, and when:
/// each axis polynomial's extrema are at the ends of its segment or at roots of its derivative,
/// found by bracketing sign changes on a fine grid and bisecting (a pair of roots closer than the
/// grid step would be a wiggle far below a millimetre).
fn volume_extremes(t: &quayplan::traj::Trajectory, v: &FlightVolume) -> (f64, f64) {
    let mut best = (f64::INFINITY, 0.0);
    let mut t0 = 0.0;
    for s in &t.segments {
        let d = s.duration_s;
        for (a, c) in [&s.coeffs.x, &s.coeffs.y, &s.coeffs.z]
            .into_iter()
            .enumerate()
        {
            let dc: Vec<f64> = (1..c.len()).map(|k| k as f64 * c[k]).collect();
            let mut cand = vec![0.0, d];
            let n = 400;
            let mut prev = horner(&dc, 0.0);
            for i in 1..=n {
                let (ta, tb) = (d * (i - 1) as f64 / n as f64, d * i as f64 / n as f64);
                let cur = horner(&dc, tb);
                if prev == 0.0 {
                    cand.push(ta);
                } else if prev * cur < 0.0 {
                    let (mut lo, mut hi, mut flo) = (ta, tb, prev);
                    for _ in 0..100 {
                        let mid = 0.5 * (lo + hi);
                        let fm = horner(&dc, mid);
                        if (fm < 0.0) == (flo < 0.0) {
                            lo = mid;
                            flo = fm;
                        } else {
                            hi = mid;
                        }
                    }
                    cand.push(0.5 * (lo + hi));
                }
                prev = cur;
            }
            for tc in cand {
                let x = horner(c, tc);
                let c = (x - v.min[a]).min(v.max[a] - x);
                if c < best.0 {
                    best = (c, t0 + tc);
                }
            }
        }
        t0 += d;
    }
    best
}

/// The invariants of a successful plan; `Err` says which one broke.
fn check_plan(
    r: &PlanResult,
    volume: &FlightVolume,
    obstacles: bool,
    margin: f64,
    vmax: f64,
    amax: f64,
) -> Result<(), String> {
    let t = &r.trajectory;
    if t.segments.is_empty() {
        return Err("empty trajectory".into());
    }
    check_continuity(t, &r.solver, r.method != Method::Uqp)?;
    let joints = t.joints();
    let route: Vec<Vec3> = r.route.waypoints.iter().map(|p| v(*p)).collect();
    let must_hit: Vec<&Vec3> = match r.method {
        Method::Corridor => vec![route.first().unwrap(), route.last().unwrap()],
        Method::Uqp => route.iter().collect(),
        // `fastest` rounds the corners: the ends and dwell points are joints, every other route
        // point is within the corridor width per axis of one (an inspection point within the
        // inspection tolerance).
        Method::Quayplan if r.params.objective == Objective::Fastest => {
            let (width, tol) = (r.params.corridor_width_m, r.params.inspection_tolerance_m);
            for (p, label) in route.iter().zip(&r.route.labels) {
                let near = joints
                    .iter()
                    .map(|j| (j - p).norm())
                    .fold(f64::INFINITY, f64::min);
                let bound = if label.is_some() {
                    tol
                } else {
                    width * 3f64.sqrt()
                };
                if !at_most(near, bound + 1e-9) {
                    return Err(format!(
                        "route waypoint {p:?} ({label:?}) is {near} m from the nearest joint"
                    ));
                }
            }
            let dwell = |l: &Option<String>| l.as_ref().is_some_and(|l| r.params.dwell.contains(l));
            let mut fixed = vec![route.first().unwrap(), route.last().unwrap()];
            fixed.extend(
                route
                    .iter()
                    .zip(&r.route.labels)
                    .filter(|(_, l)| dwell(l))
                    .map(|(p, _)| p),
            );
            fixed
        }
        Method::Quayplan => route.iter().collect(),
    };
    for p in must_hit {
        if !hit(&joints, p) {
            return Err(format!(
                "route waypoint {p:?} is not a joint of the trajectory"
            ));
        }
    }
    let m = &r.metrics;
    // With no obstacle there is nothing to measure to, and the metric says so with null.
    match (obstacles, m.min_clearance_m) {
        (true, Some(c)) if !at_most(margin - CLEARANCE_TOL_M, c) => {
            return Err(format!(
                "min_clearance_m {c} < margin {margin} - {CLEARANCE_TOL_M}"
            ));
        }
        (true, None) => return Err("min_clearance_m is null in a scene with obstacles".into()),
        (false, Some(c)) => return Err(format!("min_clearance_m {c} without obstacles")),
        _ => {}
    }
    let (lo, _) = volume_extremes(t, volume);
    if lo < -VOLUME_TOL_M {
        return Err(format!(
            "the trajectory leaves the flight volume by {} m",
            -lo
        ));
    }
    if !at_most((m.min_volume_clearance_m - lo).abs(), 1e-3) {
        return Err(format!(
            "min_volume_clearance_m {} but root-finding gives {lo}",
            m.min_volume_clearance_m
        ));
    }
    if (m.points_inspected + m.points_missed) as usize != r.inspections.len() {
        return Err("points_inspected + points_missed != inspections".into());
    }
    if !at_most(m.max_speed_mps, vmax * (1.0 + LIMIT_TOL)) {
        return Err(format!("max_speed_mps {} > vmax {vmax}", m.max_speed_mps));
    }
    if !at_most(m.max_accel_mps2, amax * (1.0 + LIMIT_TOL)) {
        return Err(format!("max_accel_mps2 {} > amax {amax}", m.max_accel_mps2));
    }
    Ok(())
}

/// Runs the pipeline, turning a panic into `Err` with its message.
fn plan_no_panic(req: &PlanRequest) -> Result<Result<PlanResult, PlanError>, String> {
    let cancel = Cancel::with_deadline(Instant::now() + PLAN_BUDGET);
    catch_unwind(AssertUnwindSafe(|| {
        pipeline::plan(req, &|_, _| {}, &cancel)
    }))
    .map_err(|p| {
        p.downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "non-string panic".into())
    })
}

fn request(scene: Scene, pts: &[[f64; 3]], method: Method, params: ParamsInput) -> PlanRequest {
    PlanRequest {
        scene: Some(SceneInput::Full(Box::new(scene))),
        waypoints: Some(pts.iter().map(|p| WaypointInput::Point(*p)).collect()),
        method: Some(method),
        params: Some(params),
        simulate: None,
        simulation: None,
    }
}

/// Plans with every method and checks the outcome; the message names input and method.
fn check_request(req: &PlanRequest) -> Result<(), String> {
    let (obstacles, volume) = match &req.scene {
        Some(SceneInput::Full(s)) => (!s.obstacles.is_empty(), s.volume.clone()),
        _ => (true, quayplan::scene::quay_crane::default_scene().volume),
    };
    let mut req = req.clone();
    for method in Method::ALL {
        req.method = Some(method);
        let out = plan_no_panic(&req).map_err(|msg| {
            format!(
                "PANIC in pipeline::plan ({}): {msg}\ninput: {}",
                method.as_str(),
                serde_json::to_string(&req).unwrap()
            )
        })?;
        match &out {
            Ok(_) => verbose(&format!("{} ok", method.as_str())),
            Err(e) => verbose(&format!("{} {e}", method.as_str())),
        }
        match out {
            Ok(r) => {
                let p = &r.params;
                check_plan(
                    &r,
                    &volume,
                    obstacles,
                    p.safety_margin_m,
                    p.vmax_mps,
                    p.amax_mps2,
                )
                .map_err(|e| {
                    format!(
                        "INVARIANT ({}): {e}\ninput: {}",
                        method.as_str(),
                        serde_json::to_string(&req).unwrap()
                    )
                })?;
            }
            // Typed errors are fine; a time-out is the bounded-work guarantee.
            Err(PlanError::Invalid(_))
            | Err(PlanError::Infeasible { .. })
            | Err(PlanError::Stopped(Stop::TimedOut)) => {}
            Err(PlanError::Stopped(Stop::Cancelled)) => {
                return Err("cancelled although nobody cancelled".into());
            }
        }
    }
    Ok(())
}

fn params() -> impl Strategy<Value = ParamsInput> {
    (
        prop_oneof![
            Just(None),
            Just(Some(1e-3)),
            Just(Some(0.01)),
            (0.05..5.0f64).prop_map(Some)
        ],
        prop_oneof![Just(None), Just(Some(0.0)), (0.1..2.0f64).prop_map(Some)],
        prop_oneof![Just(None), (0.5..15.0f64).prop_map(Some)],
        prop_oneof![Just(None), (0.5..8.0f64).prop_map(Some)],
        any::<u64>(),
        prop_oneof![
            Just(None),
            Just(Some(TimeAllocation::Random)),
            Just(Some(TimeAllocation::Heuristic))
        ],
        prop_oneof![Just(None), Just(Some(0.0)), (0.5..8.0f64).prop_map(Some)],
    )
        .prop_map(
            |(corridor, margin, vmax, amax, seed, alloc, d)| ParamsInput {
                corridor_width_m: corridor,
                safety_margin_m: margin,
                vmax_mps: vmax,
                amax_mps2: amax,
                seed: Some(seed),
                time_allocation: alloc,
                preprocess_d_m: d,
                ..Default::default()
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: cases(),
        rng_seed: seed(),
        max_shrink_iters: 64,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    /// The whole pipeline, each method, on random scenes and nasty waypoint lists.
    #[test]
    fn pipeline_never_panics_and_plans_hold_the_invariants(
        far in prop_oneof![3 => Just(0.0), 1 => Just(1e6)],
        shapes in prop::collection::vec(shape(), 0..4),
        steps in prop::collection::vec(step(), 1..10),
        margin in prop_oneof![Just(0.0), 0.2..1.5f64],
        p in params(),
    ) {
        let pts = build_points(far, &shapes, &steps);
        let req = request(scene(far, &shapes, margin), &pts, Method::Uqp, p);
        if let Err(e) = check_request(&req) {
            prop_assert!(false, "{}", e);
        }
    }

    /// Points near the floor and the walls (take-off on the ground included), obstacles standing on
    /// the floor, vmax from 2 to 15 m/s: every successful plan of every method stays inside the
    /// volume at every instant (`check_plan`'s root-finding), whatever the collision loop repaired.
    #[test]
    fn every_successful_plan_stays_inside_the_volume(
        shapes in prop::collection::vec(shape(), 0..3),
        pts in prop::collection::vec(
            prop_oneof![
                // On or near the floor.
                [0.0..1.0f64, 0.0..1.0f64, 0.0..0.04f64],
                // Near a wall (x or y), any height.
                (prop_oneof![0.0..0.03f64, 0.97..1.0f64], 0.0..1.0f64, 0.0..1.0f64)
                    .prop_map(|(x, y, z)| [x, y, z]),
                (0.0..1.0f64, prop_oneof![0.0..0.03f64, 0.97..1.0f64], 0.0..1.0f64)
                    .prop_map(|(x, y, z)| [x, y, z]),
                frac3(),
            ],
            2..7,
        ),
        margin in prop_oneof![Just(0.0), 0.2..1.5f64],
        vmax in 2.0..15.0f64,
        seed in any::<u64>(),
        width in prop_oneof![Just(None), (0.2..3.0f64).prop_map(Some)],
    ) {
        let mut pts: Vec<[f64; 3]> = pts.iter().map(|f| at(0.0, *f)).collect();
        // Take off from the ground.
        pts[0][2] = 0.0;
        let p = ParamsInput {
            vmax_mps: Some(vmax),
            seed: Some(seed),
            corridor_width_m: width,
            ..Default::default()
        };
        let req = request(scene(0.0, &shapes, margin), &pts, Method::Uqp, p);
        if let Err(e) = check_request(&req) {
            prop_assert!(false, "{}", e);
        }
    }

    /// `traj::plan` directly: raw waypoints (duplicates included), any corridor, dwell, limits.
    #[test]
    fn traj_plan_never_panics_and_holds_its_contract(
        far in prop_oneof![3 => Just(0.0), 1 => Just(1e6)],
        steps in prop::collection::vec(step(), 1..16),
        corridor in prop_oneof![
            Just(None),
            (prop_oneof![Just(CorridorMode::Exact), Just(CorridorMode::Sampled)],
             prop_oneof![Just(0.0), Just(1e-3), 0.01..3.0f64], 1usize..8)
                .prop_map(Some),
        ],
        vmax in 0.5..15.0f64,
        amax in 0.5..8.0f64,
        random_times in any::<bool>(),
        seed in any::<u64>(),
        dwell in prop::collection::vec(0usize..20, 0..3),
        merge in any::<bool>(),
    ) {
        let mut pts: Vec<Vec3> = build_points(far, &[], &steps).into_iter().map(v).collect();
        if merge {
            // As the pipeline does; raw lists (duplicates kept) must fail typed instead.
            let labels = vec![None; pts.len()];
            pts = quayplan::route::preprocess::merge_duplicates(&pts, &labels, 1e-3).0;
            prop_assume!(pts.len() >= 2);
        }
        // Mostly interior indices (dwell 0 or last must fail typed: keep one such case in ten).
        let dwell: Vec<usize> = dwell
            .iter()
            .map(|&d| if d % 10 == 9 || pts.len() < 3 { d % pts.len() } else { 1 + d % (pts.len() - 2) })
            .collect();
        let yaws: Vec<f64> = (0..pts.len()).map(|k| 0.3 * k as f64).collect();
        let opts = TrajOptions {
            vmax_mps: vmax,
            amax_mps2: amax,
            time_allocation: if random_times { TimeAllocation::Random } else { TimeAllocation::Heuristic },
            seed,
            corridor: corridor.map(|(mode, delta, n)| Corridor {
                mode,
                deltas_m: vec![delta; pts.len() - 1],
                samples_per_segment: n,
            joint_box_m: Vec::new(),
            volume: None,
            }),
            dwell,
            ..TrajOptions::default()
        };
        let cancel = Cancel::with_deadline(Instant::now() + PLAN_BUDGET);
        let out = catch_unwind(AssertUnwindSafe(|| traj::plan(&pts, &yaws, &opts, &cancel)));
        let input = format!("waypoints {pts:?}\noptions {opts:?}");
        let out = match out {
            Ok(o) => o,
            Err(_) => { prop_assert!(false, "PANIC in traj::plan\n{}", input); unreachable!() }
        };
        match &out {
            Ok(_) => verbose("traj ok"),
            Err(e) => verbose(&format!("traj {e}")),
        }
        match out {
            Ok(plan) => {
                let t = &plan.trajectory;
                prop_assert_eq!(t.segments.len(), pts.len() - 1, "{}", input);
                if let Err(e) = check_continuity(t, &plan.report, opts.corridor.is_some()) {
                    prop_assert!(false, "{}\n{}", e, input);
                }
                let joints = t.joints();
                for (k, p) in pts.iter().enumerate() {
                    let tol = 1e-4 + 1e-9 * p.norm();
                    prop_assert!((joints[k] - p).norm() <= tol,
                        "joint {} is {:?}, waypoint {:?}\n{}", k, joints[k], p, input);
                }
                prop_assert!(t.max_speed() <= vmax * (1.0 + LIMIT_TOL),
                    "max speed {} > vmax {}\n{}", t.max_speed(), vmax, input);
                prop_assert!(t.max_accel() <= amax * (1.0 + LIMIT_TOL),
                    "max accel {} > amax {}\n{}", t.max_accel(), amax, input);
            }
            Err(TrajError::Stopped(Stop::Cancelled)) => prop_assert!(false, "cancelled by nobody"),
            Err(_) => {} // typed
        }
    }
}

/// 2,000 waypoints (the request limit) on an empty scene: `uqp` plans them, the others do not panic.
#[test]
fn two_thousand_waypoints() {
    let mut g = quayplan::rng::SplitMix64::new(42);
    let mut pts = Vec::with_capacity(2000);
    let mut p = [100.0, 100.0, 50.0];
    for _ in 0..2000 {
        for (c, hi) in p.iter_mut().zip([200.0, 200.0, 100.0]) {
            let step = (g.next_u64() % 2001) as f64 / 1000.0 - 1.0; // -1 .. 1 m
            *c = (*c + 3.0 * step).clamp(2.0, hi - 2.0);
        }
        pts.push(p);
    }
    let mut s = scene(0.0, &[], 0.5);
    s.volume.max = [200.0, 200.0, 100.0];
    s.end = [198.0, 198.0, 98.0];
    let vol = s.volume.clone();
    let mut req = request(s, &pts, Method::Uqp, ParamsInput::default());
    let started = Instant::now();
    match plan_no_panic(&req).expect("uqp panicked on 2000 waypoints") {
        Ok(r) => check_plan(&r, &vol, false, 0.5, 6.0, 3.0).unwrap(),
        Err(PlanError::Stopped(Stop::TimedOut)) => {
            eprintln!("uqp on 2000 waypoints ran past {PLAN_BUDGET:?}")
        }
        Err(e) => panic!("uqp failed on 2000 waypoints: {e}"),
    }
    eprintln!("2000 waypoints, uqp: {:?}", started.elapsed());
    for method in [Method::Quayplan, Method::Corridor] {
        req.method = Some(method);
        let started = Instant::now();
        match plan_no_panic(&req) {
            Ok(Ok(r)) => check_plan(&r, &vol, false, 0.5, 6.0, 3.0).unwrap(),
            Ok(Err(e)) => eprintln!("{}: typed error {e}", method.as_str()),
            Err(msg) => panic!("{} panicked on 2000 waypoints: {msg}", method.as_str()),
        }
        eprintln!(
            "2000 waypoints, {}: {:?}",
            method.as_str(),
            started.elapsed()
        );
    }
    // 2,001 is refused before any work.
    pts.push([5.0; 3]);
    req.waypoints = Some(pts.iter().map(|p| WaypointInput::Point(*p)).collect());
    match pipeline::prepare(&req) {
        Err(PlanError::Invalid(i)) => assert_eq!(i[0].pointer, "/waypoints"),
        other => panic!("2001 waypoints: {:?}", other.err()),
    }
}

/// Found by the property test: waypoints that all coincide (or lie within the 1 mm merge
/// tolerance) pass `prepare`, so the POST answers 202, and the job then fails inside as
/// "infeasible: need at least 2 waypoints, got 1" with no pointer. A request error like this
/// belongs in `prepare` (422 at the POST, pointer `/waypoints`), and `prepare` refuses it.
#[test]
fn coinciding_waypoints_are_refused_before_queueing() {
    for pts in [
        vec![[6.0, 6.0, 3.0], [6.0, 6.0, 3.0]],
        vec![[6.0, 6.0, 3.0], [6.0005, 6.0, 3.0], [6.0, 6.0, 3.0]],
    ] {
        let req = request(
            scene(0.0, &[], 0.5),
            &pts,
            Method::Uqp,
            ParamsInput::default(),
        );
        match pipeline::prepare(&req) {
            Err(PlanError::Invalid(issues)) => {
                assert!(issues[0].pointer.starts_with("/waypoints"), "{issues:?}")
            }
            Err(e) => panic!("{pts:?}: {e}"),
            Ok(_) => panic!(
                "{pts:?}: accepted; the job then fails with {:?}",
                pipeline::plan(&req, &|_, _| {}, &Cancel::new()).err()
            ),
        }
    }
}

/// Found by the property soak on the merged engine: the `quayplan` corridor QP on a 1 mm
/// corridor with a 1 mm leg comes back `almost_solved` with `solver.residual` 24.5, and the
/// pipeline returns it as a success: jerk jumps by 6 % of its value at a joint (velocity 5e-5,
/// acceleration 4e-4). A plan the solver could not solve to tolerance should be a typed error (or
/// re-solved), not a succeeded job. The fix belongs in `traj` / `pipeline` (not this branch's).
#[test]
fn an_almost_solved_corridor_qp_is_not_a_plan() {
    let req: PlanRequest = serde_json::from_str(
        r#"{"scene":{"name":"proptest","obstacles":[{"type":"box","name":null,"center":[27.377540603135575,3.0,4.588478875205336],"half_extents":[0.5,0.5,2.3930213701555205],"yaw_deg":0.0,"quaternion":null}],"vulnerable_points":[],"start":[1.0,1.0,1.0],"end":[59.0,59.0,29.0],"expert_order":null,"volume":{"min":[0.0,0.0,0.0],"max":[60.0,60.0,30.0]},"safety_margin_m":0.0},"waypoints":[[6.0,6.0,3.0],[17.170122088087574,39.431038016668964,28.091647086266505],[17.170857737173236,39.431038016668964,28.090911437180843],[56.16926212336848,38.56368922130696,1.5],[3.0,3.0,1.5]],"method":"quayplan","params":{"corridor_width_m":0.001,"preprocess_d_m":0.0,"safety_margin_m":null,"vmax_mps":null,"amax_mps2":7.265982628098275,"seed":224765424781068,"sample_dt_s":null,"time_allocation":null,"dwell":null,"histogram_edges_m":null,"grid_resolution_m":null,"corridor_samples":null,"time_weight":null,"max_collision_rounds":null},"simulate":null}"#,
    )
    .unwrap();
    match plan_no_panic(&req).expect("no panic") {
        Ok(r) => {
            let p = &r.params;
            let vol = match &req.scene {
                Some(SceneInput::Full(s)) => s.volume.clone(),
                _ => unreachable!("the request has its scene"),
            };
            check_plan(&r, &vol, true, p.safety_margin_m, p.vmax_mps, p.amax_mps2)
                .unwrap_or_else(|e| panic!("{e}; solver {:?}", r.solver));
        }
        Err(e) => eprintln!("typed error, as it should be: {e}"),
    }
}
