//! Temporary profiling driver (helper R), to be deleted.
#![allow(clippy::unwrap_used, missing_docs)]
use embodied_core::camera::{Camera, Pinhole};
use embodied_core::image::GrayImage;
use embodied_sim::{Plane, RenderParams, Renderer, Scene, camera_looking_at};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::FRAC_PI_2;
fn iso(t: [f64; 3], r: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), UnitQuaternion::from_euler_angles(r[0], r[1], r[2]))
}
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ss: usize = args.get(1).map_or(1, |s| s.parse().unwrap());
    let frames: usize = args.get(2).map_or(10, |s| s.parse().unwrap());
    let mut scene = Scene::new();
    let wall = GrayImage::from_fn(512, 512, |x, y| (((x * 7 + y * 13) % 97) as f32) / 97.0).unwrap();
    let patch = GrayImage::from_fn(256, 256, |x, y| (((x * 3 + y * 5) % 31) as f32) / 31.0).unwrap();
    for pose in [iso([4.0, 0.0, 0.0], [0.0, 0.0, 0.0]), iso([8.0, 0.0, 2.0], [0.0, FRAC_PI_2, 0.0]),
        iso([4.0, 4.0, 2.0], [FRAC_PI_2, 0.0, 0.0]), iso([4.0, -4.0, 2.0], [FRAC_PI_2, 0.0, 0.0])] {
        scene.add_plane(Plane::textured_gray(pose, wall.clone(), 8.0 / 512.0).unwrap());
    }
    scene.add_plane(Plane::textured_gray(iso([2.0, 0.0, 1.0], [0.0, FRAC_PI_2, 0.0]), patch, 0.5 / 256.0).unwrap());
    let pose = camera_looking_at(&Vector3::new(0.0, 0.0, 1.0), &Vector3::new(2.0, 0.0, 1.0), &Vector3::z()).unwrap();
    let cam = Camera::new(848, 480, Pinhole::new(430.0, 430.0, 423.5, 239.5).unwrap()).unwrap();
    let r = Renderer::new(cam, RenderParams { supersample: ss, ..RenderParams::default() }).unwrap();
    let mut out = GrayImage::new(848, 480, 0.0).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let t = std::time::Instant::now();
    for i in 0..frames {
        pool.install(|| r.render_gray_into(&scene, &pose, i as u64, &mut out).unwrap());
    }
    eprintln!("{:.3} ms/frame", t.elapsed().as_secs_f64() * 1e3 / frames as f64);
    if let Some(p) = args.get(3) { embodied_core::image::save_gray(p, &out).unwrap(); }
}
