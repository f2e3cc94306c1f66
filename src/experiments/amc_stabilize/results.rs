//! What `results.json` holds: one row per sequence and [`Stream`], the ground truth of
//! each sequence, the render settings and the vidstab comparison.

use amc_stabilize::StabilizerParams;
use amc_stabilize::metrics::SequenceMetrics;
use embodied_sim::worlds::flight::BenchmarkConfig;
use serde::Serialize;

use crate::experiments::Headline;

/// The stream a row of `results.json` measures (its `mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Stream {
    /// `none`: the unstabilized reference ([`super::Reference`]).
    #[serde(rename = "none")]
    Reference,
    /// `stab`: the smooth-mode output (5.11).
    #[serde(rename = "stab")]
    Smooth,
    /// `sacc`: the saccade-mode output (5.15).
    #[serde(rename = "sacc")]
    Saccade,
    /// `gt1`: the current frame warped by its true rotation ([`super::SHARPNESS_NOTE`]).
    #[serde(rename = "gt1")]
    TrueSingle,
    /// `gt6`: the last `N_avg` such warps averaged (5.14).
    #[serde(rename = "gt6")]
    TrueAveraged,
    /// `gt1s`: `gt1` sampling the distorted frame once per output pixel.
    #[serde(rename = "gt1s")]
    TrueSingleOnePass,
    /// `gt6s`: `gt6` sampling the distorted frames once per output pixel.
    #[serde(rename = "gt6s")]
    TrueAveragedOnePass,
    /// `est6s`: the stabilizer's own estimates and view rendered like `gt6s`.
    #[serde(rename = "est6s")]
    EstimatedAveragedOnePass,
    /// `vidstab`: ffmpeg's vidstab with smoothing.
    #[serde(rename = "vidstab")]
    Vidstab,
    /// `vidstab-tripod`: vidstab with a fixed view (`tripod=1`).
    #[serde(rename = "vidstab-tripod")]
    VidstabTripod,
}

impl Stream {
    /// The three streams of the benchmark, in the order of Tables 5.1 and 5.2.
    pub const BENCHMARK: [Stream; 3] = [Stream::Reference, Stream::Smooth, Stream::Saccade];

    /// The sharpness decomposition's streams ([`super::SHARPNESS_NOTE`]).
    pub const ORACLE: [Stream; 5] = [
        Stream::TrueSingle,
        Stream::TrueAveraged,
        Stream::TrueSingleOnePass,
        Stream::TrueAveragedOnePass,
        Stream::EstimatedAveragedOnePass,
    ];

    /// The stream of a stabilizer mode.
    pub fn of_mode(mode: amc_stabilize::Mode) -> Self {
        match mode {
            amc_stabilize::Mode::Smooth => Stream::Smooth,
            amc_stabilize::Mode::Saccade => Stream::Saccade,
        }
    }

    /// The name written in `results.json`, `metrics.csv` and the tables.
    pub const fn name(self) -> &'static str {
        match self {
            Stream::Reference => "none",
            Stream::Smooth => "stab",
            Stream::Saccade => "sacc",
            Stream::TrueSingle => "gt1",
            Stream::TrueAveraged => "gt6",
            Stream::TrueSingleOnePass => "gt1s",
            Stream::TrueAveragedOnePass => "gt6s",
            Stream::EstimatedAveragedOnePass => "est6s",
            Stream::Vidstab => "vidstab",
            Stream::VidstabTripod => "vidstab-tripod",
        }
    }
}

impl std::fmt::Display for Stream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One row of `results.json` (one sequence, one stream).
#[derive(Debug, Clone, Serialize)]
pub struct SequenceResult {
    /// Sequence name.
    pub name: String,
    /// The stream measured.
    pub mode: Stream,
    /// Mean over frames of the RMS normal flow (5.16, px per frame at processing
    /// resolution).
    pub nf_rms: Option<f64>,
    /// Mean over frames of the RMS difference of consecutive frames (`[0, 1]`).
    pub di_rms: Option<f64>,
    /// Mean sharpness (RMS Sobel gradient over the 3 channels, intensity per pixel).
    pub sharpness: Option<f64>,
    /// Mean valid pixels (%).
    pub valid_pct: Option<f64>,
    /// Angular-velocity RMS (deg/s): ground truth (frame-based) for `none`, the estimate
    /// for `stab`/`sacc`.
    pub w_rms_dps: Option<f64>,
    /// The view's angular-velocity RMS (deg/s).
    pub w_view_rms_dps: Option<f64>,
    /// RMS angle between estimated and true `R_0i` (deg).
    pub orientation_error_deg_rms: Option<f64>,
    /// Largest such angle (deg).
    pub orientation_error_deg_max: Option<f64>,
    /// RMS over frames of the error of the frame-to-frame rotation,
    /// `|log((R̂_{0,i-1}^T R̂_{0,i})^T R_{0,i-1}^T R_{0,i})|` (deg): the estimator's error
    /// without the drift that accumulates over the sequence.
    pub frame_rotation_error_deg_rms: Option<f64>,
    /// Frames measured.
    pub frames: usize,
    /// Stabilizer speed on this sequence (frames per second of `push_into` time).
    pub fps: Option<f64>,
    /// Frames whose rotation solve did not end usable.
    pub track_failures: usize,
    /// Mean Gauss–Newton iterations of the rotation solve per frame (all pyramid levels).
    pub lk_iterations_mean: Option<f64>,
    /// Saccades (saccade mode).
    pub saccades: usize,
}

impl SequenceResult {
    /// The row of one stream's metrics (5.4.2) alone: the estimator's fields (orientation
    /// errors, speed, failures, saccades) empty; callers that have them fill them in.
    pub(super) fn from_metrics(name: &str, mode: Stream, metrics: &SequenceMetrics) -> Self {
        let s = metrics.summary();
        Self {
            name: name.to_string(),
            mode,
            nf_rms: s.normal_flow_rms_px,
            di_rms: s.rms_difference,
            sharpness: s.sharpness,
            valid_pct: s.valid_fraction.map(|v| 100.0 * v),
            w_rms_dps: s.angular_velocity_rms_dps,
            w_view_rms_dps: s.view_angular_velocity_rms_dps,
            orientation_error_deg_rms: None,
            orientation_error_deg_max: None,
            frame_rotation_error_deg_rms: None,
            frames: s.frames,
            fps: None,
            track_failures: 0,
            lk_iterations_mean: None,
            saccades: 0,
        }
    }
}

/// Ground-truth properties of one rendered sequence.
#[derive(Debug, Clone, Serialize)]
pub struct SequenceTruth {
    /// Sequence name.
    pub name: String,
    /// Table 5.1 or 5.2.
    pub table: u8,
    /// Frame-based angular-velocity RMS of the true orientation (deg/s).
    pub w_true_rms_dps: f64,
    /// Speed RMS (m/s).
    pub speed_rms_mps: f64,
    /// Wing-beat frequency (Hz; none for Hand).
    pub flap_freq_hz: Option<f64>,
}

/// The vidstab comparison.
#[derive(Debug, Clone, Serialize)]
pub struct VidstabComparison {
    /// The sequence.
    pub sequence: String,
    /// The commands run (exact).
    pub commands: Vec<String>,
    /// The metrics of none / stab / sacc / vidstab on the same frames.
    pub rows: Vec<SequenceResult>,
    /// How the frames were compared.
    pub note: String,
}

/// Everything `results.json` holds.
#[derive(Debug, Clone, Serialize)]
pub struct BenchmarkReport {
    /// The binary.
    pub binary: &'static str,
    /// The machine.
    pub machine: String,
    /// Seed.
    pub seed: u64,
    /// Quick settings?
    pub quick: bool,
    /// Rendering settings.
    pub render: RenderSettings,
    /// Stabilizer parameters (smooth; saccade differs only in `mode`).
    pub params: StabilizerParams,
    /// One row per sequence and stream.
    pub sequences: Vec<SequenceResult>,
    /// Ground truth per sequence.
    pub truth: Vec<SequenceTruth>,
    /// Smooth-mode stabilizer speed over all sequences (fps).
    pub fps_stab: f64,
    /// Saccade-mode stabilizer speed over all sequences (fps).
    pub fps_sacc: f64,
    /// The headline figures.
    pub headlines: Vec<Headline>,
    /// The vidstab comparison, when run.
    pub vidstab: Option<VidstabComparison>,
    /// How "none" is measured.
    pub baseline_note: &'static str,
    /// Whether the sequences were flown without translation.
    pub rotation_only: bool,
}

/// The rendering settings as JSON: the world's [`BenchmarkConfig`], its fields at the top
/// level, and the lens it implies.
#[derive(Debug, Clone, Serialize)]
pub struct RenderSettings {
    /// The world's settings (width, height, fps, duration_s, supersample, noise_sigma,
    /// corrupted_rows_per_frame, readout_s, texel_scale, exposure_s, exposure_samples).
    #[serde(flatten)]
    pub config: BenchmarkConfig,
    /// The fisheye (`fx, fy, cx, cy, k1..k4`).
    pub camera: String,
}
