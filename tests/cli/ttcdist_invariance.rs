//! End-to-end test of `ttcdist-invariance --quick`: results.json has the four runs, and
//! the goal properties of Fig. 2.4 hold against the simulator's ground truth (efference
//! copies: b = 1 and b = 2 trajectories coincide in embodied units and settle; measured
//! acceleration: b = 1 settles, b = 2 keeps oscillating).

use super::{read_json, run};

#[test]
fn quick_run_shows_the_invariance_of_efference_copies() {
    let dir = tempfile::tempdir().unwrap();
    let args = ["--quick", "--seed", "2", "--out"].map(std::ffi::OsStr::new);
    let r = run(
        env!("CARGO_BIN_EXE_ttcdist-invariance"),
        args.iter().copied().chain([dir.path().as_os_str()]),
    )
    .ok();
    assert!(
        r.stdout.contains("efference_copy") && r.stdout.contains("overshoot"),
        "{}",
        r.stdout
    );
    for f in ["results.json", "errors.csv", "errors.png"] {
        assert!(dir.path().join(f).exists(), "{f} missing");
    }
    let json = read_json(&dir.path().join("results.json"));
    assert_eq!(json["seed"], 2);
    assert!(json["params"]["kp"].as_f64() == Some(2.0));
    let runs = json["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4);
    let find = |feedback: &str, b: f64| {
        runs.iter()
            .find(|r| r["feedback"] == feedback && r["b"].as_f64() == Some(b))
            .unwrap_or_else(|| panic!("run {feedback} b = {b} missing"))
    };
    let band = json["params"]["settle_band"].as_f64().unwrap();
    for (feedback, b) in [
        ("measured_acceleration", 1.0),
        ("efference_copy", 1.0),
        ("efference_copy", 2.0),
    ] {
        let r = find(feedback, b);
        assert!(
            r["settling_s"].is_number(),
            "{feedback} b = {b} did not settle: {r}"
        );
        assert!(r["final_error"].as_f64().unwrap() < band, "{r}");
        assert!(r["tail_error_rms"].as_f64().unwrap() < band, "{r}");
        assert!(r["overshoot"].as_f64().unwrap() < 0.3, "{r}");
    }
    // Measured acceleration with b = 2: sustained oscillation (never settles).
    let r = find("measured_acceleration", 2.0);
    assert!(r["settling_s"].is_null(), "{r}");
    assert!(r["tail_error_rms"].as_f64().unwrap() > 2.0 * band, "{r}");
    // Efference copies: the same trajectory in embodied units for both gains; measured
    // acceleration: different.
    let ec = json["efference_copy_max_curve_difference"]
        .as_f64()
        .unwrap();
    let ma = json["measured_max_curve_difference"].as_f64().unwrap();
    assert!(ec < 0.05, "efference-copy curves differ by {ec}");
    assert!(ma > 0.3, "measured-acceleration curves differ by only {ma}");
}
