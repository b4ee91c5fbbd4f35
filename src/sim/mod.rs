//! The tracking simulator: the quadrotor rigid body of the paper's section 3 with rotor limits and
//! motor lag ([`model`]), the geometric SE(3) controller of Lee, Leok and McClamroch (2010) fed by
//! differential flatness ([`control`]), seeded wind, gusts and sensor noise ([`disturb`]), and the
//! loop that flies a [`Trajectory`] and measures how well it was followed.

pub mod control;
pub mod disturb;
pub mod flights;
pub mod model;
mod run;
#[cfg(test)]
mod tests;

pub use control::{FeedForward, Gains};
pub use disturb::Disturbances;
pub use model::{Frame, Vehicle};

use crate::cancel::Cancel;
use crate::traj::Trajectory;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Per-axis values in metres.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct AxisError {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// One decimated sample of the flown path against the desired one.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct TrackingSample {
    pub t_s: f64,
    pub desired_m: [f64; 3],
    pub actual_m: [f64; 3],
    pub yaw_desired_rad: f64,
    pub yaw_actual_rad: f64,
    /// Largest motor command over its limit's share, 0..1+.
    pub thrust_ratio: f64,
}

/// How well the simulated vehicle followed the trajectory.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Tracking {
    pub flight_time_s: f64,
    pub max_abs_error_m: AxisError,
    pub max_position_error_m: f64,
    pub rms_position_error_m: f64,
    pub max_yaw_error_rad: f64,
    /// Largest commanded rotor thrust over the rotor's maximum.
    pub max_thrust_ratio: f64,
    /// Share of control steps with at least one motor saturated.
    pub saturated_fraction: f64,
    pub sample_dt_s: f64,
    pub samples: Vec<TrackingSample>,
}

/// Simulation settings: vehicle, controller, disturbances, integration rate and output decimation.
///
/// The default flies the default [`Vehicle`] with [`Gains::default`], the nominal flatness
/// feed-forward ([`FeedForward::Nominal`]), no disturbances, at 1 kHz, with samples every 0.1 s.
#[derive(Clone, Debug, PartialEq)]
pub struct SimOptions {
    /// Decimation of the returned samples, in seconds (0.001 ..= 3600 and at least one control
    /// period; a flight shorter than this gives its first and last samples).
    pub sample_dt_s: f64,
    /// Seed for disturbances.
    pub seed: u64,
    /// Control and integration rate (Hz, 1000 ..= 20000): the controller runs once per RK4 step and
    /// its rotor commands are held over the step.
    pub rate_hz: f64,
    pub vehicle: Vehicle,
    /// Controller gains. They are absolute (N/m, N m/rad, ...): after changing the vehicle, rebuild
    /// them with [`Gains::for_vehicle`] or [`Gains::from_bandwidth`].
    pub gains: Gains,
    pub feedforward: FeedForward,
    pub disturbances: Disturbances,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            sample_dt_s: 0.1,
            seed: 0,
            rate_hz: 1000.0,
            vehicle: Vehicle::default(),
            gains: Gains::default(),
            feedforward: FeedForward::Nominal,
            disturbances: Disturbances::default(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("parameter {name}: {detail}")]
    BadParameter { name: &'static str, detail: String },
    #[error("stopped: {0:?}")]
    Stopped(crate::cancel::Stop),
}

/// Flies `traj` with the vehicle, controller and disturbances of `opts`.
///
/// The vehicle starts on the trajectory's first state (plus the initial offset) with the nominal
/// flatness attitude and body rates and the rotors spinning at the first command. Errors are
/// measured on the true state at every control step (position error |p - p_d|; yaw error wrapped to
/// [-pi, pi), with the vehicle's yaw read as in [`model::yaw_of`]); `samples` are taken every
/// `sample_dt_s` (at the nearest control step) and at the end. The flight time is capped at 3600 s
/// and the step count at 4e6. A closed loop that diverges (non-finite state or a position error
/// above 10 km) is reported as `BadParameter { name: "gains" }`; cancellation is checked every
/// 1000 steps.
pub fn simulate(
    traj: &Trajectory,
    opts: &SimOptions,
    cancel: &Cancel,
) -> Result<Tracking, SimError> {
    run::simulate(traj, opts, cancel)
}
