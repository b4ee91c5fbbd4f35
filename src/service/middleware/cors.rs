//! CORS: off unless origins are configured; then tower-http's `CorsLayer` answers preflights for
//! those exact origins (or `*`), for GET, POST and DELETE, the headers a client sends (content
//! type, key, request id, trace context), and exposes `Location`, `Retry-After`, `x-request-id`
//! and `WWW-Authenticate`.

use super::trace::{TRACEPARENT, X_REQUEST_ID};
use axum::http::{HeaderName, HeaderValue, Method, header};
use std::time::Duration;
use tower_http::cors::{AllowOrigin, CorsLayer};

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

#[cfg(test)]
mod tests {
    use super::*;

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
}
