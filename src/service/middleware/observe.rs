//! One log line and one metrics sample per request: route template, method, status, latency.

use crate::service::metrics::{OTHER, method_label};
use crate::service::state::AppState;
use axum::extract::{MatchedPath, Request, State};
use axum::middleware::Next;
use axum::response::Response;
use std::time::Instant;

/// Counts requests by route and status, and their latency; logs each request.
pub async fn observe(State(state): State<AppState>, req: Request, next: Next) -> Response {
    // Labels and log fields are bounded: a route template or "other", a known method or "other".
    let matched = req.extensions().get::<MatchedPath>().cloned();
    let route = matched.as_ref().map_or(OTHER, |m| m.as_str());
    // The label, not a clone of the method: any token is a method, and a client may send 60 KB.
    let method = method_label(req.method());
    let started = Instant::now();
    let res = next.run(req).await;
    let secs = started.elapsed().as_secs_f64();
    let status = res.status().as_u16();
    state
        .metrics
        .request_labelled(matched.as_ref().map(|m| m.as_str()), method, status, secs);
    if status >= 500 {
        tracing::error!(%route, %method, status, ms = secs * 1e3, "request failed");
    } else {
        tracing::info!(%route, %method, status, ms = secs * 1e3, "request");
    }
    res
}
