//! The work of jobs on this replica: what a handler prepared for its own workers, what it hands a
//! direct-run thread, and a stored request parsed and prepared again on the replica that took it.

use crate::cancel::Cancel;
use crate::pipeline::{self, PlanError};
use crate::request::{CompareRequest, PlanRequest};
use crate::scene::Scene;
use crate::service::budget::{self, Permit};
use crate::service::job::{JobKind, PreparedJob, Progress};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// A job's prepared work is kept for this replica's own worker at most this long.
const PREPARED_KEEP: Duration = Duration::from_secs(10);
/// Inputs above this are not kept (the worker parses the stored request instead).
pub const PREPARED_MAX_BYTES: usize = 2 * budget::JOB_INPUT_FIXED_BYTES;

/// The work a handler of this replica prepared for a job it queued, with its memory permit.
pub struct PreparedWork {
    pub id: String,
    pub work: PreparedJob,
    pub hold: Option<Permit>,
    pub at: Instant,
}

/// Work prepared by this replica's handlers, for its own workers (newest last).
#[derive(Default)]
pub struct PreparedCache {
    list: VecDeque<PreparedWork>,
}

impl PreparedCache {
    /// The prepared work for `id`, if there is any (dropping stale ones).
    pub fn take(&mut self, id: &str) -> Option<PreparedWork> {
        let l = &mut self.list;
        l.retain(|w| w.at.elapsed() < PREPARED_KEEP);
        let i = l.iter().position(|w| w.id == id)?;
        l.remove(i)
    }

    /// Keeps `work`, dropping stale ones and the oldest beyond `max` - 1.
    pub fn keep(&mut self, work: PreparedWork, max: usize) {
        let l = &mut self.list;
        l.retain(|w| w.at.elapsed() < PREPARED_KEEP);
        while l.len() >= max {
            l.pop_front();
        }
        l.push_back(work);
    }
}

/// A job handed to a direct-run thread.
pub struct DirectRun {
    pub id: String,
    /// Its tenant (whose share of the slots it holds).
    pub tenant: String,
    pub work: PreparedJob,
    pub hold: Option<Permit>,
    pub cancel: Cancel,
    /// Where the submit script's answer comes: the job's stream entry, or `None`: not ours.
    pub entry: std::sync::mpsc::Receiver<Option<String>>,
}

pub fn kind_of(work: &PreparedJob) -> JobKind {
    match work {
        PreparedJob::Plan(_) => JobKind::Plan,
        PreparedJob::Comparison(_) => JobKind::Comparison,
        PreparedJob::Mission(_) => JobKind::Mission,
    }
}

/// The scene the work runs in (kept in a succeeded job's record).
pub fn scene_of(work: &PreparedJob) -> Scene {
    match work {
        PreparedJob::Plan(p) => p.scene.clone(),
        PreparedJob::Comparison(c) => c.scene.clone(),
        PreparedJob::Mission(m) => m.scene().clone(),
    }
}

/// Parses the stored request body and prepares it, as the handler did on the replica that took it.
pub fn prepare(kind: JobKind, body: &[u8]) -> Result<PreparedJob, PlanError> {
    let invalid = |e: serde_json::Error| {
        PlanError::Invalid(vec![crate::request::FieldIssue::new(
            "",
            format!("the stored request does not parse: {e}"),
        )])
    };
    Ok(match kind {
        JobKind::Plan => {
            let req: PlanRequest = serde_json::from_slice(body).map_err(invalid)?;
            PreparedJob::Plan(Box::new(pipeline::prepare(&req)?))
        }
        JobKind::Comparison => {
            let req: CompareRequest = serde_json::from_slice(body).map_err(invalid)?;
            PreparedJob::Comparison(Box::new(pipeline::prepare_compare(&req)?))
        }
        JobKind::Mission => {
            let req: crate::mission::MissionRequest =
                serde_json::from_slice(body).map_err(invalid)?;
            PreparedJob::Mission(Box::new(crate::mission::prepare(&req)?))
        }
    })
}

/// The memory a prepared job's input holds (as the handler counts it; the default scene's own
/// share is counted too, a slight over-estimate).
pub fn work_input_bytes(work: &PreparedJob) -> usize {
    match work {
        PreparedJob::Plan(p) => budget::job_input_bytes(Some(&p.scene), 1),
        PreparedJob::Comparison(c) => budget::job_input_bytes(Some(&c.scene), c.runs.len()),
        PreparedJob::Mission(m) => budget::job_input_bytes(Some(m.scene()), budget::MISSION_RUNS),
    }
}

/// One progress report of a run, on its way to the job hash.
pub struct ProgressReport {
    pub id: String,
    /// The run's attempt (its fencing token).
    pub attempt: i64,
    pub progress: Progress,
}
