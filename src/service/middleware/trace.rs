//! A request's id and trace context: a client's `x-request-id` kept when it is 1-128 visible
//! ASCII characters, else a fresh UUID v4, echoed on the response; the caller's W3C
//! `traceparent` on the request's span, so log lines join its trace. Why no `traceparent` is
//! answered: docs/service.md.

use crate::service::metrics::method_label;
use axum::extract::Request;
use axum::http::{HeaderName, HeaderValue};
use axum::middleware::Next;
use axum::response::Response;
use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};

pub const X_REQUEST_ID: &str = "x-request-id";
pub const TRACEPARENT: &str = "traceparent";

/// `SetRequestIdLayer` with UUID v4 ids for requests that bring none (or an unusable one).
pub fn set_request_id() -> SetRequestIdLayer<MakeRequestUuid> {
    SetRequestIdLayer::new(HeaderName::from_static(X_REQUEST_ID), MakeRequestUuid)
}

/// Copies the request's id onto the response.
pub fn propagate_request_id() -> PropagateRequestIdLayer {
    PropagateRequestIdLayer::new(HeaderName::from_static(X_REQUEST_ID))
}

/// A client's request id we are willing to log and echo.
pub fn usable_request_id(v: &HeaderValue) -> bool {
    let b = v.as_bytes();
    !b.is_empty() && b.len() <= 128 && b.iter().all(|c| c.is_ascii_graphic())
}

/// Drops an `x-request-id` we would not echo (too long, control characters, several of them),
/// so that the set layer below makes a fresh one.
pub async fn screen_request_id(mut req: Request, next: Next) -> Response {
    let mut all = req.headers().get_all(X_REQUEST_ID).iter();
    let keep = match (all.next(), all.next()) {
        (Some(v), None) => usable_request_id(v),
        _ => false,
    };
    if !keep {
        req.headers_mut().remove(X_REQUEST_ID);
    }
    next.run(req).await
}

/// A parsed W3C `traceparent` (trace-context level 1).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TraceParent {
    pub trace_id: String,
    pub parent_id: String,
    pub sampled: bool,
}

fn lower_hex(s: &str, len: usize) -> bool {
    s.len() == len && s.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'))
}

/// `00-<32 hex trace id>-<16 hex parent id>-<2 hex flags>`; all-zero ids, version `ff` and
/// uppercase hex are invalid. Later versions may append fields after the flags.
pub fn parse_traceparent(v: &str) -> Option<TraceParent> {
    let v = v.trim();
    let mut it = v.split('-');
    let (version, trace, parent, flags) = (it.next()?, it.next()?, it.next()?, it.next()?);
    let rest_ok = match version {
        "00" => it.next().is_none(),
        _ => true,
    };
    if !rest_ok || !lower_hex(version, 2) || version == "ff" {
        return None;
    }
    if !lower_hex(trace, 32) || trace.bytes().all(|b| b == b'0') {
        return None;
    }
    if !lower_hex(parent, 16) || parent.bytes().all(|b| b == b'0') || !lower_hex(flags, 2) {
        return None;
    }
    let flags = u8::from_str_radix(flags, 16).ok()?;
    Some(TraceParent {
        trace_id: trace.to_string(),
        parent_id: parent.to_string(),
        sampled: flags & 1 == 1,
    })
}

/// The most of a request path a log line carries.
pub const LOG_PATH_BYTES: usize = 256;

/// The path as logged: at most [`LOG_PATH_BYTES`] (a client may send 64 KiB of it, on every
/// request; the log writes on the async threads, so an unbounded field costs every client).
pub fn log_path(path: &str) -> &str {
    if path.len() <= LOG_PATH_BYTES {
        return path;
    }
    let mut end = LOG_PATH_BYTES;
    while !path.is_char_boundary(end) {
        end -= 1;
    }
    &path[..end]
}

/// Runs the request inside a span carrying its request id and, when given, the caller's trace.
/// Sits inside the set-request-id layer, so the id is always there.
pub async fn span(req: Request, next: Next) -> Response {
    let id = req
        .headers()
        .get(X_REQUEST_ID)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_string();
    let tp = req
        .headers()
        .get(TRACEPARENT)
        .and_then(|v| v.to_str().ok())
        .and_then(parse_traceparent);
    let span = tracing::info_span!(
        "request",
        request_id = %id,
        trace_id = tracing::field::Empty,
        parent_id = tracing::field::Empty,
        client = tracing::field::Empty,
        method = method_label(req.method()),
        path = log_path(req.uri().path()),
    );
    if let Some(tp) = &tp {
        span.record("trace_id", tp.trace_id.as_str());
        span.record("parent_id", tp.parent_id.as_str());
    }
    tracing::Instrument::instrument(next.run(req), span).await
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn traceparent_parses_per_w3c() {
        let tp =
            parse_traceparent("00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-01").unwrap();
        assert_eq!(tp.trace_id, "4bf92f3577b34da6a3ce929d0e0e4736");
        assert_eq!(tp.parent_id, "00f067aa0ba902b7");
        assert!(tp.sampled);
        // A later version may carry more fields.
        assert!(
            parse_traceparent("01-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-00-zz")
                .is_some()
        );
        for bad in [
            "",
            "00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7",
            "00-00000000000000000000000000000000-00f067aa0ba902b7-01",
            "00-4bf92f3577b34da6a3ce929d0e0e4736-0000000000000000-01",
            "ff-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-01",
            "00-4BF92F3577B34DA6A3CE929D0E0E4736-00f067aa0ba902b7-01",
            "00-4bf92f3577b34da6a3ce929d0e0e473-00f067aa0ba902b7-01",
            "00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-01-extra",
            "00-4bf92f3577b34da6a3ce929d0e0e4736-00f067aa0ba902b7-0g",
        ] {
            assert_eq!(parse_traceparent(bad), None, "{bad}");
        }
    }

    #[test]
    fn log_paths_are_bounded() {
        assert_eq!(log_path("/v1/plans/x"), "/v1/plans/x");
        let long = format!("/{}", "é".repeat(200));
        let cut = log_path(&long);
        assert!(cut.len() <= LOG_PATH_BYTES && long.starts_with(cut));
    }

    #[test]
    fn request_ids_we_echo() {
        assert!(usable_request_id(&HeaderValue::from_static("abc-123")));
        assert!(!usable_request_id(&HeaderValue::from_static("")));
        assert!(!usable_request_id(&HeaderValue::from_static("a b")));
        let long = "a".repeat(129);
        assert!(!usable_request_id(&HeaderValue::from_str(&long).unwrap()));
    }
}
