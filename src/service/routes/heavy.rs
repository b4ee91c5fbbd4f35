//! Heavy request work under the memory budget and a CPU bound: JSON bodies read and parsed under
//! a permit, CPU-heavy pieces on at most [`HEAVY_CPU`] blocking threads, and the permits heavy
//! answers hold until they are sent. How the budget is split: docs/service.md.

use crate::service::body::{busy, is_json, parse, read_limited, refine_scene};
use crate::service::budget::{self, Permit};
use crate::service::error::{ApiError, FieldProblem};
use crate::service::state::AppState;
use axum::body::Body;
use axum::http::HeaderMap;
use std::convert::Infallible;

/// Bodies up to this size are parsed on the async thread; larger ones on a blocking thread.
const INLINE_PARSE_BYTES: usize = 64 * 1024;

/// CPU-heavy request work (large parses and validations, CSV pieces, large job views) runs on
/// blocking threads, at most this many at once, so that however many clients send it the async
/// threads (probes, small requests) keep their share of the cores. Memory is bounded by the
/// budget; this bounds the CPU.
static HEAVY_CPU: tokio::sync::Semaphore = tokio::sync::Semaphore::const_new(2);

/// Runs `f` on a blocking thread under [`HEAVY_CPU`].
pub(super) async fn heavy<T: Send + 'static>(
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<T, ApiError> {
    let _turn = HEAVY_CPU.acquire().await.map_err(|_| ApiError::Internal)?;
    tokio::task::spawn_blocking(move || {
        crate::service::priority::lower_thread_priority();
        f()
    })
    .await
    .map_err(|_| ApiError::Internal)
}

/// Reads and parses a JSON body under the memory budget: the bytes, then the typed parse (on a
/// blocking thread for large bodies) are covered by the permit that comes back with the value.
pub(super) async fn read_json<T: serde::de::DeserializeOwned + Send + 'static>(
    state: &AppState,
    headers: &HeaderMap,
    body: Body,
) -> Result<(T, Permit), ApiError> {
    let (v, permit, _) = read_json_raw(state, headers, body, false, refine_scene).await?;
    Ok((v, permit))
}

/// [`read_json`], also answering a copy of the body's bytes when `keep` (what a shared job store
/// hands to the replica that runs the job); the copy stays under the same permit.
pub(super) async fn read_json_raw<T: serde::de::DeserializeOwned + Send + 'static>(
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
pub(super) fn held_body(bytes: axum::body::Bytes, permit: Option<Permit>) -> Body {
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

/// A heavy answer's share of the budget (plots, downloads): 503 with Retry-After when spent.
pub(super) fn heavy_permit(state: &AppState, bytes: usize) -> Result<Permit, ApiError> {
    state.budget.try_acquire(bytes).map_err(busy)
}
