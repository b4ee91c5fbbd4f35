//! The stages in order: route, preprocess, optimize, collision loop, evaluate, simulate.

use crate::eval::Metrics;
use crate::sim::Tracking;
use crate::traj::{SolveReport, TimeAllocation, Trajectory};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use utoipa::ToSchema;

/// Which planner to run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Ours: exact corridor sized to the free clearance, heuristic times, collision loop as a net.
    #[default]
    Quayplan,
    /// The paper's proposed method: corner cutting, sampled corridor, random times, collision loop.
    Corridor,
    /// The paper's baseline: unconstrained QP, random times, collision loop.
    Uqp,
}

impl Method {
    pub const ALL: [Method; 3] = [Method::Quayplan, Method::Corridor, Method::Uqp];
    pub fn as_str(&self) -> &'static str {
        match self {
            Method::Quayplan => "quayplan",
            Method::Corridor => "corridor",
            Method::Uqp => "uqp",
        }
    }
}

/// The effective parameters of a plan, defaults filled in, so any result can be reproduced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PlanParams {
    /// Corridor half-width delta in metres (upper bound; `quayplan` narrows it per leg to the clearance).
    pub corridor_width_m: f64,
    /// Base length d of the corner-cutting triangle, metres.
    pub preprocess_d_m: f64,
    pub safety_margin_m: f64,
    pub vmax_mps: f64,
    pub amax_mps2: f64,
    pub seed: u64,
    pub sample_dt_s: f64,
    pub time_allocation: TimeAllocation,
    /// Vulnerable-point ids to hover at.
    pub dwell: Vec<String>,
    /// Histogram bin edges in metres, ascending; the last bin is open.
    pub histogram_edges_m: Vec<f64>,
    /// A* grid resolution, metres.
    pub grid_resolution_m: f64,
    /// n_c, corridor samples per segment for `sampled` mode.
    pub corridor_samples: usize,
    /// Weight rho of total time in the descent.
    pub time_weight: f64,
    /// Bound on collision-loop rounds.
    pub max_collision_rounds: u32,
}

/// The route the trajectory follows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct RouteOut {
    /// The reference polyline [x, y, z] in metres: inspection points plus the A* detours.
    pub waypoints: Vec<[f64; 3]>,
    /// Per waypoint: the vulnerable-point id ("start", "L7", "end") or null for A* corners.
    pub labels: Vec<Option<String>>,
}

/// A finished plan: exactly what `quayplan plan --json` prints and `GET /v1/plans/{id}` returns.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct PlanResult {
    pub method: Method,
    pub params: PlanParams,
    pub route: RouteOut,
    pub trajectory: Trajectory,
    pub metrics: Metrics,
    pub solver: SolveReport,
    /// Wall time per stage in milliseconds.
    pub timing_ms: BTreeMap<String, f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracking: Option<Tracking>,
}

/// Averages or maxima of the paper's four columns (Table 3) plus ours, over a method's trials.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Summary {
    pub collisions_detected: f64,
    pub mean_deviation_m: f64,
    pub max_deviation_m: f64,
    pub length_m: f64,
    pub duration_s: f64,
    pub min_clearance_m: f64,
    /// Share of samples in the first histogram bin (0-5 m by default).
    pub share_first_bin: f64,
}

/// One trial of one method in a comparison.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Trial {
    pub seed: u64,
    /// Present when the trial planned.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metrics: Option<Metrics>,
    /// Present when it failed: why.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// Every trial of one method, with its average and maximum (over successful trials).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct MethodComparison {
    pub method: Method,
    pub trials: Vec<Trial>,
    pub average: Summary,
    pub maximum: Summary,
}

/// The result of `quayplan compare` and `POST /v1/comparisons`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ComparisonResult {
    pub trials: u32,
    /// Trial k uses seed + k.
    pub seed: u64,
    pub params: PlanParams,
    pub methods: Vec<MethodComparison>,
}
