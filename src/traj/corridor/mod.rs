//! The corridor-constrained minimum-snap QP (paper, section 5.3), solved with clarabel.
//!
//! Leg i runs from r_i to r_{i+1}; the corridor asks the trajectory's perpendicular offset from the
//! leg to stay within delta_i per world axis: at samples ([`CorridorMode::Sampled`], the paper's) or
//! for every t through the Bernstein control points (`Exact`, ours), optionally also inside the
//! flight volume, with free joints and with the kinematic limits as cones. The variables are the
//! inner control points as offsets from the UQP optimum at the same durations.
//!
//! A problem ([`CorridorProblem`]) is checked into a [`problem::Setup`], its objective
//! ([`objective`]) and rows ([`build`]: [`equalities`], [`bounds`], [`volume`], [`cones`]) are
//! built over the variables of [`layout`], [`run`] solves it on clarabel ([`qp`]) and [`extract`]
//! turns the answer into a plan, judged by [`residual()`].
//!
//! Derivation, the containment argument and measured figures: docs/corridor.md.

mod bounds;
mod build;
pub mod cones;
mod equalities;
mod extract;
mod layout;
mod objective;
mod problem;
mod qp;
mod residual;
mod run;
mod sparse;
mod volume;

#[cfg(test)]
mod tests;

pub use crate::traj::types::VolumeBound;
pub use cones::Limits;
pub use equalities::continuity_orders;
pub use extract::{ALMOST_SOLVED_MAX_RESIDUAL, MAX_RELATIVE_JUMP};
pub use problem::{CorridorProblem, CostWeights, SNAP};
pub use qp::Gap;
pub use residual::residual;
pub use run::{SCREEN_SHARE, Slack, solve_screened};
pub use volume::leg_bounds;

use crate::traj::error::TrajError;
use crate::traj::types::TrajPlan;

/// Solves the whole corridor QP of `problem` (no screen).
pub fn solve(problem: &CorridorProblem) -> Result<TrajPlan, TrajError> {
    solve_screened(problem, None).map(|(plan, _)| plan)
}
