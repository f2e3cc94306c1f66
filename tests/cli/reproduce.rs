//! End-to-end test of `reproduce`: it lists every registered experiment, runs a selection
//! with quick settings, and writes a summary that carries the seed and every headline.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

fn reproduce() -> Command {
    Command::new(env!("CARGO_BIN_EXE_reproduce"))
}

#[test]
fn lists_every_registered_experiment() {
    let out = reproduce().arg("--list").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for e in embodied::experiments::ALL {
        assert!(
            text.contains(e.name),
            "{} missing from --list:\n{text}",
            e.name
        );
    }
}

#[test]
fn unknown_selection_is_a_clear_error() {
    let out = reproduce()
        .args(["--only", "no-such-experiment", "--out"])
        .arg(std::env::temp_dir().join("embodied-reproduce-none"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("--list"), "{err}");
}

#[test]
fn quick_run_writes_a_summary_with_headlines() {
    let dir = tempfile::tempdir().unwrap();
    let out = reproduce()
        .args([
            "--quick",
            "--seed",
            "3",
            "--only",
            "ttcdist-invariance",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["seed"], 3);
    assert_eq!(summary["quick"], true);
    let experiments = summary["experiments"].as_array().unwrap();
    assert_eq!(experiments.len(), 1);
    let e = &experiments[0];
    assert_eq!(e["name"], "ttcdist-invariance");
    assert!(e["error"].is_null(), "experiment failed: {}", e["error"]);
    assert!(!e["headlines"].as_array().unwrap().is_empty());
    // The experiment's own results landed in its sub-folder.
    assert!(dir.path().join("ttcdist-invariance/results.json").exists());
    // The table printed on stdout names the experiment.
    assert!(
        String::from_utf8(out.stdout)
            .unwrap()
            .contains("ttcdist-invariance")
    );
}
