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

use nalgebra::{Matrix3, Vector2, Vector3};

use crate::{Error, Result};

mod kannala_brandt;
pub mod lens32;
mod model;
mod pinhole;
mod radtan;
mod undistort;

pub use kannala_brandt::KannalaBrandt;
pub use model::{Camera, CameraModel};
pub use pinhole::{Pinhole, focal_for_hfov};
pub use radtan::RadTan;
pub use undistort::UndistortMap;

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
