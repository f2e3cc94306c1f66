//! Camera models: pinhole, Kannala–Brandt fisheye (OpenCV's `cv::fisheye`) and
//! radial-tangential (OpenCV's standard model, ROS `plumb_bob`), with projection,
//! unprojection to unit bearings, projection Jacobians, and undistortion maps.
//!
//! Conventions (DESIGN.md): camera frame x right, y down, z forward (optical axis);
//! pixel `(u, v)` = (column, row) with pixel centres on integer coordinates (OpenCV's
//! convention), so a `width x height` image covers `[-0.5, width - 0.5] x
//! [-0.5, height - 0.5]` and its centre is `((width - 1) / 2, (height - 1) / 2)`.
//! All camera-side quantities are f64; maps are stored as f32 for pixel loops.
//!
//! Model parameters are validated on construction and private afterwards, so every model
//! value is usable: [`Pinhole::new`], [`KannalaBrandt::new`], [`RadTan::new`],
//! [`Camera::new`].

use nalgebra::{Matrix2, Matrix2x3, Matrix3, Rotation3, Vector2, Vector3};

pub mod lens32;

use crate::image::Image;
use crate::{Error, Result};

/// Checks that a focal length (pixels) is positive and finite.
fn check_focal(name: &'static str, f: f64) -> Result<()> {
    if f.is_finite() && f > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            format!("focal length must be positive and finite (pixels), got {f}"),
        ))
    }
}

/// Checks that a principal-point coordinate (pixels) is finite.
fn check_finite(name: &'static str, c: f64) -> Result<()> {
    if c.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            format!("principal point must be finite (pixels), got {c}"),
        ))
    }
}

/// Checks that a camera-frame point is finite.
fn check_point(p: &Vector3<f64>) -> Result<()> {
    match p.iter().position(|c| !c.is_finite()) {
        Some(index) => Err(Error::NonFinite {
            what: "point",
            index,
        }),
        None => Ok(()),
    }
}

/// Checks that a pixel is finite.
fn check_pixel(px: &Vector2<f64>) -> Result<()> {
    match px.iter().position(|c| !c.is_finite()) {
        Some(index) => Err(Error::NonFinite {
            what: "pixel",
            index,
        }),
        None => Ok(()),
    }
}

fn not_projectable(p: &Vector3<f64>, reason: &'static str) -> Error {
    Error::NotProjectable {
        x: p.x,
        y: p.y,
        z: p.z,
        reason,
    }
}

fn not_unprojectable(px: &Vector2<f64>, reason: &'static str) -> Error {
    Error::NotUnprojectable {
        u: px.x,
        v: px.y,
        reason,
    }
}

/// The linear intrinsics matrix `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`.
fn k_of(fx: f64, fy: f64, cx: f64, cy: f64) -> Matrix3<f64> {
    Matrix3::new(fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0)
}

/// Its inverse, in closed form.
fn k_inv_of(fx: f64, fy: f64, cx: f64, cy: f64) -> Matrix3<f64> {
    Matrix3::new(
        1.0 / fx,
        0.0,
        -cx / fx,
        0.0,
        1.0 / fy,
        -cy / fy,
        0.0,
        0.0,
        1.0,
    )
}

/// The focal length (pixels) of a pinhole camera `width_px` wide whose horizontal field
/// of view, edge to edge of the image, is `hfov_rad`: `fx = (width / 2) / tan(hfov / 2)`.
///
/// # Errors
/// [`Error::InvalidArgument`] unless `width_px > 0` and `0 < hfov_rad < pi` (a pinhole
/// image cannot reach 180 degrees).
pub fn focal_for_hfov(width_px: usize, hfov_rad: f64) -> Result<f64> {
    if width_px == 0 {
        return Err(Error::invalid("width_px", "image width must be positive"));
    }
    if !(hfov_rad > 0.0 && hfov_rad < std::f64::consts::PI) {
        return Err(Error::invalid(
            "hfov_rad",
            format!("a pinhole horizontal field of view must lie in (0, pi) rad, got {hfov_rad}"),
        ));
    }
    Ok(0.5 * width_px as f64 / (0.5 * hfov_rad).tan())
}

/// The ideal pinhole camera: pixel = `(fx x / z + cx, fy y / z + cy)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole {
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
}

impl Pinhole {
    /// A pinhole with focal lengths `fx, fy` and principal point `(cx, cy)`, all in pixels.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] unless the focal lengths are positive and finite and the
    /// principal point is finite.
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64) -> Result<Self> {
        check_focal("fx", fx)?;
        check_focal("fy", fy)?;
        check_finite("cx", cx)?;
        check_finite("cy", cy)?;
        Ok(Self { fx, fy, cx, cy })
    }

    /// The square-pixel pinhole of a `width x height` image with horizontal field of view
    /// `hfov_rad` and the principal point at the image centre `((w - 1)/2, (h - 1)/2)`.
    ///
    /// # Errors
    /// As [`focal_for_hfov`], and [`Error::InvalidArgument`] on a zero height.
    pub fn from_hfov(width: usize, height: usize, hfov_rad: f64) -> Result<Self> {
        if height == 0 {
            return Err(Error::invalid("height", "image height must be positive"));
        }
        let f = focal_for_hfov(width, hfov_rad)?;
        Self::new(
            f,
            f,
            0.5 * (width as f64 - 1.0),
            0.5 * (height as f64 - 1.0),
        )
    }

    /// Horizontal focal length (pixels).
    pub fn fx(&self) -> f64 {
        self.fx
    }

    /// Vertical focal length (pixels).
    pub fn fy(&self) -> f64 {
        self.fy
    }

    /// Principal point column (pixels).
    pub fn cx(&self) -> f64 {
        self.cx
    }

    /// Principal point row (pixels).
    pub fn cy(&self) -> f64 {
        self.cy
    }

    /// The intrinsics matrix `K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`, so that
    /// `pixel ~ K * point` in homogeneous coordinates, and the rotation-only warp is
    /// `pixel' ~ K R K^-1 pixel`.
    pub fn k_matrix(&self) -> Matrix3<f64> {
        k_of(self.fx, self.fy, self.cx, self.cy)
    }

    /// `K^-1` in closed form (see [`Pinhole::k_matrix`]).
    pub fn k_inv_matrix(&self) -> Matrix3<f64> {
        k_inv_of(self.fx, self.fy, self.cx, self.cy)
    }

    /// The pixel of a camera-frame point.
    ///
    /// # Errors
    /// [`Error::NonFinite`] on a non-finite point, [`Error::NotProjectable`] when the point
    /// is not in front of the camera (`z <= 0`) or projects to a non-finite pixel.
    pub fn project(&self, point: &Vector3<f64>) -> Result<Vector2<f64>> {
        check_point(point)?;
        if point.z <= 0.0 {
            return Err(not_projectable(
                point,
                "not in front of the pinhole camera (z <= 0)",
            ));
        }
        let px = Vector2::new(
            self.fx * point.x / point.z + self.cx,
            self.fy * point.y / point.z + self.cy,
        );
        if px.iter().all(|c| c.is_finite()) {
            Ok(px)
        } else {
            Err(not_projectable(point, "projects to a non-finite pixel"))
        }
    }

    /// The unit bearing vector (camera frame) of a pixel; never fails on a finite pixel.
    ///
    /// # Errors
    /// [`Error::NonFinite`] on a non-finite pixel.
    pub fn unproject(&self, px: &Vector2<f64>) -> Result<Vector3<f64>> {
        check_pixel(px)?;
        let ray = Vector3::new((px.x - self.cx) / self.fx, (px.y - self.cy) / self.fy, 1.0);
        Ok(ray / ray.norm())
    }

    /// The pixel and its Jacobian `d_pixel_d_point` (2 x 3) at a camera-frame point.
    ///
    /// # Errors
    /// As [`Pinhole::project`].
    pub fn project_jacobian(&self, point: &Vector3<f64>) -> Result<(Vector2<f64>, Matrix2x3<f64>)> {
        let px = self.project(point)?;
        let iz = 1.0 / point.z;
        let d = Matrix2x3::new(
            self.fx * iz,
            0.0,
            -self.fx * point.x * iz * iz,
            0.0,
            self.fy * iz,
            -self.fy * point.y * iz * iz,
        );
        Ok((px, d))
    }
}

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
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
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
        check_focal("fx", fx)?;
        check_focal("fy", fy)?;
        check_finite("cx", cx)?;
        check_finite("cy", cy)?;
        if let Some(i) = k.iter().position(|c| !c.is_finite()) {
            return Err(Error::invalid(
                "k",
                format!("distortion coefficient k{} is not finite: {}", i + 1, k[i]),
            ));
        }
        let mut model = Self {
            fx,
            fy,
            cx,
            cy,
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

    /// Horizontal focal length (pixels).
    pub fn fx(&self) -> f64 {
        self.fx
    }

    /// Vertical focal length (pixels).
    pub fn fy(&self) -> f64 {
        self.fy
    }

    /// Principal point column (pixels).
    pub fn cx(&self) -> f64 {
        self.cx
    }

    /// Principal point row (pixels).
    pub fn cy(&self) -> f64 {
        self.cy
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

    /// The linear part `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`, which maps distorted
    /// normalized coordinates `(xd, yd, 1)` to pixels (not camera rays to pixels).
    pub fn k_matrix(&self) -> Matrix3<f64> {
        k_of(self.fx, self.fy, self.cx, self.cy)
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
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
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
        check_focal("fx", fx)?;
        check_focal("fy", fy)?;
        check_finite("cx", cx)?;
        check_finite("cy", cy)?;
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
            fx,
            fy,
            cx,
            cy,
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

    /// Horizontal focal length (pixels).
    pub fn fx(&self) -> f64 {
        self.fx
    }

    /// Vertical focal length (pixels).
    pub fn fy(&self) -> f64 {
        self.fy
    }

    /// Principal point column (pixels).
    pub fn cx(&self) -> f64 {
        self.cx
    }

    /// Principal point row (pixels).
    pub fn cy(&self) -> f64 {
        self.cy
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

    /// The linear part `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`, which maps distorted
    /// normalized coordinates `(xd, yd, 1)` to pixels (not camera rays to pixels).
    pub fn k_matrix(&self) -> Matrix3<f64> {
        k_of(self.fx, self.fy, self.cx, self.cy)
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

/// One of the supported camera models.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraModel {
    /// An ideal pinhole.
    Pinhole(Pinhole),
    /// A Kannala–Brandt fisheye.
    KannalaBrandt(KannalaBrandt),
    /// OpenCV's radial-tangential model (ROS `plumb_bob`, EuRoC `radial-tangential`).
    RadTan(RadTan),
}

impl From<Pinhole> for CameraModel {
    fn from(p: Pinhole) -> Self {
        CameraModel::Pinhole(p)
    }
}

impl From<KannalaBrandt> for CameraModel {
    fn from(k: KannalaBrandt) -> Self {
        CameraModel::KannalaBrandt(k)
    }
}

impl From<RadTan> for CameraModel {
    fn from(m: RadTan) -> Self {
        CameraModel::RadTan(m)
    }
}

impl CameraModel {
    /// The same lens seen through an image box-downsampled by `factor` (as
    /// `Image::downsample_box` does): `x1 = (x0 - (factor - 1) / 2) / factor`, so focal
    /// lengths and principal point scale by `1 / factor` and the distortion is unchanged.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when `factor` is 0.
    pub fn box_downsampled(&self, factor: usize) -> Result<CameraModel> {
        if factor == 0 {
            return Err(Error::invalid("factor", "downsampling factor must be >= 1"));
        }
        let s = 1.0 / factor as f64;
        let off = (factor as f64 - 1.0) / 2.0;
        let k = self.k_matrix();
        let (fx, fy, cx, cy) = (
            k[(0, 0)] * s,
            k[(1, 1)] * s,
            (k[(0, 2)] - off) * s,
            (k[(1, 2)] - off) * s,
        );
        Ok(match self {
            CameraModel::Pinhole(_) => CameraModel::Pinhole(Pinhole::new(fx, fy, cx, cy)?),
            CameraModel::KannalaBrandt(m) => {
                CameraModel::KannalaBrandt(KannalaBrandt::new(fx, fy, cx, cy, m.k())?)
            }
            CameraModel::RadTan(m) => {
                CameraModel::RadTan(RadTan::new(fx, fy, cx, cy, m.coefficients())?)
            }
        })
    }

    /// The pixel of a camera-frame point (see [`Pinhole::project`],
    /// [`KannalaBrandt::project`], [`RadTan::project`]).
    ///
    /// # Errors
    /// When the point is non-finite or not projectable by the model.
    pub fn project(&self, point: &Vector3<f64>) -> Result<Vector2<f64>> {
        match self {
            CameraModel::Pinhole(m) => m.project(point),
            CameraModel::KannalaBrandt(m) => m.project(point),
            CameraModel::RadTan(m) => m.project(point),
        }
    }

    /// The unit bearing vector of a pixel (see [`Pinhole::unproject`],
    /// [`KannalaBrandt::unproject`], [`RadTan::unproject`]).
    ///
    /// # Errors
    /// When the pixel is non-finite or not unprojectable by the model.
    pub fn unproject(&self, px: &Vector2<f64>) -> Result<Vector3<f64>> {
        match self {
            CameraModel::Pinhole(m) => m.unproject(px),
            CameraModel::KannalaBrandt(m) => m.unproject(px),
            CameraModel::RadTan(m) => m.unproject(px),
        }
    }

    /// The pixel and `d_pixel_d_point` (2 x 3) at a camera-frame point.
    ///
    /// # Errors
    /// As [`CameraModel::project`].
    pub fn project_jacobian(&self, point: &Vector3<f64>) -> Result<(Vector2<f64>, Matrix2x3<f64>)> {
        match self {
            CameraModel::Pinhole(m) => m.project_jacobian(point),
            CameraModel::KannalaBrandt(m) => m.project_jacobian(point),
            CameraModel::RadTan(m) => m.project_jacobian(point),
        }
    }

    /// The linear intrinsics `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]` of any model (for a
    /// fisheye or radial-tangential model it maps distorted normalized coordinates, not
    /// rays, to pixels).
    pub fn k_matrix(&self) -> Matrix3<f64> {
        match self {
            CameraModel::Pinhole(m) => m.k_matrix(),
            CameraModel::KannalaBrandt(m) => m.k_matrix(),
            CameraModel::RadTan(m) => m.k_matrix(),
        }
    }

    /// `Some(K)` for a pinhole, for which the rotation-only warp is
    /// `pixel' ~ K R K^-1 pixel`; `None` for a distorted model (fisheye or
    /// radial-tangential, even with all coefficients zero), where no such matrix exists.
    pub fn pinhole_k(&self) -> Option<Matrix3<f64>> {
        self.as_pinhole().map(Pinhole::k_matrix)
    }

    /// The pinhole model, if this is one.
    pub fn as_pinhole(&self) -> Option<&Pinhole> {
        match self {
            CameraModel::Pinhole(m) => Some(m),
            CameraModel::KannalaBrandt(_) | CameraModel::RadTan(_) => None,
        }
    }
}

/// A camera: an image size (pixels) and a model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    width: usize,
    height: usize,
    model: CameraModel,
}

impl Camera {
    /// A `width x height` camera with the given model.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a zero width or height.
    pub fn new(width: usize, height: usize, model: impl Into<CameraModel>) -> Result<Self> {
        if width == 0 {
            return Err(Error::invalid("width", "image width must be positive"));
        }
        if height == 0 {
            return Err(Error::invalid("height", "image height must be positive"));
        }
        Ok(Self {
            width,
            height,
            model: model.into(),
        })
    }

    /// A square-pixel pinhole camera of the given size and horizontal field of view,
    /// centred (see [`Pinhole::from_hfov`]): the usual undistortion target.
    ///
    /// # Errors
    /// As [`Pinhole::from_hfov`].
    pub fn pinhole_with_hfov(width: usize, height: usize, hfov_rad: f64) -> Result<Self> {
        Self::new(width, height, Pinhole::from_hfov(width, height, hfov_rad)?)
    }

    /// Image width (pixels).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height (pixels).
    pub fn height(&self) -> usize {
        self.height
    }

    /// The camera model.
    pub fn model(&self) -> &CameraModel {
        &self.model
    }

    /// Whether a pixel lies in the image, `[-0.5, width - 0.5) x [-0.5, height - 0.5)`.
    pub fn contains(&self, px: &Vector2<f64>) -> bool {
        px.x >= -0.5
            && px.x < self.width as f64 - 0.5
            && px.y >= -0.5
            && px.y < self.height as f64 - 0.5
    }

    /// The pixel of a camera-frame point; it may lie outside the image (check with
    /// [`Camera::contains`]).
    ///
    /// # Errors
    /// As [`CameraModel::project`].
    pub fn project(&self, point: &Vector3<f64>) -> Result<Vector2<f64>> {
        self.model.project(point)
    }

    /// The unit bearing vector of a pixel.
    ///
    /// # Errors
    /// As [`CameraModel::unproject`].
    pub fn unproject(&self, px: &Vector2<f64>) -> Result<Vector3<f64>> {
        self.model.unproject(px)
    }

    /// The pixel and `d_pixel_d_point` (2 x 3) at a camera-frame point.
    ///
    /// # Errors
    /// As [`CameraModel::project`].
    pub fn project_jacobian(&self, point: &Vector3<f64>) -> Result<(Vector2<f64>, Matrix2x3<f64>)> {
        self.model.project_jacobian(point)
    }

    /// The horizontal field of view (radians) along the principal row, from the left edge
    /// of the image (`u = -0.5`) to the right edge (`u = width - 0.5`).
    ///
    /// # Errors
    /// [`Error::NotUnprojectable`] when an edge lies outside the model's image (a fisheye
    /// whose image circle is narrower than the sensor).
    pub fn horizontal_fov_rad(&self) -> Result<f64> {
        let cy = self.model.k_matrix()[(1, 2)];
        let left = self.unproject(&Vector2::new(-0.5, cy))?;
        let right = self.unproject(&Vector2::new(self.width as f64 - 0.5, cy))?;
        Ok(right.x.atan2(right.z) - left.x.atan2(left.z))
    }
}

/// Distance (pixels) outside the source border that [`UndistortMap::apply`] treats as
/// rounding.
const BORDER_SLACK_PX: f32 = 1e-3;

/// A per-pixel lookup table for resampling a source image into a target camera, like
/// OpenCV's `initUndistortRectifyMap`: entry `y * width + x` holds the source pixel
/// `[u, v]` (f32) seen by target pixel `(x, y)`, or `[NaN, NaN]` where the target ray has
/// no source pixel (not unprojectable in the target, or not projectable in the source).
/// Source pixels outside the source image are kept; the sampler decides about borders.
#[derive(Debug, Clone)]
pub struct UndistortMap {
    width: usize,
    height: usize,
    source_width: usize,
    source_height: usize,
    map: Vec<[f32; 2]>,
    /// The `u` and the `v` of every entry, as two planes (vectorized lookups).
    planes: (Vec<f32>, Vec<f32>),
    /// The bilinear taps of every entry in the source image, built by the first
    /// [`UndistortMap::apply_into`] (the map is fixed, so each frame only interpolates).
    taps: std::sync::OnceLock<SourceTaps>,
}

/// Equal when the tables are (the tap cache is a function of them).
impl PartialEq for UndistortMap {
    fn eq(&self, other: &Self) -> bool {
        (
            self.width,
            self.height,
            self.source_width,
            self.source_height,
        ) == (
            other.width,
            other.height,
            other.source_width,
            other.source_height,
        ) && self.map == other.map
    }
}

/// [`UndistortMap`]'s tap cache, one entry per target pixel in planes (so that
/// [`crate::gather::bilinear_taps`] and the interpolation run 8 lanes wide): the top-left
/// source pixel `idx = ys * w + xs`, the bilinear fractions `fx`, `fy` as
/// [`Image::sample_bilinear`] computes them (same cell choice on the last row and column,
/// same operation order, so the same values bit for bit), and `ok` all ones where the
/// entry samples the source (0 where it samples nothing: `idx`, `xs`, `ys` are then 0).
#[derive(Debug, Clone, Default)]
struct SourceTaps {
    idx: Vec<u32>,
    xs: Vec<u32>,
    ys: Vec<u32>,
    ok: Vec<u32>,
    fx: Vec<f32>,
    fy: Vec<f32>,
}

/// The interpolation of [`UndistortMap::apply_into`] for a source at least 2 x 2
/// pixels: taps gathered per block of [`UNDISTORT_BLOCK`] outputs, then
/// `lerp(lerp(p00, p10, fx), lerp(p01, p11, fx), fy)` (the order of
/// [`Image::sample_bilinear`]) or `fill`, in a `pulp` dispatch so that it vectorizes.
struct UndistortOp<'a> {
    taps: &'a SourceTaps,
    /// The source's grey levels as bits.
    source: &'a [u32],
    source_width: usize,
    fill: f32,
    out: &'a mut [f32],
}

/// Outputs per block of [`UndistortOp`] (its tap arrays stay on the stack).
const UNDISTORT_BLOCK: usize = 64;

impl pulp::WithSimd for UndistortOp<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let Self {
            taps,
            source,
            source_width: w,
            fill,
            out,
        } = self;
        #[cfg(target_arch = "x86_64")]
        let v3 = pulp::x86::V3::try_new();
        let mut t = [[0u32; UNDISTORT_BLOCK]; 4];
        let lerp = |a: f32, b: f32, t: f32| a + t * (b - a);
        for (b, o) in out.chunks_mut(UNDISTORT_BLOCK).enumerate() {
            let r = b * UNDISTORT_BLOCK..b * UNDISTORT_BLOCK + o.len();
            let (Some(idx), Some(xs), Some(ys), Some(ok), Some(fx), Some(fy)) = (
                taps.idx.get(r.clone()),
                taps.xs.get(r.clone()),
                taps.ys.get(r.clone()),
                taps.ok.get(r.clone()),
                taps.fx.get(r.clone()),
                taps.fy.get(r),
            ) else {
                return;
            };
            let n = o.len();
            let [t00, t10, t01, t11] = &mut t;
            let dst = [&mut t00[..n], &mut t10[..n], &mut t01[..n], &mut t11[..n]];
            #[cfg(target_arch = "x86_64")]
            match v3 {
                Some(v3) => crate::gather::bilinear_taps(
                    v3,
                    source,
                    w,
                    crate::gather::TapIndices { idx, xs, ys, ok },
                    dst,
                ),
                None => crate::gather::bilinear_taps_scalar(source, w, idx, dst),
            }
            #[cfg(not(target_arch = "x86_64"))]
            {
                let _ = (xs, ys);
                crate::gather::bilinear_taps_scalar(source, w, idx, dst);
            }
            let [t00, t10, t01, t11] = &t;
            let p = t00.iter().zip(t10).zip(t01.iter().zip(t11));
            let w = fx.iter().zip(fy).zip(ok);
            for (o, (((&p00, &p10), (&p01, &p11)), ((&fx, &fy), &ok))) in o.iter_mut().zip(p.zip(w))
            {
                let f = f32::from_bits;
                let top = lerp(f(p00), f(p10), fx);
                let bottom = lerp(f(p01), f(p11), fx);
                let v = lerp(top, bottom, fy);
                *o = if ok != 0 { v } else { fill };
            }
        }
    }
}

impl UndistortMap {
    /// The map from `target` pixels to `source` pixels.
    ///
    /// For each target pixel: unproject it in `target` to a ray, rotate it into the source
    /// frame by `target_from_source^T` (identity when `None`; `target_from_source` takes
    /// source-frame directions to target-frame directions, OpenCV's rectification `R`),
    /// and project it with `source`. Any model is allowed on either side; the usual target
    /// is a pinhole ([`Camera::pinhole_with_hfov`]).
    ///
    /// # Errors
    /// [`Error::NonFinite`] when the rotation has a non-finite entry;
    /// [`Error::InvalidArgument`] when the target has more pixels than memory can index.
    pub fn new(
        source: &Camera,
        target: &Camera,
        target_from_source: Option<&Rotation3<f64>>,
    ) -> Result<Self> {
        let source_from_target = match target_from_source {
            Some(r) => {
                if let Some(index) = r.matrix().iter().position(|c| !c.is_finite()) {
                    return Err(Error::NonFinite {
                        what: "target_from_source",
                        index,
                    });
                }
                Some(r.inverse())
            }
            None => None,
        };
        let (width, height) = (target.width(), target.height());
        let n = width
            .checked_mul(height)
            .ok_or_else(|| Error::invalid("target", "image size overflows usize"))?;
        let mut map = Vec::with_capacity(n);
        for y in 0..height {
            for x in 0..width {
                let px = Vector2::new(x as f64, y as f64);
                let source_px = target.unproject(&px).and_then(|ray| {
                    let ray = match &source_from_target {
                        Some(r) => r * ray,
                        None => ray,
                    };
                    source.project(&ray)
                });
                map.push(match source_px {
                    Ok(s) => [s.x as f32, s.y as f32],
                    Err(_) => [f32::NAN, f32::NAN],
                });
            }
        }
        let planes = map.iter().map(|&[u, v]| (u, v)).unzip();
        Ok(Self {
            width,
            height,
            source_width: source.width(),
            source_height: source.height(),
            map,
            planes,
            taps: std::sync::OnceLock::new(),
        })
    }

    /// Target image width (pixels).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Target image height (pixels).
    pub fn height(&self) -> usize {
        self.height
    }

    /// The size `(width, height)` of the source camera the map reads from.
    pub fn source_dimensions(&self) -> (usize, usize) {
        (self.source_width, self.source_height)
    }

    /// The entries, row-major (`y * width + x`).
    pub fn map(&self) -> &[[f32; 2]] {
        &self.map
    }

    /// The entries as two row-major planes, `(all u, all v)`: the same values as
    /// [`UndistortMap::map`] in the layout of vectorized lookups (eight neighbouring
    /// entries of one coordinate in one vector).
    pub fn planes(&self) -> (&[f32], &[f32]) {
        (&self.planes.0, &self.planes.1)
    }

    /// The source pixel of target pixel `(x, y)`, or `None` outside the target or where
    /// the ray has no source pixel.
    pub fn get(&self, x: usize, y: usize) -> Option<[f32; 2]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        self.map
            .get(y * self.width + x)
            .copied()
            .filter(|[u, v]| u.is_finite() && v.is_finite())
    }

    /// The number of entries that have a source pixel (not NaN).
    pub fn valid_count(&self) -> usize {
        self.map
            .iter()
            .filter(|[u, v]| u.is_finite() && v.is_finite())
            .count()
    }

    /// Resamples a source image into the target camera: pixel `(x, y)` of the result is the
    /// bilinear sample ([`Image::sample_bilinear`]) of `source` at the map entry, or `fill`
    /// where the entry is NaN or falls outside `[0, w - 1] x [0, h - 1]` of the source
    /// (entries within 1e-3 px outside that border are f32 rounding and are clamped onto it).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] when `source` is not the size of the source camera the
    /// map was built for.
    pub fn apply(&self, source: &Image<f32>, fill: f32) -> Result<Image<f32>> {
        let mut out = Image::new(self.width, self.height, fill)?;
        self.apply_into(source, fill, &mut out)?;
        Ok(out)
    }

    /// [`UndistortMap::apply`] into a caller-provided `width x height` image; allocates
    /// nothing.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] when `source` is not the size of the map's source
    /// camera or `out` is not the size of its target.
    pub fn apply_into(&self, source: &Image<f32>, fill: f32, out: &mut Image<f32>) -> Result<()> {
        let check = |what, expected, got| {
            if expected == got {
                Ok(())
            } else {
                Err(Error::DimensionMismatch {
                    what,
                    expected,
                    got,
                })
            }
        };
        check("source image width", self.source_width, source.width())?;
        check("source image height", self.source_height, source.height())?;
        check("output image width", self.width, out.width())?;
        check("output image height", self.height, out.height())?;
        let (sw, sh) = (self.source_width, self.source_height);
        let taps = self.taps.get_or_init(|| self.source_taps());
        let d = source.as_slice();
        if sw >= 2 && sh >= 2 {
            pulp::Arch::new().dispatch(UndistortOp {
                taps,
                source: pulp::bytemuck::cast_slice(d),
                source_width: sw,
                fill,
                out: out.as_mut_slice(),
            });
            return Ok(());
        }
        // A 1-pixel-wide or -high source: as `Image::sample_bilinear` (a degenerate tap
        // step of 0 along the missing axis).
        let (dx, dy) = (usize::from(sw > 1), if sh > 1 { sw } else { 0 });
        let Some(max) = d.len().checked_sub(dx + dy + 1) else {
            out.as_mut_slice().fill(fill);
            return Ok(());
        };
        let lerp = |a: f32, b: f32, t: f32| a + t * (b - a);
        let entries = taps
            .idx
            .iter()
            .zip(&taps.ok)
            .zip(taps.fx.iter().zip(&taps.fy));
        for (o, ((&i00, &ok), (&fx, &fy))) in out.as_mut_slice().iter_mut().zip(entries) {
            *o = if ok == 0 {
                fill
            } else {
                let i = (i00 as usize).min(max);
                let s = &d[i..=i + dx + dy];
                let top = lerp(s[0], s[dx], fx);
                let bottom = lerp(s[dy], s[dy + dx], fx);
                lerp(top, bottom, fy)
            };
        }
        Ok(())
    }

    /// The tap cache: for each entry, the cell and fractions of
    /// [`Image::sample_bilinear`] at the entry, entries up to `BORDER_SLACK_PX` outside
    /// the border clamped onto it (they are f32 rounding: an identity map's last column
    /// is 639.00006, not 639); `u32::MAX` where the entry is NaN or outside the source.
    fn source_taps(&self) -> SourceTaps {
        let (sw, sh) = (self.source_width, self.source_height);
        let (max_u, max_v) = (sw.saturating_sub(1) as f32, sh.saturating_sub(1) as f32);
        let clamp = |c: f32, max: f32| {
            if (-BORDER_SLACK_PX..=max + BORDER_SLACK_PX).contains(&c) {
                c.clamp(0.0, max)
            } else {
                c
            }
        };
        let mut t = SourceTaps::default();
        for &[u, v] in &self.map {
            let (x, y) = (clamp(u, max_u), clamp(v, max_v));
            let x0 = (x as usize).min(sw.saturating_sub(2));
            let y0 = (y as usize).min(sh.saturating_sub(2));
            // Written so that NaN fails the test.
            let inside = x >= 0.0 && x <= max_u && y >= 0.0 && y <= max_v;
            let entry = match (inside, u32::try_from(y0 * sw + x0)) {
                (true, Ok(i00)) if i00 != u32::MAX => {
                    Some((i00, x0, y0, x - x0 as f32, y - y0 as f32))
                }
                _ => None,
            };
            let (i00, x0, y0, fx, fy, ok) = match entry {
                // `x0 <= i00` and `y0 <= i00` when the sample is valid, so both fit u32.
                Some((i00, x0, y0, fx, fy)) => (i00, x0 as u32, y0 as u32, fx, fy, u32::MAX),
                None => (0, 0, 0, 0.0, 0.0, 0),
            };
            t.idx.push(i00);
            t.xs.push(x0);
            t.ys.push(y0);
            t.ok.push(ok);
            t.fx.push(fx);
            t.fy.push(fy);
        }
        t
    }
}
