//! The affine warp `W(x; p) = [[1+p1, p3, p5], [p2, 1+p4, p6]] x`, chapter 2's affine homography A (2.3).

use nalgebra::Matrix3;

use super::{Warp, WarpJacobian, check_factor};
use crate::error::{check_finite, check_len};
use crate::{Error, Result};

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
