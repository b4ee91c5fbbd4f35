//! quayplan: UAV inspection trajectories around ship-to-shore quay cranes.
//!
//! After Tang, Hou, Claramunt and Hu, "UAV Trajectory Planning in a Port Environment",
//! J. Mar. Sci. Eng. 2020, 8, 592. The flow is one direction:
//! scene -> route -> preprocess -> optimize -> collision loop -> evaluate -> (simulate).

pub mod cancel;
pub mod eval;
pub mod export;
pub mod math;
pub mod pipeline;
pub mod plot;
pub mod report;
pub mod request;
pub mod rng;
pub mod route;
pub mod scene;
pub mod service;
pub mod sim;
pub mod traj;
