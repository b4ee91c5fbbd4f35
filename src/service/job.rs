//! What a job is: its kind, status and progress, the prepared input it runs, the output it
//! produces, the snapshot clients see of it, and its id.

use super::error::Problem;
use crate::mission::{MissionResult, PreparedMission};
use crate::pipeline::{ComparisonResult, PlanResult, Prepared, PreparedCompare, Stage};
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Duration;
use utoipa::ToSchema;

/// Where a job is in its life.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobStatus {
    Queued,
    Running,
    Succeeded,
    Failed,
    Cancelled,
    Expired,
}

impl JobStatus {
    pub fn is_final(self) -> bool {
        !matches!(self, JobStatus::Queued | JobStatus::Running)
    }
    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Queued => "queued",
            JobStatus::Running => "running",
            JobStatus::Succeeded => "succeeded",
            JobStatus::Failed => "failed",
            JobStatus::Cancelled => "cancelled",
            JobStatus::Expired => "expired",
        }
    }
}

/// Which resource a job belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobKind {
    Plan,
    Comparison,
    Mission,
}

impl JobKind {
    pub fn collection(self) -> &'static str {
        match self {
            JobKind::Plan => "plans",
            JobKind::Comparison => "comparisons",
            JobKind::Mission => "missions",
        }
    }

    /// The singular name, for labels and messages ("plan", "comparison", "mission").
    pub fn as_str(self) -> &'static str {
        match self {
            JobKind::Plan => "plan",
            JobKind::Comparison => "comparison",
            JobKind::Mission => "mission",
        }
    }
}

/// The stage and the fraction done, 0..1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Progress {
    pub stage: Stage,
    pub fraction: f64,
}

/// What a finished job produced.
#[derive(Clone, Debug)]
pub enum Output {
    Plan(Arc<PlanResult>),
    Comparison(Arc<ComparisonResult>),
    Mission(Arc<MissionResult>),
    /// A result read back from a shared store (Redis) and kept as the JSON it was stored as: the
    /// job's view sends it as it is, and only a route that needs its fields (exports, plots,
    /// events) parses it ([`Output::typed`]).
    Stored(Arc<StoredOutput>),
}

/// A stored result's JSON, as written by the replica that ran the job: the serialization of its
/// typed result, so the view built from it is byte for byte the one that replica would send.
#[derive(Debug)]
pub struct StoredOutput {
    pub kind: JobKind,
    pub json: Vec<u8>,
}

impl Output {
    /// The kind of job whose result this is.
    pub fn kind(&self) -> JobKind {
        match self {
            Output::Plan(_) => JobKind::Plan,
            Output::Comparison(_) => JobKind::Comparison,
            Output::Mission(_) => JobKind::Mission,
            Output::Stored(s) => s.kind,
        }
    }

    /// The typed result: itself, or a stored one parsed (`None` when its JSON does not parse as
    /// its kind's result).
    pub fn typed(&self) -> Option<Output> {
        let Output::Stored(s) = self else {
            return Some(self.clone());
        };
        let text = &s.json;
        let parsed = match s.kind {
            JobKind::Plan => serde_json::from_slice(text).map(|p| Output::Plan(Arc::new(p))),
            JobKind::Comparison => {
                serde_json::from_slice(text).map(|c| Output::Comparison(Arc::new(c)))
            }
            JobKind::Mission => serde_json::from_slice(text).map(|m| Output::Mission(Arc::new(m))),
        };
        parsed
            .map_err(|e| tracing::error!(error = %e, "a stored result does not parse"))
            .ok()
    }
}

/// A job's prepared input: the request checked and made ready to run.
pub enum PreparedJob {
    Plan(Box<Prepared>),
    Comparison(Box<PreparedCompare>),
    Mission(Box<PreparedMission>),
}

/// A snapshot of one job.
#[derive(Clone, Debug)]
pub struct Snapshot {
    pub id: String,
    pub kind: JobKind,
    pub status: JobStatus,
    pub progress: Progress,
    pub output: Option<Output>,
    pub error: Option<Problem>,
    pub scene: Option<Arc<Scene>>,
    /// The runs of the job so far (its fencing token: a run writes only while its attempt is
    /// the job's latest); 0 while it waits for its first.
    pub attempts: u32,
}

/// Pool and table settings.
#[derive(Clone, Debug)]
pub struct JobConfig {
    pub workers: usize,
    pub queue: usize,
    pub job_timeout: Duration,
    pub result_ttl: Duration,
    /// Finished jobs kept at most (oldest evicted first).
    pub max_finished: usize,
    /// Estimated bytes the finished jobs (results and scenes) may hold together; past it the oldest
    /// are evicted, as for `max_finished`. The newest finished job is always kept.
    pub max_retained_bytes: usize,
    /// Queued plus running jobs one tenant may have at once (0: no cap).
    pub tenant_quota: usize,
    /// How long after another tenant was last active the last free worker stays reserved for
    /// it ([`super::reserve`]); zero turns the reserve off.
    pub reserve_window: Duration,
}

/// Why a job was not accepted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SubmitError {
    QueueFull,
    /// The idempotency key was used before with another body (422).
    KeyReused,
    /// The tenant has this many jobs queued or running already (429).
    TenantQuota {
        limit: usize,
    },
    /// The shared store (Redis) is out of memory: 503 `store-full`.
    StoreFull,
    ShuttingDown,
    /// The shared store (Redis) cannot be reached: retry later.
    Unavailable,
}

/// A cheap estimate of the heap a finished snapshot holds: its result (trajectory segments, route,
/// simulated samples, comparison trials) and its scene (obstacles, meshes, points). Within a small
/// factor of the truth, which is all the byte budget needs.
pub fn snapshot_bytes(s: &Snapshot) -> usize {
    use std::mem::size_of;
    let metrics = |m: &crate::eval::Metrics| {
        size_of::<crate::eval::Metrics>()
            + m.deviation_histogram.len() * size_of::<crate::eval::HistogramBin>()
    };
    let params = |p: &crate::pipeline::PlanParams| {
        size_of::<crate::pipeline::PlanParams>()
            + p.histogram_edges_m.len() * 8
            + p.dwell.iter().map(|d| d.len() + 24).sum::<usize>()
    };
    let plan = |p: &PlanResult| {
        size_of::<PlanResult>()
            + params(&p.params)
            + metrics(&p.metrics)
            + p.trajectory.segments.len() * size_of::<crate::traj::Segment>()
            + p.route.waypoints.len() * 24
            + p.route
                .labels
                .iter()
                .map(|l| 24 + l.as_ref().map_or(0, |l| l.len()))
                .sum::<usize>()
            + p.inspections
                .iter()
                .map(|i| size_of::<crate::eval::Inspection>() + i.id.len())
                .sum::<usize>()
            + p.tracking.as_ref().map_or(0, |t| {
                t.samples.len() * size_of::<crate::sim::TrackingSample>()
            })
            + p.timing_ms.keys().map(|k| k.len() + 64).sum::<usize>()
    };
    let output = match &s.output {
        None => 0,
        Some(Output::Plan(p)) => plan(p),
        Some(Output::Stored(j)) => size_of::<StoredOutput>() + j.json.len(),
        // A mission holds one full plan per sortie, plus the sortie's names and points.
        Some(Output::Mission(m)) => {
            size_of::<MissionResult>()
                + m.sorties
                    .iter()
                    .map(|s| {
                        size_of::<crate::mission::Sortie>()
                            + s.drone.len()
                            + s.points.iter().map(|p| p.len() + 24).sum::<usize>()
                            + plan(&s.plan)
                    })
                    .sum::<usize>()
                + m.timing_ms.keys().map(|k| k.len() + 64).sum::<usize>()
        }
        Some(Output::Comparison(c)) => {
            size_of::<ComparisonResult>()
                + params(&c.params)
                + c.methods
                    .iter()
                    .flat_map(|m| &m.trials)
                    .map(|t| {
                        size_of::<crate::pipeline::Trial>()
                            + t.metrics.as_ref().map_or(0, metrics)
                            + t.error.as_ref().map_or(0, |e| e.len())
                    })
                    .sum::<usize>()
        }
    };
    let error = s.error.as_ref().map_or(0, |p| {
        size_of::<Problem>()
            + p.detail.len()
            + p.title.len()
            + p.type_uri.len()
            + p.errors
                .iter()
                .map(|f| 48 + f.pointer.len() + f.message.len())
                .sum::<usize>()
    });
    let scene = s.scene.as_ref().map_or(0, |sc| {
        size_of::<Scene>()
            + super::budget::obstacle_bytes(&sc.obstacles)
            + sc.vulnerable_points.len() * (size_of::<crate::scene::VulnerablePoint>() + 8)
    });
    size_of::<Snapshot>() + s.id.len() + output + error + scene
}

/// A job id: a UUID v4, 122 random bits from the operating system's generator (getrandom), in
/// its hyphenated lowercase form. The id is the only thing between a client and another's
/// results, so it must not be guessable from the time, a counter or the pid.
pub fn new_job_id() -> String {
    uuid::Uuid::new_v4().hyphenated().to_string()
}

#[cfg(test)]
mod id_tests {
    use super::new_job_id;

    #[test]
    fn job_ids_are_uuid_v4_and_unique() {
        let mut seen = std::collections::HashSet::new();
        for _ in 0..10_000 {
            let id = new_job_id();
            let u = uuid::Uuid::parse_str(&id).expect("a UUID");
            assert_eq!(u.get_version(), Some(uuid::Version::Random), "{id}");
            assert_eq!(u.get_variant(), uuid::Variant::RFC4122, "{id}");
            assert_eq!(id, u.hyphenated().to_string(), "canonical lowercase form");
            assert!(seen.insert(id), "duplicate id");
        }
        // Consecutive ids share no long prefix (no counter or clock in them).
        let (a, b) = (new_job_id(), new_job_id());
        assert_ne!(a[..8], b[..8]);
    }
}
