//! Which planner runs: ours or one of the paper's two.

use serde::{Deserialize, Serialize};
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
