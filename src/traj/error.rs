//! Why no trajectory came out: [`TrajError`], one variant per kind of bad input or failed solve.

use crate::cancel::Stop;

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
