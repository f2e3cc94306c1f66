//! # ttcdist — distance from time-to-contact (chapter 2)
//!
//! Metric distance and trajectory from a monocular camera fixating a planar patch and an
//! IMU through the tau- and Phi-constraints of "TTCDist: Fast Distance Estimation From an
//! Active Monocular Camera Using Time-to-Contact" (chapter 2 of "Fundamentals of Embodied
//! Representation"), and efference-copy control invariant to the actuator gain
//! (Corollary 2.5.1). `docs/ttcdist.md` maps each equation to its code.
//!
//! A first example: a camera oscillating along its optical axis 3 m in front of a patch.
//! The [`Estimator`] gets the accelerometer and the patch's affine homography (2.3) of
//! each frame (here the exact one, `A = Z0/Z I`), and returns the depth through the
//! Phi-constraint (2.8) and the observer (2.9). [`Pipeline`] does the same from images,
//! tracking the patch itself.
//!
//! ```
//! use lk_tracker::Status;
//! use ttcdist::{Estimator, PipelineParams};
//!
//! # fn main() -> Result<(), ttcdist::Error> {
//! // Camera position along the optical axis c(t) = 0.5 sin(w t), the patch at Z0 = 3 m.
//! let (z0, amp, w) = (3.0, 0.5, 2.0 * std::f64::consts::PI * 0.8);
//! let depth_at = |t: f64| z0 - amp * (w * t).sin();
//! let mut estimator = Estimator::new(0.0, [0.0, 0.0], PipelineParams::default())?;
//! let (mut next_accel, mut depth) = (0, None);
//! for frame in 1..=4 * 90 {
//!     let t = f64::from(frame) / 90.0;
//!     // The accelerometer at 250 Hz: specific force c'' - g, gravity along +y (down).
//!     while f64::from(next_accel) / 250.0 <= t {
//!         let ta = f64::from(next_accel) / 250.0;
//!         estimator.push_accel(ta, [0.0, -9.81, -amp * w * w * (w * ta).sin()])?;
//!         next_accel += 1;
//!     }
//!     let scale = z0 / depth_at(t);
//!     let affine = [[scale, 0.0, 0.0], [0.0, scale, 0.0]];
//!     depth = estimator.push_affine(t, &affine, Status::Converged)?.depth;
//! }
//! let (estimate, truth) = (depth.unwrap_or(f64::NAN), depth_at(4.0));
//! assert!((estimate - truth).abs() < 0.01 * truth, "{estimate} m vs {truth} m");
//! # Ok(())
//! # }
//! ```
//!
//! | module | what | equations |
//! | --- | --- | --- |
//! | [`gyro`] | `R(t)` = fixed_from_camera integrated on SO(3) | section 2.4 |
//! | [`warp`] | tracker warp `K R^T K^-1 A` (rotation-compensated affine) | (2.3), Fig. 2.2 |
//! | [`homography`] | Phi and F from affine homographies, slanted-plane Phi and F, eta | (2.1)-(2.5) |
//! | [`constraints`] | window least squares per axis, excitation gate | (2.6)-(2.8), 2.9 |
//! | [`observer`] | Luenberger observer, dead reckoning | (2.9) |
//! | [`bias`] | IMU biases: joint window least squares, fusion, standstill | (2.8) extended |
//! | [`control`] | PD law on the estimate, efference copies | Corollary 2.5.1 |
//! | [`pipeline`] | [`Pipeline`] (tracker + [`Estimator`]) | Fig. 2.2 |
//! | [`affine_fit`] | affine homographies from point correspondences | (2.3) |

pub mod affine_fit;
pub mod bias;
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
