//! The parametric ship-to-shore (STS) quay crane and the built-in default scene.
//!
//! Frame (the paper's Figure 3): x runs across the quay from the water to the land, y along the
//! quay (the direction the crane travels on its rails), z up from the deck. Several cranes on one
//! quay stand side by side along y (see [`quay`]). With the defaults the crane is 132 m long,
//! 22 m wide and 70 m high, and has 20 vulnerable points per frame (L1..L20, R1..R20), flown in
//! the expert order start, L1..L20, R20..R1, end.
//! The structure, member by member, and the points' order: docs/scene.md.

use super::validate::FieldError;
use super::{FlightVolume, Obstacle, Scene, VulnerablePoint};
use serde::{Deserialize, Serialize};

/// The parameters of one ship-to-shore quay crane. Every length is in metres.
///
/// The OpenAPI schema of this type is built from [`QUAY_CRANE_FIELDS`] (see `super::schema`), the
/// table [`QuayCraneParams::check`] enforces, so the document and the validation cannot disagree.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QuayCraneParams {
    /// x of the seaside rail (the seaside legs stand on it).
    pub rail_x_m: f64,
    /// Distance from the seaside to the landside rail (along +x).
    pub rail_gauge_m: f64,
    /// y of the crane's centre plane (between the two frames).
    pub center_y_m: f64,
    /// Width across the outer faces of the two frames (along y).
    pub width_m: f64,
    /// From the seaside rail to the boom tip (along -x, over the water).
    pub outreach_m: f64,
    /// From the landside rail to the girder's landside end (along +x).
    pub backreach_m: f64,
    /// Height of the boom and girder centre line.
    pub boom_height_m: f64,
    /// Height of the top of the apex (the crane's highest point).
    pub apex_height_m: f64,
    /// Height of the sill beams' centre line.
    pub sill_height_m: f64,
    /// Thickness of the frame members (legs, beams, boom, girder) across the frame.
    pub member_m: f64,
    /// Depth (along z) of the boom and girder.
    pub girder_depth_m: f64,
    /// Where the trolley is parked, measured landward from the seaside rail.
    pub trolley_offset_m: f64,
    /// Inspection distance from the structure along each point's normal.
    pub standoff_m: f64,
    /// The scene's safety margin.
    pub safety_margin_m: f64,
    /// Free space around the crane's bounding box in the flight volume (not below the deck).
    pub volume_padding_m: f64,
}

/// One field of [`QuayCraneParams`]: its name, inclusive range and description (the default is
/// appended from `QuayCraneParams::default()` in the schema).
pub struct CraneField {
    pub name: &'static str,
    pub min: f64,
    pub max: f64,
    pub description: &'static str,
}

const fn field(name: &'static str, min: f64, max: f64, description: &'static str) -> CraneField {
    CraneField {
        name,
        min,
        max,
        description,
    }
}

/// Every field's range, in declaration order. The bounds keep every coordinate of the built scene
/// finite (no response holds a non-finite number) and contain the defaults; the couplings between
/// fields (`width_m` >= 4 `member_m`, the apex 10 m above the girder, ...) are listed in the
/// schema's description and checked by [`QuayCraneParams::check`].
pub const QUAY_CRANE_FIELDS: [CraneField; 15] = [
    field(
        "rail_x_m",
        -10_000.0,
        10_000.0,
        "x of the seaside rail (the seaside legs stand on it).",
    ),
    field(
        "rail_gauge_m",
        10.0,
        100.0,
        "Distance from the seaside to the landside rail (along +x).",
    ),
    field(
        "center_y_m",
        -10_000.0,
        10_000.0,
        "y of the crane's centre plane (between the two frames).",
    ),
    field(
        "width_m",
        4.0,
        100.0,
        "Width across the outer faces of the two frames (along y).",
    ),
    field(
        "outreach_m",
        10.0,
        200.0,
        "From the seaside rail to the boom tip (along -x, over the water).",
    ),
    field(
        "backreach_m",
        25.0,
        200.0,
        "From the landside rail to the girder's landside end (along +x; the machinery house needs 25 m).",
    ),
    field(
        "boom_height_m",
        10.0,
        200.0,
        "Height of the boom and girder centre line.",
    ),
    field(
        "apex_height_m",
        20.0,
        300.0,
        "Height of the top of the apex (the crane's highest point), at least 10 m above the girder's top.",
    ),
    field(
        "sill_height_m",
        3.5,
        100.0,
        "Height of the sill beams' centre line, well below the portal beams (3 m clear of them).",
    ),
    field(
        "member_m",
        0.1,
        10.0,
        "Thickness of the frame members (legs, beams, boom, girder) across the frame.",
    ),
    field(
        "girder_depth_m",
        0.1,
        20.0,
        "Depth (along z) of the boom and girder.",
    ),
    field(
        "trolley_offset_m",
        0.0,
        100.0,
        "Where the trolley (8 m long) is parked, measured landward from the seaside rail; it stays between the legs.",
    ),
    field(
        "standoff_m",
        0.0,
        50.0,
        "Inspection distance from the structure along each point's normal; more than `safety_margin_m`.",
    ),
    field("safety_margin_m", 0.0, 50.0, "The scene's safety margin."),
    field(
        "volume_padding_m",
        0.0,
        100.0,
        "Free space around the crane's bounding box in the flight volume (not below the deck).",
    ),
];

impl Default for QuayCraneParams {
    fn default() -> Self {
        Self {
            rail_x_m: 120.0,
            rail_gauge_m: 31.0,
            center_y_m: 95.0,
            width_m: 22.0,
            outreach_m: 65.0,
            backreach_m: 36.0,
            boom_height_m: 46.0,
            apex_height_m: 70.0,
            sill_height_m: 12.0,
            member_m: 1.5,
            girder_depth_m: 3.0,
            trolley_offset_m: 10.0,
            standoff_m: 4.0,
            safety_margin_m: 1.0,
            volume_padding_m: 15.0,
        }
    }
}

/// The default ship-to-shore quay crane: the paper's 132 x 22 x 70 m model.
pub fn default_scene() -> Scene {
    Scene {
        geo_origin: Some(DEFAULT_GEO_ORIGIN),
        ..QuayCraneParams::default().scene()
    }
}

/// The default scene's place on Earth: ILLUSTRATIVE, not surveyed. It puts the local origin on
/// the container quay of Yangshan Deep-Water Port phase IV (Shanghai), at about 30.622 N,
/// 122.068 E, 14 m above the WGS84 ellipsoid (about 4 m above mean sea level there), with +y (the
/// quay line, the crane's rails) bearing 62 degrees, so that -x (towards the water) bears 332
/// degrees. Real use needs a surveyed origin for the real crane.
pub const DEFAULT_GEO_ORIGIN: crate::geo::GeoOrigin = crate::geo::GeoOrigin {
    lat_deg: 30.6218,
    lon_deg: 122.0676,
    alt_m: 14.0,
    y_bearing_deg: 62.0,
    alt_ref: crate::geo::AltRef::Ellipsoid,
};

/// The most cranes on one quay scene: a terminal's quay line holds 15 to 30 ship-to-shore cranes.
pub const MAX_QUAY_CRANES: usize = 32;

/// Several cranes on one quay, each with its own parameters, flown one after the other.
///
/// Cranes stand side by side along y (the quay line); give each its own `center_y_m` (see
/// [`QuayCraneParams::row`]). Ids and obstacle names get the prefix "C1-", "C2-"... The mission
/// starts at the first crane's start, inspects every crane in turn (each in its own expert order)
/// and ends at the last crane's end. The volume is the union of the cranes' volumes and the margin
/// the largest of their margins. Without cranes the scene is empty and its volume invalid (the
/// validator says so).
pub fn quay(cranes: &[QuayCraneParams]) -> Scene {
    let mut obstacles = Vec::new();
    let mut points = Vec::new();
    let mut order = Vec::new();
    let mut vmin = [f64::INFINITY; 3];
    let mut vmax = [f64::NEG_INFINITY; 3];
    let mut margin: f64 = 0.0;
    let (mut start, mut end) = ([0.0; 3], [0.0; 3]);
    for (k, c) in cranes.iter().enumerate() {
        let prefix = format!("C{}-", k + 1);
        let s = c.scene();
        obstacles.extend(s.obstacles.into_iter().map(|mut o| {
            rename(&mut o, &prefix);
            o
        }));
        points.extend(s.vulnerable_points.into_iter().map(|mut p| {
            p.id = format!("{prefix}{}", p.id);
            p
        }));
        order.extend(
            s.expert_order
                .unwrap_or_default()
                .into_iter()
                .map(|id| format!("{prefix}{id}")),
        );
        for i in 0..3 {
            vmin[i] = vmin[i].min(s.volume.min[i]);
            vmax[i] = vmax[i].max(s.volume.max[i]);
        }
        margin = margin.max(s.safety_margin_m);
        if k == 0 {
            start = s.start;
        }
        end = s.end;
    }
    Scene {
        name: Some(format!("quay with {} ship-to-shore cranes", cranes.len())),
        obstacles,
        vulnerable_points: points,
        start,
        end,
        expert_order: Some(order),
        volume: FlightVolume {
            min: vmin,
            max: vmax,
        },
        safety_margin_m: margin,
        geo_origin: None,
    }
}

fn rename(o: &mut Obstacle, prefix: &str) {
    let name = match o {
        Obstacle::Box { name, .. }
        | Obstacle::Cylinder { name, .. }
        | Obstacle::Capsule { name, .. }
        | Obstacle::Mesh { name, .. } => name,
    };
    if let Some(n) = name {
        *n = format!("{prefix}{n}");
    }
}

fn aabox(name: String, lo: [f64; 3], hi: [f64; 3]) -> Obstacle {
    Obstacle::Box {
        name: Some(name),
        center: [
            (lo[0] + hi[0]) / 2.0,
            (lo[1] + hi[1]) / 2.0,
            (lo[2] + hi[2]) / 2.0,
        ],
        half_extents: [
            (hi[0] - lo[0]) / 2.0,
            (hi[1] - lo[1]) / 2.0,
            (hi[2] - lo[2]) / 2.0,
        ],
        yaw_deg: None,
        quaternion: None,
    }
}

fn capsule(name: String, a: [f64; 3], b: [f64; 3], radius: f64) -> Obstacle {
    Obstacle::Capsule {
        name: Some(name),
        a,
        b,
        radius,
    }
}

impl QuayCraneParams {
    /// `count` copies of `self` side by side along the quay (+y), `spacing_m` apart centre to centre.
    pub fn row(&self, count: usize, spacing_m: f64) -> Vec<QuayCraneParams> {
        (0..count)
            .map(|k| QuayCraneParams {
                center_y_m: self.center_y_m + spacing_m * k as f64,
                ..self.clone()
            })
            .collect()
    }

    /// The fields' values in the order of [`QUAY_CRANE_FIELDS`].
    pub fn values(&self) -> [f64; 15] {
        [
            self.rail_x_m,
            self.rail_gauge_m,
            self.center_y_m,
            self.width_m,
            self.outreach_m,
            self.backreach_m,
            self.boom_height_m,
            self.apex_height_m,
            self.sill_height_m,
            self.member_m,
            self.girder_depth_m,
            self.trolley_offset_m,
            self.standoff_m,
            self.safety_margin_m,
            self.volume_padding_m,
        ]
    }

    /// Whether the parameters describe a buildable crane. Every problem names its field by a
    /// pointer relative to the parameters ("/backreach_m"); the ranges come first, and the
    /// couplings between fields are only checked when every field is in range.
    pub fn check(&self) -> Result<(), Vec<FieldError>> {
        let mut issues = Vec::new();
        for (f, v) in QUAY_CRANE_FIELDS.iter().zip(self.values()) {
            if !(v.is_finite() && v >= f.min && v <= f.max) {
                issues.push(FieldError {
                    pointer: format!("/{}", f.name),
                    message: format!("must be a finite number in [{}, {}], got {v}", f.min, f.max),
                });
            }
        }
        if !issues.is_empty() {
            return Err(issues);
        }
        let m = self.member_m;
        let mut need = |ok: bool, name: &str, msg: &str| {
            if !ok {
                issues.push(FieldError {
                    pointer: format!("/{name}"),
                    message: msg.to_string(),
                });
            }
        };
        need(
            self.width_m >= 4.0 * m,
            "width_m",
            "must be at least 4 member_m",
        );
        need(
            self.rail_gauge_m >= 4.0 * m + 2.0 * self.trolley_half_length(),
            "rail_gauge_m",
            "is too small for the legs and the trolley (at least 4 member_m + 8 m)",
        );
        need(
            self.sill_height_m + 3.0 < self.girder_bottom() - 3.0,
            "sill_height_m",
            "must be well below the portal beams (6 m under the girder's bottom)",
        );
        need(
            self.apex_height_m >= self.girder_top() + 10.0,
            "apex_height_m",
            "must be at least 10 m above the girder's top",
        );
        need(
            self.trolley_offset_m >= self.trolley_half_length() + m
                && self.trolley_offset_m + self.trolley_half_length() + m <= self.rail_gauge_m,
            "trolley_offset_m",
            "must keep the trolley between the legs",
        );
        need(
            self.standoff_m > self.safety_margin_m,
            "standoff_m",
            "must exceed safety_margin_m",
        );
        if issues.is_empty() {
            Ok(())
        } else {
            Err(issues)
        }
    }

    /// The crane's footprint on the deck, `([x_min, y_min], [x_max, y_max])`: boom tip to girder
    /// end, outer face to outer face.
    pub fn footprint(&self) -> ([f64; 2], [f64; 2]) {
        (
            [
                self.rail_x_m - self.outreach_m,
                self.center_y_m - self.width_m / 2.0,
            ],
            [
                self.rail_x_m + self.rail_gauge_m + self.backreach_m,
                self.center_y_m + self.width_m / 2.0,
            ],
        )
    }

    fn trolley_half_length(&self) -> f64 {
        4.0
    }
    fn girder_top(&self) -> f64 {
        self.boom_height_m + self.girder_depth_m / 2.0
    }
    fn girder_bottom(&self) -> f64 {
        self.boom_height_m - self.girder_depth_m / 2.0
    }
    /// x of the apex.
    fn apex_x(&self) -> f64 {
        self.rail_x_m + 0.13 * self.rail_gauge_m
    }

    /// The crane as a scene: obstacles, 40 vulnerable points, start, end, expert order, volume.
    pub fn scene(&self) -> Scene {
        let xs = self.rail_x_m;
        let xl = xs + self.rail_gauge_m;
        let xt = xs - self.outreach_m;
        let xb = xl + self.backreach_m;
        let cy = self.center_y_m;
        let (ylo, yhi) = (cy - self.width_m / 2.0, cy + self.width_m / 2.0);
        let m = self.member_m;
        let t = m / 2.0;
        let (gt, gb, zg) = (self.girder_top(), self.girder_bottom(), self.boom_height_m);
        let za = self.apex_height_m;
        let xa = self.apex_x();
        let apex_joint = za - 1.5;
        let zs = self.sill_height_m;

        let mut obs = Vec::new();
        // Per frame: L at the low-y side, R at the high-y side. (frame y range, centre line)
        for (side, y0, y1) in [("L", ylo, ylo + m), ("R", yhi - m, yhi)] {
            let yc = (y0 + y1) / 2.0;
            for (leg, x) in [("seaside", xs), ("landside", xl)] {
                obs.push(aabox(
                    format!("{side} {leg} leg"),
                    [x - 1.0, y0, 0.0],
                    [x + 1.0, y1, gb],
                ));
            }
            obs.push(aabox(
                format!("{side} sill beam"),
                [xs + 1.0, y0, zs - 1.0],
                [xl - 1.0, y1, zs + 1.0],
            ));
            obs.push(aabox(format!("{side} boom"), [xt, y0, gb], [xs, y1, gt]));
            obs.push(aabox(format!("{side} girder"), [xs, y0, gb], [xb, y1, gt]));
            let apex = [xa, yc, apex_joint];
            obs.push(capsule(
                format!("{side} A-frame front strut"),
                [xs, yc, gt],
                apex,
                0.6,
            ));
            obs.push(capsule(
                format!("{side} A-frame rear strut"),
                [xl, yc, gt],
                apex,
                0.6,
            ));
            obs.push(capsule(
                format!("{side} outer forestay"),
                apex,
                [xt + 3.0, yc, gt],
                0.3,
            ));
            obs.push(capsule(
                format!("{side} inner forestay"),
                apex,
                [xs - 0.4 * self.outreach_m, yc, gt],
                0.3,
            ));
            obs.push(capsule(
                format!("{side} backstay"),
                apex,
                [xb - 2.0, yc, gt],
                0.3,
            ));
        }
        for (beam, x) in [("seaside", xs), ("landside", xl)] {
            obs.push(aabox(
                format!("{beam} portal beam"),
                [x - 1.0, ylo + m, gb - 3.0],
                [x + 1.0, yhi - m, gb],
            ));
        }
        obs.push(aabox(
            "apex cross beam".into(),
            [xa - 1.5, ylo, za - 3.0],
            [xa + 1.5, yhi, za],
        ));
        obs.push(aabox(
            "boom tip beam".into(),
            [xt, ylo + m, gb],
            [xt + 1.5, yhi - m, gt],
        ));
        obs.push(aabox(
            "girder end beam".into(),
            [xb - 1.5, ylo + m, gb],
            [xb, yhi - m, gt],
        ));
        obs.push(aabox(
            "machinery house".into(),
            [xb - 22.0, ylo + 2.5, gt],
            [xb - 2.0, yhi - 2.5, gt + 7.0],
        ));
        let xtr = xs + self.trolley_offset_m;
        let tl = self.trolley_half_length();
        obs.push(aabox(
            "trolley".into(),
            [xtr - tl, ylo + t / 2.0, gt],
            [xtr + tl, yhi - t / 2.0, gt + 3.0],
        ));

        // Vulnerable points: (position on the structure, outward normal), per frame.
        let mut points = Vec::new();
        for (side, yo, yc, out) in [("L", ylo, ylo + t, -1.0), ("R", yhi, yhi - t, 1.0)] {
            let side_n = [0.0, out, 0.0];
            let up = [0.0, 0.0, 1.0];
            let down = [0.0, 0.0, -1.0];
            let bs_end = [xb - 2.0, gt];
            let bs_mid = [(xa + bs_end[0]) / 2.0, (apex_joint + bs_end[1]) / 2.0];
            let joints: [([f64; 3], [f64; 3]); 20] = [
                // 1 seaside leg foot (bogie joint)
                ([xs, yo, 2.0], side_n),
                // 2 seaside leg to sill beam
                ([xs, yo, zs], side_n),
                // 3 seaside leg to portal beam
                ([xs, yo, gb - 1.5], side_n),
                // 4 boom hinge
                ([xs - 2.0, yo, zg], side_n),
                // 5 inner forestay to boom
                ([xs - 0.4 * self.outreach_m, yo, zg], side_n),
                // 6 boom tip, side
                ([xt + 1.0, yo, zg], side_n),
                // 7 outer forestay to boom, from above
                ([xt + 3.0, yc, gt], up),
                // 8 boom bottom flange, mid outreach, from below
                ([xs - 0.6 * self.outreach_m, yc, gb], down),
                // 9 boom bottom near the hinge, from below
                ([xs - 5.0, yc, gb], down),
                // 10 A-frame front strut foot
                ([xs + 0.5, yo, gt + 1.5], side_n),
                // 11 apex, side
                ([xa, yo, za - 2.0], side_n),
                // 12 apex, top
                ([xa, yc, za], up),
                // 13 backstay mid span
                ([bs_mid[0], yo, bs_mid[1]], side_n),
                // 14 girder end, backstay anchor
                ([xb - 1.0, yo, zg], side_n),
                // 15 machinery house seat on the girder
                ([xb - 12.0, yo, gt], side_n),
                // 16 girder bottom flange over the backreach, from below
                ([xl + 14.0, yc, gb], down),
                // 17 landside leg to portal beam
                ([xl, yo, gb - 1.5], side_n),
                // 18 landside leg to sill beam
                ([xl, yo, zs], side_n),
                // 19 sill beam bottom at mid gauge, from below
                ([(xs + xl) / 2.0, yc, zs - 1.0], down),
                // 20 landside leg foot
                ([xl, yo, 2.0], side_n),
            ];
            for (k, (position, normal)) in joints.into_iter().enumerate() {
                points.push(VulnerablePoint {
                    id: format!("{side}{}", k + 1),
                    position,
                    normal: Some(normal),
                    standoff_m: Some(self.standoff_m),
                });
            }
        }
        let mut order: Vec<String> = (1..=20).map(|k| format!("L{k}")).collect();
        order.extend((1..=20).rev().map(|k| format!("R{k}")));

        let pad = self.volume_padding_m;
        Scene {
            name: Some("ship-to-shore quay crane".into()),
            obstacles: obs,
            vulnerable_points: points,
            start: [xs, cy, 0.0],
            end: [xl, cy, 0.0],
            expert_order: Some(order),
            volume: FlightVolume {
                min: [xt - pad, ylo - pad, 0.0],
                max: [xb + pad, yhi + pad, za + pad],
            },
            safety_margin_m: self.safety_margin_m,
            geo_origin: None,
        }
    }
}

/// A smaller crane than the default on another rail, for the tests of several stages.
#[cfg(test)]
pub(crate) fn small_crane() -> QuayCraneParams {
    QuayCraneParams {
        rail_x_m: 40.0,
        rail_gauge_m: 26.0,
        center_y_m: 20.0,
        width_m: 18.0,
        outreach_m: 48.0,
        backreach_m: 28.0,
        boom_height_m: 38.0,
        apex_height_m: 58.0,
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{Vec3, v3};
    use crate::scene::collision::CollisionWorld;

    fn straight_length(m: &[(String, Vec3)]) -> f64 {
        m.windows(2).map(|w| (w[1].1 - w[0].1).norm()).sum()
    }

    #[test]
    fn default_crane_dimensions() {
        let s = default_scene();
        let w = CollisionWorld::new(&s).unwrap();
        let (lo, hi) = w.bounds().unwrap();
        let size = hi - lo;
        for (got, want) in size.iter().zip([132.0, 22.0, 70.0]) {
            assert!((got - want).abs() <= 1.0, "size {size:?}");
        }
        assert!(lo.z.abs() < 1e-9);
        assert_eq!(s.start, [120.0, 95.0, 0.0]);
        assert_eq!(s.end, [151.0, 95.0, 0.0]);
        // At the crane's feet: between the legs, clear of them by several metres.
        for p in [s.start, s.end] {
            let c = w.clearance(&v3(p));
            assert!(c > 5.0 && c < 12.0, "{c}");
        }
        QuayCraneParams::default().check().unwrap();
    }

    #[test]
    fn forty_points_clear_and_route_about_800_m() {
        let s = default_scene();
        let w = CollisionWorld::new(&s).unwrap();
        assert_eq!(s.vulnerable_points.len(), 40);
        for k in 1..=20 {
            for side in ["L", "R"] {
                let id = format!("{side}{k}");
                assert!(s.vulnerable_points.iter().any(|p| p.id == id), "{id}");
            }
        }
        let mission = s.mission().unwrap();
        assert_eq!(mission.len(), 42);
        assert_eq!(mission[1].0, "L1");
        assert_eq!(mission[21].0, "R20");
        assert_eq!(mission[40].0, "R1");
        for (id, p) in &mission[1..41] {
            let c = w.clearance(p);
            assert!(c >= s.safety_margin_m + 2.0 - 1e-9, "{id} clearance {c}");
            assert!(s.volume.contains(p, 0.0), "{id}");
        }
        let len = straight_length(&mission);
        assert!((650.0..950.0).contains(&len), "straight route {len} m");
        let blocked = mission
            .windows(2)
            .filter(|l| w.segment_clearance(&l[0].1, &l[1].1) < s.safety_margin_m)
            .count();
        assert!(blocked >= 2 && blocked * 4 < mission.len(), "{blocked}");
    }

    #[test]
    fn another_size_and_a_quay_of_two() {
        let small = small_crane();
        small.check().unwrap();
        let s = small.scene();
        let w = CollisionWorld::new(&s).unwrap();
        let (lo, hi) = w.bounds().unwrap();
        let size = hi - lo;
        assert!((size.x - 102.0).abs() < 1e-9 && (size.y - 18.0).abs() < 1e-9);
        assert!((size.z - 58.0).abs() < 1e-9);
        for (id, p) in &s.mission().unwrap()[1..41] {
            assert!(w.clearance(p) >= 3.0 - 1e-9, "{id}");
        }
        let q = quay(&QuayCraneParams::default().row(2, 40.0));
        assert_eq!(q.vulnerable_points.len(), 80);
        let m = q.mission().unwrap();
        assert_eq!(m.len(), 82);
        assert_eq!(m[1].0, "C1-L1");
        assert_eq!(m[80].0, "C2-R1");
        assert_eq!(q.end, [151.0, 135.0, 0.0]);
        assert!(q.obstacles[0].name().unwrap().starts_with("C1-"));
        let qw = CollisionWorld::new(&q).unwrap();
        for (id, p) in &m {
            assert!(qw.clearance(p) >= q.safety_margin_m, "{id}");
        }
    }

    /// serde_json writes a non-finite f64 as null: no null may stand where a number belongs.
    fn numbers_finite(v: &serde_json::Value) -> bool {
        use serde_json::Value;
        match v {
            Value::Array(a) => a.iter().all(|x| !x.is_null() && numbers_finite(x)),
            Value::Object(o) => o.iter().all(|(k, x)| {
                if x.is_null() {
                    ["name", "yaw_deg", "quaternion", "normal", "standoff_m"].contains(&k.as_str())
                } else {
                    numbers_finite(x)
                }
            }),
            _ => true,
        }
    }

    #[test]
    fn params_reject_nonsense() {
        let bad = QuayCraneParams {
            apex_height_m: 40.0,
            ..Default::default()
        };
        assert_eq!(bad.check().unwrap_err()[0].pointer, "/apex_height_m");
        // The pointer names the field at fault, not the first field of a shared message.
        let short = QuayCraneParams {
            backreach_m: 12.0,
            ..Default::default()
        };
        let e = short.check().unwrap_err();
        assert_eq!(e.len(), 1);
        assert_eq!(e[0].pointer, "/backreach_m");
        // Out-of-range values never reach the builder, so no scene holds a non-finite number.
        for name in ["outreach_m", "center_y_m", "rail_x_m", "backreach_m"] {
            let mut v = serde_json::to_value(QuayCraneParams::default()).unwrap();
            v[name] = serde_json::json!(1e308);
            let p: QuayCraneParams = serde_json::from_value(v).unwrap();
            let e = p.check().unwrap_err();
            assert_eq!(e[0].pointer, format!("/{name}"), "{e:?}");
        }
        // Every value of every range's ends builds a scene of finite numbers only.
        for (k, f) in QUAY_CRANE_FIELDS.iter().enumerate() {
            for v in [f.min, f.max] {
                let mut v_all = serde_json::to_value(QuayCraneParams::default()).unwrap();
                v_all[f.name] = serde_json::json!(v);
                let p: QuayCraneParams = serde_json::from_value(v_all).unwrap();
                assert_eq!(p.values()[k], v, "{} is field {k}", f.name);
                let scene = serde_json::to_value(p.scene()).unwrap();
                assert!(numbers_finite(&scene), "{}={v}", f.name);
            }
        }
        let json = r#"{"rail_x_m": 10, "colour": "red"}"#;
        assert!(serde_json::from_str::<QuayCraneParams>(json).is_err());
        let p: QuayCraneParams = serde_json::from_str(r#"{"rail_x_m": 10}"#).unwrap();
        assert_eq!(p.rail_gauge_m, 31.0);
    }
}
