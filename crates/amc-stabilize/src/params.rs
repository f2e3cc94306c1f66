//! The parameters of [`crate::Stabilizer`]: the dissertation's Algorithm 1 (`N_track`,
//! `N_avg`, the view filter's `a` and `b`, the margins, the re-centring threshold) and
//! the rotation solver's settings, which the dissertation leaves open.

use embodied_core::check::non_negative;
use lk_tracker::{PixelSelection, SolverParams, TrackerParams};
use serde::{Deserialize, Serialize};

use crate::warp::Parallelism;
use crate::{Error, Result};

/// How the stable view is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    /// The view follows the orientation through the SO(3) low-pass filter (5.11): a video
    /// that looks as if the camera rotated smoothly (for people).
    Smooth,
    /// The view is held fixed and jumps to the current orientation when the output's valid
    /// pixels fall below `recenter_valid_fraction` (5.15): least image motion (for robots).
    Saccade,
}

/// The size and field of view of the output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum OutputSize {
    /// The processing resolution with the margins cropped, e.g. 240 x 134 for 320 x 180
    /// with 12.5% margins (the dissertation reports 240 x 152; see the crate docs).
    Processing,
    /// The input resolution, showing the same (margin-cropped) field of view as
    /// `Processing`: the crop is zoomed by `1 / (1 - 2 margin)` about the image centre and
    /// rendered from the full-resolution frames with the low-resolution rotation estimates.
    Full,
    /// The margin crop at full resolution, no zoom (e.g. 960 x 540 for 1280 x 720).
    FullCrop,
}

/// Which template pixels the rotation solver uses (serializable mirror of
/// [`lk_tracker::PixelSelection`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LkSelection {
    /// Every pixel of the processing frame.
    All,
    /// `n` pixels spread evenly (R2 sequence).
    Subsample(usize),
    /// The `n` pixels of largest gradient.
    LargestGradient(usize),
}

impl From<LkSelection> for PixelSelection {
    fn from(s: LkSelection) -> Self {
        match s {
            LkSelection::All => PixelSelection::All,
            LkSelection::Subsample(n) => PixelSelection::Subsample(n),
            LkSelection::LargestGradient(n) => PixelSelection::LargestGradient(n),
        }
    }
}

/// Where each rotation solve starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum LkWarmStart {
    /// Algorithm 1: the previous frame's `R_kj`.
    Previous,
    /// A motion prior (not in the dissertation): the previous `R_kj` rotated on by
    /// `exp(gain * v)`, where `v` is an exponential moving average, with a time constant
    /// of `frames` frames, of the last usable inter-frame rotations
    /// `log(R_j0 R_{j-1,0}^T)` (camera frame). `frames = 1, gain = 1` is a
    /// constant-angular-velocity prediction; averaging over about one wing-beat period
    /// (3–5 frames at 12–20 Hz, 60 fps) keeps the steady turn and drops most of the
    /// oscillation, which a constant-velocity prediction over-predicts. When a solve from
    /// the prediction is not usable, it is repeated from the previous `R_kj`.
    Velocity {
        /// Fraction of the averaged inter-frame rotation to extrapolate (0 = `Previous`).
        gain: f64,
        /// Time constant of the average (frames, >= 1).
        frames: f64,
    },
}

/// The rotation solver of Algorithm 1 (IC Lucas–Kanade on SO(3), 5.5 and 5.6): the
/// settings of `lk_tracker`'s solver and pyramid that the stabilizer exposes, plus its own
/// template margin, coarse-level tolerance and warm start.
///
/// `Default` holds our values: the dissertation names the solver but none of these
/// settings. Pixel selection `All` and the warm start `Previous` are Algorithm 1 as
/// written; three pyramid levels, every second row at the finest level, the tolerances
/// and the acceleration are what the benchmark needs to hold track at the flights'
/// rates within the speed goal (the measurements are in `docs/results/amc-stabilize/`).
/// In results files the fields are written flat with an `lk_` prefix.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RotationParams {
    /// Which template pixels the solver uses (default `All`, as the dissertation).
    #[serde(rename = "lk_selection")]
    pub selection: LkSelection,
    /// Pyramid levels (1 = none; default 3).
    #[serde(rename = "lk_pyramid_levels")]
    pub pyramid_levels: usize,
    /// Template rectangle: the processing frame without this fraction of its width and
    /// height on each side (default 0: the whole frame).
    #[serde(rename = "lk_template_margin")]
    pub template_margin: f64,
    /// At the finest level (the processing resolution) every this many rows, all columns
    /// (`lk_tracker::PixelSelection::Rows`; with `selection: All` only; 1 = every pixel;
    /// default 2): the finest level only refines what the coarser ones found.
    #[serde(rename = "lk_finest_row_step")]
    pub finest_row_step: usize,
    /// Gauss–Newton iteration cap per frame (default 30).
    #[serde(rename = "lk_max_iterations")]
    pub max_iterations: usize,
    /// Stop when the next step moves no frame corner by more than this (processing
    /// pixels; default 0.02, a small fraction of the error blur and parallax leave).
    #[serde(rename = "lk_step_tol_px")]
    pub step_tol_px: f64,
    /// Stopping tolerance of the coarse levels, in pixels of each level (default 0.05;
    /// `None`: `step_tol_px` at every level): a coarse level only initializes the next.
    #[serde(rename = "lk_coarse_step_tol_px")]
    pub coarse_step_tol_px: Option<f64>,
    /// Where each solve starts (default [`LkWarmStart::Previous`], Algorithm 1).
    #[serde(rename = "lk_warm_start")]
    pub warm_start: LkWarmStart,
    /// Anderson acceleration of the Gauss–Newton steps
    /// (`lk_tracker::SolverParams::accelerate`; default true): the same fixed point in
    /// fewer passes when blur and the rolling shutter make the steps converge linearly.
    #[serde(rename = "lk_accelerate")]
    pub accelerate: bool,
    /// Halve a rejected step of at most 1 px in the line search
    /// (`lk_tracker::SmallStepPolicy::Halve`; default false).
    #[serde(rename = "lk_halve_small_steps")]
    pub halve_small_steps: bool,
    /// After a rejected extrapolated step, try the plain step when it is at most 1 px
    /// (`lk_tracker::RejectedExtrapolation::TryPlainStep`; default false).
    #[serde(rename = "lk_retry_rejected_extrapolation")]
    pub retry_rejected_extrapolation: bool,
}

impl Default for RotationParams {
    fn default() -> Self {
        Self {
            selection: LkSelection::All,
            pyramid_levels: 3,
            template_margin: 0.0,
            finest_row_step: 2,
            max_iterations: 30,
            step_tol_px: 0.02,
            coarse_step_tol_px: Some(0.05),
            warm_start: LkWarmStart::Previous,
            accelerate: true,
            halve_small_steps: false,
            retry_rejected_extrapolation: false,
        }
    }
}

impl RotationParams {
    /// The `lk_tracker` parameters of these settings, the template replaced every
    /// `n_track` frames (Algorithm 1); the coarse-level tolerance is set on the tracker
    /// itself (`lk_tracker::Tracker::set_coarse_step_tol_px`).
    pub fn tracker_params(&self, n_track: usize) -> TrackerParams {
        TrackerParams {
            solver: SolverParams {
                selection: self.selection.into(),
                max_iterations: self.max_iterations,
                step_tol_px: self.step_tol_px,
                accelerate: self.accelerate,
                small_step: if self.halve_small_steps {
                    lk_tracker::SmallStepPolicy::Halve
                } else {
                    lk_tracker::SmallStepPolicy::Stop
                },
                rejected_extrapolation: if self.retry_rejected_extrapolation {
                    lk_tracker::RejectedExtrapolation::TryPlainStep
                } else {
                    lk_tracker::RejectedExtrapolation::Stop
                },
                ..SolverParams::default()
            },
            pyramid_levels: self.pyramid_levels,
            reset_every: Some(n_track),
            finest_selection: (self.finest_row_step > 1)
                .then_some(PixelSelection::Rows(self.finest_row_step)),
        }
    }
}

/// Parameters of [`crate::Stabilizer`].
///
/// `Default`: the dissertation's Algorithm 1 values for `n_track` (5), `n_avg` (6),
/// `alpha_a_per_dt` (2), `alpha_b_per_dt` (40), `downsample` (4), `margin` (0.125) and
/// `recenter_valid_fraction` (0.9), the smooth mode and the processing-size output; ours
/// for the rotation solver ([`RotationParams`]), parallel rendering of large outputs, and
/// a global shutter (`rolling_shutter_readout_s` 0, Algorithm 1's model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StabilizerParams {
    /// Smooth view or saccades (default [`Mode::Smooth`]).
    pub mode: Mode,
    /// Replace the template every this many frames (`N_track`, default 5).
    pub n_track: usize,
    /// Average this many frames (`N_avg`, default 6): frames `j - N_avg + 1 ..= j`.
    pub n_avg: usize,
    /// `a = alpha_a_per_dt dt` of `alpha(|w|) = a + b |w|` (5.11), default 2.
    pub alpha_a_per_dt: f64,
    /// `b = alpha_b_per_dt dt` (per radian), default 40.
    pub alpha_b_per_dt: f64,
    /// Processing resolution = input resolution / `downsample` (box filter), default 4.
    pub downsample: usize,
    /// Margin cropped on each side, as a fraction of the processing width and height
    /// (default 0.125).
    pub margin: f64,
    /// Saccade mode: re-centre the view when fewer than this fraction of output pixels are
    /// covered by every averaged frame (default 0.9).
    pub recenter_valid_fraction: f64,
    /// Output size (default [`OutputSize::Processing`]).
    pub output: OutputSize,
    /// The rotation solver (5.5, 5.6).
    #[serde(flatten)]
    pub rotation: RotationParams,
    /// Whether outputs of at least [`crate::warp::PARALLEL_MIN_PIXELS`] pixels are rendered
    /// with rows in parallel on the current rayon pool (default [`Parallelism::Rows`]).
    /// The processing-resolution path (rotation estimation, the 240 x 134 output) is
    /// always single-threaded.
    pub parallel: Parallelism,
    /// Rolling-shutter readout time of the input camera, first row to last (s). 0
    /// (default): Algorithm 1's rotation-only warp, every frame one orientation. Positive
    /// (not in the dissertation): the solver also estimates the angular velocity during
    /// each frame's readout (`lk_tracker::RollingRotation`, reported in
    /// [`crate::StabilizedFrame::readout_angular_velocity_rps`]) and the orientations are
    /// those of the frames' middle rows. Rows are read from top to bottom of the input
    /// (of the distorted image for a fisheye).
    pub rolling_shutter_readout_s: f64,
}

impl Default for StabilizerParams {
    fn default() -> Self {
        Self {
            mode: Mode::Smooth,
            n_track: 5,
            n_avg: 6,
            alpha_a_per_dt: 2.0,
            alpha_b_per_dt: 40.0,
            downsample: 4,
            margin: 0.125,
            recenter_valid_fraction: 0.9,
            output: OutputSize::Processing,
            rotation: RotationParams::default(),
            parallel: Parallelism::Rows,
            rolling_shutter_readout_s: 0.0,
        }
    }
}

impl StabilizerParams {
    /// The rotation tracker's parameters these settings give
    /// ([`RotationParams::tracker_params`] with `n_track`).
    pub fn tracker_params(&self) -> TrackerParams {
        self.rotation.tracker_params(self.n_track)
    }

    pub(crate) fn check(&self) -> Result<()> {
        if self.n_track == 0 {
            return Err(Error::invalid("n_track", "at least 1 frame"));
        }
        if self.n_avg == 0 || self.n_avg > crate::averaging::MAX_FRAMES {
            return Err(Error::invalid(
                "n_avg",
                format!(
                    "1 to {} frames, got {}",
                    crate::averaging::MAX_FRAMES,
                    self.n_avg
                ),
            ));
        }
        if self.downsample == 0 {
            return Err(Error::invalid(
                "downsample",
                "at least 1 (1 = no downsampling)",
            ));
        }
        for (name, v) in [
            ("alpha_a_per_dt", self.alpha_a_per_dt),
            ("alpha_b_per_dt", self.alpha_b_per_dt),
        ] {
            non_negative(name, v)?;
        }
        if !(self.margin.is_finite() && (0.0..0.5).contains(&self.margin)) {
            return Err(Error::invalid(
                "margin",
                format!(
                    "a fraction in [0, 0.5) of the width per side, got {}",
                    self.margin
                ),
            ));
        }
        if !(0.0..=1.0).contains(&self.recenter_valid_fraction) {
            return Err(Error::invalid(
                "recenter_valid_fraction",
                format!("must be in [0, 1], got {}", self.recenter_valid_fraction),
            ));
        }
        if self.rotation.pyramid_levels == 0 {
            return Err(Error::invalid("lk_pyramid_levels", "at least 1 (1 = none)"));
        }
        if self.rotation.finest_row_step == 0 {
            return Err(Error::invalid(
                "lk_finest_row_step",
                "at least 1 (1 = every row of the processing frame)",
            ));
        }
        if self.rotation.finest_row_step > 1 && self.rotation.selection != LkSelection::All {
            return Err(Error::invalid(
                "lk_finest_row_step",
                format!(
                    "a row step of {} needs lk_selection: All (got {:?}); use 1 with a subsample",
                    self.rotation.finest_row_step, self.rotation.selection
                ),
            ));
        }
        if !(self.rotation.template_margin.is_finite()
            && (0.0..0.4).contains(&self.rotation.template_margin))
        {
            return Err(Error::invalid(
                "lk_template_margin",
                format!(
                    "a fraction in [0, 0.4), got {}",
                    self.rotation.template_margin
                ),
            ));
        }
        if !(self.rotation.step_tol_px.is_finite() && self.rotation.step_tol_px > 0.0) {
            return Err(Error::invalid(
                "lk_step_tol_px",
                format!("must be positive, got {}", self.rotation.step_tol_px),
            ));
        }
        if let Some(t) = self.rotation.coarse_step_tol_px {
            if !(t.is_finite() && t > 0.0) {
                return Err(Error::invalid(
                    "lk_coarse_step_tol_px",
                    format!("must be positive, got {t}"),
                ));
            }
        }
        if let LkWarmStart::Velocity { gain, frames } = self.rotation.warm_start {
            if !(gain.is_finite() && gain >= 0.0 && frames.is_finite() && frames >= 1.0) {
                return Err(Error::invalid(
                    "lk_warm_start",
                    format!("Velocity needs gain >= 0 and frames >= 1, got {gain}, {frames}"),
                ));
            }
        }
        if self.rotation.max_iterations == 0 {
            return Err(Error::invalid("lk_max_iterations", "at least 1"));
        }
        let t = self.rolling_shutter_readout_s;
        if !(t.is_finite() && t >= 0.0) {
            return Err(Error::invalid(
                "rolling_shutter_readout_s",
                format!("a readout time in seconds, >= 0 (0 = global shutter), got {t}"),
            ));
        }
        Ok(())
    }
}
