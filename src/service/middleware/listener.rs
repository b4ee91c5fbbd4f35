//! hyper's own error answers, as problems. hyper answers some requests before any handler can:
//! a request target over 65,534 bytes (414), a head over its buffer or with too many headers
//! (431), a request line or header it cannot parse (400). Those answers have no body; the listener
//! here wraps each connection's socket and replaces such a bare head with the same status and a
//! problem+json body. How it tells them apart: docs/service.md.

use super::problems::MAX_URI_BYTES;
use super::security::CSP_API;
use crate::service::error::Problem;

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
    /// it had already received.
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
    use axum::http::StatusCode;
    let (kind, detail) = match status {
        StatusCode::URI_TOO_LONG => (
            "uri-too-long",
            format!(
                "the request target is longer than the limit of {} bytes",
                MAX_URI_BYTES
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
