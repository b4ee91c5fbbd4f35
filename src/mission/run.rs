//! A mission run step by step: estimate, order, cut and assign (`trips`), plan and repair the
//! sorties (`sortie`, around the other drones' pads), deconflict the departures (`deconflict`), and the result.

use super::deconflict;
use super::prepare::PreparedMission;
use super::sortie::{PlannedSortie, SortieSpec, plan_sorties};
use super::trips::{best_assignment, estimate, improve_assignment, tour_costs};
use super::types::{MissionMetrics, MissionResult, Sortie};
use crate::cancel::Cancel;
use crate::math::arr;
use crate::pipeline::{PlanError, Stage, StageClock};

/// Sampling step of the separation proof and grid of departure times, seconds.
pub const SEPARATION_DT_S: f64 = 0.1;

/// When every sortie departs, and the separation that holds between drones.
struct Departures {
    /// Per sortie: its departure, in steps of `SEPARATION_DT_S`.
    depart: Vec<i64>,
    /// Per drone: its sorties, in flight order.
    per_drone: Vec<Vec<usize>>,
    /// The least proven distance between two drones, airborne or parked (None with one drone).
    min_separation_m: Option<f64>,
}

/// Runs the whole mission. Deterministic: the same request gives the same result bit for bit.
pub fn run(
    p: &PreparedMission,
    progress: &dyn Fn(Stage, f64),
    cancel: &Cancel,
) -> Result<MissionResult, PlanError> {
    let mut clock = StageClock::start();

    progress(Stage::Estimate, 0.02);
    cancel.check()?;
    let mut est = estimate(p, cancel)?;
    clock.lap("estimate");

    progress(Stage::Assign, 0.1);
    let costs = tour_costs(p, &mut est, cancel)?;
    clock.lap("estimate");
    let assignment = best_assignment(p, &est, &costs, cancel)?;
    let assignment = improve_assignment(p, &mut est, assignment, cancel)?;
    clock.lap("assign");

    let (specs, planned) = plan_sorties(p, &assignment, progress, cancel)?;
    clock.lap("sorties");

    progress(Stage::Deconflict, 0.9);
    let departures = deconflict_sorties(p, &specs, &planned, cancel)?;
    clock.lap("deconflict");

    let (sorties, metrics) = mission_result(p, &specs, planned, &departures);
    progress(Stage::Done, 1.0);
    Ok(MissionResult {
        order: p.order,
        sorties,
        metrics,
        timing_ms: clock.finish(),
        start_time: p.start_time.clone(),
        intent_buffer_m: p.intent_buffer_m,
    })
}

/// The deconflict step: every sortie sampled with its dwell, departures that keep the
/// separation, and the least distance between drones that results.
fn deconflict_sorties(
    p: &PreparedMission,
    specs: &[SortieSpec],
    planned: &[PlannedSortie],
    cancel: &Cancel,
) -> Result<Departures, PlanError> {
    let nd = p.drones.len();
    let swap: Vec<f64> = p.drones.iter().map(|d| d.swap_s).collect();
    let dt = SEPARATION_DT_S;
    let flights: Vec<deconflict::Flight> = planned
        .iter()
        .map(|x| {
            deconflict::sample(
                &x.plan.trajectory,
                &x.passages_s,
                p.dwell_s,
                dt,
                x.plan.metrics.max_speed_mps,
            )
        })
        .collect();
    let mut per_drone: Vec<Vec<usize>> = vec![Vec::new(); nd];
    for (k, s) in specs.iter().enumerate() {
        per_drone[s.drone].push(k);
    }
    let depart = deconflict::schedule(&flights, &per_drone, &swap, dt, p.separation_m, cancel)
        .map_err(PlanError::Stopped)?;
    let mut min_sep: Option<f64> = None;
    for a in 0..flights.len() {
        for b in a + 1..flights.len() {
            if specs[a].drone == specs[b].drone {
                continue;
            }
            if let Some(m) =
                deconflict::min_distance(&flights[a], depart[a], &flights[b], depart[b], dt)
            {
                min_sep = Some(min_sep.map_or(m, |x| x.min(m)));
            }
        }
    }
    // Parked drones: every flight against every other drone's pad, and the pads themselves.
    for (k, f) in flights.iter().enumerate() {
        for (e, other) in p.drones.iter().enumerate() {
            if e != specs[k].drone {
                let m = deconflict::pad_distance(f, &other.base, dt);
                min_sep = Some(min_sep.map_or(m, |x| x.min(m)));
            }
        }
    }
    for a in 0..nd {
        for b in a + 1..nd {
            let m = (p.drones[a].base - p.drones[b].base).norm();
            min_sep = Some(min_sep.map_or(m, |x| x.min(m)));
        }
    }
    Ok(Departures {
        depart,
        per_drone,
        min_separation_m: min_sep,
    })
}

/// The sorties ordered by departure (then drone, then index), and the mission-wide figures.
fn mission_result(
    p: &PreparedMission,
    specs: &[SortieSpec],
    planned: Vec<PlannedSortie>,
    departures: &Departures,
) -> (Vec<Sortie>, MissionMetrics) {
    let n = p.points.len();
    let nd = p.drones.len();
    let dt = SEPARATION_DT_S;
    let (depart, per_drone) = (&departures.depart, &departures.per_drone);
    let mut index_of = vec![0usize; specs.len()];
    for list in per_drone {
        for (i, &k) in list.iter().enumerate() {
            index_of[k] = i;
        }
    }
    let mut inspected = vec![false; n];
    let mut sorties: Vec<(i64, usize, usize, Sortie)> = Vec::with_capacity(specs.len());
    for (k, (s, x)) in specs.iter().zip(planned).enumerate() {
        for (j, &i) in s.points.iter().enumerate() {
            inspected[i] |= x.inspected[j];
        }
        let d = &p.drones[s.drone];
        let depart_s = depart[k] as f64 * dt;
        sorties.push((
            depart[k],
            s.drone,
            index_of[k],
            Sortie {
                drone: d.id.clone(),
                index: index_of[k],
                depart_s,
                land_s: depart_s + x.duration_s,
                duration_s: x.duration_s,
                energy_wh: x.energy_wh,
                reserve_wh: d.battery.map(|b| b.battery_wh - x.energy_wh),
                base: arr(&d.base),
                points: s.points.iter().map(|&i| p.points[i].0.clone()).collect(),
                plan: x.plan,
            },
        ));
    }
    sorties.sort_by_key(|(t, d, i, _)| (*t, *d, *i));
    let sorties: Vec<Sortie> = sorties.into_iter().map(|(_, _, _, s)| s).collect();
    let first = sorties
        .iter()
        .map(|s| s.depart_s)
        .fold(f64::INFINITY, f64::min);
    let last = sorties.iter().map(|s| s.land_s).fold(0.0, f64::max);
    let total_flight_s: f64 = sorties.iter().map(|s| s.duration_s).sum();
    let swaps: f64 = per_drone
        .iter()
        .enumerate()
        .map(|(d, l)| p.drones[d].swap_s * l.len().saturating_sub(1) as f64)
        .sum();
    let points_inspected = inspected.iter().filter(|&&b| b).count();
    let metrics = MissionMetrics {
        makespan_s: if sorties.is_empty() {
            0.0
        } else {
            last - first
        },
        total_flight_s,
        sorties: sorties.len(),
        max_sortie_s: sorties.iter().map(|s| s.duration_s).fold(0.0, f64::max),
        usable_endurance_s: p
            .drones
            .iter()
            .map(|d| d.usable_s)
            .fold(f64::INFINITY, f64::min),
        total_energy_wh: sorties.iter().map(|s| s.energy_wh).sum(),
        usable_energy_wh: p
            .drones
            .iter()
            .filter_map(|d| d.battery.map(|b| b.usable_wh))
            .reduce(f64::min),
        balanced_bound_s: (total_flight_s + swaps) / nd as f64,
        lower_bound_s: super::bound::lower_bound_s(p),
        min_separation_m: departures.min_separation_m,
        points_total: n,
        points_inspected,
        points_missed: n - points_inspected,
        captures_ok: sorties.iter().map(|s| s.plan.metrics.captures_ok).sum(),
        captures_failed: sorties.iter().map(|s| s.plan.metrics.captures_failed).sum(),
        worst_blur_px: worst(&sorties, |m| m.worst_blur_px),
        worst_gsd_mm_px: worst(&sorties, |m| m.worst_gsd_mm_px),
        worst_incidence_deg: worst(&sorties, |m| m.worst_incidence_deg),
    };
    (sorties, metrics)
}

/// The largest of a capture figure over the sorties' plans (0 with none).
fn worst(sorties: &[Sortie], f: fn(&crate::eval::Metrics) -> f64) -> f64 {
    sorties
        .iter()
        .map(|s| f(&s.plan.metrics))
        .fold(0.0, f64::max)
}
