//! [`SolverParams`] and the choices it holds: the per-pixel [`Loss`], the [`Photometric`]
//! model and the line search's policies.

use embodied_core::check::non_negative;

use crate::template::{GradientKind, PixelSelection};
use crate::{Error, Result};

/// The per-pixel loss `rho(r)` of a residual `r` (intensity units of the template).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Loss {
    /// `rho(r) = r^2 / 2`: Gauss–Newton with the constant, precomputed Hessian.
    L2,
    /// Huber: `r^2 / 2` for `|r| <= k`, `k |r| - k^2 / 2` beyond, minimized by iteratively
    /// reweighted least squares (weights `min(1, k / |r|)`). The weights change every
    /// iteration, so the weighted Hessian `sum w SD^T SD` is re-accumulated in each pass:
    /// `n (N+1)(N+2)/2` extra multiply-adds per pass (27 per pixel for the affine warp, 45
    /// for the homography), and a Cholesky per iteration.
    Huber {
        /// Threshold `k` (intensity units, e.g. 0.05 for 13/255).
        k: f64,
    },
}

/// Photometric parameters of `I(W(x)) ~ (1 + gain) T(x) + bias` (intensities in [0, 1]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Photometric {
    /// Relative gain (0 = unchanged contrast).
    pub gain: f64,
    /// Additive bias (intensity units).
    pub bias: f64,
}

impl Photometric {
    /// `(alpha, beta)` of the image-side normalization `alpha I + beta ~ T`.
    pub(super) fn to_normalization(self) -> Result<(f64, f64)> {
        let g1 = 1.0 + self.gain;
        if !(g1 > 0.0 && g1.is_finite() && self.bias.is_finite()) {
            return Err(Error::invalid(
                "photometric",
                format!(
                    "1 + gain must be positive and bias finite, got gain {}, bias {}",
                    self.gain, self.bias
                ),
            ));
        }
        Ok((1.0 / g1, -self.bias / g1))
    }

    pub(super) fn from_normalization(alpha: f64, beta: f64) -> Self {
        Self {
            gain: 1.0 / alpha - 1.0,
            bias: -beta / alpha,
        }
    }
}

/// What the line search does with a rejected Gauss–Newton step no larger than
/// [`SolverParams::stall_step_px`]. Larger rejected steps are always halved: that is what
/// keeps a solve from diverging.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SmallStepPolicy {
    /// Halve it, up to [`SolverParams::max_halvings`] times (Baker & Matthews' backtracking).
    #[default]
    Halve,
    /// End the solve at once as [`Status::Converged`](crate::Status::Converged)(super::Status::Converged), which is
    /// what the halvings end in when none is accepted. On blurred, rolling-shutter or
    /// parallax-laden images the loss rejects small steps at the estimate's noise floor,
    /// and halving them rarely helps while each halving costs a pass over the template.
    Stop,
}

/// What follows an extrapolated step ([`SolverParams::accelerate`]) that the loss rejects
/// when the plain Gauss–Newton step is no larger than [`SolverParams::stall_step_px`]. A
/// larger plain step is always tried.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RejectedExtrapolation {
    /// Try the plain Gauss–Newton step, then its halvings.
    #[default]
    TryPlainStep,
    /// End the solve at once as [`Status::Converged`](crate::Status::Converged)(super::Status::Converged): at the
    /// noise floor the steps no longer converge, so the extrapolation is rejected and the
    /// plain step after it is itself usually rejected or negligible.
    Stop,
}

/// Parameters of [`Solver`](crate::Solver).
///
/// The dissertation gives no solver settings, so `Default` is ours: Baker & Matthews'
/// inverse-compositional Gauss–Newton as they describe it (all pixels, L2, backtracking
/// on every rejected step, no acceleration), stopped at a 0.002 px step or 50 steps, which
/// the benchmarks and tests use. Chapter 5's stabilizer changes the selection, the
/// acceleration and the line-search policies for its blurred frames.
#[derive(Clone, Debug, PartialEq)]
pub struct SolverParams {
    /// Which template pixels to use.
    pub selection: PixelSelection,
    /// How template gradients are computed.
    pub gradient: GradientKind,
    /// Per-pixel loss.
    pub loss: Loss,
    /// Estimate gain and bias (two extra unknowns with steepest-descent columns `T` and
    /// `1`).
    pub photometric: bool,
    /// Maximum number of Gauss–Newton steps.
    pub max_iterations: usize,
    /// Extrapolate the Gauss–Newton steps by Anderson acceleration with memory 1 (type
    /// II, inner products in the template Hessian's metric, the extrapolation capped at
    /// 10 times the plain step; `docs/lk-tracker.md`). When the image's gradients differ
    /// from the template's (motion blur, parallax, rolling shutter) the
    /// inverse-compositional steps are systematically too short or turned, and the
    /// iteration converges linearly; the extrapolated step jumps to the limit of that
    /// linear sequence. Same fixed point, fewer passes: the line search tests every
    /// step, and the plain step is tried when the extrapolated one raises the loss.
    pub accelerate: bool,
    /// Stop when the next step moves no rectangle corner by more than this (pixels).
    pub step_tol_px: f64,
    /// With `photometric`, the step must also change no template intensity (over the
    /// template's range) by more than this (intensity units) to count as converged.
    pub photometric_tol: f64,
    /// Stop when an accepted step decreases the loss by less than this fraction.
    pub loss_rel_tol: f64,
    /// Line search: at most this many step halvings before giving up (fewer when the
    /// halved step falls below `step_tol_px`).
    pub max_halvings: usize,
    /// When the line search gives up on a step of at most this size (pixels) the estimate
    /// is at the minimum to that resolution: [`Status::Converged`](crate::Status::Converged); above it,
    /// [`Status::Diverged`](crate::Status::Diverged).
    pub stall_step_px: f64,
    /// What the line search does with a rejected step of at most `stall_step_px`.
    pub small_step: SmallStepPolicy,
    /// What follows a rejected extrapolated step ([`SolverParams::accelerate`]) whose
    /// plain Gauss–Newton step is at most `stall_step_px`.
    pub rejected_extrapolation: RejectedExtrapolation,
    /// [`Status::LeftImage`](crate::Status::LeftImage) when fewer than this fraction of the template pixels warp
    /// inside the image.
    pub min_valid_fraction: f64,
    /// [`Status::InsufficientTexture`](crate::Status::InsufficientTexture) when `lambda_min / lambda_max` of the Jacobi-scaled
    /// Hessian is below this.
    pub min_hessian_ratio: f64,
    /// [`Status::InsufficientTexture`](crate::Status::InsufficientTexture) when the RMS template gradient (intensity per pixel)
    /// is below this.
    pub min_gradient_rms: f64,
}

impl Default for SolverParams {
    fn default() -> Self {
        Self {
            selection: PixelSelection::All,
            gradient: GradientKind::CentralDifferences,
            loss: Loss::L2,
            photometric: false,
            max_iterations: 50,
            accelerate: false,
            step_tol_px: 2e-3,
            photometric_tol: 1e-4,
            loss_rel_tol: 1e-9,
            max_halvings: 5,
            stall_step_px: 1.0,
            small_step: SmallStepPolicy::Halve,
            rejected_extrapolation: RejectedExtrapolation::TryPlainStep,
            min_valid_fraction: 0.5,
            min_hessian_ratio: 1e-6,
            min_gradient_rms: 1e-3,
        }
    }
}

impl SolverParams {
    pub(super) fn check(&self) -> Result<()> {
        non_negative("step_tol_px", self.step_tol_px)?;
        non_negative("loss_rel_tol", self.loss_rel_tol)?;
        non_negative("photometric_tol", self.photometric_tol)?;
        non_negative("stall_step_px", self.stall_step_px)?;
        non_negative("min_hessian_ratio", self.min_hessian_ratio)?;
        non_negative("min_gradient_rms", self.min_gradient_rms)?;
        if !(0.0..=1.0).contains(&self.min_valid_fraction) {
            return Err(Error::invalid(
                "min_valid_fraction",
                format!("must be in [0, 1], got {}", self.min_valid_fraction),
            ));
        }
        if let Loss::Huber { k } = self.loss {
            if !(k.is_finite() && k > 0.0) {
                return Err(Error::invalid(
                    "loss",
                    format!("Huber threshold must be positive, got {k}"),
                ));
            }
        }
        if self.max_halvings > 60 {
            return Err(Error::invalid("max_halvings", "at most 60"));
        }
        Ok(())
    }
}
