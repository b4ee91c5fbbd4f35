//! Pads as places on the ground. Every drone rests on its pad whenever it is not flying, so a
//! parked drone is an obstacle to the others: a cube of half-side `separation_m` around its pad,
//! which every other drone's sortie is planned around with the safety margin. A sortie thus
//! passes at least `separation_m + margin` from every other pad, at any time.
//!
//! So that each drone can still take off and land, no base (and no point to inspect) may lie
//! within the margin of another drone's cube: two drones never share a pad. Docs: docs/fleet.md.

use crate::math::{Vec3, arr};
use crate::params::FieldIssue;
use crate::scene::collision::CollisionWorld;
use crate::scene::{Obstacle, Scene};

/// A drone's pad: its id and its base.
pub(super) struct Pad<'a> {
    pub(super) id: &'a str,
    pub(super) base: Vec3,
}

/// Distance from `q` to the cube of half-side `half_m` around `pad` (0 inside).
pub(super) fn cube_distance(q: &Vec3, pad: &Vec3, half_m: f64) -> f64 {
    let d = (q - pad).map(|c| (c.abs() - half_m).max(0.0));
    d.norm()
}

/// Whether `q` lies within the safety margin of the cube around `pad`, or inside it.
fn too_close(q: &Vec3, pad: &Vec3, separation_m: f64, margin_m: f64) -> bool {
    let inside = (q - pad).amax() < separation_m;
    inside || cube_distance(q, pad, separation_m) < margin_m
}

/// A base within the margin of another drone's pad cube (the other drone named), and a point
/// to inspect within it while another drone could be sent there.
pub(super) fn pad_issues(
    points: &[(String, Vec3)],
    pointers: &[String],
    drones: &[Pad<'_>],
    separation_m: f64,
    margin_m: f64,
) -> Vec<FieldIssue> {
    let mut issues = Vec::new();
    for (k, d) in drones.iter().enumerate() {
        if let Some(j) =
            (0..k).find(|&j| too_close(&d.base, &drones[j].base, separation_m, margin_m))
        {
            let o = &drones[j];
            issues.push(FieldIssue::new(
                format!("/fleet/{k}/base"),
                format!(
                    "the pad of {} is {:.2} m from the pad of {} (/fleet/{j}/base): a parked drone \
                     keeps others separation_m ({separation_m} m) plus the safety margin \
                     ({margin_m} m) away on every axis, and each drone rests on its pad for the \
                     whole mission, so two drones cannot share a pad",
                    d.id,
                    (d.base - o.base).norm(),
                    o.id
                ),
            ));
        }
    }
    if drones.len() > 1 {
        for ((id, q), ptr) in points.iter().zip(pointers) {
            if let Some(d) = drones
                .iter()
                .find(|d| too_close(q, &d.base, separation_m, margin_m))
            {
                issues.push(FieldIssue::new(
                    ptr.clone(),
                    format!(
                        "point {id} is within separation_m plus the safety margin of the pad of \
                         {}, where that drone is parked whenever it is not flying",
                        d.id
                    ),
                ));
            }
        }
    }
    issues
}

/// Per drone: the scene its sorties are planned in (the other drones' pad cubes added as
/// obstacles) and its collision world.
pub(super) struct PadWorlds {
    scenes: Vec<Scene>,
    worlds: Vec<CollisionWorld>,
}

impl PadWorlds {
    /// The scenes of every drone; none differs from `scene` when `separation_m` is 0.
    pub(super) fn new(
        scene: &Scene,
        drones: &[Pad<'_>],
        separation_m: f64,
    ) -> Result<Self, String> {
        let mut scenes = Vec::with_capacity(drones.len());
        let mut worlds = Vec::with_capacity(drones.len());
        for (k, d) in drones.iter().enumerate() {
            let mut s = scene.clone();
            if separation_m > 0.0 {
                for (j, o) in drones.iter().enumerate() {
                    if j != k && o.base != d.base {
                        s.obstacles.push(Obstacle::Box {
                            name: Some(format!("pad of {}", o.id)),
                            center: arr(&o.base),
                            half_extents: [separation_m; 3],
                            yaw_deg: None,
                            quaternion: None,
                        });
                    }
                }
            }
            let w = CollisionWorld::new(&s).map_err(|e| e.message)?;
            scenes.push(s);
            worlds.push(w);
        }
        Ok(Self { scenes, worlds })
    }

    pub(super) fn scene(&self, drone: usize) -> &Scene {
        &self.scenes[drone]
    }

    pub(super) fn world(&self, drone: usize) -> &CollisionWorld {
        &self.worlds[drone]
    }
}
