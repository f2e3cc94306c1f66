//! Affine fits from point correspondences: the exact one through three points (the
//! tracker's "patch still in the image" prediction) and the least-squares one through
//! many (an affine homography (2.3) fitted to a target's projected points).

use nalgebra::{Matrix3, Vector3};

use crate::homography::Affine2;

/// The affine through three point correspondences `src[i] -> dst[i]` (`None` when the
/// source points are collinear).
pub fn affine_from_3(src: &[[f64; 2]; 3], dst: &[[f64; 2]; 3]) -> Option<Affine2> {
    let m = Matrix3::new(
        src[0][0], src[0][1], 1.0, src[1][0], src[1][1], 1.0, src[2][0], src[2][1], 1.0,
    );
    let inv = m.try_inverse()?;
    let mut out = [[0.0; 3]; 2];
    for (r, row) in out.iter_mut().enumerate() {
        let b = Vector3::new(dst[0][r], dst[1][r], dst[2][r]);
        let x = inv * b;
        *row = [x[0], x[1], x[2]];
    }
    out.as_flattened()
        .iter()
        .all(|v| v.is_finite())
        .then_some(out)
}

/// The least-squares affine `A` with `dst[i] ~ A src[i]` over all pairs (normal
/// equations); `None` when fewer than three pairs are given, the source points are
/// collinear, or the result is not finite.
pub fn affine_least_squares(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Option<Affine2> {
    if src.len() != dst.len() {
        return None;
    }
    let mut n = Matrix3::zeros();
    let mut bu = Vector3::zeros();
    let mut bv = Vector3::zeros();
    for (s, d) in src.iter().zip(dst) {
        let r = Vector3::new(s[0], s[1], 1.0);
        n += r * r.transpose();
        bu += r * d[0];
        bv += r * d[1];
    }
    let ch = n.cholesky()?;
    let (a, b) = (ch.solve(&bu), ch.solve(&bv));
    let out = [[a[0], a[1], a[2]], [b[0], b[1], b[2]]];
    out.as_flattened()
        .iter()
        .all(|v| v.is_finite())
        .then_some(out)
}
