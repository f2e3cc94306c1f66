//! The tracker's warp: the affine homography of the rotation-compensated image composed
//! with the gyro rotation (Fig. 2.2: "we compose the incoming frames with a rotational
//! warp function from the IMU").
//!
//! `W(x) = H A x`, `H = K R^T K^-1` with `R` = fixed_from_camera from the gyro (fixed,
//! not estimated) and `A` the affine homography (2.3) between the template and the
//! rotation-compensated current image (estimated). The inverse-compositional update
//! composes the affine increment on the template side, `A <- A dA^-1`, so the
//! steepest-descent images are those of the plain affine warp and the template's
//! Hessian is computed once.

use lk_tracker::{Affine, Error as LkError, Result as LkResult, Warp, WarpJacobian};
use nalgebra::{Matrix3, Vector3};

/// `H A` with a fixed projective `H` and an estimated affine `A` (pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotatedAffine {
    /// The estimated affine part (template -> rotation-compensated image).
    pub affine: Affine,
    h: Matrix3<f64>,
    /// f32 copy of `H A`, row-major.
    m32: [f32; 9],
    ha: Matrix3<f64>,
}

impl RotatedAffine {
    /// `H A` from its parts.
    pub fn new(h: Matrix3<f64>, affine: Affine) -> Self {
        let a = affine.to_matrix().unwrap_or_else(Matrix3::identity);
        let ha = h * a;
        let mut m32 = [0.0f32; 9];
        for (k, o) in m32.iter_mut().enumerate() {
            *o = ha[(k / 3, k % 3)] as f32;
        }
        Self { affine, h, m32, ha }
    }

    /// The rotation part `H = K R^T K^-1`.
    pub fn rotation_homography(&self) -> &Matrix3<f64> {
        &self.h
    }
}

impl Warp for RotatedAffine {
    const NUM_PARAMS: usize = 6;
    const NAME: &'static str = "rotated_affine";
    type Geometry = ();

    fn identity(_: &()) -> Self {
        Self::new(Matrix3::identity(), Affine::identity(&()))
    }

    fn from_params(_: &(), params: &[f64]) -> LkResult<Self> {
        Ok(Self::new(
            Matrix3::identity(),
            Affine::from_params(&(), params)?,
        ))
    }

    fn geometry(&self) -> &() {
        &()
    }

    fn params(&self) -> Vec<f64> {
        self.affine.params()
    }

    #[inline(always)]
    fn apply(&self, x: f32, y: f32) -> (f32, f32) {
        let m = &self.m32;
        let w = m[6] * x + m[7] * y + m[8];
        let u = m[0] * x + m[1] * y + m[2];
        let v = m[3] * x + m[4] * y + m[5];
        let inv = if w > 0.0 { 1.0 / w } else { f32::NAN };
        (u * inv, v * inv)
    }

    fn apply_f64(&self, x: f64, y: f64) -> (f64, f64) {
        let p = self.ha * Vector3::new(x, y, 1.0);
        if p.z > 0.0 {
            (p.x / p.z, p.y / p.z)
        } else {
            (f64::NAN, f64::NAN)
        }
    }

    fn d_warp_d_params_at_identity(&self, x: f64, y: f64) -> WarpJacobian {
        self.affine.d_warp_d_params_at_identity(x, y)
    }

    /// `self o rhs` when `rhs` has no rotation part (`H_rhs = I`): `(H, A A_rhs)`.
    fn compose(&self, rhs: &Self) -> LkResult<Self> {
        if rhs.h != Matrix3::identity() {
            return Err(LkError::GeometryMismatch {
                warp: Self::NAME,
                reason: "composition with a rotated right-hand side is not of the form H A".into(),
            });
        }
        Ok(Self::new(self.h, self.affine.compose(&rhs.affine)?))
    }

    /// The inverse when there is no rotation part.
    fn inverse(&self) -> LkResult<Self> {
        if self.h != Matrix3::identity() {
            return Err(LkError::GeometryMismatch {
                warp: Self::NAME,
                reason: "the inverse of H A is not of the form H' A'".into(),
            });
        }
        Ok(Self::new(self.h, self.affine.inverse()?))
    }

    fn to_matrix(&self) -> Option<Matrix3<f64>> {
        Some(self.ha)
    }

    fn scaled(&self, factor: f64) -> LkResult<Self> {
        let affine = self.affine.scaled(factor)?;
        let s = Matrix3::new(factor, 0.0, 0.0, 0.0, factor, 0.0, 0.0, 0.0, 1.0);
        let si = Matrix3::new(
            1.0 / factor,
            0.0,
            0.0,
            0.0,
            1.0 / factor,
            0.0,
            0.0,
            0.0,
            1.0,
        );
        Ok(Self::new(s * self.h * si, affine))
    }

    fn compose_inverse_increment(&mut self, delta: &[f64]) -> LkResult<()> {
        let inc = Affine::from_params(&(), delta)?.inverse()?;
        *self = Self::new(self.h, self.affine.compose(&inc)?);
        Ok(())
    }
}
