//! [`RollingRotation`]: the rotation warp of chapter 5 for a **rolling-shutter** camera,
//! with the camera's angular velocity during the readout as three more parameters.
//!
//! A rolling-shutter camera exposes its rows one after the other. While it rotates at
//! angular velocity `w` (camera frame, rad/s), the row read at time `t_mid + s T` (`T` the
//! readout time, `s` in `[-1/2, 1/2]` the pixel's [`RowTime`]) sees the world rotated by
//! `exp(w s T)` from the middle of the frame. Algorithm 1's rotation-only warp ((5.3),
//! [`crate::Rotation`]) reads the whole frame as one orientation, so a shaking camera's
//! frames are sheared and stretched against the template by up to `|w| T` (0.8° at
//! 100°/s and an 8 ms readout), and the rotation fitted to them is off by a fraction of
//! that which changes from frame to frame.
//!
//! The warp (template: a global-shutter image at its middle time; image: a rolling-shutter
//! frame, orientation `R` at its middle row relative to the template):
//!
//! ```text
//! W(x; R, w) = p   with   p ~ K exp(-s(p) w) R K^-1 [x, y, 1]^T
//! ```
//!
//! `w` in radians per readout (`omega_rps * T`), image frame; `s(p)` the time of the
//! image pixel `p` the point lands on (implicit: fixed-point iteration from
//! `p0 = K R K^-1 x`, three evaluations in the per-pixel map). It is the middle-row rotation `R` that this warp estimates,
//! the orientation a global-shutter camera at the frame's middle time would have had.
//!
//! Inverse-compositional Lucas–Kanade (Baker & Matthews 2004) with six parameters
//! `p = (theta, w)`:
//! - Jacobian at identity (`R = I`, `w = 0`): `dW/dtheta = J_R(x)` (the rotation warp's),
//!   `dW/dw = -s(x) J_R(x)`.
//! - Update `W <- W o W(delta)^-1`, to first order in the readout rotation:
//!   `R <- R exp(delta_theta)^-1`, `w <- w - R delta_w` (the template-side readout rotation
//!   `exp(s delta_w)` carried through `R` to the image side, `s(x) ~ s(p)`).
//!
//! The template must be a global-shutter image: the first frame is usually taken as it is
//! (its own readout rotation stays in the estimates as a fixed offset), and each later
//! template is the tracked frame re-rendered at its middle time with
//! [`RollingGeometry::global_shutter_into`], using the `w` just estimated for it.
//!
//! [`Warp::compose`] composes the rotations and keeps the outer warp's `w` (exact when the
//! inner warp is global shutter, as `Tracker::template_from_first` is used);
//! [`Warp::inverse`] exists only for `w = 0`.

use std::sync::Arc;

use embodied_core::camera::Pinhole;
use embodied_core::image::GrayImage;
use embodied_core::so3;
use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::error::{check_finite, check_len};
use crate::warp::{
    Projective32, Warp, WarpJacobian, add_rotation_jacobian, apply_projective_f64, check_factor,
    k_of,
};
use crate::{Error, Result};

/// When each pixel of the camera's image was read out: `s(x, y)`, the signed fraction of
/// the readout time `T` from the frame's middle (`-1/2` first row, `0` middle, `+1/2` last).
#[derive(Clone, Debug)]
pub enum RowTime {
    /// Rows read from top to bottom: `s = (y - y_mid) / rows`.
    Rows {
        /// The row read at the middle time (`(height - 1) / 2`).
        y_mid: f64,
        /// Rows read in one readout time (the image height).
        rows: f64,
    },
    /// `s` tabulated on a grid, interpolated bilinearly at `(x, y) * grid_per_px`
    /// (clamped to the grid): for a distorted camera undistorted to a pinhole virtual
    /// camera, where a pinhole pixel's time is its distorted row's
    /// ([`RowTime::from_source_rows`]).
    Table {
        /// The grid.
        table: Arc<RowTimeTable>,
        /// Grid cells per pixel of the warp's coordinates (1 at the resolution the table
        /// was made for; halved at each pyramid level).
        grid_per_px: f64,
    },
}

/// The grid of [`RowTime::Table`]: `width x height` values of `s`, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct RowTimeTable {
    width: usize,
    height: usize,
    values: Vec<f32>,
}

impl RowTimeTable {
    /// Grid size `(width, height)`.
    pub fn dimensions(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// The values, row-major.
    pub fn values(&self) -> &[f32] {
        &self.values
    }
}

impl PartialEq for RowTime {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (Self::Rows { y_mid: a, rows: b }, Self::Rows { y_mid: c, rows: d }) => {
                a == c && b == d
            }
            (
                Self::Table {
                    table: a,
                    grid_per_px: ga,
                },
                Self::Table {
                    table: b,
                    grid_per_px: gb,
                },
            ) => ga == gb && (Arc::ptr_eq(a, b) || a == b),
            _ => false,
        }
    }
}

impl RowTime {
    /// Rows `0..height` read from top to bottom in one readout.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when `height` is 0.
    pub fn rows(height: usize) -> Result<Self> {
        if height == 0 {
            return Err(Error::invalid("height", "a camera needs at least one row"));
        }
        Ok(Self::Rows {
            y_mid: (height as f64 - 1.0) / 2.0,
            rows: height as f64,
        })
    }

    /// The times of a `width x height` pinhole virtual camera whose pixel `(x, y)` shows
    /// the source (distorted) camera's pixel of row `source_rows[y * width + x]`, the
    /// source reading its `source_height` rows from top to bottom
    /// (`embodied_core::camera::UndistortMap::planes().1`). Pixels that see no source pixel
    /// (non-finite rows) take the time of their own row; they are outside the image and
    /// never sampled.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when the sizes are zero or `source_rows` does not have
    /// `width * height` entries.
    pub fn from_source_rows(
        width: usize,
        height: usize,
        source_rows: &[f32],
        source_height: usize,
    ) -> Result<Self> {
        if width == 0 || height == 0 || source_height == 0 {
            return Err(Error::invalid(
                "width, height, source_height",
                format!("sizes must be positive, got {width} x {height}, {source_height} rows"),
            ));
        }
        if source_rows.len() != width * height {
            return Err(Error::invalid(
                "source_rows",
                format!(
                    "{} entries for a {width} x {height} grid (need {})",
                    source_rows.len(),
                    width * height
                ),
            ));
        }
        let (mid, n) = ((source_height as f32 - 1.0) / 2.0, source_height as f32);
        let own_mid = (height as f32 - 1.0) / 2.0;
        let values = source_rows
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                if v.is_finite() {
                    (v - mid) / n
                } else {
                    ((i / width) as f32 - own_mid) / height as f32
                }
            })
            .collect();
        Ok(Self::Table {
            table: Arc::new(RowTimeTable {
                width,
                height,
                values,
            }),
            grid_per_px: 1.0,
        })
    }

    /// `s` at `(x, y)` (f64).
    pub fn at(&self, x: f64, y: f64) -> f64 {
        match self {
            Self::Rows { y_mid, rows } => (y - y_mid) / rows,
            Self::Table { table, grid_per_px } => f64::from(table_at(
                table,
                (x * grid_per_px) as f32,
                (y * grid_per_px) as f32,
            )),
        }
    }

    /// The same times in coordinates scaled by `factor` (pyramid level `l`: `2^-l`).
    fn scaled(&self, factor: f64) -> Self {
        match self {
            Self::Rows { y_mid, rows } => Self::Rows {
                y_mid: y_mid * factor,
                rows: rows * factor,
            },
            Self::Table { table, grid_per_px } => Self::Table {
                table: Arc::clone(table),
                grid_per_px: grid_per_px / factor,
            },
        }
    }
}

/// Bilinear interpolation of the grid at grid coordinates `(gx, gy)`, clamped to the grid
/// (NaN coordinates read the first cell).
#[inline(always)]
fn table_at(t: &RowTimeTable, gx: f32, gy: f32) -> f32 {
    let (w, h) = (t.width, t.height);
    let gx = gx.clamp(0.0, (w - 1) as f32);
    let gy = gy.clamp(0.0, (h - 1) as f32);
    let (x0, y0) = (gx as usize, gy as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (gx - x0 as f32, gy - y0 as f32);
    let v = &t.values;
    let at = |x: usize, y: usize| v.get(y * w + x).copied().unwrap_or(0.0);
    let top = at(x0, y0) + fx * (at(x1, y0) - at(x0, y0));
    let bottom = at(x0, y1) + fx * (at(x1, y1) - at(x0, y1));
    top + fy * (bottom - top)
}

/// The f32 form of [`RowTime`] for the per-pixel loop.
#[derive(Clone, Debug)]
enum RowTime32 {
    Rows { y_mid: f32, inv_rows: f32 },
    Table { table: Arc<RowTimeTable>, grid: f32 },
}

impl RowTime32 {
    fn new(rt: &RowTime) -> Self {
        match rt {
            RowTime::Rows { y_mid, rows } => Self::Rows {
                y_mid: *y_mid as f32,
                inv_rows: (1.0 / rows) as f32,
            },
            RowTime::Table { table, grid_per_px } => Self::Table {
                table: Arc::clone(table),
                grid: *grid_per_px as f32,
            },
        }
    }

    #[inline(always)]
    fn at(&self, x: f32, y: f32) -> f32 {
        match self {
            Self::Rows { y_mid, inv_rows } => (y - y_mid) * inv_rows,
            Self::Table { table, grid } => table_at(table, x * grid, y * grid),
        }
    }
}

/// The fixed data of [`RollingRotation`]: the pinhole intrinsics of the (undistorted)
/// image and the readout time of its pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct RollingGeometry {
    /// Pinhole intrinsics `K`.
    pub camera: Pinhole,
    /// When each pixel was read out.
    pub row_time: RowTime,
}

impl RollingGeometry {
    /// `image` as a global-shutter camera at the frame's middle time would have seen it,
    /// for a camera that rotated at `omega_per_readout` (rad per readout, camera frame)
    /// during the readout: `out(q) = image(W(q; I, w))`, bilinear, the border replicated
    /// where `W(q)` leaves the image. `out` is resized to `image`'s size if needed.
    ///
    /// # Errors
    /// [`Error::NonFinite`] on a non-finite `omega_per_readout`.
    pub fn global_shutter_into(
        &self,
        image: &GrayImage,
        omega_per_readout: &Vector3<f64>,
        out: &mut GrayImage,
    ) -> Result<()> {
        let warp = RollingRotation::new(self.clone(), Rotation3::identity(), *omega_per_readout)?;
        let (w, h) = image.dimensions();
        if out.dimensions() != (w, h) {
            *out = GrayImage::new(w, h, 0.0)?;
        }
        let (xmax, ymax) = ((w - 1) as f32, (h - 1) as f32);
        for (y, row) in out.as_mut_slice().chunks_exact_mut(w).enumerate() {
            for (x, o) in row.iter_mut().enumerate() {
                let (u, v) = warp.apply(x as f32, y as f32);
                let (u, v) = (u.clamp(0.0, xmax), v.clamp(0.0, ymax));
                // NaN (never for R = I) clamps to NaN and samples nothing: keep the pixel.
                *o = image
                    .sample_bilinear(u, v)
                    .unwrap_or_else(|| image.get(x, y).unwrap_or(0.0));
            }
        }
        Ok(())
    }
}

/// The rolling-shutter rotation warp (module docs): rotation `R` of the frame's middle row
/// (image_from_template) and angular velocity `w` during the readout (rad per readout,
/// image frame). Parameters `[log R (3), w (3)]`.
#[derive(Clone, Debug)]
pub struct RollingRotation {
    geometry: RollingGeometry,
    r: Rotation3<f64>,
    omega: Vector3<f64>,
    m32: Projective32,
    /// `K hat(-w) K^-1` and `K hat(-w)^2 K^-1 / 2`, row-major: `K exp(-s w) K^-1 ~ I + s B
    /// + s^2 C`.
    b32: [f32; 9],
    c32: [f32; 9],
    rt32: RowTime32,
}

impl PartialEq for RollingRotation {
    fn eq(&self, other: &Self) -> bool {
        self.geometry == other.geometry && self.r == other.r && self.omega == other.omega
    }
}

fn to32(m: &Matrix3<f64>) -> [f32; 9] {
    let mut out = [0.0f32; 9];
    for (k, o) in out.iter_mut().enumerate() {
        *o = m[(k / 3, k % 3)] as f32;
    }
    out
}

#[inline(always)]
fn mat_vec(m: &[f32; 9], a: [f32; 3]) -> [f32; 3] {
    [
        m[0] * a[0] + m[1] * a[1] + m[2] * a[2],
        m[3] * a[0] + m[4] * a[1] + m[5] * a[2],
        m[6] * a[0] + m[7] * a[1] + m[8] * a[2],
    ]
}

impl RollingRotation {
    /// The warp of middle-row rotation `r` (image_from_template) and readout angular
    /// velocity `omega_per_readout` (rad per readout, image frame).
    ///
    /// # Errors
    /// [`Error::NonFinite`] on non-finite entries.
    pub fn new(
        geometry: RollingGeometry,
        r: Rotation3<f64>,
        omega_per_readout: Vector3<f64>,
    ) -> Result<Self> {
        check_finite("rotation matrix", r.matrix().as_slice())?;
        check_finite("angular velocity", omega_per_readout.as_slice())?;
        Ok(Self::build(geometry, r, omega_per_readout))
    }

    fn build(geometry: RollingGeometry, r: Rotation3<f64>, omega: Vector3<f64>) -> Self {
        let k = k_of(&geometry.camera);
        let k_inv = geometry.camera.k_inv_matrix();
        let m = k * r.matrix() * k_inv;
        let hat = so3::hat(&(-omega));
        let b = k * hat * k_inv;
        let c = k * (hat * hat * 0.5) * k_inv;
        Self {
            rt32: RowTime32::new(&geometry.row_time),
            m32: Projective32::from_matrix(&m),
            b32: to32(&b),
            c32: to32(&c),
            geometry,
            r,
            omega,
        }
    }

    /// The middle-row rotation `R` (image_from_template).
    pub fn rotation(&self) -> &Rotation3<f64> {
        &self.r
    }

    /// The angular velocity during the readout, radians per readout time (image frame):
    /// divide by the readout time for rad/s.
    pub fn omega_per_readout(&self) -> &Vector3<f64> {
        &self.omega
    }

    /// The intrinsics.
    pub fn camera(&self) -> &Pinhole {
        &self.geometry.camera
    }

    /// `p(s) = dehom(a + s B a + s^2 C a)`.
    #[inline(always)]
    fn readout_point(a: [f32; 3], ba: [f32; 3], ca: [f32; 3], s: f32) -> (f32, f32) {
        let s2 = s * s;
        let d0 = a[0] + s * ba[0] + s2 * ca[0];
        let d1 = a[1] + s * ba[1] + s2 * ca[1];
        let d2 = a[2] + s * ba[2] + s2 * ca[2];
        let inv = if d2 > 0.0 { 1.0 / d2 } else { f32::NAN };
        (d0 * inv, d1 * inv)
    }
}

impl Warp for RollingRotation {
    const NUM_PARAMS: usize = 6;
    const NAME: &'static str = "rolling rotation";
    type Geometry = RollingGeometry;

    fn identity(geometry: &RollingGeometry) -> Self {
        Self::build(geometry.clone(), Rotation3::identity(), Vector3::zeros())
    }

    fn from_params(geometry: &RollingGeometry, params: &[f64]) -> Result<Self> {
        check_len(Self::NAME, 6, params.len())?;
        check_finite("rolling rotation parameters", params)?;
        Ok(Self::build(
            geometry.clone(),
            so3::exp(&Vector3::new(params[0], params[1], params[2])),
            Vector3::new(params[3], params[4], params[5]),
        ))
    }

    fn geometry(&self) -> &RollingGeometry {
        &self.geometry
    }

    fn params(&self) -> Vec<f64> {
        let t = so3::log(&self.r);
        vec![t.x, t.y, t.z, self.omega.x, self.omega.y, self.omega.z]
    }

    #[inline(always)]
    fn apply(&self, x: f32, y: f32) -> (f32, f32) {
        let (u0, v0) = self.m32.apply(x, y);
        let a = [u0, v0, 1.0];
        let ba = mat_vec(&self.b32, a);
        let ca = mat_vec(&self.c32, a);
        // s(p) by fixed-point iteration from p0: each step shrinks the error by about
        // f |w| / rows (0.04 at 0.045 rad per readout, 160 px focal length, 180 rows),
        // so three evaluations leave ~3e-4 px at that extreme.
        let (u1, v1) = Self::readout_point(a, ba, ca, self.rt32.at(u0, v0));
        let (u2, v2) = Self::readout_point(a, ba, ca, self.rt32.at(u1, v1));
        Self::readout_point(a, ba, ca, self.rt32.at(u2, v2))
    }

    fn apply_f64(&self, x: f64, y: f64) -> (f64, f64) {
        let k = k_of(&self.geometry.camera);
        let k_inv = self.geometry.camera.k_inv_matrix();
        let (u0, v0) = apply_projective_f64(&(k * self.r.matrix() * k_inv), x, y);
        let (mut u, mut v) = (u0, v0);
        for _ in 0..6 {
            let s = self.geometry.row_time.at(u, v);
            let e = so3::exp(&(-s * self.omega));
            (u, v) = apply_projective_f64(&(k * e.matrix() * k_inv), u0, v0);
        }
        (u, v)
    }

    /// `[J_R(x), -s(x) J_R(x)]`, `J_R` the rotation warp's Jacobian
    /// (`Rotation::d_warp_d_params_at_identity`).
    fn d_warp_d_params_at_identity(&self, x: f64, y: f64) -> WarpJacobian {
        let c = &self.geometry.camera;
        let mut j = WarpJacobian::zeros();
        add_rotation_jacobian(&mut j, 0, c, x, y, 1.0);
        add_rotation_jacobian(&mut j, 3, c, x, y, -self.geometry.row_time.at(x, y));
        j
    }

    /// Rotations composed, the outer warp's (`self`'s) readout velocity kept: exact when
    /// `rhs` has `w = 0`.
    fn compose(&self, rhs: &Self) -> Result<Self> {
        if self.geometry != rhs.geometry {
            return Err(Error::GeometryMismatch {
                warp: Self::NAME,
                reason: "the two warps have different intrinsics or readout times".into(),
            });
        }
        let mut r = self.r * rhs.r;
        r.renormalize();
        Ok(Self::build(self.geometry.clone(), r, self.omega))
    }

    /// The inverse of a global-shutter warp (`w = 0`); the inverse of a rolling-shutter
    /// warp has its readout rotation on the template side, which this warp cannot express.
    fn inverse(&self) -> Result<Self> {
        if self.omega != Vector3::zeros() {
            return Err(Error::degenerate(
                Self::NAME,
                "only a warp with zero readout velocity has an inverse of this form; invert rotation() instead",
            ));
        }
        Ok(Self::build(
            self.geometry.clone(),
            self.r.inverse(),
            Vector3::zeros(),
        ))
    }

    /// `K R K^-1` when `w = 0`; `None` otherwise (not a homography).
    fn to_matrix(&self) -> Option<Matrix3<f64>> {
        (self.omega == Vector3::zeros()).then(|| {
            k_of(&self.geometry.camera) * self.r.matrix() * self.geometry.camera.k_inv_matrix()
        })
    }

    fn scaled(&self, factor: f64) -> Result<Self> {
        check_factor(factor)?;
        let c = &self.geometry.camera;
        let camera = Pinhole::new(
            c.fx() * factor,
            c.fy() * factor,
            c.cx() * factor,
            c.cy() * factor,
        )?;
        let geometry = RollingGeometry {
            camera,
            row_time: self.geometry.row_time.scaled(factor),
        };
        Ok(Self::build(geometry, self.r, self.omega))
    }

    /// `R <- R exp(delta_theta)^-1`, `w <- w - R delta_w` (module docs).
    fn compose_inverse_increment(&mut self, delta: &[f64]) -> Result<()> {
        check_len(Self::NAME, 6, delta.len())?;
        check_finite("rolling rotation increment", delta)?;
        let inc = so3::exp(&Vector3::new(delta[0], delta[1], delta[2]));
        let mut r = self.r * inc.inverse();
        r.renormalize();
        let omega = self.omega - self.r * Vector3::new(delta[3], delta[4], delta[5]);
        *self = Self::build(self.geometry.clone(), r, omega);
        Ok(())
    }
}
