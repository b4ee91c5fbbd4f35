//! A small Prometheus text-format registry: counters, gauges and fixed-bucket histograms.
//! Written here rather than pulled in, because the service needs six series and no push gateway.

use super::job::{JobKind, JobStatus};
use axum::http::Method;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::Mutex;

const LATENCY_BUCKETS: [f64; 12] = [
    0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 10.0,
];
const STAGE_BUCKETS: [f64; 12] = [
    0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 1.0, 5.0, 30.0,
];

/// The label everything unknown folds into.
pub const OTHER: &str = "other";
/// Most distinct route labels (the API has about 25 templates).
pub const MAX_ROUTE_LABELS: usize = 64;

/// The method as a label: a standard method, or `other`.
pub fn method_label(m: &Method) -> &'static str {
    match *m {
        Method::GET => "GET",
        Method::HEAD => "HEAD",
        Method::POST => "POST",
        Method::PUT => "PUT",
        Method::DELETE => "DELETE",
        Method::PATCH => "PATCH",
        Method::OPTIONS => "OPTIONS",
        Method::TRACE => "TRACE",
        Method::CONNECT => "CONNECT",
        _ => OTHER,
    }
}

#[derive(Clone, Default)]
struct Histogram {
    counts: Vec<u64>,
    sum: f64,
    count: u64,
}

impl Histogram {
    fn observe(&mut self, buckets: &[f64], v: f64) {
        if self.counts.is_empty() {
            self.counts = vec![0; buckets.len()];
        }
        for (i, b) in buckets.iter().enumerate() {
            if v <= *b {
                self.counts[i] += 1;
            }
        }
        self.sum += v;
        self.count += 1;
    }
}

#[derive(Default)]
struct Inner {
    requests: BTreeMap<(String, &'static str, u16), u64>,
    latency: BTreeMap<String, Histogram>,
    jobs: BTreeMap<(&'static str, &'static str), u64>,
    stages: BTreeMap<String, Histogram>,
    queue_depth: usize,
    running: usize,
}

/// The service's Prometheus registry: request, job, queue and stage series.
#[derive(Default)]
pub struct Registry {
    inner: Mutex<Inner>,
}

fn esc(s: &str) -> String {
    s.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

impl Registry {
    /// Counts one answered request. The labels are bounded by construction: the method is one of
    /// the nine standard ones or `other` (any token is a valid HTTP method, and a client may send
    /// 60 KB of one), and the route is a matched route template (`/v1/plans/{id}`, never the raw
    /// path) or `other`; past [`MAX_ROUTE_LABELS`] templates the rest fold into `other` as well.
    pub fn request(&self, route: Option<&str>, method: &Method, status: u16, seconds: f64) {
        self.request_labelled(route, method_label(method), status, seconds)
    }

    /// [`Registry::request`] with the method already folded by [`method_label`] (the middleware
    /// takes the label before the request moves on, rather than clone a method that may be 60 KB).
    pub fn request_labelled(
        &self,
        route: Option<&str>,
        method: &'static str,
        status: u16,
        seconds: f64,
    ) {
        let mut m = self.inner.lock().unwrap();
        let route = match route {
            Some(r) if m.latency.contains_key(r) || m.latency.len() < MAX_ROUTE_LABELS => r,
            _ => OTHER,
        };
        *m.requests
            .entry((route.to_string(), method, status))
            .or_default() += 1;
        m.latency
            .entry(route.to_string())
            .or_default()
            .observe(&LATENCY_BUCKETS, seconds);
    }

    pub fn job_finished(&self, kind: JobKind, status: JobStatus) {
        let kind = kind.as_str();
        *self
            .inner
            .lock()
            .unwrap()
            .jobs
            .entry((kind, status.as_str()))
            .or_default() += 1;
    }

    pub fn stage_duration(&self, stage: &str, seconds: f64) {
        self.inner
            .lock()
            .unwrap()
            .stages
            .entry(stage.to_string())
            .or_default()
            .observe(&STAGE_BUCKETS, seconds);
    }

    pub fn set_queue(&self, depth: usize, running: usize) {
        let mut m = self.inner.lock().unwrap();
        m.queue_depth = depth;
        m.running = running;
    }

    /// The Prometheus text exposition (version 0.0.4).
    pub fn render(&self) -> String {
        let m = self.inner.lock().unwrap();
        let mut o = String::new();
        let _ = writeln!(
            o,
            "# HELP quayplan_http_requests_total HTTP requests by route, method and status."
        );
        let _ = writeln!(o, "# TYPE quayplan_http_requests_total counter");
        for ((route, method, status), n) in &m.requests {
            let _ = writeln!(
                o,
                "quayplan_http_requests_total{{route=\"{}\",method=\"{}\",status=\"{status}\"}} {n}",
                esc(route),
                esc(method)
            );
        }
        hist(
            &mut o,
            "quayplan_http_request_duration_seconds",
            "HTTP request latency by route.",
            "route",
            &m.latency,
            &LATENCY_BUCKETS,
        );
        let _ = writeln!(
            o,
            "# HELP quayplan_jobs_finished_total Jobs by kind and final status."
        );
        let _ = writeln!(o, "# TYPE quayplan_jobs_finished_total counter");
        for ((kind, status), n) in &m.jobs {
            let _ = writeln!(
                o,
                "quayplan_jobs_finished_total{{kind=\"{kind}\",status=\"{status}\"}} {n}"
            );
        }
        let _ = writeln!(o, "# HELP quayplan_queue_depth Jobs waiting for a worker.");
        let _ = writeln!(o, "# TYPE quayplan_queue_depth gauge");
        let _ = writeln!(o, "quayplan_queue_depth {}", m.queue_depth);
        let _ = writeln!(o, "# HELP quayplan_jobs_running Jobs on a worker now.");
        let _ = writeln!(o, "# TYPE quayplan_jobs_running gauge");
        let _ = writeln!(o, "quayplan_jobs_running {}", m.running);
        hist(
            &mut o,
            "quayplan_plan_stage_duration_seconds",
            "Planning time per pipeline stage (\"job\" is the whole job).",
            "stage",
            &m.stages,
            &STAGE_BUCKETS,
        );
        o
    }
}

fn hist(
    o: &mut String,
    name: &str,
    help: &str,
    label: &str,
    series: &BTreeMap<String, Histogram>,
    buckets: &[f64],
) {
    let _ = writeln!(o, "# HELP {name} {help}");
    let _ = writeln!(o, "# TYPE {name} histogram");
    for (key, h) in series {
        let key = esc(key);
        for (i, b) in buckets.iter().enumerate() {
            let _ = writeln!(
                o,
                "{name}_bucket{{{label}=\"{key}\",le=\"{b}\"}} {}",
                h.counts.get(i).copied().unwrap_or(0)
            );
        }
        let _ = writeln!(
            o,
            "{name}_bucket{{{label}=\"{key}\",le=\"+Inf\"}} {}",
            h.count
        );
        let _ = writeln!(o, "{name}_sum{{{label}=\"{key}\"}} {}", h.sum);
        let _ = writeln!(o, "{name}_count{{{label}=\"{key}\"}} {}", h.count);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hostile_methods_and_paths_fold_into_other() {
        let m = Registry::default();
        for i in 0..500 {
            let token = format!("X{}{i}", "A".repeat(1000));
            let method = Method::from_bytes(token.as_bytes()).unwrap();
            m.request(None, &method, 404, 0.001);
            m.request(Some("/v1/plans/{id}"), &method, 405, 0.001);
        }
        m.request(Some("/v1/plans/{id}"), &Method::GET, 200, 0.001);
        let text = m.render();
        assert!(!text.contains("AAAA"), "a raw method became a label");
        let series: Vec<&str> = text
            .lines()
            .filter(|l| l.starts_with("quayplan_http_requests_total{"))
            .collect();
        assert_eq!(series.len(), 3, "{series:#?}");
        assert!(text.contains(
            "quayplan_http_requests_total{route=\"other\",method=\"other\",status=\"404\"} 500"
        ));
        assert!(text.contains(
            "quayplan_http_requests_total{route=\"/v1/plans/{id}\",method=\"other\",status=\"405\"} 500"
        ));
        assert!(text.len() < 16 * 1024, "{} bytes", text.len());
    }

    #[test]
    fn route_labels_are_capped() {
        let m = Registry::default();
        for i in 0..1000 {
            m.request(Some(&format!("/r{i}")), &Method::GET, 200, 0.001);
        }
        let text = m.render();
        let routes = text
            .lines()
            .filter(|l| l.starts_with("quayplan_http_requests_total{"))
            .count();
        assert_eq!(routes, MAX_ROUTE_LABELS + 1);
        assert!(text.contains("route=\"other\""));
    }
}
