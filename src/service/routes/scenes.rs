//! Scenes: the built-in default crane, and parametric cranes (one, or several along a quay) built
//! from their dimensions, with every check naming its field.

use super::heavy::read_json;
use super::responses::BodyRefused;
use crate::scene::Scene;
use crate::scene::quay_crane::QuayCraneParams;
use crate::service::error::{ApiError, FieldProblem, Problem};
use crate::service::state::AppState;
use axum::Json;
use axum::body::Body;
use axum::extract::State;
use axum::http::HeaderMap;

/// The built-in default quay crane scene.
#[utoipa::path(get, path = "/v1/scenes/default", tag = "scenes",
    responses((status = 200, description = "The default scene", body = Scene)))]
pub async fn default_scene() -> Json<Scene> {
    Json(crate::scene::quay_crane::default_scene())
}

/// The crane's problems as a 422, each pointer under `prefix` (e.g. "/cranes/1").
fn crane_problem(prefix: &str, issues: Vec<crate::scene::validate::FieldError>) -> ApiError {
    ApiError::Validation(
        issues
            .into_iter()
            .map(|e| FieldProblem {
                pointer: format!("{prefix}{}", e.pointer),
                message: e.message,
            })
            .collect(),
    )
}

/// Cranes whose footprints on the deck overlap (identical ones included) cannot both stand there:
/// each such crane after the first is named at its `center_y_m`.
fn overlapping_cranes(cranes: &[QuayCraneParams]) -> Vec<FieldProblem> {
    let mut out = Vec::new();
    for (k, c) in cranes.iter().enumerate() {
        let (lo, hi) = c.footprint();
        if let Some(j) = cranes[..k].iter().position(|o| {
            let (olo, ohi) = o.footprint();
            (0..2).all(|i| lo[i] < ohi[i] && olo[i] < hi[i])
        }) {
            out.push(FieldProblem {
                pointer: format!("/cranes/{k}/center_y_m"),
                message: format!(
                    "crane {k} overlaps crane {j} on the deck (y {:.1} .. {:.1} m against {:.1} .. {:.1} m): \
                     give the cranes different center_y_m, at least a width apart",
                    lo[1],
                    hi[1],
                    cranes[j].footprint().0[1],
                    cranes[j].footprint().1[1]
                ),
            });
        }
    }
    out
}

/// The parametric ship-to-shore crane: dimensions in (every field optional), a scene out.
#[utoipa::path(post, path = "/v1/scenes/quay-crane", tag = "scenes",
    request_body(content = QuayCraneParams, content_type = "application/json"),
    responses(
        (status = 200, description = "The crane as a scene, with its 40 vulnerable points and expert order", body = Scene),
        (status = 400, description = "Malformed JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Not a buildable crane", body = Problem, content_type = "application/problem+json"),
        BodyRefused,
    ))]
pub async fn quay_crane_scene(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: Body,
) -> Result<Json<Scene>, ApiError> {
    let (params, _permit): (QuayCraneParams, _) = read_json(&state, &headers, body).await?;
    params.check().map_err(|m| crane_problem("", m))?;
    Ok(Json(params.scene()))
}

/// Several cranes along the quay (side by side in y), one mission through all of them.
#[derive(Clone, Debug, serde::Deserialize, serde::Serialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"cranes": [{}, {"center_y_m": 155.0}]}))]
pub struct QuayRequest {
    /// One to 32 cranes (a terminal's quay line: 15 to 30 ship-to-shore cranes); ids get a prefix
    /// per crane ("C2-L7"). Their footprints on the deck must not overlap (give each its own
    /// `center_y_m`, at least a crane's width apart).
    #[schema(min_items = 1, max_items = 32)]
    pub cranes: Vec<QuayCraneParams>,
}

/// A quay of several parametric cranes as one scene.
#[utoipa::path(post, path = "/v1/scenes/quay", tag = "scenes",
    request_body(content = QuayRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The cranes as one scene", body = Scene),
        (status = 400, description = "Malformed JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Not buildable cranes", body = Problem, content_type = "application/problem+json"),
        BodyRefused,
    ))]
pub async fn quay_scene(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: Body,
) -> Result<Json<Scene>, ApiError> {
    let (req, _permit): (QuayRequest, _) = read_json(&state, &headers, body).await?;
    let max = crate::scene::quay_crane::MAX_QUAY_CRANES;
    if req.cranes.is_empty() || req.cranes.len() > max {
        return Err(ApiError::field(
            "/cranes",
            format!("give 1 to {max} cranes, got {}", req.cranes.len()),
        ));
    }
    let mut problems = Vec::new();
    for (k, c) in req.cranes.iter().enumerate() {
        if let Err(m) = c.check()
            && let ApiError::Validation(p) = crane_problem(&format!("/cranes/{k}"), m)
        {
            problems.extend(p);
        }
    }
    if problems.is_empty() {
        problems = overlapping_cranes(&req.cranes);
    }
    if !problems.is_empty() {
        return Err(ApiError::Validation(problems));
    }
    let scene = crate::scene::quay_crane::quay(&req.cranes);
    let issues = crate::scene::validate::validate(&scene, &Default::default());
    if let Some(e) = issues.first() {
        return Err(ApiError::field(
            "/cranes",
            format!(
                "the cranes overlap or leave no room: {}: {}",
                e.pointer, e.message
            ),
        ));
    }
    Ok(Json(scene))
}
