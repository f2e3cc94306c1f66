//! `evr-touch --quick` runs end to end and writes a results.json with the table's cells.

use super::{read_json, run};

#[test]
fn evr_touch_quick_runs_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let args = ["--quick", "--seed", "3", "--out"].map(std::ffi::OsStr::new);
    let r = run(
        env!("CARGO_BIN_EXE_evr-touch"),
        args.iter().copied().chain([dir.path().as_os_str()]),
    )
    .ok();
    assert!(r.stdout.contains("Table 3.1"), "{}", r.stdout);
    // Class 9 (docs/cli.md): the progress reaches a pipe as a plain line.
    assert!(r.stderr.contains("evr_touch: 0/1 trials"), "{}", r.stderr);
    let json = read_json(&dir.path().join("results.json"));
    assert_eq!(json["seed"], 3);
    let cells = json["cells"].as_array().unwrap();
    assert!(!cells.is_empty());
    for c in cells {
        for key in [
            "table",
            "start_cm",
            "target_cm",
            "b",
            "target_err_pct",
            "body_err_pct",
            "trials",
        ] {
            assert!(c.get(key).is_some(), "missing {key} in {c}");
        }
        // An independent check on the simulator's truth: the quick cell (75 cm, 15 cm
        // target, 22 px wide in the 384 px quick camera) is measured to within 3%.
        assert!(c["target_err_pct"].as_f64().unwrap() < 3.0, "{c}");
        assert!(c["body_err_pct"].as_f64().unwrap() < 5.0, "{c}");
    }
    for f in ["fig3_3_measurement.png", "fig3_5_widths_vs_start.png"] {
        assert!(dir.path().join(f).exists(), "{f} missing");
    }
}
