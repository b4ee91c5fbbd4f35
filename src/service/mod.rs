//! HTTP only: `app(state) -> Router`, and `serve()` with graceful shutdown.

pub mod auth;
pub mod body;
pub mod budget;
pub mod door;
pub mod dto;
pub mod error;
pub mod jobs;
pub mod metrics;
pub mod routes;
pub mod store;

use axum::Router;
use axum::extract::{MatchedPath, Request, State};
use axum::http::header;
use axum::middleware::{self, Next};
use axum::response::Response;
use error::{ApiError, Problem, problem_response};
use jobs::JobConfig;
use std::sync::Arc;
use std::time::{Duration, Instant};
use store::JobStore;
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
    /// API keys; empty (the default) leaves the API open.
    pub api_keys: auth::ApiKeys,
    /// Origins allowed to call the API from a browser; off by default.
    pub cors: door::Cors,
    /// Serve `/metrics` on this address only (not on the main listener).
    pub metrics_addr: Option<String>,
    /// The memory bound the process must stay under (VmHWM); the in-flight budget derives from it
    /// (see [`budget::Limits::derive`]). `budget_bytes` overrides the derived budget when set.
    pub memory_limit_bytes: usize,
    pub budget_bytes: Option<usize>,
    /// `QUAYPLAN_REDIS_URL`: keep jobs on Redis (any replica answers any job); None = in memory.
    pub redis_url: Option<String>,
    /// Added to `job_timeout` to make the Redis lease after which another replica takes a job.
    pub lease_margin: Duration,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        Self {
            workers: std::thread::available_parallelism().map_or(1, |n| n.get()),
            queue: 64,
            job_timeout: Duration::from_secs(60),
            result_ttl: Duration::from_secs(900),
            max_finished: 1000,
            max_retained_bytes: budget::Limits::derive(budget::DEFAULT_MEMORY_LIMIT_BYTES, 1)
                .max_retained_bytes,
            max_body_bytes: 8 * 1024 * 1024,
            shutdown_grace: Duration::from_secs(20),
            api_keys: auth::ApiKeys::default(),
            cors: door::Cors::Off,
            metrics_addr: None,
            memory_limit_bytes: budget::DEFAULT_MEMORY_LIMIT_BYTES,
            budget_bytes: None,
            redis_url: None,
            lease_margin: Duration::from_secs(10),
        }
    }
}

/// What every handler shares.
#[derive(Clone)]
pub struct AppState {
    /// The job store (memory or Redis): handlers and workers go through it only.
    pub jobs: Arc<dyn JobStore>,
    pub metrics: Arc<metrics::Metrics>,
    pub cfg: Arc<ServiceConfig>,
    pub openapi: Arc<String>,
    /// The memory budget request bodies, parses, job inputs and heavy responses borrow from.
    pub budget: Arc<budget::Budget>,
}

impl AppState {
    /// Starts the worker pool on the memory store. With `redis_url` set, use [`AppState::try_new`]
    /// (this panics if the Redis store cannot start: a malformed URL or no tokio runtime).
    pub fn new(cfg: ServiceConfig) -> Self {
        match Self::try_new(cfg) {
            Ok(s) => s,
            Err(e) => panic!("{e}"),
        }
    }

    /// Starts the store the configuration names and its workers. A Redis that is down at start is
    /// not an error: the store waits for it (503 on new work meanwhile).
    pub fn try_new(cfg: ServiceConfig) -> Result<Self, String> {
        let metrics = Arc::new(metrics::Metrics::default());
        let job_cfg = JobConfig {
            workers: cfg.workers,
            queue: cfg.queue,
            job_timeout: cfg.job_timeout,
            result_ttl: cfg.result_ttl,
            max_finished: cfg.max_finished,
            max_retained_bytes: cfg.max_retained_bytes,
        };
        let budget =
            budget::Budget::new(cfg.budget_bytes.unwrap_or(
                budget::Limits::derive(cfg.memory_limit_bytes, cfg.workers).budget_bytes,
            ));
        let jobs: Arc<dyn JobStore> = match &cfg.redis_url {
            None => store::memory::MemoryStore::start(job_cfg, metrics.clone()),
            Some(url) => store::redis::RedisStore::start(
                job_cfg,
                store::redis::RedisConfig {
                    url: url.clone(),
                    prefix: "quayplan".into(),
                    lease_margin: cfg.lease_margin,
                },
                metrics.clone(),
                budget.clone(),
            )?,
        };
        let openapi = Arc::new(openapi().to_pretty_json().unwrap_or_default());
        Ok(AppState {
            jobs,
            metrics,
            cfg: Arc::new(cfg),
            openapi,
            budget,
        })
    }
}

#[derive(OpenApi)]
#[openapi(
    info(
        title = "quayplan",
        description = "UAV inspection trajectories around ship-to-shore quay cranes: minimum-snap, corridor-constrained, collision-free. After Tang et al., J. Mar. Sci. Eng. 2020, 8, 592.",
        license(name = "MIT OR Apache-2.0", identifier = "MIT OR Apache-2.0")
    ),
    tags(
        (name = "plans", description = "Planning jobs"),
        (name = "comparisons", description = "The methods side by side over N trials"),
        (name = "missions", description = "Fleet missions: the inspection split into battery-limited sorties over several drones"),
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
        .routes(routes!(routes::create_mission))
        .routes(routes!(routes::get_mission, routes::cancel_mission))
        .routes(routes!(routes::mission_events))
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
        .routes(routes!(auth::auth_js))
        .routes(routes!(routes::view3d_js))
        .routes(routes!(routes::vendor_three))
        .routes(routes!(routes::defaults))
}

/// The OpenAPI document the code generates (committed as openapi/openapi.json).
pub fn openapi() -> utoipa::openapi::OpenApi {
    let (_, mut api) = api_router().split_for_parts();
    api.info.version = env!("CARGO_PKG_VERSION").to_string();
    auth::document(&mut api);
    // The license is Cargo.toml's, so the two cannot drift apart.
    if let Some(l) = api.info.license.as_mut() {
        l.name = env!("CARGO_PKG_LICENSE").to_string();
        l.identifier = Some(env!("CARGO_PKG_LICENSE").to_string());
    }
    api
}

/// The whole application, ready to serve or to call with `tower::ServiceExt::oneshot`.
pub fn app(state: AppState) -> Router {
    let (router, _) = api_router().split_for_parts();
    let docs = utoipa_swagger_ui::SwaggerUi::new("/docs").url("/openapi.json", openapi());
    let router = door_inner(router.merge(docs).fallback(not_found), &state.cfg)
        .layer(middleware::from_fn_with_state(state.clone(), observe))
        .layer(middleware::from_fn(problemize));
    door_outer(router, &state.cfg).with_state(state)
}

// ---- The door (issue 12): authentication, CORS, request ids, security headers. --------------
// Innermost first. `door_inner` (inside `observe`, so 401/403 and panics are counted): the panic
// guard, then the key check, which answers before any handler reads a body. `door_outer`: CORS
// answers preflights before any of that; request ids and the span wrap everything; the security
// headers land on every response, preflights included.
fn door_inner(router: Router<AppState>, cfg: &ServiceConfig) -> Router<AppState> {
    let gate = Arc::new(auth::Gate {
        keys: cfg.api_keys.clone(),
        metrics_elsewhere: cfg.metrics_addr.is_some(),
    });
    router
        .layer(middleware::from_fn(door::catch_panic))
        .layer(middleware::from_fn_with_state(gate, auth::gate))
}

fn door_outer(router: Router<AppState>, cfg: &ServiceConfig) -> Router<AppState> {
    router
        .layer(tower::util::option_layer(cfg.cors.layer()))
        .layer(middleware::from_fn(door::span))
        .layer(door::propagate_request_id())
        .layer(door::set_request_id())
        .layer(middleware::from_fn(door::screen_request_id))
        .layer(middleware::from_fn(door::security_headers))
}

/// The separate `/metrics` listener's application (`--metrics-addr`).
pub fn metrics_app(state: AppState) -> Router {
    Router::new()
        .route("/metrics", axum::routing::get(routes::metrics))
        .fallback(not_found)
        .layer(middleware::from_fn(door::security_headers))
        .with_state(state)
}
// ---- end of the door. ------------------------------------------------------------------------

async fn not_found() -> ApiError {
    ApiError::NotFound("no such endpoint".into())
}

/// Counts requests by route and status, and their latency; logs each request.
async fn observe(State(state): State<AppState>, req: Request, next: Next) -> Response {
    // Labels and log fields are bounded: a route template or "other", a known method or "other".
    let matched = req.extensions().get::<MatchedPath>().cloned();
    let route = matched.as_ref().map_or(metrics::OTHER, |m| m.as_str());
    // The label, not a clone of the method: any token is a method, and a client may send 60 KB.
    let method = metrics::method_label(req.method());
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

/// The longest request target answered normally (path and query, in bytes); longer ones get a 414
/// problem here. (Past 65,534 bytes hyper answers 414 itself, before any handler runs;
/// [`door::ProblemListener`] gives that answer its problem body.)
pub const MAX_URI_BYTES: usize = 16 * 1024;

/// Any error answer that is not problem+json yet (axum's 405, a bad path or query) becomes one.
async fn problemize(req: Request, next: Next) -> Response {
    // issue12-contract: a 414 with a problem body, and no error without a detail.
    let uri_len = req.uri().path_and_query().map_or(0, |p| p.as_str().len());
    if uri_len > MAX_URI_BYTES {
        let status = axum::http::StatusCode::URI_TOO_LONG;
        return problem_response(&Problem::new(
            status,
            "uri-too-long",
            "URI too long",
            format!(
                "the request target is {uri_len} bytes, more than the limit of {MAX_URI_BYTES}"
            ),
        ));
    }
    // Named in a 405's detail only when it is a standard method: the detail never echoes 60 KB.
    let method = metrics::method_label(req.method());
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
    } else if !detail.is_empty() {
        detail
    } else if status == axum::http::StatusCode::METHOD_NOT_ALLOWED {
        // The router adds the `Allow` header after this layer, so name it rather than copy it.
        let method = if method == metrics::OTHER {
            "this method"
        } else {
            method
        };
        format!(
            "this endpoint does not answer {method}; the Allow header lists the methods it does"
        )
    } else {
        format!("the request was refused with status {}", status.as_u16())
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
    let metrics_listener = match &cfg.metrics_addr {
        Some(a) => Some(tokio::net::TcpListener::bind(a).await?),
        None => None,
    };
    tracing::info!(addr = %listener.local_addr()?, workers = cfg.workers, queue = cfg.queue,
        auth = cfg.api_keys.enabled(), keys = cfg.api_keys.len(),
        store = if cfg.redis_url.is_some() { "redis" } else { "memory" }, "quayplan listening");
    let state = AppState::try_new(cfg).map_err(std::io::Error::other)?;
    let metrics = match metrics_listener {
        Some(l) => {
            tracing::info!(addr = %l.local_addr()?, "metrics listening");
            Some(tokio::spawn(
                axum::serve(door::ProblemListener(l), metrics_app(state.clone())).into_future(),
            ))
        }
        None => None,
    };
    let r = serve_on(listener, state, shutdown_signal()).await;
    if let Some(m) = metrics {
        m.abort();
    }
    r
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
    axum::serve(door::ProblemListener(listener), app(state))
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
