#![allow(clippy::unwrap_used, clippy::expect_used)]
//! `evr-jump plan` round trip: a log written by our world as CSV, planned from the file
//! alone, the JSON plan read back and played in the same world, lands.

use embodied::experiments::evr_jump::plan_file::{PlanFile, plan_from_log};
use embodied_sim::worlds::jump::{JumpWorld, JumpWorldParams, Surface};
use evr_jump::procedure::{MeasureParams, jump, measure};

#[test]
fn plan_from_a_csv_of_our_world_lands_when_replayed_from_the_json() {
    let dir = tempfile::tempdir().unwrap();
    let wp = JumpWorldParams {
        line_distance_m: 2.5,
        ..JumpWorldParams::default()
    };
    let mut world = JumpWorld::new(wp).unwrap();
    let (fy, cy) = world.fy_cy_px();
    let m = measure(&mut world, &MeasureParams::new(fy, cy)).unwrap();
    let csv = dir.path().join("log.csv");
    std::fs::write(&csv, m.log.to_csv()).unwrap();
    let plan = plan_from_log(&csv, 70.0).unwrap();
    let json = dir.path().join("plan.json");
    std::fs::write(&json, serde_json::to_string(&plan).unwrap()).unwrap();
    let back: PlanFile = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    jump(
        &mut world,
        &back.ctrl,
        back.dt_s,
        back.launch_angle_deg.to_radians(),
        m.lift_command,
        3.0,
    )
    .unwrap();
    let out = world.outcome();
    assert!(matches!(out.landing, Some((Surface::Far, _))), "{out:?}");
    // The plan's launch velocity, in metres through the world's gain, is what the body
    // had when the legs switched off (the flight after it loses ~2 % to the feet).
    let (vx, vz) = out.launch_velocity_mps;
    let want = back.v_launch * wp.gain;
    assert!(
        ((vx * vx + vz * vz).sqrt() / want - 1.0).abs() < 0.01,
        "launch speed {} m/s vs planned {want} m/s",
        (vx * vx + vz * vz).sqrt()
    );
    assert!(
        (vz.atan2(vx).to_degrees() - 70.0).abs() < 0.5,
        "launch angle"
    );
}

#[test]
fn an_mcap_log_of_our_world_plans_the_same_jump_as_its_csv() {
    let dir = tempfile::tempdir().unwrap();
    let wp = JumpWorldParams {
        line_distance_m: 2.0,
        ..JumpWorldParams::default()
    };
    let mut world = JumpWorld::new(wp).unwrap();
    let (fy, cy) = world.fy_cy_px();
    let m = measure(&mut world, &MeasureParams::new(fy, cy)).unwrap();
    let (csv, mcap) = (dir.path().join("log.csv"), dir.path().join("log.mcap"));
    std::fs::write(&csv, m.log.to_csv()).unwrap();
    m.log.write_mcap(&mcap, m.log_start_ns).unwrap();
    let (a, b) = (
        plan_from_log(&csv, 70.0).unwrap(),
        plan_from_log(&mcap, 70.0).unwrap(),
    );
    // The CSV rounds u and phi to its printed digits; the MCAP keeps every bit.
    assert!(
        (a.d_embodied / b.d_embodied - 1.0).abs() < 1e-6,
        "{} vs {}",
        a.d_embodied,
        b.d_embodied
    );
    assert!((a.v_launch / b.v_launch - 1.0).abs() < 1e-6);
    assert_eq!(a.ctrl.len(), b.ctrl.len());
}

#[test]
fn malformed_csv_is_refused_naming_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("bad.csv");
    std::fs::write(&csv, "t_s,u,phi\n0.000,1.0,0.1\n0.001,oops,\n").unwrap();
    let err = plan_from_log(&csv, 70.0).unwrap_err();
    let text = embodied::report::error_chain(&err);
    assert!(text.contains("line 3"), "{text}");
}
