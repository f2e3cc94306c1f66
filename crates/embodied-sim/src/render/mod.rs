//! A ray-casting renderer: a [`Scene`] of planes seen by any
//! [`embodied_core::camera::Camera`] (pinhole or Kannala–Brandt fisheye) at a pose.
//!
//! One entry point, [`Renderer::render_into`] (and [`Renderer::render`], which allocates),
//! takes a [`Shutter`] — global, rolling (a pose per row) or an exposure (several poses
//! per row, motion blur) — an optional [`Region`] (crop) and a seed, and writes grey
//! `f32` ([`embodied_core::image::GrayImage`]) or 8-bit RGB
//! ([`embodied_core::image::RgbImage`]) pixels, chosen by the output's [`Pixel`] type.
//!
//! Each pixel averages an `n x n` grid of rays spread over its area (supersampling, so
//! edges are anti-aliased and pixel quantization behaves like a real sensor's area
//! integration), each ray coloured by a bilinear texture lookup (`shade`). Then,
//! optionally, additive Gaussian noise (seeded) and corrupted rows (a wireless link's
//! dropouts) are applied (`degrade`); values are clamped to `[0, 1]`.
//!
//! ```
//! use embodied_core::camera::{Camera, Pinhole};
//! use embodied_core::image::GrayImage;
//! use embodied_sim::render::{RenderParams, Renderer, Shutter};
//! use embodied_sim::{Plane, Scene, camera_looking_at};
//! use nalgebra::{Isometry3, Vector3};
//!
//! let mut scene = Scene::new();
//! // A 1 m x 1 m white square 2 m in front of the camera, on a black background.
//! let square = Isometry3::translation(2.0, 0.0, 1.0)
//!     * nalgebra::UnitQuaternion::from_euler_angles(0.0, std::f64::consts::FRAC_PI_2, 0.0);
//! scene.add_plane(Plane::flat(square, 1.0, 1.0, [1.0; 3])?);
//! let eye = camera_looking_at(&Vector3::new(0.0, 0.0, 1.0), &Vector3::new(2.0, 0.0, 1.0), &Vector3::z())?;
//! let camera = Camera::new(64, 48, Pinhole::new(40.0, 40.0, 31.5, 23.5)?)?;
//! let renderer = Renderer::new(camera, RenderParams::default())?;
//! let image: GrayImage = renderer.render(&scene, Shutter::Global(&eye), None, 0)?;
//! // The square covers the centre (it subtends 0.5 m / 2 m * 40 px = 10 px each side).
//! assert_eq!(image[(32, 24)], 1.0);
//! assert_eq!(image[(0, 0)], 0.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Pixel convention (embodied-core's): pixel centres on integer coordinates, pixel `(u,
//! v)` covers `[u - 0.5, u + 0.5] x [v - 0.5, v + 0.5]`. Rays whose pixel lies outside a
//! fisheye model's image see the background.
//!
//! # How it is fast
//!
//! The unit rays of every sub-pixel are computed once per [`Renderer`] (camera frame,
//! `f32`, structure of arrays; rays outside a fisheye model's image are stored as zero
//! vectors, which hit nothing). Per frame — per row with a rolling shutter — every plane
//! is transformed into the camera frame once (`intersect`), so a ray test is three
//! `f32` dot products and a division, vectorised over a row segment. Each segment of
//! 32 pixels of a row carries a bounding cone of its rays (`cull`); a plane is tested
//! on a segment only if that cone meets the four half-spaces through the camera centre
//! and the plane's edges, a conservative test that culls most planes.
//!
//! # Threads and determinism
//!
//! Rows are rendered in parallel on rayon's current pool (the global pool unless the
//! caller runs inside [`rayon::ThreadPool::install`]; use a 1-thread pool to render on
//! one thread). The result does not depend on the number of threads: noise and corrupted
//! rows use a ChaCha8 stream per row (key from `seed`, stream number = row index), so a
//! row's random numbers are the same whichever thread renders it, and a region (crop)
//! render gives exactly the pixels of the full render, noise included (the row's stream
//! is drawn from column 0, so a region's noise costs as much as its rows' full width).
//! Poses per row are evaluated on the calling thread first, so the pose closures need not
//! be `Sync`.

mod cull;
mod degrade;
mod intersect;
mod pixel;
mod row;
mod shade;
mod shutter;

#[cfg(test)]
mod reference;
#[cfg(test)]
mod tests;

use embodied_core::camera::Camera;
use embodied_core::image::Image;
use nalgebra::{Vector2, Vector3};
use rayon::prelude::*;

use crate::scene::Scene;
use crate::{Error, Result};

use cull::Cone;
use intersect::{LANES, to_f32};
pub use pixel::Pixel;
use shutter::Poses;
pub use shutter::Shutter;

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
    /// 3 x 3 supersampling, no noise, no corrupted rows (ours, not the dissertation's:
    /// enough rays for anti-aliased edges; each experiment sets its own noise).
    fn default() -> Self {
        Self {
            supersample: 3,
            noise_sigma: 0.0,
            corrupted_row_probability: 0.0,
        }
    }
}

/// A rectangle of pixels of the camera's image: columns `x..x + width`, rows
/// `y..y + height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Region {
    /// First column.
    pub x: usize,
    /// First row.
    pub y: usize,
    /// Number of columns (> 0).
    pub width: usize,
    /// Number of rows (> 0).
    pub height: usize,
}

impl Region {
    /// Columns `x..x + width`, rows `y..y + height`.
    pub fn new(x: usize, y: usize, width: usize, height: usize) -> Self {
        Self {
            x,
            y,
            width,
            height,
        }
    }
}

/// Pixels per row segment (one bounding cone each), at most.
const SEGMENT_PX: usize = 32;
/// Rays per segment and sub-row, at most (sizes the stack buffers).
const MAX_SEGMENT_RAYS: usize = 256;

/// A renderer for one camera: the camera-frame rays of every sub-pixel are computed once
/// (fisheye unprojection is iterative) and reused by every frame.
#[derive(Debug, Clone)]
pub struct Renderer {
    camera: Camera,
    params: RenderParams,
    /// Unit rays (camera frame) of the sub-pixel grid, `height * n` lines of `width * n`
    /// rays, row-major; zero outside the model's image.
    ray_x: Vec<f32>,
    ray_y: Vec<f32>,
    ray_z: Vec<f32>,
    /// Pixels per row segment.
    segment_px: usize,
    /// Segments per row.
    segments: usize,
    /// Bounding cone of each row segment, row-major.
    cones: Vec<Cone>,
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
        let line_len = w * n;
        // Fisheye unprojection is iterative: compute the lines in parallel.
        let lines: Vec<Vec<[f32; 3]>> = (0..h * n)
            .into_par_iter()
            .map(|line| {
                let (v, j) = (line / n, line % n);
                let dv = (j as f64 + 0.5) / n as f64 - 0.5;
                (0..line_len)
                    .map(|col| {
                        let (u, i) = (col / n, col % n);
                        let du = (i as f64 + 0.5) / n as f64 - 0.5;
                        let px = Vector2::new(u as f64 + du, v as f64 + dv);
                        camera
                            .unproject(&px)
                            .ok()
                            .map(|r| r.normalize())
                            .filter(|r| r.iter().all(|c| c.is_finite()))
                            .map_or([0.0; 3], |r| to_f32(&r))
                    })
                    .collect()
            })
            .collect();
        let total = h * n * line_len;
        let (mut ray_x, mut ray_y, mut ray_z) = (
            Vec::with_capacity(total + LANES),
            Vec::with_capacity(total + LANES),
            Vec::with_capacity(total + LANES),
        );
        for r in lines.iter().flatten() {
            ray_x.push(r[0]);
            ray_y.push(r[1]);
            ray_z.push(r[2]);
        }
        // Padding, so every run can be processed in whole SIMD chunks (zero rays hit
        // nothing).
        for rays in [&mut ray_x, &mut ray_y, &mut ray_z] {
            rays.extend([0.0; LANES]);
        }
        let segment_px = SEGMENT_PX.min(MAX_SEGMENT_RAYS / n).max(1);
        let segments = w.div_ceil(segment_px);
        let ray = |line: usize, col: usize| {
            let i = line * line_len + col;
            Vector3::new(
                f64::from(ray_x[i]),
                f64::from(ray_y[i]),
                f64::from(ray_z[i]),
            )
        };
        let cones = cull::segment_cones(w, h, n, segment_px, ray);
        Ok(Self {
            camera,
            params,
            ray_x,
            ray_y,
            ray_z,
            segment_px,
            segments,
            cones,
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

    /// The whole image as a [`Region`].
    pub fn full_region(&self) -> Region {
        Region::new(0, 0, self.camera.width(), self.camera.height())
    }

    fn check_region(&self, region: Region) -> Result<()> {
        let (w, h) = (self.camera.width(), self.camera.height());
        let fits = |a: usize, len: usize, max: usize| {
            len > 0 && a.checked_add(len).is_some_and(|e| e <= max)
        };
        if fits(region.x, region.width, w) && fits(region.y, region.height, h) {
            Ok(())
        } else {
            Err(Error::invalid(
                "region",
                format!("{region:?} must be non-empty and lie inside the {w} x {h} image"),
            ))
        }
    }

    /// Renders `scene` through `shutter` into `out` (resized to the region if needed, so
    /// a sequence reuses one buffer and allocates nothing per frame).
    ///
    /// `region` `None` is the whole image; `Some(r)` renders exactly the pixels of the
    /// whole image's crop at `r` (noise and corrupted rows included), casting only its
    /// rays and evaluating the shutter's poses for its rows (image row indices) only.
    /// `seed` drives the noise and corrupted rows. The pixel type of `out` picks the
    /// format: `f32` grey (Rec. 601 luma of the scene's colours) or `[u8; 3]` RGB.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when the region is empty or leaves the image, an
    /// exposure has 0 samples, or a pose is not finite.
    pub fn render_into<P: Pixel>(
        &self,
        scene: &Scene,
        shutter: Shutter<'_>,
        region: Option<Region>,
        seed: u64,
        out: &mut Image<P>,
    ) -> Result<()> {
        let region = region.unwrap_or_else(|| self.full_region());
        self.check_region(region)?;
        let draw = |poses: Poses<'_>, out: &mut Image<P>| {
            if P::RGB {
                self.render_region::<true, P>(scene, poses, region, seed, out, P::write_row)
            } else {
                self.render_region::<false, P>(scene, poses, region, seed, out, P::write_row)
            }
        };
        match shutter {
            Shutter::Global(pose) => draw(Poses::Global(pose), out),
            Shutter::Rolling(pose_at_row) => shutter::with_pose_buffer(
                |buf| buf.extend((region.y..region.y + region.height).map(pose_at_row)),
                |poses| draw(Poses::PerRow(poses), out),
            ),
            Shutter::Exposure { pose_at, samples } => {
                if samples == 0 {
                    return Err(Error::invalid(
                        "samples",
                        "an exposure needs at least 1 sample (1 = an instantaneous exposure)",
                    ));
                }
                shutter::with_pose_buffer(
                    |buf| {
                        for v in region.y..region.y + region.height {
                            buf.extend((0..samples).map(|k| pose_at(v, k)));
                        }
                    },
                    |poses| draw(Poses::PerRowSamples { poses, samples }, out),
                )
            }
        }
    }

    /// [`Renderer::render_into`] into a new image of the region's size.
    ///
    /// # Errors
    /// As [`Renderer::render_into`].
    pub fn render<P: Pixel>(
        &self,
        scene: &Scene,
        shutter: Shutter<'_>,
        region: Option<Region>,
        seed: u64,
    ) -> Result<Image<P>> {
        let r = region.unwrap_or_else(|| self.full_region());
        self.check_region(r)?;
        let mut out = Image::new(r.width, r.height, P::default())?;
        self.render_into(scene, shutter, region, seed, &mut out)?;
        Ok(out)
    }
}
