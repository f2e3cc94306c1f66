//! The jumping robot's camera: the scene of platforms and line, and the one call into
//! the renderer (kept here so a change of the renderer's API touches one function).

use embodied_core::camera::{Camera as Calibration, Pinhole};
use embodied_core::image::RgbImage;
use nalgebra::{Isometry3, Vector3};

use crate::Result;
use crate::render::{Region, RenderParams, Renderer, Shutter};
use crate::scene::{Plane, Scene};

/// The rendered camera: scene, renderer and the band of columns it renders.
pub(super) struct LineCamera {
    pub(super) scene: Scene,
    pub(super) renderer: Renderer,
    pub(super) region: Region,
    pub(super) calibration: Calibration,
    pub(super) fy_cy_px: (f64, f64),
}

impl LineCamera {
    /// A `res x res` pinhole with vertical field of view `vfov_rad` looking along +x,
    /// the far platform's top (grey) from `far_start_m` and the red line at `line_x_m`.
    pub(super) fn new(
        res: usize,
        vfov_rad: f64,
        columns: usize,
        far_start_m: f64,
        line_x_m: f64,
        line_width_m: f64,
    ) -> Result<Self> {
        let f = 0.5 * res as f64 / (0.5 * vfov_rad).tan();
        let c = 0.5 * (res as f64 - 1.0);
        let calibration = Calibration::new(res, res, Pinhole::new(f, f, c, c)?)?;
        let renderer = Renderer::new(calibration, RenderParams::default())?;
        let mut scene = Scene::new();
        scene.set_background([0.55, 0.6, 0.7])?;
        // Planes face +z (their normal is the local z axis).
        let top = |x0: f64, x1: f64| Isometry3::translation(0.5 * (x0 + x1), 0.0, 0.0);
        scene.add_plane(Plane::flat(
            top(far_start_m, line_x_m + 20.0),
            20.0 + line_x_m - far_start_m,
            20.0,
            [0.5, 0.5, 0.5],
        )?);
        scene.add_plane(Plane::flat(
            Isometry3::translation(line_x_m, 0.0, 1e-4),
            line_width_m,
            20.0,
            [1.0, 0.0, 0.0],
        )?);
        let columns = columns.clamp(1, res);
        let region = Region::new((res - columns) / 2, 0, columns, res);
        Ok(Self {
            scene,
            renderer,
            region,
            calibration,
            fy_cy_px: (f, c),
        })
    }

    /// Renders the band of columns from `world_from_camera` into `out`.
    pub(super) fn render(
        &self,
        world_from_camera: &Isometry3<f64>,
        seed: u64,
        out: &mut RgbImage,
    ) -> Result<()> {
        self.renderer.render_into(
            &self.scene,
            Shutter::Global(world_from_camera),
            Some(self.region),
            seed,
            out,
        )
    }
}

/// `world_from_camera` for a camera at `eye` looking along the body's forward axis
/// (+x pitched by `pitch_rad` about +y), image y down.
pub(super) fn camera_pose(eye: Vector3<f64>, pitch_rad: f64) -> Isometry3<f64> {
    let fwd = Vector3::new(pitch_rad.cos(), 0.0, -pitch_rad.sin());
    // Looking along +x with z up: camera x = -y_world, y = -z_world, z = +x_world.
    crate::scene::camera_looking_at(&eye, &(eye + fwd), &Vector3::z())
        .unwrap_or_else(|_| Isometry3::translation(eye.x, eye.y, eye.z))
}
