//! The five scenes with depth (motion-capture room, hall, stairs, atrium, lab): textured
//! rooms with free-standing panels, pillars and furniture.

use std::f64::consts::TAU;

use embodied_core::image::RgbImage;
use embodied_core::texture::natural_texture;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::scene::{Plane, Scene};
use crate::{Error, Result};

use super::*;

/// A random RGB texture: a natural grey texture mapped between a dark and a light colour.
fn colour_texture(width: usize, height: usize, rng: &mut ChaCha8Rng) -> Result<RgbImage> {
    let grey = natural_texture(width, height, rng.random())?;
    let dark = [0; 3].map(|_| uniform(rng, 0.0, 0.35));
    let light = [0; 3].map(|_| uniform(rng, 0.55, 1.0));
    let data = grey
        .as_slice()
        .iter()
        .map(|&g| {
            let g = g as f64;
            [0, 1, 2].map(|k| ((dark[k] * (1.0 - g) + light[k] * g) * 255.0).round() as u8)
        })
        .collect();
    Ok(RgbImage::from_vec(width, height, data)?)
}

/// Builds scenes: textured rectangles given by centre, normal and size.
struct SceneBuilder {
    scene: Scene,
    rng: ChaCha8Rng,
    texel_scale: f64,
}

/// Longest texture side (texels): bounds memory (a 2048 x 2048 RGB texture is 12 MB).
const MAX_TEXELS: usize = 2048;

impl SceneBuilder {
    fn new(seed: u64, texel_scale: f64) -> Result<Self> {
        let mut scene = Scene::new();
        scene.set_background([0.5, 0.5, 0.5])?;
        Ok(Self {
            scene,
            rng: ChaCha8Rng::seed_from_u64(seed),
            texel_scale,
        })
    }

    /// A textured `width_m x height_m` rectangle centred at `centre` facing along
    /// `normal` (its texture's x along `right`), with texels of about `texel_m`.
    fn rect(
        &mut self,
        centre: Vector3<f64>,
        normal: Vector3<f64>,
        right: Vector3<f64>,
        width_m: f64,
        height_m: f64,
        texel_m: f64,
    ) -> Result<()> {
        let z = normal.normalize();
        let x = (right - z * right.dot(&z)).normalize();
        let y = z.cross(&x);
        let rot =
            nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, z]));
        let pose = Isometry3::from_parts(
            Translation3::from(centre),
            UnitQuaternion::from_rotation_matrix(&rot),
        );
        let texel = (texel_m * self.texel_scale)
            .max(width_m / MAX_TEXELS as f64)
            .max(height_m / MAX_TEXELS as f64);
        let tw = ((width_m / texel).round() as usize).max(2);
        let th = ((height_m / texel).round() as usize).max(2);
        let tex = colour_texture(tw, th, &mut self.rng)?;
        // Texel size so that the texture spans the rectangle exactly (width-wise).
        let plane = Plane::textured_rgb(pose, tex, width_m / tw as f64)?;
        self.scene.add_plane(plane);
        Ok(())
    }

    /// A box room `[x0, x1] x [y0, y1] x [0, h]`: four walls, floor, ceiling.
    fn room(&mut self, x: (f64, f64), y: (f64, f64), h: f64, texel_m: f64) -> Result<()> {
        let (cx, cy) = (0.5 * (x.0 + x.1), 0.5 * (y.0 + y.1));
        let (wx, wy) = (x.1 - x.0, y.1 - y.0);
        let up = Vector3::z();
        self.rect(Vector3::new(cx, cy, 0.0), up, Vector3::x(), wx, wy, texel_m)?;
        self.rect(Vector3::new(cx, cy, h), -up, Vector3::x(), wx, wy, texel_m)?;
        self.rect(
            Vector3::new(x.0, cy, 0.5 * h),
            Vector3::x(),
            -Vector3::y(),
            wy,
            h,
            texel_m,
        )?;
        self.rect(
            Vector3::new(x.1, cy, 0.5 * h),
            -Vector3::x(),
            Vector3::y(),
            wy,
            h,
            texel_m,
        )?;
        self.rect(
            Vector3::new(cx, y.0, 0.5 * h),
            Vector3::y(),
            Vector3::x(),
            wx,
            h,
            texel_m,
        )?;
        self.rect(
            Vector3::new(cx, y.1, 0.5 * h),
            -Vector3::y(),
            -Vector3::x(),
            wx,
            h,
            texel_m,
        )?;
        Ok(())
    }

    /// A vertical panel at `(x, y)` facing the point `(fx, fy)`.
    fn panel(&mut self, at: (f64, f64), facing: (f64, f64), w: f64, h: f64, z0: f64) -> Result<()> {
        let n = Vector3::new(facing.0 - at.0, facing.1 - at.1, 0.0);
        let right = Vector3::z().cross(&n);
        self.rect(
            Vector3::new(at.0, at.1, z0 + 0.5 * h),
            n,
            -right,
            w,
            h,
            0.004,
        )
    }

    fn finish(self) -> Scene {
        self.scene
    }
}

/// The scene of `kind`, deterministic in `seed`; texels `texel_scale` (>= 1) times their
/// default size (see [`BenchmarkConfig::texel_scale`]).
///
/// # Errors
/// [`Error::InvalidArgument`] for a `texel_scale` below 1 or not finite.
pub fn build_scene(kind: SceneKind, seed: u64, texel_scale: f64) -> Result<Scene> {
    if !(texel_scale.is_finite() && texel_scale >= 1.0) {
        return Err(Error::invalid(
            "texel_scale",
            format!("must be >= 1, got {texel_scale}"),
        ));
    }
    let mut b = SceneBuilder::new(mix(seed ^ 0x5CE0_E000 ^ kind as u64), texel_scale)?;
    match kind {
        SceneKind::MocapRoom => {
            b.room((-5.0, 5.0), (-5.0, 5.0), 4.0, 0.008)?;
            // Six free-standing panels around the centre, 2.5-3.8 m away.
            for i in 0..6 {
                let az = TAU * (i as f64 + uniform(&mut b.rng, -0.2, 0.2)) / 6.0;
                let r = uniform(&mut b.rng, 2.5, 3.8);
                let (w, h) = (uniform(&mut b.rng, 0.8, 1.5), uniform(&mut b.rng, 1.0, 2.2));
                let z0 = uniform(&mut b.rng, 0.0, 0.8);
                b.panel((r * az.cos(), r * az.sin()), (0.0, 0.0), w, h, z0)?;
            }
        }
        SceneKind::Hall => {
            let (x0, x1, hw, h) = (-3.0, 31.0, 1.3, 3.0);
            let len = x1 - x0;
            // Walls, floor and ceiling in two tiles each (texture size limit).
            for tile in 0..2 {
                let c = x0 + len * (0.25 + 0.5 * tile as f64);
                let l = 0.5 * len;
                b.rect(
                    Vector3::new(c, hw, 0.5 * h),
                    -Vector3::y(),
                    -Vector3::x(),
                    l,
                    h,
                    0.008,
                )?;
                b.rect(
                    Vector3::new(c, -hw, 0.5 * h),
                    Vector3::y(),
                    Vector3::x(),
                    l,
                    h,
                    0.008,
                )?;
                b.rect(
                    Vector3::new(c, 0.0, 0.0),
                    Vector3::z(),
                    Vector3::x(),
                    l,
                    2.0 * hw,
                    0.008,
                )?;
                b.rect(
                    Vector3::new(c, 0.0, h),
                    -Vector3::z(),
                    Vector3::x(),
                    l,
                    2.0 * hw,
                    0.008,
                )?;
            }
            b.rect(
                Vector3::new(x1, 0.0, 0.5 * h),
                -Vector3::x(),
                Vector3::y(),
                2.0 * hw,
                h,
                0.004,
            )?;
            b.rect(
                Vector3::new(x0, 0.0, 0.5 * h),
                Vector3::x(),
                -Vector3::y(),
                2.0 * hw,
                h,
                0.004,
            )?;
            // Doors and posters a few centimetres in front of the walls.
            for i in 0..6 {
                let side = if i % 2 == 0 { 1.0 } else { -1.0 };
                let x = uniform(&mut b.rng, 1.0, 26.0);
                let (w, hh) = (uniform(&mut b.rng, 0.8, 1.2), uniform(&mut b.rng, 0.8, 2.1));
                let depth = uniform(&mut b.rng, 0.03, 0.25);
                let y = side * (hw - depth);
                let z0 = uniform(&mut b.rng, 0.0, 0.6);
                b.panel((x, y), (x, 0.0), w, hh, z0)?;
            }
        }
        SceneKind::Stairs => {
            let (hw, slope) = (1.5, 30.0_f64.to_radians());
            // Landing floor x in [-3, 2], then the flight rising at 30 deg to x = 16.
            b.rect(
                Vector3::new(-0.5, 0.0, 0.0),
                Vector3::z(),
                Vector3::x(),
                5.0,
                2.0 * hw,
                0.008,
            )?;
            let run = 14.0;
            let len = run / slope.cos();
            let rise = run * slope.tan();
            let up_slope = Vector3::new(-slope.sin(), 0.0, slope.cos());
            let along = Vector3::new(slope.cos(), 0.0, slope.sin());
            let c = Vector3::new(2.0 + 0.5 * run, 0.0, 0.5 * rise);
            b.rect(c, up_slope, along, len, 2.0 * hw, 0.008)?;
            // Inclined ceiling 4.5 m above the flight, flat ceiling over the landing.
            b.rect(c + up_slope * 4.5, -up_slope, along, len, 2.0 * hw, 0.01)?;
            b.rect(
                Vector3::new(-0.5, 0.0, 4.5),
                -Vector3::z(),
                Vector3::x(),
                5.0,
                2.0 * hw,
                0.01,
            )?;
            // Side walls (tall enough for the flight) and the back wall.
            let wall_h = rise + 6.0;
            for side in [-1.0, 1.0] {
                for tile in 0..2 {
                    let xc = -3.0 + 19.0 * (0.25 + 0.5 * tile as f64);
                    b.rect(
                        Vector3::new(xc, side * hw, 0.5 * wall_h),
                        Vector3::new(0.0, -side, 0.0),
                        Vector3::x(),
                        9.5,
                        wall_h,
                        0.012,
                    )?;
                }
            }
            b.rect(
                Vector3::new(-3.0, 0.0, 0.5 * wall_h),
                Vector3::x(),
                -Vector3::y(),
                2.0 * hw,
                wall_h,
                0.01,
            )?;
            b.rect(
                Vector3::new(16.0, 0.0, 0.5 * wall_h),
                -Vector3::x(),
                Vector3::y(),
                2.0 * hw,
                wall_h,
                0.01,
            )?;
            // A handrail panel near each wall.
            for side in [-1.0, 1.0] {
                b.rect(
                    c + up_slope * 0.9 + Vector3::new(0.0, side * (hw - 0.15), 0.0),
                    Vector3::new(0.0, -side, 0.0),
                    along,
                    len,
                    0.12,
                    0.004,
                )?;
            }
        }
        SceneKind::Atrium => {
            b.room((-12.0, 12.0), (-12.0, 12.0), 12.0, 0.02)?;
            for (px, py) in [(4.0, 4.0), (-4.0, 4.0), (-4.0, -4.0), (4.0, -4.0)] {
                let (sx, sy) = (f64::signum(px), f64::signum(py));
                let half = 0.4;
                // The two faces seen from the central square.
                b.rect(
                    Vector3::new(px - sx * half, py, 6.0),
                    Vector3::new(-sx, 0.0, 0.0),
                    Vector3::new(0.0, sx, 0.0),
                    2.0 * half,
                    12.0,
                    0.006,
                )?;
                b.rect(
                    Vector3::new(px, py - sy * half, 6.0),
                    Vector3::new(0.0, -sy, 0.0),
                    Vector3::new(-sy, 0.0, 0.0),
                    2.0 * half,
                    12.0,
                    0.006,
                )?;
            }
            // Hanging banners between the pillars.
            for i in 0..4 {
                let az = TAU * (i as f64 + 0.5) / 4.0;
                let r = uniform(&mut b.rng, 5.0, 7.0);
                let z0 = uniform(&mut b.rng, 2.0, 5.0);
                b.panel((r * az.cos(), r * az.sin()), (0.0, 0.0), 1.6, 3.0, z0)?;
            }
        }
        SceneKind::Lab => {
            b.room((-4.0, 4.0), (-3.5, 3.5), 3.0, 0.006)?;
            // Tables (horizontal tops) and shelves/boards (vertical panels).
            for (x, y) in [(2.3, 1.8), (-2.3, 1.8), (2.3, -1.8), (-2.3, -1.8)] {
                b.rect(
                    Vector3::new(x, y, 0.8),
                    Vector3::z(),
                    Vector3::x(),
                    1.4,
                    0.8,
                    0.004,
                )?;
            }
            for i in 0..5 {
                let az = TAU * (i as f64 + uniform(&mut b.rng, -0.25, 0.25)) / 5.0;
                let r = uniform(&mut b.rng, 2.0, 2.8);
                let (w, h) = (uniform(&mut b.rng, 0.6, 1.4), uniform(&mut b.rng, 0.8, 1.8));
                let z0 = uniform(&mut b.rng, 0.0, 0.9);
                b.panel((r * az.cos(), 0.8 * r * az.sin()), (0.0, 0.0), w, h, z0)?;
            }
        }
    }
    Ok(b.finish())
}
