//! The server's effective defaults (`GET /v1/defaults`), for forms that show them.

use crate::pipeline;
use crate::scene::quay_crane::QuayCraneParams;
use axum::Json;

/// The effective defaults: what a plan takes for each parameter left out, per method (on the
/// default crane; `safety_margin_m` is the scene's own), the default crane's dimensions, and the
/// comparison's trials.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct Defaults {
    /// Per method name (`quayplan`, `corridor`, `uqp`): the parameters it plans with by default.
    pub methods: std::collections::BTreeMap<String, pipeline::PlanParams>,
    /// The method a request without `method` gets.
    pub method: pipeline::Method,
    /// The dimensions of the default crane (`POST /v1/scenes/quay-crane` with `{}`).
    pub crane: QuayCraneParams,
    /// Trials per method of a comparison without `trials`.
    pub trials: u32,
    /// Most trials a comparison may ask for.
    pub max_trials: u32,
}

/// Trials per method when a comparison does not say (`pipeline::prepare_compare` uses the same).
pub const DEFAULT_TRIALS: u32 = crate::request::limits::DEFAULT_TRIALS;

/// The server's effective defaults, for forms that show them.
#[utoipa::path(get, path = "/v1/defaults", tag = "scenes",
    responses((status = 200, description = "The defaults", body = Defaults)))]
pub async fn defaults() -> Json<Defaults> {
    Json(effective_defaults())
}

pub fn effective_defaults() -> Defaults {
    let scene = crate::scene::quay_crane::default_scene();
    Defaults {
        methods: pipeline::Method::ALL
            .iter()
            .map(|m| {
                (
                    m.as_str().to_string(),
                    crate::request::default_params(*m, &scene),
                )
            })
            .collect(),
        method: pipeline::Method::default(),
        crane: QuayCraneParams::default(),
        trials: DEFAULT_TRIALS,
        max_trials: crate::request::limits::MAX_TRIALS,
    }
}
