//! PLACEHOLDER (replaced by the scene work at merge).
use super::Scene;
#[derive(Default)]
pub struct Limits {}
pub struct FieldError {
    pub pointer: String,
    pub message: String,
}
pub fn validate(_s: &Scene, _l: &Limits) -> Vec<FieldError> {
    todo!()
}
