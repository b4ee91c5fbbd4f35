//! The parametric ship-to-shore quay crane and the built-in default scene. (Filled in by the scene work.)

use super::Scene;

pub fn default_scene() -> Scene {
    todo!()
}
