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

use nalgebra::{Vector2, Vector3};

use crate::{Error, Result};

mod intrinsics;
mod kannala_brandt;
pub mod lens32;
mod model;
mod pinhole;
mod radtan;
mod undistort;

pub use intrinsics::Intrinsics;
pub use kannala_brandt::KannalaBrandt;
pub use model::{Camera, CameraModel};
pub use pinhole::{Pinhole, focal_for_hfov};
pub use radtan::RadTan;
pub use undistort::UndistortMap;

/// Checks that a camera-frame point is finite.
fn check_point(p: &Vector3<f64>) -> Result<()> {
    check_all_finite("point", p.as_slice())
}

/// Checks that a pixel is finite.
fn check_pixel(px: &Vector2<f64>) -> Result<()> {
    check_all_finite("pixel", px.as_slice())
}

/// [`Error::NonFinite`] at the first non-finite entry of `values`.
fn check_all_finite(what: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|c| !c.is_finite()) {
        Some(index) => Err(Error::NonFinite { what, index }),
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
