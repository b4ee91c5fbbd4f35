#![allow(clippy::needless_range_loop)] // index-heavy checks read best with indices

use super::qp::CACHED;
use super::*;
use crate::math::Vec3;
use crate::traj::basis::basis;
use crate::traj::bernstein::power_to_bernstein;
use crate::traj::error::TrajError;
use crate::traj::minsnap::{self, tests::random_case, unit_coeffs};
use crate::traj::poly::{NCOEF, Trajectory};
use crate::traj::types::{Boundary, Corridor, CorridorMode, Solver};

fn corridor(mode: CorridorMode, m: usize, delta: f64) -> Corridor {
    Corridor {
        mode,
        deltas_m: vec![delta; m],
        samples_per_segment: 6,
        joint_box_m: Vec::new(),
        volume: None,
    }
}

/// Largest perpendicular offset (inf-norm) and distance to the leg over `n` samples per segment.
fn deviation(tr: &Trajectory, w: &[Vec3], leg: usize, n: usize) -> (f64, f64) {
    let s = &tr.segments[leg];
    let (r0, r1) = (w[leg], w[leg + 1]);
    let t = (r1 - r0).normalize();
    let (mut dinf, mut dist) = (0.0f64, 0.0f64);
    for k in 0..=n {
        let p = s.eval(s.duration_s * k as f64 / n as f64, 0);
        let rel = p - r0;
        dinf = dinf.max((rel - t * rel.dot(&t)).amax());
        dist = dist.max(crate::math::point_segment_distance(&p, &r0, &r1).0);
    }
    (dinf, dist)
}

#[test]
fn the_cached_solver_answers_bit_for_bit_like_a_fresh_one() {
    // Same pattern, new data (the re-timing rounds), a different pattern in between: every
    // answer must be the one a fresh solver gives, whatever this thread solved before.
    let (w, t) = random_case(10, 23);
    let c = corridor(CorridorMode::Exact, 10, 1.0);
    let t2: Vec<f64> = t
        .iter()
        .enumerate()
        .map(|(i, x)| x * (1.0 + 0.05 * (i % 3) as f64))
        .collect();
    let (w3, t3) = random_case(6, 24);
    let c3 = corridor(CorridorMode::Exact, 6, 1.0);
    let fresh = |w: &[Vec3], t: &[f64], c: &Corridor| {
        CACHED.with(|s| *s.borrow_mut() = None);
        solve(&CorridorProblem::new(w, t, &Boundary::default(), &[], c).with_weights(SNAP)).unwrap()
    };
    let (a, b, d) = (fresh(&w, &t, &c), fresh(&w, &t2, &c), fresh(&w3, &t3, &c3));
    CACHED.with(|s| *s.borrow_mut() = None);
    let run = |w: &[Vec3], t: &[f64], c: &Corridor| {
        solve(&CorridorProblem::new(w, t, &Boundary::default(), &[], c).with_weights(SNAP)).unwrap()
    };
    assert_eq!(run(&w, &t, &c), a);
    assert_eq!(run(&w, &t2, &c), b);
    assert_eq!(run(&w3, &t3, &c3), d);
    assert_eq!(run(&w, &t2, &c), b);
    assert_eq!(run(&w, &t, &c), a);
    assert_ne!(a.trajectory, b.trajectory);
}

/// Twelve sharp random legs at fixed durations, and a 1 m exact corridor (feasible there).
fn twelve_legs() -> (Vec<Vec3>, Vec<f64>, Corridor, f64) {
    let (w, t) = random_case(12, 21);
    let delta = 1.0;
    (w, t, corridor(CorridorMode::Exact, 12, delta), delta)
}

/// Every leg within `delta` of its straight line (sampled densely), orders 0..3 continuous.
fn assert_within(tr: &Trajectory, w: &[Vec3], delta: f64) {
    for leg in 0..w.len() - 1 {
        let (dinf, _) = deviation(tr, w, leg, 600);
        assert!(dinf <= delta + 1e-6, "leg {leg}: {dinf}");
    }
    for k in 0..=3 {
        assert!(tr.continuity_jump(k) < 1e-6, "order {k}");
    }
}

#[test]
fn a_coarse_gap_keeps_every_constraint_and_switching_gaps_keeps_the_bits() {
    // Gap::Coarse may stop further from the optimum, never outside the corridor; and a solve
    // at one gap after the thread's solver ran at the other is the fresh solve at that gap.
    let (w, t, c, delta) = twelve_legs();
    let b = Boundary::default();
    let at = |gap: Gap| {
        solve_screened(
            &CorridorProblem::new(&w, &t, &b, &[], &c)
                .with_weights(SNAP)
                .with_gap(gap),
            None,
        )
        .map(|r| r.0)
    };
    CACHED.with(|s| *s.borrow_mut() = None);
    let coarse = at(Gap::Coarse).unwrap();
    CACHED.with(|s| *s.borrow_mut() = None);
    let fine = at(Gap::Fine).unwrap();
    assert!(coarse.report.iterations < fine.report.iterations);
    assert_ne!(coarse.trajectory, fine.trajectory);
    for plan in [&coarse, &fine] {
        assert_within(&plan.trajectory, &w, delta);
    }
    // The gap is on the objective divided by the UQP cost (which is below either answer's),
    // so the coarse answer's snap cost is within about 1e-3 of the fine one's.
    let (jc, jf) = (coarse.report.cost, fine.report.cost);
    assert!(jf <= jc * (1.0 + 1e-9), "fine {jf} coarse {jc}");
    assert!(jc <= jf * (1.0 + 2e-3), "fine {jf} coarse {jc}");
    // Cached solver, alternating gaps: the same bits as the fresh solves.
    assert_eq!(at(Gap::Coarse).unwrap(), coarse);
    assert_eq!(at(Gap::Fine).unwrap(), fine);
    assert_eq!(at(Gap::Coarse).unwrap(), coarse);
}

#[test]
fn a_screened_solve_is_the_whole_qp_or_falls_back_to_it() {
    let (w, t, c, delta) = twelve_legs();
    let b = Boundary::default();
    let at = |t: &[f64], prev: Option<&Slack>| {
        solve_screened(
            &CorridorProblem::new(&w, t, &b, &[], &c)
                .with_weights(SNAP)
                .with_gap(Gap::Coarse),
            prev,
        )
        .unwrap()
    };
    let (first, slack) = at(&t, None);
    // Without a previous slack: the whole QP, and its slack (some rows active, none violated).
    assert_eq!(first.report.qp_rows_screened_out, 0);
    assert_eq!(first.report.qp_rows, slack.0.len());
    assert!(slack.0.iter().all(|s| *s >= -1e-7));
    assert!(slack.0.iter().any(|s| *s < 1e-4));
    assert!(
        slack
            .0
            .iter()
            .filter(|s| **s >= SCREEN_SHARE * delta)
            .count()
            > slack.0.len() / 2
    );
    // Other durations, screened by that slack: the same optimum as the whole QP there.
    let t2: Vec<f64> = t
        .iter()
        .enumerate()
        .map(|(i, x)| x * (1.0 + 0.01 * (i % 3) as f64))
        .collect();
    let (whole2, _) = at(&t2, None);
    let (screened, slack2) = at(&t2, Some(&slack));
    assert_eq!(slack2.0.len(), slack.0.len());
    assert!(slack2.0.iter().all(|s| *s >= -1e-7));
    let (js, jw) = (screened.report.cost, whole2.report.cost);
    assert!((js - jw).abs() <= 2e-3 * jw, "screened {js} whole {jw}");
    let r = &screened.report;
    assert!(r.qp_rows_screened_out > 0 && r.qp_rows_screened_out < r.qp_rows);
    assert_eq!(whole2.report.qp_rows_screened_out, 0);
    assert_within(&screened.trajectory, &w, delta);
    // A slack that leaves every row out: the answer breaks the corridor, the check catches
    // it and the whole QP is solved instead (bit for bit).
    let none = Slack(vec![1.0; slack.0.len()]);
    let (fallback, _) = at(&t2, Some(&none));
    assert_eq!(fallback, whole2);
    assert_eq!(fallback.report.qp_rows, r.qp_rows);
    // A slack of another problem's size is not used.
    let (other, _) = at(&t2, Some(&Slack(vec![0.0; 3])));
    assert_eq!(other, whole2);
}

#[test]
fn exact_mode_bounds_every_instant() {
    let (w, t) = random_case(12, 21);
    // Sharp random turns at fixed durations: 1 m is feasible here, 0.5 m is not (C4 joints).
    let delta = 1.0;
    let c = corridor(CorridorMode::Exact, 12, delta);
    let plan = solve(&CorridorProblem::new(
        &w,
        &t,
        &Boundary::default(),
        &[4],
        &c,
    ))
    .unwrap();
    let tr = &plan.trajectory;
    for leg in 0..12 {
        let (dinf, dist) = deviation(tr, &w, leg, 600);
        assert!(dinf <= delta + 1e-6, "leg {leg}: {dinf}");
        assert!(dist <= 2.0 * delta + 1e-6, "leg {leg}: {dist}");
    }
    // Snap may jump at the dwell joint (the vehicle stops there): check orders 0..3 everywhere and
    // 4 away from it.
    for k in 0..=3 {
        assert!(
            tr.continuity_jump(k) < 1e-6,
            "order {k}: {}",
            tr.continuity_jump(k)
        );
    }
    let orders = continuity_orders(&w, &[4], Some(&c));
    assert_eq!(orders[4], 3);
    for (j, pair) in tr.segments.windows(2).enumerate() {
        if orders[j + 1] == 4 {
            let (a, b) = (pair[0].eval(pair[0].duration_s, 4), pair[1].eval(0.0, 4));
            assert!((a - b).norm() < 1e-6 * a.norm().max(1.0), "joint {}", j + 1);
        }
    }
    for (p, q) in tr.joints().iter().zip(&w) {
        assert!((p - q).norm() < 1e-9);
    }
    assert!(plan.report.residual < 1e-6, "{:?}", plan.report);
    assert_eq!(plan.report.mode, "exact");
    assert!(plan.report.iterations > 0);
    let uqp = minsnap::solve(&w, &t, &Boundary::default(), &[4], Solver::Banded).unwrap();
    assert!(plan.report.cost >= uqp.cost * (1.0 - 1e-6));
    // The dwell joint is at rest.
    for k in 1..=3 {
        assert!(tr.segments[4].eval(0.0, k).norm() < 1e-6);
    }
}

#[test]
fn one_segment_is_the_closed_form_in_both_modes() {
    let (a, b) = (Vec3::new(1.0, 2.0, 3.0), Vec3::new(9.0, -4.0, 5.0));
    let t = 3.0;
    for mode in [CorridorMode::Exact, CorridorMode::Sampled] {
        let plan = solve(&CorridorProblem::new(
            &[a, b],
            &[t],
            &Boundary::default(),
            &[],
            &corridor(mode, 1, 0.05),
        ))
        .unwrap();
        let s = &plan.trajectory.segments[0];
        for i in 0..=10 {
            let tau = i as f64 / 10.0;
            let shape =
                35.0 * tau.powi(4) - 84.0 * tau.powi(5) + 70.0 * tau.powi(6) - 20.0 * tau.powi(7);
            assert!((s.eval(tau * t, 0) - (a + (b - a) * shape)).norm() < 1e-9);
        }
    }
}

#[test]
fn sampled_mode_bounds_the_samples() {
    let (w, t) = random_case(10, 22);
    let delta = 0.4;
    let c = corridor(CorridorMode::Sampled, 10, delta);
    let plan = solve(&CorridorProblem::new(&w, &t, &Boundary::default(), &[], &c)).unwrap();
    assert_eq!(plan.report.mode, "sampled");
    assert!(plan.report.residual < 1e-6, "{:?}", plan.report);
    for k in 0..=4 {
        assert!(plan.trajectory.continuity_jump(k) < 1e-6);
    }
}

#[test]
fn a_wide_corridor_is_the_uqp() {
    let (w, t) = random_case(8, 23);
    let uqp = minsnap::solve(&w, &t, &Boundary::default(), &[], Solver::Banded).unwrap();
    for mode in [CorridorMode::Exact, CorridorMode::Sampled] {
        let plan = solve(&CorridorProblem::new(
            &w,
            &t,
            &Boundary::default(),
            &[],
            &corridor(mode, 8, 1e4),
        ))
        .unwrap();
        let rel = (plan.report.cost - uqp.cost).abs() / uqp.cost;
        assert!(rel < 1e-5, "{mode:?}: {} vs {}", plan.report.cost, uqp.cost);
    }
}

/// integral |p^(r)|^2 dt of a trajectory, from its control values.
fn order_cost(tr: &Trajectory, r: usize) -> f64 {
    let q = &basis().qb_order[r];
    tr.segments
        .iter()
        .map(|s| {
            [&s.coeffs.x, &s.coeffs.y, &s.coeffs.z]
                .iter()
                .map(|c| {
                    let b = power_to_bernstein(&unit_coeffs(c, s.duration_s));
                    let quad: f64 = (0..NCOEF)
                        .map(|i| (0..NCOEF).map(|j| b[i] * q[i][j] * b[j]).sum::<f64>())
                        .sum();
                    quad * s.duration_s.powi(1 - 2 * r as i32)
                })
                .sum::<f64>()
        })
        .sum()
}

#[test]
fn weighted_objectives_minimise_their_own_cost_under_the_same_constraints() {
    let (w, t) = random_case(10, 25);
    let c = corridor(CorridorMode::Exact, 10, 1.0);
    let b = Boundary::default();
    let snap = solve(&CorridorProblem::new(&w, &t, &b, &[3], &c)).unwrap();
    let jerk =
        solve(&CorridorProblem::new(&w, &t, &b, &[3], &c).with_weights([0.0, 0.0, 0.0, 1.0, 0.0]))
            .unwrap();
    // Each is (to solver tolerance) the minimiser of its own objective over the same set.
    assert!(order_cost(&jerk.trajectory, 3) < order_cost(&snap.trajectory, 3));
    assert!(order_cost(&snap.trajectory, 4) < order_cost(&jerk.trajectory, 4));
    assert!(jerk.report.residual < 1e-6, "{:?}", jerk.report);
    for k in 0..=3 {
        assert!(jerk.trajectory.continuity_jump(k) < 1e-6, "order {k}");
    }
    for leg in 0..10 {
        assert!(deviation(&jerk.trajectory, &w, leg, 400).0 <= 1.0 + 1e-6);
    }
    // The report's cost is the snap cost whatever the objective.
    assert!(
        (jerk.report.cost - minsnap::snap_cost(&jerk.trajectory)).abs() <= 1e-9 * jerk.report.cost
    );
    // Bad weights are a typed error.
    for bad in [
        [0.0; 5],
        [0.0, 0.0, -1.0, 1.0, 0.0],
        [f64::NAN, 0.0, 0.0, 1.0, 0.0],
    ] {
        assert!(matches!(
            solve(&CorridorProblem::new(&w, &t, &b, &[3], &c).with_weights(bad)),
            Err(TrajError::BadParameter { .. })
        ));
    }
}

#[test]
fn infeasible_and_bad_inputs_are_typed() {
    let (w, t) = random_case(4, 24);
    let b = Boundary::default();
    let mut c = corridor(CorridorMode::Exact, 4, 0.5);
    c.deltas_m[2] = 0.0;
    assert!(matches!(
        solve(&CorridorProblem::new(&w, &t, &b, &[], &c)),
        Err(TrajError::CorridorInfeasible { .. })
    ));
    c.deltas_m[2] = f64::NAN;
    assert!(matches!(
        solve(&CorridorProblem::new(&w, &t, &b, &[], &c)),
        Err(TrajError::BadParameter { .. })
    ));
    c.deltas_m.pop();
    assert!(matches!(
        solve(&CorridorProblem::new(&w, &t, &b, &[], &c)),
        Err(TrajError::LengthMismatch { .. })
    ));
    let mut s = corridor(CorridorMode::Sampled, 4, 0.5);
    s.samples_per_segment = 0;
    assert!(matches!(
        solve(&CorridorProblem::new(&w, &t, &b, &[], &s)),
        Err(TrajError::BadParameter { .. })
    ));
    // A start velocity across the first leg cannot stay inside a 1 cm corridor.
    let leg = (w[1] - w[0]).normalize();
    let across = leg.cross(&Vec3::z()).normalize() * 50.0;
    let fast = Boundary {
        start_vel: across,
        ..Default::default()
    };
    let c = corridor(CorridorMode::Exact, 4, 0.01);
    assert!(matches!(
        solve(&CorridorProblem::new(&w, &t, &fast, &[], &c)),
        Err(TrajError::CorridorInfeasible { .. })
    ));
    let mut dup = w.clone();
    dup[2] = dup[1];
    assert!(matches!(
        solve(&CorridorProblem::new(&dup, &t, &b, &[], &c)),
        Err(TrajError::ShortLeg { index: 1, .. })
    ));
}

#[test]
fn free_corners_move_inside_their_box_and_both_tubes_and_lower_the_cost() {
    // A square turn and a climb: each corner may move 0.3 m per axis, the 0.5 m tubes hold.
    let w = vec![
        Vec3::new(0.0, 0.0, 10.0),
        Vec3::new(20.0, 0.0, 10.0),
        Vec3::new(20.0, 15.0, 10.0),
        Vec3::new(32.0, 15.0, 16.0),
    ];
    let t = vec![5.0, 4.0, 4.5];
    let fixed = corridor(CorridorMode::Exact, 3, 0.5);
    let free = Corridor {
        joint_box_m: vec![0.0, 0.3, 0.3, 0.0],
        ..fixed.clone()
    };
    let weights = [0.0, 0.0, 0.5, 1.0, 0.0];
    let b = Boundary::default();
    let pf = solve(&CorridorProblem::new(&w, &t, &b, &[], &fixed).with_weights(weights)).unwrap();
    let pm = solve(&CorridorProblem::new(&w, &t, &b, &[], &free).with_weights(weights)).unwrap();
    let joints = pm.trajectory.joints();
    // The ends stay; both corners moved, inside their boxes.
    assert!((joints[0] - w[0]).norm() < 1e-9 && (joints[3] - w[3]).norm() < 1e-9);
    for j in [1, 2] {
        let d = joints[j] - w[j];
        assert!(d.norm() > 1e-3, "corner {j} did not move: {d:?}");
        assert!(d.amax() <= 0.3 + 1e-7, "corner {j}: {d:?}");
    }
    // Still one continuous trajectory through its own joints, every leg in its tube for every
    // t (control points, `residual`), and sampled too.
    for k in 0..=3 {
        assert!(pm.trajectory.continuity_jump(k) < 1e-6, "order {k}");
    }
    assert!(residual(&pm.trajectory, &w, &b, &[], Some(&free)) < 1e-6);
    for leg in 0..3 {
        let (dinf, _) = deviation(&pm.trajectory, &w, leg, 600);
        assert!(dinf <= 0.5 + 1e-6, "leg {leg}: {dinf}");
    }
    // The fixed problem's answer is feasible for the free one, so the free optimum costs no
    // more (jerk plus half acceleration, the objective solved).
    let cost = |tr: &Trajectory| order_cost(tr, 3) + 0.5 * order_cost(tr, 2);
    assert!(cost(&pm.trajectory) <= cost(&pf.trajectory) * (1.0 + 1e-6));
    // The fixed-corner residual of the moved plan names the move; with kinematic cones the
    // joints stay on their waypoints.
    assert!(residual(&pm.trajectory, &w, &b, &[], Some(&fixed)) > 1e-3);
    let limits = Limits {
        vmax_mps: 50.0,
        amax_mps2: 50.0,
    };
    let pl = solve(
        &CorridorProblem::new(&w, &t, &b, &[], &free)
            .with_weights(weights)
            .with_limits(limits),
    )
    .unwrap();
    for (p, q) in pl.trajectory.joints().iter().zip(&w) {
        assert!((p - q).norm() < 1e-9);
    }
}

#[test]
fn sharp_corners_in_a_tight_tube_are_feasible_through_jerk() {
    // Three 20 m legs turning 90 degrees with delta = 0.1 m: infeasible with snap continuity at
    // the corners (degree 7 has too few control points), feasible through jerk.
    let w = vec![
        Vec3::new(0.0, 0.0, 10.0),
        Vec3::new(20.0, 0.0, 10.0),
        Vec3::new(20.0, 20.0, 10.0),
        Vec3::new(20.0, 20.0, 30.0),
    ];
    let c = corridor(CorridorMode::Exact, 3, 0.1);
    assert_eq!(continuity_orders(&w, &[], Some(&c))[1..], [3, 3]);
    let t = crate::traj::timing::allocate(&w, crate::traj::TimeAllocation::Heuristic, 0, 6.0, 3.0);
    let plan = solve(&CorridorProblem::new(&w, &t, &Boundary::default(), &[], &c)).unwrap();
    for leg in 0..3 {
        let (dinf, dist) = deviation(&plan.trajectory, &w, leg, 600);
        assert!(
            dinf <= 0.1 + 1e-6 && dist <= 0.2 + 1e-6,
            "leg {leg}: {dinf} {dist}"
        );
    }
    for k in 0..=3 {
        assert!(plan.trajectory.continuity_jump(k) < 1e-6, "order {k}");
    }
    // A nearly straight joint keeps snap continuity; the sampled mode always does.
    let straight = vec![
        Vec3::zeros(),
        Vec3::new(20.0, 0.0, 0.0),
        Vec3::new(40.0, 0.01, 0.0),
    ];
    assert_eq!(
        continuity_orders(&straight, &[], Some(&corridor(CorridorMode::Exact, 2, 0.1)))[1],
        4
    );
    assert_eq!(
        continuity_orders(&w, &[], Some(&corridor(CorridorMode::Sampled, 3, 0.1)))[1..],
        [4, 4]
    );
}

/// Smallest and largest control value of every segment on axis `a`, in world coordinates.
fn hull(tr: &Trajectory, a: usize) -> Vec<(f64, f64)> {
    tr.segments
        .iter()
        .map(|s| {
            let c = [&s.coeffs.x, &s.coeffs.y, &s.coeffs.z][a];
            let b = power_to_bernstein(&unit_coeffs(c, s.duration_s));
            let lo = b.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = b.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            (lo, hi)
        })
        .collect()
}

#[test]
fn the_volume_bounds_every_control_point_with_the_margin_relaxed_at_the_pads() {
    // Take off from the ground, dive to 0.2 m, run along a wall 0.5 m away, climb, land on the
    // ground: with a 3 m tube the unconstrained corridor goes underground and through the wall.
    let w = vec![
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(10.0, 0.0, 20.0),
        Vec3::new(20.0, 0.0, 0.2),
        Vec3::new(40.0, 9.5, 0.2),
        Vec3::new(50.0, 9.5, 15.0),
        Vec3::new(60.0, 0.0, 0.0),
    ];
    let t = crate::traj::timing::allocate(&w, crate::traj::TimeAllocation::Heuristic, 0, 6.0, 3.0);
    let vol = VolumeBound {
        min: Vec3::new(-10.0, -10.0, 0.0),
        max: Vec3::new(70.0, 10.0, 30.0),
        margin_m: 1.0,
    };
    let free = corridor(CorridorMode::Exact, 5, 3.0);
    let plan = solve(&CorridorProblem::new(
        &w,
        &t,
        &Boundary::default(),
        &[],
        &free,
    ))
    .unwrap();
    let below = hull(&plan.trajectory, 2)
        .iter()
        .map(|h| h.0)
        .fold(f64::INFINITY, f64::min);
    assert!(
        below < -0.01,
        "the free tube should leave the volume here: {below}"
    );
    let c = Corridor {
        joint_box_m: Vec::new(),
        volume: Some(vol.clone()),
        ..free
    };
    let plan = solve(&CorridorProblem::new(&w, &t, &Boundary::default(), &[], &c)).unwrap();
    assert!(plan.report.residual < 1e-6, "{:?}", plan.report);
    let bounds = leg_bounds(&w, &vol);
    // The pads and the low run relax the floor to them; elsewhere the 1 m margin holds.
    assert_eq!(bounds[0][2].0, 0.0);
    assert_eq!(bounds[1][2].0, 0.2);
    assert_eq!(bounds[2][2].0, 0.2);
    assert_eq!(bounds[2][1].1, 9.5);
    assert_eq!(bounds[4][1].0, -9.0);
    for a in 0..3 {
        for (i, (lo, hi)) in hull(&plan.trajectory, a).into_iter().enumerate() {
            assert!(lo >= bounds[i][a].0 - 1e-7, "segment {i} axis {a}: {lo}");
            assert!(hi <= bounds[i][a].1 + 1e-7, "segment {i} axis {a}: {hi}");
        }
    }
    // And the tube still holds.
    for leg in 0..5 {
        assert!(deviation(&plan.trajectory, &w, leg, 400).0 <= 3.0 + 1e-6);
    }
    // A volume that is not a box is a typed error.
    let bad = Corridor {
        joint_box_m: Vec::new(),
        volume: Some(VolumeBound {
            min: Vec3::new(1.0, 0.0, 0.0),
            max: Vec3::new(0.0, 1.0, 1.0),
            margin_m: 0.0,
        }),
        ..corridor(CorridorMode::Exact, 5, 3.0)
    };
    assert!(matches!(
        solve(&CorridorProblem::new(
            &w,
            &t,
            &Boundary::default(),
            &[],
            &bad
        )),
        Err(TrajError::BadParameter { .. })
    ));
}

proptest::proptest! {
    #![proptest_config(crate::testing::proptest_config(16))]
    /// Gentle random routes (turns up to 45 degrees), per-leg deltas: Exact holds at every
    /// sample, the trajectory is continuous to solver tolerance, and it never beats the UQP.
    #[test]
    fn exact_corridor_invariants(
        legs in proptest::collection::vec((5.0f64..20.0, -0.8f64..0.8, -0.2f64..0.2, 0.8f64..2.0), 2..8),
    ) {
        let mut w = vec![Vec3::new(0.0, 0.0, 10.0)];
        let mut heading = 0.0f64;
        let mut deltas = Vec::new();
        for (len, turn, climb, delta) in &legs {
            heading += turn;
            let d = Vec3::new(heading.cos(), heading.sin(), *climb).normalize() * *len;
            let last = *w.last().unwrap();
            w.push(last + d);
            deltas.push(*delta);
        }
        let t = crate::traj::timing::allocate(
            &w, crate::traj::TimeAllocation::Heuristic, 0, 6.0, 3.0);
        let c = Corridor { mode: CorridorMode::Exact, deltas_m: deltas.clone(), samples_per_segment: 5, volume: None, joint_box_m: Vec::new() };
        let plan = solve(&CorridorProblem::new(&w, &t, &Boundary::default(), &[], &c)).unwrap();
        let tr = &plan.trajectory;
        for leg in 0..deltas.len() {
            let (dinf, dist) = deviation(tr, &w, leg, 500);
            proptest::prop_assert!(dinf <= deltas[leg] + 1e-6, "leg {} {}", leg, dinf);
            proptest::prop_assert!(dist <= 2.0 * deltas[leg] + 1e-6);
        }
        for k in 0..=3 {
            proptest::prop_assert!(tr.continuity_jump(k) < 1e-6);
        }
        // Snap is continuous wherever the corner is gentle enough for the tubes to share it.
        let orders = continuity_orders(&w, &[], Some(&c));
        for (j, pair) in tr.segments.windows(2).enumerate() {
            if orders[j + 1] == 4 {
                let (a, b) = (pair[0].eval(pair[0].duration_s, 4), pair[1].eval(0.0, 4));
                proptest::prop_assert!((a - b).norm() < 1e-6 * a.norm().max(1.0), "joint {}", j + 1);
            }
        }
        let uqp = minsnap::solve(&w, &t, &Boundary::default(), &[], Solver::Banded).unwrap();
        proptest::prop_assert!(plan.report.cost >= uqp.cost * (1.0 - 1e-6));
    }
}
