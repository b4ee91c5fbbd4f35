//! The operator's page over HTTP: its assets (three.js vendored, no CDN), the defaults its form
//! shows and the histogram's bins switch. (The weight budget, under 1 MB gzip -9, is measured and
//! asserted by .ci/browser.sh with gzip itself.)

mod common;

use common::{Server, client, get_json, get_text, poll_final, post_json, small};

const PAGE_ASSETS: [&str; 7] = [
    "/",
    "/app.js",
    "/view3d.js",
    "/style.css",
    "/vendor/three/three.module.min.js",
    "/vendor/three/three.core.min.js",
    "/vendor/three/OrbitControls.js",
];

#[tokio::test]
async fn the_page_and_three_js_are_served_from_the_binary() {
    let s = Server::start(small(1, 4)).await;
    let c = client();
    for path in PAGE_ASSETS {
        let r = c.get(s.url(path)).send().await.unwrap();
        assert_eq!(r.status(), 200, "{path}");
        let ct = r.headers()["content-type"].to_str().unwrap().to_string();
        let body = r.bytes().await.unwrap();
        if path.ends_with(".js") {
            assert!(ct.starts_with("text/javascript"), "{path}: {ct}");
        }
        assert!(!body.is_empty(), "{path}");
    }
    // The page loads three from this server only, by path (the CSP allows no inline import map).
    let html = get_text(&c, &s.url("/")).await;
    assert!(!html.contains("importmap"));
    assert!(html.contains(r#"src="view3d.js""#));
    let view = c.get(s.url("/view3d.js")).send().await.unwrap();
    let view = view.text().await.unwrap();
    assert!(view.contains(r#"from "/vendor/three/three.module.min.js""#));
    let module = c
        .get(s.url("/vendor/three/three.module.min.js"))
        .send()
        .await
        .unwrap();
    let module = module.text().await.unwrap();
    assert!(
        module.contains(r#"from"./three.core.min.js""#),
        "the module build imports its core"
    );
    let lic = c.get(s.url("/vendor/three/LICENSE")).send().await.unwrap();
    assert!(lic.text().await.unwrap().contains("MIT License"));
    // Anything else under /vendor/three/ is a 404 problem, not a file of the disk.
    for bad in ["three.js", "..%2FCargo.toml", "README.md"] {
        let r = c
            .get(s.url(&format!("/vendor/three/{bad}")))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 404, "{bad}");
        assert_eq!(
            r.headers()["content-type"],
            "application/problem+json",
            "{bad}"
        );
    }
    s.shutdown().await.unwrap();
}

#[tokio::test]
async fn defaults_are_what_a_plan_without_params_gets() {
    let s = Server::start(small(1, 4)).await;
    let c = client();
    let d = get_json(&c, &s.url("/v1/defaults")).await;
    assert_eq!(d["method"], "quayplan");
    assert_eq!(d["trials"], 5);
    assert_eq!(d["max_trials"], 20);
    assert!(d["crane"]["standoff_m"].as_f64().unwrap() > 0.0);
    for m in ["quayplan", "corridor", "uqp"] {
        assert!(d["methods"][m]["vmax_mps"].as_f64().unwrap() > 0.0, "{m}");
    }
    // A plan that leaves everything out reports exactly these parameters.
    let r = post_json(
        &c,
        &s.url("/v1/plans"),
        &serde_json::json!({"scene": "default", "method": "uqp"}),
    )
    .await;
    assert_eq!(r.status(), 202);
    let id = r.json::<serde_json::Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    let job = poll_final(&c, &s.url(&format!("/v1/plans/{id}"))).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    assert_eq!(job["result"]["params"], d["methods"]["uqp"]);
    // The histogram in both binnings; a bad `bins` is a 422 naming it.
    let plot = |q: &str| s.url(&format!("/v1/plans/{id}/plots/histogram.svg{q}"));
    let fit = c.get(plot("")).send().await.unwrap();
    assert_eq!(fit.status(), 200);
    assert!(
        fit.text()
            .await
            .unwrap()
            .contains("fitted to the largest deviation")
    );
    let edges = c.get(plot("?bins=edges")).send().await.unwrap();
    assert_eq!(edges.status(), 200);
    assert!(edges.text().await.unwrap().contains("0–5 m"));
    let bad = c.get(plot("?bins=tiny")).send().await.unwrap();
    assert_eq!(bad.status(), 422);
    let p: serde_json::Value = bad.json().await.unwrap();
    assert_eq!(common::pointers(&p), vec!["/bins"]);
    s.shutdown().await.unwrap();
}
