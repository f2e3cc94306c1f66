//! A ray-casting renderer: a [`Scene`] of planes seen by any
//! [`embodied_core::camera::Camera`] (pinhole or Kannala–Brandt fisheye) at a pose.
//!
//! Each pixel averages an `n x n` grid of rays spread over its area (supersampling, so
//! edges are anti-aliased and pixel quantization behaves like a real sensor's area
//! integration), each ray coloured by a bilinear texture lookup. Then, optionally,
//! additive Gaussian noise (seeded) and corrupted rows (a wireless link's dropouts) are
//! applied; values are clamped to `[0, 1]`. A rolling shutter takes one camera pose per
//! image row.
//!
//! Pixel convention (embodied-core's): pixel centres on integer coordinates, pixel `(u,
//! v)` covers `[u - 0.5, u + 0.5] x [v - 0.5, v + 0.5]`. Rays whose pixel lies outside a
//! fisheye model's image see the background.

use embodied_core::camera::Camera;
use embodied_core::image::{GrayImage, RgbImage};
use nalgebra::{Isometry3, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::scene::Scene;
use crate::{Error, Result};

/// Renderer settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderParams {
    /// Rays per pixel along each axis (`n x n` per pixel); 1 disables anti-aliasing.
    pub supersample: usize,
    /// Standard deviation of the additive Gaussian noise, in grey levels (`[0, 1]` scale;
    /// per channel for RGB). 0 disables it.
    pub noise_sigma: f32,
    /// Probability that a row is corrupted (replaced by uniform random values), per row
    /// and frame. 0 disables it.
    pub corrupted_row_probability: f64,
}

impl Default for RenderParams {
    /// 3 x 3 supersampling, no noise, no corrupted rows.
    fn default() -> Self {
        Self {
            supersample: 3,
            noise_sigma: 0.0,
            corrupted_row_probability: 0.0,
        }
    }
}

/// A renderer for one camera: the camera-frame rays of every sub-pixel are computed once
/// (fisheye unprojection is iterative) and reused by every frame.
#[derive(Debug, Clone)]
pub struct Renderer {
    camera: Camera,
    params: RenderParams,
    /// `n * n` unit rays per pixel (camera frame), row-major by pixel; `None` outside the
    /// model's image.
    rays: Vec<Option<Vector3<f64>>>,
}

impl Renderer {
    /// A renderer for `camera` with `params`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when `supersample` is 0 or above 16, `noise_sigma` is
    /// negative or not finite, or `corrupted_row_probability` is outside `[0, 1]`.
    pub fn new(camera: Camera, params: RenderParams) -> Result<Self> {
        let n = params.supersample;
        if n == 0 || n > 16 {
            return Err(Error::invalid(
                "supersample",
                format!("rays per pixel axis must be in 1..=16, got {n}"),
            ));
        }
        if !(params.noise_sigma.is_finite() && params.noise_sigma >= 0.0) {
            return Err(Error::invalid(
                "noise_sigma",
                format!("must be finite and >= 0, got {}", params.noise_sigma),
            ));
        }
        if !(0.0..=1.0).contains(&params.corrupted_row_probability) {
            return Err(Error::invalid(
                "corrupted_row_probability",
                format!(
                    "must lie in [0, 1], got {}",
                    params.corrupted_row_probability
                ),
            ));
        }
        let (w, h) = (camera.width(), camera.height());
        let mut rays = Vec::with_capacity(w * h * n * n);
        for v in 0..h {
            for u in 0..w {
                for j in 0..n {
                    for i in 0..n {
                        let du = (i as f64 + 0.5) / n as f64 - 0.5;
                        let dv = (j as f64 + 0.5) / n as f64 - 0.5;
                        let px = Vector2::new(u as f64 + du, v as f64 + dv);
                        rays.push(camera.unproject(&px).ok().map(|r| r.normalize()));
                    }
                }
            }
        }
        Ok(Self {
            camera,
            params,
            rays,
        })
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The settings.
    pub fn params(&self) -> &RenderParams {
        &self.params
    }

    /// Linear RGB per pixel with a pose per row, before noise.
    fn render_linear(
        &self,
        scene: &Scene,
        world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
    ) -> Result<Vec<[f32; 3]>> {
        let (w, h) = (self.camera.width(), self.camera.height());
        let nn = self.params.supersample * self.params.supersample;
        let inv = 1.0 / nn as f32;
        let bg = scene.background();
        let mut out = Vec::with_capacity(w * h);
        for v in 0..h {
            let pose = world_from_camera_at_row(v);
            let finite = pose.translation.vector.iter().all(|c| c.is_finite())
                && pose.rotation.coords.iter().all(|c| c.is_finite());
            if !finite {
                return Err(Error::invalid(
                    "world_from_camera",
                    format!("pose of row {v} is not finite"),
                ));
            }
            let origin = pose.translation.vector;
            for u in 0..w {
                let base = (v * w + u) * nn;
                let mut acc = [0.0f32; 3];
                for ray in &self.rays[base..base + nn] {
                    let c = match ray {
                        Some(r) => scene.radiance(&origin, &(pose.rotation * r)),
                        None => bg,
                    };
                    for k in 0..3 {
                        acc[k] += c[k];
                    }
                }
                out.push(acc.map(|a| a * inv));
            }
        }
        Ok(out)
    }

    /// Applies noise and corrupted rows in place (values in `[0, 1]`, `channels` per
    /// pixel), then clamps.
    fn degrade(&self, values: &mut [f32], channels: usize, seed: u64) {
        let w = self.camera.width() * channels;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let sigma = self.params.noise_sigma;
        let p = self.params.corrupted_row_probability;
        for row in values.chunks_exact_mut(w) {
            if p > 0.0 && rng.random::<f64>() < p {
                for x in row.iter_mut() {
                    *x = rng.random::<f32>();
                }
                continue;
            }
            if sigma > 0.0 {
                for x in row.iter_mut() {
                    let z: f32 = StandardNormal.sample(&mut rng);
                    *x += sigma * z;
                }
            }
        }
        for x in values.iter_mut() {
            *x = x.clamp(0.0, 1.0);
        }
    }

    /// A grey image (`[0, 1]`, Rec. 601 luma of the scene's colours) from a global-shutter
    /// camera at `world_from_camera`; `seed` drives the noise and corrupted rows.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a non-finite pose.
    pub fn render_gray(
        &self,
        scene: &Scene,
        world_from_camera: &Isometry3<f64>,
        seed: u64,
    ) -> Result<GrayImage> {
        self.render_gray_rolling(scene, &|_| *world_from_camera, seed)
    }

    /// As [`Renderer::render_gray`] with a rolling shutter: row `v` is exposed at the
    /// pose `world_from_camera_at_row(v)`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when a row's pose is not finite.
    pub fn render_gray_rolling(
        &self,
        scene: &Scene,
        world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
        seed: u64,
    ) -> Result<GrayImage> {
        let lin = self.render_linear(scene, world_from_camera_at_row)?;
        let mut gray: Vec<f32> = lin
            .iter()
            .map(|c| 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2])
            .collect();
        self.degrade(&mut gray, 1, seed);
        Ok(GrayImage::from_vec(
            self.camera.width(),
            self.camera.height(),
            gray,
        )?)
    }

    /// An 8-bit RGB image from a global-shutter camera at `world_from_camera`; `seed`
    /// drives the noise and corrupted rows.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a non-finite pose.
    pub fn render_rgb(
        &self,
        scene: &Scene,
        world_from_camera: &Isometry3<f64>,
        seed: u64,
    ) -> Result<RgbImage> {
        self.render_rgb_rolling(scene, &|_| *world_from_camera, seed)
    }

    /// As [`Renderer::render_rgb`] with a rolling shutter (a pose per row).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when a row's pose is not finite.
    pub fn render_rgb_rolling(
        &self,
        scene: &Scene,
        world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
        seed: u64,
    ) -> Result<RgbImage> {
        let lin = self.render_linear(scene, world_from_camera_at_row)?;
        let mut flat: Vec<f32> = lin.iter().flat_map(|c| c.iter().copied()).collect();
        self.degrade(&mut flat, 3, seed);
        let px: Vec<[u8; 3]> = flat
            .chunks_exact(3)
            .map(|c| [0, 1, 2].map(|k| (c[k] * 255.0).round() as u8))
            .collect();
        Ok(RgbImage::from_vec(
            self.camera.width(),
            self.camera.height(),
            px,
        )?)
    }
}
