//! The jumping robot's camera: the scene of platforms and line, and the one call into
//! the renderer (kept here so a change of the renderer's API touches one function).

use embodied_core::camera::{Camera as Calibration, Pinhole};
use embodied_core::image::RgbImage;
use nalgebra::{Isometry3, Vector3};

use super::world::JumpWorldParams;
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
    /// Taps of the lens's point-spread function along the image's y axis (centre
    /// first), empty for none.
    psf: Vec<f32>,
    /// One column of the rendered band (the blur's input), reused per frame.
    column: Vec<[f32; 3]>,
}

impl LineCamera {
    /// The world's `res x res` pinhole with vertical field of view `vfov_deg` looking
    /// along +x, the far platform's top (grey) over `far_m = (start, end)` and the red
    /// line at `line_x_m`.
    pub(super) fn new(p: &JumpWorldParams, far_m: (f64, f64), line_x_m: f64) -> Result<Self> {
        let (res, vfov_rad) = (p.resolution_px, p.vfov_deg.to_radians());
        let f = 0.5 * res as f64 / (0.5 * vfov_rad).tan();
        let c = 0.5 * (res as f64 - 1.0);
        let calibration = Calibration::new(res, res, Pinhole::new(f, f, c, c)?)?;
        let renderer = Renderer::new(
            calibration,
            RenderParams {
                supersample: p.supersample,
                ..RenderParams::default()
            },
        )?;
        let mut scene = Scene::new();
        scene.set_background([0.55, 0.6, 0.7])?;
        // Planes face +z (their normal is the local z axis).
        let top = |x0: f64, x1: f64| Isometry3::translation(0.5 * (x0 + x1), 0.0, 0.0);
        scene.add_plane(Plane::flat(
            top(far_m.0, far_m.1),
            far_m.1 - far_m.0,
            20.0,
            [0.5, 0.5, 0.5],
        )?);
        scene.add_plane(Plane::flat(
            Isometry3::translation(line_x_m, 0.0, 1e-4),
            p.line_width_m,
            20.0,
            [1.0, 0.0, 0.0],
        )?);
        let columns = p.render_columns.clamp(1, res);
        let region = Region::new((res - columns) / 2, 0, columns, res);
        Ok(Self {
            scene,
            renderer,
            region,
            calibration,
            fy_cy_px: (f, c),
            psf: gaussian_taps(p.lens_blur_px),
            column: vec![[0.0; 3]; res],
        })
    }

    /// Renders the band of columns from `world_from_camera` into `out`.
    pub(super) fn render(
        &mut self,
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
        )?;
        self.blur_columns(out);
        Ok(())
    }

    /// Convolves every column of `img` with the lens's PSF along y (edges clamped). The
    /// line is horizontal, so the y axis is the one whose blur spreads it over rows.
    fn blur_columns(&mut self, img: &mut RgbImage) {
        if self.psf.len() < 2 {
            return;
        }
        let (w, h) = (img.width(), img.height());
        let data = img.as_mut_slice();
        self.column.resize(h, [0.0; 3]);
        for x in 0..w {
            for (y, c) in self.column.iter_mut().enumerate() {
                *c = data[y * w + x].map(f32::from);
            }
            for y in 0..h {
                let mut acc = [0.0f32; 3];
                for (k, &tap) in self.psf.iter().enumerate() {
                    let mut add = |yy: usize| {
                        for (a, v) in acc.iter_mut().zip(self.column[yy]) {
                            *a += tap * v;
                        }
                    };
                    if k == 0 {
                        add(y);
                    } else {
                        add(y.saturating_sub(k));
                        add((y + k).min(h - 1));
                    }
                }
                data[y * w + x] = acc.map(|v| v.round().clamp(0.0, 255.0) as u8);
            }
        }
    }
}

/// The normalized taps `[g(0), g(1), ..]` of a Gaussian of `sigma_px` cut at 3 sigma
/// (empty below 0.05 px: no blur).
fn gaussian_taps(sigma_px: f64) -> Vec<f32> {
    if !(sigma_px.is_finite() && sigma_px >= 0.05) {
        return Vec::new();
    }
    let r = (3.0 * sigma_px).ceil() as usize;
    let g: Vec<f64> = (0..=r)
        .map(|k| (-0.5 * (k as f64 / sigma_px).powi(2)).exp())
        .collect();
    let sum = g[0] + 2.0 * g[1..].iter().sum::<f64>();
    g.iter().map(|v| (v / sum) as f32).collect()
}

/// `world_from_camera` for a camera at `eye` looking along the body's forward axis
/// (+x pitched by `pitch_rad` about +y), image y down.
pub(super) fn camera_pose(eye: Vector3<f64>, pitch_rad: f64) -> Isometry3<f64> {
    let fwd = Vector3::new(pitch_rad.cos(), 0.0, -pitch_rad.sin());
    // Looking along +x with z up: camera x = -y_world, y = -z_world, z = +x_world.
    crate::scene::camera_looking_at(&eye, &(eye + fwd), &Vector3::z())
        .unwrap_or_else(|_| Isometry3::translation(eye.x, eye.y, eye.z))
}
