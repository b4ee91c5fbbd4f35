//! Tracking simulation speed: a 120 s inspection flight at 1 kHz (issue #7 asks for <= 1 s).

use criterion::{Criterion, criterion_group, criterion_main};
use quayplan::cancel::Cancel;
use quayplan::sim::flights::inspection_flight;
use quayplan::sim::{Disturbances, SimOptions, simulate};
use std::hint::black_box;

fn flight() -> quayplan::traj::Trajectory {
    let t = inspection_flight(3);
    let scale = 120.0 / t.duration_s();
    t.time_scaled(scale)
}

fn bench(c: &mut Criterion) {
    let traj = flight();
    let cancel = Cancel::new();
    let mut g = c.benchmark_group("sim");
    g.sample_size(20);
    let clean = SimOptions::default();
    g.bench_function("track_120s_1khz", |b| {
        b.iter(|| simulate(black_box(&traj), black_box(&clean), &cancel).unwrap())
    });
    let windy = SimOptions {
        seed: 7,
        disturbances: Disturbances::windy(8.0, 0.6, 2.0),
        ..SimOptions::default()
    };
    g.bench_function("track_120s_1khz_wind_noise", |b| {
        b.iter(|| simulate(black_box(&traj), black_box(&windy), &cancel).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
