//! OpenCV's radial-tangential model (ROS `plumb_bob`), inverted by damped Newton steps.

use nalgebra::{Matrix2, Matrix2x3, Vector2, Vector3};

use super::{Intrinsics, check_pixel, check_point, not_projectable, not_unprojectable};
use crate::{Error, Result};

/// OpenCV's standard radial-tangential distortion model: ROS `plumb_bob`, Kalibr/EuRoC
/// `radial-tangential` (`radtan`), the 5-coefficient `distCoeffs` of `cv::projectPoints`.
///
/// For a point `(X, Y, Z)` with `Z > 0`: `x = X / Z`, `y = Y / Z`, `r^2 = x^2 + y^2`,
/// `radial = 1 + k1 r^2 + k2 r^4 + k3 r^6`,
/// `xd = x radial + 2 p1 x y + p2 (r^2 + 2 x^2)`,
/// `yd = y radial + p1 (r^2 + 2 y^2) + 2 p2 x y`, pixel `(fx xd + cx, fy yd + cy)`.
/// Coefficients are kept in OpenCV's order `[k1, k2, p1, p2, k3]`.
///
/// Polynomial distortion folds over far from the centre, so the model is used only inside
/// its *validity radius* `r_max` ([`RadTan::r_max`], in undistorted normalized
/// coordinates): the first `r > 0` where
/// `min(radial(r), d(r radial)/dr) <= 6 sqrt(p1^2 + p2^2) r`, with
/// `d(r radial)/dr = 1 + 3 k1 r^2 + 5 k2 r^4 + 7 k3 r^6`. Without tangential terms this is
/// the first radius where `d(r radial)/dr <= 0` along a radial line. On the disk
/// `r < r_max` the (symmetric) Jacobian of the distortion is positive definite, because
/// the tangential part's Jacobian has norm at most `6 sqrt(p1^2 + p2^2) r`, so the
/// distortion is one-to-one there and its Newton inversion never meets a singular matrix.
/// Points at `r >= r_max` are not projectable and pixels whose solution lies there are
/// not unprojectable, as the fisheye refuses `theta >= theta_max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RadTan {
    pub(super) intrinsics: Intrinsics,
    d: [f64; 5],
    r_max: f64,
}

/// Names of the radial-tangential coefficients, in OpenCV's order.
const RADTAN_NAMES: [&str; 5] = ["k1", "k2", "p1", "p2", "k3"];

/// The validity-radius search samples `r` geometrically from `RADTAN_R_MIN` to
/// `RADTAN_R_SEARCH` (ratio 1.005); no sign change up to there means no fold at all.
const RADTAN_R_MIN: f64 = 1e-6;
const RADTAN_R_SEARCH: f64 = 1e6;

/// Newton iterations (each with at most `RADTAN_BACKTRACK` step halvings) and the
/// convergence tolerance on the step in normalized coordinates.
const RADTAN_NEWTON_STEPS: usize = 100;
const RADTAN_BACKTRACK: usize = 60;
const RADTAN_TOLERANCE: f64 = 1e-12;

impl RadTan {
    /// A radial-tangential camera with focal lengths `fx, fy`, principal point `(cx, cy)`
    /// (pixels) and distortion coefficients `d = [k1, k2, p1, p2, k3]` (OpenCV's order;
    /// set `k3 = 0` for the 4-coefficient EuRoC/Kalibr form `[k1, k2, p1, p2]`).
    ///
    /// Finds the validity radius (see [`RadTan`]) on a geometric grid of `r` from 1e-6 to
    /// 1e6 refined by bisection; it is infinite when there is no fold up to `r = 1e6`
    /// (89.99994 degrees off axis), e.g. when all coefficients are zero.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] unless the focal lengths are positive and finite and the
    /// principal point and coefficients are finite.
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64, d: [f64; 5]) -> Result<Self> {
        let intrinsics = Intrinsics::new(fx, fy, cx, cy)?;
        if let Some(i) = d.iter().position(|c| !c.is_finite()) {
            return Err(Error::invalid(
                "d",
                format!(
                    "distortion coefficient {} is not finite: {}",
                    RADTAN_NAMES[i], d[i]
                ),
            ));
        }
        let mut model = Self {
            intrinsics,
            d,
            r_max: f64::INFINITY,
        };
        model.r_max = model.find_r_max();
        Ok(model)
    }

    /// `min(radial, d(r radial)/dr) - 6 |p| r`: positive exactly inside the validity disk.
    fn margin(&self, r: f64) -> f64 {
        let [k1, k2, p1, p2, k3] = self.d;
        let s = r * r;
        let radial = 1.0 + s * (k1 + s * (k2 + s * k3));
        let slope = 1.0 + s * (3.0 * k1 + s * (5.0 * k2 + s * 7.0 * k3));
        radial.min(slope) - 6.0 * p1.hypot(p2) * r
    }

    fn find_r_max(&self) -> f64 {
        if self.margin(RADTAN_R_MIN) <= 0.0 {
            // Absurdly strong distortion: bisect on (0, RADTAN_R_MIN].
            return self.bisect_r_max(0.0, RADTAN_R_MIN);
        }
        let mut lo = RADTAN_R_MIN;
        while lo < RADTAN_R_SEARCH {
            let hi = lo * 1.005;
            if self.margin(hi) <= 0.0 {
                return self.bisect_r_max(lo, hi);
            }
            lo = hi;
        }
        f64::INFINITY
    }

    /// The last `r` with a positive margin, between `lo` (margin > 0) and `hi` (<= 0).
    fn bisect_r_max(&self, mut lo: f64, mut hi: f64) -> f64 {
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if self.margin(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// The distorted normalized point of an undistorted one.
    fn distort(&self, x: f64, y: f64) -> Vector2<f64> {
        let [k1, k2, p1, p2, k3] = self.d;
        let s = x * x + y * y;
        let radial = 1.0 + s * (k1 + s * (k2 + s * k3));
        Vector2::new(
            x * radial + 2.0 * p1 * x * y + p2 * (s + 2.0 * x * x),
            y * radial + p1 * (s + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// The distorted point and `d(xd, yd) / d(x, y)` (a symmetric 2 x 2 matrix).
    fn distort_jacobian(&self, x: f64, y: f64) -> (Vector2<f64>, Matrix2<f64>) {
        let [k1, k2, p1, p2, k3] = self.d;
        let s = x * x + y * y;
        let radial = 1.0 + s * (k1 + s * (k2 + s * k3));
        // d radial / d(r^2).
        let dradial = k1 + s * (2.0 * k2 + s * 3.0 * k3);
        let xy = 2.0 * dradial * x * y + 2.0 * p1 * x + 2.0 * p2 * y;
        let j = Matrix2::new(
            radial + 2.0 * dradial * x * x + 2.0 * p1 * y + 6.0 * p2 * x,
            xy,
            xy,
            radial + 2.0 * dradial * y * y + 6.0 * p1 * y + 2.0 * p2 * x,
        );
        (self.distort(x, y), j)
    }

    /// Distortion coefficients in OpenCV's order `[k1, k2, p1, p2, k3]`.
    pub fn coefficients(&self) -> [f64; 5] {
        self.d
    }

    /// Radial coefficients `[k1, k2, k3]`.
    pub fn radial_coefficients(&self) -> [f64; 3] {
        [self.d[0], self.d[1], self.d[4]]
    }

    /// Tangential coefficients `[p1, p2]`.
    pub fn tangential_coefficients(&self) -> [f64; 2] {
        [self.d[2], self.d[3]]
    }

    /// The validity radius in undistorted normalized coordinates (`sqrt(x^2 + y^2)` with
    /// `x = X / Z`, `y = Y / Z`; see [`RadTan`]): points at or beyond it are not
    /// projectable. Infinite when the model does not fold.
    pub fn r_max(&self) -> f64 {
        self.r_max
    }

    /// The validity radius as an angle from the optical axis, `atan(r_max)` (pi/2 when
    /// the model does not fold).
    pub fn theta_max_rad(&self) -> f64 {
        self.r_max.atan()
    }

    /// The undistorted normalized point `(X / Z, Y / Z)` of a projectable point.
    fn normalized(&self, p: &Vector3<f64>) -> Result<(f64, f64)> {
        check_point(p)?;
        if p.z <= 0.0 {
            return Err(not_projectable(
                p,
                "not in front of the radial-tangential camera (z <= 0)",
            ));
        }
        let (x, y) = (p.x / p.z, p.y / p.z);
        // An overflowed x or y gives r = inf, refused unless the model never folds; the
        // pixel's finiteness is checked after distortion.
        let r = x.hypot(y);
        if r.is_nan() || r >= self.r_max {
            return Err(not_projectable(
                p,
                "outside the radial-tangential model's validity radius (r >= r_max)",
            ));
        }
        Ok((x, y))
    }

    fn pixel_of(&self, p: &Vector3<f64>, d: &Vector2<f64>) -> Result<Vector2<f64>> {
        let px = Vector2::new(self.fx * d.x + self.cx, self.fy * d.y + self.cy);
        if px.iter().all(|c| c.is_finite()) {
            Ok(px)
        } else {
            Err(not_projectable(p, "projects to a non-finite pixel"))
        }
    }

    /// The pixel of a camera-frame point.
    ///
    /// # Errors
    /// [`Error::NonFinite`] on a non-finite point; [`Error::NotProjectable`] when the
    /// point is not in front of the camera (`z <= 0`), lies at or beyond the validity
    /// radius, or projects to a non-finite pixel.
    pub fn project(&self, point: &Vector3<f64>) -> Result<Vector2<f64>> {
        let (x, y) = self.normalized(point)?;
        self.pixel_of(point, &self.distort(x, y))
    }

    /// The unit bearing vector (camera frame) of a pixel: solves `distort(x, y) = (xd, yd)`
    /// by Newton's method with the analytic Jacobian, starting from `(x, y) = (xd, yd)`,
    /// backtracking (halving the step) until the residual decreases and the iterate stays
    /// inside the validity disk, until the step is below 1e-12 (relative to `max(1, r)`).
    ///
    /// # Errors
    /// [`Error::NonFinite`] on a non-finite pixel; [`Error::NotUnprojectable`] when the
    /// iteration does not converge inside the validity radius (the pixel lies outside the
    /// model's image) or meets a singular Jacobian.
    pub fn unproject(&self, px: &Vector2<f64>) -> Result<Vector3<f64>> {
        check_pixel(px)?;
        let target = Vector2::new((px.x - self.cx) / self.fx, (px.y - self.cy) / self.fy);
        let inside = |p: &Vector2<f64>| p.norm() < self.r_max;
        let mut p = target;
        if !inside(&p) {
            // Start on the way in: the distortion maps the disk onto a region around 0.
            p *= 0.5 * self.r_max / p.norm();
        }
        let mut residual = self.distort(p.x, p.y) - target;
        let mut converged = residual.norm() == 0.0;
        for _ in 0..RADTAN_NEWTON_STEPS {
            if converged {
                break;
            }
            let (_, j) = self.distort_jacobian(p.x, p.y);
            let det = j.determinant();
            if !(det.is_finite() && det > 0.0) {
                return Err(not_unprojectable(
                    px,
                    "singular Jacobian in the radial-tangential Newton iteration",
                ));
            }
            let step = Vector2::new(
                (j[(1, 1)] * residual.x - j[(0, 1)] * residual.y) / det,
                (j[(0, 0)] * residual.y - j[(1, 0)] * residual.x) / det,
            );
            let tolerance = RADTAN_TOLERANCE * p.norm().max(1.0);
            let mut t = 1.0;
            let mut accepted = false;
            for _ in 0..RADTAN_BACKTRACK {
                let next = p - step * t;
                if inside(&next) {
                    let r = self.distort(next.x, next.y) - target;
                    // Near convergence rounding may stop the residual from decreasing.
                    if r.norm() < residual.norm() || step.norm() <= tolerance {
                        p = next;
                        residual = r;
                        accepted = true;
                        break;
                    }
                }
                t *= 0.5;
            }
            if !accepted {
                break;
            }
            converged = step.norm() <= tolerance || residual.norm() == 0.0;
        }
        if !converged {
            return Err(not_unprojectable(
                px,
                "Newton iteration did not converge inside the radial-tangential validity radius",
            ));
        }
        let ray = Vector3::new(p.x, p.y, 1.0);
        Ok(ray / ray.norm())
    }

    /// The pixel and its Jacobian `d_pixel_d_point` (2 x 3) at a camera-frame point.
    ///
    /// # Errors
    /// As [`RadTan::project`].
    pub fn project_jacobian(&self, point: &Vector3<f64>) -> Result<(Vector2<f64>, Matrix2x3<f64>)> {
        let (x, y) = self.normalized(point)?;
        let (d, jd) = self.distort_jacobian(x, y);
        let px = self.pixel_of(point, &d)?;
        let iz = 1.0 / point.z;
        // d(x, y) / d(X, Y, Z).
        let dn = Matrix2x3::new(iz, 0.0, -x * iz, 0.0, iz, -y * iz);
        let d = Matrix2::new(self.fx, 0.0, 0.0, self.fy) * jd * dn;
        Ok((px, d))
    }
}
