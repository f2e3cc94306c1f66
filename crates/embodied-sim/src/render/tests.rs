//! Fast path vs the reference renderer, regions vs crops, thread-count independence.

use super::shutter::Poses;
use super::{Region, RenderParams, Renderer, Shutter, reference};
use crate::scene::{Plane, Scene};
use embodied_core::camera::{Camera, KannalaBrandt, Pinhole};
use embodied_core::image::{GrayImage, Image, RgbImage};
use embodied_core::texture::natural_texture;
use nalgebra::{Isometry3, Vector3};
use nalgebra::{Translation3, UnitQuaternion};
use std::f64::consts::FRAC_PI_2;

/// A room: textured floor and walls (grey and RGB), a patch, a box, a plane behind the
/// camera and one the camera stands in, over a coloured background.
fn room() -> Scene {
    let mut scene = Scene::new();
    scene.set_background([0.2, 0.4, 0.6]).unwrap();
    let gray = natural_texture(64, 64, 1).unwrap();
    let rgb = RgbImage::from_fn(48, 40, |x, y| {
        [(x * 5) as u8, (y * 6) as u8, ((x * y) % 256) as u8]
    })
    .unwrap();
    let iso = |t: [f64; 3], r: [f64; 3]| {
        Isometry3::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_euler_angles(r[0], r[1], r[2]),
        )
    };
    scene.add_plane(
        Plane::textured_gray(iso([3.0, 0.0, 0.0], [0.0, 0.0, 0.3]), gray.clone(), 0.1).unwrap(),
    );
    scene.add_plane(
        Plane::textured_rgb(iso([6.0, 0.0, 2.0], [0.0, FRAC_PI_2, 0.0]), rgb, 0.12).unwrap(),
    );
    scene.add_plane(
        Plane::textured_gray(
            iso([3.0, 3.0, 2.0], [FRAC_PI_2, 0.0, 0.0]),
            gray.clone(),
            0.1,
        )
        .unwrap(),
    );
    scene.add_plane(
        Plane::textured_gray(iso([3.0, -2.5, 1.5], [FRAC_PI_2, 0.2, 0.0]), gray, 0.05).unwrap(),
    );
    scene.add_plane(
        Plane::flat(
            iso([2.0, 0.3, 1.2], [0.0, 1.4, 0.2]),
            0.5,
            0.4,
            [0.9, 0.1, 0.3],
        )
        .unwrap(),
    );
    scene
        .add_box(
            "box",
            iso([2.5, -0.6, 0.5], [0.0, 0.0, 0.5]),
            Vector3::new(0.25, 0.3, 0.5),
            [0.1, 0.8, 0.2],
        )
        .unwrap();
    // Behind the camera, and containing the camera centre.
    scene.add_plane(
        Plane::flat(
            iso([-1.0, 0.0, 1.0], [0.0, FRAC_PI_2, 0.0]),
            2.0,
            2.0,
            [1.0; 3],
        )
        .unwrap(),
    );
    scene
        .add_plane(Plane::flat(iso([0.0, 0.0, 1.0], [0.0, 0.0, 0.0]), 2.0, 2.0, [1.0; 3]).unwrap());
    scene
}

fn pose() -> Isometry3<f64> {
    crate::camera_looking_at(
        &Vector3::new(0.0, 0.0, 1.0),
        &Vector3::new(2.0, -0.2, 0.9),
        &Vector3::z(),
    )
    .unwrap()
}

fn rolling(v: usize) -> Isometry3<f64> {
    pose()
        * Isometry3::from_parts(
            Translation3::new(0.004 * v as f64, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.003 * v as f64, 0.0),
        )
}

fn pinhole() -> Camera {
    Camera::new(80, 60, Pinhole::new(40.0, 40.0, 39.5, 29.5).unwrap()).unwrap()
}

/// About 190 degrees across the diagonal: the corners lie outside the model's image.
fn fisheye() -> Camera {
    let kb = KannalaBrandt::new(22.0, 22.0, 39.5, 29.5, [0.02, -0.01, 0.002, 0.0]).unwrap();
    Camera::new(80, 60, kb).unwrap()
}

fn params(n: usize) -> RenderParams {
    RenderParams {
        supersample: n,
        ..RenderParams::default()
    }
}

fn max_gray_diff(a: &GrayImage, b: &GrayImage) -> f32 {
    a.as_slice()
        .iter()
        .zip(b.as_slice())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn fast_gray_equals_reference() {
    let scene = room();
    for camera in [pinhole(), fisheye()] {
        for n in [1, 2] {
            let r = Renderer::new(camera, params(n)).unwrap();
            let fast = r
                .render::<f32>(&scene, Shutter::Global(&pose()), None, 0)
                .unwrap();
            let slow = reference::render_gray(&r, &scene, &|_| pose());
            let d = max_gray_diff(&fast, &slow);
            assert!(d < 1e-4, "global, n = {n}: max difference {d}");
            let fast = r
                .render::<f32>(&scene, Shutter::Rolling(&rolling), None, 0)
                .unwrap();
            let slow = reference::render_gray(&r, &scene, &rolling);
            let d = max_gray_diff(&fast, &slow);
            assert!(d < 1e-4, "rolling, n = {n}: max difference {d}");
            // The scene is not trivially uniform: several shades are seen.
            let distinct = fast
                .as_slice()
                .iter()
                .map(|x| (x * 50.0) as i32)
                .collect::<std::collections::BTreeSet<_>>();
            assert!(distinct.len() > 20, "{} shades", distinct.len());
        }
    }
}

fn write_rgb_f32(values: &[f32], out: &mut [[f32; 3]]) {
    for (o, c) in out.iter_mut().zip(values.chunks_exact(3)) {
        *o = [c[0], c[1], c[2]];
    }
}

#[test]
fn fast_rgb_equals_reference() {
    let scene = room();
    for camera in [pinhole(), fisheye()] {
        for n in [1, 2] {
            let r = Renderer::new(camera, params(n)).unwrap();
            let poses: Vec<_> = (0..60).map(rolling).collect();
            let mut fast = Image::new(1, 1, [0.0f32; 3]).unwrap();
            r.render_region::<true, [f32; 3]>(
                &scene,
                Poses::PerRow(&poses),
                r.full_region(),
                0,
                &mut fast,
                write_rgb_f32,
            )
            .unwrap();
            let slow = reference::render_rgb_linear(&r, &scene, &rolling);
            let d = fast
                .as_slice()
                .iter()
                .zip(&slow)
                .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
                .fold(0.0, f32::max);
            assert!(d < 1e-4, "n = {n}: max difference {d}");
            // The bytes are those values rounded.
            let bytes = r
                .render::<[u8; 3]>(&scene, Shutter::Rolling(&rolling), None, 0)
                .unwrap();
            for (b, f) in bytes.as_slice().iter().zip(fast.as_slice()) {
                assert_eq!(*b, f.map(|x| (x * 255.0).round() as u8));
            }
        }
    }
}

#[test]
fn region_equals_crop_of_full_render_with_noise() {
    let scene = room();
    let noisy = RenderParams {
        supersample: 2,
        noise_sigma: 0.03,
        corrupted_row_probability: 0.15,
    };
    for camera in [pinhole(), fisheye()] {
        let r = Renderer::new(camera, noisy).unwrap();
        let full = r
            .render::<f32>(&scene, Shutter::Rolling(&rolling), None, 5)
            .unwrap();
        let full_rgb = r
            .render::<[u8; 3]>(&scene, Shutter::Rolling(&rolling), None, 5)
            .unwrap();
        let region = Region::new(13, 7, 41, 29);
        let crop = r
            .render::<f32>(&scene, Shutter::Rolling(&rolling), Some(region), 5)
            .unwrap();
        let crop_rgb = r
            .render::<[u8; 3]>(&scene, Shutter::Rolling(&rolling), Some(region), 5)
            .unwrap();
        assert_eq!(crop.dimensions(), (41, 29));
        for y in 0..29 {
            for x in 0..41 {
                assert_eq!(crop[(x, y)], full[(x + 13, y + 7)], "grey ({x}, {y})");
                assert_eq!(
                    crop_rgb[(x, y)],
                    full_rgb[(x + 13, y + 7)],
                    "rgb ({x}, {y})"
                );
            }
        }
        // The noise is there: the noisy render differs from the clean one.
        let clean = Renderer::new(camera, params(2))
            .unwrap()
            .render::<f32>(&scene, Shutter::Rolling(&rolling), None, 5)
            .unwrap();
        assert!(max_gray_diff(&full, &clean) > 0.05);
    }
    let r = Renderer::new(pinhole(), noisy).unwrap();
    for bad in [
        Region::new(0, 0, 0, 5),
        Region::new(70, 0, 11, 5),
        Region::new(0, 59, 1, 2),
    ] {
        assert!(
            r.render::<f32>(&scene, Shutter::Rolling(&rolling), Some(bad), 0)
                .is_err(),
            "{bad:?}"
        );
    }
}

/// Sample `k` of 4 of row `v`: the rolling pose turned further by `k` steps.
fn exposure_pose(v: usize, k: usize) -> Isometry3<f64> {
    rolling(v)
        * Isometry3::from_parts(
            Translation3::new(0.0, 0.002 * k as f64, 0.0),
            UnitQuaternion::from_euler_angles(0.004 * k as f64, 0.01 * k as f64, 0.0),
        )
}

#[test]
fn exposure_is_the_mean_of_the_reference_renders_of_its_samples() {
    let scene = room();
    for camera in [pinhole(), fisheye()] {
        for n in [1, 2] {
            let r = Renderer::new(camera, params(n)).unwrap();
            // One sample: the rolling-shutter render, bit for bit.
            let one = r
                .render::<[u8; 3]>(
                    &scene,
                    Shutter::Exposure {
                        pose_at: &|v, _| rolling(v),
                        samples: 1,
                    },
                    None,
                    0,
                )
                .unwrap();
            assert_eq!(
                one,
                r.render::<[u8; 3]>(&scene, Shutter::Rolling(&rolling), None, 0)
                    .unwrap()
            );
            // Four samples: the mean of the reference renderer's four images, rounded.
            let blurred = r
                .render::<[u8; 3]>(
                    &scene,
                    Shutter::Exposure {
                        pose_at: &exposure_pose,
                        samples: 4,
                    },
                    None,
                    0,
                )
                .unwrap();
            let refs: Vec<Vec<[f32; 3]>> = (0..4)
                .map(|k| reference::render_rgb_linear(&r, &scene, &|v| exposure_pose(v, k)))
                .collect();
            let mut worst = 0.0f32;
            let mut moved = 0usize;
            for (i, b) in blurred.as_slice().iter().enumerate() {
                for c in 0..3 {
                    let mean = refs.iter().map(|im| im[i][c]).sum::<f32>() / 4.0;
                    worst = worst.max((f32::from(b[c]) / 255.0 - mean).abs());
                    if (refs[0][i][c] - refs[3][i][c]).abs() > 0.05 {
                        moved += 1;
                    }
                }
            }
            assert!(worst <= 0.5 / 255.0 + 1e-4, "n = {n}: {worst}");
            // The samples differ (the test sees real blur, not four equal images).
            assert!(moved > 100, "only {moved} values change over the exposure");
        }
    }
    let r = Renderer::new(pinhole(), params(1)).unwrap();
    assert!(
        r.render::<[u8; 3]>(
            &scene,
            Shutter::Exposure {
                pose_at: &exposure_pose,
                samples: 0
            },
            None,
            0
        )
        .is_err()
    );
    let nan = |_: usize, k: usize| {
        if k == 2 {
            Isometry3::translation(f64::NAN, 0.0, 0.0)
        } else {
            pose()
        }
    };
    assert!(
        r.render::<[u8; 3]>(
            &scene,
            Shutter::Exposure {
                pose_at: &nan,
                samples: 3
            },
            None,
            0
        )
        .is_err()
    );
}

/// A noisy fisheye renderer (noise and corrupted rows), and 1- and 3-thread pools.
fn noisy_fisheye_and_pools() -> (Renderer, rayon::ThreadPool, rayon::ThreadPool) {
    let noisy = RenderParams {
        supersample: 1,
        noise_sigma: 0.02,
        corrupted_row_probability: 0.1,
    };
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    (Renderer::new(fisheye(), noisy).unwrap(), pool(1), pool(3))
}

#[test]
fn exposure_renders_do_not_depend_on_the_thread_count_and_crop_exactly() {
    let scene = room();
    let (r, one, three) = noisy_fisheye_and_pools();
    let exposure = || Shutter::Exposure {
        pose_at: &exposure_pose,
        samples: 4,
    };
    let a = one.install(|| r.render::<[u8; 3]>(&scene, exposure(), None, 9).unwrap());
    let b = three.install(|| r.render::<[u8; 3]>(&scene, exposure(), None, 9).unwrap());
    assert_eq!(a, b);
    let region = Region::new(13, 7, 40, 30);
    let mut crop = RgbImage::new(1, 1, [0; 3]).unwrap();
    r.render_into(&scene, exposure(), Some(region), 9, &mut crop)
        .unwrap();
    for y in 0..region.height {
        for x in 0..region.width {
            assert_eq!(crop.get(x, y), a.get(x + region.x, y + region.y));
        }
    }
}

#[test]
fn images_do_not_depend_on_the_thread_count() {
    let scene = room();
    let (r, one, three) = noisy_fisheye_and_pools();
    let a = one.install(|| {
        r.render::<f32>(&scene, Shutter::Rolling(&rolling), None, 9)
            .unwrap()
    });
    let b = three.install(|| {
        r.render::<f32>(&scene, Shutter::Rolling(&rolling), None, 9)
            .unwrap()
    });
    let c = r
        .render::<f32>(&scene, Shutter::Rolling(&rolling), None, 9)
        .unwrap();
    let bits = |img: &GrayImage| {
        img.as_slice()
            .iter()
            .map(|x| x.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(bits(&a), bits(&c));
    let a = one.install(|| {
        r.render::<[u8; 3]>(&scene, Shutter::Global(&pose()), None, 9)
            .unwrap()
    });
    let b = three.install(|| {
        r.render::<[u8; 3]>(&scene, Shutter::Global(&pose()), None, 9)
            .unwrap()
    });
    assert_eq!(a, b);
}

#[test]
fn non_finite_row_pose_is_an_error() {
    let scene = room();
    let r = Renderer::new(pinhole(), params(1)).unwrap();
    let bad = |v: usize| {
        let mut p = pose();
        if v == 17 {
            p.translation.vector.x = f64::NAN;
        }
        p
    };
    let e = r
        .render::<f32>(&scene, Shutter::Rolling(&bad), None, 0)
        .unwrap_err();
    assert!(e.to_string().contains("row 17"), "{e}");
}
