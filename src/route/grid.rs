//! The occupancy grid over the flight volume, inflated by the safety margin, evaluated lazily.
//!
//! Cells are cubes of side `resolution`; a cell is represented by its centre. Along each axis the
//! volume holds `n = max(1, floor(extent / resolution))` centres, centred in the volume, so every
//! centre lies inside it. A cell is free when its centre's clearance is at least the threshold;
//! nothing is rasterised up front: each cell is asked once, on first use, and the answer cached
//! in one byte of its block, and only touched blocks are stored (docs/route.md, terminal scale).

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
const BLOCK_CELLS: usize = BLOCK * BLOCK * BLOCK;

/// The most cells a grid may have: the largest volume the index space (u32 cell indices) and the
/// sparse occupancy serve. Memory does not grow with it: only the blocks a search touches are
/// stored, and a search is bounded by [`MAX_SEARCH_NODES`](super::astar::MAX_SEARCH_NODES).
pub const MAX_GRID_CELLS: u64 = 250_000_000;

/// One block of BLOCK^3 cells that a search has touched: the obstacles that can matter to it and
/// the state of each of its cells.
struct Block {
    candidates: Box<[u32]>,
    state: [u8; BLOCK_CELLS],
}

/// A multiplicative hasher for grid indices, of cells or of blocks (small integers from the
/// grid, not client data that needs SipHash; the grid bounds the key space anyway).
#[derive(Default)]
pub struct IndexHasher(u64);

impl std::hash::Hasher for IndexHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(8) ^ b as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        }
    }
    fn write_u32(&mut self, i: u32) {
        self.0 = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

/// A map keyed by grid indices.
pub type IndexMap<V> =
    std::collections::HashMap<u32, V, std::hash::BuildHasherDefault<IndexHasher>>;

type BlockMap = IndexMap<u32>;

/// Which cells are free at one clearance threshold, asked lazily and cached, stored sparsely.
///
/// The grid is divided into blocks of `BLOCK`^3 cells. A block is stored only once a cell in it
/// is asked: then the obstacles whose bounding boxes come within threshold + the block's half
/// diagonal of its centre are listed, and its cells are only tested against those. Memory grows
/// with the blocks a search touches, not with the volume: a 32-crane quay's grid costs what the
/// searches around its cranes visit.
pub struct Occupancy<'w> {
    world: &'w CollisionWorld,
    pub grid: Grid,
    /// A cell is free when its centre is at least this far from every obstacle.
    pub threshold: f64,
    evaluated: usize,
    bdims: [usize; 3],
    /// Block index to its slot in `blocks`.
    slots: BlockMap,
    blocks: Vec<Block>,
    /// The block and slot of the last query (searches ask neighbours, mostly in one block).
    last: Option<(u32, u32)>,
}

impl<'w> Occupancy<'w> {
    pub fn new(world: &'w CollisionWorld, grid: Grid, threshold: f64) -> Self {
        let bdims = grid.dims.map(|d| d.div_ceil(BLOCK));
        Self {
            world,
            grid,
            threshold,
            evaluated: 0,
            bdims,
            slots: BlockMap::default(),
            blocks: Vec::new(),
            last: None,
        }
    }

    /// The slot of block `b` (block coordinates), stored on first use.
    fn slot(&mut self, b: [usize; 3]) -> usize {
        let bi = (b[0] + self.bdims[0] * (b[1] + self.bdims[1] * b[2])) as u32;
        if let Some((lb, ls)) = self.last
            && lb == bi
        {
            return ls as usize;
        }
        let slot = match self.slots.get(&bi) {
            Some(&s) => s,
            None => {
                let s = self.blocks.len() as u32;
                let candidates = self.list_candidates(b).into_boxed_slice();
                self.blocks.push(Block {
                    candidates,
                    state: [UNKNOWN; BLOCK_CELLS],
                });
                self.slots.insert(bi, s);
                s
            }
        };
        self.last = Some((bi, slot));
        slot as usize
    }

    /// The obstacles that can come within the threshold of a cell centre of block `b`.
    fn list_candidates(&self, b: [usize; 3]) -> Vec<u32> {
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
        self.world
            .candidates(&centre, self.threshold + half_diag + 1e-9)
    }

    #[inline]
    pub fn is_free(&mut self, idx: usize) -> bool {
        let c = self.grid.coords(idx);
        let slot = self.slot([c[0] / BLOCK, c[1] / BLOCK, c[2] / BLOCK]);
        let k = c[0] % BLOCK + BLOCK * (c[1] % BLOCK + BLOCK * (c[2] % BLOCK));
        match self.blocks[slot].state[k] {
            FREE => true,
            BLOCKED => false,
            _ => {
                let p = self.grid.centre(idx);
                let block = &mut self.blocks[slot];
                let free =
                    self.world
                        .clearance_at_least_among(&p, self.threshold, &block.candidates);
                block.state[k] = if free { FREE } else { BLOCKED };
                self.evaluated += 1;
                free
            }
        }
    }

    /// How many cells have been evaluated so far.
    pub fn evaluated(&self) -> usize {
        self.evaluated
    }

    /// How many blocks of cells are stored (memory: about 600 bytes each).
    pub fn stored_blocks(&self) -> usize {
        self.blocks.len()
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
