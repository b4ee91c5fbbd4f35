//! Files made from a finished plan, a layer above the result: the local CSV of samples, and the
//! geographic exports that ground stations, DJI pilots, map tools and offboard controllers load
//! (`GET /v1/plans/{id}/exports/{name}`, `quayplan plan --export DIR`).
//!
//! Each format is one pure function from a plan, its scene and the scene's [`GeoOrigin`] to bytes,
//! in its own file. The waypoint formats share one [`mission::Mission`]. A mission's sorties
//! are exported from their plans (`fleet.rs`): `fleet.zip` and the operational intents.

pub mod antimeridian;
pub mod error;
pub mod fleet;
pub mod fleet_zip;
pub mod geojson;
pub mod input;
pub mod intents;
pub mod kml;
pub mod limits;
pub mod mavlink;
pub mod mission;
pub mod name;
pub mod samples;
pub mod setpoints;
pub mod wpml;
mod xml;

pub use error::ExportError;
pub use input::ExportInput;
pub use mission::inspected_points;
pub use name::ExportName;
pub use samples::{CSV_CONTENT_TYPE, MAX_CSV_ROWS, SAMPLES_CSV_HEADER, SamplesCsv, samples_csv};

use crate::pipeline::PlanResult;
use crate::scene::Scene;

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
    use crate::fixtures;
    use crate::geo::GeoOrigin;

    pub fn origin() -> GeoOrigin {
        GeoOrigin {
            lat_deg: 69.65,
            lon_deg: 18.96,
            alt_m: 25.0,
            y_bearing_deg: 62.0,
            alt_ref: crate::geo::AltRef::Ellipsoid,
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

    /// [`plan`] with a capture at each inspected point (the airframe faces the target).
    pub fn plan_with_captures() -> PlanResult {
        let mut p = plan();
        p.captures = fixtures::captures(&p, &scene(), false);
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
        let scene = crate::fixtures::scene();
        assert_eq!(export_all(&plan, &scene).err(), Some(ExportError::NoOrigin));
        let all = export_all(&plan, &testing::scene()).unwrap();
        assert_eq!(all.len(), 6);
        assert!(all.iter().all(|(_, b)| !b.is_empty()));
        // Deterministic: the same plan gives the same bytes.
        assert_eq!(all, export_all(&plan, &testing::scene()).unwrap());
    }
}
