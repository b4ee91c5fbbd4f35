//! Downloads of a finished mission: each sortie's plan exports, every drone's ground-station
//! files in one `fleet.zip`, and the sorties' operational intents. All are placed on the
//! mission's scene `geo_origin`; another tenant's mission answers 404, as the mission does.

use super::heavy::{heavy, heavy_permit, held_body};
use super::lookup::succeeded;
use crate::export::fleet::{FleetInput, FleetSortie, MissionClock};
use crate::export::{ExportError, ExportInput, ExportName};
use crate::mission::MissionResult;
use crate::scene::Scene;
use crate::service::budget::{self, Permit};
use crate::service::error::{ApiError, Problem};
use crate::service::job::{JobKind, Output};
use crate::service::state::AppState;
use crate::service::tenant::Caller;
use axum::extract::{Path, State};
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};
use std::sync::Arc;

/// The finished mission and its scene.
async fn mission(
    state: &AppState,
    caller: &Caller,
    id: &str,
) -> Result<(Arc<MissionResult>, Arc<Scene>), ApiError> {
    let (out, scene) = succeeded(state, caller, JobKind::Mission, id).await?;
    let Output::Mission(result) = out else {
        return Err(ApiError::Internal);
    };
    let Some(scene) = scene else {
        return Err(ApiError::Conflict(
            "the mission's scene is no longer kept, so it cannot be placed on Earth".into(),
        ));
    };
    Ok((result, scene))
}

/// The mission as the fleet exports read it.
fn fleet_input<'a>(id: &'a str, m: &'a MissionResult, scene: &'a Scene) -> FleetInput<'a> {
    FleetInput {
        mission_id: id,
        scene,
        sorties: m
            .sorties
            .iter()
            .map(|s| FleetSortie {
                drone: &s.drone,
                index: s.index,
                depart_s: s.depart_s,
                land_s: s.land_s,
                points: &s.points,
                plan: &s.plan,
            })
            .collect(),
        clock: MissionClock::new(m.start_time.as_deref()),
        buffer_m: m.intent_buffer_m,
    }
}

/// An export that did not come out, as the plan exports answer it.
fn export_problem(e: ExportError) -> ApiError {
    match e {
        e @ (ExportError::NoOrigin
        | ExportError::Empty
        | ExportError::TooLarge { .. }
        | ExportError::Takeoff { .. }) => ApiError::Conflict(e.to_string()),
        ExportError::UnknownName(n) => ApiError::NotFound(format!("no export is called {n:?}")),
        e @ ExportError::Write { .. } => {
            tracing::error!(error = %e, "export failed");
            ApiError::Internal
        }
    }
}

/// A download with its media type and file name, holding `permit` until it is sent.
fn download(
    bytes: Vec<u8>,
    content_type: &'static str,
    file: &str,
    permit: Option<Permit>,
) -> Result<Response, ApiError> {
    let mut res = held_body(bytes.into(), permit).into_response();
    res.headers_mut()
        .insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    let disposition = format!("attachment; filename=\"{file}\"");
    res.headers_mut().insert(
        header::CONTENT_DISPOSITION,
        HeaderValue::from_str(&disposition).map_err(|_| ApiError::Internal)?,
    );
    Ok(res)
}

/// One sortie's plan export (the names and formats of `GET /v1/plans/{id}/exports/{name}`),
/// starting and ending on its drone's pad. `k` indexes the mission's `result.sorties`.
#[utoipa::path(get, path = "/v1/missions/{id}/sorties/{k}/exports/{name}", tag = "missions",
    params(("id" = String, Path, description = "Job id"),
           ("k" = usize, Path, description = "0-based index into `result.sorties`"),
           ("name" = inline(crate::export::ExportName), Path, description = "The export's file name")),
    responses(
        (status = 200, description = "The file, with Content-Disposition: attachment and its file name",
            content((serde_json::Value = "application/json"), (String = "text/plain"),
                    (crate::export::name::ExportBytes = "application/vnd.google-earth.kmz"), (serde_json::Value = "application/geo+json"),
                    (String = "application/vnd.google-earth.kml+xml"), (String = "text/csv"))),
        (status = 404, description = "Unknown mission, sortie index out of range or unknown export name", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The mission has not succeeded, its scene has no geo_origin, the sortie is past its consumer's size limit, or the take-off climb is blocked", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn sortie_export(
    State(state): State<AppState>,
    caller: Caller,
    Path((id, k, name)): Path<(String, String, String)>,
) -> Result<Response, ApiError> {
    let name: ExportName = name
        .parse()
        .map_err(|e: ExportError| ApiError::NotFound(e.to_string()))?;
    let (m, scene) = mission(&state, &caller, &id).await?;
    let count = m.sorties.len();
    let k = k
        .parse::<usize>()
        .ok()
        .filter(|&k| k < count)
        .ok_or_else(|| {
            ApiError::NotFound(format!(
                "mission {id} has {count} sorties (0 to {}): no sortie {:?}",
                count.saturating_sub(1),
                k.chars().take(24).collect::<String>()
            ))
        })?;
    let bytes = heavy(move || {
        let input = ExportInput::new(&m.sorties[k].plan, &scene)?;
        crate::export::export(name, &input)
    })
    .await?
    .map_err(export_problem)?;
    download(bytes, name.content_type(), name.file_name(), None)
}

/// Every sortie's `mission.plan`, `mission.waypoints` and `wayline.kmz` in a folder per drone
/// (`{drone}/sortie-{index}/`), with a `manifest.json` (the `FleetManifest` schema).
#[utoipa::path(get, path = "/v1/missions/{id}/exports/fleet.zip", tag = "missions",
    params(("id" = String, Path, description = "Job id")),
    responses(
        (status = 200, description = "The archive", content_type = "application/zip", body = crate::export::name::ExportBytes),
        (status = 404, description = "Unknown mission", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The mission has not succeeded, its scene has no geo_origin, or a sortie cannot be exported", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn fleet_zip(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let (m, scene) = mission(&state, &caller, &id).await?;
    // Every sortie's files at once: the budget's share of a plot.
    let permit = heavy_permit(&state, budget::PLOT_BYTES)?;
    let job = id.clone();
    let bytes = heavy(move || crate::export::fleet_zip::fleet_zip(&fleet_input(&job, &m, &scene)))
        .await?
        .map_err(export_problem)?;
    download(bytes, "application/zip", "fleet.zip", Some(permit))
}

/// The sorties' operational intents: per sortie, 4-D volumes in the shape of ASTM F3548-21
/// (`volume.outline_polygon`, `altitude_lower`/`altitude_upper` on WGS84 in metres,
/// `time_start`/`time_end` in RFC 3339), one per 30 s of flight, covering the trajectory grown
/// by the tracking buffer. Without the mission's `start_time` the times are relative:
/// 1970-01-01T00:00:00Z plus mission seconds, and `relative` is true.
#[utoipa::path(get, path = "/v1/missions/{id}/exports/intents.json", tag = "missions",
    params(("id" = String, Path, description = "Job id")),
    responses(
        (status = 200, description = "The intents", body = crate::export::intents::Intents),
        (status = 404, description = "Unknown mission", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The mission has not succeeded or its scene has no geo_origin", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn intents(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let (m, scene) = mission(&state, &caller, &id).await?;
    let permit = heavy_permit(&state, budget::PLOT_BYTES)?;
    let job = id.clone();
    let bytes = heavy(move || {
        let doc = crate::export::intents::intents(&fleet_input(&job, &m, &scene))?;
        serde_json::to_vec(&doc).map_err(|e| ExportError::write("intents.json", e))
    })
    .await?
    .map_err(export_problem)?;
    download(bytes, "application/json", "intents.json", Some(permit))
}
