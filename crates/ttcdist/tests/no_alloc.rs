//! Once warmed (window full, rings full), pushing IMU samples, controls and frames
//! allocates nothing: the `allocation-counter` crate's counting allocator checks it.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use lk_tracker::Status;
use ttcdist::{Constraint, Estimator, Feedback, PipelineParams};

/// Camera motion along all axes, point at 2 m (fronto-parallel patch, no rotation).
fn point(t: f64) -> [f64; 3] {
    let w = 2.0 * std::f64::consts::PI;
    [
        0.1 * (1.1 * w * t).sin(),
        -0.1 * (1.3 * w * t).sin(),
        2.0 - 0.12 * (0.9 * w * t).sin(),
    ]
}

fn accel(t: f64) -> [f64; 3] {
    let w = 2.0 * std::f64::consts::PI;
    // Camera acceleration c'' = -X'' minus gravity (+y down): a^m = c'' - g.
    [
        0.1 * (1.1 * w).powi(2) * (1.1 * w * t).sin(),
        -0.1 * (1.3 * w).powi(2) * (1.3 * w * t).sin(),
        -0.12 * (0.9 * w).powi(2) * (0.9 * w * t).sin(),
    ]
}

fn drive(est: &mut Estimator, from_k: usize, to_k: usize) {
    let x0 = point(0.0);
    for k in from_k..to_k {
        let t = k as f64 / 90.0;
        // 4 gyro and 3 accelerometer samples per frame (360 / 270 Hz).
        for j in 0..4 {
            est.push_gyro(t - (3 - j) as f64 / 360.0, [0.0; 3]).unwrap();
        }
        for j in 0..3 {
            let ta = t - (2 - j) as f64 / 270.0;
            let a = accel(ta);
            est.push_accel(ta, [a[0], a[1] - 9.81, a[2]]).unwrap();
            est.push_control(ta, a).unwrap();
        }
        let x = point(t);
        let s = x0[2] / x[2];
        let a = [
            [s, 0.0, (x[0] - x0[0]) / x[2]],
            [0.0, s, (x[1] - x0[1]) / x[2]],
        ];
        std::hint::black_box(est.push_affine(t, &a, Status::Converged).unwrap());
    }
}

#[test]
fn estimator_allocates_nothing_once_warm() {
    for constraint in [Constraint::Phi, Constraint::Tau] {
        for feedback in [Feedback::MeasuredAcceleration, Feedback::EfferenceCopy] {
            let params = PipelineParams {
                constraint,
                feedback,
                ..PipelineParams::default()
            };
            let mut est = Estimator::new(0.0, [0.0, 0.0], params).unwrap();
            drive(&mut est, 1, 250);
            let n = allocation_counter::measure(|| drive(&mut est, 250, 400)).count_total;
            assert_eq!(
                n, 0,
                "{constraint:?} {feedback:?}: {n} allocations in 150 frames"
            );
        }
    }
}
