//! Long straight legs cut into equal pieces, so that `quayplan` can cruise at vmax between
//! corners: one degree-7 piece that starts and ends slow cannot. Why these lengths, with the
//! figures they come from: docs/pipeline.md.

use crate::math::Vec3;

/// How long a `quayplan` piece may be, in units of vmax^2 / amax (12 m at 6 m/s and 3 m/s^2).
///
/// One degree-7 piece that starts and ends slow peaks at 35/16 of its mean speed, so it cannot
/// cruise; pieces joined on the straight leg can, and the exact corridor keeps them on it. Shorter
/// pieces gain little more for a much larger QP, because the sharp corners then set the pace.
const SPLIT_LENGTH_ACCEL_UNITS: f64 = 1.25;
/// The split adds at most as many pieces as the route has legs, but at least `SPLIT_MIN_ADDED`
/// and at most `SPLIT_MAX_ADDED`, so the QP grows by a bounded amount whatever the route's size
/// and the limits, while a short mission of long legs can still cruise.
const SPLIT_MIN_ADDED: usize = 64;
const SPLIT_MAX_ADDED: usize = 256;
/// No piece is made shorter than this, whatever the limits: slow, agile vehicles gain nothing from
/// pieces of millimetres, and the engine refuses legs under 1 mm.
const SPLIT_MIN_PIECE_M: f64 = 1.0;

/// The piece length for `split_long_legs`: `SPLIT_LENGTH_ACCEL_UNITS` vmax^2/amax, at least
/// `SPLIT_MIN_PIECE_M`, lengthened (doubled) until the split adds no more than its budget of pieces.
pub(super) fn split_length_m(pts: &[Vec3], vmax_mps: f64, amax_mps2: f64) -> f64 {
    let legs = pts.len().saturating_sub(1);
    let budget = legs + legs.clamp(SPLIT_MIN_ADDED, SPLIT_MAX_ADDED);
    let pieces = |m: f64| -> f64 {
        pts.windows(2)
            .map(|w| ((w[1] - w[0]).norm() / m).ceil().max(1.0))
            .sum()
    };
    let mut m = (SPLIT_LENGTH_ACCEL_UNITS * vmax_mps * vmax_mps / amax_mps2).max(SPLIT_MIN_PIECE_M);
    // Each doubling about halves the pieces; 64 doublings outgrow any finite leg.
    for _ in 0..64 {
        if !(m.is_finite() && m > 0.0) || pieces(m) <= budget as f64 {
            break;
        }
        m *= 2.0;
    }
    if m.is_finite() && m > 0.0 {
        m
    } else {
        f64::INFINITY
    }
}

/// Splits every leg longer than `max_m` into equal pieces joined by unlabelled points on the leg.
pub(super) fn split_long_legs(
    pts: &[Vec3],
    labels: &[Option<String>],
    max_m: f64,
) -> (Vec<Vec3>, Vec<Option<String>>) {
    let mut out = Vec::with_capacity(pts.len());
    let mut out_labels = Vec::with_capacity(pts.len());
    for (k, p) in pts.iter().enumerate() {
        if k > 0 {
            let a = pts[k - 1];
            let n = ((p - a).norm() / max_m).ceil();
            if n.is_finite() && n > 1.0 {
                for j in 1..n as usize {
                    out.push(a + (p - a) * (j as f64 / n));
                    out_labels.push(None);
                }
            }
        }
        out.push(*p);
        out_labels.push(labels[k].clone());
    }
    (out, out_labels)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_legs_split_into_equal_pieces_on_the_leg() {
        let pts = vec![
            Vec3::new(0.0, 0.0, 5.0),
            Vec3::new(30.0, 0.0, 5.0),
            Vec3::new(30.0, 4.0, 5.0),
        ];
        let labels = vec![Some("A".into()), Some("B".into()), None];
        let (out, l) = split_long_legs(&pts, &labels, 12.0);
        // 30 m becomes three 10 m pieces; the 4 m leg stays whole.
        assert_eq!(out.len(), 5);
        assert_eq!(
            l,
            vec![Some("A".into()), None, None, Some("B".into()), None]
        );
        for (k, p) in out[..4].iter().enumerate() {
            assert!((p - Vec3::new(10.0 * k as f64, 0.0, 5.0)).norm() < 1e-12);
        }
        assert_eq!(out[4], pts[2]);
        // No split when nothing is longer than the piece length, or when it is infinite.
        assert_eq!(split_long_legs(&pts, &labels, 30.0).0, pts);
        assert_eq!(split_long_legs(&pts, &labels, f64::INFINITY).0, pts);
    }

    #[test]
    fn the_split_length_follows_the_limits_and_keeps_to_its_budget() {
        let pts = vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(100.0, 0.0, 0.0)];
        // 1.25 vmax^2/amax: 15 m at 6 m/s and 3 m/s^2.
        assert_eq!(split_length_m(&pts, 6.0, 3.0), 15.0);
        // ... unless that adds more pieces than the budget: 1 km at 15 m is 67 pieces, 66 more
        // than the one leg, over the 64 a route may always add; 30 m makes 34.
        let km = vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(1000.0, 0.0, 0.0)];
        assert_eq!(split_length_m(&km, 6.0, 3.0), 30.0);
        // A huge route or tiny limits: lengthened until the pieces fit the budget.
        let huge: Vec<Vec3> = (0..2000)
            .map(|k| Vec3::new(1e6 * (k % 2) as f64, k as f64, 0.0))
            .collect();
        let m = split_length_m(&huge, 0.1, 100.0);
        let (out, _) = split_long_legs(&huge, &vec![None; huge.len()], m);
        assert!(out.len() <= huge.len() + SPLIT_MAX_ADDED, "{}", out.len());
        assert!(m.is_finite());
        // A slow, agile vehicle (1.25 x 0.01 / 100 = 0.125 mm): no piece under 1 m, so a route of
        // 2 mm legs stays as it is rather than being cut below the engine's 1 mm minimum leg.
        let tiny: Vec<Vec3> = (0..100)
            .map(|k| Vec3::new(0.002 * k as f64, 0.0, 0.0))
            .collect();
        let m = split_length_m(&tiny, 0.1, 100.0);
        assert_eq!(m, SPLIT_MIN_PIECE_M);
        assert_eq!(split_long_legs(&tiny, &vec![None; tiny.len()], m).0, tiny);
        let (out, _) = split_long_legs(&pts, &[None, None], split_length_m(&pts, 0.1, 100.0));
        // 100 m in 1 m pieces would be 100, over the 65 the budget allows: 2 m pieces, 50 of them.
        assert_eq!(out.len(), 51);
    }
}
