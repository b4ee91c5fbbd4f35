//! Reading a JSON request body: 415 for a wrong type, 413 past the limit, 400 with line and column
//! for broken JSON, 422 with a JSON pointer for JSON of the wrong shape (unknown fields included).

use super::error::{ApiError, FieldProblem};
use axum::body::Body;
use axum::http::{HeaderMap, header};
use serde::de::DeserializeOwned;

/// Whether the request declares a JSON body.
pub fn is_json(headers: &HeaderMap) -> bool {
    let Some(ct) = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
    else {
        return false;
    };
    let mime = ct
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    mime == "application/json" || (mime.starts_with("application/") && mime.ends_with("+json"))
}

/// Reads at most `limit` bytes of body.
pub async fn read_limited(body: Body, limit: usize) -> Result<axum::body::Bytes, ApiError> {
    axum::body::to_bytes(body, limit).await.map_err(|e| {
        // to_bytes reports the length limit through the error's source chain.
        let mut src: Option<&(dyn std::error::Error + 'static)> = Some(&e);
        while let Some(s) = src {
            if s.is::<http_body_util::LengthLimitError>() {
                return ApiError::TooLarge { limit };
            }
            src = s.source();
        }
        ApiError::MalformedJson {
            line: 0,
            column: 0,
            message: "could not read the body".into(),
        }
    })
}

/// serde_path_to_error's path as an RFC 6901 pointer.
fn pointer_of(path: &serde_path_to_error::Path) -> String {
    use serde_path_to_error::Segment;
    let mut p = String::new();
    for seg in path.iter() {
        match seg {
            Segment::Seq { index } => p.push_str(&format!("/{index}")),
            Segment::Map { key } => {
                p.push_str(&format!("/{}", key.replace('~', "~0").replace('/', "~1")))
            }
            Segment::Enum { .. } | Segment::Unknown => {}
        }
    }
    p
}

/// Deserializes `value` into T, naming the offending field.
pub fn from_value<T: DeserializeOwned>(value: &serde_json::Value) -> Result<T, FieldProblem> {
    serde_path_to_error::deserialize::<_, T>(value).map_err(|e| {
        let mut pointer = pointer_of(e.path());
        let message = e.inner().to_string();
        // For an unknown field serde stops at the parent; name the field itself.
        if let Some(rest) = message.strip_prefix("unknown field `")
            && let Some(name) = rest.split('`').next()
            && !pointer.ends_with(&format!("/{name}"))
        {
            pointer = format!("{pointer}/{name}");
        }
        FieldProblem { pointer, message }
    })
}

/// Parses bytes as JSON (400 on syntax) and then as T (422 naming the field).
pub fn parse<T: DeserializeOwned>(
    bytes: &[u8],
    refine: impl Fn(&serde_json::Value, FieldProblem) -> FieldProblem,
) -> Result<T, ApiError> {
    let value: serde_json::Value =
        serde_json::from_slice(bytes).map_err(|e| ApiError::MalformedJson {
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })?;
    from_value(&value).map_err(|p| ApiError::Validation(vec![refine(&value, p)]))
}

/// Untagged enums ("scene": "default" | {...}) fail with a vague message at the enum's pointer;
/// re-parse that part as the object form to name the real field inside it.
pub fn refine_scene(value: &serde_json::Value, p: FieldProblem) -> FieldProblem {
    if p.pointer == "/scene"
        && let Some(scene) = value.get("scene")
        && scene.is_object()
        && let Err(inner) = from_value::<crate::scene::Scene>(scene)
    {
        return FieldProblem {
            pointer: format!("/scene{}", inner.pointer),
            message: inner.message,
        };
    }
    if let Some(rest) = p.pointer.strip_prefix("/waypoints/")
        && !rest.contains('/')
    {
        return FieldProblem {
            pointer: p.pointer,
            message: "a waypoint is a vulnerable-point id (string) or [x, y, z] in metres".into(),
        };
    }
    p
}
