//! Why a plan, a comparison or a mission did not come out.

use crate::cancel::Stop;
use crate::params::FieldIssue;

/// Why a plan did not come out.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The request is wrong: one issue per field (HTTP 422).
    #[error("invalid request: {}", .0.iter().map(|i| format!("{}: {}", i.pointer, i.message)).collect::<Vec<_>>().join("; "))]
    Invalid(Vec<FieldIssue>),
    /// The request is well-formed but cannot be planned (unreachable pair, infeasible corridor,
    /// still colliding after the last round). Also HTTP 422, naming the field where one applies.
    #[error("cannot plan: {message}")]
    Infeasible {
        pointer: Option<String>,
        message: String,
    },
    #[error("stopped: {0:?}")]
    Stopped(Stop),
}

impl From<Stop> for PlanError {
    fn from(s: Stop) -> Self {
        PlanError::Stopped(s)
    }
}

/// A request error about one field.
pub(crate) fn invalid(pointer: impl Into<String>, message: impl Into<String>) -> PlanError {
    PlanError::Invalid(vec![FieldIssue::new(pointer, message)])
}
