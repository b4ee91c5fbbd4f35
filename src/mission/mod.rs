//! Fleet missions: the inspection of a scene's points split into battery-limited sorties over
//! several drones, each sortie a full plan of the pipeline, with departures that keep airborne
//! drones `separation_m` apart. Deterministic: the same request gives the same result bit for bit.
//!
//! `prepare` checks a request before it is queued; `run` takes it through the steps: estimate
//! travel times (`estimate`), order the points (`tour`), cut the order into trips and assign them
//! to drones (`trips`, `tour::split`, `assign`), plan and repair every sortie (`sortie`), and
//! schedule the departures (`deconflict`). The algorithm and the dwell: docs/missions.md.

pub mod assign;
pub mod bench;
mod bound;
pub mod deconflict;
pub mod energy;
pub mod estimate;
pub mod minmax;
mod pads;
mod prepare;
mod run;
mod sortie;
pub mod start_time;
pub mod tour;
mod trips;
pub mod types;

pub use prepare::{MAX_DRONES, PreparedMission, prepare};
pub use run::{SEPARATION_DT_S, run};
pub use trips::{ESTIMATE_FACTOR, EstimatedSchedule, estimated_schedule};
pub use types::*;
