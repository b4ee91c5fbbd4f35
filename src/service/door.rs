//! The layers every request passes through before the handlers: request ids and W3C trace
//! context, CORS, security headers, and a last-resort panic guard. `super::app` stacks them.
//!
//! - **Request ids.** tower-http's request-id layers: a client's `x-request-id` is kept when it is
//!   1-128 visible ASCII characters, otherwise replaced by a fresh UUID v4; the response echoes
//!   it, and every log line of the request carries it.
//! - **Trace context.** A valid W3C `traceparent` (version 00, non-zero trace and parent ids)
//!   puts its `trace_id` and `parent_id` on the request's span, so log lines join the caller's
//!   trace. An invalid one is ignored, as the spec says. The service makes no outgoing calls and
//!   starts no child spans anyone could see, so it does not answer a `traceparent` of its own:
//!   the `x-request-id` answer is the correlation handle.
//! - **CORS.** Off unless origins are configured; then tower-http's `CorsLayer` answers
//!   preflights for those exact origins (or `*`), for GET, POST and DELETE, the headers a client
//!   sends (content type, key, request id, trace context), and exposes `Location`,
//!   `Retry-After`, `x-request-id` and `WWW-Authenticate`.
//! - **Security headers** on every response, whatever produced it: `nosniff`, `no-referrer`,
//!   `X-Frame-Options: DENY`, and a `Content-Security-Policy` chosen by path: the page's allows
//!   its own scripts, styles and API only; `/docs` (Swagger UI) adds inline styles and data:
//!   images, which it needs; everything else gets `default-src 'none'`.

use super::error::ApiError;
use axum::extract::Request;
use axum::http::{HeaderName, HeaderValue, Method, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use futures_util::FutureExt;
use std::time::Duration;
use tower_http::cors::{AllowOrigin, CorsLayer};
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
        method = super::metrics::method_label(req.method()),
        path = log_path(req.uri().path()),
    );
    if let Some(tp) = &tp {
        span.record("trace_id", tp.trace_id.as_str());
        span.record("parent_id", tp.parent_id.as_str());
    }
    tracing::Instrument::instrument(next.run(req), span).await
}

/// Why an origin list was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("CORS origin {0:?} is not an origin: give scheme://host[:port] without a path, or *")]
pub struct OriginError(pub String);

/// The configured CORS origins; `Off` is the default.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum Cors {
    #[default]
    Off,
    Any,
    List(Vec<String>),
}

impl Cors {
    /// A comma-separated list of origins (`https://dash.example:8443`), or `*` for any.
    pub fn parse(list: &str) -> Result<Cors, OriginError> {
        let items: Vec<&str> = list
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .collect();
        if items.is_empty() {
            return Ok(Cors::Off);
        }
        if items == ["*"] {
            return Ok(Cors::Any);
        }
        let mut out = Vec::new();
        for o in items {
            let origin = o.trim_end_matches('/');
            let ok = origin.split_once("://").is_some_and(|(scheme, host)| {
                matches!(scheme, "http" | "https")
                    && !host.is_empty()
                    && !host.contains(['/', '?', '#', '*', ' ', '@'])
            }) && HeaderValue::from_str(origin).is_ok();
            if !ok {
                return Err(OriginError(o.to_string()));
            }
            let origin = origin.to_ascii_lowercase();
            if !out.contains(&origin) {
                out.push(origin);
            }
        }
        Ok(Cors::List(out))
    }

    /// The tower-http layer, or `None` when CORS is off.
    pub fn layer(&self) -> Option<CorsLayer> {
        let allow = match self {
            Cors::Off => return None,
            Cors::Any => AllowOrigin::any(),
            Cors::List(list) => {
                AllowOrigin::list(list.iter().filter_map(|o| HeaderValue::from_str(o).ok()))
            }
        };
        Some(
            CorsLayer::new()
                .allow_origin(allow)
                .allow_methods([Method::GET, Method::POST, Method::DELETE])
                .allow_headers([
                    header::CONTENT_TYPE,
                    header::ACCEPT,
                    header::AUTHORIZATION,
                    HeaderName::from_static("x-api-key"),
                    HeaderName::from_static(X_REQUEST_ID),
                    HeaderName::from_static(TRACEPARENT),
                    HeaderName::from_static("tracestate"),
                ])
                .expose_headers([
                    header::LOCATION,
                    header::RETRY_AFTER,
                    header::WWW_AUTHENTICATE,
                    HeaderName::from_static(X_REQUEST_ID),
                ])
                .max_age(Duration::from_secs(600)),
        )
    }
}

/// The page and its assets: own scripts, styles and API calls; images from the API's SVGs,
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

// ---- hyper's own error answers, as problems ------------------------------------------------
// hyper answers some requests before any handler can: a request target over 65,534 bytes (414),
// a head over its buffer or with too many headers (431), a request line or header it cannot parse
// (400). Those answers have no body, so the contract's "every error is problem+json" would not
// hold for them. The listener below wraps each connection's socket; when hyper writes one of its
// bare error heads (status 4xx or 5xx, `content-length: 0`, no `content-type`: nothing the
// application sends looks like that, because `problemize` gives every error a body), the head
// is replaced by the same status with a problem+json body. hyper closes the connection after
// these answers, so the rewritten answer is the last thing on it.

/// [`axum::serve::Listener`] whose connections answer hyper's bare errors as problems.
pub struct ProblemListener<L>(pub L);

impl<L: axum::serve::Listener> axum::serve::Listener for ProblemListener<L> {
    type Io = ProblemIo<L::Io>;
    type Addr = L::Addr;

    async fn accept(&mut self) -> (Self::Io, Self::Addr) {
        let (io, addr) = self.0.accept().await;
        (ProblemIo::new(io), addr)
    }

    fn local_addr(&self) -> std::io::Result<Self::Addr> {
        self.0.local_addr()
    }
}

/// A connection's socket that rewrites hyper's bare error heads (see [`ProblemListener`]).
pub struct ProblemIo<I> {
    inner: I,
    /// A rewritten answer not yet all written, and how much of it is.
    pending: Option<(Vec<u8>, usize)>,
    /// After a rewritten answer: on shutdown, what is left of the client's request is read and
    /// dropped (up to [`LINGER_BYTES`], for at most [`LINGER`]) before the socket closes. A socket
    /// closed with unread input sends a reset, and the client's stack may then drop the answer
    /// it had already received (seen under load with a 500 KB head).
    linger: Option<Linger>,
}

struct Linger {
    deadline: std::pin::Pin<Box<tokio::time::Sleep>>,
    read: usize,
    write_shut: bool,
}

/// Most bytes read and dropped after a rewritten answer.
const LINGER_BYTES: usize = 2 << 20;
/// Longest wait for the client to finish sending after a rewritten answer.
const LINGER: std::time::Duration = std::time::Duration::from_secs(1);

impl<I> ProblemIo<I> {
    pub fn new(inner: I) -> Self {
        ProblemIo {
            inner,
            pending: None,
            linger: None,
        }
    }
}

/// The status of a bare error head hyper wrote on its own, if `buf` starts with one.
fn bare_error_status(buf: &[u8]) -> Option<axum::http::StatusCode> {
    let rest = buf
        .strip_prefix(b"HTTP/1.1 ")
        .or_else(|| buf.strip_prefix(b"HTTP/1.0 "))?;
    let code = std::str::from_utf8(rest.get(..3)?)
        .ok()?
        .parse::<u16>()
        .ok()?;
    let status = axum::http::StatusCode::from_u16(code).ok()?;
    if !(status.is_client_error() || status.is_server_error()) {
        return None;
    }
    let end = buf.windows(4).position(|w| w == b"\r\n\r\n")?;
    // Only a whole head, and nothing after it: a bare answer is its head alone.
    if end + 4 != buf.len() {
        return None;
    }
    let head = std::str::from_utf8(&buf[..end]).ok()?.to_ascii_lowercase();
    let mut lines = head.split("\r\n").skip(1);
    let bare = lines.clone().any(|l| l == "content-length: 0")
        && !lines.any(|l| l.starts_with("content-type:"));
    bare.then_some(status)
}

/// The problem answer that replaces hyper's bare one.
fn problem_answer(status: axum::http::StatusCode) -> Vec<u8> {
    use super::error::Problem;
    use axum::http::StatusCode;
    let (kind, detail) = match status {
        StatusCode::URI_TOO_LONG => (
            "uri-too-long",
            format!(
                "the request target is longer than the limit of {} bytes",
                super::MAX_URI_BYTES
            ),
        ),
        StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE => (
            "request-header-fields-too-large",
            "the request head is too large or has too many header fields".to_string(),
        ),
        _ => (
            "bad-request",
            "the request is not valid HTTP/1.1: its request line or a header could not be parsed"
                .to_string(),
        ),
    };
    let title = status.canonical_reason().unwrap_or("Error");
    let body = serde_json::to_vec(&Problem::new(status, kind, title, detail)).unwrap_or_default();
    let mut out = format!(
        "HTTP/1.1 {} {title}\r\nconnection: close\r\ncontent-type: application/problem+json\r\n\
         content-length: {}\r\nx-content-type-options: nosniff\r\ncontent-security-policy: {CSP_API}\r\n\
         cache-control: no-store\r\n\r\n",
        status.as_u16(),
        body.len()
    )
    .into_bytes();
    out.extend_from_slice(&body);
    out
}

impl<I: tokio::io::AsyncWrite + Unpin> ProblemIo<I> {
    /// Writes what is left of a rewritten answer; Ready once it is all out.
    fn poll_pending(
        &mut self,
        cx: &mut std::task::Context<'_>,
    ) -> std::task::Poll<std::io::Result<()>> {
        use std::task::Poll;
        while let Some((bytes, done)) = self.pending.as_mut() {
            if *done >= bytes.len() {
                self.pending = None;
                break;
            }
            match std::pin::Pin::new(&mut self.inner).poll_write(cx, &bytes[*done..]) {
                Poll::Ready(Ok(0)) => {
                    return Poll::Ready(Err(std::io::ErrorKind::WriteZero.into()));
                }
                Poll::Ready(Ok(n)) => *done += n,
                Poll::Ready(Err(e)) => return Poll::Ready(Err(e)),
                Poll::Pending => return Poll::Pending,
            }
        }
        Poll::Ready(Ok(()))
    }

    /// Takes `buf` as written when it is a bare error head, queueing its replacement.
    fn rewrite(&mut self, cx: &mut std::task::Context<'_>, buf: &[u8]) -> Option<usize> {
        let status = bare_error_status(buf)?;
        self.pending = Some((problem_answer(status), 0));
        self.linger = Some(Linger {
            deadline: Box::pin(tokio::time::sleep(LINGER)),
            read: 0,
            write_shut: false,
        });
        // Start writing now; what does not fit goes out on the flush or shutdown that follow.
        if let std::task::Poll::Ready(Err(e)) = self.poll_pending(cx) {
            tracing::debug!(error = %e, "could not write a problem answer");
            self.pending = None;
        }
        Some(buf.len())
    }
}

impl<I: tokio::io::AsyncRead + Unpin> tokio::io::AsyncRead for ProblemIo<I> {
    fn poll_read(
        mut self: std::pin::Pin<&mut Self>,
        cx: &mut std::task::Context<'_>,
        buf: &mut tokio::io::ReadBuf<'_>,
    ) -> std::task::Poll<std::io::Result<()>> {
        std::pin::Pin::new(&mut self.inner).poll_read(cx, buf)
    }
}

impl<I: tokio::io::AsyncRead + tokio::io::AsyncWrite + Unpin> tokio::io::AsyncWrite
    for ProblemIo<I>
{
    fn poll_write(
        mut self: std::pin::Pin<&mut Self>,
        cx: &mut std::task::Context<'_>,
        buf: &[u8],
    ) -> std::task::Poll<std::io::Result<usize>> {
        std::task::ready!(self.poll_pending(cx))?;
        if let Some(n) = self.rewrite(cx, buf) {
            return std::task::Poll::Ready(Ok(n));
        }
        std::pin::Pin::new(&mut self.inner).poll_write(cx, buf)
    }

    fn poll_write_vectored(
        mut self: std::pin::Pin<&mut Self>,
        cx: &mut std::task::Context<'_>,
        bufs: &[std::io::IoSlice<'_>],
    ) -> std::task::Poll<std::io::Result<usize>> {
        std::task::ready!(self.poll_pending(cx))?;
        // hyper queues a head as its own slice, first in the write that carries it.
        if let Some(first) = bufs.iter().find(|b| !b.is_empty())
            && let Some(n) = self.rewrite(cx, first)
        {
            return std::task::Poll::Ready(Ok(n));
        }
        std::pin::Pin::new(&mut self.inner).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }

    fn poll_flush(
        mut self: std::pin::Pin<&mut Self>,
        cx: &mut std::task::Context<'_>,
    ) -> std::task::Poll<std::io::Result<()>> {
        std::task::ready!(self.poll_pending(cx))?;
        std::pin::Pin::new(&mut self.inner).poll_flush(cx)
    }

    fn poll_shutdown(
        mut self: std::pin::Pin<&mut Self>,
        cx: &mut std::task::Context<'_>,
    ) -> std::task::Poll<std::io::Result<()>> {
        use std::task::Poll;
        std::task::ready!(self.poll_pending(cx))?;
        let this = &mut *self;
        let Some(l) = this.linger.as_mut() else {
            return std::pin::Pin::new(&mut this.inner).poll_shutdown(cx);
        };
        if !l.write_shut {
            // The answer and a FIN go out first, so the client can read the whole answer.
            std::task::ready!(std::pin::Pin::new(&mut this.inner).poll_shutdown(cx))?;
            l.write_shut = true;
        }
        let mut scratch = [0u8; 8192];
        loop {
            if l.read >= LINGER_BYTES || l.deadline.as_mut().poll(cx).is_ready() {
                break;
            }
            let mut rb = tokio::io::ReadBuf::new(&mut scratch);
            match std::pin::Pin::new(&mut this.inner).poll_read(cx, &mut rb) {
                Poll::Ready(Ok(())) if rb.filled().is_empty() => break,
                Poll::Ready(Ok(())) => l.read += rb.filled().len(),
                Poll::Ready(Err(_)) => break,
                Poll::Pending => return Poll::Pending,
            }
        }
        this.linger = None;
        Poll::Ready(Ok(()))
    }
}
// ---- end of hyper's own error answers. -----------------------------------------------------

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
    fn cors_origins_parse() {
        assert_eq!(Cors::parse("").unwrap(), Cors::Off);
        assert_eq!(Cors::parse(" , ").unwrap(), Cors::Off);
        assert_eq!(Cors::parse("*").unwrap(), Cors::Any);
        assert_eq!(
            Cors::parse("https://Dash.example:8443/, http://localhost:3000").unwrap(),
            Cors::List(vec![
                "https://dash.example:8443".into(),
                "http://localhost:3000".into()
            ])
        );
        for bad in [
            "dash.example",
            "https://dash.example/path",
            "ftp://x",
            "https://",
            "https://*.example",
            "*,https://a.example",
        ] {
            assert!(Cors::parse(bad).is_err(), "{bad}");
        }
        assert!(Cors::Off.layer().is_none());
        assert!(Cors::Any.layer().is_some());
    }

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

    #[test]
    fn only_hypers_bare_error_heads_are_rewritten() {
        let bare = b"HTTP/1.1 414 URI Too Long\r\nconnection: close\r\ncontent-length: 0\r\ndate: Wed, 16 Dec 2026 09:21:23 GMT\r\n\r\n";
        assert_eq!(
            bare_error_status(bare),
            Some(axum::http::StatusCode::URI_TOO_LONG)
        );
        let ours = b"HTTP/1.1 414 URI Too Long\r\ncontent-type: application/problem+json\r\ncontent-length: 0\r\n\r\n";
        assert_eq!(bare_error_status(ours), None);
        let ok = b"HTTP/1.1 200 OK\r\ncontent-length: 0\r\n\r\n";
        assert_eq!(bare_error_status(ok), None);
        // A head followed by a body is not hyper's bare answer.
        let with_body = b"HTTP/1.1 400 Bad Request\r\ncontent-length: 0\r\n\r\nxx";
        assert_eq!(bare_error_status(with_body), None);
        assert_eq!(bare_error_status(b"{\"status\": 400}"), None);
        let answer =
            String::from_utf8(problem_answer(axum::http::StatusCode::URI_TOO_LONG)).unwrap();
        let (head, body) = answer.split_once("\r\n\r\n").unwrap();
        assert!(head.starts_with("HTTP/1.1 414 URI Too Long\r\n"), "{head}");
        assert!(
            head.contains(&format!("content-length: {}", body.len())),
            "{head}"
        );
        let v: serde_json::Value = serde_json::from_str(body).unwrap();
        assert_eq!(v["status"], 414);
        assert!(v["detail"].as_str().unwrap().contains("limit"));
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
