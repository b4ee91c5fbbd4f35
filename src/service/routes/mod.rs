//! The handlers, one per endpoint, annotated for utoipa, a file per kind of resource; the files
//! without handlers hold what several share. `service::api_router` lists them all once, and both
//! the router and the OpenAPI document are built from that list, so they cannot disagree.

pub mod defaults;
pub mod events;
pub mod files;
mod heavy;
pub mod jobs;
pub mod list;
mod lookup;
pub mod mission_files;
pub mod ops;
pub mod responses;
pub mod scenes;
mod submit;
mod view;
pub mod web;
