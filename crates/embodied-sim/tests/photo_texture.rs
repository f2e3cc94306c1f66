//! A real photograph (the CC0 gravel texture under `fixtures/textures/`) on a
//! fronto-parallel plane renders where the geometry says: one texel per pixel, offset
//! known in closed form, checked by normalized cross-correlation against the photo.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::camera::{Camera, Pinhole};
use embodied_core::image::{GrayImage, load_gray};
use embodied_sim::{Plane, RenderParams, Renderer, Scene, Shutter, camera_looking_at};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

const GRAVEL: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../fixtures/textures/gravel.png"
);

/// NCC of `render` with the photo shifted by (sx, sy): render(u, v) vs photo(u+sx, v+sy).
fn ncc(render: &GrayImage, photo: &GrayImage, sx: f32, sy: f32) -> f64 {
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for v in 0..render.height() {
        for u in 0..render.width() {
            if let Some(p) = photo.sample_bilinear(u as f32 + sx, v as f32 + sy) {
                a.push(f64::from(render[(u, v)]));
                b.push(f64::from(p));
            }
        }
    }
    let n = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(&b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    sab / (saa * sbb).sqrt()
}

#[test]
fn photograph_renders_at_the_analytic_texel_offset() {
    let photo = load_gray(GRAVEL).unwrap();
    assert_eq!(photo.dimensions(), (512, 512));
    // Camera at (0, 0, 1) looking along world +x; the plane 2 m ahead, fronto-parallel,
    // its texture columns along image x and rows along image y.
    let world_from_camera = camera_looking_at(
        &Vector3::new(0.0, 0.0, 1.0),
        &Vector3::new(2.0, 0.0, 1.0),
        &Vector3::z(),
    )
    .unwrap();
    let camera_from_plane =
        Isometry3::from_parts(Translation3::new(0.0, 0.0, 2.0), UnitQuaternion::identity());
    // fx = 160 px at 2 m: a texel of 2/160 m covers one pixel.
    let metres_per_texel = 2.0 / 160.0;
    let mut scene = Scene::new();
    scene.add_plane(
        Plane::textured_gray(
            world_from_camera * camera_from_plane,
            photo.clone(),
            metres_per_texel,
        )
        .unwrap(),
    );
    let camera = Camera::new(160, 120, Pinhole::new(160.0, 160.0, 79.5, 59.5).unwrap()).unwrap();
    let renderer = Renderer::new(camera, RenderParams::default()).unwrap();
    let render = renderer
        .render::<f32>(&scene, Shutter::Global(&world_from_camera), None, 1)
        .unwrap();
    // Texel i sits at plane x = (i + 1/2) m - 256 m, so at pixel u = cx + (x / 2) fx = i - 176
    // (and v = j - 196): render(u, v) = photo(u + 176, v + 196).
    let expected = ncc(&render, &photo, 176.0, 196.0);
    assert!(expected > 0.9, "NCC at the analytic offset {expected}");
    // The best offset on a half-pixel grid is the analytic one (within half a pixel), and a
    // transposed or mirrored texture would not correlate.
    let mut best = (f64::MIN, 0.0f32, 0.0f32);
    for dx in -4..=4 {
        for dy in -4..=4 {
            let (sx, sy) = (176.0 + dx as f32 * 0.5, 196.0 + dy as f32 * 0.5);
            let c = ncc(&render, &photo, sx, sy);
            if c > best.0 {
                best = (c, sx, sy);
            }
        }
    }
    assert!(
        (best.1 - 176.0).abs() <= 0.5 && (best.2 - 196.0).abs() <= 0.5,
        "best {best:?}"
    );
    let far = ncc(&render, &photo, 186.0, 206.0);
    assert!(far < 0.5, "a 10 px misplacement still correlates {far}");
}
