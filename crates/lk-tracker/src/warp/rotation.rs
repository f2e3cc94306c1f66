//! Rotation on SO(3) with known intrinsics, `x' ~ K R K^-1 x` (5.3)/(5.4), the warp of
//! chapter 5.

use embodied_core::camera::Pinhole;
use embodied_core::so3;
use nalgebra::{Matrix3, Rotation3, Vector3};

use super::{Projective32, Warp, WarpJacobian, apply_projective_f64, check_factor};
use crate::error::{check_finite, check_len};
use crate::{Error, Result};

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
