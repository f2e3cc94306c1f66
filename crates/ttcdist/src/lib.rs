//! # ttcdist — distance from time-to-contact (chapter 2)
//!
//! Metric distance and trajectory from a monocular camera fixating a planar patch and an
//! IMU through the tau- and Phi-constraints of "TTCDist: Fast Distance Estimation From an
//! Active Monocular Camera Using Time-to-Contact" (chapter 2 of "Fundamentals of Embodied
//! Representation"), and efference-copy control invariant to the actuator gain
//! (Corollary 2.5.1). `docs/ttcdist.md` maps each equation to its code.
//!
//! | module | what | equations |
//! | --- | --- | --- |
//! | [`gyro`] | `R(t)` = fixed_from_camera integrated on SO(3) | section 2.4 |
//! | [`warp`] | tracker warp `K R^T K^-1 A` (rotation-compensated affine) | (2.3), Fig. 2.2 |
//! | [`homography`] | Phi and F from affine homographies, slanted-plane Phi and F, eta | (2.1)-(2.5) |
//! | [`constraints`] | window least squares per axis, excitation gate | (2.6)-(2.8), 2.9 |
//! | [`observer`] | Luenberger observer, dead reckoning | (2.9) |
//! | [`control`] | PD law on the estimate, efference copies | Corollary 2.5.1 |
//! | [`pipeline`] | [`Pipeline`] (tracker + [`Estimator`]) | Fig. 2.2 |

pub mod constraints;
pub mod control;
mod error;
pub mod gyro;
pub mod homography;
pub mod observer;
pub mod pipeline;
pub mod warp;

pub use error::{Error, Result};
pub use homography::PhiSlant;
pub use pipeline::{
    Constraint, Estimate, EstimateMode, Estimator, Feedback, Pipeline, PipelineParams,
};
