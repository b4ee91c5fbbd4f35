//! Handlers, one per endpoint, annotated for utoipa. The router and the OpenAPI document are built
//! from the same `routes!` list in `super::api_router`, so they cannot disagree.

use super::AppState;
use super::body::{is_json, parse, read_limited, refine_scene};
use super::dto::{
    Accepted, ComparisonJob, Health, Links, PlanJob, StreamEvent, WaitQuery, job_json,
};
use super::error::{ApiError, FieldProblem, Problem};
use super::jobs::{JobKind, JobStatus, SubmitError, Work};
use crate::pipeline::{self, PlanError};
use crate::request::{CompareRequest, PlanRequest};
use crate::scene::Scene;
use crate::scene::quay_crane::QuayCraneParams;
use axum::Json;
use axum::body::Body;
use axum::extract::{Path, Query, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use futures_util::stream::Stream;
use std::convert::Infallible;
use std::sync::Arc;
use std::time::Duration;

fn plan_error(e: PlanError) -> ApiError {
    match e {
        PlanError::Invalid(issues) => ApiError::Validation(
            issues
                .into_iter()
                .map(|i| FieldProblem {
                    pointer: i.pointer,
                    message: i.message,
                })
                .collect(),
        ),
        other => {
            let p = super::jobs::plan_error_problem(&other);
            ApiError::Validation(if p.errors.is_empty() {
                vec![FieldProblem {
                    pointer: String::new(),
                    message: p.detail,
                }]
            } else {
                p.errors
            })
        }
    }
}

fn wait_seconds(q: &WaitQuery) -> Result<Option<f64>, ApiError> {
    match q.wait {
        None => Ok(None),
        Some(w) if w.is_finite() && (0.0..=60.0).contains(&w) => Ok(Some(w)),
        Some(w) => Err(ApiError::field(
            "/wait",
            format!("query parameter wait must be in [0, 60] seconds, got {w}"),
        )),
    }
}

fn submit_error(e: SubmitError, state: &AppState) -> ApiError {
    match e {
        SubmitError::QueueFull => {
            // A rough hint: one job's typical time per queued job per worker, at least 1 s.
            let per_worker = state.jobs.queued() / state.jobs.config().workers.max(1);
            ApiError::QueueFull {
                retry_after_s: (per_worker as u64).clamp(1, 60),
            }
        }
        SubmitError::ShuttingDown => ApiError::ShuttingDown,
    }
}

async fn read_json<T: serde::de::DeserializeOwned>(
    state: &AppState,
    headers: &HeaderMap,
    body: Body,
) -> Result<T, ApiError> {
    if !is_json(headers) {
        return Err(ApiError::UnsupportedMediaType);
    }
    let bytes = read_limited(body, state.cfg.max_body_bytes).await?;
    parse::<T>(&bytes, refine_scene)
}

/// Waits for the job to finish, up to `secs`. True if it did.
async fn wait_final(state: &AppState, id: &str, secs: f64) -> bool {
    let Some(mut rx) = state.jobs.subscribe(id) else {
        return true;
    };
    let until = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    loop {
        if state.jobs.get(id).is_none_or(|s| s.status.is_final()) {
            return true;
        }
        match tokio::time::timeout_at(until, rx.changed()).await {
            Ok(Ok(())) => continue,
            Ok(Err(_)) => return true,
            Err(_) => return false,
        }
    }
}

async fn submit(
    state: AppState,
    kind: JobKind,
    work: Work,
    scene: Option<Arc<Scene>>,
    wait: Option<f64>,
) -> Result<Response, ApiError> {
    let jobs = state.jobs.clone();
    let id = tokio::task::spawn_blocking(move || jobs.submit(kind, work, scene))
        .await
        .map_err(|_| ApiError::Internal)?
        .map_err(|e| submit_error(e, &state))?;
    let links = Links::of(kind, &id);
    let location = links.self_.clone();
    if let Some(secs) = wait
        && wait_final(&state, &id, secs).await
        && let Some(s) = state.jobs.get(&id)
    {
        let mut r = (StatusCode::OK, Json(job_json(&s, kind))).into_response();
        r.headers_mut().insert(
            header::LOCATION,
            HeaderValue::from_str(&location).map_err(|_| ApiError::Internal)?,
        );
        return Ok(r);
    }
    let body = Accepted {
        id,
        status: JobStatus::Queued,
        links,
    };
    let mut r = (StatusCode::ACCEPTED, Json(body)).into_response();
    r.headers_mut().insert(
        header::LOCATION,
        HeaderValue::from_str(&location).map_err(|_| ApiError::Internal)?,
    );
    Ok(r)
}

/// Queue a planning job.
#[utoipa::path(post, path = "/v1/plans", tag = "plans", params(WaitQuery),
    request_body(content = PlanRequest, content_type = "application/json"),
    responses(
        (status = 202, description = "Queued; poll `Location`", body = Accepted,
            headers(("Location" = String, description = "The job's URL"))),
        (status = 200, description = "Finished within `wait` seconds", body = PlanJob),
        (status = 400, description = "Malformed JSON (line and column)", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid: one JSON pointer per error", body = Problem, content_type = "application/problem+json"),
        (status = 429, description = "Queue full; see Retry-After", body = Problem, content_type = "application/problem+json",
            headers(("Retry-After" = u64, description = "Seconds"))),
        (status = 503, description = "Shutting down", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn create_plan(
    State(state): State<AppState>,
    Query(q): Query<WaitQuery>,
    headers: HeaderMap,
    body: Body,
) -> Result<Response, ApiError> {
    create(
        state,
        q,
        headers,
        body,
        JobKind::Plan,
        |req: PlanRequest| {
            let p = pipeline::prepare(&req)?;
            Ok((Arc::new(p.scene.clone()), Work::Plan(Box::new(p))))
        },
    )
    .await
}

/// Queue a comparison of the methods over N trials (`quayplan compare` as a service).
#[utoipa::path(post, path = "/v1/comparisons", tag = "comparisons", params(WaitQuery),
    request_body(content = CompareRequest, content_type = "application/json"),
    responses(
        (status = 202, description = "Queued; poll `Location`", body = Accepted,
            headers(("Location" = String, description = "The job's URL"))),
        (status = 200, description = "Finished within `wait` seconds", body = ComparisonJob),
        (status = 400, description = "Malformed JSON", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid", body = Problem, content_type = "application/problem+json"),
        (status = 429, description = "Queue full", body = Problem, content_type = "application/problem+json",
            headers(("Retry-After" = u64, description = "Seconds"))),
        (status = 503, description = "Shutting down", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn create_comparison(
    State(state): State<AppState>,
    Query(q): Query<WaitQuery>,
    headers: HeaderMap,
    body: Body,
) -> Result<Response, ApiError> {
    create(
        state,
        q,
        headers,
        body,
        JobKind::Comparison,
        |req: CompareRequest| {
            let p = pipeline::prepare_compare(&req)?;
            Ok((Arc::new(p.scene.clone()), Work::Comparison(Box::new(p))))
        },
    )
    .await
}

/// The shared body of the two POST handlers: read and check the request (validation runs on a
/// blocking thread, since a large mesh takes a while to index), then queue it.
async fn create<R, F>(
    state: AppState,
    q: WaitQuery,
    headers: HeaderMap,
    body: Body,
    kind: JobKind,
    prepare: F,
) -> Result<Response, ApiError>
where
    R: serde::de::DeserializeOwned + Send + 'static,
    F: FnOnce(R) -> Result<(Arc<Scene>, Work), PlanError> + Send + 'static,
{
    let wait = wait_seconds(&q)?;
    let req: R = read_json(&state, &headers, body).await?;
    let (scene, work) = tokio::task::spawn_blocking(move || prepare(req))
        .await
        .map_err(|_| ApiError::Internal)?
        .map_err(plan_error)?;
    submit(state, kind, work, Some(scene), wait).await
}

fn find(state: &AppState, kind: JobKind, id: &str) -> Result<super::jobs::Snapshot, ApiError> {
    match state.jobs.get(id) {
        Some(s) if s.kind == kind || s.status == JobStatus::Expired => Ok(s),
        _ => Err(ApiError::NotFound(format!(
            "no {} job with id {id}",
            kind.collection().trim_end_matches('s')
        ))),
    }
}

/// A planning job: status, progress, and the result or the error.
#[utoipa::path(get, path = "/v1/plans/{id}", tag = "plans", params(("id" = String, Path, description = "Job id")),
    responses(
        (status = 200, description = "The job", body = PlanJob),
        (status = 404, description = "Unknown job", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_plan(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let s = find(&state, JobKind::Plan, &id)?;
    Ok(Json(job_json(&s, JobKind::Plan)).into_response())
}

/// A comparison job.
#[utoipa::path(get, path = "/v1/comparisons/{id}", tag = "comparisons", params(("id" = String, Path, description = "Job id")),
    responses(
        (status = 200, description = "The job", body = ComparisonJob),
        (status = 404, description = "Unknown job", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_comparison(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let s = find(&state, JobKind::Comparison, &id)?;
    Ok(Json(job_json(&s, JobKind::Comparison)).into_response())
}

async fn cancel(state: AppState, kind: JobKind, id: String) -> Result<Response, ApiError> {
    find(&state, kind, &id)?;
    match state.jobs.cancel(&id) {
        None => Err(ApiError::NotFound(format!("no job with id {id}"))),
        Some(Err(status)) => Err(ApiError::Conflict(format!(
            "the job is already {}",
            status.as_str()
        ))),
        Some(Ok(s)) => Ok((StatusCode::ACCEPTED, Json(job_json(&s, kind))).into_response()),
    }
}

/// Cancel a queued or running planning job (cooperative: it stops at the next check).
#[utoipa::path(delete, path = "/v1/plans/{id}", tag = "plans", params(("id" = String, Path, description = "Job id")),
    responses(
        (status = 202, description = "Cancellation requested; the job ends as `cancelled`", body = PlanJob),
        (status = 404, description = "Unknown job", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "Already finished", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn cancel_plan(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    cancel(state, JobKind::Plan, id).await
}

/// Cancel a queued or running comparison.
#[utoipa::path(delete, path = "/v1/comparisons/{id}", tag = "comparisons", params(("id" = String, Path, description = "Job id")),
    responses(
        (status = 202, description = "Cancellation requested", body = ComparisonJob),
        (status = 404, description = "Unknown job", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "Already finished", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn cancel_comparison(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    cancel(state, JobKind::Comparison, id).await
}

fn events(
    state: AppState,
    kind: JobKind,
    id: String,
) -> Result<Sse<impl Stream<Item = Result<Event, Infallible>>>, ApiError> {
    find(&state, kind, &id)?;
    let rx = state.jobs.subscribe(&id);
    let stream = futures_util::stream::unfold(
        (rx, None::<(JobStatus, String)>, false),
        move |(mut rx, last, done)| {
            let state = state.clone();
            let id = id.clone();
            async move {
                if done {
                    return None;
                }
                loop {
                    let snap = state.jobs.get(&id)?;
                    let key = (snap.status, format!("{:?}", snap.progress));
                    if snap.status.is_final() {
                        let ev = Event::default()
                            .event("done")
                            .json_data(job_json(&snap, kind))
                            .ok()?;
                        return Some((Ok(ev), (rx, Some(key), true)));
                    }
                    if last.as_ref() != Some(&key) {
                        let data =
                            serde_json::json!({"status": snap.status, "progress": snap.progress});
                        let ev = Event::default().event("progress").json_data(data).ok()?;
                        return Some((Ok(ev), (rx, Some(key), false)));
                    }
                    match rx.as_mut() {
                        Some(r) => {
                            if r.changed().await.is_err() {
                                rx = None;
                            }
                        }
                        None => tokio::time::sleep(Duration::from_millis(100)).await,
                    }
                }
            }
        },
    );
    Ok(Sse::new(stream).keep_alive(KeepAlive::default()))
}

/// Server-sent events: `progress` on every stage change, then one `done` carrying the job.
#[utoipa::path(get, path = "/v1/plans/{id}/events", tag = "plans", params(("id" = String, Path, description = "Job id")),
    responses(
        (status = 200, description = "An event stream", content_type = "text/event-stream", body = StreamEvent),
        (status = 404, description = "Unknown job", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn plan_events(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    Ok(events(state, JobKind::Plan, id)?.into_response())
}

/// Server-sent events of a comparison.
#[utoipa::path(get, path = "/v1/comparisons/{id}/events", tag = "comparisons", params(("id" = String, Path, description = "Job id")),
    responses(
        (status = 200, description = "An event stream", content_type = "text/event-stream", body = StreamEvent),
        (status = 404, description = "Unknown job", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn comparison_events(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    Ok(events(state, JobKind::Comparison, id)?.into_response())
}

/// The built-in default quay crane scene.
#[utoipa::path(get, path = "/v1/scenes/default", tag = "scenes",
    responses((status = 200, description = "The default scene", body = Scene)))]
pub async fn default_scene() -> Json<Scene> {
    Json(crate::scene::quay_crane::default_scene())
}

/// Liveness: the process answers.
#[utoipa::path(get, path = "/healthz", tag = "operations",
    responses((status = 200, description = "Alive", body = Health)))]
pub async fn healthz(State(state): State<AppState>) -> Json<Health> {
    Json(health(&state, "ok"))
}

fn health(state: &AppState, status: &str) -> Health {
    Health {
        status: status.into(),
        workers: state.jobs.config().workers,
        queued: state.jobs.queued(),
        running: state.jobs.running(),
        queue_capacity: state.jobs.config().queue,
    }
}

/// Readiness: the workers are alive and the queue is not full.
#[utoipa::path(get, path = "/readyz", tag = "operations",
    responses(
        (status = 200, description = "Ready", body = Health),
        (status = 503, description = "Not ready (queue full, no workers, or draining)", body = Health),
    ))]
pub async fn readyz(State(state): State<AppState>) -> Response {
    if state.jobs.ready() {
        Json(health(&state, "ok")).into_response()
    } else {
        let s = if state.jobs.is_draining() {
            "draining"
        } else {
            "not_ready"
        };
        (StatusCode::SERVICE_UNAVAILABLE, Json(health(&state, s))).into_response()
    }
}

/// Prometheus metrics (text exposition format).
#[utoipa::path(get, path = "/metrics", tag = "operations",
    responses((status = 200, description = "Prometheus text", content_type = "text/plain", body = String)))]
pub async fn metrics(State(state): State<AppState>) -> Response {
    state.jobs.sweep();
    let mut r = state.metrics.render().into_response();
    r.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"),
    );
    r
}

fn crane_problem(prefix: &str, msg: String) -> ApiError {
    let field = msg
        .split_whitespace()
        .next()
        .unwrap_or("")
        .trim_matches(|c: char| !c.is_ascii_alphanumeric() && c != '_');
    let pointer = if field.ends_with("_m") {
        format!("{prefix}/{field}")
    } else {
        prefix.to_string()
    };
    ApiError::field(pointer, msg)
}

/// The parametric ship-to-shore crane: dimensions in (every field optional), a scene out.
#[utoipa::path(post, path = "/v1/scenes/quay-crane", tag = "scenes",
    request_body(content = QuayCraneParams, content_type = "application/json"),
    responses(
        (status = 200, description = "The crane as a scene, with its 40 vulnerable points and expert order", body = Scene),
        (status = 400, description = "Malformed JSON", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Not a buildable crane", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn quay_crane_scene(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: Body,
) -> Result<Json<Scene>, ApiError> {
    let params: QuayCraneParams = read_json(&state, &headers, body).await?;
    params.check().map_err(|m| crane_problem("", m))?;
    Ok(Json(params.scene()))
}

/// Several cranes along the quay (side by side in y), one mission through all of them.
#[derive(Clone, Debug, serde::Deserialize, serde::Serialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"cranes": [{}, {"center_y_m": 155.0}]}))]
pub struct QuayRequest {
    /// One to eight cranes; ids get a prefix per crane ("C2-L7").
    pub cranes: Vec<QuayCraneParams>,
}

/// A quay of several parametric cranes as one scene.
#[utoipa::path(post, path = "/v1/scenes/quay", tag = "scenes",
    request_body(content = QuayRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The cranes as one scene", body = Scene),
        (status = 400, description = "Malformed JSON", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Not buildable cranes", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn quay_scene(
    State(state): State<AppState>,
    headers: HeaderMap,
    body: Body,
) -> Result<Json<Scene>, ApiError> {
    let req: QuayRequest = read_json(&state, &headers, body).await?;
    if req.cranes.is_empty() || req.cranes.len() > 8 {
        return Err(ApiError::field(
            "/cranes",
            format!("give 1 to 8 cranes, got {}", req.cranes.len()),
        ));
    }
    for (k, c) in req.cranes.iter().enumerate() {
        c.check()
            .map_err(|m| crane_problem(&format!("/cranes/{k}"), m))?;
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

fn succeeded(
    state: &AppState,
    kind: JobKind,
    id: &str,
) -> Result<(super::jobs::Output, Option<Arc<Scene>>), ApiError> {
    let s = find(state, kind, id)?;
    match (s.status, s.output) {
        (JobStatus::Succeeded, Some(o)) => Ok((o, s.scene)),
        (status, _) => Err(ApiError::Conflict(format!(
            "the job is {}, not succeeded: there is nothing to draw yet",
            status.as_str()
        ))),
    }
}

fn plot_answer(
    r: Result<Result<String, crate::plot::PlotError>, tokio::task::JoinError>,
) -> Result<Response, ApiError> {
    use crate::plot::PlotError;
    match r.map_err(|_| ApiError::Internal)? {
        Ok(svg) => {
            let mut res = svg.into_response();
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

/// An SVG plot of a finished plan: `scene.svg`, `deviation.svg`, `histogram.svg`, `speed.svg`, or
/// `tracking.svg` (simulated plans only).
#[utoipa::path(get, path = "/v1/plans/{id}/plots/{file}", tag = "plans",
    params(("id" = String, Path, description = "Job id"),
           ("file" = String, Path, description = "scene.svg, deviation.svg, histogram.svg, speed.svg or tracking.svg")),
    responses(
        (status = 200, description = "The plot", content_type = "image/svg+xml", body = String),
        (status = 404, description = "Unknown job or plot", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job has not succeeded", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn plan_plot(
    State(state): State<AppState>,
    Path((id, file)): Path<(String, String)>,
) -> Result<Response, ApiError> {
    let kind: crate::plot::PlotKind = file
        .parse()
        .map_err(|e: crate::plot::PlotError| ApiError::NotFound(e.to_string()))?;
    let (out, scene) = succeeded(&state, JobKind::Plan, &id)?;
    let super::jobs::Output::Plan(result) = out else {
        return Err(ApiError::Internal);
    };
    let scene = scene.unwrap_or_else(|| Arc::new(crate::scene::quay_crane::default_scene()));
    plot_answer(
        tokio::task::spawn_blocking(move || crate::plot::render_plan(kind, &scene, &result)).await,
    )
}

/// An SVG plot of a finished comparison: `comparison.svg`.
#[utoipa::path(get, path = "/v1/comparisons/{id}/plots/{file}", tag = "comparisons",
    params(("id" = String, Path, description = "Job id"), ("file" = String, Path, description = "comparison.svg")),
    responses(
        (status = 200, description = "The plot", content_type = "image/svg+xml", body = String),
        (status = 404, description = "Unknown job or plot", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job has not succeeded", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn comparison_plot(
    State(state): State<AppState>,
    Path((id, file)): Path<(String, String)>,
) -> Result<Response, ApiError> {
    let kind: crate::plot::ComparisonPlotKind = file
        .parse()
        .map_err(|e: crate::plot::PlotError| ApiError::NotFound(e.to_string()))?;
    let (out, _) = succeeded(&state, JobKind::Comparison, &id)?;
    let super::jobs::Output::Comparison(result) = out else {
        return Err(ApiError::Internal);
    };
    plot_answer(
        tokio::task::spawn_blocking(move || crate::plot::render_comparison(kind, &result)).await,
    )
}

/// The trajectory sampled at the plan's `sample_dt_s`: t, position, yaw, velocity and deviation.
#[utoipa::path(get, path = "/v1/plans/{id}/samples.csv", tag = "plans",
    params(("id" = String, Path, description = "Job id")),
    responses(
        (status = 200, description = "CSV with header t_s,x_m,y_m,z_m,yaw_rad,vx_mps,vy_mps,vz_mps,deviation_m", content_type = "text/csv", body = String),
        (status = 404, description = "Unknown job", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job has not succeeded", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn plan_samples(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let (out, _) = succeeded(&state, JobKind::Plan, &id)?;
    let super::jobs::Output::Plan(result) = out else {
        return Err(ApiError::Internal);
    };
    let csv = tokio::task::spawn_blocking(move || {
        crate::export::samples_csv(&result, result.params.sample_dt_s)
    })
    .await
    .map_err(|_| ApiError::Internal)?;
    let mut res = csv.into_response();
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
           ("name" = String, Path, description = "mission.plan, mission.waypoints, wayline.kmz, route.geojson, route.kml or setpoints.csv")),
    responses(
        (status = 200, description = "The file, with Content-Disposition: attachment and its file name",
            content((String = "application/json"), (String = "text/plain"),
                    (Vec<u8> = "application/vnd.google-earth.kmz"), (String = "application/geo+json"),
                    (String = "application/vnd.google-earth.kml+xml"), (String = "text/csv"))),
        (status = 404, description = "Unknown job or export name", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job has not succeeded, or its scene has no geo_origin", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn plan_export(
    State(state): State<AppState>,
    Path((id, name)): Path<(String, String)>,
) -> Result<Response, ApiError> {
    use crate::export::{ExportError, ExportInput, ExportName};
    let name: ExportName = name
        .parse()
        .map_err(|e: ExportError| ApiError::NotFound(e.to_string()))?;
    let (out, scene) = succeeded(&state, JobKind::Plan, &id)?;
    let super::jobs::Output::Plan(result) = out else {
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
        Err(e @ (ExportError::NoOrigin | ExportError::Empty)) => {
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

fn asset(body: &'static str, content_type: &'static str) -> Response {
    let mut r = body.into_response();
    r.headers_mut()
        .insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    r.headers_mut()
        .insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    r
}

/// The web page: run a plan and look at it (embedded, works offline).
#[utoipa::path(get, path = "/", tag = "web", responses((status = 200, description = "The page", content_type = "text/html", body = String)))]
pub async fn index() -> Response {
    asset(include_str!("web/index.html"), "text/html; charset=utf-8")
}

/// The page's script.
#[utoipa::path(get, path = "/app.js", tag = "web", responses((status = 200, description = "JavaScript", content_type = "text/javascript", body = String)))]
pub async fn app_js() -> Response {
    asset(include_str!("web/app.js"), "text/javascript; charset=utf-8")
}

/// The page's style sheet.
#[utoipa::path(get, path = "/style.css", tag = "web", responses((status = 200, description = "CSS", content_type = "text/css", body = String)))]
pub async fn style_css() -> Response {
    asset(include_str!("web/style.css"), "text/css; charset=utf-8")
}
