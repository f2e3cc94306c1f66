//! What a solve reports: its [`Status`], the [`Info`] of one solve, the [`TemplateInfo`]
//! of one template and the [`StepRecord`] of each accepted step.

use super::Photometric;

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Status {
    /// The step or the loss change fell below its tolerance, or no step length decreases
    /// the loss along a Gauss–Newton step of at most `stall_step_px`.
    Converged,
    /// `max_iterations` steps were taken without meeting a tolerance.
    MaxIterations,
    /// The line search found no decrease along a step larger than `stall_step_px`: the
    /// linearization is invalid here (too far from the solution).
    Diverged,
    /// The template's Hessian is ill-conditioned or its gradients too weak; nothing was
    /// estimated.
    InsufficientTexture,
    /// Too few template pixels warp inside the image.
    LeftImage,
}

impl Status {
    /// `true` for [`Status::Converged`] and [`Status::MaxIterations`]: the estimate is a
    /// decrease of the loss from the start and may be used.
    pub fn is_usable(self) -> bool {
        matches!(self, Self::Converged | Self::MaxIterations)
    }

    /// Lowercase snake-case name (`"converged"`, `"left_image"`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Converged => "converged",
            Self::MaxIterations => "max_iterations",
            Self::Diverged => "diverged",
            Self::InsufficientTexture => "insufficient_texture",
            Self::LeftImage => "left_image",
        }
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What a solve did and how well the result fits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Info {
    /// How it ended.
    pub status: Status,
    /// Gauss–Newton steps computed (the last one, below tolerance, is not applied).
    pub iterations: usize,
    /// Passes over the template pixels (image evaluations), line-search trials included.
    pub passes: usize,
    /// Total line-search halvings.
    pub halvings: usize,
    /// RMS residual over the valid pixels at the returned estimate (template intensity
    /// units, after the photometric correction).
    pub rms: f64,
    /// Fraction of the template pixels that warp inside the image at the returned estimate.
    pub valid_fraction: f64,
    /// Number of template pixels that warp outside the image at the returned estimate.
    pub dropped: usize,
    /// The mean loss `rho(r)` over the valid pixels at the returned estimate.
    pub loss: f64,
    /// The mean loss over the valid pixels at the initial estimate.
    pub initial_loss: f64,
    /// Size (pixels, largest corner displacement) of the last Gauss–Newton step computed.
    pub last_step_px: f64,
    /// Gain and bias at the returned estimate (zero unless estimated).
    pub photometric: Photometric,
    /// Number of template pixels.
    pub num_pixels: usize,
    /// `lambda_min / lambda_max` of the Jacobi-scaled template Hessian.
    pub hessian_ratio: f64,
}

/// The template's conditioning, as judged once per template.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TemplateInfo {
    /// Number of selected template pixels.
    pub num_pixels: usize,
    /// `lambda_min / lambda_max` of the Jacobi-scaled Hessian.
    pub hessian_ratio: f64,
    /// RMS gradient magnitude (intensity per pixel).
    pub gradient_rms: f64,
    /// Standard deviation of the template intensities.
    pub template_std: f64,
    /// Whether both tests pass (otherwise solves return [`Status::InsufficientTexture`]).
    pub textured: bool,
}

/// One accepted step of a solve, for inspection ([`Solver::step_history`](crate::Solver::step_history)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepRecord {
    /// Mean loss, over the pixels valid both before and after the step, before it.
    pub common_loss_before: f64,
    /// The same after it: never larger than `common_loss_before`.
    pub common_loss_after: f64,
    /// Mean loss over the pixels valid after the step.
    pub loss: f64,
    /// Fraction of the template pixels valid after the step.
    pub valid_fraction: f64,
    /// Fraction of the Gauss–Newton step taken (1, 1/2, 1/4, ...).
    pub step_scale: f64,
    /// Size of the step taken (pixels, largest corner displacement).
    pub step_px: f64,
}
