//! `insertion-world --stdio` through a pipe: an aligned push inserts the key, a bad line
//! is refused with its line number, and `--list` names every lock; `--campaign --quick`
//! keeps the key out of the lock's solid within the solver's tolerance.

use std::io::Write;
use std::process::{Command, Output, Stdio};

use super::read_json;

/// Runs `insertion-world` with `args`, `input` on its stdin.
fn run(args: &[&str], input: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_insertion-world"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

#[test]
fn an_aligned_push_through_the_pipe_inserts_the_key() {
    // The disc-detainer's keyway is 18 mm deep; push 19 mm past the face, aligned.
    let line = "{\"pose_mm_deg\": [0, -19, 0, 0, 0, 0]}\n";
    let input = line.repeat(30);
    let out = run(&["--stdio", "--lock", "disc-detainer"], &input);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 30, "one report per command");
    let first = &lines[0];
    assert_eq!(first["inserted"], false);
    assert!(first["tactile"].is_null());
    // The arm's rate limit (20 mm/s at 13 Hz) moves the gripper 1.54 mm in the first tick.
    let y0 = first["pose_mm_deg"][1].as_f64().unwrap();
    assert!(
        (y0 - (1.0 - 20.0 / 13.0)).abs() < 1e-6,
        "first tick at y = {y0}"
    );
    let last = lines.last().unwrap();
    assert_eq!(last["inserted"], true, "{last}");
    assert_eq!(last["flagged"], false);
    let t = last["t_s"].as_f64().unwrap();
    assert!((t - 30.0 / 13.0).abs() < 1e-9, "t_s {t}");
}

#[test]
fn a_bad_line_is_refused_with_its_number() {
    let input = "{\"pose_mm_deg\": [0, 1, 0, 0, 0, 0]}\n\n{\"pose\": [0, 1, 0]}\n";
    let out = run(&["--stdio"], input);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(
        stderr.starts_with("insertion-world: error: line 3: expected"),
        "{stderr}"
    );
    assert!(stderr.contains("pose_mm_deg"), "{stderr}");
    // The good first line was answered before the bad one stopped the session.
    assert_eq!(String::from_utf8(out.stdout).unwrap().lines().count(), 1);
}

#[test]
fn an_unknown_lock_is_bad_input_and_list_names_them_all() {
    let out = run(&["--stdio", "--lock", "bike"], "");
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(
        stderr.contains("`bike`") && stderr.contains("tubular"),
        "{stderr}"
    );
    let list = run(&["--list"], "");
    assert!(list.status.success());
    let text = String::from_utf8(list.stdout).unwrap();
    for name in [
        "pin-tumbler",
        "dimpled",
        "tubular",
        "disc-detainer",
        "round-chamfered",
    ] {
        assert!(text.contains(name), "--list lacks {name}: {text}");
    }
}

#[test]
fn a_quick_campaign_keeps_every_key_out_of_the_solid_and_records_its_seed() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("campaign");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_insertion-world"));
    let out = cmd
        .args(["--campaign", "--quick", "--seed", "4", "-o"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Class 9 (docs/cli.md): the progress reaches a pipe as a plain line.
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("pin-tumbler: 0/10 trials"), "{stderr}");
    let json = read_json(&dir.join("results.json"));
    assert_eq!(json["seed"], 4);
    assert_eq!(json["trials"], 10);
    let trials = json["per_trial"].as_array().unwrap();
    assert_eq!(trials.len(), 10);
    // Geometry, not our own output: the solver's goal is penetration below 5 um on every
    // substep it did not flag, and no trial of a scripted push may pass the face.
    let tol = json["penetration_tolerance_mm"].as_f64().unwrap();
    assert!(tol <= 0.005, "tolerance {tol} mm");
    for t in trials {
        if t["flagged_substeps"] == 0 {
            let p = t["max_penetration_mm"].as_f64().unwrap();
            assert!(p <= tol, "penetration {p} mm in {t}");
        }
    }
}
