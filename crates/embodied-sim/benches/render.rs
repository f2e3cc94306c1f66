//! Criterion benchmark of the ray caster at the chapters' camera sizes, in a room of 8
//! textured planes (floor, four walls, three panels at different depths, 512x512
//! textures) and a flat-coloured box (6 faces): what one simulated frame costs.
//!
//! - chapter 2: 848x480 grey pinhole, 1x1 and 2x2 supersampling, one thread (a 1-thread
//!   rayon pool) and all threads; a 100-row region;
//! - chapter 3: 1536x864 RGB pinhole, 120 degree horizontal field of view;
//! - chapter 5: 1280x720 RGB Kannala–Brandt fisheye (about 140 degrees across), rolling
//!   shutter (a pose per row);
//! - `legacy_5_planes`: the scene of the first version of this benchmark (5 grey
//!   planes, 848x480 grey), for a before/after comparison.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::f64::consts::FRAC_PI_2;
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use embodied_core::camera::{Camera, KannalaBrandt, Pinhole};
use embodied_core::image::{GrayImage, RgbImage};
use embodied_core::texture::natural_texture;
use embodied_sim::render::{Region, Shutter};
use embodied_sim::{Plane, RenderParams, Renderer, Scene, camera_looking_at};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

fn iso(t: [f64; 3], r: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_euler_angles(r[0], r[1], r[2]),
    )
}

fn rgb_texture(seed: u64) -> RgbImage {
    let c = [0, 1, 2].map(|k| natural_texture(512, 512, seed * 3 + k).unwrap());
    RgbImage::from_fn(512, 512, |x, y| {
        [0, 1, 2].map(|k| (c[k][(x, y)] * 255.0).round().clamp(0.0, 255.0) as u8)
    })
    .unwrap()
}

/// An 8 m room around the camera (at (0, 0, 1), looking along +x): textured floor and
/// walls, three textured panels at 1.5, 2.5 and 4 m, a box.
fn room() -> Scene {
    let mut scene = Scene::new();
    scene.set_background([0.3, 0.3, 0.35]).unwrap();
    let m = 8.0 / 512.0;
    let floor = natural_texture(512, 512, 1).unwrap();
    scene.add_plane(Plane::textured_gray(iso([2.0, 0.0, 0.0], [0.0, 0.0, 0.0]), floor, m).unwrap());
    scene.add_plane(
        Plane::textured_rgb(
            iso([6.0, 0.0, 2.0], [0.0, FRAC_PI_2, 0.0]),
            rgb_texture(2),
            m,
        )
        .unwrap(),
    );
    scene.add_plane(
        Plane::textured_rgb(
            iso([-2.0, 0.0, 2.0], [0.0, FRAC_PI_2, 0.0]),
            rgb_texture(3),
            m,
        )
        .unwrap(),
    );
    for (y, seed) in [(4.0, 4), (-4.0, 5)] {
        let tex = natural_texture(512, 512, seed).unwrap();
        scene.add_plane(
            Plane::textured_gray(iso([2.0, y, 2.0], [FRAC_PI_2, 0.0, 0.0]), tex, m).unwrap(),
        );
    }
    for (i, (t, size)) in [
        ([1.5, 0.4, 1.1], 0.5),
        ([2.5, -0.8, 0.9], 0.8),
        ([4.0, 1.0, 1.4], 1.2),
    ]
    .into_iter()
    .enumerate()
    {
        let tex = natural_texture(512, 512, 10 + i as u64).unwrap();
        scene.add_plane(
            Plane::textured_gray(iso(t, [0.1, FRAC_PI_2 + 0.2, 0.0]), tex, size / 512.0).unwrap(),
        );
    }
    scene
        .add_box(
            "box",
            iso([3.0, 0.6, 0.3], [0.0, 0.0, 0.4]),
            Vector3::new(0.3, 0.3, 0.3),
            [0.8, 0.3, 0.1],
        )
        .unwrap();
    scene
}

/// The first benchmark's scene: floor, far wall, two side walls and a 0.5 m patch.
fn legacy_scene() -> Scene {
    let mut scene = Scene::new();
    let wall = natural_texture(512, 512, 1).unwrap();
    let patch = natural_texture(256, 256, 2).unwrap();
    for pose in [
        iso([4.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        iso([8.0, 0.0, 2.0], [0.0, FRAC_PI_2, 0.0]),
        iso([4.0, 4.0, 2.0], [FRAC_PI_2, 0.0, 0.0]),
        iso([4.0, -4.0, 2.0], [FRAC_PI_2, 0.0, 0.0]),
    ] {
        scene.add_plane(Plane::textured_gray(pose, wall.clone(), 8.0 / 512.0).unwrap());
    }
    scene.add_plane(
        Plane::textured_gray(
            iso([2.0, 0.0, 1.0], [0.0, FRAC_PI_2, 0.0]),
            patch,
            0.5 / 256.0,
        )
        .unwrap(),
    );
    scene
}

fn camera_pose() -> Isometry3<f64> {
    camera_looking_at(
        &Vector3::new(0.0, 0.0, 1.0),
        &Vector3::new(2.0, 0.0, 1.0),
        &Vector3::z(),
    )
    .unwrap()
}

fn params(ss: usize) -> RenderParams {
    RenderParams {
        supersample: ss,
        ..RenderParams::default()
    }
}

fn render(c: &mut Criterion) {
    let room = room();
    let legacy = legacy_scene();
    let pose = camera_pose();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let all = rayon::current_num_threads();

    let mut group = c.benchmark_group("render");
    group.sample_size(20);

    // Chapter 2: 848x480 grey pinhole.
    let d435 = Camera::new(848, 480, Pinhole::new(430.0, 430.0, 423.5, 239.5).unwrap()).unwrap();
    let mut gray = GrayImage::new(848, 480, 0.0).unwrap();
    for ss in [1usize, 2] {
        let r = Renderer::new(d435, params(ss)).unwrap();
        group.bench_function(format!("gray_848x480_pinhole_{ss}x{ss}_1thread"), |b| {
            b.iter(|| {
                one.install(|| {
                    r.render_into(&room, Shutter::Global(&pose), None, 1, &mut gray)
                        .unwrap()
                })
            })
        });
        group.bench_function(
            format!("gray_848x480_pinhole_{ss}x{ss}_{all}threads"),
            |b| {
                b.iter(|| {
                    r.render_into(&room, Shutter::Global(&pose), None, 1, &mut gray)
                        .unwrap()
                })
            },
        );
    }
    let r = Renderer::new(d435, params(1)).unwrap();
    let mut rows = GrayImage::new(848, 100, 0.0).unwrap();
    group.bench_function("gray_848x480_pinhole_1x1_region_100_rows_1thread", |b| {
        b.iter(|| {
            one.install(|| {
                r.render_into(
                    &room,
                    Shutter::Rolling(&|_| pose),
                    Some(Region::new(0, 190, 848, 100)),
                    1,
                    &mut rows,
                )
                .unwrap()
            })
        })
    });
    for ss in [1usize, 2, 3] {
        let r = Renderer::new(d435, params(ss)).unwrap();
        group.bench_function(
            format!("legacy_5_planes_gray_848x480_{ss}x{ss}_1thread"),
            |b| {
                b.iter(|| {
                    one.install(|| {
                        black_box(
                            r.render::<f32>(&legacy, Shutter::Global(&pose), None, 1)
                                .unwrap(),
                        )
                    })
                })
            },
        );
    }

    // Chapter 5: 1280x720 RGB fisheye, rolling shutter (33 us per row; 2 m/s forward,
    // 3 rad/s yaw and 2 rad/s roll).
    let kb = KannalaBrandt::new(520.0, 520.0, 639.5, 359.5, [-0.01, 0.002, 0.0, 0.0]).unwrap();
    let fisheye = Camera::new(1280, 720, kb).unwrap();
    let r = Renderer::new(fisheye, params(1)).unwrap();
    let row_pose = |v: usize| {
        let t = 33e-6 * v as f64;
        pose * iso([0.0, 0.0, 2.0 * t], [2.0 * t, 3.0 * t, 0.0])
    };
    let mut rgb = RgbImage::new(1280, 720, [0; 3]).unwrap();
    group.bench_function(
        format!("rgb_1280x720_fisheye_rolling_1x1_{all}threads"),
        |b| {
            b.iter(|| {
                r.render_into(&room, Shutter::Rolling(&row_pose), None, 1, &mut rgb)
                    .unwrap()
            })
        },
    );
    group.bench_function("rgb_1280x720_fisheye_rolling_1x1_1thread", |b| {
        b.iter(|| {
            one.install(|| {
                r.render_into(&room, Shutter::Rolling(&row_pose), None, 1, &mut rgb)
                    .unwrap()
            })
        })
    });

    // Chapter 3: 1536x864 RGB pinhole, 120 degree horizontal field of view.
    let wide = Camera::pinhole_with_hfov(1536, 864, 120f64.to_radians()).unwrap();
    let r = Renderer::new(wide, params(1)).unwrap();
    let mut rgb = RgbImage::new(1536, 864, [0; 3]).unwrap();
    group.bench_function(
        format!("rgb_1536x864_pinhole_120deg_1x1_{all}threads"),
        |b| {
            b.iter(|| {
                r.render_into(&room, Shutter::Global(&pose), None, 1, &mut rgb)
                    .unwrap()
            })
        },
    );
    group.finish();
}

criterion_group!(benches, render);
criterion_main!(benches);
