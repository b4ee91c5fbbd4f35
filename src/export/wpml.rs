//! `wayline.kmz`: a DJI WPML wayline for DJI Pilot 2 and FlightHub 2. A KMZ is a zip holding
//! `wpmz/template.kml` (the editable template) and `wpmz/waylines.wpml` (what the aircraft
//! executes), both KML documents with the `wpml:` namespace of DJI's WPML specification.
//!
//! The wayline is the mission's vertices between take-off and landing (the aircraft takes off to
//! the first one and lands at the last, `finishAction` autoLand). Per waypoint: `waypointSpeed`,
//! the trajectory's mean speed on the leg from it to the next one (DJI's definition), the heading
//! from the plan's yaw (degrees from true north in [-180, 180]), and a gimbal pitch toward the next
//! vulnerable point; at each inspected point the aircraft stops, points the gimbal as the plan's
//! capture states (pitch, and yaw when the payload yaws on its own; never clamped), hovers when
//! the plan dwells there, and takes one photo (file suffix: the point's id). Template heights are
//! relative to the take-off point; the executable file uses heights above the WGS84 ellipsoid
//! (`executeHeightMode` WGS84). Sources and figures: docs/exports.md.

use super::error::ExportError;
use super::input::ExportInput;
use super::mission::{Vertex, VertexKind};
use super::xml::{self, Xml};
use crate::geo::signed_deg;
use crate::math::Vec3;
use std::io::{self, Write};

/// The WPML namespace.
pub const WPML_NS: &str = "http://www.dji.com/wpmz/1.0.2";
/// DJI's enumeration values of the declared aircraft and payload (Matrice 30, its camera).
const DRONE_ENUM: &str = "67";
const DRONE_SUB_ENUM: &str = "0";
const PAYLOAD_ENUM: &str = "52";
/// DJI's `takeOffSecurityHeight` range, metres.
const TAKEOFF_SECURITY_HEIGHT_M: (f64, f64) = (1.2, 1500.0);

/// The wayline's vertices: the mission without its take-off point and landing point.
fn wayline<'a>(input: &'a ExportInput<'_>) -> Vec<&'a Vertex> {
    let v = &input.mission.vertices;
    if v.len() <= 3 {
        return v.iter().collect();
    }
    v[1..v.len() - 1].iter().collect()
}

/// Gimbal pitch from `from` toward `to`, degrees (negative looks down). Not clamped: a pitch the
/// payload cannot reach is the capture's `in_gimbal_range: false`, never a silent change here.
fn pitch_deg(from: &Vec3, to: &Vec3) -> f64 {
    let d = to - from;
    d.z.atan2(d.x.hypot(d.y)).to_degrees()
}

struct Point {
    lon: f64,
    lat: f64,
    ellipsoid_h: f64,
    relative_h: f64,
    speed: f64,
    heading: f64,
    pitch: f64,
    /// The gimbal's compass heading, degrees in [-180, 180], when the payload yaws on its own.
    gimbal_heading: Option<f64>,
    /// (id, hold seconds) at an inspected point.
    inspection: Option<(String, f64)>,
}

fn points(input: &ExportInput<'_>) -> Vec<Point> {
    let o = &input.origin;
    let home_h = o.to_geodetic(&input.mission.vertices[0].position).alt_m;
    let way = wayline(input);
    // The target each vertex looks toward: the next inspected point's vulnerable point.
    let mut next_target: Vec<Option<Vec3>> = vec![None; way.len()];
    let mut t: Option<Vec3> = None;
    for k in (0..way.len()).rev() {
        if let VertexKind::Inspection { target, .. } = &way[k].kind {
            t = Some(*target);
        }
        next_target[k] = t;
    }
    // The payload yaws on its own when any capture turns it from the airframe.
    let gimbal_yaws = input
        .result
        .captures
        .iter()
        .any(|c| c.gimbal_yaw_deg != 0.0);
    way.iter()
        .enumerate()
        .zip(next_target)
        .map(|((k, v), target)| {
            let g = o.to_geodetic(&v.position);
            // The leg from this waypoint to the next; the last one keeps the leg into it.
            let leg = way.get(k + 1).map_or(v.speed_in_mps, |n| n.speed_in_mps);
            let capture = match &v.kind {
                VertexKind::Inspection { id, .. } => input.capture(id, v.t_s),
                _ => None,
            };
            let heading = o.heading_at_deg(&v.position, v.yaw_rad);
            Point {
                lon: g.lon_deg,
                lat: g.lat_deg,
                ellipsoid_h: g.alt_m,
                relative_h: g.alt_m - home_h,
                speed: leg.max(super::mission::MIN_SPEED_MPS),
                heading: signed_deg(heading),
                pitch: capture.map_or_else(
                    || target.map_or(0.0, |t| pitch_deg(&v.position, &t)),
                    |c| c.gimbal_pitch_deg,
                ),
                gimbal_heading: capture
                    .filter(|_| gimbal_yaws)
                    .map(|c| signed_deg(heading - c.gimbal_yaw_deg)),
                inspection: match &v.kind {
                    VertexKind::Inspection { id, hold_s, .. } => Some((id.clone(), *hold_s)),
                    _ => None,
                },
            }
        })
        .collect()
}

fn mission_config(w: &mut Xml, input: &ExportInput<'_>, first: &Point) -> io::Result<()> {
    w.create_element("wpml:missionConfig")
        .write_inner_content(|w| {
            xml::text(w, "wpml:flyToWaylineMode", "safely")?;
            xml::text(w, "wpml:finishAction", "autoLand")?;
            xml::text(w, "wpml:exitOnRCLost", "executeLostAction")?;
            xml::text(w, "wpml:executeRCLostAction", "hover")?;
            // The height DJI climbs to over the pad before flying to the first waypoint.
            let (lo, hi) = TAKEOFF_SECURITY_HEIGHT_M;
            let h = input
                .mission
                .takeoff_height_m
                .max(first.relative_h)
                .clamp(lo, hi);
            xml::text(w, "wpml:takeOffSecurityHeight", &xml::num(h, 3))?;
            let v = input.result.params.vmax_mps.clamp(1.0, 15.0);
            xml::text(w, "wpml:globalTransitionalSpeed", &xml::num(v, 3))?;
            w.create_element("wpml:droneInfo")
                .write_inner_content(|w| {
                    xml::text(w, "wpml:droneEnumValue", DRONE_ENUM)?;
                    xml::text(w, "wpml:droneSubEnumValue", DRONE_SUB_ENUM)
                })?;
            w.create_element("wpml:payloadInfo")
                .write_inner_content(|w| {
                    xml::text(w, "wpml:payloadEnumValue", PAYLOAD_ENUM)?;
                    xml::text(w, "wpml:payloadPositionIndex", "0")
                })?;
            Ok(())
        })?;
    Ok(())
}

fn heading_param(w: &mut Xml, heading: f64) -> io::Result<()> {
    w.create_element("wpml:waypointHeadingParam")
        .write_inner_content(|w| {
            xml::text(w, "wpml:waypointHeadingMode", "smoothTransition")?;
            xml::text(w, "wpml:waypointHeadingAngle", &xml::num(heading, 3))?;
            xml::text(w, "wpml:waypointPoiPoint", "0.000000,0.000000,0.000000")?;
            xml::text(w, "wpml:waypointHeadingPathMode", "followBadArc")
        })?;
    Ok(())
}

fn turn_param(w: &mut Xml, stop: bool) -> io::Result<()> {
    w.create_element("wpml:waypointTurnParam")
        .write_inner_content(|w| {
            let mode = if stop {
                "toPointAndStopWithDiscontinuityCurvature"
            } else {
                "toPointAndPassWithContinuityCurvature"
            };
            xml::text(w, "wpml:waypointTurnMode", mode)?;
            xml::text(w, "wpml:waypointTurnDampingDist", "0")
        })?;
    xml::text(w, "wpml:useStraightLine", if stop { "1" } else { "0" })
}

fn action(w: &mut Xml, id: usize, func: &str, params: &[(&str, String)]) -> io::Result<()> {
    w.create_element("wpml:action").write_inner_content(|w| {
        xml::text(w, "wpml:actionId", &id.to_string())?;
        xml::text(w, "wpml:actionActuatorFunc", func)?;
        w.create_element("wpml:actionActuatorFuncParam")
            .write_inner_content(|w| {
                for (k, v) in params {
                    xml::text(w, k, v)?;
                }
                Ok(())
            })?;
        Ok(())
    })?;
    Ok(())
}

/// At every waypoint: point the gimbal; at an inspected point also hover (when dwelling) and shoot.
fn action_group(w: &mut Xml, index: usize, p: &Point) -> io::Result<()> {
    w.create_element("wpml:actionGroup")
        .write_inner_content(|w| {
            let i = index.to_string();
            xml::text(w, "wpml:actionGroupId", &i)?;
            xml::text(w, "wpml:actionGroupStartIndex", &i)?;
            xml::text(w, "wpml:actionGroupEndIndex", &i)?;
            xml::text(w, "wpml:actionGroupMode", "sequence")?;
            w.create_element("wpml:actionTrigger")
                .write_inner_content(|w| xml::text(w, "wpml:actionTriggerType", "reachPoint"))?;
            let z = || "0".to_string();
            let (yaw_on, yaw) = p.gimbal_heading.map_or(("0", 0.0), |h| ("1", h));
            action(
                w,
                0,
                "gimbalRotate",
                &[
                    ("wpml:gimbalHeadingYawBase", "north".into()),
                    ("wpml:gimbalRotateMode", "absoluteAngle".into()),
                    ("wpml:gimbalPitchRotateEnable", "1".into()),
                    ("wpml:gimbalPitchRotateAngle", xml::num(p.pitch, 2)),
                    ("wpml:gimbalRollRotateEnable", z()),
                    ("wpml:gimbalRollRotateAngle", z()),
                    ("wpml:gimbalYawRotateEnable", yaw_on.into()),
                    ("wpml:gimbalYawRotateAngle", xml::num(yaw, 2)),
                    ("wpml:gimbalRotateTimeEnable", z()),
                    ("wpml:gimbalRotateTime", z()),
                    ("wpml:payloadPositionIndex", z()),
                ],
            )?;
            if let Some((id, hold_s)) = &p.inspection {
                let mut next = 1;
                if *hold_s > 0.0 {
                    action(
                        w,
                        next,
                        "hover",
                        &[("wpml:hoverTime", xml::num(*hold_s, 3))],
                    )?;
                    next += 1;
                }
                action(
                    w,
                    next,
                    "takePhoto",
                    &[
                        ("wpml:payloadPositionIndex", z()),
                        ("wpml:fileSuffix", id.clone()),
                        ("wpml:useGlobalPayloadLensIndex", "1".into()),
                    ],
                )?;
            }
            Ok(())
        })?;
    Ok(())
}

fn kml_root(w: &mut Xml, body: impl FnOnce(&mut Xml) -> io::Result<()>) -> io::Result<()> {
    w.create_element("kml")
        .with_attribute(("xmlns", "http://www.opengis.net/kml/2.2"))
        .with_attribute(("xmlns:wpml", WPML_NS))
        .write_inner_content(|w| {
            w.create_element("Document").write_inner_content(body)?;
            Ok(())
        })?;
    Ok(())
}

fn template_kml(input: &ExportInput<'_>, pts: &[Point]) -> io::Result<Vec<u8>> {
    let mut w = xml::document()?;
    kml_root(&mut w, |w| {
        xml::text(w, "wpml:author", "quayplan")?;
        // Fixed times keep the file deterministic (same plan, same bytes).
        xml::text(w, "wpml:createTime", "0")?;
        xml::text(w, "wpml:updateTime", "0")?;
        mission_config(w, input, &pts[0])?;
        w.create_element("Folder").write_inner_content(|w| {
            xml::text(w, "wpml:templateType", "waypoint")?;
            xml::text(w, "wpml:templateId", "0")?;
            w.create_element("wpml:waylineCoordinateSysParam")
                .write_inner_content(|w| {
                    xml::text(w, "wpml:coordinateMode", "WGS84")?;
                    xml::text(w, "wpml:heightMode", "relativeToStartPoint")
                })?;
            let v = input.result.params.vmax_mps.clamp(1.0, 15.0);
            xml::text(w, "wpml:autoFlightSpeed", &xml::num(v, 3))?;
            xml::text(w, "wpml:globalHeight", &xml::num(pts[0].relative_h, 3))?;
            xml::text(w, "wpml:caliFlightEnable", "0")?;
            xml::text(w, "wpml:gimbalPitchMode", "usePointSetting")?;
            w.create_element("wpml:globalWaypointHeadingParam")
                .write_inner_content(|w| {
                    xml::text(w, "wpml:waypointHeadingMode", "smoothTransition")?;
                    xml::text(w, "wpml:waypointHeadingAngle", "0")?;
                    xml::text(w, "wpml:waypointPoiPoint", "0.000000,0.000000,0.000000")?;
                    xml::text(w, "wpml:waypointHeadingPathMode", "followBadArc")
                })?;
            xml::text(
                w,
                "wpml:globalWaypointTurnMode",
                "toPointAndStopWithDiscontinuityCurvature",
            )?;
            xml::text(w, "wpml:globalUseStraightLine", "1")?;
            for (k, p) in pts.iter().enumerate() {
                w.create_element("Placemark").write_inner_content(|w| {
                    point_and_index(w, k, p)?;
                    xml::text(w, "wpml:ellipsoidHeight", &xml::num(p.ellipsoid_h, 6))?;
                    xml::text(w, "wpml:height", &xml::num(p.relative_h, 6))?;
                    xml::text(w, "wpml:useGlobalHeight", "0")?;
                    xml::text(w, "wpml:useGlobalSpeed", "0")?;
                    xml::text(w, "wpml:waypointSpeed", &xml::num(p.speed, 3))?;
                    xml::text(w, "wpml:useGlobalHeadingParam", "0")?;
                    heading_param(w, p.heading)?;
                    xml::text(w, "wpml:useGlobalTurnParam", "0")?;
                    turn_param(w, p.inspection.is_some() || k + 1 == pts.len())?;
                    xml::text(w, "wpml:gimbalPitchAngle", &xml::num(p.pitch, 2))?;
                    action_group(w, k, p)
                })?;
            }
            Ok(())
        })?;
        Ok(())
    })?;
    Ok(w.into_inner())
}

/// The start of every waypoint Placemark in both files: its position and its index.
fn point_and_index(w: &mut Xml, k: usize, p: &Point) -> io::Result<()> {
    w.create_element("Point").write_inner_content(|w| {
        xml::text(
            w,
            "coordinates",
            &format!("{},{}", xml::num(p.lon, 10), xml::num(p.lat, 10)),
        )
    })?;
    xml::text(w, "wpml:index", &k.to_string())
}

fn waylines_wpml(input: &ExportInput<'_>, pts: &[Point]) -> io::Result<Vec<u8>> {
    let way = wayline(input);
    let length: f64 = way
        .windows(2)
        .map(|w| (w[1].position - w[0].position).norm())
        .sum();
    let duration = way.last().map_or(0.0, |l| l.t_s) - way.first().map_or(0.0, |f| f.t_s);
    let mut w = xml::document()?;
    kml_root(&mut w, |w| {
        mission_config(w, input, &pts[0])?;
        w.create_element("Folder").write_inner_content(|w| {
            xml::text(w, "wpml:templateId", "0")?;
            xml::text(w, "wpml:executeHeightMode", "WGS84")?;
            xml::text(w, "wpml:waylineId", "0")?;
            xml::text(w, "wpml:distance", &xml::num(length, 3))?;
            xml::text(w, "wpml:duration", &xml::num(duration, 3))?;
            let v = input.result.params.vmax_mps.clamp(1.0, 15.0);
            xml::text(w, "wpml:autoFlightSpeed", &xml::num(v, 3))?;
            for (k, p) in pts.iter().enumerate() {
                w.create_element("Placemark").write_inner_content(|w| {
                    point_and_index(w, k, p)?;
                    xml::text(w, "wpml:executeHeight", &xml::num(p.ellipsoid_h, 6))?;
                    xml::text(w, "wpml:waypointSpeed", &xml::num(p.speed, 3))?;
                    heading_param(w, p.heading)?;
                    turn_param(w, p.inspection.is_some() || k + 1 == pts.len())?;
                    action_group(w, k, p)
                })?;
            }
            Ok(())
        })?;
        Ok(())
    })?;
    Ok(w.into_inner())
}

/// The KMZ archive.
pub fn kmz(input: &ExportInput<'_>) -> Result<Vec<u8>, ExportError> {
    let err = |e: &dyn std::fmt::Display| ExportError::write("wayline.kmz", e);
    if input.mission.vertices.is_empty() {
        return Err(ExportError::Empty);
    }
    let pts = points(input);
    use super::limits::{DJI_MAX_WAYPOINTS, check};
    check(
        "wayline.kmz",
        pts.len(),
        "waypoints",
        DJI_MAX_WAYPOINTS,
        "a DJI wayline",
    )?;
    let template = template_kml(input, &pts).map_err(|e| err(&e))?;
    let waylines = waylines_wpml(input, &pts).map_err(|e| err(&e))?;
    let mut zip = zip::ZipWriter::new(io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .last_modified_time(zip::DateTime::default());
    for (name, bytes) in [
        ("wpmz/template.kml", &template),
        ("wpmz/waylines.wpml", &waylines),
    ] {
        zip.start_file(name, opts).map_err(|e| err(&e))?;
        zip.write_all(bytes).map_err(|e| err(&e))?;
    }
    Ok(zip.finish().map_err(|e| err(&e))?.into_inner())
}

#[cfg(test)]
mod tests {
    use super::super::testing;
    use super::super::xml::read::texts;
    use super::*;
    use crate::geo::Geodetic;
    use std::io::Read;

    fn unzip(bytes: &[u8]) -> Vec<(String, Vec<u8>)> {
        let mut a = zip::ZipArchive::new(io::Cursor::new(bytes)).unwrap();
        (0..a.len())
            .map(|i| {
                let mut f = a.by_index(i).unwrap();
                let mut b = Vec::new();
                f.read_to_end(&mut b).unwrap();
                (f.name().unwrap().to_string(), b)
            })
            .collect()
    }

    fn values<'a>(t: &'a [(String, String)], suffix: &str) -> Vec<&'a str> {
        t.iter()
            .filter(|(p, _)| p.ends_with(suffix))
            .map(|(_, v)| v.as_str())
            .collect()
    }

    #[test]
    fn the_kmz_unpacks_to_well_formed_template_and_waylines() {
        let (plan, scene) = (testing::plan(), testing::scene());
        let input = ExportInput::new(&plan, &scene).unwrap();
        let files = unzip(&kmz(&input).unwrap());
        let names: Vec<&str> = files.iter().map(|f| f.0.as_str()).collect();
        assert_eq!(names, ["wpmz/template.kml", "wpmz/waylines.wpml"]);
        let way = wayline(&input);
        let inspected = crate::export::inspected_points(&plan);
        for (name, bytes) in &files {
            let t = texts(bytes);
            let coords = values(&t, "Placemark/Point/coordinates");
            assert_eq!(coords.len(), way.len(), "{name}");
            let heights = if name.ends_with(".wpml") {
                values(&t, "Placemark/wpml:executeHeight")
            } else {
                values(&t, "Placemark/wpml:ellipsoidHeight")
            };
            for ((c, h), v) in coords.iter().zip(&heights).zip(&way) {
                let ll: Vec<f64> = c.split(',').map(|x| x.parse().unwrap()).collect();
                let back = input.origin.to_local(&Geodetic {
                    lon_deg: ll[0],
                    lat_deg: ll[1],
                    alt_m: h.parse().unwrap(),
                });
                assert!((back - v.position).norm() < 1e-3, "{name}: {back}");
            }
            let photos = values(&t, "wpml:actionActuatorFunc")
                .into_iter()
                .filter(|f| *f == "takePhoto")
                .count();
            assert_eq!(photos, inspected.len());
            assert_eq!(
                values(&t, "wpml:fileSuffix"),
                inspected.iter().map(|p| p.0.as_str()).collect::<Vec<_>>()
            );
            assert_eq!(values(&t, "wpml:hoverTime"), ["2"]);
            for h in values(&t, "wpml:waypointHeadingAngle") {
                let h: f64 = h.parse().unwrap();
                assert!((-180.0..=180.0).contains(&h));
            }
        }
        // At an inspected point the gimbal looks at the vulnerable point.
        let pts = points(&input);
        for p in pts.iter().filter(|p| p.inspection.is_some()) {
            let (id, _) = p.inspection.as_ref().unwrap();
            let vp = scene
                .vulnerable_points
                .iter()
                .find(|v| &v.id == id)
                .unwrap();
            let v = way
                .iter()
                .find(|v| matches!(&v.kind, VertexKind::Inspection { id: i, .. } if *i == *id))
                .unwrap();
            let want = pitch_deg(&v.position, &crate::math::v3(vp.position));
            assert_eq!(p.pitch, want);
        }
        // Deterministic bytes.
        assert_eq!(kmz(&input).unwrap(), kmz(&input).unwrap());
    }

    #[test]
    fn leg_speeds_are_per_leg_and_the_gimbal_writes_the_capture_unclamped() {
        let mut plan = testing::plan_with_captures();
        // A target under a beam: the capture states +84 degrees (outside a +30 payload).
        plan.captures[0].gimbal_pitch_deg = 84.0;
        plan.captures[0].in_gimbal_range = false;
        let scene = testing::scene();
        let input = ExportInput::new(&plan, &scene).unwrap();
        let way = wayline(&input);
        let pts = points(&input);
        // waypointSpeed k: the trajectory's mean speed from waypoint k to waypoint k + 1.
        for k in 0..pts.len() - 1 {
            let (a, b) = (way[k], way[k + 1]);
            let s: Vec<_> = input
                .mission
                .samples
                .iter()
                .filter(|(t, _)| *t >= a.t_s && *t <= b.t_s)
                .collect();
            let arc: f64 = s.windows(2).map(|w| (w[1].1 - w[0].1).norm()).sum();
            let want = if b.t_s > a.t_s {
                arc / (b.t_s - a.t_s)
            } else {
                pts[k].speed
            };
            assert!(
                (pts[k].speed - want.max(0.1)).abs() < 0.05,
                "{k}: {} vs {want}",
                pts[k].speed
            );
        }
        // The first leg: down the take-off column (the fixture leaves the pad lower than the
        // take-off height) at the column speed, not a crawl.
        assert!(
            pts[0].speed >= crate::export::mission::COLUMN_SPEED_MPS,
            "the first leg is not a crawl: {}",
            pts[0].speed
        );
        let files = unzip(&kmz(&input).unwrap());
        let t = texts(&files[1].1);
        let pitches: Vec<f64> = values(&t, "wpml:gimbalPitchRotateAngle")
            .iter()
            .map(|v| v.parse().unwrap())
            .collect();
        assert!(pitches.contains(&84.0), "{pitches:?}");
        // The others centre their target, recomputed from the waypoint and the target.
        for (p, v) in pts.iter().zip(&way) {
            let Some((id, _)) = &p.inspection else {
                continue;
            };
            let c = plan.captures.iter().find(|c| &c.id == id).unwrap();
            if c.gimbal_pitch_deg == 84.0 {
                continue;
            }
            let want = pitch_deg(&v.position, &crate::math::v3(c.target));
            assert!((p.pitch - want).abs() < 1.0);
        }
        // No payload yaw without captures that turn it; with them, the gimbal's compass heading.
        assert!(
            values(&t, "wpml:gimbalYawRotateEnable")
                .iter()
                .all(|v| *v == "0")
        );
        plan.captures = crate::fixtures::captures(&plan, &scene, true);
        assert!(plan.captures.iter().any(|c| c.gimbal_yaw_deg.abs() > 1.0));
        let input = ExportInput::new(&plan, &scene).unwrap();
        for (p, v) in points(&input).iter().zip(wayline(&input)) {
            let Some((id, _)) = &p.inspection else {
                continue;
            };
            let c = plan.captures.iter().find(|c| &c.id == id).unwrap();
            let d = crate::math::v3(c.target) - v.position;
            let want = input.origin.direction_heading_deg(&d).unwrap();
            let got = p.gimbal_heading.unwrap();
            assert!(signed_deg(got - want).abs() < 0.5, "{got} vs {want}");
        }
    }
}
