//! The [`Warp`] trait and its four implementors: [`Translation`], [`Affine`],
//! [`Homography`] (4-corner parameterization, chapter 4) and [`Rotation`] (SO(3) with known
//! intrinsics, chapter 5).
//!
//! # Conventions
//!
//! - A warp `W(x; p)` maps a **template** pixel `x` to the **image** pixel where the same
//!   scene point appears (image_from_template). Pixel centres lie on integers.
//! - Parameters are `f64` and kept as `f64` state (a matrix, a rotation); [`Warp::apply`]
//!   evaluates an `f32` copy of the map for the per-pixel loop, [`Warp::apply_f64`] the
//!   exact one.
//! - `a.compose(&b)` is the map `x -> a(b(x))` (matrix product `A * B`).
//! - The inverse-compositional update (Baker & Matthews 2004, eq. 32; dissertation 5.6) is
//!   `W(x; p) <- W(W(x; delta)^-1; p)`, i.e. `W <- W o W(delta)^-1`:
//!   [`Warp::compose_inverse_increment`].

use std::fmt::Debug;

use embodied_core::camera::Pinhole;
use embodied_core::so3;
use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector3};

use crate::error::{check_finite, check_len};
use crate::{Error, Result};

/// The largest parameter count of a warp in this crate (the homography's 8).
pub const MAX_WARP_PARAMS: usize = 8;

/// `d W / d p` at one pixel: a 2 x [`MAX_WARP_PARAMS`] matrix whose first
/// [`Warp::NUM_PARAMS`] columns are used (the rest are zero). Row 0 is `d x' / d p`, row 1
/// `d y' / d p`, in pixels per parameter unit.
pub type WarpJacobian = SMatrix<f64, 2, MAX_WARP_PARAMS>;

/// A parametric image warp for inverse-compositional Lucas–Kanade.
///
/// Required: the parameter count and name, construction from parameters, evaluation, the
/// Jacobian at identity, composition, inversion, scaling to a pyramid level. Provided:
/// the inverse-compositional update (implementors override it where a cheaper form
/// exists) and [`set_params`](Self::set_params).
pub trait Warp: Clone + Debug + Send + Sync + 'static {
    /// Number of parameters `N` (2, 6, 8 or 3 here).
    const NUM_PARAMS: usize;

    /// Lowercase name (`"translation"`, `"affine"`, `"homography"`, `"rotation"`).
    const NAME: &'static str;

    /// The fixed, non-estimated data the warp needs: `()` for translation and affine, the
    /// four reference corners for the homography, the intrinsics for the rotation.
    type Geometry: Clone + Debug + PartialEq + Send + Sync;

    /// The identity warp with the given geometry.
    fn identity(geometry: &Self::Geometry) -> Self;

    /// The warp with parameters `params` (length [`NUM_PARAMS`](Self::NUM_PARAMS)).
    ///
    /// # Errors
    /// [`Error::ParamCount`] on a wrong length, [`Error::NonFinite`] on NaN/infinity,
    /// [`Error::DegenerateWarp`] when the parameters give no valid warp.
    fn from_params(geometry: &Self::Geometry, params: &[f64]) -> Result<Self>;

    /// This warp's geometry.
    fn geometry(&self) -> &Self::Geometry;

    /// The parameters (length [`NUM_PARAMS`](Self::NUM_PARAMS)).
    fn params(&self) -> Vec<f64>;

    /// The image pixel of template pixel `(x, y)`, in `f32` (the per-pixel hot loop).
    /// Returns NaN coordinates where the warp is undefined (a point mapped to or behind the
    /// line at infinity), which every sampler treats as outside the image.
    fn apply(&self, x: f32, y: f32) -> (f32, f32);

    /// [`apply`](Self::apply) in `f64` from the exact parameter state.
    fn apply_f64(&self, x: f64, y: f64) -> (f64, f64);

    /// `d W(x; p) / d p` at `p = identity` (with this warp's geometry, whatever its current
    /// parameters) at pixel `(x, y)`. Used once per template pixel to build the
    /// steepest-descent images `grad T * dW/dp`.
    fn d_warp_d_params_at_identity(&self, x: f64, y: f64) -> WarpJacobian;

    /// `self o rhs`: the warp `x -> self(rhs(x))`, with `self`'s geometry.
    ///
    /// # Errors
    /// [`Error::GeometryMismatch`] when the geometries are incompatible (rotations with
    /// different intrinsics), [`Error::DegenerateWarp`] when the product is singular.
    fn compose(&self, rhs: &Self) -> Result<Self>;

    /// The inverse warp (same geometry).
    ///
    /// # Errors
    /// [`Error::DegenerateWarp`] when the warp is not invertible.
    fn inverse(&self) -> Result<Self>;

    /// The 3x3 matrix `M` with `W(x) ~ M [x, y, 1]^T` (homogeneous), where one exists
    /// (all four warps here have one).
    fn to_matrix(&self) -> Option<Matrix3<f64>>;

    /// The same warp in coordinates scaled by `factor` (`x' = factor x`):
    /// `S W S^-1` with `S = diag(factor, factor, 1)`. Pyramid level `l` of a level-0 warp
    /// is `scaled(2^-l)` (`x0 = 2^l x_l`, `embodied_core::image::GaussianPyramid`).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `factor` is positive and finite.
    fn scaled(&self, factor: f64) -> Result<Self>;

    /// The inverse-compositional update `W <- W o W(delta)^-1` (Baker & Matthews eq. 32;
    /// chapter 5: `R <- R exp(w)^-1`).
    ///
    /// # Errors
    /// As [`from_params`](Self::from_params) for `delta`, and [`Error::DegenerateWarp`]
    /// when the increment is not invertible; `self` is unchanged on error.
    fn compose_inverse_increment(&mut self, delta: &[f64]) -> Result<()> {
        let increment = Self::from_params(self.geometry(), delta)?;
        *self = self.compose(&increment.inverse()?)?;
        Ok(())
    }

    /// The corners of `rect` ([`Rect::corners`](crate::Rect::corners) order) mapped by the
    /// warp, in image pixels (`lk-track`'s `corners`).
    fn warp_corners(&self, rect: &crate::Rect) -> [[f64; 2]; 4] {
        rect.corners().map(|c| {
            let (x, y) = self.apply_f64(c[0], c[1]);
            [x, y]
        })
    }

    /// Replaces the parameters, keeping the geometry.
    ///
    /// # Errors
    /// As [`from_params`](Self::from_params); `self` is unchanged on error.
    fn set_params(&mut self, params: &[f64]) -> Result<()> {
        *self = Self::from_params(self.geometry(), params)?;
        Ok(())
    }
}

pub(crate) fn check_factor(factor: f64) -> Result<()> {
    if factor.is_finite() && factor > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            "factor",
            format!("a coordinate scale must be positive and finite, got {factor}"),
        ))
    }
}

fn scale_matrix(factor: f64) -> Matrix3<f64> {
    Matrix3::new(factor, 0.0, 0.0, 0.0, factor, 0.0, 0.0, 0.0, 1.0)
}

/// A 3x3 projective map in `f32`, row-major, for the hot loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Projective32 {
    pub(crate) m: [f32; 9],
}

impl Projective32 {
    pub(crate) fn from_matrix(m: &Matrix3<f64>) -> Self {
        let mut out = [0.0f32; 9];
        for (k, o) in out.iter_mut().enumerate() {
            *o = m[(k / 3, k % 3)] as f32;
        }
        Self { m: out }
    }

    #[inline(always)]
    pub(crate) fn apply(&self, x: f32, y: f32) -> (f32, f32) {
        let m = &self.m;
        let w = m[6] * x + m[7] * y + m[8];
        let u = m[0] * x + m[1] * y + m[2];
        let v = m[3] * x + m[4] * y + m[5];
        // Branch-free (vectorizable): NaN where the point is on or behind the line at
        // infinity.
        let inv = if w > 0.0 { 1.0 / w } else { f32::NAN };
        (u * inv, v * inv)
    }
}

/// `M [x y 1]^T` dehomogenized, NaN where the third coordinate is not positive.
pub(crate) fn apply_projective_f64(m: &Matrix3<f64>, x: f64, y: f64) -> (f64, f64) {
    let p = m * Vector3::new(x, y, 1.0);
    if p.z > 0.0 {
        (p.x / p.z, p.y / p.z)
    } else {
        (f64::NAN, f64::NAN)
    }
}

// ---------------------------------------------------------------------------------------
// Translation
// ---------------------------------------------------------------------------------------

/// Pure translation `W(x; t) = x + t`, parameters `[tx, ty]` in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Translation {
    t: [f64; 2],
    t32: [f32; 2],
}

impl Translation {
    /// The translation by `(tx, ty)` pixels.
    ///
    /// # Errors
    /// [`Error::NonFinite`] on NaN/infinity.
    pub fn new(tx: f64, ty: f64) -> Result<Self> {
        check_finite("translation", &[tx, ty])?;
        Ok(Self::from_raw([tx, ty]))
    }

    fn from_raw(t: [f64; 2]) -> Self {
        Self {
            t,
            t32: [t[0] as f32, t[1] as f32],
        }
    }

    /// `[tx, ty]` in pixels.
    pub fn translation(&self) -> [f64; 2] {
        self.t
    }
}

impl Warp for Translation {
    const NUM_PARAMS: usize = 2;
    const NAME: &'static str = "translation";
    type Geometry = ();

    fn identity(_: &()) -> Self {
        Self::from_raw([0.0, 0.0])
    }

    fn from_params(_: &(), params: &[f64]) -> Result<Self> {
        check_len(Self::NAME, 2, params.len())?;
        Self::new(params[0], params[1])
    }

    fn geometry(&self) -> &() {
        &()
    }

    fn params(&self) -> Vec<f64> {
        self.t.to_vec()
    }

    #[inline(always)]
    fn apply(&self, x: f32, y: f32) -> (f32, f32) {
        (x + self.t32[0], y + self.t32[1])
    }

    fn apply_f64(&self, x: f64, y: f64) -> (f64, f64) {
        (x + self.t[0], y + self.t[1])
    }

    fn d_warp_d_params_at_identity(&self, _x: f64, _y: f64) -> WarpJacobian {
        let mut j = WarpJacobian::zeros();
        j[(0, 0)] = 1.0;
        j[(1, 1)] = 1.0;
        j
    }

    fn compose(&self, rhs: &Self) -> Result<Self> {
        Ok(Self::from_raw([self.t[0] + rhs.t[0], self.t[1] + rhs.t[1]]))
    }

    fn inverse(&self) -> Result<Self> {
        Ok(Self::from_raw([-self.t[0], -self.t[1]]))
    }

    fn to_matrix(&self) -> Option<Matrix3<f64>> {
        Some(Matrix3::new(
            1.0, 0.0, self.t[0], 0.0, 1.0, self.t[1], 0.0, 0.0, 1.0,
        ))
    }

    fn scaled(&self, factor: f64) -> Result<Self> {
        check_factor(factor)?;
        Ok(Self::from_raw([self.t[0] * factor, self.t[1] * factor]))
    }

    fn compose_inverse_increment(&mut self, delta: &[f64]) -> Result<()> {
        check_len(Self::NAME, 2, delta.len())?;
        check_finite("translation increment", delta)?;
        *self = Self::from_raw([self.t[0] - delta[0], self.t[1] - delta[1]]);
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// Affine
// ---------------------------------------------------------------------------------------

/// The affine warp of Baker & Matthews (2004, eq. 2), parameters
/// `p = [p1 .. p6]`:
///
/// ```text
/// W(x; p) = [ (1 + p1) x +      p3  y + p5 ]
///           [      p2  x + (1 + p4) y + p6 ]
/// ```
///
/// so `p = 0` is the identity and `p5, p6` are pixels. Chapter 2 tracks its fixated patch
/// with this warp (the "affine homography" A of 2.3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Affine {
    p: [f64; 6],
    /// `[a11, a12, a13, a21, a22, a23]` in f32.
    a32: [f32; 6],
}

impl Affine {
    fn from_raw(p: [f64; 6]) -> Self {
        let a32 = [
            (1.0 + p[0]) as f32,
            p[2] as f32,
            p[4] as f32,
            p[1] as f32,
            (1.0 + p[3]) as f32,
            p[5] as f32,
        ];
        Self { p, a32 }
    }

    /// The affine warp of the 2x3 matrix `[[a11, a12, a13], [a21, a22, a23]]`.
    ///
    /// # Errors
    /// [`Error::NonFinite`] on NaN/infinity.
    pub fn from_rows(rows: [[f64; 3]; 2]) -> Result<Self> {
        check_finite("affine matrix", rows.as_flattened())?;
        Ok(Self::from_raw([
            rows[0][0] - 1.0,
            rows[1][0],
            rows[0][1],
            rows[1][1] - 1.0,
            rows[0][2],
            rows[1][2],
        ]))
    }

    /// `[[a11, a12, a13], [a21, a22, a23]]`, the top two rows of [`Warp::to_matrix`].
    pub fn rows(&self) -> [[f64; 3]; 2] {
        let p = &self.p;
        [[1.0 + p[0], p[2], p[4]], [p[1], 1.0 + p[3], p[5]]]
    }

    fn from_matrix(m: &Matrix3<f64>) -> Result<Self> {
        let s = m[(2, 2)];
        if !(s.is_finite() && s.abs() > 1e-300) || m[(2, 0)] != 0.0 || m[(2, 1)] != 0.0 {
            return Err(Error::degenerate(Self::NAME, "matrix is not affine"));
        }
        let n = m / s;
        Self::from_rows([
            [n[(0, 0)], n[(0, 1)], n[(0, 2)]],
            [n[(1, 0)], n[(1, 1)], n[(1, 2)]],
        ])
    }

    fn matrix(&self) -> Matrix3<f64> {
        let r = self.rows();
        Matrix3::new(
            r[0][0], r[0][1], r[0][2], r[1][0], r[1][1], r[1][2], 0.0, 0.0, 1.0,
        )
    }
}

impl Warp for Affine {
    const NUM_PARAMS: usize = 6;
    const NAME: &'static str = "affine";
    type Geometry = ();

    fn identity(_: &()) -> Self {
        Self::from_raw([0.0; 6])
    }

    fn from_params(_: &(), params: &[f64]) -> Result<Self> {
        check_len(Self::NAME, 6, params.len())?;
        check_finite("affine parameters", params)?;
        let mut p = [0.0; 6];
        p.copy_from_slice(params);
        Ok(Self::from_raw(p))
    }

    fn geometry(&self) -> &() {
        &()
    }

    fn params(&self) -> Vec<f64> {
        self.p.to_vec()
    }

    #[inline(always)]
    fn apply(&self, x: f32, y: f32) -> (f32, f32) {
        let a = &self.a32;
        (a[0] * x + a[1] * y + a[2], a[3] * x + a[4] * y + a[5])
    }

    fn apply_f64(&self, x: f64, y: f64) -> (f64, f64) {
        let r = self.rows();
        (
            r[0][0] * x + r[0][1] * y + r[0][2],
            r[1][0] * x + r[1][1] * y + r[1][2],
        )
    }

    fn d_warp_d_params_at_identity(&self, x: f64, y: f64) -> WarpJacobian {
        let mut j = WarpJacobian::zeros();
        j[(0, 0)] = x;
        j[(0, 2)] = y;
        j[(0, 4)] = 1.0;
        j[(1, 1)] = x;
        j[(1, 3)] = y;
        j[(1, 5)] = 1.0;
        j
    }

    fn compose(&self, rhs: &Self) -> Result<Self> {
        Self::from_matrix(&(self.matrix() * rhs.matrix()))
    }

    fn inverse(&self) -> Result<Self> {
        let m = self.matrix();
        let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
        if !(det.is_finite() && det.abs() > 1e-12) {
            return Err(Error::degenerate(
                Self::NAME,
                format!("linear part has determinant {det:e}"),
            ));
        }
        let inv = m
            .try_inverse()
            .ok_or_else(|| Error::degenerate(Self::NAME, "matrix is singular"))?;
        // Exact zeros in the last row (the inverse of an affine matrix is affine).
        let mut inv = inv;
        inv[(2, 0)] = 0.0;
        inv[(2, 1)] = 0.0;
        Self::from_matrix(&inv)
    }

    fn to_matrix(&self) -> Option<Matrix3<f64>> {
        Some(self.matrix())
    }

    fn scaled(&self, factor: f64) -> Result<Self> {
        check_factor(factor)?;
        let mut p = self.p;
        p[4] *= factor;
        p[5] *= factor;
        Ok(Self::from_raw(p))
    }
}

// ---------------------------------------------------------------------------------------
// Homography (4-corner parameterization)
// ---------------------------------------------------------------------------------------

/// The fixed geometry of a [`Homography`]: the four reference corners whose displacements
/// are its parameters, with the precomputed inverse of the corner Jacobian.
///
/// The corners are in the order of [`Rect::corners`](crate::Rect::corners):
/// `(x, y), (x + w, y), (x + w, y + h), (x, y + h)`.
#[derive(Clone, Debug, PartialEq)]
pub struct HomographyGeometry {
    corners: [[f64; 2]; 4],
    /// Normalization `x_hat = (x - centre) / scale` (Hartley) for the DLT.
    centre: [f64; 2],
    scale: f64,
    /// Inverse of the 8x8 matrix stacking `d W / d h_hat` at the four normalized corners:
    /// `d W / d corners (x) = J_h(x_hat) * corner_jacobian_inv`.
    corner_jacobian_inv: SMatrix<f64, 8, 8>,
}

/// `d W / d h` at identity for the 8 entries of `H = I + E` (`e33 = 0`), at normalized
/// point `(x, y)`: rows `[x, y, 1, 0, 0, 0, -x^2, -x y]` and `[0, 0, 0, x, y, 1, -x y, -y^2]`.
fn homography_entry_jacobian(x: f64, y: f64) -> SMatrix<f64, 2, 8> {
    SMatrix::<f64, 2, 8>::from_row_slice(&[
        x,
        y,
        1.0,
        0.0,
        0.0,
        0.0,
        -x * x,
        -x * y,
        0.0,
        0.0,
        0.0,
        x,
        y,
        1.0,
        -x * y,
        -y * y,
    ])
}

impl HomographyGeometry {
    /// The geometry of four reference corners (any non-degenerate quadrilateral; usually
    /// the template rectangle's, see [`HomographyGeometry::from_rect`]).
    ///
    /// # Errors
    /// [`Error::NonFinite`] on NaN/infinity, [`Error::DegenerateWarp`] when three corners
    /// are collinear (the corners do not determine a homography).
    pub fn new(corners: [[f64; 2]; 4]) -> Result<Self> {
        check_finite("homography corners", corners.as_flattened())?;
        let centre = [
            corners.iter().map(|c| c[0]).sum::<f64>() / 4.0,
            corners.iter().map(|c| c[1]).sum::<f64>() / 4.0,
        ];
        let mean_dist = corners
            .iter()
            .map(|c| (c[0] - centre[0]).hypot(c[1] - centre[1]))
            .sum::<f64>()
            / 4.0;
        if mean_dist.is_nan() || mean_dist <= 1e-9 {
            return Err(Error::degenerate("homography", "the four corners coincide"));
        }
        let scale = mean_dist / std::f64::consts::SQRT_2;
        let mut a = SMatrix::<f64, 8, 8>::zeros();
        for (i, c) in corners.iter().enumerate() {
            let (xh, yh) = ((c[0] - centre[0]) / scale, (c[1] - centre[1]) / scale);
            let j = homography_entry_jacobian(xh, yh);
            a.fixed_view_mut::<2, 8>(2 * i, 0).copy_from(&j);
        }
        // Collinear triples make the corner Jacobian singular; test the triangle areas
        // explicitly so the message says what is wrong.
        for skip in 0..4 {
            let p = [0, 1, 2].map(|k| corners[if k >= skip { k + 1 } else { k }]);
            let area = ((p[1][0] - p[0][0]) * (p[2][1] - p[0][1])
                - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]))
                / (scale * scale);
            if area.abs() < 1e-9 {
                return Err(Error::degenerate(
                    "homography",
                    "three of the four corners are collinear",
                ));
            }
        }
        let corner_jacobian_inv = a
            .try_inverse()
            .ok_or_else(|| Error::degenerate("homography", "corner Jacobian is singular"))?;
        Ok(Self {
            corners,
            centre,
            scale,
            corner_jacobian_inv,
        })
    }

    /// The geometry of a template rectangle's corners ([`Rect::corners`](crate::Rect::corners)).
    ///
    /// # Errors
    /// [`Error::EmptyRect`] on an empty rectangle.
    pub fn from_rect(rect: &crate::Rect) -> Result<Self> {
        if rect.width == 0 || rect.height == 0 {
            return Err(Error::EmptyRect {
                width: rect.width,
                height: rect.height,
            });
        }
        Self::new(rect.corners())
    }

    /// The four reference corners (pixels).
    pub fn corners(&self) -> [[f64; 2]; 4] {
        self.corners
    }

    fn normalize(&self, x: f64, y: f64) -> (f64, f64) {
        (
            (x - self.centre[0]) / self.scale,
            (y - self.centre[1]) / self.scale,
        )
    }

    /// `T` with `x_hat = T x` (homogeneous).
    fn normalization(&self) -> Matrix3<f64> {
        let s = 1.0 / self.scale;
        Matrix3::new(
            s,
            0.0,
            -self.centre[0] * s,
            0.0,
            s,
            -self.centre[1] * s,
            0.0,
            0.0,
            1.0,
        )
    }

    fn denormalization(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.scale,
            0.0,
            self.centre[0],
            0.0,
            self.scale,
            self.centre[1],
            0.0,
            0.0,
            1.0,
        )
    }

    /// The homography (normalized to `h33 = 1`) mapping the reference corners to
    /// `targets`, by the normalized DLT (Hartley & Zisserman, alg. 4.2) with `h33 = 1`.
    fn dlt(&self, targets: &[[f64; 2]; 4]) -> Result<Matrix3<f64>> {
        let mut a = SMatrix::<f64, 8, 8>::zeros();
        let mut b = SVector::<f64, 8>::zeros();
        for (i, (c, q)) in self.corners.iter().zip(targets).enumerate() {
            let (cx, cy) = self.normalize(c[0], c[1]);
            let (qx, qy) = self.normalize(q[0], q[1]);
            let rx = [cx, cy, 1.0, 0.0, 0.0, 0.0, -cx * qx, -cy * qx];
            let ry = [0.0, 0.0, 0.0, cx, cy, 1.0, -cx * qy, -cy * qy];
            for k in 0..8 {
                a[(2 * i, k)] = rx[k];
                a[(2 * i + 1, k)] = ry[k];
            }
            b[2 * i] = qx;
            b[2 * i + 1] = qy;
        }
        let h = a.lu().solve(&b).ok_or_else(|| {
            Error::degenerate("homography", "corner targets do not determine a homography")
        })?;
        let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0);
        normalize_homography(&(self.denormalization() * hn * self.normalization()))
    }

    /// The geometry with corners scaled by `factor`.
    fn scaled(&self, factor: f64) -> Result<Self> {
        let c = self.corners.map(|c| [c[0] * factor, c[1] * factor]);
        Self::new(c)
    }
}

/// Scales `h` to `h33 = 1` (or unit Frobenius norm with `h33 >= 0` when `h33 ~ 0`) and
/// checks it is finite and invertible.
fn normalize_homography(h: &Matrix3<f64>) -> Result<Matrix3<f64>> {
    let n = h.norm();
    if !(n.is_finite() && n > 0.0) {
        return Err(Error::degenerate(
            "homography",
            "matrix is zero or non-finite",
        ));
    }
    let h33 = h[(2, 2)];
    let out = if h33.abs() > 1e-9 * n { h / h33 } else { h / n };
    let det = out.determinant();
    if !(det.is_finite() && det.abs() > 1e-15 * out.norm().powi(3)) {
        return Err(Error::degenerate(
            "homography",
            format!("matrix is singular (determinant {det:e})"),
        ));
    }
    Ok(out)
}

/// The 8-parameter homography, parameterized by the displacements (pixels) of four
/// reference corners (chapter 4, after Baker et al.'s 4-point parameterization):
/// `p = [dx0, dy0, dx1, dy1, dx2, dy2, dx3, dy3]`, corner `i` moving from `c_i` to
/// `c_i + (dx_i, dy_i)`. Internally a 3x3 matrix `H` (f64), built from the four
/// correspondences by the normalized DLT; `W(x) ~ H [x, y, 1]^T`.
///
/// Chapter 4's strain (4.1) is the norm of exactly these parameters:
/// `L_strain = |p|` (see [`Homography::corner_displacement_norm`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Homography {
    geometry: HomographyGeometry,
    h: Matrix3<f64>,
    h32: Projective32,
}

impl Homography {
    /// The homography of a 3x3 matrix (any scale; normalized internally), with `geometry`
    /// defining its corner parameters.
    ///
    /// # Errors
    /// [`Error::NonFinite`] on NaN/infinity, [`Error::DegenerateWarp`] on a singular matrix.
    pub fn from_matrix(geometry: &HomographyGeometry, m: &Matrix3<f64>) -> Result<Self> {
        check_finite("homography matrix", m.as_slice())?;
        let h = normalize_homography(m)?;
        Ok(Self {
            geometry: geometry.clone(),
            h,
            h32: Projective32::from_matrix(&h),
        })
    }

    /// The reference corners mapped by the warp, in pixels.
    pub fn warped_corners(&self) -> [[f64; 2]; 4] {
        self.geometry.corners.map(|c| {
            let (x, y) = apply_projective_f64(&self.h, c[0], c[1]);
            [x, y]
        })
    }

    /// Euclidean norm of the four corner displacements (pixels): the strain-like quantity
    /// `L_strain` of (4.1) when the reference corners are the first frame's.
    pub fn corner_displacement_norm(&self) -> f64 {
        self.params().iter().map(|d| d * d).sum::<f64>().sqrt()
    }
}

impl Warp for Homography {
    const NUM_PARAMS: usize = 8;
    const NAME: &'static str = "homography";
    type Geometry = HomographyGeometry;

    fn identity(geometry: &HomographyGeometry) -> Self {
        let h = Matrix3::identity();
        Self {
            geometry: geometry.clone(),
            h,
            h32: Projective32::from_matrix(&h),
        }
    }

    fn from_params(geometry: &HomographyGeometry, params: &[f64]) -> Result<Self> {
        check_len(Self::NAME, 8, params.len())?;
        check_finite("homography parameters", params)?;
        let mut targets = geometry.corners;
        for (t, d) in targets.iter_mut().zip(params.chunks_exact(2)) {
            t[0] += d[0];
            t[1] += d[1];
        }
        let h = geometry.dlt(&targets)?;
        Ok(Self {
            geometry: geometry.clone(),
            h,
            h32: Projective32::from_matrix(&h),
        })
    }

    fn geometry(&self) -> &HomographyGeometry {
        &self.geometry
    }

    fn params(&self) -> Vec<f64> {
        self.warped_corners()
            .iter()
            .zip(&self.geometry.corners)
            .flat_map(|(w, c)| [w[0] - c[0], w[1] - c[1]])
            .collect()
    }

    #[inline(always)]
    fn apply(&self, x: f32, y: f32) -> (f32, f32) {
        self.h32.apply(x, y)
    }

    fn apply_f64(&self, x: f64, y: f64) -> (f64, f64) {
        apply_projective_f64(&self.h, x, y)
    }

    fn d_warp_d_params_at_identity(&self, x: f64, y: f64) -> WarpJacobian {
        let (xh, yh) = self.geometry.normalize(x, y);
        homography_entry_jacobian(xh, yh) * self.geometry.corner_jacobian_inv
    }

    fn compose(&self, rhs: &Self) -> Result<Self> {
        Self::from_matrix(&self.geometry, &(self.h * rhs.h))
    }

    fn inverse(&self) -> Result<Self> {
        let inv = self
            .h
            .try_inverse()
            .ok_or_else(|| Error::degenerate(Self::NAME, "matrix is singular"))?;
        Self::from_matrix(&self.geometry, &inv)
    }

    fn to_matrix(&self) -> Option<Matrix3<f64>> {
        Some(self.h)
    }

    fn scaled(&self, factor: f64) -> Result<Self> {
        check_factor(factor)?;
        let s = scale_matrix(factor);
        let s_inv = scale_matrix(1.0 / factor);
        let geometry = self.geometry.scaled(factor)?;
        Self::from_matrix(&geometry, &(s * self.h * s_inv))
    }

    fn compose_inverse_increment(&mut self, delta: &[f64]) -> Result<()> {
        check_len(Self::NAME, 8, delta.len())?;
        check_finite("homography increment", delta)?;
        let mut targets = self.geometry.corners;
        for (t, d) in targets.iter_mut().zip(delta.chunks_exact(2)) {
            t[0] += d[0];
            t[1] += d[1];
        }
        let inc = self.geometry.dlt(&targets)?;
        let inc_inv = inc
            .try_inverse()
            .ok_or_else(|| Error::degenerate(Self::NAME, "increment is singular"))?;
        let h = normalize_homography(&(self.h * inc_inv))?;
        self.h = h;
        self.h32 = Projective32::from_matrix(&h);
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// Rotation on SO(3) with known intrinsics
// ---------------------------------------------------------------------------------------

/// The rotation-only warp of chapter 5 (5.3, 5.4): `W(x; R) ~ K R K^-1 [x, y, 1]^T` for a
/// camera with pinhole intrinsics `K` that rotates by `R` (image_from_template) without
/// translating. Parameters are the rotation vector `log(R)` (radians, `so(3)`);
/// increments compose as `R <- R exp(w)^-1` (5.6, inverse-compositional). The state is an
/// f64 rotation matrix, the per-pixel map its `f32` copy of `K R K^-1`.
#[derive(Clone, Debug, PartialEq)]
pub struct Rotation {
    camera: Pinhole,
    r: Rotation3<f64>,
    m32: Projective32,
}

pub(crate) fn k_of(c: &Pinhole) -> Matrix3<f64> {
    c.k_matrix()
}

/// The intrinsics in coordinates scaled by `factor` (`x' = factor x`: `fx, fy, cx, cy`
/// all scaled), after [`check_factor`].
pub(crate) fn scaled_pinhole(c: &Pinhole, factor: f64) -> Result<Pinhole> {
    check_factor(factor)?;
    Ok(Pinhole::new(
        c.fx() * factor,
        c.fy() * factor,
        c.cx() * factor,
        c.cy() * factor,
    )?)
}

/// `d/dw K exp(w) K^-1 [x, y, 1]^T` at `w = 0`, times `scale`, into columns `0..3`: with
/// `u = (x - cx) / fx`, `v = (y - cy) / fy`, `d x' / d w = fx [-u v, 1 + u^2, -v]`,
/// `d y' / d w = fy [-(1 + v^2), u v, u]`.
pub(crate) fn rotation_jacobian_at_identity(
    c: &Pinhole,
    x: f64,
    y: f64,
    scale: f64,
) -> WarpJacobian {
    let mut j = WarpJacobian::zeros();
    add_rotation_jacobian(&mut j, 0, c, x, y, scale);
    j
}

/// Adds `scale` times the rotation Jacobian of [`rotation_jacobian_at_identity`] into
/// columns `col..col + 3` of `j`.
#[inline(always)]
pub(crate) fn add_rotation_jacobian(
    j: &mut WarpJacobian,
    col: usize,
    c: &Pinhole,
    x: f64,
    y: f64,
    scale: f64,
) {
    let u = (x - c.cx()) / c.fx();
    let v = (y - c.cy()) / c.fy();
    let (sx, sy) = (scale * c.fx(), scale * c.fy());
    j[(0, col)] += -sx * u * v;
    j[(0, col + 1)] += sx * (1.0 + u * u);
    j[(0, col + 2)] += -sx * v;
    j[(1, col)] += -sy * (1.0 + v * v);
    j[(1, col + 1)] += sy * u * v;
    j[(1, col + 2)] += sy * u;
}

impl Rotation {
    /// The warp of rotation `r` (image_from_template) for a camera with intrinsics `camera`.
    ///
    /// # Errors
    /// [`Error::NonFinite`] on a non-finite rotation.
    pub fn from_rotation(camera: &Pinhole, r: &Rotation3<f64>) -> Result<Self> {
        check_finite("rotation matrix", r.matrix().as_slice())?;
        Ok(Self::build(*camera, *r))
    }

    fn build(camera: Pinhole, r: Rotation3<f64>) -> Self {
        let m = k_of(&camera) * r.matrix() * camera.k_inv_matrix();
        Self {
            camera,
            r,
            m32: Projective32::from_matrix(&m),
        }
    }

    /// The rotation `R` (image_from_template, camera frame x right, y down, z forward).
    pub fn rotation(&self) -> &Rotation3<f64> {
        &self.r
    }

    /// The intrinsics.
    pub fn camera(&self) -> &Pinhole {
        &self.camera
    }
}

impl Warp for Rotation {
    const NUM_PARAMS: usize = 3;
    const NAME: &'static str = "rotation";
    type Geometry = Pinhole;

    fn identity(camera: &Pinhole) -> Self {
        Self::build(*camera, Rotation3::identity())
    }

    fn from_params(camera: &Pinhole, params: &[f64]) -> Result<Self> {
        check_len(Self::NAME, 3, params.len())?;
        check_finite("rotation vector", params)?;
        Ok(Self::build(
            *camera,
            so3::exp(&Vector3::new(params[0], params[1], params[2])),
        ))
    }

    fn geometry(&self) -> &Pinhole {
        &self.camera
    }

    fn params(&self) -> Vec<f64> {
        so3::log(&self.r).as_slice().to_vec()
    }

    #[inline(always)]
    fn apply(&self, x: f32, y: f32) -> (f32, f32) {
        self.m32.apply(x, y)
    }

    fn apply_f64(&self, x: f64, y: f64) -> (f64, f64) {
        let m = k_of(&self.camera) * self.r.matrix() * self.camera.k_inv_matrix();
        apply_projective_f64(&m, x, y)
    }

    /// With `u = (x - cx) / fx`, `v = (y - cy) / fy` and `R ~ I + hat(w)`:
    /// `d x' / d w = fx [-u v, 1 + u^2, -v]`, `d y' / d w = fy [-(1 + v^2), u v, u]`.
    fn d_warp_d_params_at_identity(&self, x: f64, y: f64) -> WarpJacobian {
        rotation_jacobian_at_identity(&self.camera, x, y, 1.0)
    }

    fn compose(&self, rhs: &Self) -> Result<Self> {
        if self.camera != rhs.camera {
            return Err(Error::GeometryMismatch {
                warp: Self::NAME,
                reason: format!(
                    "intrinsics {:?} and {:?} differ; K1 R1 K1^-1 K2 R2 K2^-1 is not a rotation warp",
                    self.camera, rhs.camera
                ),
            });
        }
        let mut r = self.r * rhs.r;
        r.renormalize();
        Ok(Self::build(self.camera, r))
    }

    fn inverse(&self) -> Result<Self> {
        Ok(Self::build(self.camera, self.r.inverse()))
    }

    fn to_matrix(&self) -> Option<Matrix3<f64>> {
        Some(k_of(&self.camera) * self.r.matrix() * self.camera.k_inv_matrix())
    }

    fn scaled(&self, factor: f64) -> Result<Self> {
        Ok(Self::build(scaled_pinhole(&self.camera, factor)?, self.r))
    }

    fn compose_inverse_increment(&mut self, delta: &[f64]) -> Result<()> {
        check_len(Self::NAME, 3, delta.len())?;
        check_finite("rotation increment", delta)?;
        let inc = so3::exp(&Vector3::new(delta[0], delta[1], delta[2]));
        let mut r = self.r * inc.inverse();
        r.renormalize();
        *self = Self::build(self.camera, r);
        Ok(())
    }
}
