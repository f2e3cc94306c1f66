//! Regressions of issue 5 (mean Phi ATE on the synthetic Table 2.1 sequences): the two
//! estimator errors that remained with perfect inputs (exact affines of the true
//! plane-induced homography, noise-free IMU), checked against the simulator's ground
//! truth depth.
//!
//! 1. A slanted patch: `sqrt(det A_lin)` is `Z0/Z` only for a fronto-parallel plane; on
//!    a plane tilted by ~0.15 rad it is off by `sqrt(1 + q . delta)`, 1-3 % of depth.
//! 2. The z axis gated out (its acceleration RMS below 2 m/s^2) while x/y observe depth:
//!    the observer's rate observation was the slope of `ln Phi_33` over the last 0.1 s
//!    (50 ms late), which with the rate gain 20/s left a depth error of ~1 %.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_sim::imu::specific_force_mps2;
use embodied_sim::scene::camera_looking_at;
use embodied_sim::trajectory::{Sinusoid, SinusoidTrajectory, Trajectory};
use lk_tracker::Status;
use nalgebra::{Matrix3, Vector3};
use ttcdist::homography::affine_of_homography_at;
use ttcdist::{Constraint, EstimateMode, Estimator, PhiSlant, PipelineParams};

const GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];
const DISTANCE_M: f64 = 1.5;

/// A camera 1.5 m from the target, not rotating, shaken with the given position
/// amplitudes (m) along its own x, y, z at 1.0, 1.3 and 1.1 Hz.
fn trajectory(amp: [f64; 3]) -> SinusoidTrajectory {
    let eye = Vector3::new(-DISTANCE_M, 0.0, 0.0);
    let base = camera_looking_at(&eye, &Vector3::zeros(), &Vector3::z()).unwrap();
    let r = base.rotation;
    let term = |axis: Vector3<f64>, f: f64, p: f64| Sinusoid {
        amplitude: r * axis,
        freq_hz: f,
        phase_rad: p,
    };
    SinusoidTrajectory {
        world_from_base: base,
        drift_mps: Vector3::zeros(),
        position_terms: vec![
            term(Vector3::new(amp[0], 0.0, 0.0), 1.0, 0.3),
            term(Vector3::new(0.0, amp[1], 0.0), 1.3, 1.1),
            term(Vector3::new(0.0, 0.0, amp[2]), 1.1, 2.0),
        ],
        rotation_terms: Vec::new(),
    }
}

/// Runs the estimator for 6 s on exact affines (Jacobian at the patch centre of the
/// homography `H = I - c p^T` of the plane `p^T X = 1` in the first camera frame) and
/// returns the worst relative depth error after 3 s and the union of observed axes.
fn worst_depth_error(
    constraint: Constraint,
    amp: [f64; 3],
    normal: Vector3<f64>,
    phi_slant: PhiSlant,
) -> (f64, u8) {
    let traj = trajectory(amp);
    let r0 = traj.world_from_body(0.0).rotation;
    let c0 = traj.world_from_body(0.0).translation.vector;
    let n = normal.normalize();
    let target = Vector3::new(0.0, 0.0, DISTANCE_M);
    let p = n / n.dot(&target);
    let x0 = [0.0, 0.0];
    let params = PipelineParams {
        constraint,
        phi_slant,
        ..PipelineParams::default()
    };
    let mut est = Estimator::new(0.0, x0, params).unwrap();
    let g = Vector3::from(GRAVITY);
    let (mut next_g, mut next_a) = (0i64, 0i64);
    let (mut worst, mut axes) = (0.0f64, 0u8);
    for k in 1..=(90 * 6) {
        let t = k as f64 / 90.0;
        while next_g as f64 / 400.0 <= t + 1e-12 {
            est.push_gyro(next_g as f64 / 400.0, [0.0; 3]).unwrap();
            next_g += 1;
        }
        while next_a as f64 / 250.0 <= t + 1e-12 {
            let ts = next_a as f64 / 250.0;
            let a = specific_force_mps2(&traj, ts, &g);
            est.push_accel(ts, [a.x, a.y, a.z]).unwrap();
            next_a += 1;
        }
        let c = r0.inverse_transform_vector(&(traj.world_from_body(t).translation.vector - c0));
        let h: Matrix3<f64> = Matrix3::identity() - c * p.transpose();
        let a = affine_of_homography_at(&h, x0);
        let e = est.push_affine(t, &a, Status::Converged).unwrap();
        if t > 3.0 {
            if let EstimateMode::Observed { axes: m } = e.mode {
                axes |= m;
            }
            let z_true = target.z - c.z;
            worst = worst.max((e.depth.unwrap() / z_true - 1.0).abs());
        }
    }
    (worst, axes)
}

#[test]
fn slanted_patch_depth_is_unbiased() {
    // Tilted by ~0.15 rad about both image axes, all axes excited.
    let normal = Vector3::new(0.15, -0.15, 1.0);
    let amp = [0.15, 0.12, 0.12];
    let (planar, axes) = worst_depth_error(Constraint::Phi, amp, normal, PhiSlant::Planar);
    assert_eq!(axes, 7);
    assert!(
        planar < 1e-3,
        "slanted-plane model: worst depth error {planar}"
    );
    // (2.3) read literally is biased here: the test would catch the old behaviour.
    let (fronto, _) = worst_depth_error(Constraint::Phi, amp, normal, PhiSlant::FrontoParallel);
    assert!(
        fronto > 5e-3,
        "fronto-parallel model: worst depth error {fronto}"
    );
}

#[test]
fn depth_is_unbiased_when_z_is_gated_out() {
    // Fronto-parallel patch; z acceleration RMS 0.05 (2 pi 1.1)^2 / sqrt 2 = 1.7 m/s^2,
    // below the 2 m/s^2 gate: x and y observe depth, z never does.
    let amp = [0.15, 0.12, 0.05];
    let (worst, axes) = worst_depth_error(Constraint::Phi, amp, Vector3::z(), PhiSlant::Planar);
    assert_eq!(
        axes, 3,
        "z must be gated out for this test to mean anything"
    );
    assert!(worst < 1e-3, "worst depth error {worst}");
}

#[test]
fn slanted_patch_tau_depth_is_unbiased() {
    // The tau-constraint integrates Phi from F: the slant enters through F_Z of (2.4).
    let normal = Vector3::new(0.15, -0.15, 1.0);
    let amp = [0.15, 0.12, 0.12];
    let (planar, axes) = worst_depth_error(Constraint::Tau, amp, normal, PhiSlant::Planar);
    assert_eq!(axes, 7);
    let (fronto, _) = worst_depth_error(Constraint::Tau, amp, normal, PhiSlant::FrontoParallel);
    eprintln!("tau worst depth error: slanted model {planar}, fronto-parallel {fronto}");
    assert!(
        planar < 2e-3,
        "slanted-plane model: worst depth error {planar}"
    );
    assert!(
        fronto > 5e-3,
        "fronto-parallel model: worst depth error {fronto}"
    );
}
