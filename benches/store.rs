//! The figures of BENCHMARKS.md ("Job store: memory vs Redis"): `cargo bench --bench store`.
//!
//! `?wait` latency of one replica on the memory store against one on Redis (AOF fsync `always`
//! and `everysec`, interleaved), the Redis store's per-step medians from its timing log, and
//! throughput and CPU per job of 2 replicas x 1 worker on Redis against 1 replica x 2 workers in
//! memory. Knobs: `BENCH_N` (latency plans per store, default 60), `BENCH_JOBS` (plans per
//! throughput round, default 40), `BENCH_ROUNDS` (default 3), `QUAYPLAN_BENCH_BIN` (measure
//! another build). Needs `redis-server`; prints a loud SKIPPED without it.

#[path = "../tests/common/mod.rs"]
mod common;
#[path = "../tests/common/redis_bed.rs"]
mod redis_bed;

use redis_bed::*;
use serde_json::json;
use std::path::Path;
use std::time::{Duration, Instant};

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` does not, and a build check should
    // not spend minutes measuring.
    if !std::env::args().any(|a| a == "--bench") {
        eprintln!("benches/store.rs measures only under `cargo bench --bench store`");
        return;
    }
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("a tokio runtime")
        .block_on(store_benchmark());
}

fn p50(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Sequential `POST ?wait` plans: per-request milliseconds (and the job ids, in `ids`).
async fn wait_latencies_ids(
    c: &reqwest::Client,
    url: &str,
    n: usize,
    ids: &mut Vec<String>,
) -> Vec<f64> {
    let mut out = Vec::new();
    for _ in 0..n {
        let t = Instant::now();
        let (s, v) = post(c, url, &json!({"method": "uqp"})).await;
        assert_eq!(s, 200, "{v}");
        out.push(t.elapsed().as_secs_f64() * 1e3);
        ids.push(v["id"].as_str().unwrap_or_default().to_string());
    }
    out
}

async fn wait_latencies(c: &reqwest::Client, url: &str, n: usize) -> Vec<f64> {
    wait_latencies_ids(c, url, n, &mut Vec::new()).await
}

/// The steps the Redis store logs for each job (`quayplan::store::timing`), in order.
const STEPS: [&str; 10] = [
    "accepted",
    "queued",
    "taken",
    "started",
    "prepared",
    "computed",
    "serialized",
    "evaled",
    "woken",
    "stored",
];

/// Per-step medians (ms from the previous step) over the jobs `ids`, from a replica's log.
fn step_medians(log: &Path, ids: &[String]) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let mut at: std::collections::HashMap<(String, String), f64> = Default::default();
    for raw in text
        .lines()
        .filter(|l| l.contains("quayplan::store::timing"))
    {
        // Without colour escapes, should the log have them.
        let mut line = String::new();
        let mut esc = false;
        for ch in raw.chars() {
            match (esc, ch) {
                (false, '\u{1b}') => esc = true,
                (true, 'm') => esc = false,
                (true, _) => {}
                (false, c) => line.push(c),
            }
        }
        let field = |name: &str| {
            line.split_whitespace()
                .find_map(|w| w.strip_prefix(name))
                .map(|v| v.trim_matches('"').to_string())
        };
        if let (Some(job), Some(step), Some(t)) = (field("job="), field("step="), field("t_us="))
            && let Ok(t) = t.parse::<f64>()
        {
            at.entry((job, step)).or_insert(t / 1e3);
        }
    }
    let mut out = Vec::new();
    // A job run at once on the replica that accepted it (`?wait`, a slot free) has no `taken`:
    // it starts from `accepted`, and its `queued` (the submit script's answer) comes while it
    // plans.
    let pairs = STEPS
        .windows(2)
        .map(|w| (w[0], w[1]))
        .chain([("accepted", "started")]);
    for (a, b) in pairs {
        let mut d: Vec<f64> = ids
            .iter()
            .filter_map(|id| {
                let ta = at.get(&(id.clone(), a.to_string()))?;
                let tb = at.get(&(id.clone(), b.to_string()))?;
                Some(tb - ta)
            })
            .collect();
        if d.is_empty() {
            out.push(format!("{a}->{b}: n/a"));
        } else {
            out.push(format!("{a}->{b} {:.2}", p50(&mut d)));
        }
    }
    out.join(", ")
}

/// `jobs` plans with simulation (about 0.15 s of CPU each) posted at once, spread over `urls`,
/// each polled to the end: jobs per second.
async fn throughput(c: &reqwest::Client, urls: &[String], jobs: usize) -> f64 {
    let t = Instant::now();
    let mut tasks = Vec::new();
    for k in 0..jobs {
        let (c, url, all) = (c.clone(), urls[k % urls.len()].clone(), urls.to_vec());
        tasks.push(tokio::spawn(async move {
            let body = json!({"method": "uqp", "simulate": true});
            let (s, v) = post(&c, &format!("{url}/v1/plans"), &body).await;
            assert_eq!(s, 202, "{v}");
            let id = v["id"].as_str().unwrap().to_string();
            let polls: Vec<String> = all.iter().map(|u| format!("{u}/v1/plans/{id}")).collect();
            let end = poll_any(&c, &polls, Duration::from_secs(300)).await;
            assert_eq!(end["status"], "succeeded");
        }));
    }
    for t in tasks {
        t.await.unwrap();
    }
    jobs as f64 / t.elapsed().as_secs_f64()
}

/// Jobs each replica has finished (its `quayplan_jobs_finished_total`, all kinds and statuses).
async fn finished_counts(c: &reqwest::Client, r: &[Replica]) -> Vec<u64> {
    let mut out = Vec::new();
    for x in r {
        let m = metrics_text(c, x).await;
        out.push(
            m.lines()
                .filter(|l| l.starts_with("quayplan_jobs_finished_total{"))
                .filter_map(|l| l.rsplit(' ').next()?.parse::<u64>().ok())
                .sum(),
        );
    }
    out
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .unwrap_or_default()
        .split_whitespace()
        .take(3)
        .collect::<Vec<_>>()
        .join(" ")
}

/// CPU seconds (user + system) of each thread of process `pid`, summed by thread name (as
/// `/proc` keeps it: 15 characters), read from `/proc/PID/task/*/stat`.
/// The whole process (threads that ended included) is the entry "".
fn cpu_by_thread(pid: u32) -> std::collections::BTreeMap<String, f64> {
    // pid (comm) state ...: comm may hold spaces, the fields after ')' do not; utime and stime
    // are fields 14 and 15 of the line, 12 and 13 after the comm (clock ticks of 10 ms).
    fn parse(stat: &str) -> Option<(String, f64)> {
        let (open, close) = (stat.find('(')?, stat.rfind(')')?);
        let f: Vec<&str> = stat.get(close + 2..)?.split_whitespace().collect();
        let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
        Some((
            stat[open + 1..close].to_string(),
            (ticks(11) + ticks(12)) / 100.0,
        ))
    }
    let mut out = std::collections::BTreeMap::new();
    if let Some((_, s)) = std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .as_deref()
        .and_then(parse)
    {
        out.insert(String::new(), s);
    }
    for t in std::fs::read_dir(format!("/proc/{pid}/task"))
        .into_iter()
        .flatten()
        .flatten()
    {
        if let Some((name, s)) = std::fs::read_to_string(t.path().join("stat"))
            .ok()
            .as_deref()
            .and_then(parse)
        {
            *out.entry(name).or_insert(0.0) += s;
        }
    }
    out
}

/// CPU milliseconds per job spent between two `cpu_by_thread` readings, by thread name.
fn cpu_per_job(
    before: &std::collections::BTreeMap<String, f64>,
    after: &std::collections::BTreeMap<String, f64>,
    jobs: usize,
) -> String {
    let per_job = |name: &str| {
        (after.get(name).copied().unwrap_or(0.0) - before.get(name).copied().unwrap_or(0.0)) * 1e3
            / jobs as f64
    };
    let parts: Vec<String> = after
        .keys()
        .filter(|n| !n.is_empty() && per_job(n) > 0.0)
        .map(|n| format!("{n} {:.1}", per_job(n)))
        .collect();
    format!("{:.1} ({})", per_job(""), parts.join(", "))
}

/// [`cpu_per_job`] over several (before, after) samples of one process: the sum of their deltas.
type CpuSample = (
    std::collections::BTreeMap<String, f64>,
    std::collections::BTreeMap<String, f64>,
);
fn cpu_per_job_over(samples: &[CpuSample], jobs: usize) -> String {
    let (mut before, mut after) = (
        std::collections::BTreeMap::new(),
        std::collections::BTreeMap::new(),
    );
    for (b, a) in samples {
        for (k, v) in b {
            *before.entry(k.clone()).or_insert(0.0) += v;
        }
        for (k, v) in a {
            *after.entry(k.clone()).or_insert(0.0) += v;
        }
    }
    cpu_per_job(&before, &after, jobs)
}

fn set_fsync(redis: &RedisServer, mode: &str) {
    let _: () = redis::cmd("CONFIG")
        .arg("SET")
        .arg("appendfsync")
        .arg(mode)
        .query(&mut redis.conn())
        .unwrap();
}

/// Both stores run as child processes of the same release binary (only `QUAYPLAN_REDIS_URL`
/// differs). The Redis store is measured with the AOF fsynced on every write (`appendfsync
/// always`, as the deployment runs it) and once a second (`everysec`), in interleaved rounds.
async fn store_benchmark() {
    let n: usize = std::env::var("BENCH_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(60);
    let jobs: usize = std::env::var("BENCH_JOBS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(40);
    let Some((_bed, dir, redis, c)) = setup("bench").await else {
        return;
    };
    let o = Opts {
        job_timeout_s: 60.0,
        lease_margin_s: 10.0,
        queue: 256,
        ..opts()
    };
    println!("load average at start: {}", load_average());
    // Latency at low load: one replica, one worker, one request at a time; interleaved rounds so
    // every configuration sees the same machine load.
    let mem = Replica::start("", &dir, 10, o);
    let red = Replica::start(&redis.url(), &dir, 0, Opts { timing: true, ..o });
    wait_ready(&c, &mem).await;
    wait_ready(&c, &red).await;
    let (mut lm, mut la, mut le) = (Vec::new(), Vec::new(), Vec::new());
    let (mut ia, mut ie) = (Vec::new(), Vec::new());
    let _ = wait_latencies(&c, &mem.url("/v1/plans?wait=60"), 3).await;
    let _ = wait_latencies(&c, &red.url("/v1/plans?wait=60"), 3).await;
    for _ in 0..n / 10 {
        lm.extend(wait_latencies(&c, &mem.url("/v1/plans?wait=60"), 10).await);
        set_fsync(&redis, "always");
        la.extend(wait_latencies_ids(&c, &red.url("/v1/plans?wait=60"), 10, &mut ia).await);
        set_fsync(&redis, "everysec");
        le.extend(wait_latencies_ids(&c, &red.url("/v1/plans?wait=60"), 10, &mut ie).await);
    }
    set_fsync(&redis, "always");
    let (pm, pa, pe) = (p50(&mut lm), p50(&mut la), p50(&mut le));
    println!(
        "latency ?wait plan, p50 over {} each: memory {pm:.2} ms, redis (fsync always) {pa:.2} ms, added {:.2} ms; redis (fsync everysec) {pe:.2} ms, added {:.2} ms",
        lm.len(),
        pa - pm,
        pe - pm
    );
    println!(
        "redis steps, p50 ms (fsync always): {}",
        step_medians(&red.log, &ia)
    );
    println!(
        "redis steps, p50 ms (fsync everysec): {}",
        step_medians(&red.log, &ie)
    );
    println!("load average after the latency runs: {}", load_average());
    drop(mem);
    drop(red);
    // Throughput: 2 replicas x 1 worker on Redis against 1 replica x 2 workers in memory, in
    // `BENCH_ROUNDS` rounds (default 3) that alternate which store goes first, so a drift of the
    // machine's speed during the run falls on both; the figure is the median of the rounds'
    // ratios. CPU per job of each process (and of this one, the client that posts and polls) over
    // all rounds.
    let rounds: usize = std::env::var("BENCH_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let me = std::process::id();
    let mem2 = Replica::start("", &dir, 11, Opts { workers: 2, ..o });
    wait_ready(&c, &mem2).await;
    let r2 = start_ready(&c, &redis.url(), &dir, 1..3, o).await;
    let bases: Vec<String> = r2.iter().map(|x| x.url("")).collect();
    let (mut t_mem, mut t_red) = (Duration::ZERO, Duration::ZERO);
    let (mut c_mem, mut c_me_mem, mut c_me_red) = (Vec::new(), Vec::new(), Vec::new());
    let mut c_red: Vec<Vec<CpuSample>> = vec![Vec::new(); r2.len()];
    let mut c_redis = Vec::new();
    let mut ran = vec![0u64; r2.len()];
    let mut ratios = Vec::new();
    for round in 0..rounds {
        let mut rates = [0.0f64; 2];
        for k in 0..2 {
            let redis_turn = (k == 0) == (round % 2 == 1);
            if redis_turn {
                let before: Vec<_> = r2.iter().map(|x| cpu_by_thread(x.pid())).collect();
                let (b_redis, b_me) = (cpu_by_thread(redis.pid()), cpu_by_thread(me));
                let ran_before = finished_counts(&c, &r2).await;
                let t = Instant::now();
                rates[1] = throughput(&c, &bases, jobs).await;
                t_red += t.elapsed();
                for (i, n) in finished_counts(&c, &r2).await.iter().enumerate() {
                    ran[i] += n - ran_before[i];
                }
                for (i, x) in r2.iter().enumerate() {
                    c_red[i].push((before[i].clone(), cpu_by_thread(x.pid())));
                }
                c_redis.push((b_redis, cpu_by_thread(redis.pid())));
                c_me_red.push((b_me, cpu_by_thread(me)));
            } else {
                let (b_srv, b_me) = (cpu_by_thread(mem2.pid()), cpu_by_thread(me));
                let t = Instant::now();
                rates[0] = throughput(&c, &[mem2.url("")], jobs).await;
                t_mem += t.elapsed();
                c_mem.push((b_srv, cpu_by_thread(mem2.pid())));
                c_me_mem.push((b_me, cpu_by_thread(me)));
            }
        }
        println!(
            "round {round}: 1 replica x 2 workers (memory) {:.2} jobs/s, 2 replicas x 1 worker (redis) {:.2} jobs/s, ratio {:.3}",
            rates[0],
            rates[1],
            rates[1] / rates[0]
        );
        ratios.push(rates[1] / rates[0]);
    }
    let all = jobs * rounds;
    println!(
        "cpu ms per job, memory 1x2: replica {}; client {}",
        cpu_per_job_over(&c_mem, all),
        cpu_per_job_over(&c_me_mem, all)
    );
    for (k, samples) in c_red.iter().enumerate() {
        println!(
            "cpu ms per job (of all {all}), redis replica {k} (ran {} jobs): {}",
            ran[k],
            cpu_per_job_over(samples, all)
        );
    }
    println!(
        "cpu ms per job, redis-server {}; client {}",
        cpu_per_job_over(&c_redis, all),
        cpu_per_job_over(&c_me_red, all)
    );
    ratios.sort_by(f64::total_cmp);
    println!(
        "throughput over {rounds} rounds of {jobs} plans: memory {:.2} jobs/s, redis {:.2} jobs/s overall; median of the rounds' ratios {:.3} (all: {ratios:.3?})",
        all as f64 / t_mem.as_secs_f64(),
        all as f64 / t_red.as_secs_f64(),
        ratios[ratios.len() / 2]
    );
    println!("load average at the end: {}", load_average());
    drop(r2);
    drop(mem2);
}
