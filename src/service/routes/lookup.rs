//! Finding a job for a handler: 404 for an unknown id or another kind's, 409 for a job that has
//! not succeeded when its result is wanted, 503 while the job store is away.

use crate::scene::Scene;
use crate::service::error::ApiError;
use crate::service::job::{JobKind, JobStatus, Output, Snapshot};
use crate::service::state::AppState;
use crate::service::store::Unavailable;
use std::sync::Arc;

/// The job store could not be reached: 503, retry in a second.
pub(super) fn unavailable(_: Unavailable) -> ApiError {
    ApiError::Unavailable { retry_after_s: 1 }
}

/// The job of this kind with this id (an expired id answers as expired, whatever its kind).
pub(super) async fn find(state: &AppState, kind: JobKind, id: &str) -> Result<Snapshot, ApiError> {
    match state.jobs.fetch(id).await.map_err(unavailable)? {
        Some(s) if s.kind == kind || s.status == JobStatus::Expired => Ok(s),
        _ => Err(ApiError::NotFound(format!(
            "no {} job with id {id}",
            kind.collection().trim_end_matches('s')
        ))),
    }
}

/// A succeeded job's typed result and its scene, for the routes that draw or export it.
pub(super) async fn succeeded(
    state: &AppState,
    kind: JobKind,
    id: &str,
) -> Result<(Output, Option<Arc<Scene>>), ApiError> {
    let s = find(state, kind, id).await?;
    match (s.status, s.output) {
        // A stored result is parsed here, for the routes that need its fields.
        (JobStatus::Succeeded, Some(o)) => match o.typed() {
            Some(o) => Ok((o, s.scene)),
            None => Err(unavailable(Unavailable)),
        },
        (status, _) => Err(ApiError::Conflict(format!(
            "the job is {}, not succeeded: there is nothing to draw yet",
            status.as_str()
        ))),
    }
}
