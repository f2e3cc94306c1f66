//! The whole chapter-2 pipeline (Fig. 2.2): gyro rotation -> rotation-compensated affine
//! patch tracking -> Phi and F -> sliding-window tau- or Phi-constraint per axis ->
//! Luenberger observer -> 3D position `X = x Z`.
//!
//! [`Estimator`] is everything after the tracker (it takes affine homographies, so a
//! caller with its own tracker or a geometric simulation can use it); [`Pipeline`] adds
//! the tracker.
//!
//! Timing: the window is a uniform grid of `rate_hz` (100 Hz) samples `t_k = k / rate_hz`
//! over the last `window_s` (2 s) seconds; every stream is linearly interpolated onto the
//! grid (controls are held: a command applies until the next one). A grid sample is
//! formed once frames, the frame-to-frame flow (stamped at frame midpoints) and the
//! acceleration (or control) streams reach its time; each grid sample runs one window
//! solve per axis (once the window is full) and one observer step. A frame between grid
//! samples reports the last observer state propagated by Phi to the frame time.
//!
//! | module | what |
//! | --- | --- |
//! | [`params`] | [`PipelineParams`], [`Constraint`], [`Feedback`] |
//! | [`estimate`] | the per-frame output [`Estimate`] and its [`EstimateMode`] |
//! | [`estimator`] | [`Estimator`]: the window solves and the observer on the grid |
//! | [`tracked`] | [`Pipeline`]: the gyro-compensated patch tracker in front of it |

pub mod estimate;
pub mod estimator;
pub mod params;
mod streams;
pub mod tracked;

pub use estimate::{Estimate, EstimateMode};
pub use estimator::Estimator;
pub use params::{Constraint, Feedback, PipelineParams};
pub use tracked::Pipeline;
