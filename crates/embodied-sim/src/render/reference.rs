//! The original renderer (f64, every plane per ray, one noise stream per image),
//! kept as the truth the fast path is compared with.

use embodied_core::image::GrayImage;
use nalgebra::{Isometry3, Vector2};

use super::Renderer;
use crate::scene::Scene;

/// Linear RGB per pixel with a pose per row, before noise.
pub fn render_linear(
    renderer: &Renderer,
    scene: &Scene,
    world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
) -> Vec<[f32; 3]> {
    let camera = renderer.camera();
    let n = renderer.params().supersample;
    let (w, h) = (camera.width(), camera.height());
    let inv = 1.0 / (n * n) as f32;
    let bg = scene.background();
    let mut out = Vec::with_capacity(w * h);
    for v in 0..h {
        let pose = world_from_camera_at_row(v);
        let origin = pose.translation.vector;
        for u in 0..w {
            let mut acc = [0.0f32; 3];
            for j in 0..n {
                for i in 0..n {
                    let du = (i as f64 + 0.5) / n as f64 - 0.5;
                    let dv = (j as f64 + 0.5) / n as f64 - 0.5;
                    let px = Vector2::new(u as f64 + du, v as f64 + dv);
                    let ray = camera.unproject(&px).ok().map(|r| r.normalize());
                    let c = match ray {
                        Some(r) => scene.radiance(&origin, &(pose.rotation * r)),
                        None => bg,
                    };
                    for k in 0..3 {
                        acc[k] += c[k];
                    }
                }
            }
            out.push(acc.map(|a| a * inv));
        }
    }
    out
}

/// The noise-free grey image of the original renderer.
pub fn render_gray(
    renderer: &Renderer,
    scene: &Scene,
    world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
) -> GrayImage {
    let c = renderer.camera();
    let lin = render_linear(renderer, scene, world_from_camera_at_row);
    let gray = lin
        .iter()
        .map(|c| (0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]).clamp(0.0, 1.0))
        .collect();
    GrayImage::from_vec(c.width(), c.height(), gray).unwrap()
}

/// The noise-free RGB image of the original renderer, before 8-bit quantization.
pub fn render_rgb_linear(
    renderer: &Renderer,
    scene: &Scene,
    world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
) -> Vec<[f32; 3]> {
    render_linear(renderer, scene, world_from_camera_at_row)
        .into_iter()
        .map(|c| c.map(|x| x.clamp(0.0, 1.0)))
        .collect()
}
