//! Handlers, one per endpoint, annotated for utoipa. The router and the OpenAPI document are built
//! from the same `routes!` list in `super::api_router`, so they cannot disagree.

use super::AppState;
use super::body::{busy, is_json, parse, read_limited, refine_scene};
use super::budget::{self, Permit};
use super::dto::{
    Accepted, ComparisonJob, Health, Links, MissionJob, PlanJob, WaitQuery, job_json,
};
use super::error::{ApiError, FieldProblem, Problem};
use super::jobs::{JobKind, JobStatus, SubmitError, Work};
use super::store::NewJob;
use crate::mission::MissionRequest;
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
        SubmitError::Unavailable => ApiError::Unavailable { retry_after_s: 1 },
    }
}

// ---- memory budget: bodies, parses, job inputs and heavy responses (issue 12, memory) ----

/// Bodies up to this size are parsed on the async thread; larger ones on a blocking thread.
const INLINE_PARSE_BYTES: usize = 64 * 1024;

/// CPU-heavy request work (large parses and validations, CSV pieces, large job views) runs on
/// blocking threads, at most this many at once, so that however many clients send it the async
/// threads (probes, small requests) keep their share of the cores. Memory is bounded by the
/// budget; this bounds the CPU.
static HEAVY_CPU: tokio::sync::Semaphore = tokio::sync::Semaphore::const_new(2);

/// Runs `f` on a blocking thread under [`HEAVY_CPU`].
async fn heavy<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> Result<T, ApiError> {
    let _turn = HEAVY_CPU.acquire().await.map_err(|_| ApiError::Internal)?;
    tokio::task::spawn_blocking(move || {
        budget::lower_thread_priority();
        f()
    })
    .await
    .map_err(|_| ApiError::Internal)
}

/// Reads and parses a JSON body under the memory budget: the bytes, then the typed parse (on a
/// blocking thread for large bodies) are covered by the permit that comes back with the value.
async fn read_json<T: serde::de::DeserializeOwned + Send + 'static>(
    state: &AppState,
    headers: &HeaderMap,
    body: Body,
) -> Result<(T, Permit), ApiError> {
    let (v, permit, _) = read_json_raw(state, headers, body, false, refine_scene).await?;
    Ok((v, permit))
}

/// [`read_json`], also answering a copy of the body's bytes when `keep` (what a shared job store
/// hands to the replica that runs the job); the copy stays under the same permit.
async fn read_json_raw<T: serde::de::DeserializeOwned + Send + 'static>(
    state: &AppState,
    headers: &HeaderMap,
    body: Body,
    keep: bool,
    refine: fn(&[u8], FieldProblem) -> FieldProblem,
) -> Result<(T, Permit, Option<Vec<u8>>), ApiError> {
    if !is_json(headers) {
        return Err(ApiError::UnsupportedMediaType);
    }
    let (bytes, mut permit) =
        read_limited(body, headers, state.cfg.max_body_bytes, &state.budget).await?;
    let peak = bytes.len().saturating_mul(budget::PARSE_FACTOR);
    permit.resize(peak.max(permit.bytes())).map_err(busy)?;
    let (value, raw) = if bytes.len() <= INLINE_PARSE_BYTES {
        (parse::<T>(&bytes, refine)?, keep.then_some(bytes))
    } else {
        // Unless it is kept, the text is dropped on the blocking thread as soon as the value exists.
        heavy(move || parse::<T>(&bytes, refine).map(|v| (v, keep.then_some(bytes)))).await??
    };
    Ok((value, permit, raw))
}

/// A body that gives its permit back once it has been sent (or the client went away), served in
/// pieces so that no second copy of a large answer is made on the way out.
fn held_body(bytes: axum::body::Bytes, permit: Option<Permit>) -> Body {
    const PIECE: usize = 256 * 1024;
    let stream = futures_util::stream::unfold((bytes, permit), |(mut rest, permit)| async move {
        if rest.is_empty() {
            return None; // the permit drops with the state
        }
        let piece = rest.split_to(PIECE.min(rest.len()));
        Some((Ok::<_, Infallible>(piece), (rest, permit)))
    });
    Body::from_stream(stream)
}

#[derive(serde::Serialize)]
struct View<'a, R: serde::Serialize> {
    id: &'a str,
    status: JobStatus,
    progress: &'a super::jobs::Progress,
    #[serde(skip_serializing_if = "Option::is_none")]
    result: Option<&'a R>,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<&'a Problem>,
    links: Links,
}
/// A job's view as JSON bytes: the typed result serialized, or a stored one spliced in.
fn view_bytes(s: &super::jobs::Snapshot, kind: JobKind) -> Vec<u8> {
    let (plan, comparison, mission) = match &s.output {
        Some(super::jobs::Output::Plan(p)) => (Some(&**p), None, None),
        Some(super::jobs::Output::Comparison(c)) => (None, Some(&**c), None),
        Some(super::jobs::Output::Mission(m)) => (None, None, Some(&**m)),
        Some(super::jobs::Output::Stored(j)) => return stored_view(s, kind, &j.json),
        None => (None, None, None),
    };
    let links = Links::of(kind, &s.id);
    let r = match kind {
        JobKind::Plan => serde_json::to_vec(&View {
            id: &s.id,
            status: s.status,
            progress: &s.progress,
            result: plan,
            error: s.error.as_ref(),
            links,
        }),
        JobKind::Comparison => serde_json::to_vec(&View {
            id: &s.id,
            status: s.status,
            progress: &s.progress,
            result: comparison,
            error: s.error.as_ref(),
            links,
        }),
        JobKind::Mission => serde_json::to_vec(&View {
            id: &s.id,
            status: s.status,
            progress: &s.progress,
            result: mission,
            error: s.error.as_ref(),
            links,
        }),
    };
    r.unwrap_or_else(|_| b"null".to_vec())
}

/// A job view serialized straight from the snapshot (no clone of the result and no
/// `serde_json::Value` on the way), under the budget when it is large.
async fn job_response(state: &AppState, s: super::jobs::Snapshot, kind: JobKind) -> Response {
    let estimate = super::jobs::snapshot_bytes(&s).saturating_mul(budget::RESPONSE_FACTOR);
    let (bytes, permit) = if estimate < 256 * 1024 {
        (view_bytes(&s, kind), None)
    } else {
        let permit = match state.budget.try_acquire(estimate) {
            Ok(p) => p,
            Err(e) => return busy(e).into_response(),
        };
        match heavy(move || view_bytes(&s, kind)).await {
            Ok(b) => (b, Some(permit)),
            Err(_) => return ApiError::Internal.into_response(),
        }
    };
    let mut r = held_body(bytes.into(), permit).into_response();
    r.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/json"),
    );
    r
}

/// The job view of a snapshot whose result is the JSON a shared store kept
/// ([`super::jobs::Output::Stored`]), without parsing it: the same bytes as the typed view (id,
/// status, progress, result, error, links, in that order), with the result spliced in as stored.
fn stored_view(s: &super::jobs::Snapshot, kind: JobKind, result: &[u8]) -> Vec<u8> {
    #[derive(serde::Serialize)]
    struct Head<'a> {
        id: &'a str,
        status: JobStatus,
        progress: &'a super::jobs::Progress,
    }
    #[derive(serde::Serialize)]
    struct Tail<'a> {
        #[serde(skip_serializing_if = "Option::is_none")]
        error: Option<&'a Problem>,
        links: Links,
    }
    let head = serde_json::to_vec(&Head {
        id: &s.id,
        status: s.status,
        progress: &s.progress,
    });
    let tail = serde_json::to_vec(&Tail {
        error: s.error.as_ref(),
        links: Links::of(kind, &s.id),
    });
    let (Ok(head), Ok(tail)) = (head, tail) else {
        return b"null".to_vec();
    };
    // `{"id":..,"progress":{..}}` + `{"links":{..}}` -> `{"id":..,"progress":{..},"result":R,"links":{..}}`
    let mut out = Vec::with_capacity(head.len() + result.len() + tail.len() + 10);
    out.extend_from_slice(&head[..head.len() - 1]);
    out.extend_from_slice(b",\"result\":");
    out.extend_from_slice(result);
    out.push(b',');
    out.extend_from_slice(&tail[1..]);
    out
}

/// A heavy answer's share of the budget (plots, downloads): 503 with Retry-After when spent.
fn heavy_permit(state: &AppState, bytes: usize) -> Result<Permit, ApiError> {
    state.budget.try_acquire(bytes).map_err(busy)
}

// ---- end of the memory budget helpers ----

fn unavailable(_: super::store::Unavailable) -> ApiError {
    ApiError::Unavailable { retry_after_s: 1 }
}

/// The `Idempotency-Key` header, if any.
fn idempotency_key(headers: &HeaderMap) -> Result<Option<String>, ApiError> {
    let Some(v) = headers.get("idempotency-key") else {
        return Ok(None);
    };
    match v.to_str() {
        Ok(k) if super::store::valid_idempotency_key(k) => Ok(Some(k.to_string())),
        _ => Err(ApiError::field(
            "",
            "the Idempotency-Key header must be 1 to 255 visible ASCII characters",
        )),
    }
}

/// Waits for the job to finish, up to `secs`. True if it did (or the store cannot say).
async fn wait_final(state: &AppState, id: &str, secs: f64) -> bool {
    let Some(mut rx) = state.jobs.subscribe(id) else {
        return true;
    };
    let until = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    loop {
        match state.jobs.fetch(id).await {
            Ok(s) if s.as_ref().is_none_or(|s| s.status.is_final()) => return true,
            Ok(_) => {}
            Err(_) => return true,
        }
        // Woken by the store; a shared store is also re-read now and then, in case a wake-up
        // was lost while its connection was re-made.
        let tick = (tokio::time::Instant::now() + Duration::from_millis(500)).min(until);
        match tokio::time::timeout_at(tick, rx.changed()).await {
            Ok(Ok(())) => continue,
            Ok(Err(_)) => return true,
            Err(_) if tick < until => continue,
            Err(_) => return false,
        }
    }
}

async fn submit(state: AppState, job: NewJob, wait: Option<f64>) -> Result<Response, ApiError> {
    let kind = job.kind;
    let id = state
        .jobs
        .enqueue(job)
        .await
        .map_err(|e| submit_error(e, &state))?;
    let links = Links::of(kind, &id);
    let location = links.self_.clone();
    if let Some(secs) = wait
        && wait_final(&state, &id, secs).await
        && let Ok(Some(s)) = state.jobs.fetch(&id).await
    {
        let mut r = job_response(&state, s, kind).await;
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
#[utoipa::path(post, path = "/v1/plans", tag = "plans", params(WaitQuery, ("Idempotency-Key" = Option<String>, Header, description = "Repeating a POST with the same key (1 to 255 visible ASCII characters) within the result TTL answers the same job instead of queueing another")),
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
        (status = 503, description = "Shutting down, or the job store (Redis) is unreachable; see Retry-After", body = Problem, content_type = "application/problem+json",
            headers(("Retry-After" = u64, description = "Seconds (when the store is unreachable)"))),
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
        |req: &PlanRequest| budget::job_input_bytes(inline_scene(req.scene.as_ref()), 1),
        |req: PlanRequest| {
            let p = pipeline::prepare(&req)?;
            Ok((Arc::new(p.scene.clone()), Work::Plan(Box::new(p))))
        },
    )
    .await
}

/// Queue a comparison of the methods over N trials (`quayplan compare` as a service).
#[utoipa::path(post, path = "/v1/comparisons", tag = "comparisons", params(WaitQuery, ("Idempotency-Key" = Option<String>, Header, description = "Repeating a POST with the same key (1 to 255 visible ASCII characters) within the result TTL answers the same job instead of queueing another")),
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
        (status = 503, description = "Shutting down, or the job store (Redis) is unreachable; see Retry-After", body = Problem, content_type = "application/problem+json",
            headers(("Retry-After" = u64, description = "Seconds (when the store is unreachable)"))),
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
        |req: &CompareRequest| {
            let runs = req
                .methods
                .as_ref()
                .map_or(crate::pipeline::Method::ALL.len(), Vec::len);
            budget::job_input_bytes(inline_scene(req.scene.as_ref()), runs)
        },
        |req: CompareRequest| {
            let p = pipeline::prepare_compare(&req)?;
            Ok((Arc::new(p.scene.clone()), Work::Comparison(Box::new(p))))
        },
    )
    .await
}

/// Queue a fleet mission: the inspection split into battery-limited sorties over several drones,
/// each sortie a full plan, scheduled so that airborne drones keep `separation_m` apart. Missions
/// plan several sorties, so they take longer than a plan: poll `Location`, follow `events`, or
/// long-poll with `?wait`.
#[utoipa::path(post, path = "/v1/missions", tag = "missions", params(WaitQuery, ("Idempotency-Key" = Option<String>, Header, description = "Repeating a POST with the same key (1 to 255 visible ASCII characters) within the result TTL answers the same job instead of queueing another")),
    request_body(content = MissionRequest, content_type = "application/json"),
    responses(
        (status = 202, description = "Queued; poll `Location`", body = Accepted,
            headers(("Location" = String, description = "The job's URL"))),
        (status = 200, description = "Finished within `wait` seconds", body = MissionJob),
        (status = 400, description = "Malformed JSON (line and column)", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body too large", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Invalid or infeasible: one JSON pointer per error (`/fleet`, `/fleet/0/base`, `/points/3`, ...)", body = Problem, content_type = "application/problem+json"),
        (status = 429, description = "Queue full; see Retry-After", body = Problem, content_type = "application/problem+json",
            headers(("Retry-After" = u64, description = "Seconds"))),
        (status = 503, description = "Shutting down, or the job store (Redis) is unreachable; see Retry-After", body = Problem, content_type = "application/problem+json",
            headers(("Retry-After" = u64, description = "Seconds (when the store is unreachable)"))),
    ))]
pub async fn create_mission(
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
        JobKind::Mission,
        // The mission's own scene and world, plus the sorties planned at once (each with its
        // scene copy and world): one per core of a 2-core worker at most.
        |req: &MissionRequest| {
            budget::job_input_bytes(inline_scene(req.scene.as_ref()), budget::MISSION_RUNS)
        },
        |req: MissionRequest| {
            let p = crate::mission::prepare(&req)?;
            Ok((Arc::new(p.scene().clone()), Work::Mission(Box::new(p))))
        },
    )
    .await
}

/// [`refine_scene`], and for missions: a missing member is named by its own pointer (`/fleet`,
/// not the request's root), and the untagged `points` and `base` say what they take.
fn refine_mission(bytes: &[u8], p: FieldProblem) -> FieldProblem {
    if let Some(rest) = p.message.strip_prefix("missing field `")
        && let Some(name) = rest.split('`').next()
        && !p.pointer.ends_with(&format!("/{name}"))
    {
        return FieldProblem {
            pointer: format!("{}/{name}", p.pointer),
            message: p.message,
        };
    }
    if let Some(rest) = p.pointer.strip_prefix("/points/")
        && !rest.contains('/')
    {
        return FieldProblem {
            pointer: p.pointer,
            message: "a point is a vulnerable-point id (string) or [x, y, z] in metres".into(),
        };
    }
    if let Some(rest) = p.pointer.strip_prefix("/fleet/")
        && rest.ends_with("/base")
        && rest.matches('/').count() == 1
    {
        return FieldProblem {
            pointer: p.pointer,
            message: "a base is \"start\", \"end\" or [x, y, z] in metres".into(),
        };
    }
    refine_scene(bytes, p)
}

/// The shared body of the POST handlers: read and check the request (validation runs on a
/// blocking thread, since a large mesh takes a while to index), then queue it.
#[allow(clippy::too_many_arguments)]
async fn create<R, F, I>(
    state: AppState,
    q: WaitQuery,
    headers: HeaderMap,
    body: Body,
    kind: JobKind,
    input_bytes: I,
    prepare: F,
) -> Result<Response, ApiError>
where
    R: serde::de::DeserializeOwned + Send + 'static,
    F: FnOnce(R) -> Result<(Arc<Scene>, Work), PlanError> + Send + 'static,
    I: FnOnce(&R) -> usize,
{
    let arrived = std::time::Instant::now();
    let wait = wait_seconds(&q)?;
    // Keys are per collection: the same key on POST /v1/plans and POST /v1/comparisons names two
    // jobs, not one (a plan POST must never answer a comparison's id).
    let idempotency_key = idempotency_key(&headers)?.map(|k| format!("{}/{k}", kind.collection()));
    let refine = match kind {
        JobKind::Mission => refine_mission,
        JobKind::Plan | JobKind::Comparison => refine_scene,
    };
    let (req, mut permit, raw): (R, Permit, _) =
        read_json_raw(&state, &headers, body, state.jobs.wants_request(), refine).await?;
    // From here on the permit covers the job's input (scene, meshes, collision worlds, and the
    // request text a shared store keeps) until the job ends, instead of the text and the parse.
    let need = input_bytes(&req) + raw.as_ref().map_or(0, Vec::len);
    if let Err(e) = permit.resize(need) {
        return Err(if e.never {
            ApiError::field(
                "/scene",
                format!(
                    "the scene needs about {} MiB of the service's {} MiB memory budget; send a \
                     coarser mesh",
                    need >> 20,
                    state.budget.limit() >> 20
                ),
            )
        } else {
            let per_worker = state.jobs.queued() / state.jobs.config().workers.max(1);
            ApiError::MemoryQueueFull {
                retry_after_s: (per_worker as u64).clamp(1, 60),
            }
        });
    }
    let (scene, work) = if permit.bytes() > budget::JOB_INPUT_FIXED_BYTES {
        heavy(move || prepare(req)).await?
    } else {
        tokio::task::spawn_blocking(move || prepare(req))
            .await
            .map_err(|_| ApiError::Internal)?
    }
    .map_err(plan_error)?;
    let job = NewJob {
        kind,
        work,
        scene: Some(scene),
        request: raw,
        idempotency_key,
        started: arrived,
        hold: Some(permit),
        wait: wait.is_some(),
    };
    submit(state, job, wait).await
}

fn inline_scene(s: Option<&crate::request::SceneInput>) -> Option<&Scene> {
    match s {
        Some(crate::request::SceneInput::Full(s)) => Some(s),
        _ => None,
    }
}

async fn find(
    state: &AppState,
    kind: JobKind,
    id: &str,
) -> Result<super::jobs::Snapshot, ApiError> {
    match state.jobs.fetch(id).await.map_err(unavailable)? {
        Some(s) if s.kind == kind || s.status == JobStatus::Expired => Ok(s),
        _ => Err(ApiError::NotFound(format!(
            "no {} job with id {id}",
            kind.collection().trim_end_matches('s')
        ))),
    }
}

// --- issue12-contract: GET ?wait=S long-poll (begin) ---
/// The job's view, after waiting up to `?wait` seconds for it to finish (a long-poll: it answers
/// at once when the job is already final, and as soon as it becomes final).
async fn get_job(
    state: AppState,
    kind: JobKind,
    id: String,
    q: WaitQuery,
) -> Result<Response, ApiError> {
    let wait = wait_seconds(&q)?;
    find(&state, kind, &id).await?;
    if let Some(secs) = wait {
        wait_final(&state, &id, secs).await;
    }
    let s = find(&state, kind, &id).await?;
    Ok(job_response(&state, s, kind).await)
}

/// A planning job: status, progress, and the result or the error. With `?wait=S` the answer is
/// held until the job is final or S seconds have passed (a long-poll instead of a polling loop).
#[utoipa::path(get, path = "/v1/plans/{id}", tag = "plans",
    params(("id" = String, Path, description = "Job id"), WaitQuery),
    responses(
        (status = 200, description = "The job (final, or as it is after `wait` seconds)", body = PlanJob),
        (status = 400, description = "Malformed query string (`wait` not a number)", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown job", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "`wait` out of range", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_plan(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(q): Query<WaitQuery>,
) -> Result<Response, ApiError> {
    get_job(state, JobKind::Plan, id, q).await
}

/// A comparison job. With `?wait=S`, a long-poll as for plans.
#[utoipa::path(get, path = "/v1/comparisons/{id}", tag = "comparisons",
    params(("id" = String, Path, description = "Job id"), WaitQuery),
    responses(
        (status = 200, description = "The job (final, or as it is after `wait` seconds)", body = ComparisonJob),
        (status = 400, description = "Malformed query string (`wait` not a number)", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown job", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "`wait` out of range", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_comparison(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(q): Query<WaitQuery>,
) -> Result<Response, ApiError> {
    get_job(state, JobKind::Comparison, id, q).await
}
// --- issue12-contract: GET ?wait=S long-poll (end) ---

async fn cancel(state: AppState, kind: JobKind, id: String) -> Result<Response, ApiError> {
    find(&state, kind, &id).await?;
    match state.jobs.cancel_job(&id).await.map_err(unavailable)? {
        None => Err(ApiError::NotFound(format!("no job with id {id}"))),
        Some(Err(status)) => Err(ApiError::Conflict(format!(
            "the job is already {}",
            status.as_str()
        ))),
        Some(Ok(s)) => Ok((StatusCode::ACCEPTED, Json(job_json(&s, kind))).into_response()),
    }
}

/// A fleet mission job. With `?wait=S`, a long-poll as for plans.
#[utoipa::path(get, path = "/v1/missions/{id}", tag = "missions",
    params(("id" = String, Path, description = "Job id"), WaitQuery),
    responses(
        (status = 200, description = "The job (final, or as it is after `wait` seconds)", body = MissionJob),
        (status = 400, description = "Malformed query string (`wait` not a number)", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown job", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "`wait` out of range", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn get_mission(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(q): Query<WaitQuery>,
) -> Result<Response, ApiError> {
    get_job(state, JobKind::Mission, id, q).await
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

/// Cancel a queued or running fleet mission (cooperative: it stops at the next check).
#[utoipa::path(delete, path = "/v1/missions/{id}", tag = "missions", params(("id" = String, Path, description = "Job id")),
    responses(
        (status = 202, description = "Cancellation requested; the job ends as `cancelled`", body = MissionJob),
        (status = 404, description = "Unknown job", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "Already finished", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn cancel_mission(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    cancel(state, JobKind::Mission, id).await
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

/// How long an SSE stream waits for an unreachable job store to come back before it ends.
const SSE_STORE_PATIENCE: Duration = Duration::from_secs(30);

async fn events(
    state: AppState,
    kind: JobKind,
    id: String,
) -> Result<Sse<impl Stream<Item = Result<Event, Infallible>>>, ApiError> {
    find(&state, kind, &id).await?;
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
                let mut unreachable_since: Option<tokio::time::Instant> = None;
                loop {
                    // A store that is unreachable for a moment (a Redis blip) does not end the
                    // stream: it looks again until SSE_STORE_PATIENCE has passed. The stream ends
                    // early only with one clear `error` event (a problem): the job is unknown, or
                    // the store stayed away.
                    let snap = match state.jobs.fetch(&id).await {
                        Ok(Some(s)) => s,
                        Ok(None) => {
                            let p = ApiError::NotFound(format!("the job {id} is gone")).problem();
                            let ev = Event::default().event("error").json_data(p).ok()?;
                            return Some((Ok(ev), (rx, last, true)));
                        }
                        Err(e) => {
                            let since =
                                *unreachable_since.get_or_insert_with(tokio::time::Instant::now);
                            if since.elapsed() > SSE_STORE_PATIENCE {
                                let ev = Event::default()
                                    .event("error")
                                    .json_data(unavailable(e).problem())
                                    .ok()?;
                                return Some((Ok(ev), (rx, last, true)));
                            }
                            tokio::time::sleep(Duration::from_millis(250)).await;
                            continue;
                        }
                    };
                    unreachable_since = None;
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
                            // Re-read now and then too (a shared store may miss a wake-up).
                            let tick = Duration::from_millis(500);
                            if let Ok(Err(_)) = tokio::time::timeout(tick, r.changed()).await {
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
        (status = 200, description = "A `text/event-stream` body (a string to generated clients): \
events `progress` (data: JSON `{\"status\", \"progress\": {\"stage\", \"fraction\"}}`) on every stage change, \
then one `done` whose data is the whole job as JSON, then the stream ends. A stream that cannot go on ends instead with one `error` event whose data is a problem (the job is gone, or the job store stayed unreachable for 30 s; a shorter outage only pauses the stream)", content_type = "text/event-stream", body = String),
        (status = 404, description = "Unknown job", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn plan_events(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    Ok(events(state, JobKind::Plan, id).await?.into_response())
}

/// Server-sent events of a comparison.
#[utoipa::path(get, path = "/v1/comparisons/{id}/events", tag = "comparisons", params(("id" = String, Path, description = "Job id")),
    responses(
        (status = 200, description = "A `text/event-stream` body (a string to generated clients): \
events `progress` (data: JSON `{\"status\", \"progress\": {\"stage\", \"fraction\"}}`) on every stage change, \
then one `done` whose data is the whole job as JSON, then the stream ends. A stream that cannot go on ends instead with one `error` event whose data is a problem (the job is gone, or the job store stayed unreachable for 30 s; a shorter outage only pauses the stream)", content_type = "text/event-stream", body = String),
        (status = 404, description = "Unknown job", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn comparison_events(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    Ok(events(state, JobKind::Comparison, id)
        .await?
        .into_response())
}

/// Server-sent events of a fleet mission.
#[utoipa::path(get, path = "/v1/missions/{id}/events", tag = "missions", params(("id" = String, Path, description = "Job id")),
    responses(
        (status = 200, description = "A `text/event-stream` body (a string to generated clients): \
events `progress` (data: JSON `{\"status\", \"progress\": {\"stage\", \"fraction\"}}`) on every stage change, \
then one `done` whose data is the whole job as JSON, then the stream ends", content_type = "text/event-stream", body = String),
        (status = 404, description = "Unknown job", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn mission_events(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    Ok(events(state, JobKind::Mission, id).await?.into_response())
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
    let mut text = state.metrics.render();
    state.budget.render_prometheus(&mut text);
    text.push_str(&state.jobs.render_metrics());
    let mut r = text.into_response();
    r.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"),
    );
    r
}

// --- issue12-contract: crane checks name their field (begin) ---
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
// --- issue12-contract: crane checks name their field (end) ---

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
    let (params, _permit): (QuayCraneParams, _) = read_json(&state, &headers, body).await?;
    params.check().map_err(|m| crane_problem("", m))?;
    Ok(Json(params.scene()))
}

/// Several cranes along the quay (side by side in y), one mission through all of them.
#[derive(Clone, Debug, serde::Deserialize, serde::Serialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"cranes": [{}, {"center_y_m": 155.0}]}))]
pub struct QuayRequest {
    /// One to eight cranes; ids get a prefix per crane ("C2-L7"). Their footprints on the deck
    /// must not overlap (give each its own `center_y_m`, at least a crane's width apart).
    #[schema(min_items = 1, max_items = 8)]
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
    let (req, _permit): (QuayRequest, _) = read_json(&state, &headers, body).await?;
    if req.cranes.is_empty() || req.cranes.len() > 8 {
        return Err(ApiError::field(
            "/cranes",
            format!("give 1 to 8 cranes, got {}", req.cranes.len()),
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

async fn succeeded(
    state: &AppState,
    kind: JobKind,
    id: &str,
) -> Result<(super::jobs::Output, Option<Arc<Scene>>), ApiError> {
    let s = find(state, kind, id).await?;
    match (s.status, s.output) {
        // A stored result is parsed here, for the routes that need its fields.
        (JobStatus::Succeeded, Some(o)) => match o.typed() {
            Some(o) => Ok((o, s.scene)),
            None => Err(unavailable(super::store::Unavailable)),
        },
        (status, _) => Err(ApiError::Conflict(format!(
            "the job is {}, not succeeded: there is nothing to draw yet",
            status.as_str()
        ))),
    }
}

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
        (status = 404, description = "Unknown job or plot", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job has not succeeded", body = Problem, content_type = "application/problem+json"),
        (status = 400, description = "Malformed query string (e.g. `bins` given twice)", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Unknown `bins`", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn plan_plot(
    State(state): State<AppState>,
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
    let (out, scene) = succeeded(&state, JobKind::Plan, &id).await?;
    let super::jobs::Output::Plan(result) = out else {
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
    let (out, _) = succeeded(&state, JobKind::Comparison, &id).await?;
    let super::jobs::Output::Comparison(result) = out else {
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
        (status = 404, description = "Unknown job", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The job has not succeeded", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn plan_samples(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let (out, _) = succeeded(&state, JobKind::Plan, &id).await?;
    let super::jobs::Output::Plan(result) = out else {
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
    let (out, scene) = succeeded(&state, JobKind::Plan, &id).await?;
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

/// The 3-D view of the page (an ES module that imports the vendored three.js).
#[utoipa::path(get, path = "/view3d.js", tag = "web", responses((status = 200, description = "JavaScript module", content_type = "text/javascript", body = String)))]
pub async fn view3d_js() -> Response {
    asset(
        include_str!("web/view3d.js"),
        "text/javascript; charset=utf-8",
    )
}

/// The vendored three.js files (npm `three@0.180.0`, MIT), embedded in the binary.
const VENDOR_THREE: [(&str, &str, &str); 4] = [
    (
        "three.module.min.js",
        include_str!("web/vendor/three/three.module.min.js"),
        "text/javascript; charset=utf-8",
    ),
    (
        "three.core.min.js",
        include_str!("web/vendor/three/three.core.min.js"),
        "text/javascript; charset=utf-8",
    ),
    (
        "OrbitControls.js",
        include_str!("web/vendor/three/OrbitControls.js"),
        "text/javascript; charset=utf-8",
    ),
    (
        "LICENSE",
        include_str!("web/vendor/three/LICENSE"),
        "text/plain; charset=utf-8",
    ),
];

/// three.js for the page's 3-D view, served from the binary (no CDN; works offline).
#[utoipa::path(get, path = "/vendor/three/{file}", tag = "web",
    params(("file" = String, Path, description = "three.module.min.js, three.core.min.js, OrbitControls.js or LICENSE")),
    responses(
        (status = 200, description = "The file: JavaScript, or text for LICENSE",
            content((String = "text/javascript"), (String = "text/plain"))),
        (status = 404, description = "Not a vendored file", body = Problem, content_type = "application/problem+json"),
    ))]
pub async fn vendor_three(Path(file): Path<String>) -> Result<Response, ApiError> {
    VENDOR_THREE
        .iter()
        .find(|(name, _, _)| *name == file)
        .map(|(_, body, ct)| asset(body, ct))
        .ok_or_else(|| {
            ApiError::NotFound(format!(
                "no vendored file {file:?}; expected one of: {}",
                VENDOR_THREE.map(|v| v.0).join(", ")
            ))
        })
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::service::jobs::{Output, Snapshot, StoredOutput};

    #[test]
    fn a_stored_result_gives_the_same_view_bytes_as_the_typed_one() {
        let req: crate::request::PlanRequest =
            serde_json::from_str(r#"{"method":"uqp","params":{"seed":3}}"#).unwrap();
        let plan = pipeline::plan(&req, &|_, _| {}, &crate::cancel::Cancel::new()).unwrap();
        let snap = |output| Snapshot {
            id: "0123456789abcdef0123456789abcdef".into(),
            kind: JobKind::Plan,
            status: JobStatus::Succeeded,
            progress: super::super::jobs::Progress {
                stage: pipeline::Stage::Done,
                fraction: 1.0,
            },
            output: Some(output),
            error: None,
            scene: None,
        };
        let typed = view_bytes(&snap(Output::Plan(Arc::new(plan.clone()))), JobKind::Plan);
        let stored = Output::Stored(Arc::new(StoredOutput {
            kind: JobKind::Plan,
            json: serde_json::to_vec(&plan).unwrap(),
        }));
        let spliced = view_bytes(&snap(stored), JobKind::Plan);
        assert_eq!(
            String::from_utf8(spliced).unwrap(),
            String::from_utf8(typed.clone()).unwrap()
        );
        let v: serde_json::Value = serde_json::from_slice(&typed).unwrap();
        assert_eq!(v["status"], "succeeded");
        assert!(v["result"]["trajectory"].is_object());
    }
}
