//! Starts the real server on 127.0.0.1:0 for integration tests.
#![allow(dead_code)]

use quayplan::service::{AppState, ServiceConfig, serve_on};
use std::time::Duration;
use tokio::sync::oneshot;

pub struct Server {
    pub base: String,
    pub state: AppState,
    stop: Option<oneshot::Sender<()>>,
    pub handle: tokio::task::JoinHandle<std::io::Result<()>>,
}

impl Server {
    pub async fn start(cfg: ServiceConfig) -> Server {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let base = format!("http://{}", listener.local_addr().unwrap());
        let state = AppState::new(cfg);
        let (tx, rx) = oneshot::channel::<()>();
        let handle = tokio::spawn(serve_on(listener, state.clone(), async move {
            let _ = rx.await;
        }));
        Server {
            base,
            state,
            stop: Some(tx),
            handle,
        }
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{}", self.base, path)
    }

    /// Triggers the graceful shutdown and waits for the server to return.
    pub async fn shutdown(mut self) -> std::io::Result<()> {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        tokio::time::timeout(Duration::from_secs(60), self.handle)
            .await
            .expect("server stopped in time")
            .unwrap()
    }

    pub fn trigger_shutdown(&mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
    }
}

pub fn small(workers: usize, queue: usize) -> ServiceConfig {
    ServiceConfig {
        workers,
        queue,
        ..ServiceConfig::default()
    }
}

pub fn client() -> reqwest::Client {
    reqwest::Client::builder()
        .timeout(Duration::from_secs(90))
        .build()
        .unwrap()
}

/// Polls a job until it is final.
pub async fn poll_final(c: &reqwest::Client, url: &str) -> serde_json::Value {
    for _ in 0..1200 {
        let v: serde_json::Value = c.get(url).send().await.unwrap().json().await.unwrap();
        let s = v["status"].as_str().unwrap_or("");
        if !matches!(s, "queued" | "running") {
            return v;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!("job at {url} did not finish");
}

/// POSTs `body` as JSON.
pub async fn post_json(
    c: &reqwest::Client,
    url: &str,
    body: &serde_json::Value,
) -> reqwest::Response {
    c.post(url).json(body).send().await.unwrap()
}

/// POSTs raw bytes or text declared as JSON (bodies a `Value` cannot make: too big, broken).
pub async fn post_body(
    c: &reqwest::Client,
    url: &str,
    body: impl Into<reqwest::Body>,
) -> reqwest::Response {
    c.post(url)
        .header("content-type", "application/json")
        .body(body)
        .send()
        .await
        .unwrap()
}

/// GETs `url` and answers its body as text, whatever the status.
pub async fn get_text(c: &reqwest::Client, url: &str) -> String {
    c.get(url).send().await.unwrap().text().await.unwrap()
}

/// GETs `url` and parses the answer as JSON, whatever the status.
pub async fn get_json(c: &reqwest::Client, url: &str) -> serde_json::Value {
    c.get(url).send().await.unwrap().json().await.unwrap()
}

/// The JSON pointers of a problem's `errors`, in order.
pub fn pointers(problem: &serde_json::Value) -> Vec<&str> {
    problem["errors"]
        .as_array()
        .expect("a problem with errors")
        .iter()
        .map(|e| e["pointer"].as_str().expect("a pointer per error"))
        .collect()
}
