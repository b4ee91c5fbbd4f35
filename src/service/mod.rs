//! The HTTP service: the API's routes listed once (the router and the OpenAPI document both come
//! from that list), the application assembled from them and the middleware, and `serve()` with
//! graceful shutdown. Design notes: docs/service.md.

pub mod auth;
pub mod body;
pub mod budget;
pub mod config;
pub mod dto;
pub mod error;
pub mod fair;
pub mod job;
pub mod metrics;
pub mod middleware;
pub mod priority;
pub mod queue;
pub mod reserve;
pub mod routes;
pub mod run;
pub mod state;
pub mod store;
pub mod tenant;

pub use config::ServiceConfig;
pub use state::AppState;

use axum::Router;
use middleware::listener::ProblemListener;
use routes::{defaults, events, files, jobs, list, mission_files, ops, scenes, web};
use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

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
    ),
    // Only the shared `routes::responses::JobQueued` answer refers to it, and utoipa collects
    // schemas from an operation's own response tuples only. `FleetManifest` is the
    // `manifest.json` inside `fleet.zip`.
    components(schemas(dto::Accepted, crate::export::fleet_zip::FleetManifest))
)]
struct ApiDoc;

/// The routes that make up the API, with their OpenAPI operations: the single list both come from.
fn api_router() -> OpenApiRouter<AppState> {
    OpenApiRouter::with_openapi(ApiDoc::openapi())
        .routes(routes!(jobs::create_plan, list::list_plans))
        .routes(routes!(jobs::get_plan, jobs::cancel_plan))
        .routes(routes!(events::plan_events))
        .routes(routes!(jobs::create_comparison, list::list_comparisons))
        .routes(routes!(jobs::get_comparison, jobs::cancel_comparison))
        .routes(routes!(events::comparison_events))
        .routes(routes!(jobs::create_mission, list::list_missions))
        .routes(routes!(jobs::get_mission, jobs::cancel_mission))
        .routes(routes!(events::mission_events))
        .routes(routes!(scenes::default_scene))
        .routes(routes!(scenes::quay_crane_scene))
        .routes(routes!(scenes::quay_scene))
        .routes(routes!(ops::healthz))
        .routes(routes!(ops::readyz))
        .routes(routes!(ops::metrics))
        .routes(routes!(files::plan_plot))
        .routes(routes!(files::comparison_plot))
        .routes(routes!(files::plan_samples))
        .routes(routes!(files::plan_export))
        .routes(routes!(mission_files::sortie_export))
        .routes(routes!(mission_files::fleet_zip))
        .routes(routes!(mission_files::intents))
        .routes(routes!(web::index))
        .routes(routes!(web::app_js))
        .routes(routes!(web::style_css))
        .routes(routes!(web::auth_js))
        .routes(routes!(web::view3d_js))
        .routes(routes!(web::page_js))
        .routes(routes!(web::view_js))
        .routes(routes!(web::vendor_three))
        .routes(routes!(web::favicon))
        .routes(routes!(web::favicon_ico))
        .routes(routes!(defaults::defaults))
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
    middleware::around(router.merge(docs).fallback(ops::not_found), &state).with_state(state)
}

/// The separate `/metrics` listener's application (`--metrics-addr`).
pub fn metrics_app(state: AppState) -> Router {
    Router::new()
        .route("/metrics", axum::routing::get(ops::metrics))
        .fallback(ops::not_found)
        .layer(axum::middleware::from_fn(
            middleware::security::security_headers,
        ))
        .with_state(state)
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
                axum::serve(ProblemListener(l), metrics_app(state.clone())).into_future(),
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
    axum::serve(ProblemListener(listener), app(state))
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
