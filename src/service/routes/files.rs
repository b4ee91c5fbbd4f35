//! Files made from a finished job: SVG plots of plans and comparisons, the sampled trajectory as
//! CSV (streamed), and a plan's geographic exports as downloads.

use super::heavy::{heavy, heavy_permit, held_body};
use super::lookup::succeeded;
use super::responses::{NotSucceeded, UnknownJob, UnknownPlot};
use crate::service::budget::{self, Permit};
use crate::service::error::{ApiError, Problem};
use crate::service::job::{JobKind, Output};
use crate::service::state::AppState;
use crate::service::tenant::Caller;
use axum::body::Body;
use axum::extract::{Path, Query, State};
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};
use std::convert::Infallible;
use std::sync::Arc;

fn plot_answer(
    r: Result<Result<String, crate::plot::PlotError>, tokio::task::JoinError>,
    permit: Permit,
) -> Result<Response, ApiError> {
    use crate::plot::PlotError;
    match r.map_err(|_| ApiError::Internal)? {
        Ok(svg) => {
            let mut res = held_body(svg.into(), Some(permit)).into_response();
            res.headers_mut().insert(
                header::CONTENT_TYPE,
                HeaderValue::from_static(crate::plot::SVG_CONTENT_TYPE),
            );
            Ok(res)
        }
        Err(e @ (PlotError::UnknownKind { .. } | PlotError::NotAvailable { .. })) => {
            Err(ApiError::NotFound(e.to_string()))
        }
        Err(PlotError::Render(msg)) => {
            tracing::error!(error = %msg, "plot rendering failed");
            Err(ApiError::Internal)
        }
    }
}

/// `?bins=` of the histogram plot.
#[derive(Clone, Debug, Default, serde::Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
pub struct PlotQuery {
    /// Histogram bins: `fit` (default: round bins fitted to the flight's largest deviation) or
    /// `edges` (the plan's `histogram_edges_m`, the paper's 5 m bins by default). Other plots
    /// ignore it.
    #[param(pattern = "^(fit|edges)$")]
    pub bins: Option<String>,
}

/// An SVG plot of a finished plan: `scene.svg`, `deviation.svg`, `histogram.svg`, `speed.svg`, or
/// `tracking.svg` (simulated plans only).
#[utoipa::path(get, path = "/v1/plans/{id}/plots/{file}", tag = "plans",
    params(("id" = String, Path, description = "Job id"),
           ("file" = String, Path, description = "scene.svg, deviation.svg, histogram.svg, speed.svg or tracking.svg"),
           PlotQuery),
    responses(
        (status = 200, description = "The plot", content_type = "image/svg+xml", body = String),
        (status = 400, description = "Malformed query string (e.g. `bins` given twice)", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Unknown `bins`", body = Problem, content_type = "application/problem+json"),
        UnknownPlot, NotSucceeded,
    ))]
pub async fn plan_plot(
    State(state): State<AppState>,
    caller: Caller,
    Path((id, file)): Path<(String, String)>,
    Query(q): Query<PlotQuery>,
) -> Result<Response, ApiError> {
    let bins = match q.bins.as_deref() {
        None => crate::plot::HistogramBins::default(),
        Some(b) => b
            .parse()
            .map_err(|m: String| ApiError::field("/bins", format!("query parameter bins: {m}")))?,
    };
    let opts = crate::plot::PlotOptions { bins };
    let kind: crate::plot::PlotKind = file
        .parse()
        .map_err(|e: crate::plot::PlotError| ApiError::NotFound(e.to_string()))?;
    let (out, scene) = succeeded(&state, &caller, JobKind::Plan, &id).await?;
    let Output::Plan(result) = out else {
        return Err(ApiError::Internal);
    };
    let scene = scene.unwrap_or_else(|| Arc::new(crate::scene::quay_crane::default_scene()));
    let permit = heavy_permit(&state, budget::PLOT_BYTES)?;
    plot_answer(
        tokio::task::spawn_blocking(move || {
            crate::plot::render_plan_with(kind, &scene, &result, opts)
        })
        .await,
        permit,
    )
}

/// An SVG plot of a finished comparison: `comparison.svg`.
#[utoipa::path(get, path = "/v1/comparisons/{id}/plots/{file}", tag = "comparisons",
    params(("id" = String, Path, description = "Job id"), ("file" = String, Path, description = "comparison.svg")),
    responses(
        (status = 200, description = "The plot", content_type = "image/svg+xml", body = String),
        UnknownPlot, NotSucceeded,
    ))]
pub async fn comparison_plot(
    State(state): State<AppState>,
    caller: Caller,
    Path((id, file)): Path<(String, String)>,
) -> Result<Response, ApiError> {
    let kind: crate::plot::ComparisonPlotKind = file
        .parse()
        .map_err(|e: crate::plot::PlotError| ApiError::NotFound(e.to_string()))?;
    let (out, _) = succeeded(&state, &caller, JobKind::Comparison, &id).await?;
    let Output::Comparison(result) = out else {
        return Err(ApiError::Internal);
    };
    let permit = heavy_permit(&state, budget::PLOT_BYTES)?;
    plot_answer(
        tokio::task::spawn_blocking(move || crate::plot::render_comparison(kind, &result)).await,
        permit,
    )
}

/// The trajectory sampled at the plan's `sample_dt_s`: t, position, yaw, velocity and deviation.
#[utoipa::path(get, path = "/v1/plans/{id}/samples.csv", tag = "plans",
    params(("id" = String, Path, description = "Job id")),
    responses(
        (status = 200, description = "CSV with header t_s,x_m,y_m,z_m,yaw_rad,vx_mps,vy_mps,vz_mps,deviation_m", content_type = "text/csv", body = String),
        UnknownJob, NotSucceeded,
    ))]
pub async fn plan_samples(
    State(state): State<AppState>,
    caller: Caller,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let (out, _) = succeeded(&state, &caller, JobKind::Plan, &id).await?;
    let Output::Plan(result) = out else {
        return Err(ApiError::Internal);
    };
    // Streamed: a few thousand rows per piece, each made on a blocking thread, under one permit
    // for the whole download (so concurrent downloads are bounded by the budget).
    const ROWS_PER_PIECE: usize = 4096;
    let permit = heavy_permit(&state, budget::CSV_STREAM_BYTES)?;
    let dt = result.params.sample_dt_s;
    let writer = tokio::task::spawn_blocking(move || crate::export::SamplesCsv::new(result, dt))
        .await
        .map_err(|_| ApiError::Internal)?;
    let stream =
        futures_util::stream::unfold((Some(writer), permit), |(writer, permit)| async move {
            let mut w = writer?;
            let (w, piece) = heavy(move || {
                let piece = w.next_chunk(ROWS_PER_PIECE);
                (w, piece)
            })
            .await
            .ok()?;
            let piece = piece?;
            Some((
                Ok::<_, Infallible>(axum::body::Bytes::from(piece)),
                (Some(w), permit),
            ))
        });
    let mut res = Body::from_stream(stream).into_response();
    res.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static(crate::export::CSV_CONTENT_TYPE),
    );
    res.headers_mut().insert(
        header::CONTENT_DISPOSITION,
        HeaderValue::from_static("attachment; filename=\"samples.csv\""),
    );
    Ok(res)
}

/// A geographic export of a finished plan, as a download: a QGroundControl plan
/// (`mission.plan`), the same mission as `QGC WPL 110` (`mission.waypoints`), a DJI WPML wayline
/// (`wayline.kmz`), the route as GeoJSON (`route.geojson`) or KML (`route.kml`), or offboard
/// setpoints (`setpoints.csv`). The plan's scene needs a `geo_origin`.
#[utoipa::path(get, path = "/v1/plans/{id}/exports/{name}", tag = "plans",
    params(("id" = String, Path, description = "Job id"),
           ("name" = inline(crate::export::ExportName), Path, description = "The export's file name")),
    responses(
        // The KMZ first: a generator that reads one media type per response (openapi-python-client
        // takes the first) then returns every export as bytes, which a download is.
        (status = 200, description = "The file, with Content-Disposition: attachment and its file name",
            content((crate::export::name::ExportBytes = "application/vnd.google-earth.kmz"),
                    (serde_json::Value = "application/json"), (String = "text/plain"), (serde_json::Value = "application/geo+json"),
                    (String = "application/vnd.google-earth.kml+xml"), (String = "text/csv"))),
        (status = 404, description = "Unknown job or export name", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job has not succeeded, its scene has no geo_origin, the mission is past its consumer's size limit, or the take-off climb is blocked", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn plan_export(
    State(state): State<AppState>,
    caller: Caller,
    Path((id, name)): Path<(String, String)>,
) -> Result<Response, ApiError> {
    use crate::export::{ExportError, ExportInput, ExportName};
    let name: ExportName = name
        .parse()
        .map_err(|e: ExportError| ApiError::NotFound(e.to_string()))?;
    let (out, scene) = succeeded(&state, &caller, JobKind::Plan, &id).await?;
    let Output::Plan(result) = out else {
        return Err(ApiError::Internal);
    };
    let Some(scene) = scene else {
        return Err(ApiError::Conflict(
            "the plan's scene is no longer kept, so it cannot be placed on Earth".into(),
        ));
    };
    let bytes = tokio::task::spawn_blocking(move || {
        let input = ExportInput::new(&result, &scene)?;
        crate::export::export(name, &input)
    })
    .await
    .map_err(|_| ApiError::Internal)?;
    let bytes = match bytes {
        Ok(b) => b,
        Err(
            e @ (ExportError::NoOrigin
            | ExportError::Empty
            | ExportError::TooLarge { .. }
            | ExportError::Takeoff { .. }),
        ) => {
            return Err(ApiError::Conflict(e.to_string()));
        }
        Err(ExportError::UnknownName(n)) => {
            return Err(ApiError::NotFound(format!("no export is called {n:?}")));
        }
        Err(e @ ExportError::Write { .. }) => {
            tracing::error!(error = %e, "export failed");
            return Err(ApiError::Internal);
        }
    };
    let mut res = bytes.into_response();
    res.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static(name.content_type()),
    );
    let disposition = format!("attachment; filename=\"{}\"", name.file_name());
    res.headers_mut().insert(
        header::CONTENT_DISPOSITION,
        HeaderValue::from_str(&disposition).map_err(|_| ApiError::Internal)?,
    );
    Ok(res)
}
