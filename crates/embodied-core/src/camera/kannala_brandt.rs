//! The Kannala–Brandt (equidistant) fisheye, as OpenCV's `cv::fisheye` defines it.

use nalgebra::{Matrix2x3, Vector2, Vector3};

use super::{Intrinsics, check_pixel, check_point, not_projectable, not_unprojectable};
use crate::{Error, Result};

/// The Kannala–Brandt (equidistant) fisheye model, as OpenCV's `cv::fisheye` and ROS's
/// `equidistant` distortion model define it, extended to points behind the image plane.
///
/// For a point `(x, y, z)`: `r = sqrt(x^2 + y^2)`, `theta = atan2(r, z)` (the angle from
/// the optical axis, up to pi), `theta_d = theta (1 + k1 theta^2 + k2 theta^4 +
/// k3 theta^6 + k4 theta^8)`, distorted normalized point `(theta_d / r) (x, y)`, pixel
/// `(fx xd + cx, fy yd + cy)`. The model is used only on its monotonic range
/// `0 <= theta < theta_max` where `d theta_d / d theta > 0`
/// ([`KannalaBrandt::theta_max_rad`]), where it is one-to-one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KannalaBrandt {
    pub(super) intrinsics: Intrinsics,
    k: [f64; 4],
    theta_max: f64,
    theta_d_max: f64,
}

/// Samples for the search of the first zero of `d theta_d / d theta` on `(0, pi]`.
const MONOTONIC_SAMPLES: usize = 4096;

impl KannalaBrandt {
    /// A fisheye with focal lengths `fx, fy`, principal point `(cx, cy)` (pixels) and
    /// distortion coefficients `k = [k1, k2, k3, k4]`.
    ///
    /// Finds the monotonic range `theta_max` (the first zero of `d theta_d / d theta` on
    /// `(0, pi]`, found on a 4096-step grid and refined by bisection; pi if none).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] unless the focal lengths are positive and finite and the
    /// principal point and coefficients are finite.
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64, k: [f64; 4]) -> Result<Self> {
        let intrinsics = Intrinsics::new(fx, fy, cx, cy)?;
        if let Some(i) = k.iter().position(|c| !c.is_finite()) {
            return Err(Error::invalid(
                "k",
                format!("distortion coefficient k{} is not finite: {}", i + 1, k[i]),
            ));
        }
        let mut model = Self {
            intrinsics,
            k,
            theta_max: std::f64::consts::PI,
            theta_d_max: 0.0,
        };
        model.theta_max = model.find_theta_max();
        model.theta_d_max = model.distort(model.theta_max);
        Ok(model)
    }

    fn find_theta_max(&self) -> f64 {
        let pi = std::f64::consts::PI;
        let step = pi / MONOTONIC_SAMPLES as f64;
        let mut lo = 0.0;
        for i in 1..=MONOTONIC_SAMPLES {
            let hi = step * i as f64;
            if self.distort_derivative(hi) <= 0.0 {
                let mut hi = hi;
                for _ in 0..80 {
                    let mid = 0.5 * (lo + hi);
                    if self.distort_derivative(mid) > 0.0 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                return lo;
            }
            lo = hi;
        }
        pi
    }

    /// `theta_d / theta = 1 + k1 t^2 + k2 t^4 + k3 t^6 + k4 t^8`.
    fn distort_ratio(&self, theta: f64) -> f64 {
        let t2 = theta * theta;
        let [k1, k2, k3, k4] = self.k;
        1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))
    }

    /// `theta_d(theta)`.
    fn distort(&self, theta: f64) -> f64 {
        theta * self.distort_ratio(theta)
    }

    /// `d theta_d / d theta = 1 + 3 k1 t^2 + 5 k2 t^4 + 7 k3 t^6 + 9 k4 t^8`.
    fn distort_derivative(&self, theta: f64) -> f64 {
        let t2 = theta * theta;
        let [k1, k2, k3, k4] = self.k;
        1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)))
    }

    /// Distortion coefficients `[k1, k2, k3, k4]`.
    pub fn k(&self) -> [f64; 4] {
        self.k
    }

    /// The end of the monotonic range (radians from the optical axis, at most pi): points
    /// at `theta >= theta_max` are not projectable.
    pub fn theta_max_rad(&self) -> f64 {
        self.theta_max
    }

    /// `theta_d(theta_max)`: the radius (in normalized distorted coordinates) of the
    /// model's image; pixels at or beyond it are not unprojectable.
    pub fn theta_d_max(&self) -> f64 {
        self.theta_d_max
    }

    /// `r`, `theta`, `s = theta_d / r` and whether the small-`r` limit was used, for a finite
    /// point, or the reason it is not projectable.
    fn radial(&self, p: &Vector3<f64>) -> Result<(f64, f64, f64, bool)> {
        check_point(p)?;
        let r = p.x.hypot(p.y);
        if r == 0.0 && p.z <= 0.0 {
            return Err(not_projectable(
                p,
                "on or behind the optical axis (theta = pi or the camera centre)",
            ));
        }
        let theta = r.atan2(p.z);
        if theta >= self.theta_max {
            return Err(not_projectable(
                p,
                "outside the fisheye model's monotonic range (theta >= theta_max)",
            ));
        }
        // theta / r, with its limit 1/z near the axis (relative error (r/z)^2 / 3 < 4e-17).
        let small = p.z > 0.0 && r < 1e-8 * p.z;
        let theta_over_r = if small { 1.0 / p.z } else { theta / r };
        let s = self.distort_ratio(theta) * theta_over_r;
        Ok((r, theta, s, small))
    }

    /// The pixel of a camera-frame point.
    ///
    /// # Errors
    /// [`Error::NonFinite`] on a non-finite point; [`Error::NotProjectable`] at the camera
    /// centre, straight behind it, or at `theta >= theta_max`.
    pub fn project(&self, point: &Vector3<f64>) -> Result<Vector2<f64>> {
        let (_, _, s, _) = self.radial(point)?;
        Ok(Vector2::new(
            self.fx * s * point.x + self.cx,
            self.fy * s * point.y + self.cy,
        ))
    }

    /// The unit bearing vector (camera frame) of a pixel: solves
    /// `theta_d(theta) = |(xd, yd)|` by Newton's method safeguarded by bisection on
    /// `[0, theta_max]`.
    ///
    /// # Errors
    /// [`Error::NonFinite`] on a non-finite pixel; [`Error::NotUnprojectable`] when the
    /// pixel lies on or outside the model's image (`theta_d >= theta_d_max`) or the
    /// iteration does not converge in 100 steps.
    pub fn unproject(&self, px: &Vector2<f64>) -> Result<Vector3<f64>> {
        check_pixel(px)?;
        let xd = (px.x - self.cx) / self.fx;
        let yd = (px.y - self.cy) / self.fy;
        let theta_d = xd.hypot(yd);
        if theta_d == 0.0 {
            return Ok(Vector3::z());
        }
        if theta_d >= self.theta_d_max {
            return Err(not_unprojectable(
                px,
                "outside the image of the fisheye model's monotonic range",
            ));
        }
        let (mut lo, mut hi) = (0.0, self.theta_max);
        let mut theta = theta_d.min(0.5 * hi);
        let mut converged = false;
        for _ in 0..100 {
            let f = self.distort(theta) - theta_d;
            if f == 0.0 {
                converged = true;
                break;
            }
            if f > 0.0 {
                hi = theta;
            } else {
                lo = theta;
            }
            let mut next = theta - f / self.distort_derivative(theta);
            if !(next > lo && next < hi) {
                next = 0.5 * (lo + hi);
            }
            let done = (next - theta).abs() <= 4.0 * f64::EPSILON * theta.max(1e-300);
            theta = next;
            if done || hi - lo <= 4.0 * f64::EPSILON * hi {
                converged = true;
                break;
            }
        }
        if !converged {
            return Err(not_unprojectable(
                px,
                "Newton iteration on theta_d did not converge",
            ));
        }
        let (st, ct) = theta.sin_cos();
        let scale = st / theta_d;
        Ok(Vector3::new(xd * scale, yd * scale, ct))
    }

    /// The pixel and its Jacobian `d_pixel_d_point` (2 x 3) at a camera-frame point.
    ///
    /// # Errors
    /// As [`KannalaBrandt::project`].
    pub fn project_jacobian(&self, point: &Vector3<f64>) -> Result<(Vector2<f64>, Matrix2x3<f64>)> {
        let (r, theta, s, small) = self.radial(point)?;
        let (x, y, z) = (point.x, point.y, point.z);
        let px = Vector2::new(self.fx * s * x + self.cx, self.fy * s * y + self.cy);
        let rho2 = r * r + z * z;
        let dtd = self.distort_derivative(theta);
        // ds/dz = theta_d'(theta) dtheta/dz / r = -theta_d' / rho^2.
        let ds_dz = -dtd / rho2;
        // (ds/dr) / r, where ds/dr = (theta_d' z r / rho^2 - theta_d) / r^2; O(1) as r -> 0
        // and multiplied by x^2, xy, y^2 = O(r^2), so it vanishes in the small-r limit.
        let q = if small {
            0.0
        } else {
            (dtd * z * r / rho2 - self.distort(theta)) / (r * r * r)
        };
        let d = Matrix2x3::new(
            self.fx * (s + x * x * q),
            self.fx * x * y * q,
            self.fx * x * ds_dz,
            self.fy * x * y * q,
            self.fy * (s + y * y * q),
            self.fy * y * ds_dz,
        );
        Ok((px, d))
    }
}
