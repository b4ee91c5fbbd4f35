//! The names of the geographic exports, which are also their file names and URL names.

use super::error::ExportError;
use super::samples::CSV_CONTENT_TYPE;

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
