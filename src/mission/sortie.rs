//! The sorties planned with the real pipeline (base, points, base; method quayplan), on all
//! cores, and repaired: a sortie over its drone's usable endurance (or usable energy, for a
//! battery given in Wh) is cut in two at half its flight time and both halves are planned
//! again, until every sortie fits. Each drone's sorties are planned around the other drones'
//! pads (`pads`).

use super::energy::{sizing_energy_wh, sortie_energy_wh};
use super::pads::{Pad, PadWorlds};
use super::prepare::PreparedMission;
use super::trips::Assignment;
use crate::cancel::Cancel;
use crate::eval::{DENSE_SPACING_M, DenseSamples, closest_approach};
use crate::params::Method;
use crate::pipeline::{FlightProblem, PlanError, PlanResult, Stage, run_flight};

/// Bound on repair rounds (each halves at least one sortie).
const MAX_REPAIR_ROUNDS: usize = 24;

/// A sortie to plan: a drone and the points (indices into `points`) in flight order.
#[derive(Clone, Debug)]
pub(super) struct SortieSpec {
    pub(super) drone: usize,
    pub(super) points: Vec<usize>,
}

/// A planned sortie.
pub(super) struct PlannedSortie {
    pub(super) plan: PlanResult,
    pub(super) duration_s: f64,
    /// The plan's energy plus the hover at each point for the dwell, Wh.
    pub(super) energy_wh: f64,
    /// What the battery must hold for it: that energy or the same in calm air, whichever is
    /// more ([`sizing_energy_wh`]), Wh.
    pub(super) sizing_energy_wh: f64,
    /// Per point of the spec: trajectory time of its closest approach, and whether it is within
    /// the inspection tolerance.
    pub(super) passages_s: Vec<f64>,
    pub(super) inspected: Vec<bool>,
}

/// Plans the sorties of `trips` and repairs the ones over budget: the final specs, in order, each
/// with its plan.
pub(super) fn plan_sorties(
    p: &PreparedMission,
    trips: &Assignment,
    progress: &dyn Fn(Stage, f64),
    cancel: &Cancel,
) -> Result<(Vec<SortieSpec>, Vec<PlannedSortie>), PlanError> {
    let mut specs: Vec<SortieSpec> = trips
        .trips
        .iter()
        .zip(&trips.drones)
        .map(|(pts, &d)| SortieSpec {
            drone: d,
            points: pts.clone(),
        })
        .collect();
    let mut planned: Vec<Option<PlannedSortie>> = (0..specs.len()).map(|_| None).collect();
    let bases: Vec<Pad<'_>> = p
        .drones
        .iter()
        .map(|d| Pad {
            id: &d.id,
            base: d.base,
        })
        .collect();
    let pads = PadWorlds::new(&p.scene, &bases, p.separation_m).map_err(|message| {
        PlanError::Infeasible {
            pointer: Some("/fleet".into()),
            message,
        }
    })?;
    let mut round = 0;
    loop {
        progress(
            Stage::Sorties,
            0.2 + 0.6 * (round as f64 / MAX_REPAIR_ROUNDS as f64),
        );
        cancel.check()?;
        let todo: Vec<usize> = (0..specs.len()).filter(|&k| planned[k].is_none()).collect();
        if todo.is_empty() {
            break;
        }
        let refs: Vec<&SortieSpec> = todo.iter().map(|&k| &specs[k]).collect();
        let results = plan_in_parallel(p, &pads, &refs, cancel)?;
        for (k, r) in todo.iter().zip(results) {
            planned[*k] = Some(r);
        }
        // Cut every sortie over budget in two, at half its flight time, last first.
        let over: Vec<usize> = (0..specs.len())
            .filter(|&k| {
                let d = &p.drones[specs[k].drone];
                planned[k].as_ref().is_some_and(|x| match &d.battery {
                    Some(b) => x.sizing_energy_wh > b.usable_wh,
                    None => x.duration_s > d.usable_s,
                })
            })
            .collect();
        if over.is_empty() {
            continue;
        }
        round += 1;
        for &k in over.iter().rev() {
            let x = planned[k].take().expect("planned above");
            cut_in_two(p, &mut specs, k, &x, round)?;
            planned.insert(k + 1, None);
        }
    }
    Ok((specs, planned.into_iter().flatten().collect()))
}

/// Cuts sortie `k`, planned as `x` and over budget, in two at half its flight time: the tail
/// becomes sortie k + 1 of the same drone. Fails on a single point (no drone can reach it within
/// its endurance) and after `MAX_REPAIR_ROUNDS`.
fn cut_in_two(
    p: &PreparedMission,
    specs: &mut Vec<SortieSpec>,
    k: usize,
    x: &PlannedSortie,
    round: usize,
) -> Result<(), PlanError> {
    if specs[k].points.len() == 1 {
        let i = specs[k].points[0];
        let d = &p.drones[specs[k].drone];
        let over = match &d.battery {
            Some(b) => format!(
                "takes {:.2} Wh, over {:.2} Wh",
                x.sizing_energy_wh, b.usable_wh
            ),
            None => format!("takes {:.1} s, over {:.1} s", x.duration_s, d.usable_s),
        };
        return Err(PlanError::Infeasible {
            pointer: Some(p.pointers[i].clone()),
            message: format!(
                "point {} is farther than the usable endurance allows from every base: \
                 its sortie from {}'s base {over}",
                p.points[i].0, d.id
            ),
        });
    }
    if round > MAX_REPAIR_ROUNDS {
        return Err(PlanError::Infeasible {
            pointer: Some("/fleet".into()),
            message: format!(
                "sorties still over the usable endurance after {MAX_REPAIR_ROUNDS} repair rounds"
            ),
        });
    }
    let half = 0.5 * x.plan.trajectory.duration_s();
    let cut = x
        .passages_s
        .iter()
        .position(|&t| t > half)
        .unwrap_or(x.passages_s.len() - 1)
        .clamp(1, specs[k].points.len() - 1);
    let tail = specs[k].points.split_off(cut);
    let drone = specs[k].drone;
    specs.insert(
        k + 1,
        SortieSpec {
            drone,
            points: tail,
        },
    );
    Ok(())
}

/// Plans one sortie: from the drone's base over its points and back, and when it passes each.
fn plan_sortie(
    p: &PreparedMission,
    pads: &PadWorlds,
    s: &SortieSpec,
    cancel: &Cancel,
) -> Result<PlannedSortie, PlanError> {
    let d = &p.drones[s.drone];
    let mut legs = Vec::with_capacity(s.points.len() + 2);
    legs.push(("base".to_string(), d.base));
    legs.extend(s.points.iter().map(|&i| p.points[i].clone()));
    legs.push(("base".to_string(), d.base));
    let flight = FlightProblem {
        scene: pads.scene(s.drone),
        world: pads.world(s.drone),
        points: &legs,
        method: Method::Quayplan,
        params: &d.params,
        simulate: false,
        waypoints_given: false,
    };
    let plan = run_flight(&flight, &|_, _| {}, cancel).map_err(|e| match e {
        PlanError::Infeasible { pointer, message } => PlanError::Infeasible {
            pointer,
            message: format!(
                "sortie of {} over {}: {message}",
                d.id,
                s.points
                    .iter()
                    .map(|&i| p.points[i].0.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        },
        other => other,
    })?;
    let dense = DenseSamples::new(&plan.trajectory, DENSE_SPACING_M);
    let tol = d.params.inspection_tolerance_m;
    let mut passages_s = Vec::with_capacity(s.points.len());
    let mut inspected = Vec::with_capacity(s.points.len());
    for &i in &s.points {
        let (dist, t) = closest_approach(&plan.trajectory, &dense, &p.points[i].1);
        passages_s.push(t);
        inspected.push(dist <= tol);
    }
    let duration_s = plan.trajectory.duration_s() + p.dwell_s * s.points.len() as f64;
    let at: Vec<_> = s.points.iter().map(|&i| p.points[i].1).collect();
    let energy_wh = sortie_energy_wh(&plan, &at, p.dwell_s, &p.wind);
    let sizing_energy_wh = sizing_energy_wh(&plan, &at, p.dwell_s, &p.wind);
    Ok(PlannedSortie {
        plan,
        duration_s,
        energy_wh,
        sizing_energy_wh,
        passages_s,
        inspected,
    })
}

/// Plans every spec, on all cores, each result in its slot: the output does not depend on which
/// thread planned what. The first error in spec order wins.
fn plan_in_parallel(
    p: &PreparedMission,
    pads: &PadWorlds,
    specs: &[&SortieSpec],
    cancel: &Cancel,
) -> Result<Vec<PlannedSortie>, PlanError> {
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(specs.len())
        .max(1);
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<Result<PlannedSortie, PlanError>>>> =
        Mutex::new((0..specs.len()).map(|_| None).collect());
    std::thread::scope(|sc| {
        for _ in 0..workers {
            sc.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= specs.len() {
                        break;
                    }
                    let r = plan_sortie(p, pads, specs[k], cancel);
                    let failed = r.is_err();
                    slots.lock().unwrap_or_else(|e| e.into_inner())[k] = Some(r);
                    if failed {
                        break;
                    }
                }
            });
        }
    });
    let slots = slots.into_inner().unwrap_or_else(|e| e.into_inner());
    let mut out = Vec::with_capacity(specs.len());
    for s in slots {
        match s {
            Some(Ok(x)) => out.push(x),
            Some(Err(e)) => return Err(e),
            // A worker stopped after an error in a later slot: report that error.
            None => {}
        }
    }
    if out.len() == specs.len() {
        Ok(out)
    } else {
        cancel.check()?;
        Err(PlanError::Infeasible {
            pointer: None,
            message: "a sortie could not be planned".into(),
        })
    }
}
