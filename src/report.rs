//! Text reports for people: comparison tables shaped like the paper's, the plan benchmark, and the
//! health probe used by `quayplan healthcheck`.

use crate::cancel::Cancel;
use crate::pipeline::{self, ComparisonResult, Method};
use crate::request::{ParamsInput, PlanRequest};
use serde::Serialize;
use std::fmt::Write;
use std::time::Instant;

/// The paper's Table 3 (averages over 5 trials): collisions, delta_dF, max deviation, length.
pub const PAPER_TABLE3: [(&str, [f64; 4]); 4] = [
    ("Paper UQP, average", [2.2, 5.03, 31.41, 1028.58]),
    ("Paper proposed, average", [0.8, 0.97, 10.73, 834.01]),
    ("Paper UQP, maximum", [4.0, 5.36, 42.31, 1050.10]),
    ("Paper proposed, maximum", [2.0, 1.20, 22.47, 876.04]),
];

/// The paper's Table 5: share of deviations per 5 m bin, UQP ("previous") and proposed ("improved").
pub const PAPER_TABLE5: [(&str, [f64; 5]); 2] = [
    ("Paper UQP", [64.91, 16.32, 10.29, 4.44, 4.04]),
    ("Paper proposed", [100.0, 0.0, 0.0, 0.0, 0.0]),
];

/// Tables 2, 3 and 5 for a comparison, with the paper's figures beside ours.
pub fn comparison_tables(r: &ComparisonResult) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "Table 2: every trial (seed = {} + k)", r.seed);
    let _ = writeln!(
        o,
        "{:<22} {:>10} {:>11} {:>12} {:>11} {:>10} {:>11}",
        "method / trial",
        "collisions",
        "dF (m)",
        "max dev (m)",
        "length (m)",
        "time (s)",
        "clear (m)"
    );
    for m in &r.methods {
        for (k, t) in m.trials.iter().enumerate() {
            let name = format!("{} {}", m.method.as_str(), k + 1);
            match (&t.metrics, &t.error) {
                (Some(x), _) => {
                    let _ = writeln!(
                        o,
                        "{:<22} {:>10} {:>11.2} {:>12.2} {:>11.2} {:>10.1} {:>11}",
                        name,
                        x.collisions_detected,
                        x.mean_deviation_m,
                        x.max_deviation_m,
                        x.length_m,
                        x.duration_s,
                        x.min_clearance_m
                            .map_or("none".to_string(), |c| format!("{c:.2}"))
                    );
                }
                (None, e) => {
                    let _ = writeln!(o, "{:<22} failed: {}", name, e.as_deref().unwrap_or("?"));
                }
            }
        }
    }
    let _ = writeln!(o, "\nTable 3: averages and maxima, ours beside the paper's");
    let _ = writeln!(
        o,
        "{:<26} {:>10} {:>9} {:>12} {:>11}",
        "", "collisions", "dF (m)", "max dev (m)", "length (m)"
    );
    for m in &r.methods {
        for (label, s) in [("average", &m.average), ("maximum", &m.maximum)] {
            let _ = writeln!(
                o,
                "{:<26} {:>10.1} {:>9.2} {:>12.2} {:>11.2}",
                format!("{} {label}", m.method.as_str()),
                s.collisions_detected,
                s.mean_deviation_m,
                s.max_deviation_m,
                s.length_m
            );
        }
    }
    for (label, v) in PAPER_TABLE3 {
        let _ = writeln!(
            o,
            "{:<26} {:>10.1} {:>9.2} {:>12.2} {:>11.2}",
            label, v[0], v[1], v[2], v[3]
        );
    }
    let _ = writeln!(
        o,
        "\nTable 5: share of deviations per bin (%), average over trials"
    );
    let edges = &r.params.histogram_edges_m;
    let head: Vec<String> = (0..edges.len())
        .map(|b| match edges.get(b + 1) {
            Some(h) => format!("{}-{}", edges[b], h),
            None => format!(">{}", edges[b]),
        })
        .collect();
    let _ = write!(o, "{:<26}", "");
    for h in &head {
        let _ = write!(o, " {h:>8}");
    }
    let _ = writeln!(o);
    for m in &r.methods {
        let ok: Vec<_> = m.trials.iter().filter_map(|t| t.metrics.as_ref()).collect();
        let _ = write!(o, "{:<26}", m.method.as_str());
        for b in 0..edges.len() {
            let share = ok
                .iter()
                .map(|x| x.deviation_histogram.get(b).map_or(0.0, |h| h.share))
                .sum::<f64>()
                / ok.len().max(1) as f64;
            let _ = write!(o, " {:>8.2}", 100.0 * share);
        }
        let _ = writeln!(o);
    }
    if edges.as_slice() == [0.0, 5.0, 10.0, 15.0, 20.0] {
        for (label, v) in PAPER_TABLE5 {
            let _ = write!(o, "{label:<26}");
            for x in v {
                let _ = write!(o, " {x:>8.2}");
            }
            let _ = writeln!(o);
        }
    }
    o
}

/// `quayplan bench plan --json`.
#[derive(Clone, Debug, Serialize)]
pub struct PlanBench {
    pub method: String,
    pub runs: usize,
    pub median_ms: f64,
    pub min_ms: f64,
    pub max_ms: f64,
    /// Median per stage, from the plan's own timing.
    pub stage_median_ms: std::collections::BTreeMap<String, f64>,
    /// The planned flight, its time-optimal reference and their ratio (issue 16).
    pub flight_s: f64,
    pub reference_s: f64,
    pub flight_over_reference: f64,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        0.0
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Times the whole default-scene plan (prepare excluded: it is request validation) on this thread.
pub fn bench_plan(method: Method, repeats: usize) -> Result<PlanBench, String> {
    let req = PlanRequest {
        method: Some(method),
        params: Some(ParamsInput::default()),
        ..Default::default()
    };
    let prepared = pipeline::prepare(&req).map_err(|e| e.to_string())?;
    let cancel = Cancel::new();
    // One warm-up run.
    let warm = pipeline::run(&prepared, &|_, _| {}, &cancel).map_err(|e| e.to_string())?;
    let (flight_s, reference_s) = (warm.metrics.duration_s, warm.metrics.reference_duration_s);
    let mut times = Vec::with_capacity(repeats);
    let mut stages: std::collections::BTreeMap<String, Vec<f64>> = Default::default();
    for _ in 0..repeats {
        let t0 = Instant::now();
        let r = pipeline::run(&prepared, &|_, _| {}, &cancel).map_err(|e| e.to_string())?;
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        for (k, v) in r.timing_ms {
            stages.entry(k).or_default().push(v);
        }
    }
    let min_ms = times.iter().cloned().fold(f64::INFINITY, f64::min);
    let max_ms = times.iter().cloned().fold(0.0, f64::max);
    Ok(PlanBench {
        method: method.as_str().into(),
        runs: repeats,
        median_ms: median(&mut times),
        min_ms,
        max_ms,
        stage_median_ms: stages
            .into_iter()
            .map(|(k, mut v)| (k, median(&mut v)))
            .collect(),
        flight_s,
        reference_s,
        flight_over_reference: flight_s / reference_s,
    })
}

/// GET an `http://host:port/path` URL and return the status code (plain HTTP/1.1, no TLS): enough
/// for a container to probe itself without curl.
pub async fn http_get_status(url: &str) -> Result<u16, String> {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let rest = url
        .strip_prefix("http://")
        .ok_or_else(|| format!("{url}: only http:// URLs are supported"))?;
    let (authority, path) = match rest.find('/') {
        Some(i) => (&rest[..i], &rest[i..]),
        None => (rest, "/"),
    };
    let mut s = tokio::net::TcpStream::connect(authority)
        .await
        .map_err(|e| format!("{authority}: {e}"))?;
    let req = format!(
        "GET {path} HTTP/1.1\r\nHost: {authority}\r\nConnection: close\r\nUser-Agent: quayplan-healthcheck\r\n\r\n"
    );
    s.write_all(req.as_bytes())
        .await
        .map_err(|e| e.to_string())?;
    let mut buf = Vec::new();
    let mut chunk = [0u8; 1024];
    loop {
        let n = s.read(&mut chunk).await.map_err(|e| e.to_string())?;
        buf.extend_from_slice(&chunk[..n]);
        if n == 0 || buf.len() > 64 * 1024 || buf.windows(2).any(|w| w == b"\r\n") {
            break;
        }
    }
    let line = String::from_utf8_lossy(&buf);
    let status = line
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .ok_or_else(|| "not an HTTP answer".to_string())?;
    Ok(status)
}
