//! # evr-core — Embodied Visuomotor Representation (chapter 3)
//!
//! Distance, size and strength in units of the robot's own action: estimators that
//! compare what vision sees up to scale (`Phi_W`, position in multiples of a
//! characteristic scale `d`) with the accelerations the robot commanded (`u`, embodied
//! units), and the procedures built on them — uncalibrated touching and clearing —
//! written against `hal` so they drive the simulator, a log or a real robot.
//!
//! A first example: a robot of unknown actuator gain `b` moves towards a target of
//! unknown width `d`; vision sees only `Phi_W`, the distance in target widths, and the
//! robot knows only its command `u`. The window estimator (3.10) returns the target's
//! width and the distance in units of the robot's own action (`d/b`, `x/b`):
//!
//! ```
//! use evr_core::estimate::{Scratch, estimate_embodied};
//! use evr_core::{InputTrack, WindowParams};
//!
//! # fn main() -> Result<(), evr_core::Error> {
//! let (b, d, x0, v0) = (2.0, 0.15, 1.5, -0.1); // unknown to the robot
//! let t_s: Vec<f64> = (0..=60).map(|k| f64::from(k) / 30.0).collect();
//! // The command u(t) = 1 - t and its exact double integral t^2/2 - t^3/6.
//! let u: Vec<f64> = t_s.iter().map(|t| 1.0 - t).collect();
//! let input = InputTrack::linear(&t_s, &u)?;
//! let phi: Vec<f64> = t_s
//!     .iter()
//!     .map(|t| (x0 + v0 * t + b * (t * t / 2.0 - t * t * t / 6.0)) / d)
//!     .collect();
//! let mut scratch = Scratch::default();
//! let state = estimate_embodied(&t_s, &phi, &input, &WindowParams::default(), &mut scratch)?;
//! assert!((state.d_over_b - d / b).abs() < 1e-9 * (d / b));
//! assert!((state.x0_over_b - x0 / b).abs() < 1e-9 * (x0 / b));
//! # Ok(())
//! # }
//! ```
//!
//! | module | what | equations |
//! | --- | --- | --- |
//! | [`input`] | the input `u(t)` as a piecewise-linear track and its exact double integral | inner integrals of (3.9)-(3.11) |
//! | [`estimate`] | window estimators in embodied units, the unbiased form and its conversion, the excitation check | (3.10), (3.11), (3.37) |
//! | [`actuator`] | unknown actuator dynamics on a basis of impulse responses; DC-gain units | (3.16), (3.32), (3.37), (3.17) |
//! | [`sliding`] | a sliding window that updates as samples arrive | 3.4.2 |
//! | [`control`] | PID in embodied units; the gain `b` cancels | (3.12) |
//! | [`vision`] | colour-threshold widths of a target and of an opening: `Phi_W` | 3.2.3.1, 3.4.2-3 |
//! | [`touch`] | the touching procedure (Fig. 3.2) | 3.2.3.1 |
//! | [`clear`] | the clearing procedure (Fig. 3.6) | (3.21) |
//! | [`safe_speed`] | safe contact speed from the target's size or the maximum force | 3.6 |
//! | [`hull`] | the body's convex hull from several touches | Fig. 3.2 E |
//!
//! See `docs/evr-core.md` for the equation-to-code map.

pub mod actuator;
pub mod clear;
pub mod control;
mod error;
pub mod estimate;
pub mod hull;
pub mod input;
mod procedure;
pub mod safe_speed;
pub mod sliding;
pub mod touch;
pub mod vision;

pub use error::{Error, Result};
pub use estimate::{EmbodiedState, ScaledState, WindowParams};
pub use input::{InputTrack, Segment};
pub use procedure::{AxisMap, MotionParams, TraceRow};
pub use sliding::SlidingWindow;
