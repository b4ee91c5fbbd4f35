//! Closed-loop tests of the simulator.

use super::flights::{hold, inspection_flight, leg};
use super::*;
use crate::cancel::Stop;
use crate::math::Vec3;

fn inspection() -> Trajectory {
    inspection_flight(1)
}

fn hover(p: [f64; 4], dur: f64) -> Trajectory {
    Trajectory {
        segments: vec![hold(p, dur)],
    }
}

fn run(traj: &Trajectory, opts: &SimOptions) -> Tracking {
    simulate(traj, opts, &Cancel::new()).unwrap()
}

#[test]
fn inspection_trajectory_is_realistic() {
    let t = inspection();
    assert!(
        t.max_speed() <= 6.05 && t.max_speed() > 5.9,
        "{}",
        t.max_speed()
    );
    assert!(
        t.max_accel() <= 3.05 && t.max_accel() > 2.8,
        "{}",
        t.max_accel()
    );
    assert!(t.continuity_jump(3) < 1e-9);
    assert!((t.duration_s() - 36.15).abs() < 1e-9);
    let three = inspection_flight(3);
    assert!((three.duration_s() - 106.45).abs() < 1e-9 && three.continuity_jump(3) < 1e-9);
}

#[test]
fn hover_holds_still() {
    let tr = run(
        &hover([10.0, -5.0, 20.0, 0.4], 10.0),
        &SimOptions::default(),
    );
    assert!(tr.max_position_error_m < 1e-6, "{tr:?}");
    assert!(tr.max_yaw_error_rad < 1e-6);
    assert_eq!(tr.saturated_fraction, 0.0);
    assert_eq!(tr.samples.len(), 101);
    assert!((tr.samples[100].t_s - 10.0).abs() < 1e-12);
}

#[test]
fn initial_offset_decays() {
    let mut o = SimOptions {
        sample_dt_s: 0.01,
        ..SimOptions::default()
    };
    let dir = Vec3::new(1.0, -1.0, 0.5).normalize() * 2.0;
    o.disturbances.initial_offset_m = [dir.x, dir.y, dir.z];
    let tr = run(&hover([0.0, 0.0, 15.0, 0.0], 8.0), &o);
    let err = |s: &TrackingSample| (Vec3::from(s.actual_m) - Vec3::from(s.desired_m)).norm();
    assert!((err(&tr.samples[0]) - 2.0).abs() < 1e-9);
    let settle = tr
        .samples
        .iter()
        .rposition(|s| err(s) >= 0.01)
        .map_or(0.0, |i| tr.samples[i].t_s);
    eprintln!(
        "offset: settles below 1 cm at {settle:.2} s, {tr:?}",
        tr = (tr.max_thrust_ratio, tr.saturated_fraction)
    );
    assert!(settle < 3.5, "settles at {settle}");
}

#[test]
fn inspection_trajectory_is_tracked() {
    let tr = run(&inspection(), &SimOptions::default());
    eprintln!(
        "clean: max {:.4} m, rms {:.4} m, axes {:?}, yaw {:.5} rad, thrust ratio {:.3}, sat {}",
        tr.max_position_error_m,
        tr.rms_position_error_m,
        tr.max_abs_error_m,
        tr.max_yaw_error_rad,
        tr.max_thrust_ratio,
        tr.saturated_fraction
    );
    assert!(
        tr.max_position_error_m <= 0.1,
        "{}",
        tr.max_position_error_m
    );
    assert!(tr.max_yaw_error_rad <= 0.01, "{}", tr.max_yaw_error_rad);
    assert_eq!(tr.saturated_fraction, 0.0);
}

#[test]
fn full_feedforward_also_tracks() {
    let o = SimOptions {
        feedforward: FeedForward::Full,
        ..SimOptions::default()
    };
    let tr = run(&inspection(), &o);
    eprintln!(
        "full feed-forward: max {:.4} m, yaw {:.5} rad",
        tr.max_position_error_m, tr.max_yaw_error_rad
    );
    assert!(tr.max_position_error_m <= 0.1 && tr.max_yaw_error_rad <= 0.01);
}

fn windy(seed: u64) -> SimOptions {
    SimOptions {
        seed,
        disturbances: Disturbances::windy(8.0, 0.6, 2.0),
        ..SimOptions::default()
    }
}

#[test]
fn wind_and_gusts_stay_within_a_metre() {
    // A steady 8 m/s wind from four headings, 2 m/s gusts and estimate noise, several seeds.
    let mut worst = 0.0f64;
    for (k, heading) in [0.0, 0.6, 2.0, 4.0].into_iter().enumerate() {
        let o = SimOptions {
            seed: 7 + k as u64,
            disturbances: Disturbances::windy(8.0, heading, 2.0),
            ..SimOptions::default()
        };
        let tr = run(&inspection(), &o);
        eprintln!(
            "wind towards {heading} rad: max {:.4} m, rms {:.4} m, axes {:?}, yaw {:.5} rad, \
             thrust ratio {:.3}, saturated {:.4}",
            tr.max_position_error_m,
            tr.rms_position_error_m,
            tr.max_abs_error_m,
            tr.max_yaw_error_rad,
            tr.max_thrust_ratio,
            tr.saturated_fraction
        );
        worst = worst.max(tr.max_position_error_m);
    }
    assert!(worst <= 1.0, "{worst}");
}

#[test]
fn same_seed_is_bit_identical_and_seeds_differ() {
    let traj = hover([0.0, 0.0, 10.0, 0.0], 3.0);
    let a = run(&traj, &windy(11));
    let b = run(&traj, &windy(11));
    assert_eq!(a, b);
    let bits = |t: &Tracking| {
        t.samples
            .iter()
            .map(|s| s.actual_m.map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(
        a.rms_position_error_m.to_bits(),
        b.rms_position_error_m.to_bits()
    );
    let c = run(&traj, &windy(12));
    assert_ne!(a.rms_position_error_m, c.rms_position_error_m);
    assert_ne!(bits(&a), bits(&c));
}

#[test]
fn aggressive_trajectory_saturates() {
    // 30 m in 2.5 s: 26 m/s and 32 m/s^2, far beyond thrust to weight 2.2.
    let traj = Trajectory {
        segments: vec![leg([0.0, 0.0, 20.0, 0.0], [30.0, 0.0, 20.0, 0.0], 2.5)],
    };
    let tr = run(&traj, &SimOptions::default());
    assert!(tr.max_thrust_ratio > 1.0, "{}", tr.max_thrust_ratio);
    assert!(tr.saturated_fraction > 0.05, "{}", tr.saturated_fraction);
    assert!(tr.samples.iter().any(|s| s.thrust_ratio > 1.0));
    // The gentle flight stays well inside the motor range.
    let gentle = run(&inspection().time_scaled(1.0), &SimOptions::default());
    assert!(gentle.max_thrust_ratio < 0.9, "{}", gentle.max_thrust_ratio);
}

#[test]
fn bad_parameters_are_named() {
    let traj = hover([0.0, 0.0, 10.0, 0.0], 1.0);
    let name = |o: &SimOptions, t: &Trajectory| match simulate(t, o, &Cancel::new()) {
        Err(SimError::BadParameter { name, .. }) => name,
        other => panic!("{other:?}"),
    };
    let mut o = SimOptions::default();
    o.vehicle.mass_kg = f64::NAN;
    assert_eq!(name(&o, &traj), "vehicle.mass_kg");
    let mut o = SimOptions::default();
    o.vehicle.inertia_kg_m2[2] = -1.0;
    assert_eq!(name(&o, &traj), "vehicle.inertia_kg_m2");
    let mut o = SimOptions::default();
    o.gains.kr[0] = 0.0;
    assert_eq!(name(&o, &traj), "gains.kr");
    let o = SimOptions {
        sample_dt_s: 1e-4,
        ..SimOptions::default()
    };
    assert_eq!(name(&o, &traj), "sample_dt_s");
    let o = SimOptions {
        sample_dt_s: f64::INFINITY,
        ..SimOptions::default()
    };
    assert_eq!(name(&o, &traj), "sample_dt_s");
    let o = SimOptions {
        rate_hz: 500.0,
        ..SimOptions::default()
    };
    assert_eq!(name(&o, &traj), "rate_hz");
    let mut o = SimOptions::default();
    o.vehicle.rotor_max_rad_s = 200.0;
    assert_eq!(name(&o, &traj), "vehicle.rotor_max_rad_s");
    let mut o = SimOptions::default();
    o.disturbances.wind_mps = [5.0, 0.0, 0.0];
    assert_eq!(name(&o, &traj), "disturbances.drag");
    let mut o = SimOptions::default();
    o.disturbances.position_noise_m = -0.1;
    assert_eq!(name(&o, &traj), "disturbances.position_noise_m");
    let o = SimOptions::default();
    assert_eq!(name(&o, &Trajectory::default()), "traj");
    assert_eq!(name(&o, &hover([0.0, 0.0, 10.0, 0.0], 4000.0)), "traj");
    let mut nan = hover([0.0, 0.0, 10.0, 0.0], 1.0);
    nan.segments[0].coeffs.x[3] = f64::NAN;
    assert_eq!(name(&o, &nan), "traj");
    // A short flight with a coarse decimation still gives its first and last samples.
    let o = SimOptions {
        sample_dt_s: 5.0,
        ..SimOptions::default()
    };
    let tr = run(&traj, &o);
    assert_eq!(tr.samples.len(), 2);
}

#[test]
fn cancellation_stops() {
    let c = Cancel::new();
    c.cancel();
    let r = simulate(
        &hover([0.0, 0.0, 10.0, 0.0], 1.0),
        &SimOptions::default(),
        &c,
    );
    assert_eq!(r, Err(SimError::Stopped(Stop::Cancelled)));
}

#[test]
fn plus_frame_and_a_faster_rate_track_alike() {
    let traj = inspection();
    let base = run(&traj, &SimOptions::default());
    let mut plus = SimOptions::default();
    plus.vehicle.frame = Frame::Plus;
    let p = run(&traj, &plus);
    assert!(
        p.max_position_error_m <= 0.1 && p.max_yaw_error_rad <= 0.01,
        "{p:?}"
    );
    let fast = SimOptions {
        rate_hz: 4000.0,
        ..SimOptions::default()
    };
    let f = run(&traj, &fast);
    // The controller's zero-order hold shortens with the rate; the errors barely move.
    assert!(
        (f.max_position_error_m - base.max_position_error_m).abs() < 1e-3,
        "{} {}",
        f.max_position_error_m,
        base.max_position_error_m
    );
    assert_eq!(f.samples.len(), base.samples.len());
}
