//! The command line's answers to bad input, run as the built binary: a bad field in a request
//! file is named by its JSON pointer as the API names it, negative numbers reach the validation
//! instead of being read as flags, and logs written to a pipe or file carry no colour codes.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};

fn run(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_quayplan"))
        .args(args)
        .output()
        .expect("the binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn file(name: &str, text: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("quayplan-cli-input-{}-{name}", std::process::id()));
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_bad_field_in_a_request_file_is_named_by_its_pointer() {
    let p = file("bad-field.json", r#"{"params": {"vmax_mps": "fast"}}"#);
    let (ok, err) = run(&["plan", "--request", p.to_str().unwrap()]);
    assert!(!ok);
    assert!(err.contains(": /params/vmax_mps: "), "{err}");
    assert!(
        !err.contains("column"),
        "a shape error has no line and column: {err}"
    );
}

#[test]
fn broken_json_in_a_request_file_is_placed_by_line_and_column() {
    let p = file("broken.json", "{\n  \"params\": {\"vmax_mps\": 3,,}\n}");
    let (ok, err) = run(&["plan", "--request", p.to_str().unwrap()]);
    assert!(!ok);
    assert!(err.contains("not JSON at line 2, column"), "{err}");
}

#[test]
fn a_bad_field_in_a_scene_file_is_named_by_its_pointer() {
    let p = file("bad-scene.json", r#"{"obstacles": 3}"#);
    let (ok, err) = run(&["plan", "--scene", p.to_str().unwrap()]);
    assert!(!ok);
    assert!(err.contains(": /obstacles: "), "{err}");
}

#[test]
fn a_negative_number_needs_no_equals_sign() {
    let (ok, err) = run(&["plan", "--vmax-mps", "-1"]);
    assert!(!ok);
    assert!(
        err.contains("vmax_mps"),
        "the value reaches the validation, which names the field: {err}"
    );
    assert!(!err.contains("unexpected argument"), "{err}");
}

#[test]
fn logs_to_a_pipe_carry_no_colour_codes() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_quayplan"))
        .args(["serve", "--addr", "127.0.0.1:0", "--workers", "1"])
        .env_remove("RUST_LOG")
        .env_remove("QUAYPLAN_LOG")
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("the binary runs");
    let mut line = String::new();
    BufReader::new(child.stderr.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(line.contains("INFO"), "a first log line: {line:?}");
    assert!(!line.contains('\u{1b}'), "no ANSI escapes: {line:?}");
}
