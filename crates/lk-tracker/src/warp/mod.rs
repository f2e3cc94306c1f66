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

use nalgebra::{Matrix3, SMatrix, Vector3};

use crate::{Error, Result};

mod affine;
mod homography;
mod rotation;
mod translation;

pub use affine::Affine;
pub use homography::{Homography, HomographyGeometry};
pub use rotation::Rotation;
pub(crate) use rotation::{add_rotation_jacobian, k_of, scaled_pinhole};
pub use translation::Translation;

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
