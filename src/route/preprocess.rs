//! The paper's preprocessing (section 5.2): isosceles corner cutting, then midpoint sampling.
//!
//! At a corner B between A and C, the path A-B-C becomes A-D-E-C, with D and E on the legs at the
//! waist length `l = d / (2 cos(beta/2))` from B (beta the direction change, d = |DE|), when DE
//! keeps the safety margin, l is at most half of each adjacent leg, beta lies between
//! [`MIN_TURN_RAD`] and pi - [`MIN_TURN_RAD`], and the corner is not marked `keep`. Corners are
//! cut against the original neighbours; a cut corner's label moves to the midpoint of DE.
//! Reading of Figure 5 and the conditions: docs/route.md.

use crate::math::Vec3;
use crate::scene::collision::CollisionWorld;

/// Corners turning less than this (or within this of a full reversal) are not cut.
pub const MIN_TURN_RAD: f64 = 1e-3;

/// Default tolerance of [`merge_duplicates`], metres.
pub const DUPLICATE_TOL_M: f64 = 1e-3;

/// The cut of corner B between A and C for base length `d`: `(D, E, beta, l)`, or `None` when the
/// corner is nearly straight, a reversal, or l does not fit in half of each leg.
pub fn corner_cut(a: &Vec3, b: &Vec3, c: &Vec3, d: f64) -> Option<(Vec3, Vec3, f64, f64)> {
    let (ab, bc) = (b - a, c - b);
    let (lab, lbc) = (ab.norm(), bc.norm());
    if !(lab > 0.0 && lbc > 0.0 && d > 0.0 && d.is_finite()) {
        return None;
    }
    let (u1, u2) = (ab / lab, bc / lbc);
    let beta = u1.dot(&u2).clamp(-1.0, 1.0).acos();
    if !(MIN_TURN_RAD..=std::f64::consts::PI - MIN_TURN_RAD).contains(&beta) {
        return None;
    }
    let l = d / (2.0 * (beta / 2.0).cos());
    if l > lab / 2.0 || l > lbc / 2.0 {
        return None;
    }
    Some((b - u1 * l, b + u2 * l, beta, l))
}

/// Corner cutting with base length `d_m` and midpoint sampling (see the module docs).
///
/// `keep[i]` (missing entries count as false) protects waypoint i from cutting. The first and last
/// waypoints are never cut. Consecutive duplicates are merged before the midpoints are sampled.
pub fn preprocess(
    world: &CollisionWorld,
    waypoints: &[Vec3],
    labels: &[Option<String>],
    keep: &[bool],
    d_m: f64,
    margin_m: f64,
) -> (Vec<Vec3>, Vec<Option<String>>) {
    let n = waypoints.len();
    let label = |i: usize| labels.get(i).cloned().flatten();
    // After cutting: points with labels, and for each a "label goes to the next midpoint" flag.
    let mut pts: Vec<Vec3> = Vec::with_capacity(2 * n);
    let mut lab: Vec<Option<String>> = Vec::with_capacity(2 * n);
    let mut carry: Vec<Option<String>> = Vec::with_capacity(2 * n);
    for i in 0..n {
        let b = waypoints[i];
        let cut = if i == 0 || i + 1 == n || keep.get(i).copied().unwrap_or(false) {
            None
        } else {
            corner_cut(&waypoints[i - 1], &b, &waypoints[i + 1], d_m)
                .filter(|(d, e, _, _)| world.segment_clearance_at_least(d, e, margin_m))
        };
        match cut {
            Some((d, e, _, _)) => {
                pts.push(d);
                lab.push(None);
                carry.push(label(i));
                pts.push(e);
                lab.push(None);
                carry.push(None);
            }
            None => {
                pts.push(b);
                lab.push(label(i));
                carry.push(None);
            }
        }
    }
    // Merge duplicates, keeping the carried labels with their segment's start.
    let mut mp: Vec<Vec3> = Vec::with_capacity(pts.len());
    let mut ml: Vec<Option<String>> = Vec::with_capacity(pts.len());
    let mut mc: Vec<Option<String>> = Vec::with_capacity(pts.len());
    for ((p, l), c) in pts.into_iter().zip(lab).zip(carry) {
        if let Some(q) = mp.last()
            && (p - q).norm() < DUPLICATE_TOL_M
        {
            let last = ml.len() - 1;
            if ml[last].is_none() {
                ml[last] = l;
            }
            // A carry on the dropped point belongs to the segment that now starts at the kept one.
            if c.is_some() {
                mc[last] = c;
            }
            continue;
        }
        mp.push(p);
        ml.push(l);
        mc.push(c);
    }
    // Midpoint sampling.
    let mut out_p = Vec::with_capacity(2 * mp.len());
    let mut out_l = Vec::with_capacity(2 * mp.len());
    for i in 0..mp.len() {
        out_p.push(mp[i]);
        out_l.push(ml[i].clone());
        if i + 1 < mp.len() {
            out_p.push((mp[i] + mp[i + 1]) / 2.0);
            out_l.push(mc[i].clone());
        }
    }
    (out_p, out_l)
}

/// Merges consecutive waypoints closer than `tol` metres: the first point is kept, and its label
/// (or, when it has none, the dropped point's label) survives. When both are labelled the first
/// label is kept.
pub fn merge_duplicates(
    waypoints: &[Vec3],
    labels: &[Option<String>],
    tol: f64,
) -> (Vec<Vec3>, Vec<Option<String>>) {
    let mut p: Vec<Vec3> = Vec::with_capacity(waypoints.len());
    let mut l: Vec<Option<String>> = Vec::with_capacity(waypoints.len());
    for (i, w) in waypoints.iter().enumerate() {
        let lab = labels.get(i).cloned().flatten();
        if let Some(q) = p.last()
            && (w - q).norm() < tol
        {
            let last = l.len() - 1;
            if l[last].is_none() {
                l[last] = lab;
            }
            continue;
        }
        p.push(*w);
        l.push(lab);
    }
    (p, l)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Obstacle;

    fn empty() -> CollisionWorld {
        CollisionWorld::from_obstacles(&[]).unwrap()
    }

    fn on_segment(p: &Vec3, a: &Vec3, b: &Vec3) -> bool {
        crate::math::point_segment_distance(p, a, b).0 < 1e-9
    }

    #[test]
    fn base_has_length_d_and_ends_on_the_legs() {
        let a = Vec3::new(0.0, 0.0, 0.0);
        let b = Vec3::new(20.0, 0.0, 0.0);
        for c in [
            Vec3::new(20.0, 20.0, 0.0),
            Vec3::new(35.0, 5.0, 3.0),
            Vec3::new(5.0, 12.0, -4.0),
        ] {
            let (d, e, beta, l) = corner_cut(&a, &b, &c, 3.0).unwrap();
            assert!(((d - e).norm() - 3.0).abs() < 1e-9);
            assert!(on_segment(&d, &a, &b) && on_segment(&e, &b, &c));
            assert!(((d - b).norm() - l).abs() < 1e-9 && ((e - b).norm() - l).abs() < 1e-9);
            // The apex angle D-B-E is the supplement of the direction change.
            let apex = (d - b).normalize().dot(&(e - b).normalize()).acos();
            assert!((apex - (std::f64::consts::PI - beta)).abs() < 1e-9);
        }
        // Straight and reversal corners are skipped.
        assert!(corner_cut(&a, &b, &Vec3::new(40.0, 0.0, 0.0), 3.0).is_none());
        assert!(corner_cut(&a, &b, &Vec3::new(0.0, 0.0, 0.0), 3.0).is_none());
        // l must fit in half of each leg: a 90 degree corner needs l = 3/sqrt2 = 2.12.
        assert!(corner_cut(&a, &b, &Vec3::new(20.0, 4.0, 0.0), 3.0).is_none());
        assert!(corner_cut(&a, &b, &Vec3::new(20.0, 4.3, 0.0), 3.0).is_some());
    }

    #[test]
    fn preprocess_cuts_labels_and_samples_midpoints() {
        let w = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(20.0, 0.0, 0.0),
            Vec3::new(20.0, 20.0, 0.0),
            Vec3::new(40.0, 20.0, 0.0),
        ];
        let labels = vec![
            Some("start".to_string()),
            Some("L1".to_string()),
            None,
            Some("end".to_string()),
        ];
        let (p, l) = preprocess(&empty(), &w, &labels, &[], 2.0, 1.0);
        // 4 points + 2 extra from two cuts = 6, plus 5 midpoints.
        assert_eq!(p.len(), 11);
        assert_eq!(l[0].as_deref(), Some("start"));
        assert_eq!(l[10].as_deref(), Some("end"));
        // The label of the cut corner sits on the midpoint of D-E, the closest point to B.
        let i = l.iter().position(|x| x.as_deref() == Some("L1")).unwrap();
        assert_eq!(i, 3);
        assert!(((p[2] - p[4]).norm() - 2.0).abs() < 1e-9);
        assert!((p[3] - (p[2] + p[4]) / 2.0).norm() < 1e-12);
        assert_eq!(l.iter().filter(|x| x.is_some()).count(), 3);
        // Keep protects the corner.
        let (p2, _) = preprocess(&empty(), &w, &labels, &[false, true], 2.0, 1.0);
        assert_eq!(p2.len(), 9);
        assert!(p2.contains(&w[1]));
    }

    #[test]
    fn cut_skipped_when_base_collides() {
        // A post inside the corner: the base D-E (on x - y = 17.88) passes 0.59 m from it.
        let post = Obstacle::Capsule {
            name: None,
            a: [19.5, 0.5, -5.0],
            b: [19.5, 0.5, 5.0],
            radius: 0.2,
        };
        let world = CollisionWorld::from_obstacles(&[post]).unwrap();
        let w = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(20.0, 0.0, 0.0),
            Vec3::new(20.0, 20.0, 0.0),
        ];
        let labels = vec![None, Some("B".to_string()), None];
        let (p, l) = preprocess(&world, &w, &labels, &[], 3.0, 1.0);
        assert_eq!(p.len(), 5);
        assert_eq!(p[2], w[1]);
        assert_eq!(l[2].as_deref(), Some("B"));
        // With a 0.5 m margin the base is clear and the corner is cut.
        let (p_half, _) = preprocess(&world, &w, &labels, &[], 3.0, 0.5);
        assert_eq!(p_half.len(), 7);
    }

    #[test]
    fn adjacent_cuts_share_a_point_and_are_merged() {
        // Legs of 6 m with 90 degree corners and d = 6/sqrt2*... l = 3 = half the middle leg.
        let d = 3.0 * 2f64.sqrt();
        let w = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(10.0, 0.0, 0.0),
            Vec3::new(10.0, 6.0, 0.0),
            Vec3::new(20.0, 6.0, 0.0),
        ];
        let (p, _) = preprocess(&empty(), &w, &[], &[], d, 1.0);
        for s in p.windows(2) {
            assert!((s[1] - s[0]).norm() > 1e-3);
        }
        // A, D1, E1=D2, E2, C: 5 points and 4 midpoints.
        assert_eq!(p.len(), 9);
        let (m, ml) = merge_duplicates(
            &[Vec3::zeros(), Vec3::new(0.0, 0.0, 1e-4), Vec3::x()],
            &[None, Some("a".into()), None],
            DUPLICATE_TOL_M,
        );
        assert_eq!(m.len(), 2);
        assert_eq!(ml[0].as_deref(), Some("a"));
    }
}
