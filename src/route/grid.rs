//! The occupancy grid over the flight volume, inflated by the safety margin, evaluated lazily.
//!
//! Cells are cubes of side `resolution`; a cell is represented by its centre. Along each axis the
//! volume holds `n = max(1, floor(extent / resolution))` centres, centred in the volume, so every
//! centre lies inside it. A cell is free when its centre's clearance is at least the threshold;
//! nothing is rasterised up front: each cell is asked once, on first use, and the answer cached
//! in one byte.

use crate::math::Vec3;
use crate::scene::FlightVolume;
use crate::scene::collision::CollisionWorld;

/// The lattice of cell centres over a flight volume.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    /// Centre of cell (0, 0, 0).
    pub origin: Vec3,
    pub resolution: f64,
    pub dims: [usize; 3],
}

/// The grid would hold more cells than allowed (or the resolution is not positive and finite).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridTooLarge {
    pub cells: u64,
}

impl Grid {
    /// The grid over `volume` at `resolution`, unless it has more than `max_cells` cells.
    pub fn new(
        volume: &FlightVolume,
        resolution: f64,
        max_cells: u64,
    ) -> Result<Self, GridTooLarge> {
        if !resolution.is_finite() || resolution <= 0.0 {
            return Err(GridTooLarge { cells: u64::MAX });
        }
        let (lo, hi) = volume.bounds();
        let mut dims = [1usize; 3];
        let mut origin = Vec3::zeros();
        let mut cells: f64 = 1.0;
        for i in 0..3 {
            let ext = (hi[i] - lo[i]).max(0.0);
            let n = (ext / resolution).floor().max(1.0);
            cells *= n;
            if !n.is_finite() || cells > max_cells as f64 || cells > u32::MAX as f64 - 2.0 {
                return Err(GridTooLarge {
                    cells: if cells.is_finite() {
                        cells as u64
                    } else {
                        u64::MAX
                    },
                });
            }
            dims[i] = n as usize;
            origin[i] = lo[i] + (ext - (n - 1.0) * resolution) / 2.0;
        }
        Ok(Self {
            origin,
            resolution,
            dims,
        })
    }

    pub fn cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    #[inline]
    pub fn index(&self, c: [usize; 3]) -> usize {
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    #[inline]
    pub fn coords(&self, idx: usize) -> [usize; 3] {
        let i = idx % self.dims[0];
        let r = idx / self.dims[0];
        [i, r % self.dims[1], r / self.dims[1]]
    }

    #[inline]
    pub fn centre(&self, idx: usize) -> Vec3 {
        let c = self.coords(idx);
        self.origin + Vec3::new(c[0] as f64, c[1] as f64, c[2] as f64) * self.resolution
    }

    /// The cell `c + d`, if inside the grid.
    #[inline]
    pub fn offset(&self, c: [usize; 3], d: [i32; 3]) -> Option<[usize; 3]> {
        let mut out = [0usize; 3];
        for i in 0..3 {
            let v = c[i] as i64 + d[i] as i64;
            if v < 0 || v >= self.dims[i] as i64 {
                return None;
            }
            out[i] = v as usize;
        }
        Some(out)
    }

    /// The cells whose centres lie within `radius` of `p`, in index order.
    pub fn cells_near(&self, p: &Vec3, radius: f64) -> Vec<usize> {
        let mut lo = [0usize; 3];
        let mut hi = [0usize; 3];
        for i in 0..3 {
            let a = ((p[i] - radius - self.origin[i]) / self.resolution).ceil();
            let b = ((p[i] + radius - self.origin[i]) / self.resolution).floor();
            if b < 0.0 || a > (self.dims[i] - 1) as f64 || a > b {
                return Vec::new();
            }
            lo[i] = a.max(0.0) as usize;
            hi[i] = b.min((self.dims[i] - 1) as f64) as usize;
        }
        let mut out = Vec::new();
        for k in lo[2]..=hi[2] {
            for j in lo[1]..=hi[1] {
                for i in lo[0]..=hi[0] {
                    let idx = self.index([i, j, k]);
                    if (self.centre(idx) - p).norm() <= radius {
                        out.push(idx);
                    }
                }
            }
        }
        out
    }
}

const UNKNOWN: u8 = 0;
const FREE: u8 = 1;
const BLOCKED: u8 = 2;

/// Cells per block edge: obstacles that can matter are listed once per block of BLOCK^3 cells.
const BLOCK: usize = 8;

/// Which cells are free at one clearance threshold, asked lazily and cached.
///
/// The grid is also divided into blocks of `BLOCK`^3 cells; on the first query in a block the
/// obstacles whose bounding boxes come within threshold + the block's half diagonal of its centre
/// are listed, and the cells of that block are only tested against those.
pub struct Occupancy<'w> {
    world: &'w CollisionWorld,
    pub grid: Grid,
    /// A cell is free when its centre is at least this far from every obstacle.
    pub threshold: f64,
    state: Vec<u8>,
    evaluated: usize,
    bdims: [usize; 3],
    blocks: Vec<Option<Box<[u32]>>>,
}

impl<'w> Occupancy<'w> {
    pub fn new(world: &'w CollisionWorld, grid: Grid, threshold: f64) -> Self {
        let n = grid.cells();
        let bdims = grid.dims.map(|d| d.div_ceil(BLOCK));
        Self {
            world,
            grid,
            threshold,
            state: vec![UNKNOWN; n],
            evaluated: 0,
            bdims,
            blocks: vec![None; bdims[0] * bdims[1] * bdims[2]],
        }
    }

    fn block_candidates(&mut self, idx: usize) -> &[u32] {
        let c = self.grid.coords(idx);
        let b = [c[0] / BLOCK, c[1] / BLOCK, c[2] / BLOCK];
        let bi = b[0] + self.bdims[0] * (b[1] + self.bdims[1] * b[2]);
        if self.blocks[bi].is_none() {
            let res = self.grid.resolution;
            // Centre and half diagonal of the block's cell centres.
            let mut lo = Vec3::zeros();
            let mut hi = Vec3::zeros();
            for i in 0..3 {
                let first = b[i] * BLOCK;
                let last = ((b[i] + 1) * BLOCK).min(self.grid.dims[i]) - 1;
                lo[i] = self.grid.origin[i] + first as f64 * res;
                hi[i] = self.grid.origin[i] + last as f64 * res;
            }
            let centre = (lo + hi) / 2.0;
            let half_diag = (hi - lo).norm() / 2.0;
            let ids = self
                .world
                .candidates(&centre, self.threshold + half_diag + 1e-9);
            self.blocks[bi] = Some(ids.into_boxed_slice());
        }
        self.blocks[bi].as_deref().unwrap_or(&[])
    }

    #[inline]
    pub fn is_free(&mut self, idx: usize) -> bool {
        match self.state[idx] {
            FREE => true,
            BLOCKED => false,
            _ => {
                let p = self.grid.centre(idx);
                let (world, threshold) = (self.world, self.threshold);
                let free =
                    world.clearance_at_least_among(&p, threshold, self.block_candidates(idx));
                self.state[idx] = if free { FREE } else { BLOCKED };
                self.evaluated += 1;
                free
            }
        }
    }

    /// How many cells have been evaluated so far.
    pub fn evaluated(&self) -> usize {
        self.evaluated
    }

    pub fn world(&self) -> &'w CollisionWorld {
        self.world
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centres_inside_and_indexing_round_trips() {
        let v = FlightVolume {
            min: [0.0, 0.0, 0.0],
            max: [10.5, 3.0, 0.2],
        };
        let g = Grid::new(&v, 1.0, 1000).unwrap();
        assert_eq!(g.dims, [10, 3, 1]);
        for idx in 0..g.cells() {
            assert_eq!(g.index(g.coords(idx)), idx);
            assert!(v.contains(&g.centre(idx), 1e-12));
        }
        assert!((g.origin.x - 0.75).abs() < 1e-12);
        assert!(Grid::new(&v, 1.0, 29).is_err());
        assert!(Grid::new(&v, 0.0, 1000).is_err());
        let near = g.cells_near(&Vec3::new(0.75, 0.5, 0.1), 1.01);
        assert_eq!(near.len(), 3);
    }
}
