//! `intents.json`: each sortie of a mission as the 4-D volumes of an ASTM F3548-21 / U-space
//! operational intent, [`SLICE_S`] of flight each: the convex hull of the trajectory's ground
//! track over the slice, grown by the tracking buffer, between the lowest and highest WGS84
//! height less and plus it. Polygons follow the standard: counter-clockwise, the last vertex not
//! repeating the first (the ring closes on itself), edges never crossing. Method: docs/fleet.md.

use super::error::ExportError;
use super::fleet::{FleetInput, FleetSortie, Round, Timeline};
use super::input::ExportInput;
use crate::geo::GeoOrigin;
use serde::Serialize;
use utoipa::ToSchema;

/// Length of a volume's time window, seconds (the last of a sortie ends at its landing).
pub const SLICE_S: f64 = 30.0;
/// Trajectory sampling step inside a slice, seconds; the hull grows by the proven speed bound
/// times half of it, so that the flight between samples stays inside.
const SAMPLE_DT_S: f64 = 0.02;
/// Added to every buffer for the rounding of the ellipsoid to a plane over the scene, metres.
const SLACK_M: f64 = 0.01;
/// Corners of the polygon drawn around each hull vertex (circumscribing the buffer's circle).
const BUFFER_CORNERS: usize = 16;

/// A point on the Earth's surface, degrees.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, ToSchema)]
pub struct LatLngPoint {
    pub lat: f64,
    pub lng: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct Polygon {
    /// Counter-clockwise; the first vertex is not repeated at the end.
    pub vertices: Vec<LatLngPoint>,
}

/// A height: `reference` "W84" (above the WGS84 ellipsoid), `units` "M".
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct Altitude {
    pub value: f64,
    pub reference: &'static str,
    pub units: &'static str,
}

/// An instant, `format` "RFC3339", its `value` in UTC (`Z`).
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct Time {
    pub value: String,
    pub format: &'static str,
}

#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct Volume3D {
    pub outline_polygon: Polygon,
    pub altitude_lower: Altitude,
    pub altitude_upper: Altitude,
}

/// One slice of a sortie: where the drone may be from `time_start` to `time_end`.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct Volume4D {
    pub volume: Volume3D,
    pub time_start: Time,
    pub time_end: Time,
}

/// One sortie's operational intent.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct SortieIntent {
    /// Index into the mission's `result.sorties`.
    pub sortie: usize,
    pub drone: String,
    /// The sortie's index among its drone's sorties.
    pub index: usize,
    /// The margin the volumes keep around the planned trajectory, metres: the sortie's tracking
    /// simulation's largest position error when it has one and that is larger, else the
    /// mission's `intent_buffer_m`.
    pub buffer_m: f64,
    pub volumes: Vec<Volume4D>,
}

/// `GET /v1/missions/{id}/exports/intents.json`.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct Intents {
    pub mission_id: String,
    /// The mission's `start_time` (mission time 0), or null.
    pub start_time: Option<String>,
    /// True without a `start_time`: every time is then 1970-01-01T00:00:00Z plus mission seconds.
    pub relative: bool,
    /// Length of a volume's time window, seconds.
    pub slice_s: f64,
    pub operational_intents: Vec<SortieIntent>,
}

/// The operational intents of every sortie.
pub fn intents(f: &FleetInput<'_>) -> Result<Intents, ExportError> {
    let mut out = Vec::with_capacity(f.sorties.len());
    for (k, s) in f.sorties.iter().enumerate() {
        let input = ExportInput::new(s.plan, f.scene)?;
        let buffer_m = sortie_buffer_m(s, f.buffer_m);
        let volumes = volumes(f, s, &input, buffer_m);
        out.push(SortieIntent {
            sortie: k,
            drone: s.drone.to_string(),
            index: s.index,
            buffer_m,
            volumes,
        });
    }
    Ok(Intents {
        mission_id: f.mission_id.to_string(),
        start_time: (!f.clock.relative).then(|| f.clock.start.to_string()),
        relative: f.clock.relative,
        slice_s: SLICE_S,
        operational_intents: out,
    })
}

/// The tracking error of the sortie's simulation when that is larger than the stated buffer.
fn sortie_buffer_m(s: &FleetSortie<'_>, stated_m: f64) -> f64 {
    match &s.plan.tracking {
        Some(t) if t.max_position_error_m.is_finite() => stated_m.max(t.max_position_error_m),
        _ => stated_m,
    }
}

/// The volumes of one sortie, slice by slice.
fn volumes(
    f: &FleetInput<'_>,
    s: &FleetSortie<'_>,
    input: &ExportInput<'_>,
    buffer_m: f64,
) -> Vec<Volume4D> {
    let timeline = Timeline::of(s);
    let duration = timeline.duration_s();
    let traj = &s.plan.trajectory;
    let ev = traj.evaluator();
    let vmax = s.plan.metrics.max_speed_mps.max(0.0);
    let grow = buffer_m + vmax * SAMPLE_DT_S / 2.0 + SLACK_M;
    let plane = Plane::at(&input.origin);
    let slices = (duration / SLICE_S).ceil().max(1.0) as usize;
    let mut out = Vec::with_capacity(slices);
    for j in 0..slices {
        let t0 = j as f64 * SLICE_S;
        let t1 = ((j + 1) as f64 * SLICE_S).min(duration);
        let (tau0, tau1) = (timeline.trajectory_time(t0), timeline.trajectory_time(t1));
        let n = ((tau1 - tau0) / SAMPLE_DT_S).ceil().max(1.0) as usize;
        let mut points: Vec<crate::math::Vec3> = (0..=n)
            .map(|i| ev.eval(tau0 + (tau1 - tau0) * i as f64 / n as f64, 0))
            .collect();
        // The waypoint mission's legs over the slice (the take-off column above the pad).
        let v = &input.mission.vertices;
        for w in v.windows(2) {
            if w[0].t_s <= tau1 && w[1].t_s >= tau0 {
                points.push(w[0].position);
                points.push(w[1].position);
            }
        }
        let mut ground = Vec::with_capacity(points.len());
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in &points {
            let g = input.geodetic(p);
            lo = lo.min(g.alt_m);
            hi = hi.max(g.alt_m);
            ground.push(plane.xy(g.lat_deg, g.lon_deg));
        }
        let hull = grown_hull(&ground, grow);
        let altitude = |value: f64| Altitude {
            value,
            reference: "W84",
            units: "M",
        };
        let time = |value: String| Time {
            value,
            format: "RFC3339",
        };
        out.push(Volume4D {
            volume: Volume3D {
                outline_polygon: Polygon {
                    vertices: hull.iter().map(|q| plane.lat_lng(*q)).collect(),
                },
                altitude_lower: altitude(lo - grow),
                altitude_upper: altitude(hi + grow),
            },
            time_start: time(f.clock.at(s.depart_s + t0, Round::Down)),
            time_end: time(f.clock.at(s.depart_s + t1, Round::Up)),
        });
    }
    out
}

/// East and north metres over the scene, an affine map of longitude and latitude (so a convex
/// polygon here is one in degrees), scaled by the ellipsoid's radii of curvature at the origin.
struct Plane {
    lat0_deg: f64,
    lon0_deg: f64,
    m_per_deg_lat: f64,
    m_per_deg_lon: f64,
}

impl Plane {
    fn at(o: &GeoOrigin) -> Self {
        const A: f64 = 6_378_137.0;
        const F: f64 = 1.0 / 298.257_223_563;
        let e2 = F * (2.0 - F);
        let phi = o.lat_deg.to_radians();
        let w = (1.0 - e2 * phi.sin().powi(2)).sqrt();
        let m = A * (1.0 - e2) / w.powi(3) + o.alt_m;
        let n = A / w + o.alt_m;
        Plane {
            lat0_deg: o.lat_deg,
            lon0_deg: o.lon_deg,
            m_per_deg_lat: m.to_radians(),
            m_per_deg_lon: (n * phi.cos()).to_radians().max(1e-3),
        }
    }

    fn xy(&self, lat_deg: f64, lon_deg: f64) -> [f64; 2] {
        let dlon = crate::geo::signed_deg(lon_deg - self.lon0_deg);
        [
            dlon * self.m_per_deg_lon,
            (lat_deg - self.lat0_deg) * self.m_per_deg_lat,
        ]
    }

    fn lat_lng(&self, q: [f64; 2]) -> LatLngPoint {
        LatLngPoint {
            lat: self.lat0_deg + q[1] / self.m_per_deg_lat,
            lng: crate::geo::signed_deg(self.lon0_deg + q[0] / self.m_per_deg_lon),
        }
    }
}

/// The convex hull of `points` grown by `r` > 0: a polygon circumscribing the circle of radius
/// `r` about every hull vertex, hulled again. Counter-clockwise, strictly convex, not closed.
pub fn grown_hull(points: &[[f64; 2]], r: f64) -> Vec<[f64; 2]> {
    let core = convex_hull(points);
    let big = r / (std::f64::consts::PI / BUFFER_CORNERS as f64).cos();
    let mut ring = Vec::with_capacity(core.len() * BUFFER_CORNERS);
    for c in &core {
        for i in 0..BUFFER_CORNERS {
            let a = std::f64::consts::TAU * i as f64 / BUFFER_CORNERS as f64;
            ring.push([c[0] + big * a.cos(), c[1] + big * a.sin()]);
        }
    }
    convex_hull(&ring)
}

/// Andrew's monotone chain: the hull counter-clockwise, without collinear or repeated points.
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points
        .iter()
        .copied()
        .filter(|q| q.iter().all(|c| c.is_finite()))
        .collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: &[f64; 2], a: &[f64; 2], b: &[f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for q in iter {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(*q);
        }
        hull.pop();
    }
    hull
}

#[cfg(test)]
mod tests {
    use super::*;

    fn area(h: &[[f64; 2]]) -> f64 {
        (0..h.len())
            .map(|i| {
                let (a, b) = (h[i], h[(i + 1) % h.len()]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum::<f64>()
            / 2.0
    }

    #[test]
    fn hulls_are_counter_clockwise_and_hold_every_point_grown() {
        let pts: Vec<[f64; 2]> = (0..200)
            .map(|i| {
                let t = i as f64 * 0.1;
                [10.0 * t.cos() + t, 3.0 * t.sin()]
            })
            .collect();
        let h = grown_hull(&pts, 2.0);
        assert!(area(&h) > 0.0);
        assert_ne!(h.first(), h.last());
        for p in &pts {
            for i in 0..h.len() {
                let (a, b) = (h[i], h[(i + 1) % h.len()]);
                let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
                let inside = ((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])) / len;
                assert!(inside >= 2.0 - 1e-9, "{p:?} only {inside} inside edge {i}");
            }
        }
        // One point (a vertical climb) still makes a polygon.
        let one = grown_hull(&[[1.0, 1.0], [1.0, 1.0]], 0.5);
        assert_eq!(one.len(), BUFFER_CORNERS);
        assert!(area(&one) > 0.7);
    }
}
