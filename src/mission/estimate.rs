//! Travel estimates between the mission's nodes (inspection points and bases), computed lazily.
//!
//! A pair's path is the straight segment when it keeps the safety margin from every obstacle
//! (the exact segment clearance, as the route planner decides), else an A* path on one shared,
//! lazily evaluated occupancy grid, shortcut by line of sight: the same tiers as
//! `route::plan_route` (margin plus the clearance bonus first, then the margin alone). Only the
//! pairs the tour search and the sortie split ask for are ever computed, so a quay of 320 points
//! costs a few thousand segment checks, not 100,000 paths.
//!
//! Times are the point-mass reference of `traj::reference` (trapezoids under vmax and amax, corner
//! caps from the corridor width) over the concatenated paths: a lower bound on what the engine
//! flies, scaled by a calibrated factor (`ESTIMATE_FACTOR`) before it is compared with a battery.

use crate::cancel::{Cancel, Stop};
use crate::math::Vec3;
use crate::route::astar;
use crate::route::grid::{Grid, Occupancy};
use crate::scene::FlightVolume;
use crate::scene::collision::CollisionWorld;
use std::collections::BTreeMap;

/// The clearance bonus the route planner prefers for its detours (`RouteOptions::default()`).
fn clearance_bonus_m() -> f64 {
    crate::route::RouteOptions::default().clearance_bonus_m
}

/// A polyline and, for every node on it, the index of its vertex.
pub type Polyline = (Vec<Vec3>, Vec<usize>);

pub struct Paths<'w> {
    world: &'w CollisionWorld,
    volume: FlightVolume,
    margin_m: f64,
    resolution_m: f64,
    /// Node positions: points first, then bases.
    pub pos: Vec<Vec3>,
    /// Interior corners of the path between (i, j) with i < j, or `None` when unreachable.
    cache: BTreeMap<(usize, usize), Option<Vec<Vec3>>>,
    occ: Vec<Option<Occupancy<'w>>>,
    grid: Option<Grid>,
    /// Pairs (i < j) whose straight segment is blocked and whose A* path is not computed yet.
    blocked: std::collections::BTreeSet<(usize, usize)>,
    pub astar_calls: usize,
    pub segment_checks: usize,
}

/// What a blocked pair is taken to cost, times its straight length, until its A* path is needed
/// (`quick_length`): the tour search and the base legs price thousands of pairs, and one A* on
/// the 8-crane quay's grid can take tens of milliseconds.
pub const BLOCKED_DETOUR: f64 = 1.5;

impl<'w> Paths<'w> {
    pub fn new(
        world: &'w CollisionWorld,
        volume: &FlightVolume,
        margin_m: f64,
        resolution_m: f64,
        pos: Vec<Vec3>,
    ) -> Self {
        Self {
            world,
            volume: volume.clone(),
            margin_m,
            resolution_m,
            pos,
            cache: BTreeMap::new(),
            occ: vec![None, None],
            grid: None,
            blocked: Default::default(),
            astar_calls: 0,
            segment_checks: 0,
        }
    }

    /// Straight-line distance, a lower bound on `length`.
    pub fn euclid(&self, i: usize, j: usize) -> f64 {
        (self.pos[i] - self.pos[j]).norm()
    }

    /// The interior corners from i to j (empty: straight), `None` when no path was found.
    fn corners(&mut self, i: usize, j: usize, cancel: &Cancel) -> Result<Option<Vec<Vec3>>, Stop> {
        let (a, b) = if i < j { (i, j) } else { (j, i) };
        if !self.cache.contains_key(&(a, b)) {
            let v = self.compute(a, b, cancel)?;
            self.cache.insert((a, b), v);
        }
        let c = self.cache[&(a, b)].clone();
        Ok(c.map(|mut c| {
            if i > j {
                c.reverse();
            }
            c
        }))
    }

    fn compute(&mut self, a: usize, b: usize, cancel: &Cancel) -> Result<Option<Vec<Vec3>>, Stop> {
        let (pa, pb) = (self.pos[a], self.pos[b]);
        self.segment_checks += 1;
        if (pa - pb).norm() < 1e-9
            || self
                .world
                .segment_clearance_at_least(&pa, &pb, self.margin_m)
        {
            return Ok(Some(Vec::new()));
        }
        cancel.check()?;
        self.astar_calls += 1;
        if self.grid.is_none() {
            // The grid size was checked when the mission was prepared.
            match Grid::new(
                &self.volume,
                self.resolution_m,
                crate::route::RouteOptions::default().max_cells,
            ) {
                Ok(g) => self.grid = Some(g),
                Err(_) => return Ok(None),
            }
        }
        let grid = self.grid.clone().expect("grid built above");
        let half_diag = 3f64.sqrt() / 2.0 * self.resolution_m;
        let tiers = [self.margin_m + clearance_bonus_m(), self.margin_m];
        for (t, required) in tiers.into_iter().enumerate() {
            if self.occ[t].is_none() {
                self.occ[t] = Some(Occupancy::new(
                    self.world,
                    grid.clone(),
                    required + half_diag,
                ));
            }
            let occ = self.occ[t].as_mut().expect("filled above");
            let s = astar::astar(occ, &pa, &pb, self.margin_m, None, cancel)?;
            if s.exhausted {
                // Taken as unreachable: the sortie's own route search then names the leg.
                return Ok(None);
            }
            if let Some(path) = s.path {
                let p = astar::shortcut(self.world, &path, required, self.margin_m);
                return Ok(Some(p[1..p.len() - 1].to_vec()));
            }
        }
        Ok(None)
    }

    /// Path length from i to j when known or straight; a blocked pair not yet routed counts
    /// `BLOCKED_DETOUR` times its straight length (no A*).
    pub fn quick_length(&mut self, i: usize, j: usize, cancel: &Cancel) -> Result<f64, Stop> {
        let (a, b) = if i < j { (i, j) } else { (j, i) };
        if a == b {
            return Ok(0.0);
        }
        if self.cache.contains_key(&(a, b)) {
            return self.length(i, j, cancel);
        }
        if self.blocked.contains(&(a, b)) {
            return Ok(BLOCKED_DETOUR * self.euclid(a, b));
        }
        self.segment_checks += 1;
        let (pa, pb) = (self.pos[a], self.pos[b]);
        if self
            .world
            .segment_clearance_at_least(&pa, &pb, self.margin_m)
        {
            self.cache.insert((a, b), Some(Vec::new()));
            Ok(self.euclid(a, b))
        } else {
            self.blocked.insert((a, b));
            Ok(BLOCKED_DETOUR * self.euclid(a, b))
        }
    }

    /// Path length from i to j, metres (infinite when unreachable).
    pub fn length(&mut self, i: usize, j: usize, cancel: &Cancel) -> Result<f64, Stop> {
        if i == j {
            return Ok(0.0);
        }
        Ok(match self.corners(i, j, cancel)? {
            None => f64::INFINITY,
            Some(c) => {
                let mut prev = self.pos[i];
                let mut l = 0.0;
                for q in c.iter().chain(std::iter::once(&self.pos[j])) {
                    l += (q - prev).norm();
                    prev = *q;
                }
                l
            }
        })
    }

    /// The polyline through `nodes` in order (paths between consecutive nodes expanded), and for
    /// every node the index of its vertex. `None` when some pair is unreachable.
    pub fn polyline(&mut self, nodes: &[usize], cancel: &Cancel) -> Result<Option<Polyline>, Stop> {
        let mut pts = Vec::new();
        let mut at = Vec::with_capacity(nodes.len());
        for (k, &n) in nodes.iter().enumerate() {
            if k > 0 {
                match self.corners(nodes[k - 1], n, cancel)? {
                    Some(c) => pts.extend(c),
                    None => return Ok(None),
                }
            }
            at.push(pts.len());
            pts.push(self.pos[n]);
        }
        Ok(Some((pts, at)))
    }
}

/// Per leg between consecutive `nodes`: its time on the point-mass reference of the whole
/// polyline (at rest only at the two ends), seconds. `None` when some pair is unreachable.
pub fn leg_times(
    paths: &mut Paths,
    nodes: &[usize],
    delta_m: f64,
    vmax: f64,
    amax: f64,
    cancel: &Cancel,
) -> Result<Option<Vec<f64>>, Stop> {
    let Some((pts, at)) = paths.polyline(nodes, cancel)? else {
        return Ok(None);
    };
    if pts.len() < 2 {
        return Ok(Some(Vec::new()));
    }
    let r = crate::traj::reference::reference(&pts, delta_m, vmax, amax);
    Ok(Some(
        at.windows(2)
            .map(|w| r.leg_duration_s[w[0]..w[1]].iter().sum())
            .collect(),
    ))
}
