//! End-to-end test of `lk-bench --quick --json`: the file has every warp with its figures,
//! and the accuracy goals of the issue hold on the seeded pairs (corner RMS < 0.02 px
//! noise-free, < 0.1 px with noise sigma 2/255, against the synthetic ground truth).

use super::{read_json, run};

#[test]
fn quick_run_writes_every_warp_and_meets_the_accuracy_goals() {
    let dir = tempfile::tempdir().unwrap();
    let json_path = dir.path().join("lk.json");
    let args = ["--quick", "--seed", "3", "--json"].map(std::ffi::OsStr::new);
    let r = run(
        env!("CARGO_BIN_EXE_lk-bench"),
        args.iter().copied().chain([json_path.as_os_str()]),
    )
    .ok();
    assert!(
        r.stdout.contains("affine") && r.stdout.contains("solves/s"),
        "{}",
        r.stdout
    );
    let json = read_json(&json_path);
    assert_eq!(json["seed"], 3);
    let warps = json["warps"].as_array().unwrap();
    let names: Vec<&str> = warps.iter().map(|w| w["warp"].as_str().unwrap()).collect();
    assert_eq!(names, ["translation", "affine", "homography", "rotation"]);
    for w in warps {
        let name = w["warp"].as_str().unwrap();
        assert!(w["solves_per_s"].as_f64().unwrap() > 0.0, "{name}");
        assert_eq!(w["failed_pairs"], 0, "{name}: {w}");
        let clean = w["corner_rms_clean_max_px"].as_f64().unwrap();
        let noisy = w["corner_rms_noisy_max_px"].as_f64().unwrap();
        assert!(clean < 0.02, "{name}: clean corner RMS {clean} px");
        assert!(noisy < 0.1, "{name}: noisy corner RMS {noisy} px");
    }
}
