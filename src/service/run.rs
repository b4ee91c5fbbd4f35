//! Running one job's work on the calling thread, and turning what it returned (or how it
//! panicked) into the job's final status, output and problem. Every store's workers share this.

use super::error::{ApiError, FieldProblem, Problem};
use super::job::{JobStatus, Output, PreparedJob};
use super::metrics::Registry;
use crate::cancel::{Cancel, Stop};
use crate::pipeline::{self, PlanError, Stage};
use axum::http::StatusCode;
use std::sync::Arc;
use std::time::Instant;

/// The problem a failed job carries.
pub fn plan_error_problem(e: &PlanError) -> Problem {
    match e {
        PlanError::Invalid(issues) => ApiError::Validation(
            issues
                .iter()
                .map(|i| FieldProblem {
                    pointer: i.pointer.clone(),
                    message: i.message.clone(),
                })
                .collect(),
        )
        .problem(),
        PlanError::Infeasible { pointer, message } => {
            let p = Problem::new(
                StatusCode::UNPROCESSABLE_ENTITY,
                "infeasible",
                "The plan is not feasible",
                message.clone(),
            );
            match pointer {
                Some(ptr) => p.with_errors(vec![FieldProblem {
                    pointer: ptr.clone(),
                    message: message.clone(),
                }]),
                None => p,
            }
        }
        PlanError::Stopped(Stop::TimedOut) => Problem::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            "time-limit",
            "The job ran out of time",
            "the job exceeded the per-job time limit; simplify the request (fewer points, coarser grid)",
        ),
        PlanError::Stopped(Stop::Cancelled) => Problem::new(
            StatusCode::CONFLICT,
            "cancelled",
            "The job was cancelled",
            "cancelled by request",
        ),
    }
}

/// Test-only fault injection: a scene with this name panics inside the job.
#[cfg(test)]
pub const PANIC_SCENE: &str = "__quayplan_test_panic__";

/// Runs one job's work on this thread, reporting progress; the body every store's workers share.
pub(crate) fn run_work(
    work: &PreparedJob,
    progress: &dyn Fn(Stage, f64),
    metrics: &Registry,
    cancel: &Cancel,
) -> Result<Output, PlanError> {
    let started = Instant::now();
    let out = match work {
        PreparedJob::Plan(p) => {
            #[cfg(test)]
            if p.scene.name.as_deref() == Some(PANIC_SCENE) {
                panic!("injected fault");
            }
            let r = pipeline::run(p, progress, cancel)?;
            for (stage, ms) in &r.timing_ms {
                if stage != "total" {
                    metrics.stage_duration(stage, ms / 1e3);
                }
            }
            Output::Plan(Arc::new(r))
        }
        PreparedJob::Comparison(c) => {
            Output::Comparison(Arc::new(pipeline::run_compare(c, progress, cancel)?))
        }
        PreparedJob::Mission(m) => {
            Output::Mission(Arc::new(crate::mission::run(m, progress, cancel)?))
        }
    };
    metrics.stage_duration("job", started.elapsed().as_secs_f64());
    Ok(out)
}

/// A job's final status, output and problem from what its run returned (or how it panicked).
pub(crate) fn outcome(
    id: &str,
    result: std::thread::Result<Result<Output, PlanError>>,
) -> (JobStatus, Option<Output>, Option<Problem>) {
    match result {
        Ok(Ok(o)) => (JobStatus::Succeeded, Some(o), None),
        Ok(Err(PlanError::Stopped(Stop::Cancelled))) => (JobStatus::Cancelled, None, None),
        Ok(Err(e)) => (JobStatus::Failed, None, Some(plan_error_problem(&e))),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            tracing::error!(job = %id, panic = %msg, "job panicked; the worker carries on");
            (JobStatus::Failed, None, Some(ApiError::Internal.problem()))
        }
    }
}
