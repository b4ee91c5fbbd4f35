//! HTTP only: `app(state) -> Router`, and `serve()` with graceful shutdown.

pub mod body;
pub mod dto;
pub mod error;
pub mod jobs;
pub mod metrics;
pub mod routes;

use axum::Router;
use axum::extract::{MatchedPath, Request, State};
use axum::http::{HeaderValue, header};
use axum::middleware::{self, Next};
use axum::response::Response;
use error::{ApiError, Problem, problem_response};
use jobs::{JobConfig, Jobs};
use std::sync::Arc;
use std::time::{Duration, Instant};
use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

/// Service settings (from flags and environment, see `quayplan serve --help`).
#[derive(Clone, Debug)]
pub struct ServiceConfig {
    pub workers: usize,
    pub queue: usize,
    pub job_timeout: Duration,
    pub result_ttl: Duration,
    pub max_finished: usize,
    /// Estimated bytes finished jobs may hold together (results, scenes); oldest evicted first.
    pub max_retained_bytes: usize,
    pub max_body_bytes: usize,
    pub shutdown_grace: Duration,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        Self {
            workers: std::thread::available_parallelism().map_or(1, |n| n.get()),
            queue: 64,
            job_timeout: Duration::from_secs(60),
            result_ttl: Duration::from_secs(900),
            max_finished: 1000,
            max_retained_bytes: 256 * 1024 * 1024,
            max_body_bytes: 8 * 1024 * 1024,
            shutdown_grace: Duration::from_secs(20),
        }
    }
}

/// What every handler shares.
#[derive(Clone)]
pub struct AppState {
    pub jobs: Arc<Jobs>,
    pub metrics: Arc<metrics::Metrics>,
    pub cfg: Arc<ServiceConfig>,
    pub openapi: Arc<String>,
}

impl AppState {
    /// Starts the worker pool.
    pub fn new(cfg: ServiceConfig) -> Self {
        let metrics = Arc::new(metrics::Metrics::default());
        let jobs = Jobs::start(
            JobConfig {
                workers: cfg.workers,
                queue: cfg.queue,
                job_timeout: cfg.job_timeout,
                result_ttl: cfg.result_ttl,
                max_finished: cfg.max_finished,
                max_retained_bytes: cfg.max_retained_bytes,
            },
            metrics.clone(),
        );
        let openapi = Arc::new(openapi().to_pretty_json().unwrap_or_default());
        AppState {
            jobs,
            metrics,
            cfg: Arc::new(cfg),
            openapi,
        }
    }
}

#[derive(OpenApi)]
#[openapi(
    info(
        title = "quayplan",
        description = "UAV inspection trajectories around ship-to-shore quay cranes: minimum-snap, corridor-constrained, collision-free. After Tang et al., J. Mar. Sci. Eng. 2020, 8, 592.",
        license(name = "MIT OR Apache-2.0")
    ),
    tags(
        (name = "plans", description = "Planning jobs"),
        (name = "comparisons", description = "The methods side by side over N trials"),
        (name = "scenes", description = "Built-in and parametric crane scenes"),
        (name = "operations", description = "Health, readiness and metrics"),
        (name = "web", description = "The embedded web page"),
    )
)]
struct ApiDoc;

/// The routes that make up the API, with their OpenAPI operations: the single list both come from.
fn api_router() -> OpenApiRouter<AppState> {
    OpenApiRouter::with_openapi(ApiDoc::openapi())
        .routes(routes!(routes::create_plan))
        .routes(routes!(routes::get_plan, routes::cancel_plan))
        .routes(routes!(routes::plan_events))
        .routes(routes!(routes::create_comparison))
        .routes(routes!(routes::get_comparison, routes::cancel_comparison))
        .routes(routes!(routes::comparison_events))
        .routes(routes!(routes::default_scene))
        .routes(routes!(routes::quay_crane_scene))
        .routes(routes!(routes::quay_scene))
        .routes(routes!(routes::healthz))
        .routes(routes!(routes::readyz))
        .routes(routes!(routes::metrics))
        .routes(routes!(routes::plan_plot))
        .routes(routes!(routes::comparison_plot))
        .routes(routes!(routes::plan_samples))
        .routes(routes!(routes::plan_export))
        .routes(routes!(routes::index))
        .routes(routes!(routes::app_js))
        .routes(routes!(routes::style_css))
}

/// The OpenAPI document the code generates (committed as openapi/openapi.json).
pub fn openapi() -> utoipa::openapi::OpenApi {
    let (_, mut api) = api_router().split_for_parts();
    api.info.version = env!("CARGO_PKG_VERSION").to_string();
    api
}

/// The whole application, ready to serve or to call with `tower::ServiceExt::oneshot`.
pub fn app(state: AppState) -> Router {
    let (router, _) = api_router().split_for_parts();
    let docs = utoipa_swagger_ui::SwaggerUi::new("/docs").url("/openapi.json", openapi());
    router
        .merge(docs)
        .fallback(not_found)
        .layer(middleware::from_fn_with_state(state.clone(), observe))
        .layer(middleware::from_fn(problemize))
        .layer(middleware::from_fn(request_id))
        .with_state(state)
}

async fn not_found() -> ApiError {
    ApiError::NotFound("no such endpoint".into())
}

/// Propagates `x-request-id` (or makes one) and runs the request inside a span carrying it.
async fn request_id(mut req: Request, next: Next) -> Response {
    static SEQ: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
    let id = req
        .headers()
        .get("x-request-id")
        .and_then(|v| v.to_str().ok())
        .filter(|s| !s.is_empty() && s.len() <= 128 && s.bytes().all(|b| b.is_ascii_graphic()))
        .map(str::to_string)
        .unwrap_or_else(|| {
            format!(
                "qp-{:x}-{}",
                std::process::id(),
                SEQ.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
            )
        });
    if let Ok(v) = HeaderValue::from_str(&id) {
        req.headers_mut().insert("x-request-id", v.clone());
        let span = tracing::info_span!("request", request_id = %id, method = %req.method(), path = %req.uri().path());
        let mut res = tracing::Instrument::instrument(next.run(req), span).await;
        res.headers_mut().insert("x-request-id", v);
        return res;
    }
    next.run(req).await
}

/// Counts requests by route and status, and their latency; logs each request.
async fn observe(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map_or_else(|| "unmatched".to_string(), |m| m.as_str().to_string());
    let method = req.method().to_string();
    let started = Instant::now();
    let res = next.run(req).await;
    let secs = started.elapsed().as_secs_f64();
    let status = res.status().as_u16();
    state.metrics.request(&route, &method, status, secs);
    if status >= 500 {
        tracing::error!(%route, %method, status, ms = secs * 1e3, "request failed");
    } else {
        tracing::info!(%route, %method, status, ms = secs * 1e3, "request");
    }
    res
}

/// Any error answer that is not problem+json yet (axum's 405, a bad path or query) becomes one.
async fn problemize(req: Request, next: Next) -> Response {
    let res = next.run(req).await;
    let status = res.status();
    if !(status.is_client_error() || status.is_server_error()) {
        return res;
    }
    // Problems pass through, and so does JSON a handler chose to send with an error status
    // (`/readyz` answers 503 with its documented `Health` body).
    let is_problem_or_json = res.headers().get(header::CONTENT_TYPE).is_some_and(|v| {
        let v = v.as_bytes();
        v.starts_with(b"application/problem+json") || v.starts_with(b"application/json")
    });
    if is_problem_or_json {
        return res;
    }
    let (parts, body) = res.into_parts();
    let text = axum::body::to_bytes(body, 4096).await.unwrap_or_default();
    let detail = String::from_utf8_lossy(&text).trim().to_string();
    let title = status.canonical_reason().unwrap_or("Error");
    let kind = title.to_ascii_lowercase().replace(' ', "-");
    let detail = if status.is_server_error() {
        "the error was logged with the request id".to_string()
    } else {
        detail
    };
    let mut out = problem_response(&Problem::new(status, &kind, title, detail));
    for (k, v) in parts.headers.iter() {
        if k != header::CONTENT_TYPE && k != header::CONTENT_LENGTH {
            out.headers_mut().insert(k.clone(), v.clone());
        }
    }
    out
}

/// Binds `addr` and serves until SIGTERM/SIGINT, then drains: new work gets 503, queued and running
/// jobs get `shutdown_grace` to finish, the rest is cancelled, and the function returns.
pub async fn serve(addr: &str, cfg: ServiceConfig) -> std::io::Result<()> {
    let listener = tokio::net::TcpListener::bind(addr).await?;
    tracing::info!(addr = %listener.local_addr()?, workers = cfg.workers, queue = cfg.queue, "quayplan listening");
    serve_on(listener, AppState::new(cfg), shutdown_signal()).await
}

/// [`serve`] on a bound listener with a given shutdown trigger (tests use this).
pub async fn serve_on(
    listener: tokio::net::TcpListener,
    state: AppState,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let jobs = state.jobs.clone();
    let grace = state.cfg.shutdown_grace;
    let drained = async move {
        shutdown.await;
        tracing::info!(
            grace_s = grace.as_secs_f64(),
            "shutting down: draining jobs"
        );
        let _ = tokio::task::spawn_blocking(move || jobs.drain(grace)).await;
        tracing::info!("drained");
    };
    axum::serve(listener, app(state))
        .with_graceful_shutdown(drained)
        .await
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! { _ = ctrl_c => {}, _ = term => {} }
}

#[cfg(test)]
mod tests;
