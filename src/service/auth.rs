//! Optional API-key authentication for `/v1/*` (and `/metrics` on the main listener).
//!
//! Keys come from `QUAYPLAN_API_KEYS` (comma-separated) and/or `--api-keys-file` (one key per
//! line, `#` comments), each `key`, `tenant:key` or `tenant:key:reader` ([`super::tenant`]).
//! With no key configured the service is open. With keys, a
//! request to `/v1/*` must carry one as `Authorization: Bearer <key>` or `X-API-Key: <key>`:
//! none or a malformed one answers 401 with `WWW-Authenticate: Bearer realm="quayplan"`, a key
//! that is not configured answers 403. The comparison runs in time that depends only on the
//! length of the presented key, never on how much of it matches a configured one.
//! The probes, the page and its assets, `/openapi.json` and `/docs` stay open.

use super::error::{Problem, problem_response};
use super::tenant::{Caller, Role, fingerprint, valid_tenant};
use axum::extract::{Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::middleware::Next;
use axum::response::Response;
use std::sync::Arc;

/// Shortest key accepted in the configuration (a guessable key is no lock).
pub const MIN_KEY_LEN: usize = 16;
/// Longest key accepted, in configuration and in requests.
pub const MAX_KEY_LEN: usize = 256;
/// The realm named in `WWW-Authenticate`.
pub const REALM: &str = "quayplan";

/// One configured key: its secret, the tenant it belongs to and what it may do.
#[derive(Clone)]
struct KeyEntry {
    key: Vec<u8>,
    caller: Caller,
}

/// The configured keys. Empty: authentication is off.
#[derive(Clone, Default)]
pub struct ApiKeys {
    keys: Arc<Vec<KeyEntry>>,
}

impl std::fmt::Debug for ApiKeys {
    // Never print a key, not even in a debug dump of the configuration.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ApiKeys({} configured)", self.keys.len())
    }
}

/// Why a configured key was refused at start-up.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyError {
    #[error(
        "API key #{index} ({source_name}) is {len} characters; use {MIN_KEY_LEN} to {MAX_KEY_LEN}"
    )]
    Length {
        index: usize,
        source_name: String,
        len: usize,
    },
    #[error(
        "API key #{index} ({source_name}) holds a character outside visible ASCII (letters, digits and -._~+/=)"
    )]
    Charset { index: usize, source_name: String },
    #[error(
        "API key #{index} ({source_name}) is not `key`, `tenant:key` or `tenant:key:reader` (a tenant is 1 to 64 letters, digits, - or _; the role is reader or writer)"
    )]
    Syntax { index: usize, source_name: String },
}

/// Splits a configured entry into its tenant, key and role: `key` (the key's own tenant,
/// `key-` and 12 hex digits of its fingerprint), `tenant:key`, `tenant:key:reader|writer`.
fn split_entry(entry: &str) -> Option<(String, &str, Role)> {
    let parts: Vec<&str> = entry.split(':').collect();
    let (tenant, key, role) = match parts.as_slice() {
        [key] => {
            return Some((
                format!("key-{}", &fingerprint(key.as_bytes())[..12]),
                key,
                Role::Writer,
            ));
        }
        [tenant, key] => (*tenant, *key, Role::Writer),
        [tenant, key, "reader"] => (*tenant, *key, Role::Reader),
        [tenant, key, "writer"] => (*tenant, *key, Role::Writer),
        _ => return None,
    };
    valid_tenant(tenant).then(|| (tenant.to_string(), key, role))
}

fn key_char_ok(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b"-._~+/=:".contains(&b)
}

impl ApiKeys {
    /// Keys from the environment variable's value (comma-separated) and a key file's text (one per
    /// line, blank lines and `#` comments skipped). Duplicates are kept once.
    pub fn parse(env: Option<&str>, file: Option<(&str, &str)>) -> Result<ApiKeys, KeyError> {
        let mut out: Vec<KeyEntry> = Vec::new();
        let mut add = |raw: &str, source_name: &str| -> Result<(), KeyError> {
            let entry = raw.trim();
            if entry.is_empty() {
                return Ok(());
            }
            let index = out.len() + 1;
            let Some((tenant, k, role)) = split_entry(entry) else {
                return Err(KeyError::Syntax {
                    index,
                    source_name: source_name.to_string(),
                });
            };
            if !(MIN_KEY_LEN..=MAX_KEY_LEN).contains(&k.len()) {
                return Err(KeyError::Length {
                    index,
                    source_name: source_name.to_string(),
                    len: k.len(),
                });
            }
            if !k.bytes().all(key_char_ok) {
                return Err(KeyError::Charset {
                    index,
                    source_name: source_name.to_string(),
                });
            }
            if !out.iter().any(|o| o.key == k.as_bytes()) {
                out.push(KeyEntry {
                    key: k.as_bytes().to_vec(),
                    caller: Caller { tenant, role },
                });
            }
            Ok(())
        };
        if let Some(env) = env {
            for k in env.split(',') {
                add(k, "QUAYPLAN_API_KEYS")?;
            }
        }
        if let Some((name, text)) = file {
            for line in text.lines() {
                let line = line.trim();
                if line.starts_with('#') {
                    continue;
                }
                add(line, name)?;
            }
        }
        Ok(ApiKeys {
            keys: Arc::new(out),
        })
    }

    /// From a list of keys (tests, embedding).
    pub fn from_keys<S: AsRef<str>>(keys: &[S]) -> Result<ApiKeys, KeyError> {
        let joined: Vec<&str> = keys.iter().map(AsRef::as_ref).collect();
        ApiKeys::parse(Some(&joined.join(",")), None)
    }

    pub fn enabled(&self) -> bool {
        !self.keys.is_empty()
    }

    pub fn len(&self) -> usize {
        self.keys.len()
    }

    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// How many tenants have a key that may queue jobs (a writer key).
    pub fn writing_tenants(&self) -> usize {
        let mut t: Vec<&str> = self
            .keys
            .iter()
            .filter(|k| k.caller.role == Role::Writer)
            .map(|k| k.caller.tenant.as_str())
            .collect();
        t.sort_unstable();
        t.dedup();
        t.len()
    }

    /// The 1-based index of the configured key equal to `presented`, if any. Every configured key
    /// is compared, each in time that depends on `presented.len()` only.
    pub fn find(&self, presented: &[u8]) -> Option<usize> {
        let mut found = 0usize;
        for (i, k) in self.keys.iter().enumerate() {
            let eq = ct_eq(presented, &k.key);
            // Branch-free select: keeps the first match without an early exit.
            let take = (eq & (found == 0)) as usize;
            found |= take.wrapping_neg() & (i + 1);
        }
        (found != 0).then_some(found)
    }

    /// The tenant and role of the key [`ApiKeys::find`] answered.
    pub fn caller(&self, index: usize) -> Option<&Caller> {
        self.keys.get(index.checked_sub(1)?).map(|e| &e.caller)
    }
}

/// Equality of `a` (attacker-controlled) and `b` (secret) in time that depends on `a.len()` only:
/// every byte of `a` is visited, and a length mismatch is folded into the same accumulator.
pub fn ct_eq(a: &[u8], b: &[u8]) -> bool {
    if b.is_empty() {
        return false;
    }
    let mut diff = (a.len() ^ b.len()) as u64;
    for (i, &x) in a.iter().enumerate() {
        let y = b[i % b.len()];
        diff |= u64::from(std::hint::black_box(x ^ y));
    }
    std::hint::black_box(diff) == 0
}

/// What a request presented.
#[derive(Debug, PartialEq, Eq)]
pub enum Credential<'a> {
    None,
    Malformed(&'static str),
    Key(&'a [u8]),
}

/// Reads `Authorization: Bearer <key>` or `X-API-Key: <key>` (both present: they must agree).
pub fn credential(headers: &HeaderMap) -> Credential<'_> {
    let mut auth = headers.get_all(header::AUTHORIZATION).iter();
    let mut xkey = headers.get_all("x-api-key").iter();
    let (a, a2) = (auth.next(), auth.next());
    let (x, x2) = (xkey.next(), xkey.next());
    if a2.is_some() || x2.is_some() {
        return Credential::Malformed("send one credential, not several");
    }
    let bearer = match a {
        None => None,
        Some(v) => {
            let v = v.as_bytes();
            // RFC 7235: the scheme is case-insensitive, then one or more spaces.
            if v.len() < 7 || !v[..6].eq_ignore_ascii_case(b"bearer") || v[6] != b' ' {
                return Credential::Malformed("the Authorization scheme must be Bearer");
            }
            Some(trim_spaces(&v[7..]))
        }
    };
    let header_key = x.map(|v| trim_spaces(v.as_bytes()));
    let key = match (bearer, header_key) {
        (None, None) => return Credential::None,
        (Some(k), None) | (None, Some(k)) => k,
        (Some(a), Some(b)) if a == b => a,
        (Some(_), Some(_)) => {
            return Credential::Malformed("Authorization and X-API-Key carry different keys");
        }
    };
    if key.is_empty() {
        return Credential::Malformed("the key is empty");
    }
    if key.len() > MAX_KEY_LEN || !key.iter().copied().all(key_char_ok) {
        return Credential::Malformed("the key is not a well-formed token");
    }
    Credential::Key(key)
}

fn trim_spaces(v: &[u8]) -> &[u8] {
    let start = v.iter().position(|&b| b != b' ').unwrap_or(v.len());
    let end = v.iter().rposition(|&b| b != b' ').map_or(start, |e| e + 1);
    &v[start..end.max(start)]
}

/// Which paths need a key when keys are configured.
pub fn is_protected(path: &str) -> bool {
    path == "/v1" || path.starts_with("/v1/") || path == "/metrics"
}

/// What the gate needs: the keys, and whether `/metrics` lives on its own listener.
#[derive(Clone, Debug, Default)]
pub struct Gate {
    pub keys: ApiKeys,
    /// `/metrics` is served on `--metrics-addr`; the main listener answers 404 for it.
    pub metrics_elsewhere: bool,
}

pub fn unauthorized(detail: &str) -> Response {
    let p = Problem::new(
        StatusCode::UNAUTHORIZED,
        "unauthorized",
        "Authentication required",
        format!("{detail}; send an API key as Authorization: Bearer <key> or X-API-Key: <key>"),
    );
    let mut r = problem_response(&p);
    r.headers_mut().insert(
        header::WWW_AUTHENTICATE,
        HeaderValue::from_static("Bearer realm=\"quayplan\""),
    );
    r
}

pub fn forbidden() -> Response {
    problem_response(&Problem::new(
        StatusCode::FORBIDDEN,
        "forbidden",
        "The API key is not accepted",
        "the key is not one of this service's keys",
    ))
}

/// A reader key tried to submit or cancel.
pub fn read_only() -> Response {
    problem_response(&Problem::new(
        StatusCode::FORBIDDEN,
        "read-only-key",
        "The API key may only read",
        "this key has the reader role: it may GET its tenant's jobs but not POST or DELETE",
    ))
}

/// The middleware: lets a request through, or answers 401/403/404 before any handler runs (so
/// no body is read for an unauthenticated client).
pub async fn gate(State(gate): State<Arc<Gate>>, mut req: Request, next: Next) -> Response {
    let path = req.uri().path();
    if gate.metrics_elsewhere && path == "/metrics" {
        return problem_response(&Problem::new(
            StatusCode::NOT_FOUND,
            "not-found",
            "Not found",
            "no such endpoint",
        ));
    }
    if gate.keys.enabled() && is_protected(path) {
        match credential(req.headers()) {
            Credential::None => return unauthorized("no credentials"),
            Credential::Malformed(why) => return unauthorized(why),
            Credential::Key(k) => match gate.keys.find(k) {
                None => {
                    tracing::warn!(path, "request with an unknown API key");
                    return forbidden();
                }
                Some(index) => {
                    tracing::Span::current().record("client", index);
                    let Some(caller) = gate.keys.caller(index).cloned() else {
                        return forbidden();
                    };
                    let writes = !matches!(
                        *req.method(),
                        axum::http::Method::GET
                            | axum::http::Method::HEAD
                            | axum::http::Method::OPTIONS
                    );
                    if caller.role == Role::Reader && writes {
                        return read_only();
                    }
                    req.extensions_mut().insert(caller);
                }
            },
        };
    }
    next.run(req).await
}

/// Names of the two security schemes in the OpenAPI document.
pub const SCHEME_BEARER: &str = "bearer";
pub const SCHEME_HEADER: &str = "apiKey";

/// Adds the security schemes, and to every protected operation the optional security
/// requirement and its 401/403 answers. Optional, because the same document describes a server
/// with or without keys: `{}` is one of the alternatives.
pub fn document(api: &mut utoipa::openapi::OpenApi) {
    use utoipa::openapi::security::{
        ApiKey, ApiKeyValue, HttpAuthScheme, HttpBuilder, SecurityRequirement, SecurityScheme,
    };
    use utoipa::openapi::{ContentBuilder, Ref, ResponseBuilder, header::HeaderBuilder};
    let comps = api.components.get_or_insert_with(Default::default);
    comps.add_security_scheme(
        SCHEME_BEARER,
        SecurityScheme::Http(
            HttpBuilder::new()
                .scheme(HttpAuthScheme::Bearer)
                .description(Some(
                    "An API key as a bearer token. Required on /v1/* (and /metrics) only when the \
                     server is configured with keys (QUAYPLAN_API_KEYS or --api-keys-file).",
                ))
                .build(),
        ),
    );
    comps.add_security_scheme(
        SCHEME_HEADER,
        SecurityScheme::ApiKey(ApiKey::Header(ApiKeyValue::with_description(
            "X-API-Key",
            "The same API key in a header of its own (either scheme will do).",
        ))),
    );
    let security = vec![
        SecurityRequirement::new(SCHEME_BEARER, Vec::<String>::new()),
        SecurityRequirement::new(SCHEME_HEADER, Vec::<String>::new()),
        SecurityRequirement::default(),
    ];
    let problem = || {
        ContentBuilder::new()
            .schema(Some(Ref::from_schema_name("Problem")))
            .build()
    };
    let r401 = ResponseBuilder::new()
        .description("No or malformed credentials (only when the server has API keys)")
        .content("application/problem+json", problem())
        .header(
            "WWW-Authenticate",
            HeaderBuilder::new()
                .schema(Some(utoipa::openapi::schema::Object::with_type(
                    utoipa::openapi::schema::Type::String,
                )))
                .description(Some("Bearer realm=\"quayplan\""))
                .build(),
        )
        .build();
    let r403 = ResponseBuilder::new()
        .description("The API key is not one of the server's keys, or (on POST and DELETE) has the reader role")
        .content("application/problem+json", problem())
        .build();
    // Named once in components.responses; every protected operation refers to them.
    comps.responses.insert("Unauthorized".into(), r401.into());
    comps.responses.insert("Forbidden".into(), r403.into());
    let r401 = || Ref::new("#/components/responses/Unauthorized");
    let r403 = || Ref::new("#/components/responses/Forbidden");
    for (path, item) in api.paths.paths.iter_mut() {
        if !is_protected(path) {
            continue;
        }
        for op in [
            item.get.as_mut(),
            item.post.as_mut(),
            item.put.as_mut(),
            item.delete.as_mut(),
            item.patch.as_mut(),
        ]
        .into_iter()
        .flatten()
        {
            op.security = Some(security.clone());
            op.responses
                .responses
                .entry("401".into())
                .or_insert_with(|| r401().into());
            op.responses
                .responses
                .entry("403".into())
                .or_insert_with(|| r403().into());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn h(pairs: &[(&str, &str)]) -> HeaderMap {
        let mut m = HeaderMap::new();
        for (k, v) in pairs {
            m.append(
                axum::http::HeaderName::from_bytes(k.as_bytes()).unwrap(),
                HeaderValue::from_str(v).unwrap(),
            );
        }
        m
    }

    const K1: &str = "k1-0123456789abcdef";
    const K2: &str = "k2-fedcba9876543210";

    #[test]
    fn tenants_that_may_queue_are_counted_once() {
        let k = ApiKeys::parse(
            Some(&format!("a:{K1},a:{K2},b:k3-aaaaaaaaaaaaaaaa:reader")),
            None,
        )
        .unwrap();
        assert_eq!(k.writing_tenants(), 1, "b only reads");
        let k = ApiKeys::parse(Some(&format!("a:{K1},b:{K2}")), None).unwrap();
        assert_eq!(k.writing_tenants(), 2);
        assert_eq!(ApiKeys::default().writing_tenants(), 0);
    }

    #[test]
    fn keys_parse_from_env_and_file_and_refuse_weak_ones() {
        let k = ApiKeys::parse(
            Some(&format!(" {K1} ,,{K2}")),
            Some((
                "keys.txt",
                &format!("# team a\n\n{K2}\n  k3-aaaaaaaaaaaaaaaa  \n"),
            )),
        )
        .unwrap();
        assert_eq!(k.len(), 3);
        assert_eq!(k.find(K1.as_bytes()), Some(1));
        assert_eq!(k.find(K2.as_bytes()), Some(2));
        assert_eq!(k.find(b"k3-aaaaaaaaaaaaaaaa"), Some(3));
        assert_eq!(k.find(b"k3-aaaaaaaaaaaaaaab"), None);
        assert!(!ApiKeys::parse(None, None).unwrap().enabled());
        assert!(!ApiKeys::parse(Some(" , "), None).unwrap().enabled());
        assert!(matches!(
            ApiKeys::parse(Some("short"), None),
            Err(KeyError::Length { len: 5, .. })
        ));
        assert!(matches!(
            ApiKeys::parse(None, Some(("f", "0123456789abcdef\"x"))),
            Err(KeyError::Charset { .. })
        ));
        // The debug form never shows a key.
        assert!(!format!("{k:?}").contains("k1-"));
    }

    #[test]
    fn ct_eq_is_equality() {
        assert!(ct_eq(b"abcdefgh", b"abcdefgh"));
        assert!(!ct_eq(b"abcdefgh", b"abcdefgi"));
        assert!(!ct_eq(b"abcdefg", b"abcdefgh"));
        assert!(!ct_eq(b"abcdefghabcdefgh", b"abcdefgh"));
        assert!(!ct_eq(b"", b"abcdefgh"));
        assert!(!ct_eq(b"", b""));
    }

    #[test]
    fn credentials_from_either_header() {
        assert_eq!(credential(&h(&[])), Credential::None);
        assert_eq!(
            credential(&h(&[("authorization", &format!("Bearer {K1}"))])),
            Credential::Key(K1.as_bytes())
        );
        assert_eq!(
            credential(&h(&[("authorization", &format!("bearer   {K1} "))])),
            Credential::Key(K1.as_bytes())
        );
        assert_eq!(
            credential(&h(&[("x-api-key", K1)])),
            Credential::Key(K1.as_bytes())
        );
        assert_eq!(
            credential(&h(&[
                ("x-api-key", K1),
                ("authorization", &format!("Bearer {K1}"))
            ])),
            Credential::Key(K1.as_bytes())
        );
        for bad in [
            vec![("authorization", "Basic dXNlcjpwYXNz")],
            vec![("authorization", "Bearer")],
            vec![("authorization", "Bearer    ")],
            vec![("authorization", "Bearer a\"b")],
            vec![
                ("x-api-key", K1),
                ("authorization", "Bearer k9-0000000000000000"),
            ],
            vec![("x-api-key", K1), ("x-api-key", K2)],
        ] {
            assert!(
                matches!(credential(&h(&bad)), Credential::Malformed(_)),
                "{bad:?}"
            );
        }
        let long = "a".repeat(MAX_KEY_LEN + 1);
        assert!(matches!(
            credential(&h(&[("x-api-key", &long)])),
            Credential::Malformed(_)
        ));
    }

    #[test]
    fn only_the_api_and_metrics_are_protected() {
        for p in ["/v1/plans", "/v1/plans/x/events", "/v1", "/metrics"] {
            assert!(is_protected(p), "{p}");
        }
        for p in [
            "/healthz",
            "/readyz",
            "/",
            "/app.js",
            "/auth.js",
            "/docs/",
            "/openapi.json",
            "/v10",
        ] {
            assert!(!is_protected(p), "{p}");
        }
    }
}
