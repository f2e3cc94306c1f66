//! # amc-stabilize — Artificial Microsaccade Compensation (chapter 5)
//!
//! Real-time, optical-only stabilization of violently shaking video: the camera's rotation
//! is estimated directly from pixels by inverse-compositional Lucas–Kanade on SO(3), a
//! stable view follows it through a low-pass filter on SO(3) (or holds still and saccades),
//! and the last `N_avg` frames are warped to the view and averaged (Algorithm 1).
//!
//! A camera shaking over a synthetic panorama, stabilized frame by frame; the estimated
//! orientation follows the true one (`examples/quickstart.rs` prints more):
//!
//! ```
//! use amc_stabilize::synth::{RotationWorld, periodic_shake};
//! use amc_stabilize::{Stabilizer, StabilizerParams};
//! use embodied_core::camera::{Camera, Pinhole};
//! use embodied_core::so3;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let camera = Camera::new(320, 180, Pinhole::new(200.0, 200.0, 159.5, 89.5)?)?;
//! let world = RotationWorld::new(1800, 600, 300.0, 7)?;
//! let fps = 60.0;
//! let params = StabilizerParams { downsample: 2, ..StabilizerParams::default() };
//! let mut stab = Stabilizer::new(camera, fps, params)?;
//! let first = periodic_shake(0, fps, 1.0);
//! for j in 0..12 {
//!     let shake = periodic_shake(j, fps, 1.0);
//!     let out = stab.push(&world.render(&camera, &shake)?)?;
//!     // R_0j: the rotation from frame j's camera to frame 0's.
//!     let truth = first.inverse() * shake;
//!     let estimate = so3::quat_to_rotation(&so3::quat_from_wxyz(out.orientation_wxyz)?);
//!     // The shake is a degree or so; the estimate is within a tenth of a degree of it.
//!     assert!(estimate.angle_to(&truth).to_degrees() < 0.1);
//!     assert!(out.valid_fraction > 0.9);
//! }
//! # Ok(()) }
//! ```
//!
//! ## Equations and where they live
//!
//! | equation | code |
//! | --- | --- |
//! | (5.3)/(5.4) `p_k ~ K R_kj K^-1 p_j` | [`warp::source_from_output_matrix`], `lk_tracker::Rotation` |
//! | (5.5)/(5.6) IC Lucas–Kanade on SO(3) with line search | `lk_tracker::Tracker<Rotation>` in [`Stabilizer::push_into`] |
//! | Algorithm 1: template reset every `N_track`, `R_0j = R_0k R_kj` | [`Stabilizer::push_into`], [`params::RotationParams::tracker_params`] |
//! | (5.7) `R^stab_{j,j} = R_view^T R_0j`, (5.11) `R_view <- R_view exp(alpha(|w|) w)`, `alpha = a + b|w|` | [`view_filter::ViewFilter`] |
//! | (5.12) `R^stab_{j,i} = R_view_j^T R_0i`, (5.13) `I^stab_{j,i}(p) = I_i(R^stab_{i,j} p)` | `map_for` in [`stabilizer`], [`warp::warp_rgb_into`] |
//! | (5.14) mean of the last `N_avg` warped frames | [`averaging::direct_into`] |
//! | (5.15) recursive add/subtract while the view is fixed; saccade below 90% valid | [`averaging::RecursiveAverage`], [`Mode::Saccade`] |
//! | (5.16) normal flow and the 5.4.2 metrics | [`metrics`] |
//!
//! ## Choices (see `docs/amc-stabilize.md`)
//!
//! - Averaging window: frames `j - N_avg + 1 ..= j` (`N_avg` frames, as the text and
//!   (5.14)'s `1/N_avg`; Algorithm 1's loop `j - N_avg ..= j` would be `N_avg + 1`).
//!   The first frames average the `j + 1` frames available. Latency is zero frames.
//! - Distorted cameras (fisheye): the grey frame for the estimate is undistorted to the
//!   pinhole virtual camera with the same `fx, fy, cx, cy` (precomputed `UndistortMap`),
//!   so the rotation warp is exactly `K R K^-1`. The RGB frame is buffered distorted and
//!   sampled ONCE at render time: output pixel -> `K R K^-1` -> virtual pixel `q` -> its
//!   ray projected through the lens in closed form ([`lens::SourceLens`]; at every 8th
//!   pixel of a row, cubics between, within 2e-4 px at 320 x 180) -> bilinear
//!   sample of the distorted frame (undistorting and then warping would resample twice
//!   and blur).
//! - Output size: `Processing` crops `round(margin w)` and `round(margin h)` pixels per
//!   side of the processing frame (240 x 134 for 320 x 180 at 12.5%).
//! - Rotation solve: warm start from the previous `R_kj` (Algorithm 1) on a 2-level
//!   3-level pyramid ([`RotationParams::pyramid_levels`]; one level loses track on fine
//!   texture at a few degrees per frame).
//! - Saccade: the view starts at `R_00 = I`; when the recursive average leaves fewer than
//!   `recenter_valid_fraction` of pixels covered by every averaged frame, the view jumps to
//!   `R_0j` and the frame is re-rendered from the buffered frames.

pub mod averaging;
mod error;
mod kernel;
pub mod lens;
pub mod metrics;
pub mod params;
mod rotation_tracker;
pub mod stabilizer;
pub mod synth;
pub mod view_filter;
pub mod warp;

pub use error::{Error, Result};
pub use params::{LkSelection, LkWarmStart, Mode, OutputSize, RotationParams, StabilizerParams};
pub use stabilizer::{StabilizedFrame, Stabilizer};
pub use view_filter::ViewFilter;
pub use warp::Parallelism;
