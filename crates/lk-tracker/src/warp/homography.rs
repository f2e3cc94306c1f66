//! The homography parameterized by the displacements of the template's four corners
//! (chapter 4's strain `L_strain = |p|`, (4.1)), its geometry and the normalized DLT.

use nalgebra::{Matrix3, SMatrix, SVector};

use super::{Projective32, Warp, WarpJacobian, apply_projective_f64, check_factor, scale_matrix};
use crate::error::{check_finite, check_len};
use crate::{Error, Result};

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
