//! Files made from a finished plan, a layer above the result: the local CSV of samples, and the
//! geographic exports that ground stations, DJI pilots, map tools and offboard controllers load
//! (`GET /v1/plans/{id}/exports/{name}`, `quayplan plan --export DIR`).
//!
//! Each format is one pure function from a plan, its scene and the scene's [`GeoOrigin`] to bytes,
//! in its own file. The waypoint formats share one [`mission::Mission`].

pub mod geojson;
pub mod kml;
pub mod mavlink;
pub mod mission;
pub mod samples;
pub mod setpoints;
pub mod wpml;
mod xml;

pub use mission::inspected_points;
pub use samples::{CSV_CONTENT_TYPE, MAX_CSV_ROWS, SAMPLES_CSV_HEADER, SamplesCsv, samples_csv};

use crate::geo::GeoOrigin;
use crate::pipeline::PlanResult;
use crate::scene::Scene;

/// One geographic export.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExportName {
    /// QGroundControl plan file (JSON).
    MissionPlan,
    /// The same mission as `QGC WPL 110` text.
    MissionWaypoints,
    /// DJI WPML wayline (KMZ).
    WaylineKmz,
    /// RFC 7946 GeoJSON.
    RouteGeojson,
    /// KML for Google Earth and GIS tools.
    RouteKml,
    /// Offboard setpoints (CSV).
    SetpointsCsv,
}

impl ExportName {
    pub const ALL: [ExportName; 6] = [
        ExportName::MissionPlan,
        ExportName::MissionWaypoints,
        ExportName::WaylineKmz,
        ExportName::RouteGeojson,
        ExportName::RouteKml,
        ExportName::SetpointsCsv,
    ];

    /// The file name, which is also the name in the URL.
    pub fn file_name(self) -> &'static str {
        match self {
            ExportName::MissionPlan => "mission.plan",
            ExportName::MissionWaypoints => "mission.waypoints",
            ExportName::WaylineKmz => "wayline.kmz",
            ExportName::RouteGeojson => "route.geojson",
            ExportName::RouteKml => "route.kml",
            ExportName::SetpointsCsv => "setpoints.csv",
        }
    }

    /// The media type served with it.
    pub fn content_type(self) -> &'static str {
        match self {
            ExportName::MissionPlan => "application/json",
            ExportName::MissionWaypoints => "text/plain; charset=utf-8",
            ExportName::WaylineKmz => "application/vnd.google-earth.kmz",
            ExportName::RouteGeojson => "application/geo+json",
            ExportName::RouteKml => "application/vnd.google-earth.kml+xml",
            ExportName::SetpointsCsv => CSV_CONTENT_TYPE,
        }
    }
}

impl std::str::FromStr for ExportName {
    type Err = ExportError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ExportName::ALL
            .into_iter()
            .find(|n| n.file_name() == s)
            .ok_or_else(|| ExportError::UnknownName(s.chars().take(64).collect()))
    }
}

/// Why an export did not come out.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ExportError {
    #[error(
        "no export is called {0:?}; the exports are mission.plan, mission.waypoints, wayline.kmz, \
         route.geojson, route.kml and setpoints.csv"
    )]
    UnknownName(String),
    #[error(
        "the plan's scene has no geo_origin, so it has no place on Earth: give scene.geo_origin \
         {{lat_deg, lon_deg, alt_m, y_bearing_deg}} in the plan request"
    )]
    NoOrigin,
    #[error("the plan has no trajectory to export")]
    Empty,
    #[error("writing {name} failed: {message}")]
    Write { name: &'static str, message: String },
}

impl ExportError {
    pub(crate) fn write(name: &'static str, e: impl std::fmt::Display) -> Self {
        ExportError::Write {
            name,
            message: e.to_string(),
        }
    }
}

/// Everything an export needs: the plan, its scene, the frame and the mission drawn from them.
pub struct ExportInput<'a> {
    pub result: &'a PlanResult,
    pub scene: &'a Scene,
    pub origin: GeoOrigin,
    pub mission: mission::Mission,
}

impl<'a> ExportInput<'a> {
    /// Fails without an origin (the scene's) or without a trajectory.
    pub fn new(result: &'a PlanResult, scene: &'a Scene) -> Result<Self, ExportError> {
        let origin = scene.geo_origin.ok_or(ExportError::NoOrigin)?;
        if result.trajectory.is_empty() {
            return Err(ExportError::Empty);
        }
        Ok(ExportInput {
            result,
            scene,
            origin,
            mission: mission::build(result, scene),
        })
    }
}

impl ExportInput<'_> {
    /// The inspected points of the mission: (id, inspection position, time), in flight order.
    pub fn inspections(&self) -> Vec<(String, crate::math::Vec3, f64)> {
        self.mission
            .vertices
            .iter()
            .filter_map(|v| match &v.kind {
                mission::VertexKind::Inspection { id, .. } => Some((id.clone(), v.position, v.t_s)),
                _ => None,
            })
            .collect()
    }
}

/// One export as bytes.
pub fn export(name: ExportName, input: &ExportInput<'_>) -> Result<Vec<u8>, ExportError> {
    match name {
        ExportName::MissionPlan => mavlink::qgc_plan(input),
        ExportName::MissionWaypoints => mavlink::qgc_wpl(input),
        ExportName::WaylineKmz => wpml::kmz(input),
        ExportName::RouteGeojson => geojson::route(input),
        ExportName::RouteKml => kml::route(input),
        ExportName::SetpointsCsv => Ok(setpoints::csv(input).into_bytes()),
    }
}

/// Every export, for `quayplan plan --export DIR`.
pub fn export_all(
    result: &PlanResult,
    scene: &Scene,
) -> Result<Vec<(ExportName, Vec<u8>)>, ExportError> {
    let input = ExportInput::new(result, scene)?;
    ExportName::ALL
        .into_iter()
        .map(|n| export(n, &input).map(|b| (n, b)))
        .collect()
}

#[cfg(test)]
pub(crate) mod testing {
    //! A plan with a place on Earth, for the format tests.
    use super::*;
    use crate::plot::fixtures;

    pub fn origin() -> GeoOrigin {
        GeoOrigin {
            lat_deg: 69.65,
            lon_deg: 18.96,
            alt_m: 25.0,
            y_bearing_deg: 62.0,
        }
    }

    pub fn scene() -> Scene {
        Scene {
            geo_origin: Some(origin()),
            ..fixtures::scene()
        }
    }

    /// The plot fixture with `legs` legs, every inspection a hit: its legs join at the labelled
    /// points, so each is passed exactly (the plot fixture reports some as missed only so that
    /// the plots have both kinds to draw).
    pub fn plan_with(legs: usize) -> PlanResult {
        let mut p = fixtures::plan(legs, false);
        for i in &mut p.inspections {
            i.closest_approach_m = 0.0;
            i.inspected = true;
        }
        p
    }

    pub fn plan() -> PlanResult {
        let mut p = plan_with(6);
        p.params.dwell = vec!["L4".into()];
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_unknown_ones_are_refused() {
        for n in ExportName::ALL {
            assert_eq!(n.file_name().parse::<ExportName>(), Ok(n));
        }
        assert!(matches!(
            "mission.exe".parse::<ExportName>(),
            Err(ExportError::UnknownName(_))
        ));
    }

    #[test]
    fn without_an_origin_there_is_no_export() {
        let plan = testing::plan();
        let scene = crate::plot::fixtures::scene();
        assert_eq!(export_all(&plan, &scene).err(), Some(ExportError::NoOrigin));
        let all = export_all(&plan, &testing::scene()).unwrap();
        assert_eq!(all.len(), 6);
        assert!(all.iter().all(|(_, b)| !b.is_empty()));
        // Deterministic: the same plan gives the same bytes.
        assert_eq!(all, export_all(&plan, &testing::scene()).unwrap());
    }
}
