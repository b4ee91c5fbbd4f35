//! The geographic exports end to end: the real server's `GET /v1/plans/{id}/exports/{name}`
//! (200 with media types and file names, 404 for unknown names, 409 without an origin), geodetic
//! waypoints in requests (422 without an origin), and the mission legs of a real plan of the
//! default crane staying within `export_tolerance_m` of its trajectory.

mod common;
use common::*;
use quayplan::export::mission::max_leg_deviation;
use quayplan::export::{ExportInput, ExportName};
use quayplan::math::{Vec3, v3};
use quayplan::request::PlanRequest;
use serde_json::{Value, json};

/// The Scene schema's example: one leg and a stay, no geo_origin.
fn small_scene() -> Value {
    json!({
        "name": "one leg and a stay",
        "obstacles": [
            {"type": "box", "name": "leg", "center": [0.0, 0.0, 20.0], "half_extents": [1.0, 1.0, 20.0], "yaw_deg": 0.0},
            {"type": "capsule", "name": "stay", "a": [0.0, 0.0, 40.0], "b": [30.0, 0.0, 20.0], "radius": 0.4}
        ],
        "vulnerable_points": [
            {"id": "L1", "position": [1.0, 0.0, 10.0], "normal": [1.0, 0.0, 0.0], "standoff_m": 4.0},
            {"id": "L2", "position": [1.0, 0.0, 30.0], "normal": [1.0, 0.0, 0.0], "standoff_m": 4.0}
        ],
        "start": [10.0, -10.0, 0.0],
        "end": [10.0, 10.0, 0.0],
        "volume": {"min": [-20.0, -30.0, 0.0], "max": [50.0, 30.0, 60.0]},
        "safety_margin_m": 1.0
    })
}

async fn plan(c: &reqwest::Client, s: &Server, body: &Value) -> String {
    let r = post_json(c, &s.url("/v1/plans?wait=60"), body).await;
    assert_eq!(r.status(), 200);
    let job: Value = r.json().await.unwrap();
    assert_eq!(job["status"], "succeeded", "{job}");
    job["id"].as_str().unwrap().to_string()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn exports_are_served_with_media_types_and_file_names() {
    let s = Server::start(small(2, 8)).await;
    let c = client();
    let id = plan(
        &c,
        &s,
        &json!({"scene": "default", "method": "uqp", "params": {"seed": 2}}),
    )
    .await;
    for name in ExportName::ALL {
        let r = c
            .get(s.url(&format!("/v1/plans/{id}/exports/{}", name.file_name())))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200, "{}", name.file_name());
        let h = r.headers();
        assert_eq!(h["content-type"], name.content_type());
        assert_eq!(
            h["content-disposition"].to_str().unwrap(),
            format!("attachment; filename=\"{}\"", name.file_name())
        );
        let body = r.bytes().await.unwrap();
        match name {
            ExportName::MissionPlan | ExportName::RouteGeojson => {
                let v: Value = serde_json::from_slice(&body).unwrap();
                assert!(v.is_object());
            }
            ExportName::MissionWaypoints => assert!(body.starts_with(b"QGC WPL 110\n")),
            ExportName::WaylineKmz => assert!(body.starts_with(b"PK\x03\x04")),
            ExportName::RouteKml => assert!(body.starts_with(b"<?xml")),
            ExportName::SetpointsCsv => assert!(body.starts_with(b"t_s,lat_deg,lon_deg,alt_m")),
        }
    }
    // Unknown names are 404 problems.
    let r = c
        .get(s.url(&format!("/v1/plans/{id}/exports/mission.exe")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    assert_eq!(r.headers()["content-type"], "application/problem+json");
    // Unknown jobs too.
    let r = c
        .get(s.url("/v1/plans/nope/exports/mission.plan"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_an_origin_exports_are_409_and_geodetic_waypoints_422() {
    let s = Server::start(small(2, 8)).await;
    let c = client();
    let id = plan(&c, &s, &json!({"scene": small_scene(), "method": "uqp"})).await;
    let r = c
        .get(s.url(&format!("/v1/plans/{id}/exports/mission.plan")))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 409);
    assert_eq!(r.headers()["content-type"], "application/problem+json");
    let p: Value = r.json().await.unwrap();
    assert!(p["detail"].as_str().unwrap().contains("geo_origin"), "{p}");

    // A geodetic waypoint needs an origin.
    let body = json!({
        "scene": small_scene(),
        "waypoints": ["start", {"lat_deg": 30.6, "lon_deg": 122.0, "alt_m": 30.0}, "end"],
    });
    let r = post_json(&c, &s.url("/v1/plans"), &body).await;
    assert_eq!(r.status(), 422);
    let p: Value = r.json().await.unwrap();
    assert_eq!(pointers(&p), ["/waypoints/1"]);
    assert!(
        p["errors"][0]["message"]
            .as_str()
            .unwrap()
            .contains("geo_origin")
    );

    // An out-of-range origin is named.
    let mut scene = small_scene();
    scene["geo_origin"] =
        json!({"lat_deg": 95.0, "lon_deg": 0.0, "alt_m": 0.0, "y_bearing_deg": 0.0});
    let r = post_json(&c, &s.url("/v1/plans"), &json!({"scene": scene})).await;
    assert_eq!(r.status(), 422);
    let p: Value = r.json().await.unwrap();
    assert_eq!(pointers(&p), ["/scene/geo_origin/lat_deg"]);
    s.shutdown().await.unwrap();
}

#[test]
fn geodetic_waypoints_land_where_their_local_twins_do() {
    let scene = quayplan::scene::quay_crane::default_scene();
    let o = scene.geo_origin.unwrap();
    let mid = Vec3::new(135.0, 95.0, 10.0);
    let g = o.to_geodetic(&mid);
    let geo: PlanRequest = serde_json::from_value(json!({
        "method": "uqp",
        "waypoints": ["start", {"lat_deg": g.lat_deg, "lon_deg": g.lon_deg, "alt_m": g.alt_m}, "end"],
    }))
    .unwrap();
    let local: PlanRequest = serde_json::from_value(json!({
        "method": "uqp",
        "waypoints": ["start", [mid.x, mid.y, mid.z], "end"],
    }))
    .unwrap();
    let a = quayplan::pipeline::prepare(&geo).unwrap();
    let b = quayplan::pipeline::prepare(&local).unwrap();
    assert!((a.mission[1].1 - b.mission[1].1).norm() < 1e-6);
}

#[test]
fn mission_legs_of_the_default_crane_stay_within_the_tolerance() {
    let req: PlanRequest =
        serde_json::from_value(json!({"scene": "default", "params": {"seed": 7, "dwell": ["L5"]}}))
            .unwrap();
    let cancel = quayplan::cancel::Cancel::new();
    let prepared = quayplan::pipeline::prepare(&req).unwrap();
    let result = quayplan::pipeline::run(&prepared, &|_, _| {}, &cancel).unwrap();
    let input = ExportInput::new(&result, &prepared.scene).unwrap();
    let m = &input.mission;
    assert_eq!(m.tolerance_m, 0.2);
    // At the selection's samples (which include every setpoint's time) within the tolerance,
    // and at 10 ms within the tolerance plus a centimetre.
    assert!(max_leg_deviation(m, &m.samples) <= m.tolerance_m + 1e-9);
    let dense: Vec<(f64, Vec3)> = result
        .trajectory
        .sample(0.01)
        .into_iter()
        .map(|s| (s.t, s.state.pos))
        .collect();
    let worst = max_leg_deviation(m, &dense);
    assert!(worst <= m.tolerance_m + 0.01, "{worst}");
    // The take-off: straight up over the pad to params.takeoff_height_m. The trajectory leaves the
    // pad half a metre above the quay to pass the crane's seaside leg, so the mission comes back
    // down the pad's column to it (a straight leg to where it reaches 2.5 m would cross that leg).
    use quayplan::export::mission::{COLUMN_SPEED_MPS, VertexKind};
    let (v0, v1, v2) = (&m.vertices[0], &m.vertices[1], &m.vertices[2]);
    assert_eq!(v1.kind, VertexKind::TakeoffTop);
    assert_eq!(
        (v1.position.x, v1.position.y),
        (v0.position.x, v0.position.y)
    );
    let climb = v1.position.z - v0.position.z;
    assert!(
        (climb - result.params.takeoff_height_m).abs() < 1e-9,
        "{climb}"
    );
    let across = (v2.position.x - v0.position.x).hypot(v2.position.y - v0.position.y);
    assert!(across <= m.tolerance_m + 1e-9 && v2.position.z < v1.position.z);
    assert_eq!(v2.speed_in_mps, COLUMN_SPEED_MPS);
    quayplan::export::input::check_takeoff(&result, &prepared.scene, m).unwrap();
    // Every one of the 40 points is inspected once, at its place, and the ROI is the structure.
    let inspections: Vec<_> = m
        .vertices
        .iter()
        .filter_map(|v| match &v.kind {
            quayplan::export::mission::VertexKind::Inspection { id, target, hold_s } => {
                Some((id.clone(), v.position, *target, *hold_s))
            }
            _ => None,
        })
        .collect();
    assert_eq!(inspections.len(), 40);
    for (id, pos, target, hold) in &inspections {
        let vp = prepared
            .scene
            .vulnerable_points
            .iter()
            .find(|v| &v.id == id)
            .unwrap();
        // Where the trajectory is closest to the point: within the inspection tolerance of it
        // (`fastest` rounds corners, inspection points included, by up to that much).
        let d = (pos - vp.inspection_point()).norm();
        assert!(d <= result.params.inspection_tolerance_m, "{id}: {d}");
        assert!((target - v3(vp.position)).norm() < 1e-9);
        assert_eq!(*hold > 0.0, id == "L5");
    }
    // A simplification: far fewer waypoints than samples.
    eprintln!(
        "default crane: {} mission vertices for {} samples over {:.1} s, worst leg deviation {:.3} m at 10 ms",
        m.vertices.len(),
        m.samples.len(),
        result.trajectory.duration_s(),
        worst
    );
    assert!(m.vertices.len() * 4 < m.samples.len());
}

#[test]
fn plan_export_dir_writes_every_export() {
    let dir = std::env::temp_dir().join(format!("quayplan-exports-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_quayplan"))
        .args(["plan", "--method", "uqp", "--export", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for name in ExportName::ALL {
        let bytes = std::fs::read(dir.join(name.file_name())).unwrap();
        assert!(bytes.len() > 100, "{}", name.file_name());
    }
    let plan: Value =
        serde_json::from_slice(&std::fs::read(dir.join("mission.plan")).unwrap()).unwrap();
    assert_eq!(plan["fileType"], "Plan");
    let _ = std::fs::remove_dir_all(&dir);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn geo_origin_is_only_an_object_and_the_effective_tolerance_is_reported() {
    let s = Server::start(small(2, 8)).await;
    let c = client();
    for bad in [
        json!([9.95, 53.5, 40.0, 37.0]),
        json!("53.5,9.95"),
        json!({"lat_deg": 53.5, "lon_deg": 9.95, "alt_m": 40.0, "y_bearing_deg": 37.0, "datum": "msl"}),
    ] {
        let mut scene = small_scene();
        scene["geo_origin"] = bad.clone();
        let r = post_json(&c, &s.url("/v1/plans"), &json!({"scene": scene})).await;
        assert_eq!(r.status(), 422, "{bad}");
        let p: Value = r.json().await.unwrap();
        let ptr = pointers(&p);
        assert!(
            ptr.iter().all(|q| q.starts_with("/scene/geo_origin")) && !ptr.is_empty(),
            "{bad}: {p}"
        );
    }
    let r = post_json(
        &c,
        &s.url("/v1/plans"),
        &json!({"scene": "default", "params": {"takeoff_height_m": 0.5}}),
    )
    .await;
    assert_eq!(r.status(), 422);
    let p: Value = r.json().await.unwrap();
    assert_eq!(pointers(&p), ["/params/takeoff_height_m"]);
    // 0.5 m asked, the corridor is 0.4 m wide: 0.4 m is what the exports use and report.
    let mut scene = small_scene();
    scene["geo_origin"] = json!({"lat_deg": 53.5, "lon_deg": 9.95, "alt_m": 5.0, "y_bearing_deg": 37.0, "alt_ref": "msl"});
    let id = plan(
        &c,
        &s,
        &json!({"scene": scene, "method": "quayplan", "params": {"export_tolerance_m": 0.5, "corridor_width_m": 0.4}}),
    )
    .await;
    let job: Value = c
        .get(s.url(&format!("/v1/plans/{id}")))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(
        job["result"]["params"]["export_tolerance_m"], 0.4,
        "{}",
        job["result"]["params"]
    );
    // Mean sea level in, mean sea level out: the pad is 5 m above the origin's sea level plus
    // its own local height (start z = 0), and the wayline's ellipsoidal heights add the geoid.
    let wpl = c
        .get(s.url(&format!("/v1/plans/{id}/exports/mission.waypoints")))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let home: Vec<f64> = wpl
        .lines()
        .nth(1)
        .unwrap()
        .split('\t')
        .map(|x| x.parse().unwrap())
        .collect();
    assert!((home[10] - 5.0).abs() < 0.01, "{}", home[10]);
    let n = quayplan::geoid::undulation_m(53.5, 9.95);
    assert!((39.0..41.0).contains(&n), "{n}");
    let geojson: Value = c
        .get(s.url(&format!("/v1/plans/{id}/exports/route.geojson")))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let pad = &geojson["features"][1]["geometry"]["coordinates"][0];
    assert!((pad[2].as_f64().unwrap() - (5.0 + n)).abs() < 0.01, "{pad}");
    s.shutdown().await.unwrap();
}
