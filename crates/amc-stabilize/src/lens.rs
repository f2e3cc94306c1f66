//! The projection of a distorted source camera in `f32`, evaluated by the single-pass
//! warps ([`crate::averaging::direct_into_distorted`],
//! [`crate::averaging::RecursiveAverage::push_distorted`]): exactly at every 8th output
//! pixel of a row and by cubic interpolation between, when that is within 1e-3 px of
//! the lens at check points of every map; at every pixel otherwise (the kernel's
//! `Projected`).
//!
//! A warp map ([`crate::warp::PixelMap`]) takes an output pixel to a pixel `q` of the
//! source's *pinhole virtual camera* (the pinhole with the lens's `fx, fy, cx, cy`), in
//! homogeneous form `(qx, qy, 1) hz`. The virtual camera's ray of `q` is
//! `((qx - cx) / fx, (qy - cy) / fy, 1) hz`, and the lens projects the ray to the distorted
//! source pixel in closed form:
//!
//! - Kannala–Brandt (`embodied_core::camera::KannalaBrandt`): `r = |(x, y)|`,
//!   `theta = atan2(r, z)`, `theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8)`, pixel
//!   `(fx theta_d / r x + cx, fy theta_d / r y + cy)`, valid for `theta < theta_max`;
//! - radial-tangential (`embodied_core::camera::RadTan`, OpenCV's order
//!   `[k1, k2, p1, p2, k3]`): `(x, y) / z`, then the polynomial distortion, valid in front
//!   of the camera inside the validity radius `r_max`.
//!
//! The `f32` models are `embodied_core::camera::lens32` (the arctangent a minimax
//! polynomial: 1.6e-7 rad worst case, 1e-4 px at a 560 px focal length). The formulas are
//! branch-free (selects), so the kernel's loop over a chunk of samples compiles to 8-lane
//! AVX2 code. This replaced an interpolated undistortion table (two gathers of four table
//! entries per sample, ~1e-3 px interpolation error).

use embodied_core::camera::lens32::Lens32;
use embodied_core::camera::{Camera, Pinhole};

use crate::{Error, Result};

/// A distorted source camera for the single-pass warps: the image size, the pinhole
/// virtual camera that warp maps point into (the lens's own `fx, fy, cx, cy`), and the
/// lens's projection in `f32` (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SourceLens {
    size: (usize, usize),
    virtual_camera: Pinhole,
    pub(crate) lens: Lens32,
}

impl SourceLens {
    /// The lens of a distorted `camera`.
    ///
    /// # Errors
    /// [`Error::Camera`] for a pinhole camera (it has no lens to model: warp its frames
    /// with [`crate::averaging::direct_into`]) or when a parameter does not fit in `f32`.
    pub fn new(camera: &Camera) -> Result<Self> {
        let lens = Lens32::new(camera.model()).map_err(|e| {
            Error::Camera(format!(
                "no single-pass lens for {:?}: {e}; pinhole frames use the pinhole warps",
                camera.model()
            ))
        })?;
        let k = camera.model().k_matrix();
        Ok(Self {
            size: (camera.width(), camera.height()),
            virtual_camera: Pinhole::new(k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)])?,
            lens,
        })
    }

    /// The source frames' size (width, height).
    pub fn source_dimensions(&self) -> (usize, usize) {
        self.size
    }

    /// The pinhole virtual camera whose pixels the warp maps point to.
    pub fn virtual_camera(&self) -> &Pinhole {
        &self.virtual_camera
    }

    /// The source pixel of the virtual camera's ray `(x, y, z)` (normalized coordinates
    /// times any depth scale, positive or, for the fisheye, negative), or `None` where the
    /// lens does not see it. Not checked against the image borders.
    pub fn project(&self, x: f32, y: f32, z: f32) -> Option<(f32, f32)> {
        self.lens.project_checked(x, y, z)
    }

    /// The matrix taking output pixels to virtual-camera rays, from `m` (row-major, output
    /// pixels to virtual pixels): rows `(m0 - cx m2) / fx`, `(m1 - cy m2) / fy`, `m2`.
    #[inline(always)]
    pub(crate) fn ray_matrix(&self, m: &[f32; 9]) -> [f32; 9] {
        let (f, c) = self.lens.intrinsics();
        let (ifx, ify) = (1.0 / f[0], 1.0 / f[1]);
        [
            (m[0] - c[0] * m[6]) * ifx,
            (m[1] - c[0] * m[7]) * ifx,
            (m[2] - c[0] * m[8]) * ifx,
            (m[3] - c[1] * m[6]) * ify,
            (m[4] - c[1] * m[7]) * ify,
            (m[5] - c[1] * m[8]) * ify,
            m[6],
            m[7],
            m[8],
        ]
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_pinhole_camera_has_no_lens() {
        let cam = Camera::pinhole_with_hfov(64, 48, 1.0).unwrap();
        assert!(matches!(SourceLens::new(&cam), Err(Error::Camera(_))));
    }
}
