//! The `quayplan` command: thin, it parses and dispatches to the library.

use clap::{Args, Parser, Subcommand, ValueEnum};
use quayplan::pipeline::{self, Method, PlanResult};
use quayplan::request::{CompareRequest, ParamsInput, PlanRequest, SceneInput};
use quayplan::scene::Scene;
use quayplan::service::error::{ApiError, FieldProblem};
use quayplan::service::{self, ServiceConfig, body};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser)]
#[command(
    name = "quayplan",
    version,
    about = "UAV inspection trajectories around ship-to-shore quay cranes",
    long_about = "quayplan plans UAV inspection flights around quay cranes: an A* route through the inspection \
points, then a joint minimum-snap trajectory kept inside a corridor around the route, checked for collisions, \
evaluated against the route and optionally flown by a quadrotor model. It runs as an HTTP service (serve) or \
from the command line (plan, compare, mission)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the HTTP service (default crane built in).
    Serve(ServeArgs),
    /// Plan one flight and print the result.
    Plan(PlanArgs),
    /// Run every method over N trials and print tables shaped like the paper's Tables 2, 3 and 5.
    Compare(CompareArgs),
    /// Plan a fleet mission: battery-limited sorties over several drones, and print them.
    Mission(MissionArgs),
    /// Write the built-in default scene as JSON.
    Scene {
        /// Output file (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Write every plot of the synthetic fixture plans, a job view and its samples to DIR, for
    /// looking at how the plots draw.
    Examples {
        #[arg(value_name = "DIR")]
        dir: PathBuf,
    },
    /// Benchmarks: the trajectory engine, the route, the whole plan.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
    /// Exit 0 when a running server answers /healthz (for container health checks).
    Healthcheck {
        #[arg(long, default_value = "http://127.0.0.1:8080/healthz")]
        url: String,
        /// Seconds to wait for the answer.
        #[arg(long, default_value_t = 3.0)]
        timeout_s: f64,
    },
    /// Print the OpenAPI document (or write it with --out; CI checks it is in step).
    Openapi {
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Args)]
struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "QUAYPLAN_ADDR", default_value = "0.0.0.0:8080")]
    addr: String,
    /// Worker threads for planning jobs (default: available cores).
    #[arg(long, env = "QUAYPLAN_WORKERS")]
    workers: Option<usize>,
    /// Jobs that may wait for a worker before new ones get 429.
    #[arg(long, env = "QUAYPLAN_QUEUE", default_value_t = 64)]
    queue: usize,
    /// Per-job time limit in seconds.
    #[arg(
        long,
        env = "QUAYPLAN_JOB_TIMEOUT_S",
        allow_negative_numbers = true,
        default_value_t = 60.0
    )]
    job_timeout_s: f64,
    /// How long finished jobs are kept, in seconds.
    #[arg(
        long,
        env = "QUAYPLAN_RESULT_TTL_S",
        allow_negative_numbers = true,
        default_value_t = 900.0
    )]
    result_ttl_s: f64,
    /// Finished jobs kept at most (oldest evicted first).
    #[arg(long, env = "QUAYPLAN_MAX_RESULTS", default_value_t = 1000)]
    max_results: usize,
    /// Estimated bytes of finished results kept at most (oldest evicted first; the newest is kept).
    /// Default: a quarter of --memory-limit-bytes.
    #[arg(long, env = "QUAYPLAN_MAX_RETAINED_BYTES")]
    max_retained_bytes: Option<usize>,
    /// The memory bound (bytes of VmHWM) the service keeps: the in-flight memory budget for bodies,
    /// parses, job inputs and heavy responses is derived from it (see docs/operations.md, "Memory bound").
    #[arg(long, env = "QUAYPLAN_MEMORY_LIMIT_BYTES", default_value_t = quayplan::service::budget::DEFAULT_MEMORY_LIMIT_BYTES)]
    memory_limit_bytes: usize,
    /// Largest request body in bytes.
    #[arg(long, env = "QUAYPLAN_MAX_BODY_BYTES", default_value_t = 8 * 1024 * 1024)]
    max_body_bytes: usize,
    /// Seconds running jobs get to finish after SIGTERM.
    #[arg(
        long,
        env = "QUAYPLAN_SHUTDOWN_GRACE_S",
        allow_negative_numbers = true,
        default_value_t = 20.0
    )]
    shutdown_grace_s: f64,
    /// Keep jobs on Redis (redis://host:port/db) so that every replica answers for every job;
    /// unset: in this process's memory.
    #[arg(long, env = "QUAYPLAN_REDIS_URL")]
    redis_url: Option<String>,
    /// With Redis: seconds added to the job time limit before another replica takes over a job
    /// whose worker went silent.
    #[arg(
        long,
        env = "QUAYPLAN_LEASE_MARGIN_S",
        allow_negative_numbers = true,
        default_value_t = 10.0
    )]
    lease_margin_s: f64,
    /// Queued plus running jobs one tenant (API key's tenant, or the anonymous one) may have at
    /// once; past it a POST answers 429 `tenant-quota`. 0: no cap. Unset: with keys of two or
    /// more tenants that may queue jobs, the queue bound shared between them (at least 1), so
    /// that no tenant can fill the queue; else no cap.
    #[arg(long, env = "QUAYPLAN_TENANT_QUOTA")]
    tenant_quota: Option<usize>,
    /// Seconds the last free worker stays reserved for a tenant after it was last active
    /// (queued, started or ended a job), while another tenant has work running: so one
    /// tenant's flood never makes another wait for a running plan to end. 0: off.
    #[arg(long, env = "QUAYPLAN_RESERVE_WINDOW_S", default_value_t = 5.0)]
    reserve_window_s: f64,
    /// Log format.
    #[arg(long, env = "QUAYPLAN_LOG", value_enum, default_value_t = LogFormat::Text)]
    log: LogFormat,
    /// File of API keys, one per line (`#` comments): `key`, `tenant:key` or
    /// `tenant:key:reader`. With keys (here or in the environment variable QUAYPLAN_API_KEYS,
    /// comma-separated), /v1/* and /metrics need one, and each tenant sees its own jobs only.
    #[arg(long, env = "QUAYPLAN_API_KEYS_FILE", value_name = "FILE")]
    api_keys_file: Option<PathBuf>,
    /// Origins allowed to call the API from a browser (comma-separated, or *); CORS is off without.
    #[arg(long, env = "QUAYPLAN_CORS_ORIGINS", value_name = "ORIGINS")]
    cors_origins: Option<String>,
    /// Serve /metrics on this address instead of the main one.
    #[arg(long, env = "QUAYPLAN_METRICS_ADDR", value_name = "ADDR")]
    metrics_addr: Option<String>,
}

#[derive(Clone, Copy, ValueEnum)]
enum LogFormat {
    Text,
    Json,
}

#[derive(Args, Clone)]
struct CommonPlanArgs {
    /// A scene JSON file (default: the built-in crane).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Seed for the random parts (time allocation). Trial k of a comparison uses seed + k.
    #[arg(long)]
    seed: Option<u64>,
    /// Corridor half-width in metres.
    #[arg(long, allow_negative_numbers = true)]
    corridor_width_m: Option<f64>,
    /// Speed limit in m/s.
    #[arg(long, allow_negative_numbers = true)]
    vmax_mps: Option<f64>,
    /// Acceleration limit in m/s^2.
    #[arg(long, allow_negative_numbers = true)]
    amax_mps2: Option<f64>,
    /// Print JSON instead of a summary.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct PlanArgs {
    #[command(flatten)]
    common: CommonPlanArgs,
    /// The planner.
    #[arg(long, value_enum, default_value_t = MethodArg::Quayplan)]
    method: MethodArg,
    /// Also fly the plan with the quadrotor model.
    #[arg(long)]
    simulate: bool,
    /// Steady wind for the simulated flight, X,Y,Z in m/s (implies --simulate).
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "X,Y,Z",
        allow_negative_numbers = true
    )]
    wind_mps: Option<Vec<f64>>,
    /// Gust standard deviation for the simulated flight, m/s (implies --simulate).
    #[arg(long, allow_negative_numbers = true)]
    gust_std_mps: Option<f64>,
    /// Add estimate errors and gyro noise to the simulated flight (implies --simulate).
    #[arg(long)]
    sensor_noise: bool,
    /// A full request JSON file (overrides the other flags).
    #[arg(long)]
    request: Option<PathBuf>,
    /// Also write every available plot as DIR/<kind>.svg.
    #[arg(long, value_name = "DIR")]
    plots: Option<PathBuf>,
    /// Also write every geographic export (mission.plan, mission.waypoints, wayline.kmz,
    /// route.geojson, route.kml, setpoints.csv) into DIR; the scene needs a geo_origin.
    #[arg(long, value_name = "DIR")]
    export: Option<PathBuf>,
}

#[derive(Args)]
struct CompareArgs {
    #[command(flatten)]
    common: CommonPlanArgs,
    /// Trials per method.
    #[arg(long, default_value_t = 5)]
    trials: u32,
    /// Also write the comparison plot as DIR/comparison.svg.
    #[arg(long, value_name = "DIR")]
    plots: Option<PathBuf>,
}

#[derive(Args)]
struct MissionArgs {
    /// The mission request JSON file (the body of `POST /v1/missions`).
    #[arg(long)]
    request: PathBuf,
    /// Print the whole result as JSON instead of the table of sorties.
    #[arg(long)]
    json: bool,
    /// Also write the whole result as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
}

#[derive(Subcommand)]
enum BenchCommand {
    /// The unconstrained minimum-snap solve of N random segments (3 axes).
    Traj {
        #[arg(long, default_value_t = 10_000)]
        segments: usize,
        #[arg(long, value_enum, default_value_t = SolverArg::Banded)]
        solver: SolverArg,
        #[arg(long, default_value_t = 7)]
        repeats: usize,
        #[arg(long)]
        json: bool,
    },
    /// The engine figures of BENCHMARKS.md: the UQP from 10 to 1e6 segments, the dense reference at
    /// 1000 and the corridor QP at 50-500 segments in both modes, one JSON line each.
    Engine,
    /// The default scene's A* route and its corner-cut preprocessing (mean times), one JSON line.
    Route {
        #[arg(long, default_value_t = 20)]
        repeats: usize,
    },
    /// Flight time with and without the capture speed caps on the default crane, two other cranes
    /// and a quay of three, and the capped plan's wall time; one JSON line per scene.
    Captures {
        #[arg(long, default_value_t = 3)]
        repeats: usize,
    },
    /// A terminal mission: a quay of N cranes (40 points each), M drones on pads along it; the wall
    /// time per stage, the checks (every point inspected, every sortie valid), one JSON line per run.
    Terminal {
        #[arg(long, default_value_t = 24)]
        cranes: usize,
        #[arg(long, default_value_t = 12)]
        drones: usize,
        #[arg(long, default_value_t = 3)]
        repeats: usize,
    },
    /// The whole default-scene plan (route, preprocessing, optimization, collision loop, evaluation).
    Plan {
        #[arg(long, value_enum, default_value_t = MethodArg::Quayplan)]
        method: MethodArg,
        #[arg(long, default_value_t = 21)]
        repeats: usize,
        #[arg(long)]
        json: bool,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum MethodArg {
    Quayplan,
    Corridor,
    Uqp,
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Quayplan => Method::Quayplan,
            MethodArg::Corridor => Method::Corridor,
            MethodArg::Uqp => Method::Uqp,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum SolverArg {
    Banded,
    Dense,
}

/// A field problem as the parser found it.
fn as_is(_: &[u8], p: FieldProblem) -> FieldProblem {
    p
}

/// Reads a JSON file into T with the API's parser, so a bad field is named by its JSON pointer
/// (`FILE: /params/vmax_mps: ...`) as the API names it; broken JSON gives its line and column.
/// `refine` names a field inside an untagged enum, as the matching endpoint does.
fn read_json<T: serde::de::DeserializeOwned>(
    path: &PathBuf,
    refine: fn(&[u8], FieldProblem) -> FieldProblem,
) -> Result<T, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let shown = path.display();
    body::parse::<T>(&bytes, refine).map_err(|e| match e {
        ApiError::Validation(problems) => problems
            .iter()
            .map(|p| {
                let at = if p.pointer.is_empty() {
                    "/"
                } else {
                    &p.pointer
                };
                format!("{shown}: {at}: {}", p.message)
            })
            .collect::<Vec<_>>()
            .join("\n"),
        ApiError::MalformedJson {
            line,
            column,
            message,
        } => format!("{shown}: not JSON at line {line}, column {column}: {message}"),
        other => format!("{shown}: {}", other.problem().detail),
    })
}

fn scene_input(c: &CommonPlanArgs) -> Result<Option<SceneInput>, String> {
    match &c.scene {
        None => Ok(None),
        Some(p) => Ok(Some(SceneInput::Full(Box::new(read_json::<Scene>(
            p, as_is,
        )?)))),
    }
}

fn params_input(c: &CommonPlanArgs) -> Option<ParamsInput> {
    Some(ParamsInput {
        seed: c.seed,
        corridor_width_m: c.corridor_width_m,
        vmax_mps: c.vmax_mps,
        amax_mps2: c.amax_mps2,
        ..Default::default()
    })
}

fn print_plan_summary(r: &PlanResult) {
    let m = &r.metrics;
    println!("method                 {}", r.method.as_str());
    println!("segments               {}", m.segments);
    println!("collisions detected    {}", m.collisions_detected);
    println!("mean deviation (dF)    {:.3} m", m.mean_deviation_m);
    println!(
        "mean perpendicular     {:.3} m",
        m.mean_perpendicular_deviation_m
    );
    println!("max deviation          {:.3} m", m.max_deviation_m);
    println!(
        "length                 {:.2} m (route {:.2} m)",
        m.length_m, m.route_length_m
    );
    println!("duration               {:.2} s", m.duration_s);
    match m.min_clearance_m {
        Some(c) => println!("min clearance          {c:.3} m"),
        None => println!("min clearance          none (no obstacles)"),
    }
    println!(
        "volume clearance       {:.3} m (proven; {} exits repaired)",
        m.min_volume_clearance_m, m.volume_exits
    );
    println!(
        "inspected              {} of {} points within {} m",
        m.points_inspected,
        m.points_inspected + m.points_missed,
        r.params.inspection_tolerance_m
    );
    println!(
        "captures               {} ok, {} failed (worst blur {:.2} px, GSD {:.2} mm/px, incidence {:.1} deg)",
        m.captures_ok, m.captures_failed, m.worst_blur_px, m.worst_gsd_mm_px, m.worst_incidence_deg
    );
    for c in r.captures.iter().filter(|c| !c.ok) {
        println!("  failed {:<14} {}", c.id, c.why.as_deref().unwrap_or(""));
    }
    let missed: Vec<String> = r
        .inspections
        .iter()
        .filter(|i| !i.inspected)
        .map(|i| format!("{} by {:.2} m", i.id, i.closest_approach_m))
        .collect();
    if !missed.is_empty() {
        println!("missed                 {}", missed.join(", "));
    }
    println!(
        "max speed / accel      {:.3} m/s, {:.3} m/s^2",
        m.max_speed_mps, m.max_accel_mps2
    );
    let bins: Vec<String> = m
        .deviation_histogram
        .iter()
        .map(|b| match b.hi_m {
            Some(h) => format!("{}-{} m: {:.2}%", b.lo_m, h, 100.0 * b.share),
            None => format!(">{} m: {:.2}%", b.lo_m, 100.0 * b.share),
        })
        .collect();
    println!("histogram              {}", bins.join(", "));
    println!(
        "time                   {:.1} ms",
        r.timing_ms.get("total").copied().unwrap_or(0.0)
    );
    if let Some(t) = &r.tracking {
        println!(
            "tracking               max {:.3} m (x {:.3}, y {:.3}, z {:.3}), rms {:.3} m, yaw {:.4} rad",
            t.max_position_error_m,
            t.max_abs_error_m.x,
            t.max_abs_error_m.y,
            t.max_abs_error_m.z,
            t.rms_position_error_m,
            t.max_yaw_error_rad
        );
    }
}

fn cmd_plan(a: PlanArgs) -> Result<(), String> {
    if a.wind_mps.as_ref().is_some_and(|w| w.len() != 3) {
        return Err("--wind-mps takes three numbers: X,Y,Z in m/s".into());
    }
    let req = match &a.request {
        Some(p) => read_json::<PlanRequest>(p, body::refine_scene)?,
        None => PlanRequest {
            scene: scene_input(&a.common)?,
            waypoints: None,
            method: Some(a.method.into()),
            params: params_input(&a.common),
            simulate: Some(a.simulate),
            simulation: (a.wind_mps.is_some() || a.gust_std_mps.is_some() || a.sensor_noise).then(
                || quayplan::request::SimulationInput {
                    wind_mps: a.wind_mps.as_ref().map(|w| [w[0], w[1], w[2]]),
                    gust_std_mps: a.gust_std_mps,
                    sensor_noise: a.sensor_noise.then_some(true),
                    initial_offset_m: None,
                },
            ),
        },
    };
    let cancel = quayplan::cancel::Cancel::new();
    let prepared = pipeline::prepare(&req).map_err(|e| e.to_string())?;
    let r = pipeline::run(&prepared, &|_, _| {}, &cancel).map_err(|e| e.to_string())?;
    if let Some(dir) = &a.plots {
        for kind in quayplan::plot::PlotKind::ALL {
            if !kind.available_for(&r) {
                continue;
            }
            let svg = quayplan::plot::render_plan(kind, &prepared.scene, &r)
                .map_err(|e| e.to_string())?;
            write_svg(dir, kind.as_str(), &svg)?;
        }
    }
    if let Some(dir) = &a.export {
        let files = quayplan::export::export_all(&r, &prepared.scene).map_err(|e| e.to_string())?;
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        for (name, bytes) in files {
            let path = dir.join(name.file_name());
            std::fs::write(&path, bytes).map_err(|e| format!("{}: {e}", path.display()))?;
            eprintln!("wrote {}", path.display());
        }
    }
    if a.common.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&r).map_err(|e| e.to_string())?
        );
    } else {
        print_plan_summary(&r);
    }
    Ok(())
}

/// Writes DIR/NAME.svg (creating DIR) and says so on stderr.
fn write_svg(dir: &std::path::Path, name: &str, svg: &str) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let path = dir.join(format!("{name}.svg"));
    std::fs::write(&path, svg).map_err(|e| format!("{}: {e}", path.display()))?;
    eprintln!("wrote {}", path.display());
    Ok(())
}

fn cmd_compare(a: CompareArgs) -> Result<(), String> {
    let req = CompareRequest {
        scene: scene_input(&a.common)?,
        waypoints: None,
        methods: None,
        trials: Some(a.trials),
        params: params_input(&a.common),
    };
    let prepared = pipeline::prepare_compare(&req).map_err(|e| e.to_string())?;
    let r = pipeline::run_compare(&prepared, &|_, _| {}, &quayplan::cancel::Cancel::new())
        .map_err(|e| e.to_string())?;
    if let Some(dir) = &a.plots {
        for kind in quayplan::plot::ComparisonPlotKind::ALL {
            let svg = quayplan::plot::render_comparison(kind, &r).map_err(|e| e.to_string())?;
            write_svg(dir, kind.as_str(), &svg)?;
        }
    }
    if a.common.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&r).map_err(|e| e.to_string())?
        );
    } else {
        print!("{}", quayplan::report::comparison_tables(&r));
    }
    Ok(())
}

fn cmd_mission(a: MissionArgs) -> Result<(), String> {
    let req = read_json::<quayplan::mission::MissionRequest>(&a.request, as_is)?;
    let prepared = quayplan::mission::prepare(&req).map_err(|e| e.to_string())?;
    let r = quayplan::mission::run(&prepared, &|_, _| {}, &quayplan::cancel::Cancel::new())
        .map_err(|e| e.to_string())?;
    if let Some(path) = &a.out {
        let text = serde_json::to_string_pretty(&r).map_err(|e| e.to_string())? + "\n";
        std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&r).map_err(|e| e.to_string())?
        );
    } else {
        print!("{}", mission_table(&r));
    }
    Ok(())
}

/// The sorties as a table, then the mission's figures.
fn mission_table(r: &quayplan::mission::MissionResult) -> String {
    use std::fmt::Write;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{:<16} {:>3} {:>9} {:>9} {:>9} {:>6}  points",
        "drone", "#", "depart_s", "land_s", "flight_s", "count"
    );
    for s in &r.sorties {
        let points = if s.points.len() > 6 {
            format!(
                "{} .. {}",
                s.points[..3].join(" "),
                s.points[s.points.len() - 2..].join(" ")
            )
        } else {
            s.points.join(" ")
        };
        let _ = writeln!(
            t,
            "{:<16} {:>3} {:>9.1} {:>9.1} {:>9.1} {:>6}  {points}",
            s.drone,
            s.index,
            s.depart_s,
            s.land_s,
            s.duration_s,
            s.points.len()
        );
    }
    let m = &r.metrics;
    let _ = writeln!(t);
    let order = serde_json::to_value(r.order).unwrap_or_default();
    let _ = writeln!(
        t,
        "order                  {}",
        order.as_str().unwrap_or("?")
    );
    let _ = writeln!(
        t,
        "sorties                {} (longest {:.1} s, usable endurance {:.1} s)",
        m.sorties, m.max_sortie_s, m.usable_endurance_s
    );
    let _ = writeln!(
        t,
        "makespan               {:.1} s (balanced bound {:.1} s)",
        m.makespan_s, m.balanced_bound_s
    );
    let _ = writeln!(t, "total flight           {:.1} s", m.total_flight_s);
    match m.min_separation_m {
        Some(d) => {
            let _ = writeln!(t, "min separation         {d:.2} m");
        }
        None => {
            let _ = writeln!(t, "min separation         none (never two drones airborne)");
        }
    }
    let _ = writeln!(
        t,
        "points                 {} inspected, {} missed, of {}",
        m.points_inspected, m.points_missed, m.points_total
    );
    let _ = writeln!(
        t,
        "captures               {} ok, {} failed (worst blur {:.2} px)",
        m.captures_ok, m.captures_failed, m.worst_blur_px
    );
    let _ = writeln!(
        t,
        "time                   {:.1} ms",
        r.timing_ms.get("total").copied().unwrap_or(0.0)
    );
    t
}

fn cmd_bench(what: BenchCommand) -> Result<(), String> {
    match what {
        BenchCommand::Traj {
            segments,
            solver,
            repeats,
            json,
        } => {
            let solver = match solver {
                SolverArg::Banded => quayplan::traj::Solver::Banded,
                SolverArg::Dense => quayplan::traj::Solver::Dense,
            };
            let r = quayplan::traj::bench::uqp(segments, solver, repeats.max(1), 1);
            if json {
                println!("{}", serde_json::to_string(&r).map_err(|e| e.to_string())?);
            } else {
                println!(
                    "{} segments, {:?}: {:.6} s median, {:.3} us per segment",
                    r.segments, r.solver, r.seconds, r.us_per_segment
                );
            }
        }
        BenchCommand::Engine => quayplan::traj::bench::engine_figures(|l| println!("{l}")),
        BenchCommand::Captures { repeats } => {
            for r in quayplan::report::bench_captures(repeats)? {
                println!("{}", serde_json::to_string(&r).map_err(|e| e.to_string())?);
            }
        }
        BenchCommand::Terminal {
            cranes,
            drones,
            repeats,
        } => {
            if !(1..=32).contains(&cranes) || !(1..=quayplan::mission::MAX_DRONES).contains(&drones)
            {
                return Err("give 1 to 32 cranes and 1 to 16 drones".into());
            }
            let mut walls = Vec::new();
            for _ in 0..repeats.max(1) {
                let r = quayplan::mission::bench::bench_terminal(cranes, drones)?;
                walls.push(r.wall_ms);
                println!("{}", serde_json::to_string(&r).map_err(|e| e.to_string())?);
            }
            walls.sort_by(f64::total_cmp);
            println!(
                "{cranes} cranes, {drones} drones: median wall {:.0} ms over {} runs",
                walls[walls.len() / 2],
                walls.len()
            );
        }
        BenchCommand::Route { repeats } => {
            let r = quayplan::route::bench::route_timing(repeats)?;
            println!("{}", serde_json::to_string(&r).map_err(|e| e.to_string())?);
        }
        BenchCommand::Plan {
            method,
            repeats,
            json,
        } => {
            let r = quayplan::report::bench_plan(method.into(), repeats.max(1))?;
            if json {
                println!("{}", serde_json::to_string(&r).map_err(|e| e.to_string())?);
            } else {
                println!(
                    "{}: median {:.2} ms over {} runs (min {:.2}, max {:.2}); flight {:.1} s, \
                     reference {:.1} s, ratio {:.3}",
                    r.method,
                    r.median_ms,
                    r.runs,
                    r.min_ms,
                    r.max_ms,
                    r.flight_s,
                    r.reference_s,
                    r.flight_over_reference
                );
            }
        }
    }
    Ok(())
}

fn cmd_healthcheck(url: &str, timeout_s: f64) -> Result<(), String> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| e.to_string())?;
    let fut = quayplan::report::http_get_status(url);
    let status = rt
        .block_on(async {
            tokio::time::timeout(Duration::from_secs_f64(timeout_s.clamp(0.1, 60.0)), fut).await
        })
        .map_err(|_| format!("{url}: no answer within {timeout_s} s"))??;
    if status == 200 {
        Ok(())
    } else {
        Err(format!("{url}: HTTP {status}"))
    }
}

fn init_logs(format: LogFormat) {
    let filter =
        tracing_subscriber::EnvFilter::try_from_env("RUST_LOG").unwrap_or_else(|_| "info".into());
    // Colour codes only on a terminal: a log written to a file or a pipe stays plain text.
    let b = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_writer(std::io::stderr);
    match format {
        LogFormat::Text => b.init(),
        LogFormat::Json => b.json().flatten_event(true).with_current_span(true).init(),
    }
}

fn cmd_serve(a: ServeArgs) -> Result<(), String> {
    quayplan::service::budget::tune_allocator();
    init_logs(a.log);
    let secs = |v: f64, name: &str| {
        if v.is_finite() && v > 0.0 {
            Ok(Duration::from_secs_f64(v))
        } else {
            Err(format!("{name} must be a positive number of seconds"))
        }
    };
    let mut cfg = ServiceConfig {
        queue: a.queue.max(1),
        job_timeout: secs(a.job_timeout_s, "--job-timeout-s")?,
        result_ttl: secs(a.result_ttl_s, "--result-ttl-s")?,
        max_finished: a.max_results.max(1),
        max_retained_bytes: a
            .max_retained_bytes
            .unwrap_or(
                quayplan::service::budget::Limits::derive(a.memory_limit_bytes, 1)
                    .max_retained_bytes,
            )
            .max(1),
        memory_limit_bytes: a.memory_limit_bytes.max(1 << 20),
        max_body_bytes: a.max_body_bytes.max(1024),
        shutdown_grace: secs(a.shutdown_grace_s, "--shutdown-grace-s")?,
        redis_url: a.redis_url.filter(|u| !u.trim().is_empty()),
        lease_margin: secs(a.lease_margin_s, "--lease-margin-s")?,
        tenant_quota: a.tenant_quota.unwrap_or(0),
        reserve_window: if a.reserve_window_s == 0.0 {
            Duration::ZERO
        } else {
            secs(a.reserve_window_s, "--reserve-window-s")?
        },
        ..ServiceConfig::default()
    };
    if let Some(w) = a.workers {
        cfg.workers = w.max(1);
    }
    // Keys only from the environment or a file, never from a flag (a flag shows in `ps`).
    let env_keys = std::env::var("QUAYPLAN_API_KEYS").ok();
    let file_keys = match &a.api_keys_file {
        Some(p) => Some((
            p.display().to_string(),
            std::fs::read_to_string(p)
                .map_err(|e| format!("--api-keys-file {}: {e}", p.display()))?,
        )),
        None => None,
    };
    cfg.api_keys = service::auth::ApiKeys::parse(
        env_keys.as_deref(),
        file_keys.as_ref().map(|(n, t)| (n.as_str(), t.as_str())),
    )
    .map_err(|e| e.to_string())?;
    if a.api_keys_file.is_some() && !cfg.api_keys.enabled() {
        return Err("--api-keys-file holds no key".into());
    }
    let tenants = cfg.api_keys.writing_tenants();
    if a.tenant_quota.is_none() && tenants >= 2 {
        cfg.tenant_quota = (cfg.queue / tenants).max(1);
        tracing::info!(
            quota = cfg.tenant_quota,
            tenants,
            queue = cfg.queue,
            "no --tenant-quota given: each tenant may have the queue bound shared by the tenants' keys"
        );
    }
    cfg.cors = service::middleware::cors::Cors::parse(a.cors_origins.as_deref().unwrap_or(""))
        .map_err(|e| e.to_string())?;
    cfg.metrics_addr = a.metrics_addr.filter(|s| !s.trim().is_empty());
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| e.to_string())?;
    rt.block_on(service::serve(&a.addr, cfg))
        .map_err(|e| format!("{}: {e}", a.addr))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Serve(a) => cmd_serve(a),
        Command::Plan(a) => cmd_plan(a),
        Command::Compare(a) => cmd_compare(a),
        Command::Mission(a) => cmd_mission(a),
        Command::Examples { dir } => quayplan::examples::write_examples(&dir).map(|files| {
            for f in files {
                println!("wrote {}", f.display());
            }
        }),
        Command::Scene { out } => {
            let s = serde_json::to_string_pretty(&quayplan::scene::quay_crane::default_scene())
                .unwrap_or_default();
            match out {
                Some(p) => {
                    std::fs::write(&p, s + "\n").map_err(|e| format!("{}: {e}", p.display()))
                }
                None => {
                    println!("{s}");
                    Ok(())
                }
            }
        }
        Command::Bench { what } => cmd_bench(what),
        Command::Healthcheck { url, timeout_s } => cmd_healthcheck(&url, timeout_s),
        Command::Openapi { out } => {
            let s = quayplan::service::openapi()
                .to_pretty_json()
                .unwrap_or_default()
                + "\n";
            match out {
                Some(p) => std::fs::write(&p, s).map_err(|e| format!("{}: {e}", p.display())),
                None => {
                    print!("{s}");
                    Ok(())
                }
            }
        }
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("quayplan: {e}");
            ExitCode::FAILURE
        }
    }
}
