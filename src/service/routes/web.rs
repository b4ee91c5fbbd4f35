//! The embedded web page and its assets (works offline: nothing comes from a CDN).

use crate::service::error::{ApiError, Problem};
use axum::extract::Path;
use axum::http::{HeaderValue, header};
use axum::response::{IntoResponse, Response};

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
    asset(
        include_str!("../web/index.html"),
        "text/html; charset=utf-8",
    )
}

/// The page's script.
#[utoipa::path(get, path = "/app.js", tag = "web", responses((status = 200, description = "JavaScript", content_type = "text/javascript", body = String)))]
pub async fn app_js() -> Response {
    asset(
        include_str!("../web/app.js"),
        "text/javascript; charset=utf-8",
    )
}

/// The page's style sheet.
#[utoipa::path(get, path = "/style.css", tag = "web", responses((status = 200, description = "CSS", content_type = "text/css", body = String)))]
pub async fn style_css() -> Response {
    asset(include_str!("../web/style.css"), "text/css; charset=utf-8")
}

/// The page's helper: asks for the API key when the service answers 401, and adds it to the
/// page's API calls (served open, like the page).
#[utoipa::path(get, path = "/auth.js", tag = "web", responses((status = 200, description = "JavaScript", content_type = "text/javascript", body = String)))]
pub async fn auth_js() -> Response {
    asset(
        include_str!("../web/auth.js"),
        "text/javascript; charset=utf-8",
    )
}

/// The 3-D view of the page (an ES module that imports the vendored three.js).
#[utoipa::path(get, path = "/view3d.js", tag = "web", responses((status = 200, description = "JavaScript module", content_type = "text/javascript", body = String)))]
pub async fn view3d_js() -> Response {
    asset(
        include_str!("../web/view3d.js"),
        "text/javascript; charset=utf-8",
    )
}

/// The vendored three.js files (npm `three@0.180.0`, MIT), embedded in the binary.
const VENDOR_THREE: [(&str, &str, &str); 4] = [
    (
        "three.module.min.js",
        include_str!("../web/vendor/three/three.module.min.js"),
        "text/javascript; charset=utf-8",
    ),
    (
        "three.core.min.js",
        include_str!("../web/vendor/three/three.core.min.js"),
        "text/javascript; charset=utf-8",
    ),
    (
        "OrbitControls.js",
        include_str!("../web/vendor/three/OrbitControls.js"),
        "text/javascript; charset=utf-8",
    ),
    (
        "LICENSE",
        include_str!("../web/vendor/three/LICENSE"),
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
