#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The rolling-shutter option (`StabilizerParams::rolling_shutter_readout_s`) against the
//! truth of a pure-rotation sequence rendered row by row: each row of a frame sees the
//! orientation of its own readout time, and the truth of a frame is its middle row's.

use amc_stabilize::synth::{RotationWorld, periodic_shake_at};
use amc_stabilize::{Error, Stabilizer, StabilizerParams};
use embodied_core::camera::{Camera, Pinhole};
use embodied_core::image::RgbImage;
use embodied_core::so3;
use nalgebra::{Rotation3, Vector3};

const FPS: f64 = 60.0;
const READOUT_S: f64 = 0.012;
const AMPLITUDE_DEG: f64 = 1.5;

fn camera() -> Camera {
    Camera::new(192, 108, Pinhole::new(111.0, 111.0, 95.5, 53.5).unwrap()).unwrap()
}

/// Middle-row time of frame `i` (rows read from `i / fps`, one every `readout / h`).
fn middle_time(i: usize, h: usize) -> f64 {
    i as f64 / FPS + 0.5 * (h as f64 - 1.0) * READOUT_S / h as f64
}

/// Body-frame angular velocity (rad/s) at `t`.
fn angular_velocity(t: f64) -> Vector3<f64> {
    let dt = 1e-5;
    let a = periodic_shake_at(t - dt, AMPLITUDE_DEG);
    let b = periodic_shake_at(t + dt, AMPLITUDE_DEG);
    so3::log(&(a.inverse() * b)) / (2.0 * dt)
}

struct Run {
    /// Frame-to-frame rotation error, RMS (deg).
    frame_to_frame_deg: f64,
    /// RMS of |estimated - true| readout angular velocity over frames 10.. (deg/s).
    omega_error_dps: f64,
    /// RMS of the true angular velocity over the same frames (deg/s).
    omega_rms_dps: f64,
}

fn run(readout_model_s: f64, n: usize) -> Run {
    let world = RotationWorld::new(900, 600, 300.0, 3).unwrap();
    let cam = camera();
    let h = cam.height();
    let params = StabilizerParams {
        downsample: 1,
        rolling_shutter_readout_s: readout_model_s,
        ..StabilizerParams::default()
    };
    let mut stab = Stabilizer::new(cam, FPS, params).unwrap();
    let mut frame = RgbImage::new(cam.width(), h, [0; 3]).unwrap();
    let mut est = Vec::new();
    let mut truth = Vec::new();
    let (mut e2, mut w2, mut count) = (0.0, 0.0, 0usize);
    for i in 0..n {
        let t0 = i as f64 / FPS;
        world.render_rolling_into(
            &cam,
            |v| periodic_shake_at(t0 + v as f64 * READOUT_S / h as f64, AMPLITUDE_DEG),
            &mut frame,
        );
        let out = stab.push(&frame).unwrap();
        assert!(out.track.is_usable(), "frame {i}: {:?}", out.track);
        let q = so3::quat_from_wxyz(out.orientation_wxyz).unwrap();
        est.push(so3::quat_to_rotation(&q));
        truth.push(periodic_shake_at(middle_time(i, h), AMPLITUDE_DEG));
        if i >= 10 {
            let w_true = angular_velocity(middle_time(i, h));
            let w_est = Vector3::from(out.readout_angular_velocity_rps);
            e2 += (w_est - w_true).norm_squared();
            w2 += w_true.norm_squared();
            count += 1;
        }
    }
    let mut s = 0.0;
    for j in 1..n {
        let d_est: Rotation3<f64> = est[j - 1].inverse() * est[j];
        let d_true = truth[j - 1].inverse() * truth[j];
        let e = so3::log(&(d_est.inverse() * d_true)).norm().to_degrees();
        s += e * e;
    }
    Run {
        frame_to_frame_deg: (s / (n - 1) as f64).sqrt(),
        omega_error_dps: (e2 / count as f64).sqrt().to_degrees(),
        omega_rms_dps: (w2 / count as f64).sqrt().to_degrees(),
    }
}

#[test]
fn the_readout_model_removes_the_rolling_shutter_error() {
    let n = 72;
    let global = run(0.0, n);
    let rolling = run(READOUT_S, n);
    eprintln!(
        "frame-to-frame error: rotation-only warp {:.4} deg, rolling-shutter warp {:.4} deg; readout angular velocity error {:.1} of {:.1} deg/s RMS",
        global.frame_to_frame_deg,
        rolling.frame_to_frame_deg,
        rolling.omega_error_dps,
        rolling.omega_rms_dps
    );
    assert!(
        rolling.frame_to_frame_deg < 0.5 * global.frame_to_frame_deg,
        "the readout model should at least halve the error: {} vs {}",
        rolling.frame_to_frame_deg,
        global.frame_to_frame_deg
    );
    assert!(
        rolling.omega_error_dps < 0.15 * rolling.omega_rms_dps,
        "readout angular velocity error {} of {} deg/s RMS",
        rolling.omega_error_dps,
        rolling.omega_rms_dps
    );
    // Without a readout model the velocity is not estimated.
    assert_eq!(global.omega_error_dps, global.omega_rms_dps);
}

#[test]
fn a_readout_longer_than_a_frame_is_an_error() {
    for bad in [1.0 / FPS, 0.5, -0.001, f64::NAN] {
        let params = StabilizerParams {
            rolling_shutter_readout_s: bad,
            ..StabilizerParams::default()
        };
        match Stabilizer::new(camera(), FPS, params) {
            Err(Error::InvalidParameter { name, .. }) => {
                assert_eq!(name, "rolling_shutter_readout_s");
            }
            other => panic!("{bad}: expected an invalid-parameter error, got {other:?}"),
        }
    }
}
