//! Turning a POST into a queued job: the body read and checked, the job's input accounted in the
//! memory budget, the work prepared on a blocking thread, the job queued (once per
//! `Idempotency-Key`), and the answer: 202 with `Location`, or the job itself when `?wait` sees
//! it finish.

use super::events::{wait_final, wait_seconds};
use super::heavy::{heavy, read_json_raw};
use super::view::job_response;
use crate::pipeline::PlanError;
use crate::scene::Scene;
use crate::service::body::refine_scene;
use crate::service::budget::{self, Permit};
use crate::service::dto::{Accepted, Links, WaitQuery};
use crate::service::error::{ApiError, FieldProblem};
use crate::service::job::{JobKind, JobStatus, PreparedJob, SubmitError};
use crate::service::run::plan_error_problem;
use crate::service::state::AppState;
use crate::service::store::{NewJob, valid_idempotency_key};
use crate::service::tenant::{Caller, fingerprint};
use axum::Json;
use axum::body::Body;
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use std::sync::Arc;
use std::time::Duration;

/// How long a POST past its tenant's quota waits, asleep, before its 429: a flooding client
/// that retries at once then sends a few requests a second instead of thousands, and its
/// refusals do not take the cores other tenants' plans run on. Far below the 429's
/// `Retry-After`, so a client that honours it never notices.
const QUOTA_REFUSAL_PAUSE: Duration = Duration::from_millis(250);

/// The answer to a submission the store refused; past the tenant's quota, after
/// [`QUOTA_REFUSAL_PAUSE`].
async fn refused(e: SubmitError, state: &AppState) -> ApiError {
    if matches!(e, SubmitError::TenantQuota { .. }) {
        tokio::time::sleep(QUOTA_REFUSAL_PAUSE).await;
    }
    submit_error(e, state)
}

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
            let p = plan_error_problem(&other);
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
        SubmitError::KeyReused => ApiError::KeyReused,
        SubmitError::TenantQuota { limit } => ApiError::TenantQuota {
            limit,
            retry_after_s: 5,
        },
        SubmitError::StoreFull => ApiError::StoreFull { retry_after_s: 10 },
    }
}

/// The `Idempotency-Key` header, if any.
fn idempotency_key(headers: &HeaderMap) -> Result<Option<String>, ApiError> {
    let Some(v) = headers.get("idempotency-key") else {
        return Ok(None);
    };
    match v.to_str() {
        Ok(k) if valid_idempotency_key(k) => Ok(Some(k.to_string())),
        _ => Err(ApiError::field(
            "",
            "the Idempotency-Key header must be 1 to 255 visible ASCII characters",
        )),
    }
}

async fn submit(state: AppState, job: NewJob, wait: Option<f64>) -> Result<Response, ApiError> {
    let kind = job.kind;
    let id = match state.jobs.enqueue(job).await {
        Ok(id) => id,
        Err(e) => return Err(refused(e, &state).await),
    };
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

/// What a job POST's body is: the kind of job it makes, what its input holds in memory while the
/// job is queued or running, and how it is prepared to run.
pub(super) trait JobRequest: serde::de::DeserializeOwned + Send + 'static {
    const KIND: JobKind;
    /// The bytes the job's input holds (see [`budget::job_input_bytes`]).
    fn input_bytes(&self) -> usize;
    /// Checks the request and prepares its work.
    fn prepare(self) -> Result<(Arc<Scene>, PreparedJob), PlanError>;
}

/// The shared body of the POST handlers: read and check the request (validation runs on a
/// blocking thread, since a large mesh takes a while to index), then queue it.
pub(super) async fn create<R: JobRequest>(
    state: AppState,
    caller: Caller,
    q: WaitQuery,
    headers: HeaderMap,
    body: Body,
) -> Result<Response, ApiError> {
    let kind = R::KIND;
    let arrived = std::time::Instant::now();
    let wait = wait_seconds(&q)?;
    // Keys are per tenant and per collection: the same key from another tenant, or on POST
    // /v1/plans and POST /v1/comparisons, names another job (a plan POST must never answer a
    // comparison's id, a tenant never another's).
    let idempotency_key =
        idempotency_key(&headers)?.map(|k| format!("{}/{}/{k}", caller.tenant, kind.collection()));
    // A cheap count read before the body is read, parsed and prepared: a tenant at its quota
    // is refused without spending the shared CPU on its request. A keyed request goes on, since
    // its key may name a job that exists (the submission answers that job, or refuses).
    if idempotency_key.is_none() && state.jobs.quota_taken(&caller.tenant).await {
        let limit = state.jobs.config().tenant_quota;
        return Err(refused(SubmitError::TenantQuota { limit }, &state).await);
    }
    let refine = match kind {
        JobKind::Mission => refine_mission,
        JobKind::Plan | JobKind::Comparison => refine_scene,
    };
    let keep = state.jobs.wants_request();
    let (req, mut permit, raw): (R, Permit, _) = read_json_raw(
        &state,
        &headers,
        body,
        keep || idempotency_key.is_some(),
        refine,
    )
    .await?;
    // The key remembers the body it came with: the same key with another body is refused.
    let body_hash = raw.as_deref().map(fingerprint).unwrap_or_default();
    let raw = raw.filter(|_| keep);
    // From here on the permit covers the job's input (scene, meshes, collision worlds, and the
    // request text a shared store keeps) until the job ends, instead of the text and the parse.
    let need = req.input_bytes() + raw.as_ref().map_or(0, Vec::len);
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
        heavy(move || req.prepare()).await?
    } else {
        tokio::task::spawn_blocking(move || req.prepare())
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
        tenant: caller.tenant,
        body_hash,
        started: arrived,
        hold: Some(permit),
        wait: wait.is_some(),
    };
    submit(state, job, wait).await
}

pub(super) fn inline_scene(s: Option<&crate::request::SceneInput>) -> Option<&Scene> {
    match s {
        Some(crate::request::SceneInput::Full(s)) => Some(s),
        _ => None,
    }
}
