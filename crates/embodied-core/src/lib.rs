//! # embodied-core
//!
//! The shared geometry and estimation core of *embodied*: the pieces every chapter of
//! "Fundamentals of Embodied Representation" stands on, with no chapter logic in them.
//!
//! A first example: a rotation through exp and log, a fisheye camera's projection and
//! unprojection, and the double integral J{f} of (2.6) (`cargo run -p embodied-core
//! --example embodied-core-quickstart` prints these and a least-squares fit).
//!
//! ```
//! use embodied_core::camera::{Camera, KannalaBrandt};
//! use embodied_core::signal::double_integral;
//! use embodied_core::so3;
//! use nalgebra::Vector3;
//!
//! # fn main() -> embodied_core::Result<()> {
//! let phi = Vector3::new(0.1, -0.4, 3.0); // |phi| close to pi
//! assert!((so3::log(&so3::exp(&phi)) - phi).norm() < 1e-12);
//!
//! let lens = KannalaBrandt::new(190.0, 190.0, 319.5, 239.5, [0.02, -0.01, 0.002, -0.0003])?;
//! let camera = Camera::new(640, 480, lens)?;
//! let point = Vector3::new(1.0, 0.2, -0.18); // 100 degrees off the optical axis
//! let bearing = camera.unproject(&camera.project(&point)?)?;
//! assert!((bearing - point.normalize()).norm() < 1e-9);
//!
//! // J{f}(t) = int_0^t int_0^s f: for f = 1 it is t^2 / 2, exactly (degree <= 3).
//! let j = double_integral(&[1.0; 101], 0.01)?;
//! assert!((j[100] - 0.5).abs() < 1e-12);
//! # Ok(()) }
//! ```
//!
//! | module | what |
//! | --- | --- |
//! | [`align`] | Umeyama alignment, stamp association and ATE (2.10), as `evo_ape --align` |
//! | [`so3`] | rotations: exp/log, hat/vee, Jacobians, quaternions, Euler angles (f64, with f32 glam mirrors) |
//! | [`camera`] | pinhole, Kannala–Brandt fisheye and radial-tangential: project, unproject, Jacobians, undistortion maps |
//! | [`gather`] | the four taps of eight bilinear samples at a time (AVX2 row permutes, scalar fallback) |
//! | [`image`] | `Image<T>`, PNG I/O, bilinear sampling, gradients, pyramids, downsampling |
//! | [`signal`] | time series, resampling, integrals, the double integral J{f} (2.6), first-order filters |
//! | [`lsq`] | dense linear least squares (QR or normal-equation Cholesky) with rank and conditioning checks |
//! | [`qp`] | convex quadratic programs through clarabel |
//! | [`texture`] | seeded procedural textures with natural-image statistics (tests, simulation) |
//!
//! Conventions (DESIGN.md): f64 for estimation, f32 for pixels; units in names
//! (`t_s`, `cutoff_hz`); camera frame x right, y down, z forward; pixel centres on
//! integer coordinates (OpenCV's convention). No function panics on caller input: every
//! fallible call returns [`Result`] with an [`Error`] that says what was wrong.

pub mod align;
pub mod camera;
pub mod check;
mod error;
pub mod gather;
pub mod image;
pub mod lsq;
mod macros;
pub mod qp;
pub mod signal;
pub mod so3;
pub mod texture;

pub use error::{Error, Result};
