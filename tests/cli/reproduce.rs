//! End-to-end test of `reproduce`: it lists every registered experiment, runs a selection
//! with quick settings, and writes a summary that carries the seed and every headline.

use super::{read_json, run};

const REPRODUCE: &str = env!("CARGO_BIN_EXE_reproduce");

#[test]
fn lists_every_registered_experiment() {
    let text = run(REPRODUCE, ["--list"]).ok().stdout;
    for e in embodied::experiments::ALL {
        assert!(
            text.contains(e.name),
            "{} missing from --list:\n{text}",
            e.name
        );
    }
}

#[test]
fn quick_run_writes_a_summary_with_headlines() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "--quick",
        "--seed",
        "3",
        "--only",
        "ttcdist-invariance",
        "--out",
    ]
    .map(std::ffi::OsStr::new);
    let r = run(
        REPRODUCE,
        args.iter().copied().chain([dir.path().as_os_str()]),
    )
    .ok();
    let summary = read_json(&dir.path().join("summary.json"));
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
    assert!(r.stdout.contains("ttcdist-invariance"));
}
