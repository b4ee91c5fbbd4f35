//! (Filled in by the trajectory-engine work.)
