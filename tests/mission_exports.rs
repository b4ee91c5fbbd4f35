//! A mission's downloads end to end, on the real server: every sortie's plan exports (from and
//! back to its drone's pad), `fleet.zip` and its manifest, the operational intents (their shape
//! and that they hold every sampled point of every sortie), `start_time` validation, and another
//! tenant's 404.

mod common;
use common::*;
use quayplan::export::fleet::{FleetSortie, Timeline};
use quayplan::geo::GeoOrigin;
use quayplan::math::v3;
use quayplan::pipeline::PlanResult;
use quayplan::scene::quay_crane::DEFAULT_GEO_ORIGIN;
use serde_json::{Value, json};
use std::io::Read;

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

async fn mission(c: &reqwest::Client, s: &Server, body: Value) -> Value {
    let r = post_json(c, &s.url("/v1/missions"), &body).await;
    assert_eq!(r.status(), 202, "{}", r.text().await.unwrap());
    let acc: Value = r.json().await.unwrap();
    let job = poll_final(c, &s.url(acc["links"]["self"].as_str().unwrap())).await;
    assert_eq!(job["status"], "succeeded", "{job}");
    job
}

async fn get(c: &reqwest::Client, url: &str) -> (u16, String, Vec<u8>) {
    let r = c.get(url).send().await.unwrap();
    let status = r.status().as_u16();
    let ct = r
        .headers()
        .get("content-type")
        .map(|h| h.to_str().unwrap().to_string())
        .unwrap_or_default();
    (status, ct, r.bytes().await.unwrap().to_vec())
}

fn origin() -> GeoOrigin {
    DEFAULT_GEO_ORIGIN.on_ellipsoid()
}

/// Unix milliseconds of an RFC 3339 time in UTC.
fn unix_ms(t: &str) -> i64 {
    t.parse::<jiff::Timestamp>().unwrap().as_millisecond()
}

/// The signed area of a ring in (lng, lat) degrees (positive: counter-clockwise).
fn signed_area(v: &[(f64, f64)]) -> f64 {
    (0..v.len())
        .map(|i| {
            let (a, b) = (v[i], v[(i + 1) % v.len()]);
            a.0 * b.1 - b.0 * a.1
        })
        .sum::<f64>()
        / 2.0
}

/// Inside a counter-clockwise convex ring, or on it.
fn inside(v: &[(f64, f64)], p: (f64, f64)) -> bool {
    (0..v.len()).all(|i| {
        let (a, b) = (v[i], v[(i + 1) % v.len()]);
        (b.0 - a.0) * (p.1 - a.1) - (b.1 - a.1) * (p.0 - a.0) >= 0.0
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sorties_export_from_their_pads_and_the_fleet_files_agree_with_the_mission() {
    let s = Server::start(small(1, 8)).await;
    let c = client();
    let start = "2026-12-24T09:00:00+01:00";
    let job = mission(
        &c,
        &s,
        json!({"points": ["L1", "L2", "L3", "L4", "L5", "L6"], "start_time": start,
               "intent_buffer_m": 1.5,
               "fleet": [{"id": "uav-1", "base": "start", "endurance_s": 300, "swap_s": 30},
                         {"id": "uav/2", "base": "end", "endurance_s": 300, "swap_s": 30}]}),
    )
    .await;
    let id = job["id"].as_str().unwrap();
    let r = &job["result"];
    assert_eq!(r["start_time"], "2026-12-24T08:00:00Z");
    assert_eq!(f(&r["intent_buffer_m"]), 1.5);
    let sorties = r["sorties"].as_array().unwrap();
    assert!(!sorties.is_empty());
    let o = origin();

    // Every export of every sortie, each from and back to the drone's pad.
    let mut files: Vec<Vec<(String, Vec<u8>)>> = Vec::new();
    for (k, so) in sorties.iter().enumerate() {
        let base: Vec<f64> = so["base"].as_array().unwrap().iter().map(f).collect();
        let base = v3([base[0], base[1], base[2]]);
        let plan: PlanResult = serde_json::from_value(so["plan"].clone()).unwrap();
        let t_end = plan.trajectory.duration_s();
        assert!((plan.trajectory.position(0.0) - base).norm() < 1e-6);
        assert!((plan.trajectory.position(t_end) - base).norm() < 1e-6);
        let pad = o.to_geodetic(&base);
        let mut mine = Vec::new();
        for n in quayplan::export::ExportName::ALL {
            let (name, ct) = (n.file_name(), n.content_type());
            let url = s.url(&format!("/v1/missions/{id}/sorties/{k}/exports/{name}"));
            let (st, got_ct, bytes) = get(&c, &url).await;
            assert_eq!(st, 200, "{name}: {}", String::from_utf8_lossy(&bytes));
            assert_eq!(got_ct, ct);
            assert!(!bytes.is_empty());
            mine.push((name.to_string(), bytes));
        }
        let plan_file: Value = serde_json::from_slice(&mine[0].1).unwrap();
        let home = plan_file["mission"]["plannedHomePosition"]
            .as_array()
            .unwrap();
        assert!((f(&home[0]) - pad.lat_deg).abs() < 1e-7, "{home:?} {pad:?}");
        assert!((f(&home[1]) - pad.lon_deg).abs() < 1e-7, "{home:?} {pad:?}");
        let items = plan_file["mission"]["items"].as_array().unwrap();
        let land = &items.last().unwrap()["params"];
        assert!((f(&land[4]) - pad.lat_deg).abs() < 1e-7, "{land}");
        assert!((f(&land[5]) - pad.lon_deg).abs() < 1e-7, "{land}");
        files.push(mine);
    }

    // 404s: a sortie out of range, not a number, an unknown name, an unknown mission.
    let n = sorties.len();
    for path in [
        format!("/v1/missions/{id}/sorties/{n}/exports/mission.plan"),
        format!("/v1/missions/{id}/sorties/x/exports/mission.plan"),
        format!("/v1/missions/{id}/sorties/0/exports/mission.exe"),
        "/v1/missions/no-such-job/sorties/0/exports/mission.plan".to_string(),
        "/v1/missions/no-such-job/exports/fleet.zip".to_string(),
        "/v1/missions/no-such-job/exports/intents.json".to_string(),
    ] {
        let (st, ct, _) = get(&c, &s.url(&path)).await;
        assert_eq!(
            (st, ct.as_str()),
            (404, "application/problem+json"),
            "{path}"
        );
    }

    // fleet.zip: the manifest matches the mission, and each file is the sortie's export.
    let (st, ct, zip_bytes) =
        get(&c, &s.url(&format!("/v1/missions/{id}/exports/fleet.zip"))).await;
    assert_eq!((st, ct.as_str()), (200, "application/zip"));
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(zip_bytes)).unwrap();
    let mut read = |name: &str| {
        let mut out = Vec::new();
        zip.by_name(name)
            .unwrap_or_else(|e| panic!("{name}: {e}"))
            .read_to_end(&mut out)
            .unwrap();
        out
    };
    let manifest: Value = serde_json::from_slice(&read("manifest.json")).unwrap();
    assert_eq!(manifest["mission_id"], id);
    assert_eq!(manifest["start_time"], "2026-12-24T08:00:00Z");
    let entries = manifest["sorties"].as_array().unwrap();
    assert_eq!(entries.len(), n);
    let t0 = unix_ms("2026-12-24T08:00:00Z");
    for (k, (e, so)) in entries.iter().zip(sorties).enumerate() {
        assert_eq!(e["sortie"], k);
        assert_eq!(e["drone"], so["drone"]);
        assert_eq!(e["index"], so["index"]);
        assert_eq!(e["depart_s"], so["depart_s"]);
        assert_eq!(e["land_s"], so["land_s"]);
        let dt = unix_ms(e["depart_time"].as_str().unwrap()) - t0;
        assert!(
            (dt as f64 - 1000.0 * f(&so["depart_s"])).abs() <= 0.5,
            "{e}"
        );
        let lt = unix_ms(e["land_time"].as_str().unwrap()) - t0;
        assert!((lt as f64 - 1000.0 * f(&so["land_s"])).abs() <= 0.5, "{e}");
        let paths = e["files"].as_object().unwrap();
        assert_eq!(
            paths.keys().collect::<Vec<_>>(),
            ["mission.plan", "mission.waypoints", "wayline.kmz"]
        );
        for (name, path) in paths {
            let path = path.as_str().unwrap();
            assert!(!path.contains(".."), "{path}");
            assert!(
                path.ends_with(&format!("/sortie-{}/{name}", so["index"])),
                "{path}"
            );
            let want = &files[k].iter().find(|(n, _)| n == name).unwrap().1;
            assert_eq!(&read(path), want, "{path}");
        }
    }
    // The drone id with a slash is a folder of its own name, made safe.
    let folders: Vec<&str> = manifest["drones"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["folder"].as_str().unwrap())
        .collect();
    assert!(folders.iter().all(|f| !f.contains('/')), "{folders:?}");

    // intents.json: the shape of ASTM F3548-21 volumes, and every point of every sortie,
    // sampled at 0.1 s in mission time, inside a volume of its sortie at that time.
    let (st, ct, bytes) = get(
        &c,
        &s.url(&format!("/v1/missions/{id}/exports/intents.json")),
    )
    .await;
    assert_eq!((st, ct.as_str()), (200, "application/json"));
    let doc: Value = serde_json::from_slice(&bytes).unwrap();
    assert_eq!(doc["relative"], false);
    assert_eq!(doc["start_time"], "2026-12-24T08:00:00Z");
    let intents = doc["operational_intents"].as_array().unwrap();
    assert_eq!(intents.len(), n);
    for (k, (it, so)) in intents.iter().zip(sorties).enumerate() {
        assert_eq!(it["sortie"], k);
        assert_eq!(it["drone"], so["drone"]);
        let buffer = f(&it["buffer_m"]);
        assert_eq!(buffer, 1.5);
        struct Vol {
            ring: Vec<(f64, f64)>,
            lo: f64,
            hi: f64,
            t0: i64,
            t1: i64,
        }
        let vols: Vec<Vol> = it["volumes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| {
                let vol = &v["volume"];
                for a in ["altitude_lower", "altitude_upper"] {
                    assert_eq!(vol[a]["reference"], "W84");
                    assert_eq!(vol[a]["units"], "M");
                }
                for t in ["time_start", "time_end"] {
                    assert_eq!(v[t]["format"], "RFC3339");
                    assert!(v[t]["value"].as_str().unwrap().ends_with('Z'));
                }
                let ring: Vec<(f64, f64)> = vol["outline_polygon"]["vertices"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|p| (f(&p["lng"]), f(&p["lat"])))
                    .collect();
                assert!(ring.len() >= 3);
                assert_ne!(
                    ring.first(),
                    ring.last(),
                    "the ring must not repeat its first vertex"
                );
                assert!(signed_area(&ring) > 0.0, "not counter-clockwise");
                let out = Vol {
                    ring,
                    lo: f(&vol["altitude_lower"]["value"]),
                    hi: f(&vol["altitude_upper"]["value"]),
                    t0: unix_ms(v["time_start"]["value"].as_str().unwrap()),
                    t1: unix_ms(v["time_end"]["value"].as_str().unwrap()),
                };
                assert!(out.lo < out.hi && out.t0 < out.t1);
                out
            })
            .collect();
        let plan: PlanResult = serde_json::from_value(so["plan"].clone()).unwrap();
        let points: Vec<String> = serde_json::from_value(so["points"].clone()).unwrap();
        let (depart, land) = (f(&so["depart_s"]), f(&so["land_s"]));
        let timeline = Timeline::of(&FleetSortie {
            drone: "",
            index: 0,
            depart_s: depart,
            land_s: land,
            points: &points,
            plan: &plan,
        });
        let steps = ((land - depart) / 0.1).floor() as usize;
        for i in 0..=steps {
            let t = (i as f64 * 0.1).min(land - depart);
            let p = plan.trajectory.position(timeline.trajectory_time(t));
            let at_ms = t0 as f64 + 1000.0 * (depart + t);
            // The point grown by the buffer: its centre and the ends of the buffer across and up.
            let east = o.to_geodetic(&(p + v3([buffer, 0.0, 0.0])));
            let g = o.to_geodetic(&p);
            let held = vols.iter().any(|v| {
                (v.t0 as f64) <= at_ms
                    && at_ms <= v.t1 as f64
                    && inside(&v.ring, (g.lon_deg, g.lat_deg))
                    && inside(&v.ring, (east.lon_deg, east.lat_deg))
                    && v.lo <= g.alt_m - buffer
                    && g.alt_m + buffer <= v.hi
            });
            assert!(held, "sortie {k} at {t} s: {p} is in none of its volumes");
        }
    }
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn start_time_is_validated_and_without_it_the_intents_are_relative() {
    let s = Server::start(small(1, 8)).await;
    let c = client();
    let fleet = json!([{"id": "uav-1", "base": "start", "endurance_s": 300}]);
    for (bad, ptr) in [
        (json!({"start_time": "tomorrow"}), "/start_time"),
        (json!({"start_time": "2026-12-24T08:00:00"}), "/start_time"),
        (json!({"start_time": "1969-12-31T23:59:59Z"}), "/start_time"),
        (json!({"intent_buffer_m": -1.0}), "/intent_buffer_m"),
    ] {
        let mut body = bad.clone();
        body["fleet"] = fleet.clone();
        let r = post_json(&c, &s.url("/v1/missions"), &body).await;
        assert_eq!(r.status(), 422, "{bad}");
        let p: Value = r.json().await.unwrap();
        assert_eq!(pointers(&p), [ptr], "{p}");
    }
    let job = mission(&c, &s, json!({"points": ["L1"], "fleet": fleet})).await;
    let id = job["id"].as_str().unwrap();
    assert_eq!(job["result"]["start_time"], Value::Null);
    let doc = get_json(
        &c,
        &s.url(&format!("/v1/missions/{id}/exports/intents.json")),
    )
    .await;
    assert_eq!(doc["relative"], true);
    assert_eq!(doc["start_time"], Value::Null);
    let so = &job["result"]["sorties"][0];
    let v = &doc["operational_intents"][0]["volumes"][0];
    // Relative: the Unix epoch plus mission seconds.
    let t0 = unix_ms(v["time_start"]["value"].as_str().unwrap());
    assert!(
        (t0 as f64 - 1000.0 * f(&so["depart_s"])).abs() <= 1.0,
        "{v}"
    );
    assert_eq!(f(&doc["operational_intents"][0]["buffer_m"]), 2.0);
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn another_tenant_gets_404_for_a_missions_exports() {
    use quayplan::service::ServiceConfig;
    use quayplan::service::auth::ApiKeys;
    const A: &str = "alpha-0123456789abcdef";
    const B: &str = "beta-fedcba9876543210";
    let cfg = ServiceConfig {
        api_keys: ApiKeys::parse(Some(&format!("alpha:{A},beta:{B}")), None).unwrap(),
        ..small(1, 8)
    };
    let s = Server::start(cfg).await;
    let c = client();
    let body =
        json!({"points": ["L1"], "fleet": [{"id": "uav-1", "base": "start", "endurance_s": 300}]});
    let r = c
        .post(s.url("/v1/missions"))
        .bearer_auth(A)
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 202);
    let acc: Value = r.json().await.unwrap();
    let url = s.url(acc["links"]["self"].as_str().unwrap());
    for _ in 0..1200 {
        let v: Value = c
            .get(&url)
            .bearer_auth(A)
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if !matches!(v["status"].as_str(), Some("queued" | "running")) {
            assert_eq!(v["status"], "succeeded", "{v}");
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
    for path in [
        "/sorties/0/exports/mission.plan",
        "/exports/fleet.zip",
        "/exports/intents.json",
    ] {
        let own = c
            .get(format!("{url}{path}"))
            .bearer_auth(A)
            .send()
            .await
            .unwrap();
        assert_eq!(own.status(), 200, "{path} for its tenant");
        let other = c
            .get(format!("{url}{path}"))
            .bearer_auth(B)
            .send()
            .await
            .unwrap();
        assert_eq!(other.status(), 404, "{path} for another tenant");
    }
    s.shutdown().await.unwrap();
}
