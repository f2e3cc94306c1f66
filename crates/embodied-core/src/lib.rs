//! # embodied-core
//!
//! The shared geometry and estimation core of *embodied*: the pieces every chapter of
//! "Fundamentals of Embodied Representation" stands on, with no chapter logic in them.
//!
//! | module | what |
//! | --- | --- |
//! | [`align`] | Umeyama alignment, stamp association and ATE (2.10), as `evo_ape --align` |
//! | [`so3`] | rotations: exp/log, hat/vee, Jacobians, quaternions, Euler angles (f64, with f32 glam mirrors) |
//! | [`camera`] | pinhole and Kannala–Brandt fisheye: project, unproject, Jacobians, undistortion maps |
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
mod error;
pub mod gather;
pub mod image;
pub mod lsq;
pub mod qp;
pub mod signal;
pub mod so3;
pub mod texture;

pub use error::{Error, Result};
