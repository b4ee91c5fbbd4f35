//! Unit tests that need the test-only fault-injection hook (compiled in only under cfg(test)).

use super::job::{JobKind, JobStatus, PreparedJob};
use super::run::PANIC_SCENE;
use super::{AppState, ServiceConfig, app};
use crate::pipeline;
use crate::request::PlanRequest;
use axum::body::Body;
use axum::http::Request;
use std::sync::Arc;
use std::time::Duration;
use tower::ServiceExt;

fn wait_final(state: &AppState, id: &str) -> JobStatus {
    for _ in 0..2000 {
        let s = state.jobs.get(id).unwrap();
        if s.status.is_final() {
            return s.status;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    panic!("job {id} did not finish");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_panicking_job_fails_with_500_and_the_worker_keeps_serving() {
    let state = AppState::new(ServiceConfig {
        workers: 1,
        queue: 4,
        ..ServiceConfig::default()
    });
    let mut bad = pipeline::prepare(&PlanRequest::default()).unwrap();
    bad.scene.name = Some(PANIC_SCENE.into());
    let id = state
        .jobs
        .submit(JobKind::Plan, PreparedJob::Plan(Box::new(bad)), None)
        .unwrap();
    let st = state.clone();
    let idc = id.clone();
    let status = tokio::task::spawn_blocking(move || wait_final(&st, &idc))
        .await
        .unwrap();
    assert_eq!(status, JobStatus::Failed);
    // Over HTTP the job carries a 500 problem that leaks nothing.
    let res = app(state.clone())
        .oneshot(
            Request::get(format!("/v1/plans/{id}"))
                .body(Body::empty())
                .unwrap(),
        )
        .await
        .unwrap();
    assert_eq!(res.status(), 200);
    let bytes = axum::body::to_bytes(res.into_body(), 1 << 20)
        .await
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    assert_eq!(v["status"], "failed");
    assert_eq!(v["error"]["status"], 500);
    assert!(!v.to_string().contains("injected fault"));
    // The same single worker still plans.
    let good = pipeline::prepare(&PlanRequest {
        method: Some(crate::pipeline::Method::Uqp),
        ..Default::default()
    })
    .unwrap();
    let id2 = state
        .jobs
        .submit(
            JobKind::Plan,
            PreparedJob::Plan(Box::new(good)),
            Some(Arc::new(crate::scene::quay_crane::default_scene())),
        )
        .unwrap();
    let st = state.clone();
    let status = tokio::task::spawn_blocking(move || wait_final(&st, &id2))
        .await
        .unwrap();
    assert_eq!(status, JobStatus::Succeeded);
    assert!(state.jobs.ready());
    let metrics = state.metrics.render();
    assert!(metrics.contains(r#"quayplan_jobs_finished_total{kind="plan",status="failed"} 1"#));
}
