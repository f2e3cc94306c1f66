//! [`CameraModel`], the enum over the three lenses, and [`Camera`], an image size with a model.

use nalgebra::{Matrix2x3, Matrix3, Vector2, Vector3};

use super::{KannalaBrandt, Pinhole, RadTan};
use crate::{Error, Result};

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

crate::enum_from!(CameraModel {
    Pinhole(Pinhole),
    KannalaBrandt(KannalaBrandt),
    RadTan(RadTan),
});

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
        self.as_pinhole().map(|p| p.k_matrix())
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
