//! The committed OpenAPI document must be what the code generates.
//! Rewrite it with: `cargo run -- openapi --out openapi/openapi.json`.

#[test]
fn committed_openapi_matches_the_code() {
    let generated = quayplan::service::openapi().to_pretty_json().unwrap() + "\n";
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/openapi/openapi.json");
    let committed = std::fs::read_to_string(path).unwrap_or_default();
    if committed != generated {
        if std::env::var_os("QUAYPLAN_WRITE_OPENAPI").is_some() {
            std::fs::write(path, &generated).unwrap();
            return;
        }
        panic!(
            "openapi/openapi.json is out of date: run `cargo run -- openapi --out openapi/openapi.json`"
        );
    }
    let v: serde_json::Value = serde_json::from_str(&generated).unwrap();
    for p in [
        "/v1/plans",
        "/v1/plans/{id}",
        "/v1/plans/{id}/events",
        "/v1/comparisons",
        "/healthz",
        "/readyz",
        "/metrics",
    ] {
        assert!(v["paths"][p].is_object(), "missing {p}");
    }
}
