//! The command line's file outputs, run as the built binary: `plan --plots DIR` and
//! `compare --plots DIR` write the SVGs they promise (`compare --plots` once wrote nothing).

use std::path::PathBuf;
use std::process::Command;

/// A fresh, empty folder under the system's temporary directory.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("quayplan-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn quayplan(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_quayplan"))
        .args(args)
        .output()
        .expect("the binary runs");
    assert!(
        out.status.success(),
        "quayplan {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn svg(path: &PathBuf) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(text.trim_start().starts_with("<svg"), "{}", path.display());
    assert!(text.trim_end().ends_with("</svg>"), "{}", path.display());
    text
}

#[test]
fn plan_and_compare_write_their_plots() {
    let dir = scratch("plan");
    quayplan(&["plan", "--method", "uqp", "--plots", dir.to_str().unwrap()]);
    for kind in ["scene", "deviation", "histogram", "speed"] {
        svg(&dir.join(format!("{kind}.svg")));
    }
    // Not simulated: no tracking plot.
    assert!(!dir.join("tracking.svg").exists());

    let dir2 = scratch("compare");
    quayplan(&[
        "compare",
        "--trials",
        "1",
        "--plots",
        dir2.to_str().unwrap(),
    ]);
    let text = svg(&dir2.join("comparison.svg"));
    assert!(
        text.contains("Method comparison"),
        "the comparison plot's title"
    );
    for m in ["quayplan", "corridor", "uqp"] {
        assert!(text.contains(m), "no {m} in the comparison plot");
    }
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&dir2);
}
