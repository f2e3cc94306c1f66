//! [`Intrinsics`], the linear part every camera model shares.

use nalgebra::Matrix3;

use crate::Result;
use crate::check::{positive_in, require};

/// Focal lengths `fx, fy` and principal point `(cx, cy)`, in pixels: the linear part
/// `K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]` of every camera model. Each model
/// dereferences to its intrinsics, so `model.fx()` and `model.k_matrix()` read them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub(super) fx: f64,
    pub(super) fy: f64,
    pub(super) cx: f64,
    pub(super) cy: f64,
}

impl Intrinsics {
    /// Intrinsics with focal lengths `fx, fy` and principal point `(cx, cy)`.
    ///
    /// # Errors
    /// [`crate::Error::InvalidArgument`] unless the focal lengths are positive and finite and the
    /// principal point is finite.
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64) -> Result<Self> {
        positive_in("fx", fx, "pixels")?;
        positive_in("fy", fy, "pixels")?;
        for (name, c) in [("cx", cx), ("cy", cy)] {
            require(c.is_finite(), name, || {
                format!("principal point must be finite (pixels), got {c}")
            })?;
        }
        Ok(Self { fx, fy, cx, cy })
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

    /// `K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`. For a pinhole `pixel ~ K * point` in
    /// homogeneous coordinates (the rotation-only warp is `pixel' ~ K R K^-1 pixel`); for a
    /// fisheye or radial-tangential model it maps distorted normalized coordinates
    /// `(xd, yd, 1)`, not camera rays, to pixels.
    pub fn k_matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// `K^-1` in closed form (see [`Intrinsics::k_matrix`]).
    pub fn k_inv_matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            1.0 / self.fx,
            0.0,
            -self.cx / self.fx,
            0.0,
            1.0 / self.fy,
            -self.cy / self.fy,
            0.0,
            0.0,
            1.0,
        )
    }
}

/// Gives a model (a struct with an `intrinsics: Intrinsics` field) the accessors of its
/// linear part.
macro_rules! deref_intrinsics {
    ($($model:ty),*) => {$(
        impl std::ops::Deref for $model {
            type Target = Intrinsics;
            fn deref(&self) -> &Intrinsics {
                &self.intrinsics
            }
        }
    )*};
}

deref_intrinsics!(super::Pinhole, super::KannalaBrandt, super::RadTan);
