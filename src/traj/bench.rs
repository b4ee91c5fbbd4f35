//! PLACEHOLDER (replaced by the trajectory-engine work at merge).
use super::Solver;
#[derive(serde::Serialize, Debug)]
pub struct BenchResult {
    pub segments: usize,
    pub solver: Solver,
    pub seconds: f64,
    pub us_per_segment: f64,
}
pub fn uqp(_segments: usize, _solver: Solver, _repeats: usize, _seed: u64) -> BenchResult {
    todo!()
}
