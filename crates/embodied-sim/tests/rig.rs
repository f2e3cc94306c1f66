//! The trajectory-driven rig behind hal::Robot: frames and IMU samples on the robot's
//! clock, deterministic in the seed.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;

use embodied_core::camera::Camera as Calibration;
use embodied_sim::trajectory::{HandHeldParams, hand_held_fixating};
use embodied_sim::{ImuParams, Plane, Scene, SimCameraParams, TrajectoryRig};
use hal::Robot;
use nalgebra::{Isometry3, Vector3};

fn rig(seed: u64) -> TrajectoryRig {
    let p = HandHeldParams::default();
    let traj = hand_held_fixating(&p, 1).unwrap();
    let tex = embodied_core::texture::natural_texture(48, 48, 2).unwrap();
    let base = traj.world_from_base;
    let plane_pose = Isometry3::from_parts(p.target_m.into(), base.rotation);
    let mut scene = Scene::new();
    scene.add_plane(Plane::textured_gray(plane_pose, tex, 0.02).unwrap());
    let cam = SimCameraParams {
        fps: 90.0,
        line_time_s: 1e-4,
        render: embodied_sim::RenderParams {
            supersample: 1,
            noise_sigma: 0.01,
            ..Default::default()
        },
        ..SimCameraParams::default()
    };
    TrajectoryRig::new(
        Arc::new(traj),
        Arc::new(scene),
        Calibration::pinhole_with_hfov(32, 24, 1.2).unwrap(),
        cam,
        ImuParams::default(),
        seed,
    )
    .unwrap()
}

#[test]
fn rig_delivers_frames_and_imu_on_its_clock_deterministically() {
    let run = |seed| {
        let mut r = rig(seed);
        let t = r.step(50_000_000).unwrap();
        assert_eq!(t, 50_000_000);
        let mut frames = Vec::new();
        r.camera().unwrap().poll_frames(&mut frames).unwrap();
        let mut imu = Vec::new();
        r.imu().unwrap().poll_imu(&mut imu).unwrap();
        let gt = r.ground_truth().unwrap();
        assert!((gt.position - Vector3::new(0.0, 0.0, 1.0)).norm() < 0.5);
        (frames, imu)
    };
    let (frames, imu) = run(4);
    // 90 fps over [0, 50 ms]: stamps 0, 11.1, 22.2, 33.3, 44.4 ms; buffer of 4 keeps the
    // newest four.
    assert_eq!(frames.len(), 4);
    assert!(frames.windows(2).all(|w| w[0].stamp_ns < w[1].stamp_ns));
    assert!(frames.iter().all(|f| f.stamp_ns <= 50_000_000));
    // 400 Hz gyro stamps 0..=50 ms.
    assert_eq!(imu.len(), 21);
    let (frames2, imu2) = run(4);
    assert_eq!(frames, frames2);
    assert_eq!(imu, imu2);
    let (frames3, _) = run(5);
    assert_ne!(frames, frames3);
}
