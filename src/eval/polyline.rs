//! Polylines: nearest-point queries through a grid of the legs, length, and even resampling
//! by arc length.

use crate::math::{Vec3, point_segment_distance};

/// Nearest-point queries against a polyline, through a uniform grid of its legs.
pub struct PolylineIndex {
    pts: Vec<Vec3>,
    origin: Vec3,
    cell: f64,
    dims: [usize; 3],
    cells: Vec<Vec<u32>>,
}

impl PolylineIndex {
    pub fn new(pts: &[Vec3]) -> Self {
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        for p in pts {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if pts.is_empty() {
            lo = Vec3::zeros();
            hi = Vec3::zeros();
        }
        let ext = hi - lo;
        // About 4 m cells, but never more than ~64^3 of them.
        let cell = (ext.max() / 64.0).max(4.0);
        let dims = [0, 1, 2].map(|i| ((ext[i] / cell).floor() as usize + 1).min(1024));
        let mut cells = vec![Vec::new(); dims[0] * dims[1] * dims[2]];
        let mut idx = PolylineIndex {
            pts: pts.to_vec(),
            origin: lo,
            cell,
            dims,
            cells: Vec::new(),
        };
        for (k, w) in pts.windows(2).enumerate() {
            let (a, b) = (w[0].inf(&w[1]), w[0].sup(&w[1]));
            let (ca, cb) = (idx.cell_of(&a), idx.cell_of(&b));
            for i in ca[0]..=cb[0] {
                for j in ca[1]..=cb[1] {
                    for l in ca[2]..=cb[2] {
                        cells[idx.flat([i, j, l])].push(k as u32);
                    }
                }
            }
        }
        idx.cells = cells;
        idx
    }

    fn cell_of(&self, p: &Vec3) -> [usize; 3] {
        [0, 1, 2].map(|i| {
            let c = ((p[i] - self.origin[i]) / self.cell).floor();
            (c.max(0.0) as usize).min(self.dims[i] - 1)
        })
    }

    fn flat(&self, c: [usize; 3]) -> usize {
        (c[0] * self.dims[1] + c[1]) * self.dims[2] + c[2]
    }

    /// Distance from `p` to the nearest point of the polyline.
    pub fn distance(&self, p: &Vec3) -> f64 {
        match self.pts.len() {
            0 => f64::INFINITY,
            1 => (p - self.pts[0]).norm(),
            _ => self.nearest(p).0,
        }
    }

    fn leg_distance(&self, p: &Vec3, k: usize) -> f64 {
        point_segment_distance(p, &self.pts[k], &self.pts[k + 1]).0
    }

    /// [`Self::distance`] of every point of `pts`, which are consecutive samples of a path: each
    /// query starts from the distance r to the leg nearest the previous point, and only the cells
    /// that meet the cube of half-width r around the point can hold a nearer leg (a leg nearer than r
    /// has its nearest point, hence part of its box, inside that cube). The values are the same
    /// minima over the same leg distances as `distance` gives, with a search of a few cells instead
    /// of a cube of at least 3 x 3 x 3 cells.
    pub fn distances(&self, pts: &[Vec3]) -> Vec<f64> {
        if self.pts.len() < 2 {
            return pts.iter().map(|p| self.distance(p)).collect();
        }
        let mut hint: Option<usize> = None;
        pts.iter()
            .map(|p| {
                let Some(h) = hint else {
                    let (d, k) = self.nearest(p);
                    hint = Some(k);
                    return d;
                };
                let (mut best, mut bk) = (self.leg_distance(p, h), h);
                // Widened a little so that round-off at the cube's faces cannot hide a leg.
                let r = best * (1.0 + 1e-9) + 1e-9;
                if !r.is_finite() {
                    let (d, k) = self.nearest(p);
                    hint = Some(k);
                    return d;
                }
                let lo = self.cell_of(&(p - Vec3::repeat(r)));
                let hi = self.cell_of(&(p + Vec3::repeat(r)));
                for i in lo[0]..=hi[0] {
                    for j in lo[1]..=hi[1] {
                        for l in lo[2]..=hi[2] {
                            for &k in &self.cells[self.flat([i, j, l])] {
                                let d = self.leg_distance(p, k as usize);
                                if d < best {
                                    best = d;
                                    bk = k as usize;
                                }
                            }
                        }
                    }
                }
                hint = Some(bk);
                best
            })
            .collect()
    }

    /// The nearest leg of a polyline of at least two points: (distance, leg index).
    fn nearest(&self, p: &Vec3) -> (f64, usize) {
        let mut r = self.cell;
        loop {
            let lo = self.cell_of(&(p - Vec3::repeat(r)));
            let hi = self.cell_of(&(p + Vec3::repeat(r)));
            let mut best = f64::INFINITY;
            let mut best_k = 0;
            for i in lo[0]..=hi[0] {
                for j in lo[1]..=hi[1] {
                    for l in lo[2]..=hi[2] {
                        for &k in &self.cells[self.flat([i, j, l])] {
                            let d = self.leg_distance(p, k as usize);
                            if d < best {
                                best = d;
                                best_k = k as usize;
                            }
                        }
                    }
                }
            }
            // Every leg within `best` of p has its box inside the searched cube when best <= r; and
            // once the cube covers the whole grid, everything was searched.
            let covers_all = lo.iter().all(|&c| c == 0)
                && (0..3).all(|i| hi[i] == self.dims[i] - 1)
                && (0..3).all(|i| {
                    p[i] - r <= self.origin[i]
                        && p[i] + r >= self.origin[i] + self.cell * self.dims[i] as f64
                });
            if best <= r || covers_all {
                return (best, best_k);
            }
            r *= 2.0;
        }
    }
}

/// Total length of a polyline.
pub fn polyline_length(pts: &[Vec3]) -> f64 {
    pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// `n` points spaced evenly by arc length along a polyline (both ends included).
pub fn resample_by_arc_length(pts: &[Vec3], n: usize) -> Vec<Vec3> {
    if pts.is_empty() || n == 0 {
        return Vec::new();
    }
    if n == 1 || pts.len() == 1 {
        return vec![pts[0]; n];
    }
    let mut cum = Vec::with_capacity(pts.len());
    cum.push(0.0);
    for w in pts.windows(2) {
        cum.push(cum.last().unwrap() + (w[1] - w[0]).norm());
    }
    let total = *cum.last().unwrap();
    let mut out = Vec::with_capacity(n);
    let mut k = 0;
    for i in 0..n {
        let s = total * i as f64 / (n - 1) as f64;
        while k + 2 < cum.len() && cum[k + 1] < s {
            k += 1;
        }
        let len = cum[k + 1] - cum[k];
        let u = if len > 0.0 {
            ((s - cum[k]) / len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(pts[k] + (pts[k + 1] - pts[k]) * u);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::dense::DenseSamples;
    use crate::eval::testing::wiggly;

    #[test]
    fn polyline_index_matches_brute_force() {
        let mut rng = crate::rng::SplitMix64::new(7);
        let pts: Vec<Vec3> = (0..60)
            .map(|_| {
                Vec3::new(
                    rng.uniform(0.0, 200.0),
                    rng.uniform(80.0, 110.0),
                    rng.uniform(0.0, 70.0),
                )
            })
            .collect();
        let idx = PolylineIndex::new(&pts);
        for _ in 0..500 {
            let p = Vec3::new(
                rng.uniform(-50.0, 250.0),
                rng.uniform(0.0, 200.0),
                rng.uniform(-10.0, 90.0),
            );
            let brute = pts
                .windows(2)
                .map(|w| point_segment_distance(&p, &w[0], &w[1]).0)
                .fold(f64::INFINITY, f64::min);
            assert!((idx.distance(&p) - brute).abs() < 1e-12, "{p:?}");
        }
    }

    #[test]
    fn resampling_is_even_and_keeps_the_ends() {
        let pts = [
            Vec3::zeros(),
            Vec3::new(10.0, 0.0, 0.0),
            Vec3::new(10.0, 30.0, 0.0),
        ];
        let r = resample_by_arc_length(&pts, 5);
        assert_eq!(r.len(), 5);
        assert!((r[0] - pts[0]).norm() < 1e-12 && (r[4] - pts[2]).norm() < 1e-12);
        assert!((r[1] - Vec3::new(10.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((r[2] - Vec3::new(10.0, 10.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn batched_distances_are_the_single_queries_bit_for_bit() {
        let (t, pts) = wiggly(11, 25);
        let dense = DenseSamples::new(&t, 0.05);
        let idx = PolylineIndex::new(&pts);
        let batch = idx.distances(&dense.pos);
        assert_eq!(batch.len(), dense.len());
        for (p, d) in dense.pos.iter().zip(&batch) {
            assert_eq!(d.to_bits(), idx.distance(p).to_bits(), "{p:?}");
        }
    }
}
