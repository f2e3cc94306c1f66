//! es-insert in the insertion world: a trial at the strain safety limit aborts with the
//! reason, the controller's
//! line protocol round-trips and drives `insertion-world --stdio`, and `--quick` writes
//! the per-trial records the issue specifies.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};

use embodied::experiments::es_insert::rig::WorldRig;
use embodied_sim::worlds::insertion::WorldParams;
use embodied_sim::worlds::insertion::locks::tubular::{TubularParams, build};
use es_insert::{Abort, InsertParams, insert};

/// A tubular key and lock 3 mm deep (the lock's shortest), so that the dissertation's
/// controller descends the whole way in under a minute of simulated time.
fn shallow_tubular_rig(start: [f64; 6], seed: u64) -> (WorldRig, f64) {
    let setup = build(&TubularParams {
        depth_mm: 3.0,
        ..TubularParams::default()
    })
    .unwrap();
    let params = WorldParams::default();
    let start = setup
        .clear_start(params.solver.prediction_mm, start)
        .unwrap();
    let depth_m = (start[1] + setup.depth_mm) * 1e-3;
    (WorldRig::new(setup, params, start, seed).unwrap(), depth_m)
}

// Not here: "an aligned key inserts in the world in a quick trial". With the
// dissertation's parameters the aligned 3 mm tubular key did not go in within 120 s
// (the estimate stayed at the face, Y = +0.03 mm; strain up to 7.8 px; 72 of 1560 frames
// unregistered), and the trial took 520 s of wall time under load: see
// docs/results/es-insert/2026-12-22-first-runs.md. Cause, measured since
// (docs/results/es-insert/2026-12-22-why-keys-stay-at-the-face.md): the world's keyways
// have 0.1 mm of clearance against the 0.2 / 0.5 mm X / Z wiggle, so the tip lands on the
// face; crates/es-insert/tests/world_aligned.rs pins both sides of that down.

#[test]
fn a_trial_at_the_strain_safety_limit_aborts_with_the_reason() {
    // 2.5 mm off to the side: the key lands on the flat face and the wiggle presses it;
    // a 4 px limit (just above the 3 px dead band) is crossed on contact.
    let (mut rig, depth_m) = shallow_tubular_rig([2.5, 0.5, 0.0, 0.0, 0.0, 0.0], 2);
    let params = InsertParams {
        time_limit_s: 60.0,
        strain_limit_px: 4.0,
        ..InsertParams::default()
    };
    let outcome = insert(&mut rig, &params, depth_m, None).unwrap();
    assert!(!outcome.succeeded && !rig.world().inserted(), "{outcome:?}");
    match outcome.abort {
        Some(Abort::StrainLimit {
            strain_px,
            limit_px,
        }) => assert!(strain_px > limit_px && limit_px == 4.0),
        other => panic!("expected a strain-limit abort, got {other:?} ({outcome:?})"),
    }
}

#[test]
fn control_stdio_drives_the_insertion_worlds_stdio() {
    let mut world = Command::new(env!("CARGO_BIN_EXE_insertion-world"))
        .args([
            "--stdio", "--lock", "dimpled", "--start", "0", "1", "0", "0", "0", "0",
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut control = Command::new(env!("CARGO_BIN_EXE_es-insert"))
        .args(["control", "--stdio", "--depth-mm", "21"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut w_in = world.stdin.take().unwrap();
    let mut w_out = BufReader::new(world.stdout.take().unwrap());
    let mut c_in = control.stdin.take().unwrap();
    let mut c_out = BufReader::new(control.stdout.take().unwrap());
    // The start: the world's pose before any tick.
    writeln!(c_in, r#"{{"t_s": 0, "pose_mm_deg": [0, 1, 0, 0, 0, 0]}}"#).unwrap();
    let b = [0.2, 0.2, 0.5, 0.675, 0.675, 0.675];
    for tick in 0..20 {
        let mut line = String::new();
        c_out.read_line(&mut line).unwrap();
        let out: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!(out["state"], "seeking", "{line}");
        let command: Vec<f64> = out["command_mm_deg"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        // No tactile frames from the world's --stdio (it sends null): the estimate holds
        // at the start and the command is the start plus the modulation (4.4).
        let start = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0];
        for i in 0..6 {
            assert!(
                (command[i] - start[i]).abs() <= b[i] + 1e-9,
                "tick {tick}: {command:?}"
            );
        }
        writeln!(w_in, r#"{{"pose_mm_deg": {command:?}}}"#).unwrap();
        let mut report = String::new();
        w_out.read_line(&mut report).unwrap();
        let r: serde_json::Value = serde_json::from_str(&report).unwrap();
        assert!(r["t_s"].as_f64().unwrap() > 0.0, "{report}");
        // The world's tick report goes to the controller as it is.
        c_in.write_all(report.as_bytes()).unwrap();
    }
    drop(c_in);
    drop(w_in);
    assert!(control.wait().unwrap().success());
    assert!(world.wait().unwrap().success());
}

#[test]
fn control_stdio_round_trips_frames_and_names_the_bad_field() {
    let dir = tempfile::tempdir().unwrap();
    // The gel's reference frame as the first and second tactile frame.
    let (mut rig, _) = shallow_tubular_rig([0.0, 0.5, 0.0, 0.0, 0.0, 0.0], 3);
    use es_insert::Rig;
    rig.read().unwrap();
    let png = dir.path().join("frame.png");
    embodied_core::image::save_gray(&png, rig.frame()).unwrap();
    let mut control = Command::new(env!("CARGO_BIN_EXE_es-insert"))
        .args(["control", "--stdio", "--depth-mm", "3"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut c_in = control.stdin.take().unwrap();
    let p = png.display();
    writeln!(
        c_in,
        r#"{{"t_s": 0, "pose_mm_deg": [0, 0.5, 0, 0, 0, 0], "tactile_png": "{p}"}}"#
    )
    .unwrap();
    writeln!(
        c_in,
        r#"{{"t_s": 0.077, "pose_mm_deg": [0, 0.5, 0, 0, 0, 0], "tactile_png": "{p}"}}"#
    )
    .unwrap();
    // Already in: Y went down by the whole depth.
    writeln!(
        c_in,
        r#"{{"t_s": 0.154, "pose_mm_deg": [0, -2.6, 0, 0, 0, 0]}}"#
    )
    .unwrap();
    writeln!(
        c_in,
        r#"{{"t_s": 0.231, "pose_mm_deg": [0, -2.6, 0, 0, 0]}}"#
    )
    .unwrap();
    drop(c_in);
    let out = control.wait_with_output().unwrap();
    let stdout = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3, "{stdout}");
    assert_eq!(lines[1]["strain_px"], 0.0, "{stdout}");
    assert_eq!(lines[2]["state"], "succeeded", "{stdout}");
    // The fourth line is malformed: exit status 2, the line and the field named.
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(
        stderr.contains("line 4") && stderr.contains("pose_mm_deg"),
        "{stderr}"
    );
}

#[test]
fn quick_run_writes_one_record_per_trial_with_the_specified_fields() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("es");
    let status = Command::new(env!("CARGO_BIN_EXE_es-insert"))
        .args(["--quick", "--seed", "5", "-o"])
        .arg(&out_dir)
        .status()
        .unwrap();
    // Quick trials are too short to insert, but every rate is measured: exit status 0.
    assert_eq!(status.code(), Some(0), "{status:?}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("results.json")).unwrap())
            .unwrap();
    assert_eq!(json["seed"], 5);
    let trials = json["trials"].as_array().unwrap();
    assert!(trials.len() >= 8, "{}", trials.len());
    for t in trials {
        for key in [
            "table",
            "controller",
            "lock",
            "chamfered",
            "axis",
            "start",
            "success",
            "time_s",
            "ground_truth_inserted",
            "aborted",
            "reason",
        ] {
            assert!(t.get(key).is_some(), "{key} missing in {t}");
        }
        let table = t["table"].as_str().unwrap();
        assert!(["4.1", "4.2", "4.4"].contains(&table));
        let c = t["controller"].as_str().unwrap();
        assert!(["esc", "esc+backoff", "cma-es"].contains(&c));
        // Success only where the ground truth agrees.
        if t["success"] == true {
            assert_eq!(t["ground_truth_inserted"], true);
        }
        assert!(
            !t["reason"].as_str().unwrap_or("").starts_with("error"),
            "{t}"
        );
    }
    assert!(trials.iter().any(|t| t["chamfered"] == true));
    assert!(trials.iter().any(|t| t["chamfered"] == false));
    assert!(trials.iter().any(|t| t["controller"] == "cma-es"));
}
