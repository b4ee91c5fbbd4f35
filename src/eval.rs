//! Evaluation (paper 5.4, Tables 2-5): deviation, histogram, length, clearance.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// One histogram bin of the deviation distribution. `hi_m` is null for the open last bin.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct HistogramBin {
    pub lo_m: f64,
    pub hi_m: Option<f64>,
    /// Share of samples in [lo_m, hi_m), 0..1.
    pub share: f64,
}

/// The figures of one plan. These names are the API contract.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Metrics {
    /// The paper's "Number of Collisions Detected": hits found and repaired by the collision loop.
    pub collisions_detected: u32,
    /// The paper's delta_dF: point-to-point mean distance after resampling both by arc length.
    pub mean_deviation_m: f64,
    /// Mean distance from trajectory samples to the nearest point of the route.
    pub mean_perpendicular_deviation_m: f64,
    /// Largest distance from the trajectory to the nearest point of the route (dense).
    pub max_deviation_m: f64,
    pub length_m: f64,
    pub route_length_m: f64,
    pub duration_s: f64,
    /// Smallest distance from the trajectory to any obstacle.
    pub min_clearance_m: f64,
    pub max_speed_mps: f64,
    pub max_accel_mps2: f64,
    pub segments: usize,
    pub deviation_histogram: Vec<HistogramBin>,
}
