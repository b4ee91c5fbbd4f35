//! The job types and the memory queue under the `service::jobs` path the job store imports them
//! by; they live in `job.rs`, `run.rs` and `queue.rs`.

pub use super::job::{
    JobConfig, JobKind, JobStatus, Output, PreparedJob as Work, Progress, Snapshot, StoredOutput,
    SubmitError, new_job_id, snapshot_bytes,
};
pub use super::queue::MemoryQueue as Jobs;
pub use super::run::plan_error_problem;
pub(crate) use super::run::{outcome, run_work};
