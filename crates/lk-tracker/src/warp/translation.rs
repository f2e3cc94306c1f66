//! Pure translation `W(x; t) = x + t`, the warp of small patches.

use nalgebra::Matrix3;

use super::{Warp, WarpJacobian, check_factor};
use crate::Result;
use crate::error::{check_finite, check_len};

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
    /// [`Error::NonFinite`](crate::Error::NonFinite) on NaN/infinity.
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
