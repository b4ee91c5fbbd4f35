//! What the simulated vehicle flies through: the disturbances a plan may ask for, checked.

use super::issue::FieldIssue;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// What the simulated vehicle flies through. Wind or gusts switch aerodynamic drag on.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"wind_mps": [8.0, 0.0, 0.0], "gust_std_mps": 2.0, "sensor_noise": true}))]
pub struct SimulationInput {
    /// Steady wind in the world frame, [x, y, z] in m/s (at most 30 long).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(min_items = 3, max_items = 3)]
    pub wind_mps: Option<[f64; 3]>,
    /// Gust standard deviation on each horizontal axis (a third of it vertically), m/s, at most 15.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(minimum = 0.0, maximum = 15.0)]
    pub gust_std_mps: Option<f64>,
    /// RTK-GNSS/INS-like estimate errors (2 cm, 2 cm/s, 0.2 degree) and gyro noise (0.5 degree/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_noise: Option<bool>,
    /// Where the vehicle starts relative to the trajectory's first point, [x, y, z] in m (at most
    /// 20 m away).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(min_items = 3, max_items = 3)]
    pub initial_offset_m: Option<[f64; 3]>,
}

impl SimulationInput {
    /// Every out-of-range field, with pointers under `base` (e.g. "/simulation").
    pub fn check(&self, base: &str) -> Vec<FieldIssue> {
        let mut issues = Vec::new();
        let vec_in =
            |issues: &mut Vec<FieldIssue>, name: &str, v: &Option<[f64; 3]>, max_norm: f64| {
                if let Some(v) = v {
                    for (k, c) in v.iter().enumerate() {
                        if !c.is_finite() {
                            issues.push(FieldIssue::new(
                                format!("{base}/{name}/{k}"),
                                "must be finite",
                            ));
                        }
                    }
                    let n = v.iter().map(|c| c * c).sum::<f64>().sqrt();
                    if n.is_finite() && n > max_norm {
                        issues.push(FieldIssue::new(
                            format!("{base}/{name}"),
                            format!("must be at most {max_norm} long, got {n:.3}"),
                        ));
                    }
                }
            };
        vec_in(&mut issues, "wind_mps", &self.wind_mps, 30.0);
        vec_in(
            &mut issues,
            "initial_offset_m",
            &self.initial_offset_m,
            20.0,
        );
        if let Some(g) = self.gust_std_mps
            && !(g.is_finite() && (0.0..=15.0).contains(&g))
        {
            issues.push(FieldIssue::new(
                format!("{base}/gust_std_mps"),
                format!("must be in [0, 15], got {g}"),
            ));
        }
        issues
    }

    /// The simulator's disturbance settings.
    pub fn disturbances(&self) -> crate::sim::Disturbances {
        let mut d = if self.sensor_noise.unwrap_or(false) {
            crate::sim::Disturbances::windy(0.0, 0.0, 0.0)
        } else {
            crate::sim::Disturbances::default()
        };
        let wind = self.wind_mps.unwrap_or([0.0; 3]);
        let gust = self.gust_std_mps.unwrap_or(0.0);
        d.wind_mps = wind;
        d.gust_std_mps = [gust, gust, gust / 3.0];
        d.drag = wind.iter().any(|c| *c != 0.0) || gust > 0.0 || d.drag;
        if let Some(o) = self.initial_offset_m {
            d.initial_offset_m = o;
        }
        d
    }
}
