//! The ideal pinhole camera and the focal length for a field of view.

use nalgebra::{Matrix2x3, Vector2, Vector3};

use super::{Intrinsics, check_pixel, check_point, not_projectable};
use crate::{Error, Result};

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
    pub(super) intrinsics: Intrinsics,
}

impl Pinhole {
    /// A pinhole with focal lengths `fx, fy` and principal point `(cx, cy)`, all in pixels.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] unless the focal lengths are positive and finite and the
    /// principal point is finite.
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64) -> Result<Self> {
        Ok(Self {
            intrinsics: Intrinsics::new(fx, fy, cx, cy)?,
        })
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
