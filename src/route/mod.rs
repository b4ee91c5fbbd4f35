//! Where to fly: the experts' straight legs, A* around the blocked ones, then the paper's corner
//! cutting (`preprocess`).
//!
//! A leg between consecutive mission points is kept straight when its exact segment clearance is
//! at least the safety margin. A blocked leg is replaced by a 3-D A* path on the occupancy grid of
//! the flight volume, shortcut by line of sight against the exact geometry; the search asks for
//! the margin plus a clearance bonus first, then for the margin alone.
//! Why the grid keeps the margin, and what it cannot find: docs/route.md.

pub mod astar;
pub mod bench;
pub mod grid;
pub mod preprocess;

use crate::cancel::{Cancel, Stop};
use crate::math::Vec3;
use crate::scene::FlightVolume;
use crate::scene::collision::CollisionWorld;
use grid::{Grid, Occupancy};

/// How to route.
#[derive(Clone, Debug, PartialEq)]
pub struct RouteOptions {
    /// A* grid resolution, metres.
    pub resolution_m: f64,
    /// The hard minimum distance from every obstacle, metres.
    pub margin_m: f64,
    /// Detours prefer `margin_m + clearance_bonus_m` and fall back to `margin_m` alone.
    pub clearance_bonus_m: f64,
    /// The most grid cells the flight volume may have at `resolution_m` (the index space; memory
    /// grows with the cells searched, see `grid::Occupancy` and `astar::MAX_SEARCH_NODES`).
    pub max_cells: u64,
    /// Also route legs that are clear but tighter than `margin_m + clearance_bonus_m` (and than
    /// their own end points' clearance), keeping them straight when no detour keeps the bonus.
    /// Off by default: the experts' straight legs are kept whenever they are safe.
    pub reroute_tight_legs: bool,
}

impl Default for RouteOptions {
    fn default() -> Self {
        Self {
            resolution_m: 1.0,
            margin_m: 1.0,
            clearance_bonus_m: 1.5,
            max_cells: grid::MAX_GRID_CELLS,
            reroute_tight_legs: false,
        }
    }
}

impl RouteOptions {
    /// The defaults with the scene's safety margin.
    pub fn for_scene(scene: &crate::scene::Scene) -> Self {
        Self {
            margin_m: scene.safety_margin_m,
            ..Self::default()
        }
    }
}

/// The reference polyline.
#[derive(Clone, Debug, PartialEq)]
pub struct Route {
    pub waypoints: Vec<Vec3>,
    /// Per waypoint: the mission id at mission points, `None` at A* corners.
    pub labels: Vec<Option<String>>,
    /// How many legs needed A*.
    pub astar_legs: usize,
    /// A* expansions over all legs and attempts.
    pub expanded_nodes: usize,
    /// The smallest segment clearance over the route's legs (`INFINITY` without obstacles).
    pub min_clearance_m: f64,
}

impl Route {
    /// Total length in metres.
    pub fn length(&self) -> f64 {
        self.waypoints
            .windows(2)
            .map(|w| (w[1] - w[0]).norm())
            .sum()
    }
}

#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum RouteError {
    #[error("mission point {id} is {clearance_m:.3} m from an obstacle, inside the safety margin")]
    PointInObstacle { id: String, clearance_m: f64 },
    #[error("mission point {id} is outside the flight volume")]
    OutOfVolume { id: String },
    #[error("no collision-free path from {from} to {to}")]
    Unreachable { from: String, to: String },
    #[error("the A* grid would have {cells} cells, more than the limit of {max_cells}")]
    TooLarge { cells: u64, max_cells: u64 },
    #[error("the detour from {from} to {to} was not found within {max_nodes} grid cells searched")]
    SearchTooLarge {
        from: String,
        to: String,
        max_nodes: usize,
    },
    #[error("invalid route options: {0}")]
    InvalidOptions(String),
    #[error("routing stopped: {0:?}")]
    Stopped(Stop),
}

impl From<Stop> for RouteError {
    fn from(s: Stop) -> Self {
        RouteError::Stopped(s)
    }
}

/// Routes the mission (ids and points, in flight order) through the flight volume.
///
/// Every returned leg has a segment clearance of at least `opts.margin_m`. The grid is only
/// built (and `TooLarge` only raised) when some leg is blocked.
pub fn plan_route(
    world: &CollisionWorld,
    volume: &FlightVolume,
    mission: &[(String, Vec3)],
    opts: &RouteOptions,
    cancel: &Cancel,
) -> Result<Route, RouteError> {
    let margin = opts.margin_m;
    if !margin.is_finite() || margin < 0.0 {
        return Err(RouteError::InvalidOptions(
            "margin_m must be finite and not negative".into(),
        ));
    }
    if !opts.clearance_bonus_m.is_finite() || opts.clearance_bonus_m < 0.0 {
        return Err(RouteError::InvalidOptions(
            "clearance_bonus_m must be finite and not negative".into(),
        ));
    }
    if !opts.resolution_m.is_finite() || opts.resolution_m <= 0.0 {
        return Err(RouteError::InvalidOptions(
            "resolution_m must be positive".into(),
        ));
    }
    for (id, p) in mission {
        if !volume.contains(p, 1e-9) {
            return Err(RouteError::OutOfVolume { id: id.clone() });
        }
        let c = world.clearance(p);
        if c < margin {
            return Err(RouteError::PointInObstacle {
                id: id.clone(),
                clearance_m: c,
            });
        }
    }
    cancel.check()?;

    let half_diag = 3f64.sqrt() / 2.0 * opts.resolution_m;
    // Attempts, in order: (required clearance, occupancy threshold, edges checked exactly).
    let mut tiers: Vec<(f64, f64, bool)> = Vec::new();
    if opts.clearance_bonus_m > 0.0 {
        let r = margin + opts.clearance_bonus_m;
        tiers.push((r, r + half_diag, false));
    }
    tiers.push((margin, margin + half_diag, false));
    tiers.push((margin, margin, true));
    let safe_tier = tiers.len() - 2;
    // One lazily filled occupancy per tier, shared by all legs.
    let mut occs: Vec<Option<Occupancy>> = tiers.iter().map(|_| None).collect();
    let mut grid: Option<Grid> = None;

    let mut waypoints = Vec::new();
    let mut labels = Vec::new();
    let mut astar_legs = 0;
    let mut expanded_nodes = 0;
    for (k, (id, p)) in mission.iter().enumerate() {
        if k > 0 {
            let (prev_id, a) = &mission[k - 1];
            let blocked = !world.segment_clearance_at_least(a, p, margin);
            // A tight leg could be clearer: only the ends' own clearance limits it.
            let tight = !blocked
                && opts.reroute_tight_legs
                && opts.clearance_bonus_m > 0.0
                && !world.segment_clearance_at_least(
                    a,
                    p,
                    (margin + opts.clearance_bonus_m)
                        .min(world.clearance(a))
                        .min(world.clearance(p))
                        - 1e-9,
                );
            if blocked || tight {
                let g = match &grid {
                    Some(g) => g.clone(),
                    None => {
                        let g =
                            Grid::new(volume, opts.resolution_m, opts.max_cells).map_err(|e| {
                                RouteError::TooLarge {
                                    cells: e.cells,
                                    max_cells: opts.max_cells,
                                }
                            })?;
                        grid = Some(g.clone());
                        g
                    }
                };
                // A tight leg only takes a detour that keeps the bonus.
                let attempts = if blocked { tiers.len() } else { 1 };
                let mut found = None;
                for (t, &(required, threshold, exact)) in tiers.iter().enumerate().take(attempts) {
                    if occs[t].is_none() {
                        occs[t] = Some(Occupancy::new(world, g.clone(), threshold));
                    }
                    let (head, tail) = occs.split_at_mut(t);
                    let occ = tail[0].as_mut().expect("just filled");
                    let edges = if exact {
                        if head[safe_tier].is_none() {
                            head[safe_tier] =
                                Some(Occupancy::new(world, g.clone(), tiers[safe_tier].1));
                        }
                        head[safe_tier].as_mut().map(|safe| astar::EdgeCheck {
                            clear: required,
                            safe,
                        })
                    } else {
                        None
                    };
                    let s = astar::astar(occ, a, p, margin, edges, cancel)?;
                    expanded_nodes += s.expanded;
                    if s.exhausted {
                        return Err(RouteError::SearchTooLarge {
                            from: prev_id.clone(),
                            to: id.clone(),
                            max_nodes: astar::MAX_SEARCH_NODES,
                        });
                    }
                    if let Some(path) = s.path {
                        found = Some(astar::shortcut(world, &path, required, margin));
                        break;
                    }
                }
                match found {
                    Some(path) => {
                        astar_legs += 1;
                        for q in &path[1..path.len() - 1] {
                            waypoints.push(*q);
                            labels.push(None);
                        }
                    }
                    None if blocked => {
                        return Err(RouteError::Unreachable {
                            from: prev_id.clone(),
                            to: id.clone(),
                        });
                    }
                    None => {}
                }
            }
        }
        waypoints.push(*p);
        labels.push(Some(id.clone()));
    }
    let min_clearance_m = world.polyline_clearance(&waypoints);
    Ok(Route {
        waypoints,
        labels,
        astar_legs,
        expanded_nodes,
        min_clearance_m,
    })
}

#[cfg(test)]
mod tests;
