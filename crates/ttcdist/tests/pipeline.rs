//! The estimator on exact geometry and the full pipeline on rendered images, against the
//! simulator's ground truth (camera moving with accelerations above 2 m/s^2 along x, y
//! and z while rotating).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::camera::{Camera, Pinhole};
use embodied_sim::imu::specific_force_mps2;
use embodied_sim::render::{RenderParams, Renderer, Shutter};
use embodied_sim::scene::{Plane, Scene, camera_looking_at};
use embodied_sim::trajectory::{Sinusoid, SinusoidTrajectory, Trajectory};
use lk_tracker::{Rect, Status};
use nalgebra::{Isometry3, Vector3};
use ttcdist::{Constraint, EstimateMode, Estimator, Feedback, Pipeline, PipelineParams};

const GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

/// Camera 1.5 m in front of the target at the world origin, looking along world +x
/// (camera x = world -y, camera y = world -z, camera z = world +x), moving on all axes
/// with 4-6 m/s^2 amplitude and rotating by up to 0.05 rad.
fn trajectory(rotate: bool) -> SinusoidTrajectory {
    let eye = Vector3::new(-1.5, 0.0, 0.0);
    let base = camera_looking_at(&eye, &Vector3::zeros(), &Vector3::z()).unwrap();
    let term = |a: [f64; 3], f: f64, p: f64| Sinusoid {
        amplitude: Vector3::from(a),
        freq_hz: f,
        phase_rad: p,
    };
    SinusoidTrajectory {
        world_from_base: base,
        drift_mps: Vector3::zeros(),
        position_terms: vec![
            term([0.0, 0.1, 0.0], 1.1, 0.3),
            term([0.0, 0.0, 0.1], 1.3, 1.1),
            term([0.12, 0.0, 0.0], 0.9, 2.0),
        ],
        rotation_terms: if rotate {
            vec![term([0.03, 0.05, 0.02], 0.7, 0.5)]
        } else {
            Vec::new()
        },
    }
}

/// The point `P` (world) in the rotation-compensated frame of `t0`: `R_wc(t0)^T (P - c)`.
fn point_in_fixed(traj: &SinusoidTrajectory, t0: f64, t: f64, p: &Vector3<f64>) -> Vector3<f64> {
    let r0 = traj.world_from_body(t0).rotation;
    let c = traj.world_from_body(t).translation.vector;
    r0.inverse_transform_vector(&(p - c))
}

/// Feeds gyro (400 Hz) and accelerometer (250 Hz) samples up to `t` (noise-free).
struct Imu {
    next_g: i64,
    next_a: i64,
}

impl Imu {
    /// Gyro and accelerometer samples up to `t` (gyro first: the estimator interpolates
    /// the rotation at accelerometer stamps inside its history).
    #[allow(clippy::type_complexity)]
    fn feed(
        &mut self,
        traj: &SinusoidTrajectory,
        t: f64,
    ) -> (Vec<(f64, [f64; 3])>, Vec<(f64, [f64; 3])>) {
        let g = Vector3::from(GRAVITY);
        let (mut gs, mut acc) = (Vec::new(), Vec::new());
        while self.next_g as f64 / 400.0 <= t + 1e-12 {
            let ts = self.next_g as f64 / 400.0;
            let w = traj.angular_velocity_rps(ts);
            gs.push((ts, [w.x, w.y, w.z]));
            self.next_g += 1;
        }
        while self.next_a as f64 / 250.0 <= t + 1e-12 {
            let ts = self.next_a as f64 / 250.0;
            let a = specific_force_mps2(traj, ts, &g);
            acc.push((ts, [a.x, a.y, a.z]));
            self.next_a += 1;
        }
        (gs, acc)
    }
}

/// Estimator on exact affine homographies of a fronto-parallel patch (2.3).
fn run_estimator(constraint: Constraint, rotate: bool) -> (f64, f64) {
    let traj = trajectory(rotate);
    let p = Vector3::zeros();
    let x0 = point_in_fixed(&traj, 0.0, 0.0, &p);
    let c0 = [x0.x / x0.z, x0.y / x0.z];
    let params = PipelineParams {
        constraint,
        ..PipelineParams::default()
    };
    let mut est = Estimator::new(0.0, c0, params).unwrap();
    let mut imu = Imu {
        next_g: 0,
        next_a: 0,
    };
    let (mut worst_depth, mut worst_pos) = (0.0f64, 0.0f64);
    for k in 1..=(90 * 5) {
        let t = k as f64 / 90.0;
        let (gs, acc) = imu.feed(&traj, t);
        for (ts, g) in gs {
            est.push_gyro(ts, g).unwrap();
        }
        for (ts, a) in acc {
            est.push_accel(ts, a).unwrap();
        }
        let x = point_in_fixed(&traj, 0.0, t, &p);
        let s = x0.z / x.z;
        // x(t) = s x(0) + (X - X0)/Z for every plane point.
        let a = [[s, 0.0, (x.x - x0.x) / x.z], [0.0, s, (x.y - x0.y) / x.z]];
        let e = est.push_affine(t, &a, Status::Converged).unwrap();
        if t > 3.0 {
            assert!(
                matches!(e.mode, EstimateMode::Observed { axes: 7 }),
                "{:?}",
                e.mode
            );
            let z = e.depth.unwrap();
            worst_depth = worst_depth.max((z - x.z).abs() / x.z);
            let cp = e.camera_position.unwrap();
            let err =
                ((cp[0] + x.x).powi(2) + (cp[1] + x.y).powi(2) + (cp[2] + x.z).powi(2)).sqrt();
            worst_pos = worst_pos.max(err);
        }
    }
    (worst_depth, worst_pos)
}

#[test]
fn estimator_phi_exact_geometry() {
    let (d, p) = run_estimator(Constraint::Phi, true);
    assert!(d < 1e-3, "worst relative depth error {d}");
    assert!(p < 2e-3, "worst position error {p} m");
}

#[test]
fn estimator_tau_exact_geometry() {
    let (d, p) = run_estimator(Constraint::Tau, true);
    assert!(d < 1e-2, "worst relative depth error {d}");
    assert!(p < 1e-2, "worst position error {p} m");
}

#[test]
fn no_motion_waits_and_reports_not_excited() {
    let params = PipelineParams::default();
    let mut est = Estimator::new(0.0, [0.0, 0.0], params).unwrap();
    for k in 1..=300 {
        let t = k as f64 / 90.0;
        est.push_accel(t, [0.0, -9.81, 0.0]).unwrap();
        let e = est
            .push_affine(t, &ttcdist::homography::IDENTITY, Status::Converged)
            .unwrap();
        assert_eq!(e.mode, EstimateMode::Waiting);
        assert!(e.depth.is_none() && e.camera_position.is_none());
        if t > 2.05 {
            assert!(e.excitation_mps2.iter().all(|p| *p < 1e-9));
            match est.window_status() {
                Err(ttcdist::Error::NotExcited {
                    axis: 3, threshold, ..
                }) => {
                    assert_eq!(threshold, 2.0)
                }
                other => panic!("expected NotExcited for every axis, got {other:?}"),
            }
        }
    }
}

#[test]
fn efference_copy_estimate_is_scaled_by_inverse_gain() {
    // X'' = -b u for the point (camera acceleration b u): the estimate is Z / b.
    let b = 2.0;
    let z0 = 3.0;
    let params = PipelineParams {
        feedback: Feedback::EfferenceCopy,
        ..PipelineParams::default()
    };
    let mut est = Estimator::new(0.0, [0.0, 0.0], params).unwrap();
    let w = 2.0 * std::f64::consts::PI * 0.8;
    let amp_u = 4.0;
    for k in 1..=(90 * 4) {
        let t = k as f64 / 90.0;
        // Camera z(t) with c'' = b u, u = amp_u sin(w t): c = b amp_u (t/w - sin(w t)/w^2).
        let cz = b * amp_u * (t / w - (w * t).sin() / (w * w));
        let z = z0 - cz;
        let a = [[z0 / z, 0.0, 0.0], [0.0, z0 / z, 0.0]];
        // The command sampled at 1 kHz (held between samples).
        let tc0 = ((t - 1.0 / 90.0) * 1000.0).ceil() as i64;
        for kc in tc0..=(t * 1000.0).floor() as i64 {
            let tc = kc as f64 / 1000.0;
            est.push_control(tc, [0.0, 0.0, amp_u * (w * tc).sin()])
                .unwrap();
        }
        let e = est.push_affine(t, &a, Status::Converged).unwrap();
        if t > 3.0 {
            let zhat = e.depth.unwrap();
            assert!(
                (zhat - z / b).abs() / (z / b) < 5e-3,
                "t {t}: {zhat} vs {}",
                z / b
            );
        }
    }
}

#[test]
fn full_pipeline_on_rendered_images() {
    // 160 x 120 px, 60 deg field of view, 60 fps (small, for a quick debug-build test).
    let (w, h) = (160usize, 120usize);
    let cam = Camera::pinhole_with_hfov(w, h, 60f64.to_radians()).unwrap();
    let pin: Pinhole = match cam.model() {
        embodied_core::camera::CameraModel::Pinhole(p) => *p,
        _ => unreachable!(),
    };
    let traj = trajectory(true);
    // The plane through the world origin, fronto-parallel to the first frame.
    let base = traj.world_from_body(0.0);
    let tex = embodied_core::texture::natural_texture(128, 128, 7).unwrap();
    let plane_pose = Isometry3::from_parts(nalgebra::Translation3::identity(), base.rotation);
    let mut scene = Scene::new();
    scene.add_plane(Plane::textured_gray(plane_pose, tex, 1.6 / 128.0).unwrap());
    let renderer = Renderer::new(
        cam,
        RenderParams {
            supersample: 2,
            noise_sigma: 0.005,
            ..RenderParams::default()
        },
    )
    .unwrap();
    let fps = 60.0;
    let first = renderer
        .render::<f32>(&scene, Shutter::Global(&traj.world_from_body(0.0)), None, 0)
        .unwrap();
    let patch = Rect::new(w / 2 - 25, h / 2 - 25, 50, 50);
    let params = PipelineParams {
        patch_pixels: 2000,
        ..PipelineParams::default()
    };
    let mut pipe = Pipeline::new(pin, &first, 0.0, patch, params).unwrap();
    let mut imu = Imu {
        next_g: 0,
        next_a: 0,
    };
    let mut errs = Vec::new();
    let p_centre = {
        // Where the patch centre's ray meets the plane at t = 0.
        let c = patch.corners();
        let u = 0.25 * (c[0][0] + c[1][0] + c[2][0] + c[3][0]);
        let v = 0.25 * (c[0][1] + c[1][1] + c[2][1] + c[3][1]);
        let ray =
            base.rotation * Vector3::new((u - pin.cx()) / pin.fx(), (v - pin.cy()) / pin.fy(), 1.0);
        let c0 = base.translation.vector;
        let n = base.rotation * Vector3::z();
        let s = -c0.dot(&n) / ray.dot(&n);
        nalgebra::Point3::from(c0 + ray * s)
    };
    for k in 1..=(fps * 3.2) as usize {
        let t = k as f64 / fps;
        let (gs, acc) = imu.feed(&traj, t);
        for (ts, g) in gs {
            pipe.push_gyro(ts, g).unwrap();
        }
        for (ts, a) in acc {
            pipe.push_accel(ts, a).unwrap();
        }
        let img = renderer
            .render::<f32>(
                &scene,
                Shutter::Global(&traj.world_from_body(t)),
                None,
                k as u64,
            )
            .unwrap();
        let e = pipe.push_frame(t, &img).unwrap();
        let x = point_in_fixed(&traj, 0.0, t, &p_centre.coords);
        if t > 2.5 {
            let z = e.depth.expect("depth after the window filled");
            errs.push((z - x.z).abs() / x.z);
        }
    }
    let mean = errs.iter().sum::<f64>() / errs.len() as f64;
    let worst = errs.iter().copied().fold(0.0, f64::max);
    eprintln!("rendered pipeline: mean relative depth error {mean:.4}, worst {worst:.4}");
    assert!(mean < 0.01, "mean relative depth error {mean}");
    assert!(worst < 0.02, "worst relative depth error {worst}");
}
