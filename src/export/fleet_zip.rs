//! `fleet.zip`: a folder per drone, in it a folder per sortie with the ground-station files of
//! that sortie's plan (`mission.plan`, `mission.waypoints`, `wayline.kmz`), and a
//! `manifest.json` that says which drone flies which files when.

use super::error::ExportError;
use super::fleet::{FleetInput, Round};
use super::input::ExportInput;
use super::name::ExportName;
use serde::Serialize;
use std::io::{self, Write};
use utoipa::ToSchema;

/// The plan exports of every sortie in the archive.
pub const FLEET_FILES: [ExportName; 3] = [
    ExportName::MissionPlan,
    ExportName::MissionWaypoints,
    ExportName::WaylineKmz,
];

/// The archive's `manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct FleetManifest {
    pub mission_id: String,
    /// The mission's `start_time`, or null (then the times below are null too).
    pub start_time: Option<String>,
    /// Per drone: its id and its folder in the archive, in the order the drones first fly.
    pub drones: Vec<ManifestDrone>,
    pub sorties: Vec<ManifestSortie>,
}

#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct ManifestDrone {
    pub drone: String,
    pub folder: String,
}

/// One sortie's entry.
#[derive(Clone, Debug, PartialEq, Serialize, ToSchema)]
pub struct ManifestSortie {
    /// Index into the mission's `result.sorties`.
    pub sortie: usize,
    pub drone: String,
    /// The sortie's index among its drone's sorties.
    pub index: usize,
    pub depart_s: f64,
    pub land_s: f64,
    /// `start_time + depart_s` (RFC 3339, UTC), null without a `start_time`.
    pub depart_time: Option<String>,
    pub land_time: Option<String>,
    /// The paths in the archive, keyed by export name (`mission.plan`, ...).
    pub files: std::collections::BTreeMap<String, String>,
}

/// A drone id as a folder name: letters, digits, `-`, `_` and `.` kept, anything else `_`;
/// never `.` or `..`.
fn folder_name(id: &str) -> String {
    let s: String = id
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.chars().all(|c| c == '.') {
        s.replace('.', "_")
    } else {
        s
    }
}

/// The folders of the drones, in the order they first fly; two ids that sanitize alike get
/// `~2`, `~3`, ... after the later one.
fn drone_folders(f: &FleetInput<'_>) -> Vec<ManifestDrone> {
    let mut out: Vec<ManifestDrone> = Vec::new();
    for s in &f.sorties {
        if out.iter().any(|d| d.drone == s.drone) {
            continue;
        }
        let base = folder_name(s.drone);
        let mut folder = base.clone();
        let mut k = 2;
        while out.iter().any(|d| d.folder.eq_ignore_ascii_case(&folder)) {
            folder = format!("{base}~{k}");
            k += 1;
        }
        out.push(ManifestDrone {
            drone: s.drone.to_string(),
            folder,
        });
    }
    out
}

/// One file of the archive.
pub struct ArchiveFile {
    pub path: String,
    pub bytes: Vec<u8>,
}

/// What the archive holds: the manifest and the sorties' files, in archive order.
pub struct FleetArchive {
    pub manifest: FleetManifest,
    pub files: Vec<ArchiveFile>,
}

/// The manifest and the files of the archive.
pub fn contents(f: &FleetInput<'_>) -> Result<FleetArchive, ExportError> {
    let drones = drone_folders(f);
    let mut files = Vec::new();
    let mut sorties = Vec::with_capacity(f.sorties.len());
    for (k, s) in f.sorties.iter().enumerate() {
        let folder = &drones
            .iter()
            .find(|d| d.drone == s.drone)
            .expect("every drone has a folder")
            .folder;
        let input = ExportInput::new(s.plan, f.scene)?;
        let mut paths = std::collections::BTreeMap::new();
        for name in FLEET_FILES {
            let path = format!("{folder}/sortie-{}/{}", s.index, name.file_name());
            files.push(ArchiveFile {
                path: path.clone(),
                bytes: super::export(name, &input)?,
            });
            paths.insert(name.file_name().to_string(), path);
        }
        let absolute = |t: f64| (!f.clock.relative).then(|| f.clock.at(t, Round::Nearest));
        sorties.push(ManifestSortie {
            sortie: k,
            drone: s.drone.to_string(),
            index: s.index,
            depart_s: s.depart_s,
            land_s: s.land_s,
            depart_time: absolute(s.depart_s),
            land_time: absolute(s.land_s),
            files: paths,
        });
    }
    let manifest = FleetManifest {
        mission_id: f.mission_id.to_string(),
        start_time: (!f.clock.relative).then(|| f.clock.start.to_string()),
        drones,
        sorties,
    };
    Ok(FleetArchive { manifest, files })
}

/// The archive's bytes: `manifest.json` first, then every sortie's files.
pub fn fleet_zip(f: &FleetInput<'_>) -> Result<Vec<u8>, ExportError> {
    let FleetArchive { manifest, files } = contents(f)?;
    let err = |e: &dyn std::fmt::Display| ExportError::write("fleet.zip", e);
    let manifest = serde_json::to_vec_pretty(&manifest).map_err(|e| err(&e))?;
    let mut zip = zip::ZipWriter::new(io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .last_modified_time(zip::DateTime::default());
    let first = ArchiveFile {
        path: "manifest.json".into(),
        bytes: manifest,
    };
    for file in std::iter::once(first).chain(files) {
        zip.start_file(file.path, opts).map_err(|e| err(&e))?;
        zip.write_all(&file.bytes).map_err(|e| err(&e))?;
    }
    Ok(zip.finish().map_err(|e| err(&e))?.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folder_names_are_safe_paths() {
        assert_eq!(folder_name("uav-1"), "uav-1");
        assert_eq!(folder_name("../etc/x"), ".._etc_x");
        assert_eq!(folder_name(".."), "__");
        assert_eq!(folder_name("a\\b:c"), "a_b_c");
    }
}
