//! # lk-tracker
//!
//! Inverse-compositional Lucas–Kanade image alignment (Baker & Matthews, "Lucas-Kanade 20
//! Years On", IJCV 2004) generic over a [`Warp`], with a line search that never lets the
//! loss increase. It is the direct-alignment engine of chapters 2 (affine patch tracking),
//! 4 (homography strain) and 5 (rotation on SO(3)) of "Fundamentals of Embodied
//! Representation".
//!
//! A first example: a textured template, an image in which it moved by (2, -1) px,
//! and the translation that aligns them (`cargo run -p lk-tracker --example lk-tracker-quickstart`
//! does the same with an affine warp and prints what the solve did).
//!
//! ```
//! use embodied_core::image::GrayImage;
//! use embodied_core::texture::natural_texture;
//! use lk_tracker::{Rect, Solver, SolverParams, Status, Translation, Warp};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // A natural-image-like texture, smoothed by one pyramid reduction.
//! let template = natural_texture(192, 192, 7)?.pyr_down();
//! // The image sees template pixel x at x + (2, -1): I(W(x)) = T(x).
//! let image = GrayImage::from_fn(96, 96, |x, y| {
//!     template.sample_bilinear(x as f32 - 2.0, y as f32 + 1.0).unwrap_or(0.5)
//! })?;
//! let rect = Rect::new(24, 24, 48, 48);
//! let mut solver = Solver::<Translation>::new(&template, rect, (), SolverParams::default())?;
//! let (warp, info) = solver.solve(&image, &Translation::identity(&()))?;
//! assert_eq!(info.status, Status::Converged);
//! let [tx, ty] = warp.translation();
//! assert!((tx - 2.0).abs() < 0.01 && (ty + 1.0).abs() < 0.01, "({tx}, {ty})");
//! # Ok(()) }
//! ```
//!
//! ## Equations and where they live
//!
//! Notation: template `T`, image `I`, warp `W(x; p)` (image_from_template), template pixels
//! `x` in the selected set `X` (`n` pixels), steepest-descent images `SD(x)`.
//!
//! | equation | code |
//! | --- | --- |
//! | residual `r(x) = alpha I(W(x; p)) + beta - T(x)`, loss `L_V(p) = (1/|V|) sum_{x in V} rho(r(x))` over a pixel set `V` | `solver::pass`, [`Solver::solve_with_photometric`] |
//! | (5.5) `argmin_R sum [I_k(p_k) - I_j(R_jk p_k)]^2` | [`Solver`] with [`Rotation`] |
//! | (5.6) IC step: `delta = argGN sum [T(W(x; delta)) - I(W(x; p))]^2 = H^-1 sum SD^T r` | [`Solver`] (`step`) |
//! | (5.6) update `R <- R exp(w)^-1`; generally `W <- W o W(delta)^-1` (B&M eq. 32) | [`Warp::compose_inverse_increment`] |
//! | `SD(x) = grad T(x) dW/dp(x; 0)` (B&M eq. 35), computed once per template | `template::TemplateData::build`, [`Warp::d_warp_d_params_at_identity`] |
//! | `H = sum_x SD^T SD` (B&M eq. 36), f64, Cholesky once per template | `TemplateData::build` |
//! | (5.3)/(5.4) `p_k ~ K R_kj K^-1 p_j` | [`Rotation::apply`](Warp::apply), `dW/dw = [fx(-uv, 1+u^2, -v); fy(-(1+v^2), uv, u)]` |
//! | rolling shutter (not in the dissertation): `p ~ K exp(-s(p) w) R K^-1 x`, `s` the pixel's readout time, `dW/dp = [J_R, -s J_R]` | [`RollingRotation`], [`RowTime`] |
//! | chapter 2 affine homography A (2.3): `W(x; p) = [[1+p1, p3, p5], [p2, 1+p4, p6]] x` | [`Affine`] |
//! | chapter 4: homography by the displacements of the patch's 4 corners, `L_strain = |p|` (4.1) | [`Homography`], [`Homography::corner_displacement_norm`] |
//! | photometric `I(W(x)) ~ (1 + g) T(x) + b` | [`Photometric`], extra SD columns `T(x)`, `1` |
//! | Huber `rho`, IRLS weights `min(1, k/|r|)` | [`Loss::Huber`] |
//!
//! ## Design choices
//!
//! - **Gradients**: central differences by default ([`GradientKind`]); Sobel is available.
//!   Both are computed per selected pixel (border replicated), never over the whole image.
//! - **Homography**: 8 parameters = displacements of the 4 reference corners; the 3x3
//!   matrix comes from the normalized DLT of the 4 correspondences; `dW/dp` at identity is
//!   `J_h(x) A^-1`, `J_h` the Jacobian with respect to the matrix entries and `A` that
//!   Jacobian stacked at the corners (so `dW/dp` at a corner selects that corner).
//! - **Rotation**: f64 rotation matrix state, f32 copy of `K R K^-1` for the pixel loop;
//!   increments in so(3), composed `R <- R exp(w)^T`.
//! - **One pass per evaluation**: warp, bilinear sample, residual, loss and `SD^T r` in a
//!   single loop over contiguous buffers (`SD` pixel-major `f32`, partial sums in `f32`
//!   blocks of 128 pixels flushed into `f64`). A candidate step is evaluated by the same
//!   pass, so an accepted step costs no extra pass: its `SD^T r` is the next step's input.
//! - **Line search**: full Gauss–Newton step, then halvings (at most `max_halvings`); the
//!   first trial whose loss is `<=` the current one is accepted, so the sequence of losses
//!   ([`Solver::loss_history`]) never increases.
//! - **Pixels outside the image** are dropped from the residual and counted
//!   ([`Info::dropped`], [`Info::valid_fraction`]). A loss averaged over "the valid
//!   pixels" could be lowered by pushing badly fitting pixels out of the image, and a
//!   fixed charge per dropped pixel pins full-frame templates (whose borders leave the
//!   image under any motion) to the start. So the line search compares a candidate with
//!   the current estimate **over the pixels valid in both**: `L_{V0 ∩ V1}(p1) <=
//!   L_{V0 ∩ V1}(p0)`. The pixels valid in only one of the two are few (the invalid
//!   lists are kept sorted and merged) and re-evaluated individually, so the comparison
//!   costs no extra pass. Leaving the image can never lower the compared loss. Each
//!   accepted step is recorded ([`Solver::step_history`], [`StepRecord`]); while no
//!   pixel enters or leaves, [`Solver::loss_history`] is the non-increasing loss
//!   sequence. The Gauss–Newton step uses the Hessian of the valid pixels,
//!   `H - sum_{invalid} SD^T SD` (the correction costs only the invalid pixels).
//!   Below `min_valid_fraction` valid pixels the status is [`Status::LeftImage`].
//! - **Stopping**: when the next step moves no rectangle corner by more than
//!   `step_tol_px` (linearized; that step is not applied), the relative loss decrease of an
//!   accepted step is below `loss_rel_tol`, the line search finds no decrease along a step
//!   of at most `stall_step_px` (converged at the minimum) or above it (diverged), or after
//!   `max_iterations`.
//! - **Texture**: the Hessian's conditioning is judged once per template on the
//!   Jacobi-scaled matrix `D^-1/2 H D^-1/2` (independent of parameter units) and on the RMS
//!   gradient; below either threshold every solve returns [`Status::InsufficientTexture`].
//! - **Huber** breaks the constant Hessian: the weighted Hessian is accumulated in every
//!   pass (see [`Loss::Huber`] for the cost) and factored per iteration.
//! - **Pyramid** ([`Tracker`]): level `l` of a level-0 warp is [`Warp::scaled`]`(2^-l)`
//!   (`x0 = 2^l x_l`, as `embodied_core::image::GaussianPyramid`).
//! - **No allocation per solve**: all buffers belong to the [`Solver`] (built per
//!   template); per-iteration state lives on the stack in fixed-size arrays.

#[cfg(feature = "synth")]
pub mod basin;
mod error;
mod linalg;
mod rolling;
mod solver;
#[cfg(feature = "synth")]
pub mod synth;
mod template;
pub mod texture_window;
mod tracker;
mod warp;

pub use error::{Error, Result};
pub use rolling::{ROW_TIME_DEGREE, RollingGeometry, RollingRotation, RowTime};
pub use solver::{
    Info, Loss, Photometric, RejectedExtrapolation, SmallStepPolicy, Solver, SolverParams, Status,
    StepRecord, TemplateInfo,
};
pub use template::{GradientKind, PixelSelection, Rect};
pub use tracker::{MIN_LEVEL_SIDE, Tracker, TrackerParams};
pub use warp::{
    Affine, Homography, HomographyGeometry, MAX_WARP_PARAMS, Rotation, Translation, Warp,
    WarpJacobian,
};
