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
//! image pixel `p` the point lands on (implicit: linearized at `p0 = K R K^-1 x` in the
//! per-pixel map, fixed-point iteration in [`Warp::apply_f64`]). It is the middle-row rotation `R` that this warp estimates,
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

use embodied_core::camera::Pinhole;
use embodied_core::image::GrayImage;
use embodied_core::so3;
use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::error::{check_finite, check_len};
use crate::warp::{
    Projective32, Warp, WarpJacobian, add_rotation_jacobian, apply_projective_f64, k_of,
    scaled_pinhole,
};
use crate::{Error, Result};

/// Degree in `rho = r^2` of [`RowTime`]'s radial factor `H`.
pub const ROW_TIME_DEGREE: usize = 6;

/// When each pixel of the camera's image was read out: `s(x, y)`, the signed fraction of
/// the readout time `T` from the frame's middle (`-1/2` first row, `0` middle, `+1/2` last).
///
/// `s = c + k (y - cy) H(rho)`, `rho = ((x - cx) / fx)^2 + ((y - cy) / fy)^2` in the
/// pinhole camera's normalized coordinates, `H` a polynomial of degree
/// [`ROW_TIME_DEGREE`]:
/// - a pinhole camera read row by row ([`RowTime::rows`]): `H = 1`, `c = (cy - y_mid) /
///   h`, `k = 1 / h`, exact;
/// - a radially distorted camera (Kannala–Brandt, radial-tangential without tangential
///   terms) undistorted to a pinhole virtual camera with the same principal point, where a
///   pinhole pixel's time is that of its distorted row: the distorted row is
///   `cy_d + (y - cy) f_d / f * (radial factor of rho)`, so this form is exact for `H` the
///   radial factor, which is fitted by least squares ([`RowTime::from_source_rows`],
///   [`RowTime::fit_error`]).
///
/// A formula, not a table: the per-pixel map evaluates `s` and its gradient for every
/// pixel of every pass, and without branches or gathers that loop vectorizes (a bilinear
/// table lookup made the rolling-shutter solve 5x slower than the rotation-only one).
#[derive(Clone, Debug, PartialEq)]
pub struct RowTime {
    /// `(cx, cy)` (pixels).
    centre: [f64; 2],
    /// `(1 / fx^2, 1 / fy^2)`.
    inv_f2: [f64; 2],
    /// `k`, readouts per pixel row.
    k: f64,
    /// `c`.
    offset: f64,
    /// Coefficients of `H`, `rho^0` first.
    h: [f64; ROW_TIME_DEGREE + 1],
    /// Largest difference between the fit and the times it was fitted to, as a fraction
    /// of the readout (0 for [`RowTime::rows`]).
    fit_error: f64,
}

impl RowTime {
    /// Rows `0..height` read from top to bottom in one readout: `s = (y - (h - 1) / 2) /
    /// h`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when `height` is 0.
    pub fn rows(height: usize) -> Result<Self> {
        if height == 0 {
            return Err(Error::invalid("height", "a camera needs at least one row"));
        }
        let h = height as f64;
        let mut coeffs = [0.0; ROW_TIME_DEGREE + 1];
        coeffs[0] = 1.0;
        Ok(Self {
            centre: [0.0, (h - 1.0) / 2.0],
            inv_f2: [0.0, 0.0],
            k: 1.0 / h,
            offset: 0.0,
            h: coeffs,
            fit_error: 0.0,
        })
    }

    /// The times of the `width x height` pinhole virtual camera `camera` whose pixel `(x,
    /// y)` shows the source (distorted) camera's pixel of row `source_rows[y * width + x]`,
    /// the source reading its `source_height` rows from top to bottom
    /// (`embodied_core::camera::UndistortMap::planes().1`), fitted by least squares in
    /// the form of [`RowTime`]. Pixels that see no source pixel (non-finite rows) are left
    /// out of the fit.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when the sizes are zero, `source_rows` does not have
    /// `width * height` entries or too few finite ones, or the fit is singular.
    pub fn from_source_rows(
        camera: &Pinhole,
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
        let n_src = source_height as f64;
        let mid = (n_src - 1.0) / 2.0;
        let mut rt = Self {
            centre: [camera.cx(), camera.cy()],
            inv_f2: [
                1.0 / (camera.fx() * camera.fx()),
                1.0 / (camera.fy() * camera.fy()),
            ],
            k: 1.0 / n_src,
            offset: 0.0,
            h: [0.0; ROW_TIME_DEGREE + 1],
            fit_error: 0.0,
        };
        // Unknowns [c, h_0 .. h_D]; each pixel: s = c + k (y - cy) sum h_i rho^i.
        const N: usize = ROW_TIME_DEGREE + 2;
        let mut ata = nalgebra::SMatrix::<f64, N, N>::zeros();
        let mut atb = nalgebra::SVector::<f64, N>::zeros();
        let mut samples = Vec::with_capacity(source_rows.len());
        for (i, &v) in source_rows.iter().enumerate() {
            if !v.is_finite() {
                continue;
            }
            let (x, y) = ((i % width) as f64, (i / width) as f64);
            let t = (f64::from(v) - mid) / n_src;
            let (dy, rho) = rt.dy_rho(x, y);
            let mut row = nalgebra::SVector::<f64, N>::zeros();
            row[0] = 1.0;
            let mut p = rt.k * dy;
            for r in row.iter_mut().skip(1) {
                *r = p;
                p *= rho;
            }
            ata += row * row.transpose();
            atb += row * t;
            samples.push((x, y, t));
        }
        if samples.len() < 4 * N {
            return Err(Error::invalid(
                "source_rows",
                format!(
                    "{} pixels see the source; at least {} are needed to fit the readout times",
                    samples.len(),
                    4 * N
                ),
            ));
        }
        let sol = ata.svd(true, true).solve(&atb, 1e-15).map_err(|e| {
            Error::invalid("source_rows", format!("cannot fit the readout times: {e}"))
        })?;
        rt.offset = sol[0];
        for (h, v) in rt.h.iter_mut().zip(sol.iter().skip(1)) {
            *h = *v;
        }
        rt.fit_error = samples
            .iter()
            .map(|&(x, y, t)| (rt.at(x, y) - t).abs())
            .fold(0.0, f64::max);
        Ok(rt)
    }

    /// `(y - cy, rho)` at pixel `(x, y)`.
    fn dy_rho(&self, x: f64, y: f64) -> (f64, f64) {
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        (dy, dx * dx * self.inv_f2[0] + dy * dy * self.inv_f2[1])
    }

    /// Largest difference between the fitted times and the source rows' times, as a
    /// fraction of the readout (multiply by the source height for rows): 0 for
    /// [`RowTime::rows`].
    pub fn fit_error(&self) -> f64 {
        self.fit_error
    }

    /// `s` at pixel `(x, y)` (f64).
    #[inline]
    pub fn at(&self, x: f64, y: f64) -> f64 {
        let (dy, rho) = self.dy_rho(x, y);
        let h = self.h.iter().rev().fold(0.0, |acc, c| acc * rho + c);
        self.offset + self.k * dy * h
    }

    /// The same times in coordinates scaled by `factor` (pyramid level `l`: `2^-l`).
    fn scaled(&self, factor: f64) -> Self {
        Self {
            centre: [self.centre[0] * factor, self.centre[1] * factor],
            inv_f2: [
                self.inv_f2[0] / (factor * factor),
                self.inv_f2[1] / (factor * factor),
            ],
            k: self.k / factor,
            ..self.clone()
        }
    }
}

/// The f32 form of [`RowTime`] for the per-pixel loop: `s` and its pixel gradient.
#[derive(Clone, Copy, Debug)]
struct RowTime32 {
    centre: [f32; 2],
    inv_f2: [f32; 2],
    k: f32,
    offset: f32,
    h: [f32; ROW_TIME_DEGREE + 1],
}

impl RowTime32 {
    fn new(rt: &RowTime) -> Self {
        Self {
            centre: [rt.centre[0] as f32, rt.centre[1] as f32],
            inv_f2: [rt.inv_f2[0] as f32, rt.inv_f2[1] as f32],
            k: rt.k as f32,
            offset: rt.offset as f32,
            h: rt.h.map(|c| c as f32),
        }
    }

    /// `(s, ds/dx, ds/dy)` at pixel `(x, y)`.
    #[inline(always)]
    fn eval(&self, x: f32, y: f32) -> (f32, f32, f32) {
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        let rho = dx * dx * self.inv_f2[0] + dy * dy * self.inv_f2[1];
        // H(rho) and H'(rho) by Horner.
        let (mut h, mut dh) = (0.0f32, 0.0f32);
        for &c in self.h.iter().rev() {
            dh = dh * rho + h;
            h = h * rho + c;
        }
        let kdy = self.k * dy;
        let s = self.offset + kdy * h;
        let sx = kdy * dh * 2.0 * dx * self.inv_f2[0];
        let sy = self.k * h + kdy * dh * 2.0 * dy * self.inv_f2[1];
        (s, sx, sy)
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

    /// `p0 = K R K^-1 x`; the readout rotation's displacement as a series in the
    /// readout time, `p(s) = p0 + s g + s^2 q + O(s^3 |w|^3)` (`g`, `q` from `B a`, `C a`,
    /// no division); `s(p)` linear about `p0`, so `s = s0 + s G + s^2 Q` with `G = grad
    /// s . g`, `Q = grad s . q`, solved to second order. One division per pixel besides
    /// the projective one: this loop is the solver's hot path.
    #[inline(always)]
    fn apply(&self, x: f32, y: f32) -> (f32, f32) {
        let (u0, v0) = self.m32.apply(x, y);
        let a = [u0, v0, 1.0];
        let ba = mat_vec(&self.b32, a);
        let ca = mat_vec(&self.c32, a);
        let (gu, gv) = (ba[0] - u0 * ba[2], ba[1] - v0 * ba[2]);
        let (qu, qv) = (
            ca[0] - u0 * ca[2] - gu * ba[2],
            ca[1] - v0 * ca[2] - gv * ba[2],
        );
        let (s0, su, sv) = self.rt32.eval(u0, v0);
        let (g_s, q_s) = (su * gu + sv * gv, su * qu + sv * qv);
        let inv = 1.0 / (1.0 - g_s);
        let s1 = s0 * inv;
        let s = s1 + s1 * s1 * q_s * inv;
        (u0 + s * (gu + s * qu), v0 + s * (gv + s * qv))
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
    #[inline(always)]
    fn d_warp_d_params_at_identity(&self, x: f64, y: f64) -> WarpJacobian {
        let mut j = WarpJacobian::zeros();
        add_rotation_jacobian(&mut j, 0, &self.geometry.camera, x, y, 1.0);
        let minus_s = -self.geometry.row_time.at(x, y);
        for r in 0..2 {
            for c in 0..3 {
                j[(r, c + 3)] = minus_s * j[(r, c)];
            }
        }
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
        let geometry = RollingGeometry {
            camera: scaled_pinhole(&self.geometry.camera, factor)?,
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
