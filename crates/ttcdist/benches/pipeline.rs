//! Speed of [`ttcdist::Pipeline::push_frame`] (tracking, Phi/F, window solves, observer)
//! with its gyro and accelerometer samples, on a sequence rendered once with
//! embodied-sim in the setup: 640x480 grey frames at 90 fps of a textured plane 1.5 m
//! away, the camera shaking on all axes (4-6 m/s^2) and rotating; the dissertation's
//! parameters (100x100 patch subsampled to 4000 px, 2 s window at 100 Hz).
//!
//! `cargo bench -p ttcdist --bench pipeline`; goal: >= 5,000 frames/s on one core
//! (median push_frame <= 200 us).
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use embodied_core::camera::{Camera, CameraModel, Pinhole};
use embodied_core::image::GrayImage;
use embodied_sim::imu::specific_force_mps2;
use embodied_sim::render::{RenderParams, Renderer, Shutter};
use embodied_sim::scene::{Plane, Scene, camera_looking_at};
use embodied_sim::trajectory::{Sinusoid, SinusoidTrajectory, Trajectory};
use lk_tracker::Rect;
use nalgebra::{Isometry3, Vector3};
use ttcdist::{Pipeline, PipelineParams};

struct Frame {
    t: f64,
    image: GrayImage,
    gyro: Vec<(f64, [f64; 3])>,
    accel: Vec<(f64, [f64; 3])>,
}

fn sequence() -> (Pinhole, Vec<Frame>, GrayImage) {
    let (w, h) = (640usize, 480usize);
    let cam = Camera::pinhole_with_hfov(w, h, 60f64.to_radians()).unwrap();
    let CameraModel::Pinhole(pin) = *cam.model() else {
        unreachable!()
    };
    let eye = Vector3::new(-1.5, 0.0, 0.0);
    let base = camera_looking_at(&eye, &Vector3::zeros(), &Vector3::z()).unwrap();
    let term = |a: [f64; 3], f: f64, p: f64| Sinusoid {
        amplitude: Vector3::from(a),
        freq_hz: f,
        phase_rad: p,
    };
    let traj = SinusoidTrajectory {
        world_from_base: base,
        drift_mps: Vector3::zeros(),
        position_terms: vec![
            term([0.0, 0.1, 0.0], 1.1, 0.3),
            term([0.0, 0.0, 0.1], 1.3, 1.1),
            term([0.12, 0.0, 0.0], 0.9, 2.0),
        ],
        rotation_terms: vec![term([0.03, 0.05, 0.02], 0.7, 0.5)],
    };
    let r0 = traj.world_from_body(0.0);
    let tex = embodied_core::texture::natural_texture(512, 512, 3).unwrap();
    let mut scene = Scene::new();
    scene.add_plane(
        Plane::textured_gray(
            Isometry3::from_parts(nalgebra::Translation3::identity(), r0.rotation),
            tex,
            2.0 / 512.0,
        )
        .unwrap(),
    );
    let renderer = Renderer::new(
        cam,
        RenderParams {
            supersample: 1,
            noise_sigma: 0.005,
            ..RenderParams::default()
        },
    )
    .unwrap();
    let first = renderer
        .render::<f32>(&scene, Shutter::Global(&r0), None, 0)
        .unwrap();
    let g = Vector3::new(0.0, 0.0, -9.81);
    let (mut kg, mut ka) = (0i64, 0i64);
    let mut frames = Vec::new();
    for k in 1..=270 {
        let t = k as f64 / 90.0;
        let mut gyro = Vec::new();
        let mut accel = Vec::new();
        while kg as f64 / 400.0 <= t {
            let ts = kg as f64 / 400.0;
            let w = traj.angular_velocity_rps(ts);
            gyro.push((ts, [w.x, w.y, w.z]));
            kg += 1;
        }
        while ka as f64 / 250.0 <= t {
            let ts = ka as f64 / 250.0;
            let a = specific_force_mps2(&traj, ts, &g);
            accel.push((ts, [a.x, a.y, a.z]));
            ka += 1;
        }
        let image = renderer
            .render::<f32>(
                &scene,
                Shutter::Global(&traj.world_from_body(t)),
                None,
                k as u64,
            )
            .unwrap();
        frames.push(Frame {
            t,
            image,
            gyro,
            accel,
        });
    }
    (pin, frames, first)
}

fn bench(c: &mut Criterion) {
    let (pin, frames, first) = sequence();
    let patch = Rect::new(270, 190, 100, 100);
    let new_pipe = || Pipeline::new(pin, &first, 0.0, patch, PipelineParams::default()).unwrap();
    let mut pipe = new_pipe();
    let mut idx = 0usize;
    c.bench_function(
        "push_frame (640x480, 4000 px patch, IMU, window solve)",
        |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    if idx == frames.len() {
                        pipe = new_pipe();
                        idx = 0;
                    }
                    let f = &frames[idx];
                    let start = Instant::now();
                    for &(t, w) in &f.gyro {
                        pipe.push_gyro(t, w).unwrap();
                    }
                    for &(t, a) in &f.accel {
                        pipe.push_accel(t, a).unwrap();
                    }
                    let e = pipe.push_frame(f.t, &f.image).unwrap();
                    total += start.elapsed();
                    std::hint::black_box(e);
                    idx += 1;
                }
                total
            });
        },
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
