//! `evr-clear --quick` runs end to end: results.json has the opening cells and the
//! decisions, and the decisions match the simulator's truth.

use super::{read_json, run};

#[test]
fn evr_clear_quick_runs_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let args = ["--quick", "--seed", "2", "--out"].map(std::ffi::OsStr::new);
    let r = run(
        env!("CARGO_BIN_EXE_evr-clear"),
        args.iter().copied().chain([dir.path().as_os_str()]),
    )
    .ok();
    // Class 9 (docs/cli.md): the progress reaches a pipe as a plain line.
    assert!(r.stderr.contains("evr_clear: 0/"), "{}", r.stderr);
    let json = read_json(&dir.path().join("results.json"));
    let cells = json["cells"].as_array().unwrap();
    assert!(!cells.is_empty());
    for c in cells {
        for key in ["opening_cm", "b", "opening_err_pct", "trials"] {
            assert!(c.get(key).is_some(), "missing {key} in {c}");
        }
        // The quick cell is the 37.5 cm opening: the 25.4 cm body fits, passes, and
        // does not collide (simulator truth).
        for t in c["trials"].as_array().unwrap() {
            assert_eq!(t["predicted_fit"], true, "{t}");
            assert_eq!(t["collided"], false, "{t}");
            assert_eq!(t["passed"], true, "{t}");
            assert!(t["opening_err_pct"].as_f64().unwrap() < 3.0, "{t}");
        }
    }
    let decisions = json["decisions"].as_array().unwrap();
    assert!(!decisions.is_empty());
    for d in decisions {
        let fit = d["predicted_fit"].as_bool().unwrap();
        let ratio = d["opening_cm"].as_f64().unwrap() / 25.4;
        // The truth: the body fits iff the opening is wider than 25.4 cm.
        assert_eq!(fit, ratio > 1.0, "{d}");
        if fit {
            assert_eq!(d["collided"], false, "{d}");
            assert_eq!(d["passed"], true, "{d}");
        } else {
            assert_eq!(d["passed"], false, "{d}");
        }
    }
}
