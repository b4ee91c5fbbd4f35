//! Every error answer as RFC 9457 problem+json: a panicking handler's 500, a request target past
//! [`MAX_URI_BYTES`], and the bare errors of axum and the router (405, a bad path or query).

use crate::service::error::{ApiError, Problem, problem_response};
use crate::service::metrics::{OTHER, method_label};
use axum::extract::Request;
use axum::http::header;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use futures_util::FutureExt;

/// A handler that panics answers the usual 500 problem (nothing of the panic leaks) instead of
/// a dropped connection; the panic is logged with the request's span.
pub async fn catch_panic(req: Request, next: Next) -> Response {
    match std::panic::AssertUnwindSafe(next.run(req))
        .catch_unwind()
        .await
    {
        Ok(res) => res,
        Err(panic) => {
            let msg = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            tracing::error!(panic = %msg, "handler panicked");
            ApiError::Internal.into_response()
        }
    }
}

/// The longest request target answered normally (path and query, in bytes); longer ones get a 414
/// problem here. (Past 65,534 bytes hyper answers 414 itself, before any handler runs;
/// [`super::listener::ProblemListener`] gives that answer its problem body.)
pub const MAX_URI_BYTES: usize = 16 * 1024;

/// Any error answer that is not problem+json yet (axum's 405, a bad path or query) becomes one.
pub async fn problemize(req: Request, next: Next) -> Response {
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
    let method = method_label(req.method());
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
        let method = if method == OTHER {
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

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::header;

    #[tokio::test]
    async fn a_panicking_handler_answers_a_bare_500_problem() {
        use axum::routing::get;
        use tower::ServiceExt;
        async fn boom() -> &'static str {
            panic!("secret internal detail at /srv/db.rs:42")
        }
        let app = axum::Router::new()
            .route("/boom", get(boom))
            .layer(axum::middleware::from_fn(catch_panic));
        let res = app
            .oneshot(
                axum::http::Request::get("/boom")
                    .body(axum::body::Body::empty())
                    .unwrap(),
            )
            .await
            .unwrap();
        assert_eq!(res.status(), 500);
        assert_eq!(
            res.headers()[header::CONTENT_TYPE],
            "application/problem+json"
        );
        let body = axum::body::to_bytes(res.into_body(), 1 << 16)
            .await
            .unwrap();
        let text = String::from_utf8_lossy(&body);
        assert!(text.contains("\"status\":500"), "{text}");
        assert!(
            !text.contains("secret") && !text.contains("db.rs"),
            "{text}"
        );
    }
}
