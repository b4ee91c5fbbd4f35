//! Security headers on every response, whatever produced it: `nosniff`, `no-referrer`,
//! `X-Frame-Options: DENY`, and a `Content-Security-Policy` chosen by path: the page's allows its
//! own scripts, styles and API only; `/docs` (Swagger UI) adds inline styles and data: images,
//! which it needs; everything else gets `default-src 'none'`.

use axum::extract::Request;
use axum::http::{HeaderName, HeaderValue, header};
use axum::middleware::Next;
use axum::response::Response;

/// data: and blob: URLs (downloads, three.js textures).
pub const CSP_PAGE: &str = "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; connect-src 'self'; font-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'";
/// Swagger UI sets inline styles and uses data: icons; its "try it out" calls the API.
pub const CSP_DOCS: &str = "default-src 'none'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; connect-src 'self'; font-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'";
/// JSON, problems, SVG plots, CSV, event streams: nothing to load, nothing to run.
pub const CSP_API: &str =
    "default-src 'none'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'";

/// The page's paths (served by `routes::index` and the asset handlers).
pub fn is_page(path: &str) -> bool {
    matches!(path, "/" | "/index.html" | "/auth.js")
        || path.ends_with(".js") && !path.starts_with("/v1/") && !path.starts_with("/docs")
        || path.ends_with(".css") && !path.starts_with("/v1/") && !path.starts_with("/docs")
        || path.starts_with("/web/")
}

pub fn csp_for(path: &str) -> &'static str {
    if path == "/docs" || path.starts_with("/docs/") {
        CSP_DOCS
    } else if is_page(path) {
        CSP_PAGE
    } else {
        CSP_API
    }
}

/// Adds the security headers to every response (a handler's own CSP wins).
pub async fn security_headers(req: Request, next: Next) -> Response {
    let csp = csp_for(req.uri().path());
    let mut res = next.run(req).await;
    let h = res.headers_mut();
    let mut set = |name: HeaderName, value: &'static str| {
        if !h.contains_key(&name) {
            h.insert(name, HeaderValue::from_static(value));
        }
    };
    set(header::X_CONTENT_TYPE_OPTIONS, "nosniff");
    set(header::REFERRER_POLICY, "no-referrer");
    set(header::X_FRAME_OPTIONS, "DENY");
    set(header::CONTENT_SECURITY_POLICY, csp);
    set(
        HeaderName::from_static("cross-origin-opener-policy"),
        "same-origin",
    );
    res
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csp_by_path() {
        assert_eq!(csp_for("/"), CSP_PAGE);
        assert_eq!(csp_for("/app.js"), CSP_PAGE);
        assert_eq!(csp_for("/style.css"), CSP_PAGE);
        assert_eq!(csp_for("/docs/"), CSP_DOCS);
        assert_eq!(csp_for("/docs/swagger-ui.css"), CSP_DOCS);
        assert_eq!(csp_for("/v1/plans"), CSP_API);
        assert_eq!(csp_for("/v1/plans/x/plots/scene.svg"), CSP_API);
        assert_eq!(csp_for("/openapi.json"), CSP_API);
        assert_eq!(csp_for("/healthz"), CSP_API);
        for csp in [CSP_PAGE, CSP_DOCS, CSP_API] {
            assert!(csp.contains("frame-ancestors 'none'"));
            assert!(!csp.contains("unsafe-eval"));
        }
        assert!(!CSP_PAGE.contains("unsafe-inline"));
    }
}
