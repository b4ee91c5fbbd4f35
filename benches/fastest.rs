//! The flight-time table of BENCHMARKS.md ("Flight time against the time-optimal reference"):
//! `balanced` and `fastest` on the default crane, three other cranes and eight random scenes.
//! `cargo bench --bench fastest`; `QP_ONLY=default cargo bench --bench fastest` keeps only the
//! rows whose name contains "default".

#[path = "../tests/common/fastest_scenes.rs"]
mod scenes;

use quayplan::scene::Scene;
use quayplan::traj::Objective;
use scenes::{other_cranes, random_scene, ratio, run};

/// One row of the table: a scene (none: the default crane) and its mission (none: the scene's).
struct Case {
    name: String,
    scene: Option<Scene>,
    points: Option<Vec<[f64; 3]>>,
}

fn main() {
    let mut cases = vec![Case {
        name: "default crane".into(),
        scene: None,
        points: None,
    }];
    cases.extend(other_cranes().into_iter().map(|(n, s)| Case {
        name: n.to_string(),
        scene: Some(s),
        points: None,
    }));
    for seed in 1..=8 {
        let (s, p) = random_scene(seed);
        cases.push(Case {
            name: format!("random {seed}"),
            scene: Some(s),
            points: Some(p),
        });
    }
    println!(
        "| scene | pieces | reference | balanced | fastest | fastest / reference | max dev | rounds | optimize ms (balanced) |"
    );
    println!("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |");
    let only = std::env::var("QP_ONLY").unwrap_or_default();
    for Case {
        name,
        scene,
        points,
    } in cases
    {
        if !name.contains(only.as_str()) {
            continue;
        }
        let b = run(scene.clone(), points.clone(), Objective::Balanced);
        let f = run(scene, points, Objective::Fastest);
        println!(
            "| {name} | {} | {:.1} s | {:.1} s ({:.2}x) | {:.1} s | {:.3}x | {:.2} m | {} | {:.1} ({:.1}) |",
            f.metrics.segments,
            f.metrics.reference_duration_s,
            b.metrics.duration_s,
            ratio(&b),
            f.metrics.duration_s,
            ratio(&f),
            f.metrics.max_deviation_m,
            f.solver.retime_rounds,
            f.timing_ms.get("optimize").copied().unwrap_or(0.0),
            b.timing_ms.get("optimize").copied().unwrap_or(0.0),
        );
    }
}
