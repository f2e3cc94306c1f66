//! Pure-rotation test sequences with known orientations, for benchmarks, examples and
//! tests: a large texture on a plane at infinity seen by a pinhole camera at the origin
//! (frame 0 looks along the texture camera's axis), rendered through known rotations.

use embodied_core::camera::{Camera, Pinhole};
use embodied_core::image::{GrayImage, Image, RgbImage};
use embodied_core::so3;
use embodied_core::texture::natural_texture;
use nalgebra::{Rotation3, Vector2, Vector3};

use crate::Result;

/// A textured plane at infinity.
#[derive(Clone, Debug)]
pub struct RotationWorld {
    tex: GrayImage,
    tex_cam: Pinhole,
}

impl RotationWorld {
    /// A `width x height` texture (`natural_texture`, seeded) seen with focal length
    /// `focal_px`, centred.
    ///
    /// # Errors
    /// On a zero size or non-positive focal length.
    pub fn new(width: usize, height: usize, focal_px: f64, seed: u64) -> Result<Self> {
        let tex = natural_texture(width, height, seed)?;
        let tex_cam = Pinhole::new(
            focal_px,
            focal_px,
            (width as f64 - 1.0) / 2.0,
            (height as f64 - 1.0) / 2.0,
        )?;
        Ok(Self { tex, tex_cam })
    }

    /// The grey frame (as RGB) of a camera `cam` with orientation `r_0i` (camera-`i`
    /// directions to frame-0 directions); black where the texture ends.
    ///
    /// # Errors
    /// On a zero-size camera (not possible for a valid [`Camera`]).
    pub fn render(&self, cam: &Camera, r_0i: &Rotation3<f64>) -> Result<RgbImage> {
        let mut out = RgbImage::new(cam.width(), cam.height(), [0; 3])?;
        self.render_into(cam, r_0i, &mut out);
        Ok(out)
    }

    /// [`RotationWorld::render`] into `out` (which must be the camera's size; other sizes
    /// are left unchanged).
    pub fn render_into(&self, cam: &Camera, r_0i: &Rotation3<f64>, out: &mut RgbImage) {
        self.render_rolling_into(cam, |_| *r_0i, out);
    }
}

impl RotationWorld {
    /// A rolling-shutter frame: row `v` of `cam` is seen with orientation
    /// `orientation_of_row(v)` (camera-`v` directions to frame-0 directions), e.g.
    /// `R_0(t_i + (v - (h - 1) / 2) readout / h)`. `out` must be the camera's size (other
    /// sizes are left unchanged).
    pub fn render_rolling_into(
        &self,
        cam: &Camera,
        orientation_of_row: impl Fn(usize) -> Rotation3<f64>,
        out: &mut RgbImage,
    ) {
        if out.dimensions() != (cam.width(), cam.height()) {
            return;
        }
        let w = cam.width();
        for (y, row) in out.as_mut_slice().chunks_exact_mut(w).enumerate() {
            let r_0v = orientation_of_row(y);
            for (x, o) in row.iter_mut().enumerate() {
                let v = match cam
                    .unproject(&Vector2::new(x as f64, y as f64))
                    .and_then(|ray| self.tex_cam.project(&(r_0v * ray)))
                {
                    Ok(p) => self
                        .tex
                        .sample_bilinear(p.x as f32, p.y as f32)
                        .unwrap_or(0.0),
                    Err(_) => 0.0,
                };
                let b = (v * 255.0).round().clamp(0.0, 255.0) as u8;
                *o = [b, b, b];
            }
        }
    }
}

/// A flapping-like shake: sinusoids of `amplitude_deg` at 12, 10 and 20 Hz (periods of 5,
/// 6 and 3 frames at 60 fps, so the sequence repeats every 30 frames) about x, y and z, the
/// amplitudes scaled by 1, 0.8 and 0.6.
pub fn periodic_shake(i: usize, fps: f64, amplitude_deg: f64) -> Rotation3<f64> {
    periodic_shake_at(i as f64 / fps, amplitude_deg)
}

/// [`periodic_shake`] at time `t_s` (s): the orientation `R_0(t)` of a continuously
/// shaking camera (for rolling-shutter frames, [`RotationWorld::render_rolling_into`]).
pub fn periodic_shake_at(t_s: f64, amplitude_deg: f64) -> Rotation3<f64> {
    let t = t_s;
    let tau = std::f64::consts::TAU;
    let a = amplitude_deg.to_radians();
    so3::exp(&Vector3::new(
        a * (tau * 12.0 * t).sin(),
        0.8 * a * (tau * 10.0 * t + 0.5).sin(),
        0.6 * a * (tau * 20.0 * t + 1.0).sin(),
    ))
}

/// `n` frames of `cam` shaking by [`periodic_shake`].
///
/// # Errors
/// As [`RotationWorld::render`].
pub fn shaking_frames(
    world: &RotationWorld,
    cam: &Camera,
    fps: f64,
    amplitude_deg: f64,
    n: usize,
) -> Result<Vec<RgbImage>> {
    (0..n)
        .map(|i| world.render(cam, &periodic_shake(i, fps, amplitude_deg)))
        .collect()
}

/// Image of a camera (used by [`RotationWorld`]); kept for users who want the texture.
impl RotationWorld {
    /// The texture.
    pub fn texture(&self) -> &Image<f32> {
        &self.tex
    }
}
