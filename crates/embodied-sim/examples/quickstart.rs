//! Quickstart: a textured wall, a floor and a red box seen by a pinhole camera that
//! moves sideways, rendered with a global and a rolling shutter and written as PNG.
//!
//! `cargo run -p embodied-sim --example embodied-sim-quickstart -- [OUT_DIR]` (default: the system's
//! temporary directory).

use std::f64::consts::FRAC_PI_2;
use std::path::PathBuf;

use embodied_core::camera::{Camera, Pinhole};
use embodied_core::image::{RgbImage, save_rgb};
use embodied_core::texture::natural_texture;
use embodied_sim::{Plane, RenderParams, Renderer, Scene, Shutter, camera_looking_at};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out_dir = std::env::args()
        .nth(1)
        .map_or_else(std::env::temp_dir, PathBuf::from);

    // The scene: world z up, a wall 4 m ahead (normal along x), a floor, a box.
    let mut scene = Scene::new();
    scene.set_background([0.6, 0.7, 0.9])?;
    let wall = Isometry3::from_parts(
        Translation3::new(4.0, 0.0, 1.5),
        UnitQuaternion::from_euler_angles(0.0, FRAC_PI_2, 0.0),
    );
    scene.add_plane(Plane::textured_gray(
        wall,
        natural_texture(400, 300, 1)?,
        0.01,
    )?);
    let floor = Isometry3::translation(2.0, 0.0, 0.0);
    scene.add_plane(Plane::textured_gray(
        floor,
        natural_texture(400, 400, 2)?,
        0.01,
    )?);
    let box_pose = Isometry3::translation(2.5, -0.4, 0.25);
    scene.add_box(
        "box",
        box_pose,
        Vector3::new(0.25, 0.25, 0.25),
        [0.8, 0.1, 0.1],
    )?;

    // A 640 x 480 pinhole camera at 1 m height looking at the wall.
    let camera = Camera::new(640, 480, Pinhole::new(500.0, 500.0, 319.5, 239.5)?)?;
    let renderer = Renderer::new(camera, RenderParams::default())?;
    let eye = Vector3::new(0.0, 0.0, 1.0);
    let look = |offset_m: f64| {
        camera_looking_at(
            &(eye + Vector3::new(0.0, offset_m, 0.0)),
            &Vector3::new(4.0, offset_m, 1.0),
            &Vector3::z(),
        )
    };

    // Global shutter: every row at one pose.
    let pose = look(0.0)?;
    let mut image = RgbImage::new(1, 1, [0; 3])?;
    renderer.render_into(&scene, Shutter::Global(&pose), None, 0, &mut image)?;
    let global = out_dir.join("embodied-sim-quickstart-global.png");
    save_rgb(&global, &image)?;

    // Rolling shutter: the camera moves 2 m/s sideways during a 30 ms readout, so row
    // v is seen from v * 30 ms / 480 later (vertical edges lean).
    let line_time_s = 0.030 / 480.0;
    let row_pose = |v: usize| look(2.0 * v as f64 * line_time_s).unwrap_or(pose);
    renderer.render_into(&scene, Shutter::Rolling(&row_pose), None, 0, &mut image)?;
    let rolling = out_dir.join("embodied-sim-quickstart-rolling.png");
    save_rgb(&rolling, &image)?;

    println!("wrote {} and {}", global.display(), rolling.display());
    Ok(())
}
