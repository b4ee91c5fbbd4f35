//! 3-D A* on the lazily evaluated occupancy grid, and line-of-sight shortcutting on the exact
//! geometry.
//!
//! The two end points are not cells: they are joined to the free cells within a few cells of
//! them by straight links checked exactly against the geometry (so an inspection point that sits
//! closer to the structure than the inflated grid allows is still reachable). Moves go to the 26
//! neighbours at their Euclidean length; the heuristic is the Euclidean distance to the goal,
//! which is admissible and consistent, so the first time the goal is popped its path is the
//! shortest on the graph. Ties are broken by (f, h, cell index): the search is deterministic.

use super::grid::{IndexMap, Occupancy};
use crate::cancel::{Cancel, Stop};
use crate::math::Vec3;
use crate::scene::collision::CollisionWorld;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// How often (in expansions) the search asks whether it should stop.
const CANCEL_EVERY: usize = 2048;

/// The most cells one search may record (memory: about 170 bytes each with its open-list entries
/// and the blocks it touches, measured): a detour around a crane at 1 m records a few thousand,
/// a search that must fill the whole free volume of a terminal would record tens of millions.
pub const MAX_SEARCH_NODES: usize = 400_000;
const GOAL: u32 = u32::MAX;
const SOURCE: u32 = u32::MAX - 1;

type CellMap<V> = IndexMap<V>;

#[derive(Clone, Copy)]
struct Node {
    g: f64,
    parent: u32,
    closed: bool,
}

#[derive(Clone, Copy, PartialEq)]
struct Key {
    f: f64,
    h: f64,
    g: f64,
    idx: u32,
}

impl Eq for Key {}

impl Ord for Key {
    /// Reversed, so that `BinaryHeap` pops the smallest (f, h, idx) first.
    fn cmp(&self, o: &Self) -> Ordering {
        o.f.total_cmp(&self.f)
            .then_with(|| o.h.total_cmp(&self.h))
            .then_with(|| o.idx.cmp(&self.idx))
            .then_with(|| o.g.total_cmp(&self.g))
    }
}

impl PartialOrd for Key {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// The 26 neighbour offsets and their lengths in cells.
fn neighbours() -> Vec<([i32; 3], f64)> {
    let mut out = Vec::with_capacity(26);
    for dz in -1..=1 {
        for dy in -1..=1 {
            for dx in -1..=1 {
                if (dx, dy, dz) != (0, 0, 0) {
                    let len = ((dx * dx + dy * dy + dz * dz) as f64).sqrt();
                    out.push(([dx, dy, dz], len));
                }
            }
        }
    }
    out
}

/// Free cells near `p` that a straight link from `p` reaches with clearance at least `link_clear`,
/// with the link lengths. Tries a radius of 2.5 cells, then 5.
fn links(occ: &mut Occupancy, p: &Vec3, link_clear: f64) -> Vec<(u32, f64)> {
    let res = occ.grid.resolution;
    for radius in [2.5 * res, 5.0 * res] {
        let cand = occ.grid.cells_near(p, radius);
        let mut out = Vec::new();
        for idx in cand {
            if !occ.is_free(idx) {
                continue;
            }
            let c = occ.grid.centre(idx);
            if occ.world().segment_clearance_at_least(p, &c, link_clear) {
                out.push((idx as u32, (c - p).norm()));
            }
        }
        if !out.is_empty() {
            return out;
        }
    }
    Vec::new()
}

/// The length of the shortest 26-neighbour grid path along `d` in free space, taken continuously:
/// with |d| sorted as a >= b >= c, `(a - b) + sqrt2 (b - c) + sqrt3 c`. On the grid it is exact
/// between cell centres, so in open space the search runs along the leg instead of filling the
/// ellipsoid that the Euclidean distance (up to 8 % shorter) leaves open. It can overestimate
/// the straight end link (a few cells) and, ties broken by the estimate, it prefers other paths
/// of the same length, so paths stay within a fraction of a cell of the shortest.
#[inline]
fn grid_distance(d: &Vec3) -> f64 {
    let mut v = [d.x.abs(), d.y.abs(), d.z.abs()];
    v.sort_by(|p, q| q.total_cmp(p));
    (v[0] - v[1]) + std::f64::consts::SQRT_2 * (v[1] - v[2]) + 3f64.sqrt() * v[2]
}

/// The outcome of one search.
pub struct Search {
    /// `from`, the cell centres, `to`; `None` when no path exists (or none was found within
    /// [`MAX_SEARCH_NODES`]).
    pub path: Option<Vec<Vec3>>,
    pub expanded: usize,
    /// The search stopped at [`MAX_SEARCH_NODES`] without reaching the goal.
    pub exhausted: bool,
}

/// Exact checking of grid edges, for an occupancy whose threshold does not include the half cell
/// diagonal: an edge must keep `clear`, which is taken for granted when both its cells are free
/// in `safe` (an occupancy at `clear` + half a diagonal) and checked on the geometry otherwise.
pub struct EdgeCheck<'a, 'w> {
    pub clear: f64,
    pub safe: &'a mut Occupancy<'w>,
}

/// How a search estimates the distance left.
#[derive(Clone, Copy)]
enum Heuristic {
    /// Admissible and consistent: the first path found is the shortest on the graph.
    Euclidean,
    /// [`grid_distance`]: tight in open space, for the long transits between cranes.
    Grid,
}

/// The recorded cells after which a search with the Euclidean distance gives way to one with
/// [`grid_distance`]: detours around one crane record a few thousand, a transit of hundreds of
/// metres along a quay would fill an ellipsoid of hundreds of thousands.
pub const EUCLIDEAN_SEARCH_NODES: usize = 50_000;

/// Shortest grid path from `from` to `to` through free cells of `occ`.
///
/// Every edge between two free cells is safe by construction when the occupancy threshold
/// includes half a cell diagonal (see `route`); otherwise pass `edges` to check them. The end
/// links are checked against `link_clear`. The search is exact (Euclidean heuristic) until it
/// has recorded [`EUCLIDEAN_SEARCH_NODES`] cells; it then starts again guided by
/// [`grid_distance`], which follows a long transit closely, up to [`MAX_SEARCH_NODES`].
pub fn astar(
    occ: &mut Occupancy,
    from: &Vec3,
    to: &Vec3,
    link_clear: f64,
    mut edges: Option<EdgeCheck>,
    cancel: &Cancel,
) -> Result<Search, Stop> {
    let first = search(
        occ,
        from,
        to,
        link_clear,
        &mut edges,
        cancel,
        Heuristic::Euclidean,
        EUCLIDEAN_SEARCH_NODES,
    )?;
    if !first.exhausted {
        return Ok(first);
    }
    let mut second = search(
        occ,
        from,
        to,
        link_clear,
        &mut edges,
        cancel,
        Heuristic::Grid,
        MAX_SEARCH_NODES,
    )?;
    second.expanded += first.expanded;
    Ok(second)
}

#[allow(clippy::too_many_arguments)]
fn search(
    occ: &mut Occupancy,
    from: &Vec3,
    to: &Vec3,
    link_clear: f64,
    edges: &mut Option<EdgeCheck>,
    cancel: &Cancel,
    heuristic: Heuristic,
    max_nodes: usize,
) -> Result<Search, Stop> {
    let estimate = |d: Vec3| match heuristic {
        Heuristic::Euclidean => d.norm(),
        Heuristic::Grid => grid_distance(&d),
    };
    let res = occ.grid.resolution;
    let goal_links: CellMap<f64> = links(occ, to, link_clear).into_iter().collect();
    if goal_links.is_empty() {
        return Ok(Search {
            path: None,
            expanded: 0,
            exhausted: false,
        });
    }
    let start_links = links(occ, from, link_clear);
    let nbrs = neighbours();
    let mut nodes: CellMap<Node> = CellMap::default();
    let mut open = BinaryHeap::new();
    for &(idx, cost) in &start_links {
        let h = estimate(occ.grid.centre(idx as usize) - to);
        nodes.insert(
            idx,
            Node {
                g: cost,
                parent: SOURCE,
                closed: false,
            },
        );
        open.push(Key {
            f: cost + h,
            h,
            g: cost,
            idx,
        });
    }
    let mut goal_g = f64::INFINITY;
    let mut goal_parent = SOURCE;
    let mut expanded = 0usize;
    while let Some(Key { g, idx, .. }) = open.pop() {
        if idx == GOAL {
            let mut cells = vec![*to];
            let mut cur = goal_parent;
            while cur != SOURCE {
                cells.push(occ.grid.centre(cur as usize));
                cur = nodes[&cur].parent;
            }
            cells.push(*from);
            cells.reverse();
            return Ok(Search {
                path: Some(cells),
                expanded,
                exhausted: false,
            });
        }
        let node = nodes.get_mut(&idx).expect("pushed nodes are recorded");
        if node.closed || g > node.g {
            continue;
        }
        node.closed = true;
        expanded += 1;
        if expanded.is_multiple_of(CANCEL_EVERY) {
            cancel.check()?;
        }
        if let Some(&cost) = goal_links.get(&idx)
            && g + cost < goal_g
        {
            goal_g = g + cost;
            goal_parent = idx;
            open.push(Key {
                f: goal_g,
                h: 0.0,
                g: goal_g,
                idx: GOAL,
            });
        }
        let c = occ.grid.coords(idx as usize);
        for &(d, len) in &nbrs {
            let Some(nc) = occ.grid.offset(c, d) else {
                continue;
            };
            let n = occ.grid.index(nc);
            let ng = g + len * res;
            let n32 = n as u32;
            if let Some(old) = nodes.get(&n32)
                && (old.closed || old.g <= ng)
            {
                continue;
            }
            if !occ.is_free(n) {
                continue;
            }
            if let Some(EdgeCheck { clear, safe }) = edges.as_mut()
                && !(safe.is_free(idx as usize) && safe.is_free(n))
                && !occ.world().segment_clearance_at_least(
                    &occ.grid.centre(idx as usize),
                    &occ.grid.centre(n),
                    *clear,
                )
            {
                continue;
            }
            if nodes.len() >= max_nodes && !nodes.contains_key(&n32) {
                return Ok(Search {
                    path: None,
                    expanded,
                    exhausted: true,
                });
            }
            nodes.insert(
                n32,
                Node {
                    g: ng,
                    parent: idx,
                    closed: false,
                },
            );
            let h = estimate(occ.grid.centre(n) - to);
            open.push(Key {
                f: ng + h,
                h,
                g: ng,
                idx: n32,
            });
        }
    }
    Ok(Search {
        path: None,
        expanded,
        exhausted: false,
    })
}

/// Line-of-sight shortcutting ("string pulling") against the exact geometry.
///
/// From each kept point, the path jumps to the farthest following point that is still visible
/// when scanning forward, where visible means a segment clearance of at least
/// `min(target, clearance(a), clearance(b))` and never less than `floor` (a segment can never be
/// clearer than its ends, so this keeps the target wherever the ends allow). The raw edge to the
/// next point is always allowed: it was already safe.
pub fn shortcut(world: &CollisionWorld, path: &[Vec3], target: f64, floor: f64) -> Vec<Vec3> {
    if path.len() <= 2 {
        return path.to_vec();
    }
    let cl: Vec<f64> = path.iter().map(|p| world.clearance(p)).collect();
    let need = |i: usize, j: usize| target.min(cl[i]).min(cl[j]).max(floor);
    let mut out = vec![path[0]];
    let mut i = 0;
    let last = path.len() - 1;
    while i < last {
        let mut j = i + 1;
        while j < last && world.segment_clearance_at_least(&path[i], &path[j + 1], need(i, j + 1)) {
            j += 1;
        }
        out.push(path[j]);
        i = j;
    }
    out
}
