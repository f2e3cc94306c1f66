//! Omnidirectional base: contact reported when the body box meets a target and not
//! before; unknown gain, leaky-integrator acceleration commands, hal plumbing.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;

use embodied_core::camera::Camera as Calibration;
use embodied_sim::robot::TouchPhase;
use embodied_sim::{CommandMode, OmniBase, OmniBaseParams, Scene, SimCameraParams};
use hal::{Actuator, Camera, Control, Robot, TactileSensor};
use nalgebra::{Isometry3, Vector3};

const TARGET_X_M: f64 = 1.0;
const TARGET_HALF_M: f64 = 0.05;

fn world() -> Arc<Scene> {
    let mut scene = Scene::new();
    // A 10 cm cube on the floor, 1 m ahead of the robot's centre.
    scene
        .add_box(
            "target",
            Isometry3::translation(TARGET_X_M, 0.0, TARGET_HALF_M),
            Vector3::repeat(TARGET_HALF_M),
            [1.0, 0.0, 0.0],
        )
        .unwrap();
    Arc::new(scene)
}

fn params(mode: CommandMode, gain_b: f64) -> OmniBaseParams {
    OmniBaseParams {
        gain_b,
        mode,
        camera: SimCameraParams {
            render: embodied_sim::RenderParams {
                supersample: 1,
                ..Default::default()
            },
            ..SimCameraParams::default()
        },
        ..OmniBaseParams::default()
    }
}

fn calibration() -> Calibration {
    Calibration::pinhole_with_hfov(32, 24, 2.0).unwrap()
}

fn cmd(names: [&str; 3], values: [f64; 3]) -> Control {
    Control::new(0, names.map(String::from).to_vec(), values.to_vec()).unwrap()
}

#[test]
fn contact_is_reported_when_box_meets_target_and_not_before() {
    let mut robot = OmniBase::new(
        world(),
        calibration(),
        params(CommandMode::Velocity, 0.5),
        0,
    )
    .unwrap();
    let half_len = robot.params().half_extents_m.x;
    // Body front reaches the target face at x = TARGET_X - TARGET_HALF - half_len.
    let contact_x = TARGET_X_M - TARGET_HALF_M - half_len;
    robot
        .command(&cmd(["vx", "vy", "wz"], [0.4, 0.0, 0.0]))
        .unwrap(); // 0.2 m/s with b = 0.5
    let mut events = Vec::new();
    let mut touched_at = None;
    for _ in 0..600 {
        let t = robot.step(10_000_000).unwrap();
        robot.poll_touches(&mut events);
        let x = robot.world_from_body().translation.x;
        if touched_at.is_none() {
            if events.is_empty() {
                assert!(x < contact_x + 1e-6, "no contact reported at x = {x}");
                // Not before: every step without an event leaves a visible gap or the
                // step that closes it.
            } else {
                touched_at = Some((t, x));
            }
        }
    }
    let (t_ns, x) = touched_at.expect("a contact event");
    assert_eq!(events.len(), 1, "one Began event, no chatter: {events:?}");
    let e = &events[0];
    assert_eq!(e.phase, TouchPhase::Began);
    assert_eq!(e.solid, "target");
    // At contact the body's front is at the target face (within the f32 and bisection
    // tolerance), and the time matches distance / speed.
    assert!(
        (x - contact_x).abs() < 1e-3,
        "stopped at {x}, face at {contact_x}"
    );
    let expected_s = contact_x / 0.2;
    assert!(
        (t_ns as f64 * 1e-9 - expected_s).abs() <= 0.011,
        "touched at {t_ns} ns"
    );
    assert!(
        (e.point_world_m.x - (TARGET_X_M - TARGET_HALF_M)).abs() < 2e-3,
        "{:?}",
        e.point_world_m
    );
    assert!(e.normal_world.x > 0.99);
    assert!(robot.is_touching(0));
    // The bumper skin lights up while touching.
    let mut tactile = Vec::new();
    robot.poll_tactile(&mut tactile).unwrap();
    let img = tactile[0].image.to_gray();
    assert!(img.as_slice().iter().any(|&v| v > 0.5));
    // Backing off ends the touch.
    robot
        .command(&cmd(["vx", "vy", "wz"], [-0.4, 0.0, 0.0]))
        .unwrap();
    robot.step(100_000_000).unwrap();
    robot.poll_touches(&mut events);
    assert_eq!(events.last().unwrap().phase, TouchPhase::Ended);
    assert!(!robot.is_touching(0));
}

#[test]
fn passing_beside_the_target_reports_no_contact() {
    let mut p = params(CommandMode::Velocity, 1.0);
    // Offset sideways so the body clears the cube by 1 cm.
    p.start_xy_m = [0.0, 0.127 + TARGET_HALF_M + 0.01];
    let mut robot = OmniBase::new(world(), calibration(), p, 0).unwrap();
    robot
        .command(&cmd(["vx", "vy", "wz"], [0.5, 0.0, 0.0]))
        .unwrap();
    robot.step(4_000_000_000).unwrap();
    let mut events = Vec::new();
    robot.poll_touches(&mut events);
    assert!(events.is_empty(), "{events:?}");
    assert!((robot.world_from_body().translation.x - 2.0).abs() < 1e-9);
}

#[test]
fn acceleration_mode_is_a_leaky_integrator_with_gain_b() {
    let mut p = params(CommandMode::Acceleration, 2.0);
    p.start_xy_m = [-50.0, 5.0]; // far from the target
    let mut robot = OmniBase::new(world(), calibration(), p, 0).unwrap();
    assert_eq!(robot.actuator_names(), ["ax", "ay", "aw"]);
    robot
        .command(&cmd(["ax", "ay", "aw"], [0.1, 0.0, 0.0]))
        .unwrap();
    robot.step(10_000_000_000).unwrap();
    let tau = 10.0f64;
    let t = 10.0f64;
    // v(t) = tau u (1 - e^{-t/tau}); x(t) = b tau u (t - tau (1 - e^{-t/tau})).
    let v = robot.velocity_command()[0];
    assert!((v - tau * 0.1 * (1.0 - (-t / tau).exp())).abs() < 1e-9);
    let x = robot.world_from_body().translation.x + 50.0;
    let x_expected = 2.0 * tau * 0.1 * (t - tau * (1.0 - (-t / tau).exp()));
    assert!((x - x_expected).abs() < 1e-6, "{x} vs {x_expected}");
    // Bad commands are errors, not panics.
    assert!(robot.command(&cmd(["vx", "vy", "wz"], [0.0; 3])).is_err());
    assert!(robot.step(0).is_err());
}

#[test]
fn camera_frames_are_delivered_at_the_frame_rate() {
    let mut robot = OmniBase::new(
        world(),
        calibration(),
        params(CommandMode::Velocity, 1.0),
        3,
    )
    .unwrap();
    robot.step(100_000_000).unwrap();
    let mut frames = Vec::new();
    robot.poll_frames(&mut frames).unwrap();
    // 30 fps over [0, 100 ms]: frames at 0, 33.3, 66.7, 100 ms.
    let stamps: Vec<i64> = frames.iter().map(|f| f.stamp_ns).collect();
    assert_eq!(stamps, vec![0, 33_333_333, 66_666_666, 99_999_999]);
    // The red target is ahead of the level camera: some pixels see it.
    let g = frames[0].image.to_gray();
    assert!(g.as_slice().iter().any(|&v| v > 0.2));
    assert!(robot.ground_truth().is_some());
    assert!(Robot::camera(&mut robot).unwrap().calibration().is_some());
}
