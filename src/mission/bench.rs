//! The terminal benchmark of `quayplan bench terminal`: a quay of `cranes` ship-to-shore cranes
//! 40 m apart (every vulnerable point, 40 per crane) and `drones` drones on pads along the quay,
//! planned as one mission, with the wall time per stage and the checks of the acceptance
//! (every point inspected, every sortie within its drone's budget).

use super::types::{BaseInput, DroneInput, MissionOrder, MissionRequest};
use crate::cancel::Cancel;
use crate::request::SceneInput;
use crate::scene::Scene;
use crate::scene::quay_crane::{QuayCraneParams, quay};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

/// Centre to centre distance of neighbouring cranes, metres (`POST /v1/scenes/quay`'s example).
pub const CRANE_SPACING_M: f64 = 40.0;

/// The quay of `cranes` default cranes, `CRANE_SPACING_M` apart along y.
pub fn terminal_scene(cranes: usize) -> Scene {
    quay(&QuayCraneParams::default().row(cranes, CRANE_SPACING_M))
}

/// `drones` drones (1200 s, reserve 0.2, swap 180 s) on pads on the deck between the rails,
/// spread evenly along the quay of `cranes` cranes, each between two cranes.
pub fn terminal_fleet(cranes: usize, drones: usize) -> Vec<DroneInput> {
    let first_y = QuayCraneParams::default().center_y_m;
    let span = CRANE_SPACING_M * cranes as f64;
    (0..drones)
        .map(|k| {
            // The gap between two cranes nearest to the k-th of `drones` equal shares of the quay.
            let share = span * (k as f64 + 0.5) / drones as f64;
            let gap = ((share / CRANE_SPACING_M).round() - 0.5).clamp(0.5, cranes as f64 - 1.5);
            let y = first_y + CRANE_SPACING_M * gap;
            DroneInput::with_endurance(
                format!("uav-{:02}", k + 1),
                BaseInput::Point([135.5, y, 0.0]),
                1200.0,
            )
        })
        .collect()
}

/// The mission over every vulnerable point of the terminal, optimized order.
pub fn terminal_request(cranes: usize, drones: usize) -> MissionRequest {
    MissionRequest {
        scene: Some(SceneInput::Full(Box::new(terminal_scene(cranes)))),
        order: Some(MissionOrder::Optimized),
        fleet: terminal_fleet(cranes, drones),
        ..Default::default()
    }
}

/// One run of [`bench_terminal`].
#[derive(Clone, Debug, Serialize)]
pub struct TerminalRun {
    pub cranes: usize,
    pub drones: usize,
    pub points: usize,
    /// Wall time of prepare + run, milliseconds.
    pub wall_ms: f64,
    pub prepare_ms: f64,
    /// The mission's own `timing_ms` (estimate, assign, sorties, deconflict, total).
    pub stages_ms: BTreeMap<String, f64>,
    /// Per plan stage, summed over the sorties (CPU time across the workers).
    pub sortie_stages_ms: BTreeMap<String, f64>,
    pub sorties: usize,
    pub points_inspected: usize,
    /// Sorties over their drone's usable endurance (must be 0).
    pub sorties_over_budget: usize,
    /// Sorties whose plan failed its own checks (collision-free, within limits; must be 0).
    pub sorties_invalid: usize,
    pub makespan_s: f64,
    pub total_flight_s: f64,
    pub peak_rss_mib: Option<f64>,
}

/// Plans the terminal mission once and measures it.
pub fn bench_terminal(cranes: usize, drones: usize) -> Result<TerminalRun, String> {
    let req = terminal_request(cranes, drones);
    let t0 = Instant::now();
    let prepared = super::prepare(&req).map_err(|e| format!("{e:?}"))?;
    let prepare_ms = t0.elapsed().as_secs_f64() * 1e3;
    let result = super::run(&prepared, &|_, _| {}, &Cancel::new()).map_err(|e| format!("{e:?}"))?;
    let wall_ms = t0.elapsed().as_secs_f64() * 1e3;
    let mut sortie_stages_ms: BTreeMap<String, f64> = BTreeMap::new();
    let usable = 1200.0 * (1.0 - 0.2);
    let mut over = 0;
    let mut invalid = 0;
    for s in &result.sorties {
        for (k, v) in &s.plan.timing_ms {
            *sortie_stages_ms.entry(k.clone()).or_default() += v;
        }
        if s.duration_s > usable + 1e-9 {
            over += 1;
        }
        if !sortie_is_valid(s, &prepared) {
            invalid += 1;
        }
    }
    Ok(TerminalRun {
        cranes,
        drones,
        points: prepared.points.len(),
        wall_ms,
        prepare_ms,
        stages_ms: result.timing_ms.clone(),
        sortie_stages_ms,
        sorties: result.sorties.len(),
        points_inspected: result.metrics.points_inspected,
        sorties_over_budget: over,
        sorties_invalid: invalid,
        makespan_s: result.metrics.makespan_s,
        total_flight_s: result.metrics.total_flight_s,
        peak_rss_mib: peak_rss_mib(),
    })
}

/// The checks a plan passes: clearance (dense samples, 5 cm of sampling slack), inside the volume,
/// within vmax and amax, every point of its route inspected, from its base back to its base.
fn sortie_is_valid(s: &super::types::Sortie, p: &super::PreparedMission) -> bool {
    let m = &s.plan.metrics;
    let t = &s.plan.trajectory;
    let base = crate::math::v3(s.base);
    let params = &s.plan.params;
    m.min_clearance_m
        .is_none_or(|c| c >= p.params.safety_margin_m - 0.05)
        && m.volume_exits == 0
        && m.min_volume_clearance_m >= -1e-6
        && m.max_speed_mps <= params.vmax_mps * (1.0 + 1e-6)
        && m.max_accel_mps2 <= params.amax_mps2 * (1.0 + 1e-6)
        && m.points_missed == 0
        && (t.position(0.0) - base).norm() < 1e-6
        && (t.position(t.duration_s()) - base).norm() < 1e-6
}

/// This process's peak resident memory (VmHWM), MiB, where /proc tells it.
pub fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}
