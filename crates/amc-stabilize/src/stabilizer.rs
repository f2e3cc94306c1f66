//! The streaming stabilizer: Algorithm 1 of chapter 5.
//!
//! Per pushed frame `j`:
//! 1. box-downsample to the processing resolution, grey levels (and, for a distorted
//!    camera, undistortion of the grey image to the pinhole virtual camera of the
//!    processing resolution; the RGB frame is buffered distorted);
//! 2. `R_kj` by inverse-compositional Lucas–Kanade on SO(3) against the template `I_k`,
//!    warm-started from the previous `R_kj` (5.5, 5.6); `R_0j = R_0k R_kj`; the template is
//!    replaced by the current frame every `N_track` frames (`R_0k <- R_0j`);
//! 3. the view: smooth mode `R_view <- R_view exp(alpha(|w|) w)`, `w = log(R_view^T R_0j)`
//!    (5.11); saccade mode: `R_view` fixed;
//! 4. the output: the last `N_avg` frames warped to the current view through the
//!    stabilizing rotations `R^stab_{j,i} = R_view^T R_0i` (5.12, 5.13) and averaged (5.14);
//!    in saccade mode by the recursive update (5.15), and when fewer than
//!    `recenter_valid_fraction` of the output pixels are covered by every averaged frame,
//!    the view jumps to `R_0j` (a saccade) and the frame is re-rendered directly.
//!
//! The output of frame `j` uses frames up to `j` only: the latency is zero frames.

use embodied_core::camera::{Camera, CameraModel, Pinhole, UndistortMap};
use embodied_core::image::{GrayImage, Image, RgbImage};
use embodied_core::so3;
use lk_tracker::{
    PixelSelection, Rect, RollingGeometry, RowTime, SolverParams, Status, TrackerParams,
};
use nalgebra::Rotation3;
use serde::{Deserialize, Serialize};

use crate::averaging::{RecursiveAverage, direct_into, direct_into_distorted};
use crate::lens::SourceLens;
use crate::rotation_tracker::RotationTracker;
use crate::view_filter::ViewFilter;
use crate::warp::{
    PackedFrame, PixelMap, downsample_box_rgb_into, ensure_size, source_from_output_matrix,
};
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

/// [`StabilizerParams::lk_finest_row_step`]'s default.
const ROW_STEP_DEFAULT: usize = 2;

/// Parameters of [`Stabilizer`]; `Default` gives the dissertation's values.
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
    /// Rotation solver pixel selection (default `All`, as the dissertation).
    pub lk_selection: LkSelection,
    /// Rotation solver pyramid levels (1 = none; default 3: Algorithm 1 does not say; one
    /// level loses track on high-resolution texture at 4°/frame, and a third level moves
    /// most Gauss–Newton iterations to 1/16 of the pixels, see the docs).
    pub lk_pyramid_levels: usize,
    /// Template rectangle of the rotation solver: the processing frame without this
    /// fraction of its width and height on each side (default 0: the whole frame).
    pub lk_template_margin: f64,
    /// Rotation solver at the finest pyramid level (the processing resolution): every
    /// this many rows of the frame, all columns (`lk_tracker::PixelSelection::Rows`; with
    /// `lk_selection: All` only; 1 = every pixel). Default 2: the finest level only
    /// refines what the coarser levels found, and on the shaking flights it took 2.7
    /// passes over 57,600 pixels per frame, a third of the stabilizer's time. With every
    /// second row the benchmark's frame-to-frame errors stay within ±0.001° per sequence
    /// (one moves 0.005° down), the absolute ones within 0.2°, the image metrics to 3
    /// digits, and the pure-rotation flights' error goes 0.060° → 0.062°; the solve costs
    /// 16 % less of the frame (`docs/amc-stabilize.md`).
    pub lk_finest_row_step: usize,
    /// Rotation solver iteration cap per frame (default 30).
    pub lk_max_iterations: usize,
    /// Rotation solver stopping tolerance: stop when the next Gauss–Newton step moves no
    /// frame corner by more than this (processing pixels; default 0.02, about 0.006° at
    /// 320 x 180 and 80° field of view: a tenth of the error that blur, parallax and the
    /// rolling shutter leave on the benchmark's flights, whose frame-to-frame errors and
    /// image metrics are the same as with 0.005 to 3 digits, with a fifth fewer passes at
    /// the finest level; see `docs/amc-stabilize.md`).
    pub lk_step_tol_px: f64,
    /// Stopping tolerance of the coarse pyramid levels, in pixels of each level (default
    /// 0.05; `None`: `lk_step_tol_px`, every level alike). A coarse level only
    /// initializes the next finer one, so it need not converge to the final tolerance.
    pub lk_coarse_step_tol_px: Option<f64>,
    /// Where each rotation solve starts (default [`LkWarmStart::Previous`], Algorithm 1).
    pub lk_warm_start: LkWarmStart,
    /// Extrapolate the rotation solver's Gauss–Newton steps by Anderson acceleration
    /// (`lk_tracker::SolverParams::accelerate`; default true). The solution is the same
    /// fixed point; on the shaking flights the finest level needs about a third fewer
    /// passes, because motion blur, parallax and the rolling shutter make the
    /// inverse-compositional steps converge linearly (see the docs).
    pub lk_accelerate: bool,
    /// Halve a rejected rotation step of at most 1 px in the line search
    /// (`lk_tracker::SolverParams::small_step`; default false). Algorithm 1's line
    /// search keeps the loss from increasing either way; without the halvings a rejected
    /// small step ends the solve. On the shaking flights 8 % of those halvings were
    /// accepted, the orientation errors and image metrics stayed the same to 4 digits,
    /// and the finest level's passes fell by an eighth (see the docs).
    pub lk_halve_small_steps: bool,
    /// After a rejected extrapolated step, try the plain Gauss–Newton step when that is
    /// at most 1 px (`lk_tracker::SolverParams::rejected_extrapolation`; default
    /// false: the solve ends where it is). The loss still never increases. On the shaking
    /// flights this saves an eighth of the finest level's passes (4.28 → 3.75 per solve)
    /// with the orientation errors and image metrics unchanged, also without translation
    /// (see the docs).
    pub lk_retry_rejected_extrapolation: bool,
    /// Render outputs of at least [`crate::warp::PARALLEL_MIN_PIXELS`] pixels with rows in
    /// parallel on the current rayon pool (default true). The processing-resolution path
    /// (rotation estimation, 240 x 134 output) is always single-threaded.
    pub parallel: bool,
    /// Rolling-shutter readout time of the input camera, first row to last (s). 0
    /// (default): Algorithm 1's rotation-only warp, every frame one orientation. Positive
    /// (not in the dissertation): the rotation solver also estimates the angular velocity
    /// during each frame's readout (`lk_tracker::RollingRotation`; the velocity is
    /// reported in [`StabilizedFrame::readout_angular_velocity_rps`]) and the orientations
    /// are those of the frames' middle rows. Rows are read from top to bottom of the input
    /// (of the distorted image for a fisheye). See `docs/amc-stabilize.md`, "Rolling
    /// shutter".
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
            lk_selection: LkSelection::All,
            lk_pyramid_levels: 3,
            lk_template_margin: 0.0,
            lk_finest_row_step: ROW_STEP_DEFAULT,
            lk_max_iterations: 30,
            lk_step_tol_px: 0.02,
            lk_coarse_step_tol_px: Some(0.05),
            lk_warm_start: LkWarmStart::Previous,
            lk_accelerate: true,
            lk_halve_small_steps: false,
            lk_retry_rejected_extrapolation: false,
            parallel: true,
            rolling_shutter_readout_s: 0.0,
        }
    }
}

impl StabilizerParams {
    /// The rotation tracker's parameters these settings give (Algorithm 1: template reset
    /// every `n_track` frames; the coarse-level tolerance is set on the tracker itself,
    /// `lk_tracker::Tracker::set_coarse_step_tol_px`).
    pub fn tracker_params(&self) -> TrackerParams {
        TrackerParams {
            solver: SolverParams {
                selection: self.lk_selection.into(),
                max_iterations: self.lk_max_iterations,
                step_tol_px: self.lk_step_tol_px,
                accelerate: self.lk_accelerate,
                small_step: if self.lk_halve_small_steps {
                    lk_tracker::SmallStepPolicy::Halve
                } else {
                    lk_tracker::SmallStepPolicy::Stop
                },
                rejected_extrapolation: if self.lk_retry_rejected_extrapolation {
                    lk_tracker::RejectedExtrapolation::TryPlainStep
                } else {
                    lk_tracker::RejectedExtrapolation::Stop
                },
                ..SolverParams::default()
            },
            pyramid_levels: self.lk_pyramid_levels,
            reset_every: Some(self.n_track),
            finest_selection: (self.lk_finest_row_step > 1)
                .then_some(PixelSelection::Rows(self.lk_finest_row_step)),
        }
    }

    fn check(&self) -> Result<()> {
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
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("must be finite and >= 0, got {v}"),
                ));
            }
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
        if self.lk_pyramid_levels == 0 {
            return Err(Error::invalid("lk_pyramid_levels", "at least 1 (1 = none)"));
        }
        if self.lk_finest_row_step == 0 {
            return Err(Error::invalid(
                "lk_finest_row_step",
                "at least 1 (1 = every row of the processing frame)",
            ));
        }
        if self.lk_finest_row_step > 1 && self.lk_selection != LkSelection::All {
            return Err(Error::invalid(
                "lk_finest_row_step",
                format!(
                    "a row step of {} needs lk_selection: All (got {:?}); use 1 with a subsample",
                    self.lk_finest_row_step, self.lk_selection
                ),
            ));
        }
        if !(self.lk_template_margin.is_finite() && (0.0..0.4).contains(&self.lk_template_margin)) {
            return Err(Error::invalid(
                "lk_template_margin",
                format!("a fraction in [0, 0.4), got {}", self.lk_template_margin),
            ));
        }
        if !(self.lk_step_tol_px.is_finite() && self.lk_step_tol_px > 0.0) {
            return Err(Error::invalid(
                "lk_step_tol_px",
                format!("must be positive, got {}", self.lk_step_tol_px),
            ));
        }
        if let Some(t) = self.lk_coarse_step_tol_px {
            if !(t.is_finite() && t > 0.0) {
                return Err(Error::invalid(
                    "lk_coarse_step_tol_px",
                    format!("must be positive, got {t}"),
                ));
            }
        }
        if let LkWarmStart::Velocity { gain, frames } = self.lk_warm_start {
            if !(gain.is_finite() && gain >= 0.0 && frames.is_finite() && frames >= 1.0) {
                return Err(Error::invalid(
                    "lk_warm_start",
                    format!("Velocity needs gain >= 0 and frames >= 1, got {gain}, {frames}"),
                ));
            }
        }
        if self.lk_max_iterations == 0 {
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

/// One stabilized output frame.
#[derive(Debug, Clone, PartialEq)]
pub struct StabilizedFrame {
    /// Index of the input frame this output corresponds to (0 = first pushed frame).
    pub index: usize,
    /// The stabilized image (output size; black where no averaged frame covers a pixel).
    pub image: RgbImage,
    /// 1 where every averaged frame covered the pixel, else 0.
    pub valid: Image<u8>,
    /// Fraction of pixels with `valid == 1`.
    pub valid_fraction: f64,
    /// `R_0j`, the estimated camera orientation of frame `j` relative to frame 0 (maps
    /// camera-`j` directions to camera-0 directions; x right, y down, z forward),
    /// quaternion `[w, x, y, z]`.
    pub orientation_wxyz: [f64; 4],
    /// `R^view_{0,j}`, the view the output is rendered from, quaternion `[w, x, y, z]`.
    pub view_wxyz: [f64; 4],
    /// How the rotation solve of this frame ended (`Converged` for frame 0, the first
    /// template). On a failed solve the orientation holds the last usable estimate.
    pub track: Status,
    /// RMS photometric residual of the solve (intensity units; 0 for frame 0).
    pub track_rms: f64,
    /// Gauss–Newton iterations of the solve.
    pub track_iterations: usize,
    /// Whether the view saccaded (jumped to `R_0j`) at this frame (saccade mode).
    pub saccade: bool,
    /// The camera's angular velocity during this frame's readout (rad/s, camera frame),
    /// estimated with a rolling-shutter readout time
    /// (`StabilizerParams::rolling_shutter_readout_s`); zeros otherwise.
    pub readout_angular_velocity_rps: [f64; 3],
    /// Number of frames averaged (`min(j + 1, N_avg)`).
    pub n_averaged: usize,
}

/// The two pinhole cameras of one rendering path and its undistortion.
#[derive(Debug, Clone)]
struct RenderPath {
    /// Camera of the buffered source frames.
    source: Pinhole,
    source_size: (usize, usize),
    /// Camera of the output.
    output: Pinhole,
    output_size: (usize, usize),
}

/// The streaming Artificial Microsaccade Compensation stabilizer (Algorithm 1).
#[derive(Debug)]
pub struct Stabilizer {
    params: StabilizerParams,
    fps: f64,
    input_size: (usize, usize),
    processing_size: (usize, usize),
    processing_camera: Pinhole,
    undistort_processing: Option<UndistortMap>,
    /// The lens of a distorted render source (processing or full resolution), sampled once.
    render_lens: Option<SourceLens>,
    render: RenderPath,
    full_output: bool,
    tracker: Option<RotationTracker>,
    tracker_params: TrackerParams,
    /// The readout geometry of the processing frame for a rolling-shutter camera.
    rolling: Option<RollingGeometry>,
    filter: ViewFilter,
    orientation: Rotation3<f64>,
    /// Motion prior: averaged inter-frame rotation vector (camera frame) and whether the
    /// last solve was usable (so `orientation` is a measurement of the last frame).
    velocity: nalgebra::Vector3<f64>,
    velocity_ready: bool,
    small_rgb: RgbImage,
    gray: GrayImage,
    gray_undist: GrayImage,
    ring: Vec<RgbImage>,
    packed: Vec<PackedFrame>,
    ring_orientation: Vec<Rotation3<f64>>,
    ring_next: usize,
    ring_len: usize,
    maps: Vec<PixelMap>,
    recursive: Option<RecursiveAverage>,
    blank: StabilizedFrame,
    index: usize,
}

fn pinhole_part(model: &CameraModel) -> Result<Pinhole> {
    let k = model.k_matrix();
    Ok(Pinhole::new(k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)])?)
}

fn margin_px(size: usize, margin: f64) -> usize {
    (margin * size as f64).round() as usize
}

fn undistort_map(source: &Camera, target: &Camera) -> Result<UndistortMap> {
    let map = UndistortMap::new(source, target, None)?;
    let n = target.width() * target.height();
    if map.valid_count() * 2 < n {
        return Err(Error::Camera(format!(
            "only {} of {} pixels of the pinhole virtual camera see the {:?} image",
            map.valid_count(),
            n,
            source.model()
        )));
    }
    Ok(map)
}

impl Stabilizer {
    /// A stabilizer for frames of `camera` (intrinsics of the FULL-resolution input, pinhole
    /// or distorted: [`embodied_core::camera::Camera`]) at `fps` frames per second
    /// (`dt = 1 / fps`).
    ///
    /// For a distorted camera (fisheye, radial-tangential) the grey processing frame is
    /// undistorted to the pinhole virtual camera with the same `fx, fy, cx, cy` for the
    /// rotation estimate; the output samples each distorted RGB frame once through the
    /// lens's closed-form projection at the render resolution
    /// ([`crate::averaging::direct_into_distorted`]).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] on a non-positive `fps`, invalid parameters, a
    /// `downsample` that leaves fewer than 16 x 16 processing pixels, or margins that
    /// leave fewer than 8 x 8 output pixels; [`Error::Camera`] when the virtual camera
    /// sees less than half of a distorted image.
    pub fn new(camera: Camera, fps: f64, params: StabilizerParams) -> Result<Self> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(Error::invalid(
                "fps",
                format!("the frame rate must be positive, got {fps}"),
            ));
        }
        params.check()?;
        let (w, h) = (camera.width(), camera.height());
        let ds = params.downsample;
        let (pw, ph) = (w / ds, h / ds);
        if pw < 16 || ph < 16 {
            return Err(Error::invalid(
                "downsample",
                format!(
                    "{ds} leaves {pw} x {ph} processing pixels from {w} x {h}; at least 16 x 16 are needed"
                ),
            ));
        }
        let distorted = camera.model().as_pinhole().is_none();
        let small_model = camera.model().box_downsampled(ds)?;
        let processing_camera = pinhole_part(&small_model)?;
        let undistort_processing = if distorted {
            Some(undistort_map(
                &Camera::new(pw, ph, small_model)?,
                &Camera::new(pw, ph, processing_camera)?,
            )?)
        } else {
            None
        };
        let (mx, my) = (margin_px(pw, params.margin), margin_px(ph, params.margin));
        let (ow, oh) = (pw - 2 * mx.min(pw / 2), ph - 2 * my.min(ph / 2));
        if ow < 8 || oh < 8 {
            return Err(Error::invalid(
                "margin",
                format!(
                    "margins of {} leave {ow} x {oh} output pixels of {pw} x {ph}; at least 8 x 8 are needed",
                    params.margin
                ),
            ));
        }
        let full_pinhole = pinhole_part(camera.model())?;
        let (render, render_lens, full_output) = match params.output {
            OutputSize::Processing => {
                let p = &processing_camera;
                let out = Pinhole::new(p.fx(), p.fy(), p.cx() - mx as f64, p.cy() - my as f64)?;
                (
                    RenderPath {
                        source: processing_camera,
                        source_size: (pw, ph),
                        output: out,
                        output_size: (ow, oh),
                    },
                    distorted
                        .then(|| SourceLens::new(&Camera::new(pw, ph, small_model)?))
                        .transpose()?,
                    false,
                )
            }
            OutputSize::Full | OutputSize::FullCrop => {
                let p = &full_pinhole;
                let (out, size) = if params.output == OutputSize::Full {
                    let z = pw as f64 / ow as f64;
                    let (ccx, ccy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
                    (
                        Pinhole::new(
                            p.fx() * z,
                            p.fy() * z,
                            ccx + z * (p.cx() - ccx),
                            ccy + z * (p.cy() - ccy),
                        )?,
                        (w, h),
                    )
                } else {
                    let (fx, fy) = (margin_px(w, params.margin), margin_px(h, params.margin));
                    let (fw, fh) = (w - 2 * fx.min(w / 2), h - 2 * fy.min(h / 2));
                    (
                        Pinhole::new(p.fx(), p.fy(), p.cx() - fx as f64, p.cy() - fy as f64)?,
                        (fw, fh),
                    )
                };
                let lens = distorted.then(|| SourceLens::new(&camera)).transpose()?;
                (
                    RenderPath {
                        source: full_pinhole,
                        source_size: (w, h),
                        output: out,
                        output_size: size,
                    },
                    lens,
                    true,
                )
            }
        };
        let tracker_params = params.tracker_params();
        let dt = 1.0 / fps;
        let readout = params.rolling_shutter_readout_s;
        if readout >= dt {
            return Err(Error::invalid(
                "rolling_shutter_readout_s",
                format!(
                    "a readout of {readout} s is longer than the frame period {dt} s; the readout time is first row to last, in seconds"
                ),
            ));
        }
        let rolling = if readout > 0.0 {
            let row_time = match &undistort_processing {
                // A pinhole pixel's time is its distorted source row's.
                Some(map) => {
                    let rt =
                        RowTime::from_source_rows(&processing_camera, pw, ph, map.planes().1, ph)?;
                    if rt.fit_error() * ph as f64 > 1.0 {
                        return Err(Error::Camera(format!(
                            "the rolling-shutter readout times of this lens are not radially symmetric about the principal point (fit off by {:.1} rows); use rolling_shutter_readout_s = 0",
                            rt.fit_error() * ph as f64
                        )));
                    }
                    rt
                }
                None => RowTime::rows(ph)?,
            };
            Some(RollingGeometry {
                camera: processing_camera,
                row_time,
            })
        } else {
            None
        };
        let filter = ViewFilter::for_frame_period(dt, params.alpha_a_per_dt, params.alpha_b_per_dt)
            .map_err(|e| match e {
                Error::InvalidParameter { reason, .. } => Error::invalid("alpha_a_per_dt", reason),
                other => other,
            })?;
        let (sw, sh) = render.source_size;
        let ring = vec![RgbImage::new(sw, sh, [0; 3])?; params.n_avg];
        let packed = vec![PackedFrame::from_rgb(&ring[0]); params.n_avg];
        let recursive = match params.mode {
            Mode::Saccade => Some(RecursiveAverage::new(
                render.output_size.0,
                render.output_size.1,
                params.n_avg,
            )?),
            Mode::Smooth => None,
        };
        let blank = StabilizedFrame {
            index: 0,
            image: RgbImage::new(render.output_size.0, render.output_size.1, [0; 3])?,
            valid: Image::new(render.output_size.0, render.output_size.1, 0u8)?,
            valid_fraction: 0.0,
            orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
            view_wxyz: [1.0, 0.0, 0.0, 0.0],
            track: Status::Converged,
            track_rms: 0.0,
            track_iterations: 0,
            saccade: false,
            readout_angular_velocity_rps: [0.0; 3],
            n_averaged: 0,
        };
        Ok(Self {
            blank,
            fps,
            input_size: (w, h),
            processing_size: (pw, ph),
            processing_camera,
            undistort_processing,
            render_lens,
            render,
            full_output,
            tracker: None,
            tracker_params,
            rolling,
            filter,
            orientation: Rotation3::identity(),
            velocity: nalgebra::Vector3::zeros(),
            velocity_ready: false,
            small_rgb: RgbImage::new(pw, ph, [0; 3])?,
            gray: GrayImage::new(pw, ph, 0.0)?,
            gray_undist: GrayImage::new(pw, ph, 0.0)?,
            ring,
            packed,
            ring_orientation: vec![Rotation3::identity(); params.n_avg],
            ring_next: 0,
            ring_len: 0,
            maps: Vec::with_capacity(params.n_avg),
            recursive,
            index: 0,
            params,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &StabilizerParams {
        &self.params
    }

    /// The frame rate (frames per second).
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// Frames between pushing a frame and receiving its output: 0 (Algorithm 1 is causal;
    /// the output of frame `j` averages frames `j - N_avg + 1 ..= j`).
    pub fn latency_frames(&self) -> usize {
        0
    }

    /// Input size `(width, height)`.
    pub fn input_size(&self) -> (usize, usize) {
        self.input_size
    }

    /// Processing size `(width, height)` (input / `downsample`).
    pub fn processing_size(&self) -> (usize, usize) {
        self.processing_size
    }

    /// The pinhole camera of the processing resolution the rotation is estimated in.
    pub fn processing_camera(&self) -> &Pinhole {
        &self.processing_camera
    }

    /// Output size `(width, height)`.
    pub fn output_size(&self) -> (usize, usize) {
        self.render.output_size
    }

    /// The pinhole camera of the output view.
    pub fn output_camera(&self) -> &Pinhole {
        &self.render.output
    }

    /// The current estimate `R_0j` of the last pushed frame.
    pub fn orientation(&self) -> &Rotation3<f64> {
        &self.orientation
    }

    /// Gauss–Newton iterations of the last rotation solve per pyramid level (level 0, the
    /// processing resolution, first; empty before the second frame). With
    /// [`LkWarmStart::Velocity`] a repeated solve reports its own levels.
    pub fn last_level_iterations(&self) -> &[usize] {
        self.tracker
            .as_ref()
            .map_or(&[], RotationTracker::level_iterations)
    }

    /// Passes over the template pixels of the last rotation solve per pyramid level
    /// (level 0 first), line-search trials included: the solve's cost is about
    /// `sum passes_l * pixels_l`.
    pub fn last_level_passes(&self) -> &[usize] {
        self.tracker
            .as_ref()
            .map_or(&[], RotationTracker::level_passes)
    }

    /// Template pixels of the rotation solver per pyramid level (level 0 first).
    pub fn level_pixels(&self) -> Vec<usize> {
        self.tracker
            .as_ref()
            .map_or(Vec::new(), RotationTracker::level_pixels)
    }

    /// The current view `R^view_{0,j}`.
    pub fn view(&self) -> &Rotation3<f64> {
        self.filter.view()
    }

    /// Number of frames pushed so far.
    pub fn frames_pushed(&self) -> usize {
        self.index
    }

    /// An output buffer of the right size for [`Stabilizer::push_into`].
    pub fn output_buffer(&self) -> StabilizedFrame {
        self.blank.clone()
    }

    /// Pushes the next input frame (8-bit RGB, full input resolution) and returns its
    /// stabilized frame (never `None`: the latency is zero frames).
    ///
    /// # Errors
    /// [`Error::FrameSize`] when the frame is not the camera's size; solver errors on
    /// non-finite data.
    pub fn push(&mut self, frame: &RgbImage) -> Result<Option<StabilizedFrame>> {
        let mut out = self.output_buffer();
        if self.push_into(frame, &mut out)? {
            Ok(Some(out))
        } else {
            Ok(None)
        }
    }

    /// Frames still buffered at the end of a stream: none (zero latency).
    ///
    /// # Errors
    /// None; the signature leaves room for a delayed (non-causal) view.
    pub fn finish(&mut self) -> Result<Vec<StabilizedFrame>> {
        Ok(Vec::new())
    }

    /// [`Stabilizer::push`] into a reused output (resized if needed): after warm-up,
    /// allocates nothing. Returns whether `out` holds a new frame (always `true`).
    ///
    /// # Errors
    /// As [`Stabilizer::push`].
    pub fn push_into(&mut self, frame: &RgbImage, out: &mut StabilizedFrame) -> Result<bool> {
        Error::check_size("input frame", self.input_size, frame.dimensions())?;
        let j = self.index;
        let slot = self.ring_next;
        let parallel = self.params.parallel;
        let direct =
            !self.full_output && self.undistort_processing.is_none() && self.params.downsample == 1;
        // 1. Processing-resolution grey image (and the buffered render source). A
        // distorted frame is buffered as it is (at render resolution) and sampled once
        // through the undistortion table at render time.
        if self.full_output || self.undistort_processing.is_some() {
            downsample_box_rgb_into(frame, self.params.downsample, &mut self.small_rgb, parallel)?;
        } else if direct {
            // Pinhole at the processing resolution: the frame itself is the grey source
            // and the render source; nothing to copy.
        } else {
            downsample_box_rgb_into(
                frame,
                self.params.downsample,
                &mut self.ring[slot],
                parallel,
            )?;
        }
        let lk_gray = match &self.undistort_processing {
            Some(map) => {
                self.small_rgb.to_gray_into(&mut self.gray);
                map.apply_into(&self.gray, 0.0, &mut self.gray_undist)?;
                &self.gray_undist
            }
            None => {
                let src = if self.full_output {
                    &self.small_rgb
                } else if direct {
                    frame
                } else {
                    &self.ring[slot]
                };
                src.to_gray_into(&mut self.gray);
                &self.gray
            }
        };
        let render_src = if self.full_output || direct {
            frame
        } else if self.undistort_processing.is_some() {
            &self.small_rgb
        } else {
            &self.ring[slot]
        };
        self.packed[slot].pack_from(render_src, parallel);
        // 2. Orientation estimate (5.5, 5.6) with template resets every N_track frames.
        let (track, track_rms, track_iterations, omega) = match &mut self.tracker {
            None => {
                let (pw, ph) = self.processing_size;
                let m = self.params.lk_template_margin;
                let (mx, my) = (margin_px(pw, m), margin_px(ph, m));
                let mut t = RotationTracker::new(
                    lk_gray,
                    Rect::new(mx, my, pw - 2 * mx, ph - 2 * my),
                    self.processing_camera,
                    self.tracker_params.clone(),
                    self.rolling
                        .clone()
                        .map(|g| (g, self.params.rolling_shutter_readout_s * self.fps)),
                )?;
                if let Some(tol) = self.params.lk_coarse_step_tol_px {
                    t.set_coarse_step_tol_px(tol)?;
                }
                self.tracker = Some(t);
                self.orientation = Rotation3::identity();
                self.velocity = nalgebra::Vector3::zeros();
                self.velocity_ready = false;
                (Status::Converged, 0.0, 0, nalgebra::Vector3::zeros())
            }
            Some(t) => {
                let (previous, previous_omega) = t.estimate();
                let predicted = match self.params.lk_warm_start {
                    LkWarmStart::Velocity { gain, .. } if self.velocity_ready && gain > 0.0 => {
                        // R_jk ~ exp(gain v) R_{j-1,k}: D = R_j0 R_{j-1,0}^T maps frame j-1
                        // rays to frame j, so R_j0 = D R_{j-1,0} and R_jk = D R_{j-1,k}.
                        let d = Rotation3::new(self.velocity * gain);
                        t.set_estimate(&(d * previous), &previous_omega)?;
                        true
                    }
                    _ => false,
                };
                let mut info = t.track(lk_gray)?;
                if predicted && !info.status.is_usable() {
                    // The prediction failed: Algorithm 1's start, the previous R_kj.
                    let spent = info.iterations;
                    t.set_estimate(&previous, &previous_omega)?;
                    info = t.track(lk_gray)?;
                    info.iterations += spent;
                }
                // estimate = R_jk (identity right after a rebase), template_from_first = R_k0.
                let (r_jk, _) = t.estimate();
                let omega = t.readout_velocity();
                let r_j0 = r_jk * t.template_from_first();
                if let LkWarmStart::Velocity { frames, .. } = self.params.lk_warm_start {
                    if info.status.is_usable() {
                        // Inter-frame rotation D = R_j0 R_{j-1,0}^T, R_{j-1,0} = orientation^T.
                        let v = so3::log(&(r_j0 * self.orientation));
                        if self.velocity_ready {
                            self.velocity += (v - self.velocity) / frames;
                        } else {
                            self.velocity = v;
                        }
                    }
                    self.velocity_ready = info.status.is_usable();
                }
                let mut r = r_j0.inverse();
                r.renormalize();
                self.orientation = r;
                (info.status, info.rms, info.iterations, omega)
            }
        };
        // 3. The view.
        if self.params.mode == Mode::Smooth {
            self.filter.update(&self.orientation);
        }
        // Buffers.
        self.ring_orientation[slot] = self.orientation;
        self.ring_next = (slot + 1) % self.params.n_avg;
        self.ring_len = (self.ring_len + 1).min(self.params.n_avg);
        // 4. Render.
        let (ow, oh) = self.render.output_size;
        ensure_size(&mut out.image, ow, oh, [0; 3]);
        ensure_size(&mut out.valid, ow, oh, 0);
        let n_pix = (ow * oh) as f64;
        let mut saccade = false;
        // The lens of a distorted render source (sampled once).
        let lens = self.render_lens.as_ref();
        let nvalid = match self.params.mode {
            Mode::Smooth => {
                self.maps.clear();
                for r in &self.ring_orientation[..self.ring_len] {
                    self.maps.push(map_for(&self.render, self.filter.view(), r));
                }
                match lens {
                    None => direct_into(
                        &self.packed[..self.ring_len],
                        &self.maps,
                        &mut out.image,
                        &mut out.valid,
                        parallel,
                    )?,
                    Some(lens) => direct_into_distorted(
                        &self.packed[..self.ring_len],
                        &self.maps,
                        lens,
                        &mut out.image,
                        &mut out.valid,
                        parallel,
                    )?,
                }
            }
            Mode::Saccade => {
                let map = self.map_for(&self.ring_orientation[slot]);
                let Some(rec) = self.recursive.as_mut() else {
                    return Err(Error::invalid("mode", "saccade state missing"));
                };
                push_frame(rec, &self.packed[slot], &map, lens, parallel)?;
                let mut n = rec.render_into(&mut out.image, &mut out.valid);
                if (n as f64) < self.params.recenter_valid_fraction * n_pix {
                    // A saccade: the view jumps to the current orientation, and the window
                    // is rebuilt for the new view (the direct average, 5.14).
                    saccade = true;
                    self.filter.set_view(self.orientation);
                    rec.clear();
                    for k in 0..self.ring_len {
                        let i = (self.ring_next + self.params.n_avg - self.ring_len + k)
                            % self.params.n_avg;
                        let map =
                            map_for(&self.render, self.filter.view(), &self.ring_orientation[i]);
                        push_frame(rec, &self.packed[i], &map, lens, parallel)?;
                    }
                    n = rec.render_into(&mut out.image, &mut out.valid);
                }
                n
            }
        };
        out.index = j;
        out.valid_fraction = nvalid as f64 / n_pix;
        out.orientation_wxyz = so3::quat_to_wxyz(&so3::rotation_to_quat(&self.orientation));
        out.view_wxyz = so3::quat_to_wxyz(&so3::rotation_to_quat(self.filter.view()));
        out.track = track;
        out.track_rms = track_rms;
        out.track_iterations = track_iterations;
        out.saccade = saccade;
        let readout = self.params.rolling_shutter_readout_s;
        out.readout_angular_velocity_rps = if readout > 0.0 {
            (omega / readout).into()
        } else {
            [0.0; 3]
        };
        out.n_averaged = self.ring_len;
        self.index += 1;
        Ok(true)
    }

    fn map_for(&self, r_0i: &Rotation3<f64>) -> PixelMap {
        map_for(&self.render, self.filter.view(), r_0i)
    }
}

/// Pushes a buffered frame into the recursive average, through `lens` when distorted.
fn push_frame(
    rec: &mut RecursiveAverage,
    frame: &PackedFrame,
    map: &PixelMap,
    lens: Option<&SourceLens>,
    parallel: bool,
) -> Result<()> {
    match lens {
        None => rec.push(frame, map, parallel),
        Some(lens) => rec.push_distorted(frame, map, lens, parallel),
    }
}

/// `p_src ~ K_src R^stab_{i,j} K_out^-1 p_out` with `R^stab_{i,j} = R_0i^T R_view` (5.12, 5.13).
fn map_for(render: &RenderPath, view: &Rotation3<f64>, r_0i: &Rotation3<f64>) -> PixelMap {
    let source_from_output = r_0i.inverse() * view;
    PixelMap::new(&source_from_output_matrix(
        &render.source,
        &source_from_output,
        &render.output,
    ))
}
