//! The mission a waypoint autopilot flies, chosen from the trajectory: a vertical take-off to
//! `params.takeoff_height_m` over the pad (where the trajectory climbs lower than that, the
//! mission comes back down the pad's column to where the trajectory leaves it), waypoints whose
//! straight legs stay within the export tolerance of the trajectory, the inspected points (where
//! the vehicle looks at the structure and takes a photo), and the landing.
//!
//! Every ground station format (`mavlink.rs`, `wpml.rs`) and the map formats draw on the one
//! [`Mission`] built here, so they agree on the points.

use crate::math::{Vec3, v3};
use crate::pipeline::PlanResult;
use crate::scene::Scene;

/// How long the vehicle holds at an inspected point that the plan dwells at (the trajectory stops
/// there; the hold gives the camera time to settle and shoot).
pub const DWELL_HOLD_S: f64 = 2.0;
/// Most trajectory samples the waypoint selection looks at; a longer plan is sampled more coarsely.
pub const MAX_SELECTION_SAMPLES: usize = 100_000;
/// A speed change is written when the leg speed differs from the last one by more than this.
pub const SPEED_STEP_MPS: f64 = 0.1;
/// The slowest speed a mission asks for.
pub const MIN_SPEED_MPS: f64 = 0.1;
/// The speed of the leg from the top of the take-off climb back down the pad's column to the
/// trajectory (where the trajectory climbs lower than the take-off height): a leg the trajectory
/// does not fly, so it has no speed of its own. PX4 climbs at `MPC_TKO_SPEED` 1.5 m/s by default;
/// this descent near the quay is slower.
pub const COLUMN_SPEED_MPS: f64 = 1.0;

/// What a mission vertex is for.
#[derive(Clone, Debug, PartialEq)]
pub enum VertexKind {
    /// The take-off point (the trajectory's start).
    Start,
    /// Directly above the start: where the trajectory leaves the vertical take-off line.
    TakeoffTop,
    /// A waypoint that only shapes the path.
    Waypoint,
    /// An inspected point: look at `target` (the vulnerable point on the structure) and shoot.
    Inspection {
        id: String,
        target: Vec3,
        hold_s: f64,
    },
    /// Directly above the end: where the trajectory joins the vertical landing line.
    LandTop,
    /// The landing point (the trajectory's end).
    End,
}

/// One mission vertex, in the local frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Vertex {
    pub position: Vec3,
    /// The trajectory time the vertex stands for.
    pub t_s: f64,
    /// The trajectory's yaw at `t_s` (radians from +x, counter-clockwise).
    pub yaw_rad: f64,
    /// Mean speed along the trajectory from the previous vertex to this one (0 for the first).
    pub speed_in_mps: f64,
    pub kind: VertexKind,
}

/// The mission: vertices in flight order, first `Start`, last `End`.
#[derive(Clone, Debug, PartialEq)]
pub struct Mission {
    pub vertices: Vec<Vertex>,
    /// The tolerance the legs were chosen with, metres.
    pub tolerance_m: f64,
    /// The trajectory samples the legs were checked against (time, position): from where the
    /// mission joins the trajectory after its take-off climb.
    pub samples: Vec<(f64, Vec3)>,
    /// The height above the pad of the take-off climb, metres.
    pub takeoff_height_m: f64,
}

/// The points the plan inspects, in flight order: (vulnerable-point id, inspection position,
/// trajectory time). From `PlanResult.inspections` (only those within the inspection tolerance);
/// a result without inspections (older results) derives them from the route's labels.
pub fn inspected_points(result: &PlanResult) -> Vec<(String, [f64; 3], f64)> {
    if !result.inspections.is_empty() {
        let mut out: Vec<(String, [f64; 3], f64)> = result
            .inspections
            .iter()
            .filter(|i| i.inspected)
            .map(|i| (i.id.clone(), i.position, i.time_s))
            .collect();
        out.sort_by(|a, b| a.2.total_cmp(&b.2));
        return out;
    }
    from_route_labels(result)
}

/// [`inspected_points`] for a result without `inspections`: every labelled route point but
/// "start" and "end", at the trajectory joint that passes it (or its closest approach).
fn from_route_labels(result: &PlanResult) -> Vec<(String, [f64; 3], f64)> {
    let traj = &result.trajectory;
    if traj.is_empty() {
        return Vec::new();
    }
    let knots = traj.knots();
    let joints = traj.joints();
    let ev = traj.evaluator();
    let duration = traj.duration_s();
    let mut out = Vec::new();
    let mut next_joint = 0usize;
    let mut t_min = 0.0;
    for (p, label) in result.route.waypoints.iter().zip(&result.route.labels) {
        let Some(id) = label.as_deref() else { continue };
        let target = v3(*p);
        // The trajectory passes its joints exactly; a labelled route point is one of them, unless
        // the method cut the corner (then take the closest approach after the last point).
        let hit = (next_joint..joints.len()).find(|&j| (joints[j] - target).norm() < 1e-3);
        let t = match hit {
            Some(j) => {
                next_joint = j + 1;
                knots[j]
            }
            None => {
                let n = 4_000usize;
                let mut best = (f64::INFINITY, t_min);
                for k in 0..=n {
                    let t = t_min + (duration - t_min) * k as f64 / n as f64;
                    let d = (ev.eval(t, 0) - target).norm();
                    if d < best.0 {
                        best = (d, t);
                    }
                }
                next_joint = knots.partition_point(|&k| k <= best.1);
                best.1
            }
        };
        t_min = t;
        if id != "start" && id != "end" {
            out.push((id.to_string(), *p, t));
        }
    }
    out
}

/// Distance from `p` to the segment `a`-`b`.
pub fn point_segment_distance(p: &Vec3, a: &Vec3, b: &Vec3) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let u = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * u)).norm()
}

/// The largest distance from a trajectory sample to the leg of the mission that spans its time.
/// Samples before the first or after the last vertex time are measured to the end vertices.
pub fn max_leg_deviation(mission: &Mission, samples: &[(f64, Vec3)]) -> f64 {
    let v = &mission.vertices;
    if v.is_empty() {
        return f64::NAN;
    }
    let mut k = 0usize;
    let mut worst: f64 = 0.0;
    for (t, p) in samples {
        while k + 2 < v.len() && *t > v[k + 1].t_s {
            k += 1;
        }
        let d = if v.len() == 1 {
            (p - v[0].position).norm()
        } else {
            // At a vertex time both neighbouring legs contain the sample; take the nearer.
            let mut d = point_segment_distance(p, &v[k].position, &v[k + 1].position);
            if k + 2 < v.len() && *t >= v[k + 1].t_s {
                d = d.min(point_segment_distance(
                    p,
                    &v[k + 1].position,
                    &v[k + 2].position,
                ));
            }
            d
        };
        worst = worst.max(d);
    }
    worst
}

/// The effective tolerance: `params.export_tolerance_m`, never more than the corridor width (the
/// request resolution reports it so; older records may not have).
pub fn tolerance_m(result: &PlanResult) -> f64 {
    let tol = result.params.export_tolerance_m;
    let w = result.params.corridor_width_m;
    let tol = if tol.is_finite() && tol > 0.0 {
        tol
    } else {
        0.2
    };
    if w.is_finite() && w > 0.0 {
        tol.min(w)
    } else {
        tol
    }
}

/// Builds the mission of a plan. Every labelled route point is a vertex at its time; those that
/// are vulnerable points of the scene are inspections, whose ROI target is the point on the
/// structure.
pub fn build(result: &PlanResult, scene: &Scene) -> Mission {
    build_with_takeoff(result, scene, takeoff_height_m(result))
}

/// [`build`] with a take-off climb of `takeoff_height_m` over the pad (0: the trajectory's own).
pub fn build_with_takeoff(result: &PlanResult, scene: &Scene, takeoff_height_m: f64) -> Mission {
    let tol = tolerance_m(result);
    let traj = &result.trajectory;
    let duration = traj.duration_s();
    if traj.is_empty() || !duration.is_finite() {
        return Mission {
            vertices: Vec::new(),
            tolerance_m: tol,
            samples: Vec::new(),
            takeoff_height_m,
        };
    }
    // Half the output step, so that the samples of `sample_dt_s` (setpoints.csv) are among them.
    let mut dt = 0.5 * result.params.sample_dt_s.min(0.1);
    if !(dt.is_finite() && dt > 0.0) {
        dt = 0.05;
    }
    while duration / dt > MAX_SELECTION_SAMPLES as f64 {
        dt *= 2.0;
    }
    let ev = traj.evaluator();
    let mut samples: Vec<(f64, Vec3)> = traj
        .sample(dt)
        .into_iter()
        .map(|s| (s.t, s.state.pos))
        .collect();
    // Forced vertices at the inspected points' times (inserted as samples of their own), where
    // the trajectory is then: its closest approach to the point, which `fastest` may round off the
    // point itself by up to the inspection tolerance (the target stays the structure's point).
    let dwell = &result.params.dwell;
    let mut forced: Vec<(usize, VertexKind)> = Vec::new();
    for (id, _, t) in inspected_points(result) {
        let at = ev.eval(t, 0);
        let k = samples.partition_point(|(ts, _)| *ts < t);
        let k = if k < samples.len() && samples[k].0 == t {
            samples[k].1 = at;
            k
        } else {
            samples.insert(k, (t, at));
            k
        };
        // A waypoint the request gave by coordinates ("wp3") is flown through, not inspected.
        let Some(vp) = scene.vulnerable_points.iter().find(|v| v.id == id) else {
            forced.push((k, VertexKind::Waypoint));
            continue;
        };
        let target = v3(vp.position);
        let hold_s = if dwell.contains(&id) {
            DWELL_HOLD_S
        } else {
            0.0
        };
        // Later inserts land after the earlier forced indices (the points come in time order), so
        // those stay valid.
        forced.push((k, VertexKind::Inspection { id, target, hold_s }));
    }
    let last = samples.len() - 1;
    let first_forced = forced.first().map_or(last, |f| f.0);
    let last_forced = forced.last().map_or(0, |f| f.0);

    // Take-off: the trajectory rises along the start's vertical until it leaves it by `tol`.
    let p0 = samples[0].1;
    let horiz = |a: &Vec3, b: &Vec3| (a.x - b.x).hypot(a.y - b.y);
    let mut s_up = 0usize;
    while s_up < first_forced.min(last) && horiz(&samples[s_up + 1].1, &p0) <= tol {
        s_up += 1;
    }
    let mut top_z = samples[..=s_up].iter().map(|s| s.1.z).fold(p0.z, f64::max);
    // A climb lower than the take-off height: climb to it over the pad, then back down the pad's
    // column to where the trajectory leaves it, and follow the trajectory from there. Joining it
    // further on (where it first reaches that height) would cut the corners it flies around: the
    // default crane's first leg passes a crane leg half a metre above the quay.
    let mut rejoin = None;
    if top_z < p0.z + takeoff_height_m && s_up > 0 {
        top_z = p0.z + takeoff_height_m;
        rejoin = Some(s_up);
    }
    // Landing: the same backwards from the end.
    let pe = samples[last].1;
    let mut s_down = last;
    while s_down > last_forced.max(s_up) && horiz(&samples[s_down - 1].1, &pe) <= tol {
        s_down -= 1;
    }
    let down_z = samples[s_down..].iter().map(|s| s.1.z).fold(pe.z, f64::max);

    // Anchors: (sample index, vertex position, kind), in order.
    let mut anchors: Vec<(usize, Vec3, VertexKind)> = vec![(0, p0, VertexKind::Start)];
    if s_up > 0 && top_z > p0.z {
        anchors.push((s_up, Vec3::new(p0.x, p0.y, top_z), VertexKind::TakeoffTop));
        if let Some(j) = rejoin {
            anchors.push((j, samples[j].1, VertexKind::Waypoint));
        }
    }
    for (k, kind) in forced {
        if anchors.last().is_some_and(|a| a.0 >= k) && k != 0 {
            // An inspection within the take-off climb: it becomes its own vertex anyway.
            anchors.retain(|a| a.0 < k);
        }
        anchors.push((k, samples[k].1, kind));
    }
    if s_down < last && down_z > pe.z && anchors.last().is_some_and(|a| a.0 < s_down) {
        anchors.push((s_down, Vec3::new(pe.x, pe.y, down_z), VertexKind::LandTop));
    }
    if anchors.last().is_some_and(|a| a.0 < last) {
        anchors.push((last, pe, VertexKind::End));
    } else if let Some(a) = anchors.last_mut() {
        a.2 = VertexKind::End;
    }

    // Between anchors: the greedy split. From vertex a at sample i, extend the leg to the farthest
    // sample j (up to the next anchor) such that every sample i..=j lies within tol of a-p_j.
    let mut verts: Vec<(usize, Vec3, VertexKind)> = Vec::new();
    for w in anchors.windows(2) {
        let (i0, a0, k0) = &w[0];
        let (i1, a1, _) = &w[1];
        if verts.is_empty() {
            verts.push((*i0, *a0, k0.clone()));
        }
        let (mut i, mut a) = (*i0, *a0);
        // The take-off climb is one vertical leg, whatever the trajectory does beside it.
        let climb = w[1].2 == VertexKind::TakeoffTop;
        while i < *i1 && !climb {
            let end_pos = |j: usize| if j == *i1 { *a1 } else { samples[j].1 };
            let fits = |j: usize| {
                let b = end_pos(j);
                samples[i..=j]
                    .iter()
                    .all(|s| point_segment_distance(&s.1, &a, &b) <= tol)
            };
            if fits(*i1) {
                break;
            }
            let mut j = i + 1;
            while j + 1 < *i1 && fits(j + 1) {
                j += 1;
            }
            verts.push((j, samples[j].1, VertexKind::Waypoint));
            i = j;
            a = samples[j].1;
        }
        verts.push(w[1].clone());
    }
    if verts.is_empty() {
        verts.push(anchors[0].clone());
    }

    // Times, yaws and the trajectory's mean speed on each leg.
    let mut arc = vec![0.0; samples.len()];
    for k in 1..samples.len() {
        arc[k] = arc[k - 1] + (samples[k].1 - samples[k - 1].1).norm();
    }
    let mut vertices = Vec::with_capacity(verts.len());
    let mut prev: Option<usize> = None;
    for (i, position, kind) in verts {
        let t_s = samples[i].0;
        let speed_in_mps = match prev {
            Some(p) if samples[i].0 > samples[p].0 => {
                ((arc[i] - arc[p]) / (samples[i].0 - samples[p].0)).max(MIN_SPEED_MPS)
            }
            // The leg down the pad's column from the take-off height to the trajectory, which
            // the trajectory does not fly: at the column speed.
            Some(_) => COLUMN_SPEED_MPS,
            None => 0.0,
        };
        prev = Some(i);
        vertices.push(Vertex {
            position,
            t_s,
            yaw_rad: ev.state(t_s).yaw,
            speed_in_mps,
            kind,
        });
    }
    // The climb replaces the trajectory's own start: the legs follow it from the rejoin on.
    let samples = match rejoin {
        Some(j) => samples.split_off(j),
        None => samples,
    };
    Mission {
        vertices,
        tolerance_m: tol,
        samples,
        takeoff_height_m,
    }
}

/// `params.takeoff_height_m`, or its default when not a usable height.
pub fn takeoff_height_m(result: &PlanResult) -> f64 {
    let h = result.params.takeoff_height_m;
    if h.is_finite() && h > 0.0 {
        h
    } else {
        crate::params::DEFAULT_TAKEOFF_HEIGHT_M
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::testing;
    use crate::fixtures;

    #[test]
    fn legs_stay_within_the_tolerance_at_every_sample() {
        let scene = fixtures::scene();
        for tol in [0.05, 0.2, 0.5] {
            let mut plan = testing::plan_with(6);
            plan.params.export_tolerance_m = tol;
            let m = build(&plan, &scene);
            assert_eq!(m.tolerance_m, tol.min(plan.params.corridor_width_m));
            assert!(matches!(m.vertices[0].kind, VertexKind::Start));
            assert!(matches!(m.vertices.last().unwrap().kind, VertexKind::End));
            assert!(m.vertices.windows(2).all(|w| w[1].t_s >= w[0].t_s));
            let worst = max_leg_deviation(&m, &m.samples);
            assert!(worst <= m.tolerance_m + 1e-9, "tol {tol}: {worst}");
            // Denser than the selection's samples too (within a centimetre).
            let dense: Vec<(f64, Vec3)> = plan
                .trajectory
                .sample(0.01)
                .into_iter()
                .map(|s| (s.t, s.state.pos))
                .filter(|(t, _)| *t >= m.samples[0].0)
                .collect();
            assert!(max_leg_deviation(&m, &dense) <= m.tolerance_m + 0.01);
            // The climb: straight up over the pad to the take-off height, then the trajectory
            // where it leaves the pad's column (a trajectory climbing higher there is joined at the
            // top of its climb).
            let (v0, v1, v2) = (&m.vertices[0], &m.vertices[1], &m.vertices[2]);
            assert_eq!(v1.kind, VertexKind::TakeoffTop);
            assert_eq!(
                (v1.position.x, v1.position.y),
                (v0.position.x, v0.position.y)
            );
            assert!((v1.position.z - v0.position.z - plan.params.takeoff_height_m).abs() < 1e-9);
            assert_eq!(v2.position, m.samples[0].1);
            let across = (v2.position.x - v0.position.x).hypot(v2.position.y - v0.position.y);
            assert!(across <= m.tolerance_m + 1e-9, "{across}");
            assert!(v2.speed_in_mps == COLUMN_SPEED_MPS || v2.position.z >= v1.position.z);
            // Fewer vertices than samples: the legs simplify the curve.
            assert!(
                m.vertices.len() * 5 < m.samples.len(),
                "{}",
                m.vertices.len()
            );
        }
        // A tighter tolerance needs at least as many vertices.
        let mut a = testing::plan_with(6);
        a.params.export_tolerance_m = 0.05;
        let mut b = a.clone();
        b.params.export_tolerance_m = 0.5;
        assert!(build(&a, &scene).vertices.len() >= build(&b, &scene).vertices.len());
    }

    #[test]
    fn coordinate_waypoints_are_flown_through_not_inspected() {
        let mut plan = testing::plan_with(6);
        plan.route.labels[2] = Some("wp2".into());
        plan.inspections.clear(); // the route-label path, where a "wpN" label is seen
        let m = build(&plan, &fixtures::scene());
        let t2 = plan.trajectory.knots()[2];
        let v = m.vertices.iter().find(|v| v.t_s == t2).unwrap();
        assert_eq!(v.kind, VertexKind::Waypoint);
        let ids: Vec<&str> = m
            .vertices
            .iter()
            .filter_map(|v| match &v.kind {
                VertexKind::Inspection { id, .. } => Some(id.as_str()),
                _ => None,
            })
            .collect();
        assert_eq!(ids, ["L4"]);
    }

    #[test]
    fn only_inspected_points_get_an_inspection_and_in_time_order() {
        let mut plan = testing::plan_with(6);
        let all: Vec<String> = plan.inspections.iter().map(|i| i.id.clone()).collect();
        assert!(all.len() >= 2, "{all:?}");
        plan.inspections[0].inspected = false;
        plan.inspections[0].closest_approach_m = 3.0;
        plan.inspections.reverse();
        let got: Vec<String> = inspected_points(&plan).into_iter().map(|p| p.0).collect();
        assert_eq!(got, all[1..]);
    }

    #[test]
    fn the_tolerance_never_exceeds_the_corridor() {
        let mut plan = testing::plan_with(3);
        plan.params.corridor_width_m = 0.1;
        plan.params.export_tolerance_m = 0.2;
        assert_eq!(tolerance_m(&plan), 0.1);
    }

    #[test]
    fn inspected_points_come_from_the_route_labels_in_time_order() {
        let mut plan = testing::plan_with(6);
        plan.inspections.clear(); // a result from before inspections existed
        let pts = inspected_points(&plan);
        let labelled: Vec<&str> = plan
            .route
            .labels
            .iter()
            .flatten()
            .map(String::as_str)
            .filter(|l| *l != "start" && *l != "end")
            .collect();
        assert_eq!(
            pts.iter().map(|p| p.0.as_str()).collect::<Vec<_>>(),
            labelled
        );
        assert!(!pts.is_empty());
        for (_, p, t) in &pts {
            assert!((plan.trajectory.position(*t) - v3(*p)).norm() < 0.05);
        }
        assert!(pts.windows(2).all(|w| w[1].2 >= w[0].2));
        // Every inspected point is a mission vertex at its time and position.
        let m = build(&plan, &fixtures::scene());
        for (id, p, t) in &pts {
            let v = m
                .vertices
                .iter()
                .find(|v| matches!(&v.kind, VertexKind::Inspection { id: i, .. } if i == id))
                .unwrap();
            assert_eq!(v.t_s, *t);
            assert!((v.position - plan.trajectory.position(*t)).norm() < 1e-9);
            assert!((v.position - v3(*p)).norm() < 0.05);
        }
    }
}
