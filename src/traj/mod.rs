//! How to fly it: waypoints in, a minimum-snap piecewise polynomial out.
//!
//! Entry point: [`plan`]. Lower levels: [`minsnap`] (the joint unconstrained QP, banded and dense),
//! [`corridor`] (the corridor-constrained QP on clarabel), [`timing`] (allocation, descent, rescaling),
//! [`yaw`].

pub mod basis;
pub mod bernstein;
pub mod corridor;
pub mod minsnap;
pub mod poly;
pub mod timing;
pub mod yaw;

pub use poly::{Coeffs, Evaluator, FlatState, NCOEF, Poly, Sample, Segment, Trajectory};

use crate::cancel::{Cancel, Stop};
use crate::math::Vec3;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// How segment durations start before the descent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum TimeAllocation {
    /// The paper's: uniform in 1-4 s from the seeded generator.
    Random,
    /// Trapezoidal velocity profile per leg from vmax and amax.
    #[default]
    Heuristic,
}

/// Where the corridor bound is enforced.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum CorridorMode {
    /// The paper's: at `samples_per_segment` points of each segment.
    Sampled,
    /// Ours: for every t, via the Bernstein control points of the offset.
    #[default]
    Exact,
}

/// Which linear solver the unconstrained QP uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Solver {
    /// Block-banded elimination, O(M).
    #[default]
    Banded,
    /// Dense KKT reference, O(M^3): tests and benchmarks only.
    Dense,
}

/// The corridor around each straight leg i (from waypoint i to i+1).
#[derive(Clone, Debug, PartialEq)]
pub struct Corridor {
    pub mode: CorridorMode,
    /// delta_i per leg, in metres (length = waypoints - 1).
    pub deltas_m: Vec<f64>,
    /// n_c for `Sampled`.
    pub samples_per_segment: usize,
}

/// Velocity and acceleration at both ends (jerk is zero there). Default: at rest.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Boundary {
    pub start_vel: Vec3,
    pub start_acc: Vec3,
    pub end_vel: Vec3,
    pub end_acc: Vec3,
}

/// Everything [`plan`] needs besides the waypoints.
#[derive(Clone, Debug, PartialEq)]
pub struct TrajOptions {
    pub vmax_mps: f64,
    pub amax_mps2: f64,
    pub time_allocation: TimeAllocation,
    /// Seed for `Random` allocation.
    pub seed: u64,
    /// Weight of total time in J(T) + rho * sum(T).
    pub rho: f64,
    /// Upper bound on gradient-descent iterations over the durations (0 = no descent).
    pub descent_max_iters: usize,
    /// None: the unconstrained QP (UQP).
    pub corridor: Option<Corridor>,
    pub boundary: Boundary,
    /// Interior waypoint indices where the vehicle stops (v = a = j = 0).
    pub dwell: Vec<usize>,
}

impl Default for TrajOptions {
    fn default() -> Self {
        Self {
            vmax_mps: 6.0,
            amax_mps2: 3.0,
            time_allocation: TimeAllocation::Heuristic,
            seed: 1,
            rho: 1.0,
            descent_max_iters: 50,
            corridor: None,
            boundary: Boundary::default(),
            dwell: Vec::new(),
        }
    }
}

/// What the optimizer did, Clarabel-style: never just a vector.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SolveReport {
    /// "uqp", "sampled" or "exact".
    pub mode: String,
    /// "solved", or the QP solver's status such as "almost_solved".
    pub status: String,
    /// Interior-point iterations of the last constrained solve (0 for the UQP).
    pub iterations: u32,
    /// Largest constraint residual of the final solution (waypoints, continuity, corridor), in metres
    /// or the derivative's unit.
    pub residual: f64,
    /// The snap cost sum of integral |p''''|^2 of the final trajectory.
    pub cost: f64,
    /// Time-descent iterations taken.
    pub descent_iterations: usize,
    /// J + rho * sum(T) before and after the descent.
    pub descent_objective_start: f64,
    pub descent_objective_end: f64,
    /// The final uniform time stretch applied for vmax / amax (1 = none).
    pub time_scale: f64,
}

/// A trajectory and how it was found.
#[derive(Clone, Debug, PartialEq)]
pub struct TrajPlan {
    pub trajectory: Trajectory,
    pub report: SolveReport,
}

/// Why no trajectory came out. Each variant names what was wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajError {
    #[error("need at least 2 waypoints, got {got}")]
    TooFewWaypoints { got: usize },
    #[error("waypoint {index} is not finite")]
    NonFinite { index: usize },
    #[error("leg {index} is {length_m:e} m long, shorter than 1e-3 m (merge duplicate waypoints)")]
    ShortLeg { index: usize, length_m: f64 },
    #[error("duration {index} is {value}, it must be finite and positive")]
    BadDuration { index: usize, value: f64 },
    #[error("{what}: expected {expected} entries, got {got}")]
    LengthMismatch {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("parameter {name}: {detail}")]
    BadParameter { name: &'static str, detail: String },
    #[error("the corridor is infeasible: {detail}")]
    CorridorInfeasible { detail: String },
    #[error("the QP solver failed: {detail}")]
    Solver { detail: String },
    #[error("stopped: {0:?}")]
    Stopped(Stop),
}

impl From<Stop> for TrajError {
    fn from(s: Stop) -> Self {
        TrajError::Stopped(s)
    }
}

/// Waypoints (and a yaw per waypoint, radians) -> a flyable minimum-snap trajectory.
///
/// Steps: validate; allocate times (`random` or `heuristic`); refine them by gradient descent on the
/// UQP's J(T) + rho * sum(T); solve the UQP or the corridor QP at those times; add yaw; rescale time
/// uniformly until the exact maxima satisfy vmax and amax.
pub fn plan(
    _waypoints: &[Vec3],
    _yaws: &[f64],
    _opts: &TrajOptions,
    _cancel: &Cancel,
) -> Result<TrajPlan, TrajError> {
    todo!()
}
