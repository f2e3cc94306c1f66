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

/// The full pipeline (tracking included) on frames warped from a texture: a camera
/// moving along its optical axis and sideways in front of a fronto-parallel plane.
#[test]
fn pipeline_allocates_nothing_once_warm() {
    use embodied_core::camera::Pinhole;
    use embodied_core::image::GrayImage;
    let tex = embodied_core::texture::natural_texture(256, 256, 5).unwrap();
    let (w, h) = (160usize, 120usize);
    let f = 120.0;
    let cam = Pinhole::new(f, f, 79.5, 59.5).unwrap();
    // Texture pixel = centre + (image pixel - principal point) * zoom + shift.
    let frame = |t: f64| -> GrayImage {
        let x = point(t);
        let zoom = x[2] / 2.0;
        let (sx, sy) = (x[0] * f / 2.0, x[1] * f / 2.0);
        GrayImage::from_fn(w, h, |u, v| {
            let tx = 128.0 + (u as f64 - 79.5) * zoom - sx;
            let ty = 128.0 + (v as f64 - 59.5) * zoom - sy;
            tex.sample_bilinear(tx as f32, ty as f32).unwrap_or(0.5)
        })
        .unwrap()
    };
    let frames: Vec<GrayImage> = (0..=330).map(|k| frame(k as f64 / 90.0)).collect();
    let params = PipelineParams {
        patch_pixels: 1500,
        ..PipelineParams::default()
    };
    let patch = lk_tracker::Rect::new(55, 35, 50, 50);
    let mut pipe = ttcdist::Pipeline::new(cam, &frames[0], 0.0, patch, params).unwrap();
    let run = |pipe: &mut ttcdist::Pipeline, from: usize, to: usize| {
        for (k, img) in frames.iter().enumerate().take(to).skip(from) {
            let t = k as f64 / 90.0;
            for j in 0..4 {
                pipe.push_gyro(t - (3 - j) as f64 / 360.0, [0.0; 3])
                    .unwrap();
            }
            for j in 0..3 {
                let ta = t - (2 - j) as f64 / 270.0;
                let a = accel(ta);
                pipe.push_accel(ta, [a[0], a[1] - 9.81, a[2]]).unwrap();
            }
            let e = pipe.push_frame(t, img).unwrap();
            std::hint::black_box(e);
        }
    };
    run(&mut pipe, 1, 220);
    let n = allocation_counter::measure(|| run(&mut pipe, 220, 330)).count_total;
    assert_eq!(n, 0, "{n} allocations in 110 frames");
}
