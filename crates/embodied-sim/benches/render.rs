//! Criterion benchmark of the ray caster at chapter 2's camera size (848x480 gray, a
//! textured fixated patch in a textured room of 5 planes), with 1x1, 2x2 and 3x3
//! supersampling: what one simulated frame costs.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use embodied_core::camera::{Camera, Pinhole};
use embodied_core::texture::natural_texture;
use embodied_sim::{Plane, RenderParams, Renderer, Scene, camera_looking_at};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

fn scene() -> Scene {
    let mut scene = Scene::new();
    let wall = natural_texture(512, 512, 1).unwrap();
    let patch = natural_texture(256, 256, 2).unwrap();
    // Floor, far wall, two side walls (8 m room), and a 0.5 m patch 2 m ahead.
    let poses = [
        Isometry3::from_parts(Translation3::new(4.0, 0.0, 0.0), UnitQuaternion::identity()),
        Isometry3::from_parts(
            Translation3::new(8.0, 0.0, 2.0),
            UnitQuaternion::from_euler_angles(0.0, std::f64::consts::FRAC_PI_2, 0.0),
        ),
        Isometry3::from_parts(
            Translation3::new(4.0, 4.0, 2.0),
            UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_2, 0.0, 0.0),
        ),
        Isometry3::from_parts(
            Translation3::new(4.0, -4.0, 2.0),
            UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_2, 0.0, 0.0),
        ),
    ];
    for pose in poses {
        scene.add_plane(Plane::textured_gray(pose, wall.clone(), 8.0 / 512.0).unwrap());
    }
    let patch_pose = Isometry3::from_parts(
        Translation3::new(2.0, 0.0, 1.0),
        UnitQuaternion::from_euler_angles(0.0, std::f64::consts::FRAC_PI_2, 0.0),
    );
    scene.add_plane(Plane::textured_gray(patch_pose, patch, 0.5 / 256.0).unwrap());
    scene
}

fn render(c: &mut Criterion) {
    let scene = scene();
    let world_from_camera = camera_looking_at(
        &Vector3::new(0.0, 0.0, 1.0),
        &Vector3::new(2.0, 0.0, 1.0),
        &Vector3::z(),
    )
    .unwrap();
    let camera = Camera::new(848, 480, Pinhole::new(430.0, 430.0, 423.5, 239.5).unwrap()).unwrap();
    let mut group = c.benchmark_group("render_848x480_gray");
    group.sample_size(10);
    for ss in [1usize, 2, 3] {
        let renderer = Renderer::new(
            camera,
            RenderParams {
                supersample: ss,
                ..RenderParams::default()
            },
        )
        .unwrap();
        group.bench_function(format!("supersample_{ss}x{ss}"), |b| {
            b.iter(|| black_box(renderer.render_gray(&scene, &world_from_camera, 1).unwrap()))
        });
    }
    group.finish();
}

criterion_group!(benches, render);
criterion_main!(benches);
