//! Fleet missions (issue 14): battery-limited sorties over several drones, without conflicts.

pub mod types;

pub use types::*;
