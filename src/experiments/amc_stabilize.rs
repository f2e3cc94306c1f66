//! Chapter 5: Artificial Microsaccade Compensation on the synthetic flight benchmark
//! (Tables 5.1 and 5.2, Fig. 5.4), on real inputs (a video, a folder of frames, an MCAP
//! image topic), and against ffmpeg's vidstab.
//!
//! **Benchmark** ([`run_benchmark`]): each sequence of
//! [`embodied_sim::flight_benchmark`] is rendered frame by frame (never held in memory)
//! and fed to two stabilizers, smooth and saccade ([`amc_stabilize::Stabilizer`] with the
//! dissertation's parameters: 4x downsampling, 12.5% margins, `N_track = 5`,
//! `N_avg = 6`, `a = 2 dt`, `b = 40 dt`, re-centre below 90% valid). The metrics of
//! section 5.4.2 ([`amc_stabilize::metrics`]) are taken on three streams of the same
//! size and field of view:
//!
//! - **none**: the input box-downsampled by the same factor, undistorted to the same
//!   pinhole virtual camera and cropped by the same margins as the stabilizer's output,
//!   i.e. the output the stabilizer would give with every stabilizing rotation the
//!   identity and no averaging. This is the fair baseline: same resolution, same
//!   undistortion, same crop, so NF RMS, sharpness and `ΔI` differ only by the
//!   stabilization;
//! - **stab**: the smooth-mode output; **sacc**: the saccade-mode output.
//!
//! Frames are rendered with the benchmark's 8 ms exposure (motion blur; `exposure_s` 0
//! renders instantaneous frames). With [`BenchmarkOptions::oracle`] the sharpness loss is
//! decomposed into resampling, averaging with true rotations and estimation (streams
//! `gt1`, `gt6`, `gt1s`, `gt6s`, `est6s`: [`SHARPNESS_NOTE`], [`sharpness_text`]).
//!
//! Orientation error: per frame, the angle of `R̂_0i^T R_0i` between the estimate and the
//! ground truth (camera rotation relative to frame 0 at the frames' middle rows), RMS over
//! the frames. Speed (`fps_stab`, `fps_sacc`): frames over the time spent in
//! `Stabilizer::push_into` alone (rendering and metrics excluded), one thread.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use amc_stabilize::metrics::{FrameMetrics, SequenceMetrics};
use amc_stabilize::warp::{PixelMap, remap_rgb_into, source_from_output_matrix, warp_rgb_into};
use amc_stabilize::{Mode, OutputSize, StabilizedFrame, Stabilizer, StabilizerParams};
use anyhow::{Context, Result, bail};
use embodied_core::camera::{Camera, UndistortMap};
use embodied_core::image::{Image, RgbImage};
use embodied_core::so3;
use embodied_sim::flight_benchmark::{BenchmarkConfig, FlightSequence, SEQUENCES, SequenceSpec};
use hal::msg::FrameImage;
use indicatif::ProgressBar;
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use rayon::prelude::*;
use serde::Serialize;

use super::{Headline, Settings};
use crate::plot::{Figure, Panel, Series};
use crate::report::{Table, machine_description, mean, progress, write_json};

/// The dissertation's figures of one sequence (Tables 5.1, 5.2).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct DissertationRow {
    /// Sequence name.
    pub name: &'static str,
    /// NF RMS (px): none, stab, sacc.
    pub nf: [f64; 3],
    /// `ΔI_j` RMS: none, stab, sacc.
    pub di: [f64; 3],
    /// Sharpness: none, stab, sacc.
    pub sharpness: [f64; 3],
    /// Valid pixels (%): none, stab, sacc.
    pub valid: [f64; 3],
    /// Image-based ω RMS (deg/s).
    pub w_image: f64,
    /// ω^view RMS (deg/s): stab, sacc.
    pub w_view: [f64; 2],
}

const fn row(
    name: &'static str,
    nf: [f64; 3],
    di: [f64; 3],
    sharpness: [f64; 3],
    valid: [f64; 2],
    w_image: f64,
    w_view: [f64; 2],
) -> DissertationRow {
    DissertationRow {
        name,
        nf,
        di,
        sharpness,
        valid: [100.0, valid[0], valid[1]],
        w_image,
        w_view,
    }
}

/// Tables 5.1 and 5.2 of the dissertation.
pub const DISSERTATION: [DissertationRow; 15] = [
    row(
        "UD",
        [1.047, 0.598, 0.129],
        [0.075, 0.032, 0.009],
        [0.056, 0.050, 0.050],
        [100.0, 97.8],
        85.0,
        [32.0, 21.0],
    ),
    row(
        "LR",
        [1.106, 0.739, 0.155],
        [0.080, 0.041, 0.010],
        [0.055, 0.049, 0.048],
        [99.8, 97.4],
        97.0,
        [50.0, 44.0],
    ),
    row(
        "FB",
        [1.077, 0.801, 0.157],
        [0.070, 0.038, 0.010],
        [0.050, 0.045, 0.045],
        [99.7, 97.6],
        88.0,
        [43.0, 39.0],
    ),
    row(
        "Yaw",
        [1.168, 0.959, 0.207],
        [0.089, 0.062, 0.014],
        [0.054, 0.046, 0.048],
        [97.1, 96.8],
        157.0,
        [130.0, 129.0],
    ),
    row(
        "Circle1",
        [1.082, 0.855, 0.169],
        [0.073, 0.049, 0.011],
        [0.052, 0.046, 0.047],
        [99.2, 97.2],
        128.0,
        [99.0, 97.0],
    ),
    row(
        "Circle2",
        [1.085, 0.810, 0.175],
        [0.076, 0.040, 0.011],
        [0.052, 0.046, 0.045],
        [99.9, 97.4],
        93.0,
        [48.0, 42.0],
    ),
    row(
        "FF1",
        [1.120, 0.874, 0.182],
        [0.083, 0.049, 0.012],
        [0.053, 0.047, 0.047],
        [99.4, 97.2],
        107.0,
        [71.0, 66.0],
    ),
    row(
        "FF2",
        [1.102, 0.876, 0.174],
        [0.079, 0.048, 0.011],
        [0.053, 0.046, 0.047],
        [99.4, 97.1],
        105.0,
        [70.0, 65.0],
    ),
    row(
        "FF3",
        [1.155, 0.973, 0.197],
        [0.080, 0.053, 0.012],
        [0.051, 0.045, 0.046],
        [99.1, 97.2],
        124.0,
        [87.0, 89.0],
    ),
    row(
        "Hand",
        [1.025, 0.912, 0.103],
        [0.078, 0.062, 0.007],
        [0.056, 0.051, 0.051],
        [99.2, 96.7],
        92.0,
        [82.0, 75.0],
    ),
    row(
        "Hall",
        [1.026, 0.554, 0.229],
        [0.048, 0.018, 0.009],
        [0.047, 0.042, 0.041],
        [100.0, 97.3],
        80.0,
        [24.0, 17.0],
    ),
    row(
        "Stairs",
        [1.104, 0.694, 0.231],
        [0.073, 0.029, 0.011],
        [0.053, 0.045, 0.045],
        [100.0, 98.0],
        99.0,
        [39.0, 32.0],
    ),
    row(
        "Atrium1",
        [1.053, 0.734, 0.170],
        [0.078, 0.043, 0.010],
        [0.054, 0.047, 0.047],
        [99.7, 97.7],
        101.0,
        [57.0, 49.0],
    ),
    row(
        "Atrium2",
        [1.119, 0.853, 0.192],
        [0.079, 0.048, 0.010],
        [0.053, 0.046, 0.046],
        [99.5, 97.4],
        110.0,
        [63.0, 58.0],
    ),
    row(
        "Lab",
        [1.052, 0.574, 0.203],
        [0.078, 0.033, 0.012],
        [0.060, 0.053, 0.052],
        [100.0, 97.6],
        80.0,
        [32.0, 22.0],
    ),
];

/// The dissertation's stabilizer speed at 320 x 180 (fps, Atrium2): smooth, saccade.
pub const DISSERTATION_FPS: [f64; 2] = [67.0, 77.0];

/// The three streams measured per sequence.
pub const MODES: [&str; 3] = ["none", "stab", "sacc"];

/// Settings of [`run_benchmark`].
#[derive(Debug, Clone)]
pub struct BenchmarkOptions {
    /// Small settings: two sequences (FF2, Hall) of 2 s at 640 x 360, downsampled 2x to
    /// the same 320 x 180 processing resolution.
    pub quick: bool,
    /// Seed of scenes, flights, noise and corrupted rows.
    pub seed: u64,
    /// Output folder.
    pub out: PathBuf,
    /// Sequences to run (names; empty = all fifteen, or the quick pair).
    pub sequences: Vec<String>,
    /// Overrides the sequence length (s).
    pub duration_s: Option<f64>,
    /// The sequence plotted like Fig. 5.4 (default FF2 when run, else the first).
    pub plot_sequence: Option<String>,
    /// Writes the plotted sequence's input, smooth and saccade outputs side by side as
    /// `<name>_side_by_side.mp4` (needs ffmpeg).
    pub write_video: bool,
    /// Also runs ffmpeg's vidstab on the plotted sequence and compares.
    pub compare_vidstab: bool,
    /// vidstabtransform `smoothing` (frames each side).
    pub vidstab_smoothing: usize,
    /// Shows a progress bar on stderr.
    pub progress: bool,
    /// Flies every sequence without translation (pure rotation: the model of (5.4)
    /// holds exactly up to the rolling shutter), to separate the estimator's error from
    /// translation-induced drift.
    pub rotation_only: bool,
    /// Overrides the rendered width (height = 9/16 of it; processing = width / 320
    /// downsampling, at least 1), for fast smoke tests.
    pub width: Option<usize>,
    /// Overrides the texture coarseness (>= 1; see `BenchmarkConfig::texel_scale`).
    pub texel_scale: Option<f64>,
    /// Overrides the exposure time (s; 0 = instantaneous rows, no motion blur; see
    /// `BenchmarkConfig::exposure_s`).
    pub exposure_s: Option<f64>,
    /// Overrides the temporal samples per exposure.
    pub exposure_samples: Option<usize>,
    /// Overrides the rolling-shutter readout (s; 0 = global shutter).
    pub readout_s: Option<f64>,
    /// Gives the stabilizer the simulated camera's readout time
    /// (`StabilizerParams::rolling_shutter_readout_s`), so it estimates each frame's
    /// middle-row rotation and readout angular velocity (not in the dissertation; default
    /// off: Algorithm 1).
    pub rolling_shutter_model: bool,
    /// Overrides the mean corrupted rows per frame.
    pub corrupted_rows_per_frame: Option<f64>,
    /// Also measures the sharpness decomposition streams `gt1` (the current frame warped
    /// by its true rotation to a view filtered from the true orientations) and `gt6` (the
    /// last `N_avg` frames so warped and averaged): see [`SHARPNESS_NOTE`].
    pub oracle: bool,
}

impl BenchmarkOptions {
    /// The options `reproduce` uses.
    pub fn from_settings(settings: &Settings) -> Self {
        Self {
            quick: settings.quick,
            seed: settings.seed,
            out: settings.out.clone(),
            sequences: Vec::new(),
            duration_s: None,
            plot_sequence: None,
            write_video: false,
            compare_vidstab: false,
            vidstab_smoothing: 30,
            progress: true,
            rotation_only: false,
            width: None,
            texel_scale: None,
            exposure_s: None,
            exposure_samples: None,
            readout_s: None,
            rolling_shutter_model: false,
            corrupted_rows_per_frame: None,
            oracle: false,
        }
    }
}

/// One row of `results.json` (one sequence, one stream).
#[derive(Debug, Clone, Serialize)]
pub struct SequenceResult {
    /// Sequence name.
    pub name: String,
    /// `none`, `stab`, `sacc` (or `vidstab`).
    pub mode: String,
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
    fn from_metrics(name: &str, mode: &str, metrics: &SequenceMetrics) -> Self {
        let s = metrics.summary();
        Self {
            name: name.to_string(),
            mode: mode.to_string(),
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

/// [`BenchmarkConfig`] as JSON.
#[derive(Debug, Clone, Serialize)]
pub struct RenderSettings {
    /// Width (px).
    pub width: usize,
    /// Height (px).
    pub height: usize,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Length of a sequence (s).
    pub duration_s: f64,
    /// Rays per pixel per axis.
    pub supersample: usize,
    /// Noise sigma (`[0, 1]`).
    pub noise_sigma: f32,
    /// Mean corrupted rows per frame.
    pub corrupted_rows_per_frame: f64,
    /// Rolling-shutter readout (s).
    pub readout_s: f64,
    /// Texture coarseness factor.
    pub texel_scale: f64,
    /// Exposure time per row (s; 0 = instantaneous, no motion blur).
    pub exposure_s: f64,
    /// Temporal samples per exposure.
    pub exposure_samples: usize,
    /// The fisheye (`fx, fy, cx, cy, k1..k4`).
    pub camera: String,
}

const BASELINE_NOTE: &str = "none = input box-downsampled by the stabilizer's factor, undistorted to its pinhole virtual camera and cropped by its margins (the stabilizer's output with identity stabilizing rotations and no averaging): same size and field of view as stab/sacc";

/// The unstabilized reference stream: downsample, undistort, crop (see the module docs).
pub struct Reference {
    downsample: usize,
    small: RgbImage,
    undistort: Option<UndistortMap>,
    undistorted: RgbImage,
    crop: PixelMap,
    /// The reference frame (output size).
    pub image: RgbImage,
    /// Its valid mask.
    pub valid: Image<u8>,
}

impl Reference {
    /// The reference of `stab` (processing-size output) for frames of `camera`.
    ///
    /// # Errors
    /// On camera models the undistortion cannot handle.
    pub fn new(camera: &Camera, stab: &Stabilizer) -> Result<Self> {
        let ds = stab.params().downsample;
        let (pw, ph) = stab.processing_size();
        let small_model = camera.model().box_downsampled(ds)?;
        let proc = *stab.processing_camera();
        let undistort = if camera.model().as_pinhole().is_none() {
            Some(UndistortMap::new(
                &Camera::new(pw, ph, small_model)?,
                &Camera::new(pw, ph, proc)?,
                None,
            )?)
        } else {
            None
        };
        let (ow, oh) = stab.output_size();
        let crop = PixelMap::new(&source_from_output_matrix(
            &proc,
            &Rotation3::identity(),
            stab.output_camera(),
        ));
        Ok(Self {
            downsample: ds,
            small: RgbImage::new(pw, ph, [0; 3])?,
            undistort,
            undistorted: RgbImage::new(pw, ph, [0; 3])?,
            crop,
            image: RgbImage::new(ow, oh, [0; 3])?,
            valid: Image::new(ow, oh, 0u8)?,
        })
    }

    /// Computes the reference of `frame` into [`Reference::image`].
    ///
    /// # Errors
    /// On a frame of the wrong size.
    pub fn apply(&mut self, frame: &RgbImage) -> Result<()> {
        frame.downsample_box_into(self.downsample, &mut self.small)?;
        let src = match &self.undistort {
            Some(map) => {
                remap_rgb_into(&self.small, map, &mut self.undistorted, false)?;
                &self.undistorted
            }
            None => &self.small,
        };
        warp_rgb_into(src, &self.crop, &mut self.image, &mut self.valid, false)?;
        Ok(())
    }

    /// The last frame at processing resolution, distorted (box-downsampled only).
    pub fn downsampled(&self) -> &RgbImage {
        &self.small
    }

    /// The last frame at processing resolution, undistorted, before the crop.
    pub fn uncropped(&self) -> &RgbImage {
        if self.undistort.is_some() {
            &self.undistorted
        } else {
            &self.small
        }
    }
}

/// How the sharpness decomposition streams are made.
pub const SHARPNESS_NOTE: &str = "gt1 = the current frame's unstabilized reference image before the crop (downsampled, undistorted) warped by its true rotation (middle row) to a view that the stabilizer's SO(3) filter (5.11) computes from the TRUE orientations, bilinear like the stabilizer: none -> gt1 is the resampling loss; gt6 = the last N_avg such warps averaged (5.14): gt1 -> gt6 is the loss of averaging perfectly estimated global rotations (rolling shutter within frames, translation parallax, noise); gt6 -> stab adds the estimation error (and the estimated view); gt1s/gt6s = gt1/gt6 sampling the distorted downsampled frame ONCE per output pixel (the rotated ray projected through the fisheye) instead of undistorting first and warping the undistorted frame (two bilinear passes); est6s = the stabilizer's own estimates and view rendered that way (since the single-pass fisheye output path, this is what the stabilizer itself outputs: est6s equals stab up to the map interpolation)";

/// The sharpness decomposition streams (see [`SHARPNESS_NOTE`]).
pub const ORACLE_STREAMS: [&str; 5] = ["gt1", "gt6", "gt1s", "gt6s", "est6s"];

/// The sharpness decomposition streams' state (see [`SHARPNESS_NOTE`]).
struct Oracle {
    filter: amc_stabilize::ViewFilter,
    source_cam: embodied_core::camera::Pinhole,
    output_cam: embodied_core::camera::Pinhole,
    ring: Vec<RgbImage>,
    ring_r: Vec<Rotation3<f64>>,
    next: usize,
    len: usize,
    maps: Vec<PixelMap>,
    one: RgbImage,
    one_valid: Image<u8>,
    avg: RgbImage,
    avg_valid: Image<u8>,
    /// The distorted processing-resolution frames (single-resampling streams).
    raw: Vec<RgbImage>,
    raw_camera: Camera,
    single: [RgbImage; 2],
    single_valid: [Image<u8>; 2],
    est_r: Vec<Rotation3<f64>>,
    est_next: usize,
    est_img: RgbImage,
    est_valid: Image<u8>,
    metrics: [SequenceMetrics; 5],
}

/// Single-resampling average: output pixel `p` of `out_cam` averages the bilinear
/// samples of the distorted frames `raw[i]` at `cam.project(src_from_out[i] K_out^-1 p)`
/// (one resampling per frame, no intermediate undistorted image); `one` receives frame
/// `slot` alone. Valid where every frame covers the pixel.
#[allow(clippy::too_many_arguments)]
fn single_pass(
    raw: &[RgbImage],
    cam: &Camera,
    out_cam: &embodied_core::camera::Pinhole,
    src_from_out: &[Rotation3<f64>],
    slot: usize,
    mut one: Option<(&mut RgbImage, &mut Image<u8>)>,
    avg: &mut RgbImage,
    avg_valid: &mut Image<u8>,
) {
    let (ow, oh) = avg.dimensions();
    let o = out_cam;
    let to_u8 = |c: [f32; 3], n: usize| c.map(|v| (v / n as f32).round().clamp(0.0, 255.0) as u8);
    for y in 0..oh {
        for x in 0..ow {
            let ray = Vector3::new(
                (x as f64 - o.cx()) / o.fx(),
                (y as f64 - o.cy()) / o.fy(),
                1.0,
            );
            let mut acc = [0.0f32; 3];
            let mut n = 0usize;
            let mut all = true;
            let mut current = None;
            for (i, (img, r)) in raw.iter().zip(src_from_out).enumerate() {
                let sample = cam
                    .project(&(r * ray))
                    .ok()
                    .and_then(|px| bilinear_f32(img, px.x, px.y));
                match sample {
                    Some(c) => {
                        for k in 0..3 {
                            acc[k] += c[k];
                        }
                        n += 1;
                        if i == slot {
                            current = Some(c);
                        }
                    }
                    None => all = false,
                }
            }
            let idx = y * ow + x;
            if let Some((img, valid)) = one.as_mut() {
                img.as_mut_slice()[idx] = current.map_or([0; 3], |c| to_u8(c, 1));
                valid.as_mut_slice()[idx] = u8::from(current.is_some());
            }
            avg.as_mut_slice()[idx] = if n > 0 { to_u8(acc, n) } else { [0; 3] };
            avg_valid.as_mut_slice()[idx] = u8::from(all && n > 0);
        }
    }
}

/// Bilinear sample of `img` at `(u, v)` in floats (None outside the pixel centres' hull).
fn bilinear_f32(img: &RgbImage, u: f64, v: f64) -> Option<[f32; 3]> {
    let (w, h) = img.dimensions();
    if !(u >= 0.0 && v >= 0.0 && u <= (w - 1) as f64 && v <= (h - 1) as f64) {
        return None;
    }
    let (x0, y0) = (
        (u.floor() as usize).min(w - 2),
        (v.floor() as usize).min(h - 2),
    );
    let (fx, fy) = ((u - x0 as f64) as f32, (v - y0 as f64) as f32);
    let d = img.as_slice();
    let p = |x: usize, y: usize| d[y * w + x];
    let (a, b, c, e) = (p(x0, y0), p(x0 + 1, y0), p(x0, y0 + 1), p(x0 + 1, y0 + 1));
    Some([0, 1, 2].map(|k| {
        let top = f32::from(a[k]) * (1.0 - fx) + f32::from(b[k]) * fx;
        let bot = f32::from(c[k]) * (1.0 - fx) + f32::from(e[k]) * fx;
        top * (1.0 - fy) + bot * fy
    }))
}

impl Oracle {
    fn new(stab: &Stabilizer, camera: &Camera, fps: f64) -> Result<Self> {
        let p = stab.params();
        let raw_camera = Camera::new(
            stab.processing_size().0,
            stab.processing_size().1,
            camera.model().box_downsampled(p.downsample)?,
        )?;
        let (pw, ph) = stab.processing_size();
        let (ow, oh) = stab.output_size();
        let blank = RgbImage::new(pw, ph, [0; 3])?;
        Ok(Self {
            filter: amc_stabilize::ViewFilter::for_frame_period(
                1.0 / fps,
                p.alpha_a_per_dt,
                p.alpha_b_per_dt,
            )?,
            source_cam: *stab.processing_camera(),
            output_cam: *stab.output_camera(),
            ring: vec![blank.clone(); p.n_avg],
            ring_r: vec![Rotation3::identity(); p.n_avg],
            next: 0,
            len: 0,
            maps: Vec::with_capacity(p.n_avg),
            one: RgbImage::new(ow, oh, [0; 3])?,
            one_valid: Image::new(ow, oh, 0u8)?,
            avg: RgbImage::new(ow, oh, [0; 3])?,
            avg_valid: Image::new(ow, oh, 0u8)?,
            raw: vec![blank.clone(); p.n_avg],
            raw_camera,
            single: [
                RgbImage::new(ow, oh, [0; 3])?,
                RgbImage::new(ow, oh, [0; 3])?,
            ],
            single_valid: [Image::new(ow, oh, 0u8)?, Image::new(ow, oh, 0u8)?],
            est_r: vec![Rotation3::identity(); p.n_avg],
            est_next: 0,
            est_img: RgbImage::new(ow, oh, [0; 3])?,
            est_valid: Image::new(ow, oh, 0u8)?,
            metrics: [
                SequenceMetrics::new(fps)?,
                SequenceMetrics::new(fps)?,
                SequenceMetrics::new(fps)?,
                SequenceMetrics::new(fps)?,
                SequenceMetrics::new(fps)?,
            ],
        })
    }

    /// Pushes the reference's uncropped processing image with its true `R_0i`.
    fn push(
        &mut self,
        src: &RgbImage,
        raw: &RgbImage,
        q_true: &UnitQuaternion<f64>,
        est: Option<(Rotation3<f64>, Rotation3<f64>)>,
    ) -> Result<[FrameMetrics; 5]> {
        let r = q_true.to_rotation_matrix();
        let slot = self.next;
        self.ring[slot]
            .as_mut_slice()
            .copy_from_slice(src.as_slice());
        self.raw[slot]
            .as_mut_slice()
            .copy_from_slice(raw.as_slice());
        self.ring_r[slot] = r;
        self.next = (slot + 1) % self.ring.len();
        self.len = (self.len + 1).min(self.ring.len());
        self.filter.update(&r);
        let view = *self.filter.view();
        let map = |r_0i: &Rotation3<f64>| {
            PixelMap::new(&source_from_output_matrix(
                &self.source_cam,
                &(r_0i.inverse() * view),
                &self.output_cam,
            ))
        };
        let m1 = [map(&r)];
        amc_stabilize::averaging::direct_into(
            std::slice::from_ref(&self.ring[slot]),
            &m1,
            &mut self.one,
            &mut self.one_valid,
            false,
        )?;
        self.maps.clear();
        for r_0i in &self.ring_r[..self.len] {
            self.maps.push(map(r_0i));
        }
        amc_stabilize::averaging::direct_into(
            &self.ring[..self.len],
            &self.maps,
            &mut self.avg,
            &mut self.avg_valid,
            false,
        )?;
        let rs: Vec<Rotation3<f64>> = self.ring_r[..self.len]
            .iter()
            .map(|r_0i| r_0i.inverse() * view)
            .collect();
        let [s1, s6] = &mut self.single;
        let [v1, v6] = &mut self.single_valid;
        single_pass(
            &self.raw[..self.len],
            &self.raw_camera,
            &self.output_cam,
            &rs,
            slot,
            Some((s1, v1)),
            s6,
            v6,
        );
        // est6s: the stabilizer's own estimates and view, single resampling.
        let mut est_row = None;
        if let Some((q_est, q_view)) = est {
            let slot_e = self.est_next;
            self.est_r[slot_e] = q_est;
            self.est_next = (slot_e + 1) % self.est_r.len();
            let len = self.len;
            let rs: Vec<Rotation3<f64>> = self.est_r[..len]
                .iter()
                .map(|r_0i| r_0i.inverse() * q_view)
                .collect();
            single_pass(
                &self.raw[..len],
                &self.raw_camera,
                &self.output_cam,
                &rs,
                slot,
                None,
                &mut self.est_img,
                &mut self.est_valid,
            );
            est_row = Some(self.metrics[4].push(
                &self.est_img,
                Some(&self.est_valid),
                Some(so3::quat_to_wxyz(&so3::rotation_to_quat(&q_est))),
                Some(so3::quat_to_wxyz(&so3::rotation_to_quat(&q_view))),
            )?);
        }
        let q = Some(wxyz(q_true));
        let v = Some(so3::quat_to_wxyz(&so3::rotation_to_quat(&view)));
        Ok([
            self.metrics[0].push(&self.one, Some(&self.one_valid), q, v)?,
            self.metrics[1].push(&self.avg, Some(&self.avg_valid), q, v)?,
            self.metrics[2].push(&self.single[0], Some(&self.single_valid[0]), q, v)?,
            self.metrics[3].push(&self.single[1], Some(&self.single_valid[1]), q, v)?,
            est_row.unwrap_or_default(),
        ])
    }
}

fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    so3::quat_to_wxyz(q)
}

fn angle_between_deg(a: [f64; 4], b: &UnitQuaternion<f64>) -> f64 {
    match so3::quat_from_wxyz(a) {
        Ok(qa) => (qa.inverse() * b).angle().to_degrees(),
        Err(_) => f64::NAN,
    }
}

/// Per-frame series kept for the Fig. 5.4 plot.
#[derive(Debug, Default, Clone)]
struct PlotData {
    t: Vec<f64>,
    m: [Vec<FrameMetrics>; 3],
    w_true: Vec<f64>,
    err_deg: Vec<f64>,
    est_rotvec_deg: Vec<Vector3<f64>>,
    view_rotvec_deg: Vec<Vector3<f64>>,
    sacc_view_rotvec_deg: Vec<Vector3<f64>>,
    true_rotvec_deg: Vec<Vector3<f64>>,
}

/// The accumulators of one mode.
struct ModeRun {
    stab: Option<Stabilizer>,
    out: Option<StabilizedFrame>,
    metrics: SequenceMetrics,
    time: Duration,
    err2: f64,
    err_max: f64,
    n_err: usize,
    prev_est: Option<UnitQuaternion<f64>>,
    rel2: f64,
    n_rel: usize,
    failures: usize,
    lk_iterations: usize,
    saccades: usize,
}

/// The benchmark's stabilizer: defaults, on the calling thread only (`parallel: false`),
/// so `fps_stab` / `fps_sacc` are one-core figures like the goal's; `readout_s > 0` with
/// `--rolling-shutter-model`.
fn params_for(mode: Mode, quick_downsample: usize, readout_s: f64) -> StabilizerParams {
    StabilizerParams {
        mode,
        downsample: quick_downsample,
        parallel: false,
        rolling_shutter_readout_s: readout_s,
        ..StabilizerParams::default()
    }
}

/// The readout time the benchmark's stabilizer is given (0 without
/// `--rolling-shutter-model`).
fn stabilizer_readout_s(opts: &BenchmarkOptions, config: &BenchmarkConfig) -> f64 {
    if opts.rolling_shutter_model {
        config.readout_s
    } else {
        0.0
    }
}

fn sequences_to_run(opts: &BenchmarkOptions) -> Result<Vec<SequenceSpec>> {
    if opts.sequences.is_empty() {
        if opts.quick {
            return Ok(SEQUENCES
                .iter()
                .filter(|s| s.name == "FF2" || s.name == "Hall")
                .copied()
                .collect());
        }
        return Ok(SEQUENCES.to_vec());
    }
    opts.sequences
        .iter()
        .map(|n| {
            embodied_sim::flight_benchmark::sequence(n).with_context(|| {
                format!(
                    "unknown sequence `{n}`; the benchmark has {}",
                    SEQUENCES
                        .iter()
                        .map(|s| s.name)
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            })
        })
        .collect()
}

fn config_for(opts: &BenchmarkOptions) -> BenchmarkConfig {
    let mut c = if opts.quick {
        BenchmarkConfig::quick()
    } else {
        BenchmarkConfig::full()
    };
    if let Some(d) = opts.duration_s {
        c.duration_s = d;
    }
    if let Some(w) = opts.width {
        c.width = w;
        c.height = (w * 9).div_ceil(16);
    }
    if let Some(t) = opts.texel_scale {
        c.texel_scale = t;
    }
    if let Some(e) = opts.exposure_s {
        c.exposure_s = e;
    }
    if let Some(k) = opts.exposure_samples {
        c.exposure_samples = k;
    }
    if let Some(r) = opts.readout_s {
        c.readout_s = r;
    }
    if let Some(r) = opts.corrupted_rows_per_frame {
        c.corrupted_rows_per_frame = r;
    }
    c
}

/// What the side-by-side video shows.
struct SideBySide {
    writer: hal::video::VideoWriter,
    /// The RGB canvas: [`SIDE_BY_SIDE_LABELS`] in a strip of [`CAPTION_PX`] rows, drawn
    /// once, above the three panels.
    frame: FrameImage,
}

/// Rows of the caption strip above the side-by-side panels (even, so that the
/// `yuv420p` video keeps every row).
const CAPTION_PX: usize = 20;

/// The side-by-side video's panels, left to right.
const SIDE_BY_SIDE_LABELS: [&str; 3] = ["input", "smooth (5.11)", "saccade (5.15)"];

impl SideBySide {
    fn new(path: &Path, w: usize, h: usize, fps: f64) -> Result<Self> {
        let writer = hal::video::VideoWriter::create_with(
            path,
            3 * w,
            h + CAPTION_PX,
            fps,
            hal::video::ColorMode::Rgb,
            &hal::video::Encoding::playable_h264(),
            &hal::video::Ffmpeg::default(),
        )?;
        let mut canvas = RgbImage::new(3 * w, h + CAPTION_PX, [0; 3])?;
        let strip = crate::plot::caption_strip(
            (u32::try_from(3 * w)?, CAPTION_PX as u32),
            &SIDE_BY_SIDE_LABELS,
        )?;
        for (px, c) in canvas.as_mut_slice().iter_mut().zip(strip.chunks_exact(3)) {
            *px = [c[0], c[1], c[2]];
        }
        Ok(Self {
            writer,
            frame: FrameImage::Rgb(canvas),
        })
    }

    fn write(&mut self, parts: [&RgbImage; 3]) -> Result<()> {
        let FrameImage::Rgb(canvas) = &mut self.frame else {
            bail!("internal: the side-by-side canvas is not RGB");
        };
        let (cw, ch) = canvas.dimensions();
        for (k, img) in parts.iter().enumerate() {
            let (w, h) = img.dimensions();
            for y in 0..h.min(ch.saturating_sub(CAPTION_PX)) {
                let src = &img.as_slice()[y * w..(y + 1) * w];
                let row = (y + CAPTION_PX) * cw;
                let Some(dst) = canvas
                    .as_mut_slice()
                    .get_mut(row + k * w..row + (k + 1) * w)
                else {
                    bail!("internal: side-by-side panel {k} is wider than its third of the canvas");
                };
                dst.copy_from_slice(src);
            }
        }
        self.writer.write(&self.frame)?;
        Ok(())
    }
}

/// What [`run_sequence`] returns: rows, truth, plot data, push times (smooth, saccade)
/// and frames.
type SequenceRun = (
    Vec<SequenceResult>,
    SequenceTruth,
    Option<PlotData>,
    [Duration; 2],
    usize,
);

/// Runs one sequence through none / smooth / saccade, appending to `csv`.
#[allow(clippy::too_many_arguments)]
fn run_sequence(
    spec: &SequenceSpec,
    config: &BenchmarkConfig,
    seed: u64,
    downsample: usize,
    stab_readout_s: f64,
    plot: bool,
    rotation_only: bool,
    oracle: bool,
    video: Option<&Path>,
    csv: &mut String,
    progress: &ProgressBar,
) -> Result<SequenceRun> {
    let seq = FlightSequence::new(spec, config, seed)?;
    let seq = if rotation_only {
        seq.rotation_only()
    } else {
        seq
    };
    let cam = *seq.camera();
    let fps = seq.fps();
    let mut runs: Vec<ModeRun> = Vec::new();
    for mode in [None, Some(Mode::Smooth), Some(Mode::Saccade)] {
        let stab = match mode {
            Some(m) => Some(Stabilizer::new(
                cam,
                fps,
                params_for(m, downsample, stab_readout_s),
            )?),
            None => None,
        };
        let out = stab.as_ref().map(Stabilizer::output_buffer);
        runs.push(ModeRun {
            stab,
            out,
            metrics: SequenceMetrics::new(fps)?,
            time: Duration::ZERO,
            err2: 0.0,
            err_max: 0.0,
            n_err: 0,
            prev_est: None,
            rel2: 0.0,
            n_rel: 0,
            failures: 0,
            lk_iterations: 0,
            saccades: 0,
        });
    }
    let mut reference = match &runs[1].stab {
        Some(s) => Reference::new(&cam, s)?,
        None => bail!("internal: no smooth stabilizer"),
    };
    let mut oracle = match (&runs[1].stab, oracle) {
        (Some(s), true) => Some(Oracle::new(s, &cam, fps)?),
        _ => None,
    };
    let mut plot_data = plot.then(PlotData::default);
    let mut side = match video {
        Some(p) => {
            let (w, h) = reference.image.dimensions();
            Some(SideBySide::new(p, w, h, fps)?)
        }
        None => None,
    };
    let n = seq.num_frames();
    let chunk = 2 * rayon::current_num_threads().max(1);
    let mut i0 = 0;
    let mut prev_q: Option<UnitQuaternion<f64>> = None;
    let mut w_true2 = 0.0;
    while i0 < n {
        let i1 = (i0 + chunk).min(n);
        let frames: Vec<_> = (i0..i1)
            .into_par_iter()
            .map(|i| seq.render(i))
            .collect::<Result<Vec<_>, _>>()?;
        for f in frames {
            let q_true = f.orientation_0i;
            let prev_true = prev_q;
            let w_true =
                prev_q.map(|p| so3::log_quat(&(p.inverse() * q_true)).norm().to_degrees() * fps);
            prev_q = Some(q_true);
            if let Some(w) = w_true {
                w_true2 += w * w;
            }
            reference.apply(&f.image)?;
            let mut rows: [FrameMetrics; 3] = Default::default();
            let mut errs = [f64::NAN; 3];
            for (k, run) in runs.iter_mut().enumerate() {
                match (&mut run.stab, &mut run.out) {
                    (Some(stab), Some(out)) => {
                        let t = Instant::now();
                        stab.push_into(&f.image, out)?;
                        run.time += t.elapsed();
                        let e = angle_between_deg(out.orientation_wxyz, &q_true);
                        if let Ok(q_est) = so3::quat_from_wxyz(out.orientation_wxyz) {
                            if let (Some(pe), Some(pt)) = (run.prev_est, prev_true) {
                                let d_est = pe.inverse() * q_est;
                                let d_true = pt.inverse() * q_true;
                                let r = (d_est.inverse() * d_true).angle().to_degrees();
                                run.rel2 += r * r;
                                run.n_rel += 1;
                            }
                            run.prev_est = Some(q_est);
                        }
                        errs[k] = e;
                        run.err2 += e * e;
                        run.err_max = run.err_max.max(e);
                        run.n_err += 1;
                        if !out.track.is_usable() {
                            run.failures += 1;
                        }
                        run.lk_iterations += out.track_iterations;
                        if out.saccade {
                            run.saccades += 1;
                        }
                        rows[k] = run.metrics.push(
                            &out.image,
                            Some(&out.valid),
                            Some(out.orientation_wxyz),
                            Some(out.view_wxyz),
                        )?;
                    }
                    _ => {
                        rows[k] = run.metrics.push(
                            &reference.image,
                            Some(&reference.valid),
                            Some(wxyz(&q_true)),
                            None,
                        )?;
                    }
                }
            }
            if let Some(o) = oracle.as_mut() {
                let est = runs[1].out.as_ref().and_then(|out| {
                    let q = so3::quat_from_wxyz(out.orientation_wxyz).ok()?;
                    let v = so3::quat_from_wxyz(out.view_wxyz).ok()?;
                    Some((q.to_rotation_matrix(), v.to_rotation_matrix()))
                });
                let r = o.push(reference.uncropped(), reference.downsampled(), &q_true, est)?;
                for (name, m) in ORACLE_STREAMS.iter().zip(r) {
                    let _ = writeln!(csv, "{},{},{},,", spec.name, name, m.csv_row());
                }
            }
            for (k, r) in rows.iter().enumerate() {
                let _ = writeln!(
                    csv,
                    "{},{},{},{},{}",
                    spec.name,
                    MODES[k],
                    r.csv_row(),
                    w_true.map(|w| format!("{w:.4}")).unwrap_or_default(),
                    if errs[k].is_finite() {
                        format!("{:.5}", errs[k])
                    } else {
                        String::new()
                    }
                );
            }
            if let Some(pd) = plot_data.as_mut() {
                pd.t.push(f.t_s);
                for (m, r) in pd.m.iter_mut().zip(rows) {
                    m.push(r);
                }
                pd.w_true.push(w_true.unwrap_or(f64::NAN));
                pd.err_deg.push(errs[1]);
                let rv = |q: [f64; 4]| {
                    so3::quat_from_wxyz(q)
                        .map(|q| so3::log_quat(&q).map(f64::to_degrees))
                        .unwrap_or_else(|_| Vector3::repeat(f64::NAN))
                };
                if let (Some(o1), Some(o2)) = (&runs[1].out, &runs[2].out) {
                    pd.est_rotvec_deg.push(rv(o1.orientation_wxyz));
                    pd.view_rotvec_deg.push(rv(o1.view_wxyz));
                    pd.sacc_view_rotvec_deg.push(rv(o2.view_wxyz));
                }
                pd.true_rotvec_deg
                    .push(so3::log_quat(&q_true).map(f64::to_degrees));
            }
            if let (Some(s), Some(o1), Some(o2)) = (side.as_mut(), &runs[1].out, &runs[2].out) {
                s.write([&reference.image, &o1.image, &o2.image])?;
            }
            progress.inc(1);
        }
        i0 = i1;
    }
    if let Some(s) = side {
        s.writer.finish()?;
    }
    let truth = SequenceTruth {
        name: spec.name.to_string(),
        table: spec.table,
        w_true_rms_dps: if n > 1 {
            (w_true2 / (n - 1) as f64).sqrt()
        } else {
            0.0
        },
        speed_rms_mps: seq.speed_rms_mps(),
        flap_freq_hz: seq.trajectory().flapping.as_ref().map(|f| f.freq_hz),
    };
    let mut results = Vec::new();
    for (k, run) in runs.iter().enumerate() {
        let has_stab = run.stab.is_some();
        results.push(SequenceResult {
            orientation_error_deg_rms: (run.n_err > 0)
                .then(|| (run.err2 / run.n_err as f64).sqrt()),
            orientation_error_deg_max: (run.n_err > 0).then_some(run.err_max),
            frame_rotation_error_deg_rms: (run.n_rel > 0)
                .then(|| (run.rel2 / run.n_rel as f64).sqrt()),
            fps: (has_stab && run.time > Duration::ZERO).then(|| n as f64 / run.time.as_secs_f64()),
            track_failures: run.failures,
            lk_iterations_mean: (run.n_err > 0)
                .then(|| run.lk_iterations as f64 / run.n_err as f64),
            saccades: run.saccades,
            ..SequenceResult::from_metrics(spec.name, MODES[k], &run.metrics)
        });
    }
    if let Some(o) = &oracle {
        for (name, m) in ORACLE_STREAMS.iter().zip(&o.metrics) {
            results.push(SequenceResult::from_metrics(spec.name, name, m));
        }
    }
    Ok((results, truth, plot_data, [runs[1].time, runs[2].time], n))
}

fn dissertation_row(name: &str) -> Option<&'static DissertationRow> {
    DISSERTATION.iter().find(|r| r.name == name)
}

fn field(r: &SequenceResult, metric: usize) -> Option<f64> {
    match metric {
        0 => r.nf_rms,
        1 => r.di_rms,
        2 => r.sharpness,
        3 => r.valid_pct,
        _ => None,
    }
}

fn diss_field(d: &DissertationRow, metric: usize, mode: usize) -> f64 {
    match metric {
        0 => d.nf[mode],
        1 => d.di[mode],
        2 => d.sharpness[mode],
        _ => d.valid[mode],
    }
}

/// The headline figures of a set of results.
pub fn headlines(
    results: &[SequenceResult],
    fps_stab: f64,
    fps_sacc: f64,
    quick: bool,
) -> Vec<Headline> {
    let by = |mode: &str| -> Vec<&SequenceResult> {
        results.iter().filter(|r| r.mode == mode).collect()
    };
    let (none, stab, sacc) = (by("none"), by("stab"), by("sacc"));
    let names: Vec<&str> = none.iter().map(|r| r.name.as_str()).collect();
    let diss: Vec<&DissertationRow> = names.iter().filter_map(|n| dissertation_row(n)).collect();
    let m =
        |rs: &[&SequenceResult], metric: usize| mean(rs.iter().filter_map(|r| field(r, metric)));
    let dm = |metric: usize, mode: usize| mean(diss.iter().map(|d| diss_field(d, metric, mode)));
    let ratio = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) if b > 0.0 => Some(a / b),
        _ => None,
    };
    let note = if quick {
        "quick settings (2 s sequences)"
    } else {
        ""
    };
    let check = |v: Option<f64>, f: &dyn Fn(f64) -> bool| v.map(f);
    let nf_stab = ratio(m(&stab, 0), m(&none, 0));
    let nf_sacc = ratio(m(&sacc, 0), m(&none, 0));
    let loss = ratio(m(&stab, 2), m(&none, 2)).map(|r| 100.0 * (1.0 - r));
    let d_loss = ratio(dm(2, 1), dm(2, 0)).map(|r| 100.0 * (1.0 - r));
    let err = {
        let e: Vec<f64> = stab
            .iter()
            .filter_map(|r| r.orientation_error_deg_rms.map(|e| e * e * r.frames as f64))
            .collect();
        let n: usize = stab.iter().map(|r| r.frames).sum();
        (n > 0 && !e.is_empty()).then(|| (e.iter().sum::<f64>() / n as f64).sqrt())
    };
    let rel = {
        let e: f64 = stab
            .iter()
            .filter_map(|r| {
                r.frame_rotation_error_deg_rms
                    .map(|e| e * e * r.frames as f64)
            })
            .sum();
        let n: usize = stab.iter().map(|r| r.frames).sum();
        (n > 0).then(|| (e / n as f64).sqrt())
    };
    vec![
        Headline::new(
            "NF RMS ratio stab/none",
            nf_stab,
            ratio(dm(0, 1), dm(0, 0)),
            "<= 0.75",
            check(nf_stab, &|v| v <= 0.75),
        )
        .note(note),
        Headline::new(
            "NF RMS ratio sacc/none",
            nf_sacc,
            ratio(dm(0, 2), dm(0, 0)),
            "<= 0.2",
            check(nf_sacc, &|v| v <= 0.2),
        )
        .note(note),
        Headline::new(
            "sharpness loss stab vs none (%)",
            loss,
            d_loss,
            "<= 12",
            check(loss, &|v| v <= 12.0),
        )
        .note(note),
        Headline::new(
            "valid pixels stab (%)",
            m(&stab, 3),
            dm(3, 1),
            ">= 99",
            check(m(&stab, 3), &|v| v >= 99.0),
        )
        .note(note),
        Headline::new(
            "valid pixels sacc (%)",
            m(&sacc, 3),
            dm(3, 2),
            ">= 97",
            check(m(&sacc, 3), &|v| v >= 97.0),
        )
        .note(note),
        Headline::new(
            "orientation error vs ground truth (deg RMS)",
            err,
            None,
            "< 0.2",
            check(err, &|v| v < 0.2),
        )
        .note(format!(
            "{note}{}absolute R_0i, includes drift from translation parallax",
            if note.is_empty() { "" } else { "; " }
        )),
        Headline::new(
            "frame-to-frame rotation error (deg RMS)",
            rel,
            None,
            "< 0.2",
            check(rel, &|v| v < 0.2),
        )
        .note(note),
        Headline::new(
            "stabilizer speed, smooth (fps)",
            Some(fps_stab),
            Some(DISSERTATION_FPS[0]),
            ">= 500",
            Some(fps_stab >= 500.0),
        )
        .note(if cfg!(debug_assertions) {
            "debug build: speed not meaningful"
        } else {
            "one thread, push_into only"
        }),
        Headline::new(
            "stabilizer speed, saccade (fps)",
            Some(fps_sacc),
            Some(DISSERTATION_FPS[1]),
            "",
            None,
        ),
    ]
}

fn fmt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "-".into())
}

/// The layout of Tables 5.1/5.2: metric x method rows, one column per sequence, each
/// cell `ours (dissertation)`.
pub fn tables_text(results: &[SequenceResult], truth: &[SequenceTruth]) -> String {
    let mut text = String::new();
    for table in [1u8, 2] {
        let names: Vec<&str> = truth
            .iter()
            .filter(|t| t.table == table)
            .map(|t| t.name.as_str())
            .collect();
        if names.is_empty() {
            continue;
        }
        let mut t = Table::new(
            ["Metric", "Method"]
                .into_iter()
                .map(String::from)
                .chain(names.iter().map(|n| n.to_string())),
        )
        .left_aligned(2);
        let get =
            |name: &str, mode: &str| results.iter().find(|r| r.name == name && r.mode == mode);
        let metric_names = ["NF RMS (px)", "dI RMS", "Sharpness", "Valid pix. (%)"];
        let digits = [3, 3, 4, 1];
        for (metric, mname) in metric_names.iter().enumerate() {
            for (k, mode) in MODES.iter().enumerate() {
                let mut cells = vec![
                    if k == 0 {
                        mname.to_string()
                    } else {
                        String::new()
                    },
                    mode.to_string(),
                ];
                for n in &names {
                    let ours = get(n, mode).and_then(|r| field(r, metric));
                    let d = dissertation_row(n).map(|d| diss_field(d, metric, k));
                    cells.push(format!(
                        "{} ({})",
                        fmt(ours, digits[metric]),
                        fmt(d, digits[metric])
                    ));
                }
                t.row(cells);
            }
        }
        // Angular velocities.
        let mut cells = vec!["w RMS (deg/s)".to_string(), "truth".to_string()];
        for n in &names {
            let w = truth
                .iter()
                .find(|t| t.name == *n)
                .map(|t| t.w_true_rms_dps);
            cells.push(format!(
                "{} ({})",
                fmt(w, 0),
                fmt(dissertation_row(n).map(|d| d.w_image), 0)
            ));
        }
        t.row(cells);
        let mut cells = vec![String::new(), "estimate".to_string()];
        for n in &names {
            cells.push(fmt(get(n, "stab").and_then(|r| r.w_rms_dps), 0));
        }
        t.row(cells);
        for (k, mode) in ["stab", "sacc"].iter().enumerate() {
            let mut cells = vec![
                if k == 0 {
                    "w_view RMS (deg/s)".to_string()
                } else {
                    String::new()
                },
                mode.to_string(),
            ];
            for n in &names {
                cells.push(format!(
                    "{} ({})",
                    fmt(get(n, mode).and_then(|r| r.w_view_rms_dps), 0),
                    fmt(dissertation_row(n).map(|d| d.w_view[k]), 0)
                ));
            }
            t.row(cells);
        }
        let mut cells = vec!["orient. err (deg)".to_string(), "stab".to_string()];
        for n in &names {
            cells.push(fmt(
                get(n, "stab").and_then(|r| r.orientation_error_deg_rms),
                3,
            ));
        }
        t.row(cells);
        let mut cells = vec![String::new(), "frame-to-frame".to_string()];
        for n in &names {
            cells.push(fmt(
                get(n, "stab").and_then(|r| r.frame_rotation_error_deg_rms),
                3,
            ));
        }
        t.row(cells);
        let mut cells = vec!["V RMS (m/s)".to_string(), "truth".to_string()];
        for n in &names {
            cells.push(fmt(
                truth.iter().find(|t| t.name == *n).map(|t| t.speed_rms_mps),
                3,
            ));
        }
        t.row(cells);
        let _ = writeln!(
            text,
            "Table 5.{table}: ours (dissertation), synthetic benchmark\n{}",
            t.render()
        );
    }
    text
}

/// The sharpness decomposition (needs the `gt1`/`gt6` rows of
/// [`BenchmarkOptions::oracle`]): per sequence the sharpness of none, gt1, gt6, stab and
/// the losses `1 - S_b / S_a` between consecutive streams, plus the totals over all
/// sequences, `1 - mean(S_b) / mean(S_a)` (the headline's formula).
pub fn sharpness_text(results: &[SequenceResult]) -> String {
    let streams = ["none", "gt1", "gt6", "gt1s", "gt6s", "stab", "est6s"];
    let get = |name: &str, mode: &str| {
        results
            .iter()
            .find(|r| r.name == name && r.mode == mode)
            .and_then(|r| r.sharpness)
    };
    let mut names: Vec<&str> = Vec::new();
    for r in results {
        if !names.contains(&r.name.as_str()) {
            names.push(&r.name);
        }
    }
    let mut t = Table::new([
        "sequence",
        "S none",
        "S gt1",
        "S gt6",
        "S gt1s",
        "S gt6s",
        "S stab",
        "S est6s",
        "resample (2 passes) %",
        "resample (1 pass) %",
        "avg true R %",
        "avg true R (1 pass) %",
        "estimation %",
        "total %",
        "total, 1 pass %",
    ]);
    let loss = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) if a > 0.0 => Some(100.0 * (1.0 - b / a)),
        _ => None,
    };
    let mut rows: Vec<(String, [Option<f64>; 7])> = names
        .iter()
        .map(|n| (n.to_string(), streams.map(|m| get(n, m))))
        .collect();
    let means = streams.map(|m| mean(names.iter().filter_map(|n| get(n, m))));
    rows.push(("mean".into(), means));
    for (name, s) in rows {
        t.row([
            name,
            fmt(s[0], 4),
            fmt(s[1], 4),
            fmt(s[2], 4),
            fmt(s[3], 4),
            fmt(s[4], 4),
            fmt(s[5], 4),
            fmt(s[6], 4),
            fmt(loss(s[0], s[1]), 1),
            fmt(loss(s[0], s[3]), 1),
            fmt(loss(s[1], s[2]), 1),
            fmt(loss(s[3], s[4]), 1),
            fmt(loss(s[2], s[5]), 1),
            fmt(loss(s[0], s[5]), 1),
            fmt(loss(s[0], s[6]), 1),
        ]);
    }
    format!(
        "Sharpness decomposition (loss = 1 - S_after / S_before; mean row: of the means; {})\n{}",
        "gt = true rotations; s = one resampling of the distorted frame",
        t.render()
    )
}

/// Renders the headline rows as a table.
pub fn headlines_text(h: &[Headline]) -> String {
    let mut t = Table::new(["figure", "ours", "dissertation", "goal", "met"]);
    for x in h {
        t.row([
            x.figure.clone(),
            fmt(x.ours, 3),
            fmt(x.dissertation, 3),
            x.goal.clone(),
            match x.met {
                Some(true) => "yes".into(),
                Some(false) => "NO".into(),
                None => "".into(),
            },
        ]);
    }
    t.render()
}

fn series(name: &str, t: &[f64], v: impl Iterator<Item = Option<f64>>) -> Series {
    Series::line(
        name,
        t.iter()
            .zip(v)
            .filter_map(|(&t, v)| v.filter(|v| v.is_finite()).map(|v| (t, v)))
            .collect(),
    )
}

/// Frames plotted at most: plotters draws thick polylines with many steep segments (the
/// saccade spikes) with stray strokes, so long sequences are plotted over their start.
const PLOT_MAX_FRAMES: usize = 360;

fn plot_fig54(full: &PlotData, name: &str, path: &Path) -> Result<()> {
    let n = full.t.len().min(PLOT_MAX_FRAMES);
    let cut = |v: &[Vector3<f64>]| v[..n.min(v.len())].to_vec();
    let pd = &PlotData {
        t: full.t[..n].to_vec(),
        m: [0, 1, 2].map(|k| full.m[k][..n.min(full.m[k].len())].to_vec()),
        w_true: full.w_true[..n.min(full.w_true.len())].to_vec(),
        err_deg: full.err_deg[..n.min(full.err_deg.len())].to_vec(),
        est_rotvec_deg: cut(&full.est_rotvec_deg),
        view_rotvec_deg: cut(&full.view_rotvec_deg),
        sacc_view_rotvec_deg: cut(&full.sacc_view_rotvec_deg),
        true_rotvec_deg: cut(&full.true_rotvec_deg),
    };
    let span = if n < full.t.len() {
        format!(", first {n} frames")
    } else {
        String::new()
    };
    let t = &pd.t;
    let per_mode = |f: fn(&FrameMetrics) -> Option<f64>, title: &str, y: &str| {
        let mut p = Panel::new(title, "t (s)", y);
        for (k, mode) in MODES.iter().enumerate() {
            p = p.series(series(mode, t, pd.m[k].iter().map(f)).colour(k));
        }
        p
    };
    let w = Panel::new("angular velocity", "t (s)", "deg/s")
        .series(series("truth", t, pd.w_true.iter().map(|&v| Some(v))).colour(0))
        .series(
            series(
                "estimate",
                t,
                pd.m[1].iter().map(|m| m.angular_velocity_dps),
            )
            .colour(3),
        )
        .series(
            series(
                "view stab",
                t,
                pd.m[1].iter().map(|m| m.view_angular_velocity_dps),
            )
            .colour(1),
        )
        .series(
            series(
                "view sacc",
                t,
                pd.m[2].iter().map(|m| m.view_angular_velocity_dps),
            )
            .colour(2),
        );
    let axis = 0;
    let o = Panel::new("orientation (rotation vector x)", "t (s)", "deg")
        .series(series("truth", t, pd.true_rotvec_deg.iter().map(|v| Some(v[axis]))).colour(0))
        .series(
            series(
                "estimate",
                t,
                pd.est_rotvec_deg.iter().map(|v| Some(v[axis])),
            )
            .colour(3),
        )
        .series(
            series(
                "view stab",
                t,
                pd.view_rotvec_deg.iter().map(|v| Some(v[axis])),
            )
            .colour(1),
        )
        .series(
            series(
                "view sacc",
                t,
                pd.sacc_view_rotvec_deg.iter().map(|v| Some(v[axis])),
            )
            .colour(2),
        );
    let e = Panel::new("orientation error", "t (s)", "deg").series(
        series(
            "|log(R_est^T R_true)|",
            t,
            pd.err_deg.iter().map(|&v| Some(v)),
        )
        .colour(3),
    );
    Figure::new(format!("Per-frame metrics, {name}{span} (cf. Fig. 5.4)"), 2)
        .panel(per_mode(|m| m.normal_flow_rms_px, "normal flow RMS", "px"))
        .panel(per_mode(|m| m.rms_difference, "RMS change dI", "[0, 1]"))
        .panel(per_mode(|m| m.sharpness, "sharpness", "RMS gradient"))
        .panel(
            per_mode(|m| Some(100.0 * m.valid_fraction), "valid pixels", "%").y_limits(0.0, 100.0),
        )
        .panel(w)
        .panel(o)
        .panel(e)
        .write_png(path, (1400, 1500))
}

fn csv_header() -> String {
    format!(
        "sequence,mode,{},true_angular_velocity_dps,orientation_error_deg",
        FrameMetrics::csv_header()
    )
}

/// Runs the synthetic benchmark, writes `results.json`, `metrics.csv`, the Fig. 5.4 plot
/// (and optionally the side-by-side video and the vidstab comparison), prints the tables.
///
/// # Errors
/// On rendering, stabilizer or file errors.
pub fn run_benchmark(opts: &BenchmarkOptions) -> Result<BenchmarkReport> {
    let specs = sequences_to_run(opts)?;
    let config = config_for(opts);
    // The processing resolution stays 320 x 180 (the dissertation's) at any input size.
    let downsample = (config.width / 320).max(1);
    check_output_folder(&opts.out)?;
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("cannot create {}", opts.out.display()))?;
    let plot_name = opts.plot_sequence.clone().unwrap_or_else(|| {
        if specs.iter().any(|s| s.name == "FF2") {
            "FF2".into()
        } else {
            specs
                .first()
                .map(|s| s.name.to_string())
                .unwrap_or_default()
        }
    });
    let total = (specs.len() * config.num_frames()) as u64;
    let progress = progress(Some(total), "benchmark", "frames", opts.progress);
    let mut csv = csv_header() + "\n";
    let mut results = Vec::new();
    let mut truth = Vec::new();
    let (mut t_stab, mut t_sacc, mut frames) = (Duration::ZERO, Duration::ZERO, 0usize);
    for spec in &specs {
        progress.set_message(spec.name.to_string());
        let plot = spec.name == plot_name;
        let video = (plot && opts.write_video)
            .then(|| opts.out.join(format!("{}_side_by_side.mp4", spec.name)));
        let (r, tr, pd, times, n) = run_sequence(
            spec,
            &config,
            opts.seed,
            downsample,
            stabilizer_readout_s(opts, &config),
            plot,
            opts.rotation_only,
            opts.oracle,
            video.as_deref(),
            &mut csv,
            &progress,
        )?;
        if let Some(pd) = pd {
            plot_fig54(
                &pd,
                spec.name,
                &opts.out.join(format!("fig5_4_{}.png", spec.name)),
            )?;
        }
        results.extend(r);
        truth.push(tr);
        t_stab += times[0];
        t_sacc += times[1];
        frames += n;
    }
    progress.finish_and_clear();
    std::fs::write(opts.out.join("metrics.csv"), &csv)?;
    let fps_of = |t: Duration| {
        if t > Duration::ZERO {
            frames as f64 / t.as_secs_f64()
        } else {
            0.0
        }
    };
    let (fps_stab, fps_sacc) = (fps_of(t_stab), fps_of(t_sacc));
    let vidstab = if opts.compare_vidstab {
        let spec = specs
            .iter()
            .find(|s| s.name == plot_name)
            .or(specs.first())
            .copied();
        match spec {
            Some(s) => Some(compare_vidstab(&s, &config, opts, downsample)?),
            None => None,
        }
    } else {
        None
    };
    let hl = headlines(&results, fps_stab, fps_sacc, opts.quick);
    let cam = config.camera()?;
    let k = cam.model().k_matrix();
    let report = BenchmarkReport {
        binary: "amc-stabilize",
        machine: machine_description(),
        seed: opts.seed,
        quick: opts.quick,
        render: RenderSettings {
            width: config.width,
            height: config.height,
            fps: config.fps,
            duration_s: config.duration_s,
            supersample: config.supersample,
            noise_sigma: config.noise_sigma,
            corrupted_rows_per_frame: config.corrupted_rows_per_frame,
            readout_s: config.readout_s,
            texel_scale: config.texel_scale,
            exposure_s: config.exposure_s,
            exposure_samples: config.exposure_samples,
            camera: format!(
                "Kannala-Brandt fx={:.1} fy={:.1} cx={:.1} cy={:.1} k=[-0.01, 0, 0, 0]",
                k[(0, 0)],
                k[(1, 1)],
                k[(0, 2)],
                k[(1, 2)]
            ),
        },
        params: params_for(
            Mode::Smooth,
            downsample,
            stabilizer_readout_s(opts, &config),
        ),
        sequences: results,
        truth,
        fps_stab,
        fps_sacc,
        headlines: hl,
        vidstab,
        baseline_note: BASELINE_NOTE,
        rotation_only: opts.rotation_only,
    };
    write_json(&opts.out.join("results.json"), &report)?;
    Ok(report)
}

/// Runs the benchmark with `reproduce`'s settings and returns its headlines.
///
/// # Errors
/// As [`run_benchmark`].
pub fn reproduce(settings: &Settings) -> Result<Vec<Headline>> {
    let opts = BenchmarkOptions {
        progress: false,
        ..BenchmarkOptions::from_settings(settings)
    };
    Ok(run_benchmark(&opts)?.headlines)
}

/// Runs `cmd`, failing with its stderr.
fn run_cmd(cmd: &mut std::process::Command) -> Result<()> {
    let out = cmd
        .output()
        .with_context(|| format!("cannot run {cmd:?} (is ffmpeg installed?)"))?;
    if !out.status.success() {
        bail!(
            "{cmd:?} failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(())
}

fn cmd_string(cmd: &std::process::Command) -> String {
    std::iter::once(cmd.get_program().to_string_lossy().into_owned())
        .chain(cmd.get_args().map(|a| a.to_string_lossy().into_owned()))
        .collect::<Vec<_>>()
        .join(" ")
}

/// ffmpeg's vidstab on one benchmark sequence against ours, measured identically.
///
/// The sequence is rendered and written through the same unstabilized reference (4x
/// downsampled, undistorted, cropped: the frames "none" is measured on), losslessly
/// (FFV1), vidstab is run on that video (two passes: `vidstabdetect`, then
/// `vidstabtransform` with `smoothing`, `crop=black`, `zoom=0`, `optzoom=0` so its output
/// keeps the frame size and marks uncovered pixels black), the result is read back and
/// measured with the same metrics; pixels that are black in vidstab's output count as
/// invalid (vidstab reports no mask). A second transform with `tripod=1` (a fixed view,
/// vidstab's analogue of the saccade mode) is measured too.
///
/// # Errors
/// Without ffmpeg/vidstab, or on file errors.
pub fn compare_vidstab(
    spec: &SequenceSpec,
    config: &BenchmarkConfig,
    opts: &BenchmarkOptions,
    downsample: usize,
) -> Result<VidstabComparison> {
    let dir = opts.out.join("vidstab");
    std::fs::create_dir_all(&dir)?;
    let seq = FlightSequence::new(spec, config, opts.seed)?;
    let cam = *seq.camera();
    let fps = seq.fps();
    let mut ss = [
        Stabilizer::new(
            cam,
            fps,
            params_for(Mode::Smooth, downsample, stabilizer_readout_s(opts, config)),
        )?,
        Stabilizer::new(
            cam,
            fps,
            params_for(
                Mode::Saccade,
                downsample,
                stabilizer_readout_s(opts, config),
            ),
        )?,
    ];
    let mut reference = Reference::new(&cam, &ss[0])?;
    let (w, h) = reference.image.dimensions();
    let input = dir.join(format!("{}_input.mkv", spec.name));
    let ffmpeg = hal::video::Ffmpeg::default();
    let mut writer = hal::video::VideoWriter::create(
        &input,
        w,
        h,
        fps,
        hal::video::ColorMode::Rgb,
        Some("ffv1"),
        &ffmpeg,
    )?;
    let mut metrics: Vec<SequenceMetrics> = (0..4)
        .map(|_| SequenceMetrics::new(fps))
        .collect::<Result<_, _>>()?;
    let mut outs: Vec<StabilizedFrame> = ss.iter().map(Stabilizer::output_buffer).collect();
    let progress = progress(
        Some(seq.num_frames() as u64),
        "vidstab",
        "frames",
        opts.progress,
    );
    let mut snapshot: Option<[RgbImage; 3]> = None;
    let snap_at = seq.num_frames() / 2;
    for i in 0..seq.num_frames() {
        let f = seq.render(i)?;
        reference.apply(&f.image)?;
        writer.write(&FrameImage::Rgb(reference.image.clone()))?;
        metrics[0].push(&reference.image, Some(&reference.valid), None, None)?;
        for (k, s) in ss.iter_mut().enumerate() {
            s.push_into(&f.image, &mut outs[k])?;
            metrics[k + 1].push(&outs[k].image, Some(&outs[k].valid), None, None)?;
        }
        if i == snap_at {
            snapshot = Some([
                reference.image.clone(),
                outs[0].image.clone(),
                outs[1].image.clone(),
            ]);
        }
        progress.inc(1);
    }
    writer.finish()?;
    progress.finish_and_clear();
    let trf = dir.join("transforms.trf");
    let output = dir.join(format!("{}_vidstab.mkv", spec.name));
    let mut detect = std::process::Command::new(&ffmpeg.ffmpeg);
    detect
        .args(["-v", "error", "-y", "-i"])
        .arg(&input)
        .arg("-vf")
        .arg(format!(
            "format=yuv444p,vidstabdetect=shakiness=10:accuracy=15:result={}",
            trf.display()
        ))
        .args(["-f", "null", "-"]);
    let mut transform = std::process::Command::new(&ffmpeg.ffmpeg);
    transform
        .args(["-v", "error", "-y", "-i"])
        .arg(&input)
        .arg("-vf")
        .arg(format!(
            "format=yuv444p,vidstabtransform=input={}:smoothing={}:crop=black:zoom=0:optzoom=0:interpol=bicubic",
            trf.display(),
            opts.vidstab_smoothing
        ))
        .args(["-c:v", "ffv1"])
        .arg(&output);
    let output_tripod = dir.join(format!("{}_vidstab_tripod.mkv", spec.name));
    let mut tripod = std::process::Command::new(&ffmpeg.ffmpeg);
    tripod
        .args(["-v", "error", "-y", "-i"])
        .arg(&input)
        .arg("-vf")
        .arg(format!(
            "format=yuv444p,vidstabtransform=input={}:tripod=1:crop=black:zoom=0:optzoom=0:interpol=bicubic",
            trf.display()
        ))
        .args(["-c:v", "ffv1"])
        .arg(&output_tripod);
    let commands = vec![
        cmd_string(&detect),
        cmd_string(&transform),
        cmd_string(&tripod),
    ];
    run_cmd(&mut detect)?;
    run_cmd(&mut transform)?;
    run_cmd(&mut tripod)?;
    metrics.push(SequenceMetrics::new(fps)?);
    let mut mask = Image::new(w, h, 1u8)?;
    let mut vid_mid: Option<RgbImage> = None;
    for (k, path) in [(3usize, &output), (4, &output_tripod)] {
        let reader = hal::video::VideoReader::open(path, hal::video::ColorMode::Rgb, &ffmpeg)?;
        for (i, frame) in reader.enumerate() {
            let frame = frame?;
            let FrameImage::Rgb(img) = frame.image else {
                bail!("vidstab output is not RGB");
            };
            for (m, p) in mask.as_mut_slice().iter_mut().zip(img.as_slice()) {
                // Black (up to YUV rounding) is vidstab's fill.
                *m = u8::from(p.iter().any(|&c| c > 3));
            }
            metrics[k].push(&img, Some(&mask), None, None)?;
            if i == snap_at && k == 3 {
                vid_mid = Some(img);
            }
        }
    }
    if let (Some([a, b, c]), Some(d)) = (snapshot, vid_mid) {
        let mut canvas = RgbImage::new(2 * w, 2 * h, [255; 3])?;
        for (k, img) in [&a, &b, &c, &d].iter().enumerate() {
            let (ox, oy) = ((k % 2) * w, (k / 2) * h);
            for y in 0..h {
                for x in 0..w {
                    canvas[(ox + x, oy + y)] = img[(x, y)];
                }
            }
        }
        embodied_core::image::save_rgb(
            dir.join(format!("{}_none_stab_sacc_vidstab.png", spec.name)),
            &canvas,
        )?;
    }
    let names = ["none", "stab", "sacc", "vidstab", "vidstab-tripod"];
    let rows = metrics
        .iter()
        .zip(names)
        .map(|(m, mode)| SequenceResult {
            // vidstab's outputs have no estimated orientation to report.
            w_rms_dps: None,
            w_view_rms_dps: None,
            ..SequenceResult::from_metrics(spec.name, mode, m)
        })
        .collect();
    Ok(VidstabComparison {
        sequence: spec.name.to_string(),
        commands,
        rows,
        note: "vidstab runs on the unstabilized reference frames (4x downsampled, undistorted, cropped; lossless FFV1), so all four rows have the same size and field of view; vidstab's black (uncovered, all channels <= 3) pixels count as invalid; vidstab works in YUV 4:4:4 (format=yuv444p), its output is converted back to RGB".into(),
    })
}

/// Where real frames come from.
pub enum FrameSource {
    /// A video file through ffmpeg.
    Video(Box<hal::video::VideoReader>),
    /// A folder of PNG/JPEG frames.
    Folder(hal::video::FrameFolder, usize),
    /// An MCAP image topic, and its message count.
    Mcap(
        Box<hal::mcap_log::McapReader<std::io::BufReader<std::fs::File>>>,
        String,
        usize,
    ),
}

impl FrameSource {
    /// Opens `input`: a folder, an `.mcap` file (with `topic`, or its first image topic),
    /// or any video ffmpeg reads. `fps` is used for folders (and MCAP without stamps).
    ///
    /// # Errors
    /// When the input cannot be opened.
    pub fn open(input: &Path, topic: Option<&str>, fps: f64) -> Result<(Self, f64)> {
        if !input.exists() {
            bail!(
                "{} does not exist: give a video file, a folder of PNG/JPEG frames or an \
                 .mcap file (or no INPUT for the synthetic benchmark)",
                input.display()
            );
        }
        if input.is_dir() {
            let f = hal::video::FrameFolder::open(input, fps)?;
            if f.is_empty() {
                bail!("{} holds no PNG or JPEG frames", input.display());
            }
            return Ok((FrameSource::Folder(f, 0), fps));
        }
        let is_mcap = input
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
        if is_mcap {
            let (stats, _) = hal::mcap_log::topic_stats(input)?;
            let stat = match topic {
                Some(t) => stats
                    .iter()
                    .find(|s| s.name == t)
                    .with_context(|| format!("{} has no topic `{t}`", input.display()))?,
                None => stats
                    .iter()
                    .find(|s| s.type_name.ends_with("Image"))
                    .with_context(|| {
                        format!("{} has no image topic; pass --topic", input.display())
                    })?,
            };
            // The frame rate from the topic's stamps (the given one without two stamps).
            let rate = stat.rate_hz().unwrap_or(fps);
            let reader = hal::mcap_log::McapReader::open(input)?;
            return Ok((
                FrameSource::Mcap(
                    Box::new(reader),
                    stat.name.clone(),
                    usize::try_from(stat.count).unwrap_or(usize::MAX),
                ),
                rate,
            ));
        }
        let reader = hal::video::VideoReader::open(
            input,
            hal::video::ColorMode::Rgb,
            &hal::video::Ffmpeg::default(),
        )
        .with_context(|| format!("cannot read {} as a video", input.display()))?;
        let fps = reader.fps_hz();
        Ok((FrameSource::Video(Box::new(reader)), fps))
    }

    /// How many frames the input holds, for a progress bar: a folder's files, an MCAP
    /// topic's messages, the count a video file states (`None` when it states none).
    pub fn frame_count(&self) -> Option<usize> {
        match self {
            FrameSource::Video(r) => r.frame_count(),
            FrameSource::Folder(f, _) => Some(f.len()),
            FrameSource::Mcap(_, _, count) => Some(*count),
        }
    }

    /// The next frame as RGB.
    ///
    /// # Errors
    /// On decode errors.
    pub fn next_frame(&mut self) -> Result<Option<RgbImage>> {
        let to_rgb = |img: FrameImage| match img {
            FrameImage::Rgb(c) => c,
            FrameImage::Gray(g) => g.map(|v| {
                let b = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
                [b, b, b]
            }),
        };
        match self {
            FrameSource::Video(r) => Ok(r.next_frame()?.map(|f| to_rgb(f.image))),
            FrameSource::Folder(f, i) => {
                if *i >= f.len() {
                    return Ok(None);
                }
                let frame = f.load(*i, hal::video::ColorMode::Rgb)?;
                *i += 1;
                Ok(Some(to_rgb(frame.image)))
            }
            FrameSource::Mcap(r, topic, _) => {
                for rec in r.by_ref() {
                    let rec = rec?;
                    if &rec.topic != topic {
                        continue;
                    }
                    if let hal::msg::Message::Image(frame) = rec.message {
                        return Ok(Some(to_rgb(frame.image)));
                    }
                }
                Ok(None)
            }
        }
    }
}

/// Settings of [`stabilize_input`].
#[derive(Debug, Clone)]
pub struct InputOptions {
    /// The input (video, folder, .mcap).
    pub input: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Smooth or saccade.
    pub mode: Mode,
    /// Camera intrinsics (camera_info or OpenCV YAML).
    pub intrinsics: Option<PathBuf>,
    /// The assumed horizontal field of view without intrinsics (deg).
    pub default_hfov_deg: f64,
    /// MCAP topic.
    pub topic: Option<String>,
    /// Frame rate of a folder (Hz).
    pub fps: f64,
    /// Output size.
    pub output: OutputSize,
    /// Processing downsampling factor.
    pub downsample: usize,
    /// Write PNG frames instead of a video.
    pub frames: bool,
    /// Stop after this many frames.
    pub max_frames: Option<usize>,
    /// The camera's rolling-shutter readout time, first row to last (s; 0 = global
    /// shutter, Algorithm 1): `StabilizerParams::rolling_shutter_readout_s`.
    pub rolling_shutter_readout_s: f64,
    /// Progress bar.
    pub progress: bool,
}

/// What [`stabilize_input`] measured.
#[derive(Debug, Clone, Serialize)]
pub struct InputReport {
    /// The binary.
    pub binary: &'static str,
    /// The machine.
    pub machine: String,
    /// Input path.
    pub input: String,
    /// Camera used.
    pub camera: String,
    /// Whether the camera was assumed (no --intrinsics).
    pub camera_assumed: bool,
    /// Parameters.
    pub params: StabilizerParams,
    /// Frames.
    pub frames: usize,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Metrics of the unstabilized reference and of the output.
    pub sequences: Vec<SequenceResult>,
    /// Stabilizer speed (fps of push time).
    pub fps_stabilizer: f64,
    /// Files written.
    pub files: Vec<String>,
    /// Why the input ended before its end, when a frame could not be read or had another
    /// size than the first: the outputs then cover the `frames` read before it.
    pub stopped_early: Option<String>,
}

/// The `.gcsv` orientation string for rates written in our camera frame (x right, y down,
/// z forward).
///
/// Gyroflow's reference frame, with the lens pointing forward, has x up, y left and z
/// backwards (docs.gyroflow.xyz, "IMU orientation"), and letter `i` of the string names
/// the written axis that becomes Gyroflow's axis `i`, lower case negated
/// (telemetry-parser's `Vector3::orient`; its CAMM reader, whose rates are in the same
/// x-right/y-down/z-forward camera frame, uses this string too). So up = -y, left = -x,
/// back = -z: `yxz`.
pub const GCSV_ORIENTATION: &str = "yxz";

/// Writes a Gyroflow `.gcsv` gyro log of the angular velocities between consecutive
/// orientations: `omega_j = log(R_{0,j-1}^T R_{0,j}) fps` (rad/s, camera frame of frame
/// `j - 1`: x right, y down, z forward, declared to Gyroflow by [`GCSV_ORIENTATION`]),
/// stamped at the midpoint `(j - 1/2) / fps`. A rolling-shutter readout time (s, first
/// row to last, top to bottom) is written as `frame_readout_time` (ms), which Gyroflow
/// uses for its rolling-shutter correction.
///
/// # Errors
/// On write errors.
pub fn write_gcsv(
    path: &Path,
    orientations: &[[f64; 4]],
    fps: f64,
    video_name: &str,
    readout_s: Option<f64>,
) -> Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(f, "GYROFLOW IMU LOG")?;
    writeln!(f, "version,1.3")?;
    writeln!(f, "id,embodied_amc_stabilize")?;
    writeln!(f, "orientation,{GCSV_ORIENTATION}")?;
    writeln!(
        f,
        "note,angular velocity estimated from the images by amc-stabilize (camera frame: x right y down z forward)"
    )?;
    writeln!(f, "vendor,embodied")?;
    writeln!(f, "videofilename,{video_name}")?;
    if let Some(readout) = readout_s.filter(|r| r.is_finite() && *r > 0.0) {
        writeln!(f, "frame_readout_time,{:.3}", readout * 1000.0)?;
        writeln!(f, "frame_readout_direction,0")?;
    }
    writeln!(f, "tscale,0.001")?;
    writeln!(f, "gscale,1.0")?;
    writeln!(f, "t,gx,gy,gz")?;
    for (j, w) in orientations.windows(2).enumerate() {
        let q0 = so3::quat_from_wxyz(w[0])?;
        let q1 = so3::quat_from_wxyz(w[1])?;
        let omega = so3::log_quat(&(q0.inverse() * q1)) * fps;
        let t_ms = (j as f64 + 0.5) / fps * 1000.0;
        writeln!(f, "{t_ms:.3},{:.6},{:.6},{:.6}", omega.x, omega.y, omega.z)?;
    }
    f.flush()?;
    Ok(())
}

/// Writes orientations `R_0j` as a TUM trajectory (position 0; frame `j` at `j / fps`).
///
/// # Errors
/// On write errors.
pub fn write_orientation_tum(path: &Path, orientations: &[[f64; 4]], fps: f64) -> Result<()> {
    let poses = orientations
        .iter()
        .enumerate()
        .map(|(j, q)| {
            Ok(hal::msg::Pose {
                stamp_ns: (j as f64 * 1e9 / fps).round() as i64,
                frame_id: "camera0".into(),
                position: Vector3::zeros(),
                orientation: so3::quat_from_wxyz(*q)?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    hal::tum::write_tum(path, &poses)?;
    Ok(())
}

/// File name endings that `-o` (an output folder) is refused with: a user who writes
/// `-o stable.mp4` means a video file and would otherwise get a folder of that name.
const FILE_LIKE_OUTPUT_ENDINGS: [&str; 12] = [
    "mp4", "mkv", "mov", "avi", "webm", "m4v", "mcap", "png", "jpg", "jpeg", "csv", "json",
];

/// `out` must name a folder: an existing directory, or a new path whose name does not end
/// like a file of [`FILE_LIKE_OUTPUT_ENDINGS`].
fn check_output_folder(out: &Path) -> Result<()> {
    if out.is_dir() {
        return Ok(());
    }
    let ending = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if let Some(e) = ending.filter(|e| FILE_LIKE_OUTPUT_ENDINGS.contains(&e.as_str())) {
        let folder = out.with_extension("");
        bail!(
            "-o/--out names the output folder, and {} looks like a .{e} file: give a folder, \
             e.g. -o {} (the stabilized video is written into it as \
             <input name>_stabilized.mp4, next to metrics.csv, results.json, metrics.png, \
             orientation_tum.txt and the .gcsv log)",
            out.display(),
            folder.display()
        );
    }
    Ok(())
}

/// Stabilizes a real input: writes the stabilized video (or frames), `metrics.csv`,
/// `results.json`, `metrics.png`, `orientation_tum.txt` and `<stem>.gcsv` into the
/// output folder.
///
/// # Errors
/// On input, camera, stabilizer or file errors.
pub fn stabilize_input(opts: &InputOptions) -> Result<InputReport> {
    check_output_folder(&opts.out)?;
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("cannot create {}", opts.out.display()))?;
    let (mut source, fps) = FrameSource::open(&opts.input, opts.topic.as_deref(), opts.fps)?;
    let Some(first) = source.next_frame()? else {
        bail!("{} holds no frames", opts.input.display());
    };
    let (w, h) = first.dimensions();
    let (camera, assumed) = match &opts.intrinsics {
        Some(p) => {
            let cal = hal::calib::read_calibration(p)?;
            let cam = cal.camera()?;
            if (cam.width(), cam.height()) != (w, h) {
                bail!(
                    "the intrinsics are for {} x {} images but the frames are {w} x {h}",
                    cam.width(),
                    cam.height()
                );
            }
            (cam, false)
        }
        None => {
            eprintln!(
                "amc-stabilize: warning: no --intrinsics; assuming a pinhole camera with a {:.0} deg horizontal field of view (if this is off, the rotations are scaled wrongly and the averaged frames blur towards the edges: give --intrinsics, or the lens's real --hfov)",
                opts.default_hfov_deg
            );
            (
                Camera::pinhole_with_hfov(w, h, opts.default_hfov_deg.to_radians())?,
                true,
            )
        }
    };
    let params = StabilizerParams {
        mode: opts.mode,
        output: opts.output,
        downsample: opts.downsample,
        rolling_shutter_readout_s: opts.rolling_shutter_readout_s,
        ..StabilizerParams::default()
    };
    // Metrics, orientations and speed come from a processing-size stabilizer (the
    // dissertation's resolution, comparable with the reference); a second one renders a
    // full-size output when asked for.
    let meas_params = StabilizerParams {
        output: OutputSize::Processing,
        ..params.clone()
    };
    let mut meas = Stabilizer::new(camera, fps, meas_params)?;
    let mut meas_out = meas.output_buffer();
    let mut render = if opts.output == OutputSize::Processing {
        None
    } else {
        Some(Stabilizer::new(camera, fps, params.clone())?)
    };
    let mut render_out = render.as_ref().map(Stabilizer::output_buffer);
    let (ow, oh) = render.as_ref().unwrap_or(&meas).output_size();
    let stem = opts
        .input
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "input".into());
    let ffmpeg = hal::video::Ffmpeg::default();
    let use_frames = opts.frames || !ffmpeg.is_available();
    let video_path = opts.out.join(format!("{stem}_stabilized.mp4"));
    let frames_dir = opts.out.join("frames");
    let mut writer = if use_frames {
        std::fs::create_dir_all(&frames_dir)?;
        None
    } else {
        Some(hal::video::VideoWriter::create_with(
            &video_path,
            ow,
            oh,
            fps,
            hal::video::ColorMode::Rgb,
            &hal::video::Encoding::playable_h264(),
            &ffmpeg,
        )?)
    };
    let mut reference = Reference::new(&camera, &meas)?;
    let mut m_none = SequenceMetrics::new(fps)?;
    let mut m_out = SequenceMetrics::new(fps)?;
    let mut csv = format!("mode,{}\n", FrameMetrics::csv_header());
    let mut orientations = Vec::new();
    let mut plot = PlotData::default();
    let total = source
        .frame_count()
        .map(|n| opts.max_frames.map_or(n, |m| n.min(m)));
    let progress = match total {
        Some(n) => progress(Some(n as u64), "stabilize", "frames", opts.progress),
        None => progress(None, "stabilize", "frames", opts.progress),
    };
    let mut time = Duration::ZERO;
    let mut next = Some(first);
    let mut n = 0usize;
    // An input that breaks off (a frame that cannot be decoded, one of another size)
    // ends the run there; everything before it is still written.
    let mut stopped_early = None;
    while let Some(frame) = next.take() {
        if (frame.width(), frame.height()) != (w, h) {
            stopped_early = Some(format!(
                "frame {n} is {} x {}, the first was {w} x {h}",
                frame.width(),
                frame.height()
            ));
            break;
        }
        let t = Instant::now();
        meas.push_into(&frame, &mut meas_out)?;
        time += t.elapsed();
        if let (Some(r), Some(o)) = (render.as_mut(), render_out.as_mut()) {
            r.push_into(&frame, o)?;
        }
        let out = &meas_out;
        let written = render_out.as_ref().unwrap_or(&meas_out);
        reference.apply(&frame)?;
        let a = m_none.push(&reference.image, Some(&reference.valid), None, None)?;
        let b = m_out.push(
            &out.image,
            Some(&out.valid),
            Some(out.orientation_wxyz),
            Some(out.view_wxyz),
        )?;
        let _ = writeln!(csv, "none,{}", a.csv_row());
        let _ = writeln!(
            csv,
            "{},{}",
            if opts.mode == Mode::Smooth {
                "stab"
            } else {
                "sacc"
            },
            b.csv_row()
        );
        plot.t.push(n as f64 / fps);
        plot.m[0].push(a);
        plot.m[1].push(b);
        plot.m[2].push(b);
        orientations.push(out.orientation_wxyz);
        match &mut writer {
            Some(wr) => wr.write(&FrameImage::Rgb(written.image.clone()))?,
            None => {
                hal::video::write_png_frame(
                    &frames_dir,
                    n,
                    &FrameImage::Rgb(written.image.clone()),
                )?;
            }
        }
        n += 1;
        progress.inc(1);
        if opts.max_frames.is_some_and(|m| n >= m) {
            break;
        }
        next = match source.next_frame() {
            Ok(frame) => frame,
            Err(e) => {
                stopped_early = Some(format!("frame {n} could not be read: {e:#}"));
                None
            }
        };
    }
    progress.finish_and_clear();
    if let Some(wr) = writer {
        wr.finish()?;
    }
    let mut files = Vec::new();
    files.push(if use_frames {
        frames_dir.display().to_string()
    } else {
        video_path.display().to_string()
    });
    let p = opts.out.join("metrics.csv");
    std::fs::write(&p, &csv)?;
    files.push(p.display().to_string());
    let p = opts.out.join("orientation_tum.txt");
    write_orientation_tum(&p, &orientations, fps)?;
    files.push(p.display().to_string());
    let p = opts.out.join(format!("{stem}.gcsv"));
    let video_name = opts
        .input
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    write_gcsv(
        &p,
        &orientations,
        fps,
        &video_name,
        Some(opts.rolling_shutter_readout_s),
    )?;
    files.push(p.display().to_string());
    let p = opts.out.join("metrics.png");
    let t = &plot.t;
    let mode_name = if opts.mode == Mode::Smooth {
        "stab"
    } else {
        "sacc"
    };
    let per = |f: fn(&FrameMetrics) -> Option<f64>, title: &str, y: &str| {
        Panel::new(title, "t (s)", y)
            .series(series("none", t, plot.m[0].iter().map(f)).colour(0))
            .series(series(mode_name, t, plot.m[1].iter().map(f)).colour(1))
    };
    Figure::new(format!("amc-stabilize: {}", opts.input.display()), 2)
        .panel(per(|m| m.normal_flow_rms_px, "normal flow RMS", "px"))
        .panel(per(|m| m.rms_difference, "RMS change dI", "[0, 1]"))
        .panel(per(|m| m.sharpness, "sharpness", "RMS gradient"))
        .panel(per(|m| Some(100.0 * m.valid_fraction), "valid pixels", "%").y_limits(0.0, 100.0))
        .panel(
            Panel::new("angular velocity", "t (s)", "deg/s")
                .series(
                    series(
                        "estimate",
                        t,
                        plot.m[1].iter().map(|m| m.angular_velocity_dps),
                    )
                    .colour(3),
                )
                .series(
                    series(
                        "view",
                        t,
                        plot.m[1].iter().map(|m| m.view_angular_velocity_dps),
                    )
                    .colour(1),
                ),
        )
        .write_png(&p, (1400, 1100))?;
    files.push(p.display().to_string());
    let summary = |m: &SequenceMetrics, mode: &str| SequenceResult::from_metrics(&stem, mode, m);
    let report = InputReport {
        binary: "amc-stabilize",
        machine: machine_description(),
        input: opts.input.display().to_string(),
        camera: format!("{:?}", camera.model()),
        camera_assumed: assumed,
        params,
        frames: n,
        fps,
        sequences: vec![summary(&m_none, "none"), summary(&m_out, mode_name)],
        fps_stabilizer: if time > Duration::ZERO {
            n as f64 / time.as_secs_f64()
        } else {
            0.0
        },
        files,
        stopped_early,
    };
    write_json(&opts.out.join("results.json"), &report)?;
    Ok(report)
}
