//! `ttcdist-trajectory`: metric trajectory estimation with the Phi- and tau-constraints
//! (chapter 2, section 2.6.1, Table 2.1 and Fig. 2.1).
//!
//! By default, ten synthetic sequences shaped like Table 2.1
//! ([`embodied_sim::ttc_sequences`]: durations 8-40 s, path lengths 7-35 m, a D435i-like
//! 848x480 grey camera at 90 fps, gyro 400 Hz and accelerometer 250 Hz with BMI055 noise
//! and bias, pixel noise 2/255, one fixated textured planar patch in a textured scene)
//! are rendered and streamed through [`ttcdist::Pipeline`] once per constraint. Each
//! sequence's ATE (2.10) is computed after a rigid SE(3) Umeyama alignment (no scale) of
//! the positions associated by time, the way `evo_ape tum --align` computes it. Speed is
//! the pipeline's throughput (every `push_*` call, tracking included; rendering excluded)
//! on one thread.
//!
//! [`real`] runs the same pipeline on EuRoC folders and MCAP logs.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use embodied_core::align::{Alignment, associate, ate};
use embodied_core::camera::Pinhole;
use embodied_core::image::GrayImage;
use embodied_core::so3::quat_from_wxyz;
use embodied_sim::ttc_sequences::{Event, SequenceConfig, SequenceSpec, TtcSequence, table_2_1};
use hal::msg::Pose;
use indicatif::ProgressBar;
use lk_tracker::Rect;
use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;
use serde::Serialize;
use ttcdist::Pipeline;
pub use ttcdist::{Constraint, EstimateMode, PhiSlant, PipelineParams};

use super::{Headline, Settings};
use crate::plot::{Figure, Panel, Series};
use crate::report::{Table, machine_description, progress, write_json};

pub mod real;

/// Table 2.1: ATE (cm) of the Phi-constraint per sequence.
pub const DISSERTATION_ATE_PHI_CM: [f64; 10] =
    [3.77, 5.79, 7.60, 7.32, 7.40, 5.71, 1.42, 3.28, 2.86, 2.42];
/// Table 2.1: ATE (cm) of the tau-constraint per sequence.
pub const DISSERTATION_ATE_TAU_CM: [f64; 10] = [
    8.07, 6.91, 12.33, 10.21, 16.82, 7.21, 10.70, 4.32, 2.38, 3.24,
];
/// Section 2.7.1: the mean ATE (cm) the text states for the Phi-constraint (the table's
/// own mean is 4.76).
pub const DISSERTATION_MEAN_ATE_PHI_CM: f64 = 5.4;
/// Section 2.7.1: the mean ATE (cm) the text states for the tau-constraint (the table's
/// own mean is 8.22).
pub const DISSERTATION_MEAN_ATE_TAU_CM: f64 = 8.5;
/// Section 2.7.1: the Python implementation's speed (frames per second, one thread).
pub const DISSERTATION_FPS: f64 = 588.0;
/// The goals.
pub const GOAL_ATE_PHI_CM: f64 = 3.0;
/// The goal for the tau-constraint's mean ATE (cm).
pub const GOAL_ATE_TAU_CM: f64 = 5.0;
/// The speed goal (frames per second, whole pipeline, one core).
pub const GOAL_FPS: f64 = 5000.0;
/// Side of the tracked window in the first frame (pixels), as in section 2.6.1.
pub const PATCH_SIZE_PX: usize = 100;
/// Largest stamp difference for associating estimate and reference poses (s), evo's
/// default `--t_max_diff`.
pub const MAX_TIME_DIFF_S: f64 = 0.01;

/// The short name of a constraint (`phi`, `tau`).
pub fn constraint_name(c: Constraint) -> &'static str {
    match c {
        Constraint::Phi => "phi",
        Constraint::Tau => "tau",
    }
}

/// One estimated pose of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatePoint {
    /// Frame time (s).
    pub t_s: f64,
    /// Camera position in the pipeline's fixed frame (m), when it has one.
    pub position: Option<[f64; 3]>,
    /// `fixed_from_camera` orientation, `[w, x, y, z]`.
    pub fixed_from_camera_wxyz: [f64; 4],
    /// Filtered depth of the patch centre (m), when there is one.
    pub depth: Option<f64>,
    /// What the estimate is based on.
    pub mode: EstimateMode,
    /// Whether the tracker's result was usable.
    pub track_usable: bool,
    /// The latest window solutions' depth at the window start, per axis (diagnostics).
    pub axis_z0: [Option<f64>; 3],
}

/// One constraint's pipeline over a stream: its outputs and the time spent in it.
pub struct ConstraintRun {
    /// The constraint.
    pub constraint: Constraint,
    pipeline: Pipeline,
    /// Time spent inside `push_*` calls (tracking and estimation), one thread, wall clock.
    pub busy: Duration,
    /// Thread CPU time of the push loops, when the platform reports it (synthetic runs;
    /// includes the loop over the buffered events).
    pub cpu: Option<Duration>,
    /// Frames pushed (the first, given to [`Pipeline::new`], included).
    pub frames: usize,
    /// One entry per pushed frame after the first.
    pub estimates: Vec<EstimatePoint>,
    /// Frames whose `push_frame` returned an error.
    pub failed_frames: usize,
    /// The first error of a `push_*` call, if any.
    pub first_error: Option<String>,
}

impl std::fmt::Debug for ConstraintRun {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ConstraintRun")
            .field("constraint", &constraint_name(self.constraint))
            .field("frames", &self.frames)
            .field("failed_frames", &self.failed_frames)
            .finish_non_exhaustive()
    }
}

impl ConstraintRun {
    /// Starts a pipeline on `first_frame` at `t_s` tracking `patch`.
    ///
    /// # Errors
    /// When [`Pipeline::new`] rejects the inputs.
    pub fn new(
        constraint: Constraint,
        camera: Pinhole,
        first_frame: &GrayImage,
        t_s: f64,
        patch: Rect,
        params: &PipelineParams,
    ) -> Result<Self> {
        let params = PipelineParams {
            constraint,
            ..params.clone()
        };
        let start = Instant::now();
        let pipeline = Pipeline::new(camera, first_frame, t_s, patch, params)
            .with_context(|| format!("starting the {} pipeline", constraint_name(constraint)))?;
        Ok(Self {
            constraint,
            pipeline,
            busy: start.elapsed(),
            cpu: Some(Duration::ZERO),
            frames: 1,
            estimates: Vec::new(),
            failed_frames: 0,
            first_error: None,
        })
    }

    fn note_error(&mut self, e: &ttcdist::Error) {
        if self.first_error.is_none() {
            self.first_error = Some(e.to_string());
        }
    }

    /// Pushes a gyro sample (rad/s, camera frame).
    pub fn push_gyro(&mut self, t_s: f64, gyro_rps: [f64; 3]) {
        let start = Instant::now();
        let r = self.pipeline.push_gyro(t_s, gyro_rps);
        self.busy += start.elapsed();
        if let Err(e) = r {
            self.note_error(&e);
        }
    }

    /// Pushes an accelerometer sample (specific force, m/s^2, camera frame).
    pub fn push_accel(&mut self, t_s: f64, accel_mps2: [f64; 3]) {
        let start = Instant::now();
        let r = self.pipeline.push_accel(t_s, accel_mps2);
        self.busy += start.elapsed();
        if let Err(e) = r {
            self.note_error(&e);
        }
    }

    /// Pushes a frame and records the estimate.
    pub fn push_frame(&mut self, t_s: f64, image: &GrayImage) {
        let start = Instant::now();
        let r = self.pipeline.push_frame(t_s, image);
        self.busy += start.elapsed();
        self.frames += 1;
        match r {
            Ok(est) => self.estimates.push(EstimatePoint {
                t_s: est.t_s,
                position: est.camera_position,
                fixed_from_camera_wxyz: est.fixed_from_camera_wxyz,
                depth: est.depth,
                mode: est.mode,
                track_usable: est.track.is_usable(),
                axis_z0: est.solutions.map(|s| s.map(|s| s.z0)),
            }),
            Err(e) => {
                self.failed_frames += 1;
                self.note_error(&e);
            }
        }
    }

    /// Frames per second of the pipeline alone.
    pub fn fps(&self) -> f64 {
        self.frames as f64 / self.busy.as_secs_f64().max(1e-12)
    }

    /// The estimated poses that have a position, as TUM poses (`frame_id` `fixed`).
    pub fn tum_poses(&self) -> Vec<Pose> {
        self.estimates
            .iter()
            .filter_map(|e| {
                let p = e.position?;
                let q = quat_from_wxyz(e.fixed_from_camera_wxyz)
                    .unwrap_or_else(|_| UnitQuaternion::identity());
                Some(Pose {
                    stamp_ns: (e.t_s * 1e9).round() as i64,
                    frame_id: "fixed".into(),
                    position: Vector3::from(p),
                    orientation: q,
                })
            })
            .collect()
    }
}

/// The ATE of an estimate against a reference trajectory.
#[derive(Debug, Clone, Serialize)]
pub struct AteReport {
    /// ATE (2.10) after rigid SE(3) alignment (cm).
    pub ate_cm: f64,
    /// ATE after a similarity Sim(3) alignment (cm): what remains once the scale error is
    /// removed.
    pub ate_sim3_cm: f64,
    /// Scale of the Sim(3) alignment (1 = metric scale right).
    pub sim3_scale: f64,
    /// Associated pose pairs.
    pub pairs: usize,
    /// Per pair: time (s) and the error after rigid alignment (m).
    #[serde(skip)]
    pub errors_m: Vec<(f64, f64)>,
    /// Per pair: the aligned estimate (reference frame, m).
    #[serde(skip)]
    pub aligned: Vec<Vector3<f64>>,
    /// Per pair: the reference position (m).
    #[serde(skip)]
    pub reference: Vec<Vector3<f64>>,
}

/// ATE (2.10) of estimated positions at `est_t_s` against reference positions at
/// `ref_t_s`: nearest-stamp association within [`MAX_TIME_DIFF_S`] (one to one, as
/// evo), rigid Umeyama alignment without scale, root-mean-square error.
///
/// # Errors
/// When fewer than 3 pairs associate, or the stamps are not increasing.
pub fn evaluate_ate(
    est_t_s: &[f64],
    est: &[Vector3<f64>],
    ref_t_s: &[f64],
    reference: &[Vector3<f64>],
) -> Result<AteReport> {
    let pairs = associate(est_t_s, ref_t_s, MAX_TIME_DIFF_S)?;
    let e: Vec<Vector3<f64>> = pairs.iter().map(|&(i, _)| est[i]).collect();
    let r: Vec<Vector3<f64>> = pairs.iter().map(|&(_, j)| reference[j]).collect();
    let rigid = ate(&e, &r, Alignment::Rigid)?;
    let sim = ate(&e, &r, Alignment::Similarity)?;
    let aligned: Vec<Vector3<f64>> = e.iter().map(|p| rigid.alignment.apply(p)).collect();
    let errors_m = pairs
        .iter()
        .zip(aligned.iter().zip(&r))
        .map(|(&(i, _), (a, b))| (est_t_s[i], (a - b).norm()))
        .collect();
    Ok(AteReport {
        ate_cm: 100.0 * rigid.rmse,
        ate_sim3_cm: 100.0 * sim.rmse,
        sim3_scale: sim.alignment.scale,
        pairs: rigid.pairs,
        errors_m,
        aligned,
        reference: r,
    })
}

/// Settings of a synthetic run.
#[derive(Debug, Clone)]
pub struct SyntheticConfig {
    /// Quick settings: two 4 s sequences, 1x1 supersampling.
    pub quick: bool,
    /// Seed of everything random.
    pub seed: u64,
    /// How many of the ten sequences to run (from the first).
    pub sequences: usize,
    /// Constraints to run.
    pub constraints: Vec<Constraint>,
    /// Output folder (results.json, TUM files, plots), if any.
    pub out: Option<PathBuf>,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// Pipeline settings (the constraint field is set per run).
    pub params: PipelineParams,
}

impl SyntheticConfig {
    /// Default settings (all ten sequences, both constraints, [`PipelineParams::default`]:
    /// the dissertation's parameters but the slanted-plane Phi of issue 5).
    pub fn new(quick: bool, seed: u64) -> Self {
        Self {
            quick,
            seed,
            sequences: 10,
            constraints: vec![Constraint::Phi, Constraint::Tau],
            out: None,
            progress: false,
            params: PipelineParams::default(),
        }
    }

    /// The sequences to run.
    pub fn specs(&self) -> Vec<SequenceSpec> {
        let mut specs = table_2_1(self.seed);
        if self.quick {
            // Two short sequences at the mean speed of their Table 2.1 counterparts.
            specs.truncate(2);
            for s in &mut specs {
                let speed = s.length_m / s.duration_s;
                s.duration_s = 4.0;
                s.length_m = speed * s.duration_s;
            }
        }
        specs.truncate(self.sequences.max(1));
        specs
    }

    /// Camera, IMU and renderer settings.
    pub fn sequence_config(&self) -> SequenceConfig {
        let mut c = SequenceConfig::default();
        if self.quick {
            c.supersample = 1;
        }
        c
    }
}

/// Results of one sequence.
#[derive(Debug, Clone, Serialize)]
pub struct SequenceResult {
    /// `seq1` ... `seq10`.
    pub name: String,
    /// Duration (s).
    pub duration_s: f64,
    /// Camera path length (m), from the ground truth.
    pub length_m: f64,
    /// Camera-to-patch distance at rest (m).
    pub distance_m: f64,
    /// RMS of the true acceleration (m/s^2).
    pub rms_acceleration_mps2: f64,
    /// Frames.
    pub frames: usize,
    /// ATE of the Phi-constraint (cm), when it ran and produced positions.
    pub ate_phi_cm: Option<f64>,
    /// ATE of the tau-constraint (cm).
    pub ate_tau_cm: Option<f64>,
    /// Table 2.1's Phi figure for this sequence.
    pub dissertation_ate_phi_cm: Option<f64>,
    /// Table 2.1's tau figure for this sequence.
    pub dissertation_ate_tau_cm: Option<f64>,
    /// Per constraint: details.
    pub runs: Vec<RunSummary>,
}

/// Details of one constraint on one sequence.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// `phi` or `tau`.
    pub constraint: &'static str,
    /// ATE and its Sim(3) diagnostic, when there were positions.
    pub ate: Option<AteReport>,
    /// Fraction of frames with a position estimate.
    pub coverage: f64,
    /// Frames whose push failed.
    pub failed_frames: usize,
    /// The first error, if any.
    pub first_error: Option<String>,
    /// Pipeline frames per second on this sequence.
    pub fps: f64,
    /// Diagnostics of the depth estimate against the true depth (synthetic runs).
    pub depth: Option<DepthReport>,
    /// Frames whose tracker result was not usable.
    pub unusable_tracks: usize,
    /// Frames per mode: observed, dead reckoning, waiting.
    pub modes: [usize; 3],
}

/// The depth estimate against the truth.
#[derive(Debug, Clone, Serialize)]
pub struct DepthReport {
    /// RMS of `estimate / truth - 1` over frames with a depth.
    pub rms_relative_error: f64,
    /// Median of `estimate / truth`.
    pub median_ratio: f64,
    /// Per frame with a depth: time, estimate, truth (m).
    #[serde(skip)]
    pub series: Vec<(f64, f64, f64)>,
}

/// Everything `results.json` holds.
#[derive(Debug, Clone, Serialize)]
pub struct SyntheticResults {
    /// The binary.
    pub binary: &'static str,
    /// Seed.
    pub seed: u64,
    /// Quick settings.
    pub quick: bool,
    /// Machine.
    pub machine: String,
    /// Build profile of the measurement.
    pub profile: &'static str,
    /// Pipeline parameters (Debug form).
    pub pipeline_params: String,
    /// Sequence settings (Debug form).
    pub sequence_config: String,
    /// Per sequence.
    pub sequences: Vec<SequenceResult>,
    /// Mean over the sequences with an ATE of the Phi-constraint's ATE (cm).
    pub mean_ate_phi_cm: Option<f64>,
    /// Mean over sequences of the tau-constraint's ATE (cm).
    pub mean_ate_tau_cm: Option<f64>,
    /// Sequences without a Phi ATE (the pipeline failed on them); not in the mean.
    pub missing_phi: Vec<String>,
    /// Sequences without a tau ATE; not in the mean.
    pub missing_tau: Vec<String>,
    /// Frames per second of one pipeline (tracking included), one thread: all frames of
    /// all runs over the time spent in `push_*` calls.
    pub fps: f64,
    /// `fps` over the camera's 90 fps.
    pub x_real_time: f64,
    /// As `fps`, from the thread's CPU time instead of the wall clock (what one core
    /// delivers when nothing else competes for it).
    pub fps_cpu: Option<f64>,
    /// 1-minute load average before and after the run (the machine is shared).
    pub load_average: [Option<f64>; 2],
    /// Per constraint frames per second.
    pub fps_phi: Option<f64>,
    /// Per constraint frames per second.
    pub fps_tau: Option<f64>,
    /// Wall-clock time spent rendering (s, all threads).
    pub render_s: f64,
    /// The dissertation's figures.
    pub dissertation_mean_ate_phi_cm: f64,
    /// The dissertation's figures.
    pub dissertation_mean_ate_tau_cm: f64,
    /// The dissertation's figures.
    pub dissertation_fps: f64,
}

/// CPU time of the calling thread (Linux `/proc/thread-self/schedstat`), `None` elsewhere.
fn thread_cpu_time() -> Option<Duration> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = text.split_whitespace().next()?.parse().ok()?;
    Some(Duration::from_nanos(ns))
}

/// `"1.3 -> 1.4"` (before -> after the run), or `"unknown"`.
fn fmt_load(load: &[Option<f64>; 2]) -> String {
    match load {
        [Some(a), Some(b)] => format!("{a:.1} -> {b:.1}"),
        _ => "unknown".to_string(),
    }
}

/// The 1-minute load average (Linux), to judge how contended a speed figure is.
fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Frames rendered ahead in parallel (bounded memory: this many full frames).
const RENDER_CHUNK: usize = 24;

/// The frames progress bar of a run.
pub(crate) fn bar(len: u64, show: bool) -> indicatif::ProgressBar {
    progress(Some(len), "frames", "frames", show)
}

/// Runs the synthetic sequences.
///
/// # Errors
/// When a sequence cannot be built, a pipeline cannot start, or an output cannot be
/// written.
pub fn run_synthetic(config: &SyntheticConfig) -> Result<SyntheticResults> {
    anyhow::ensure!(!config.constraints.is_empty(), "no constraint to run");
    let specs = config.specs();
    let seq_config = config.sequence_config();
    let total_frames: usize = specs
        .iter()
        .map(|s| (s.duration_s * seq_config.fps).floor() as usize + 1)
        .sum();
    let progress = bar(total_frames as u64, config.progress);
    if let Some(out) = &config.out {
        std::fs::create_dir_all(out)
            .with_context(|| format!("creating the output folder {}", out.display()))?;
    }
    let mut results = Vec::new();
    let load_before = load_average();
    let mut busy = vec![Duration::ZERO; config.constraints.len()];
    let mut cpu: Option<Duration> = Some(Duration::ZERO);
    let mut frames = vec![0usize; config.constraints.len()];
    let mut render = Duration::ZERO;
    for (i, spec) in specs.into_iter().enumerate() {
        progress.set_message(spec.name.clone());
        let seq = TtcSequence::new(spec, seq_config)
            .map_err(|e| anyhow!("building the sequence: {e}"))?;
        let (runs, truth, render_time) = run_sequence(&seq, config, &progress)?;
        render += render_time;
        for (k, run) in runs.iter().enumerate() {
            busy[k] += run.busy;
            frames[k] += run.frames;
            cpu = cpu.zip(run.cpu).map(|(a, b)| a + b);
        }
        let result = summarize(&seq, i, &runs, &truth, config.out.as_deref())?;
        results.push(result);
    }
    progress.finish_and_clear();
    // Means over the sequences that produced an ATE; `missing_*` names the others (a
    // goal is only met when none is missing).
    let mean = |f: fn(&SequenceResult) -> Option<f64>| -> Option<f64> {
        let v: Vec<f64> = results.iter().filter_map(f).collect();
        (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
    };
    let missing = |f: fn(&SequenceResult) -> Option<f64>, c: Constraint| -> Vec<String> {
        if !config.constraints.contains(&c) {
            return Vec::new();
        }
        results
            .iter()
            .filter(|r| f(r).is_none())
            .map(|r| r.name.clone())
            .collect()
    };
    let total_busy: f64 = busy.iter().map(Duration::as_secs_f64).sum();
    let fps = frames.iter().sum::<usize>() as f64 / total_busy.max(1e-12);
    let per = |c: Constraint| {
        config
            .constraints
            .iter()
            .position(|&k| k == c)
            .map(|k| frames[k] as f64 / busy[k].as_secs_f64().max(1e-12))
    };
    let out = SyntheticResults {
        binary: "ttcdist-trajectory",
        seed: config.seed,
        quick: config.quick,
        machine: machine_description(),
        profile: if cfg!(debug_assertions) {
            "debug"
        } else {
            "release"
        },
        pipeline_params: format!("{:?}", config.params),
        sequence_config: format!("{seq_config:?}"),
        mean_ate_phi_cm: mean(|r| r.ate_phi_cm),
        mean_ate_tau_cm: mean(|r| r.ate_tau_cm),
        missing_phi: missing(|r| r.ate_phi_cm, Constraint::Phi),
        missing_tau: missing(|r| r.ate_tau_cm, Constraint::Tau),
        sequences: results,
        fps,
        x_real_time: fps / seq_config.fps,
        fps_cpu: cpu.map(|c| frames.iter().sum::<usize>() as f64 / c.as_secs_f64().max(1e-12)),
        load_average: [load_before, load_average()],
        fps_phi: per(Constraint::Phi),
        fps_tau: per(Constraint::Tau),
        render_s: render.as_secs_f64(),
        dissertation_mean_ate_phi_cm: DISSERTATION_MEAN_ATE_PHI_CM,
        dissertation_mean_ate_tau_cm: DISSERTATION_MEAN_ATE_TAU_CM,
        dissertation_fps: DISSERTATION_FPS,
    };
    if let Some(dir) = &config.out {
        write_json(&dir.join("results.json"), &out)?;
    }
    Ok(out)
}

/// Ground truth of a sequence at its frame times.
struct Truth {
    t_s: Vec<f64>,
    poses: Vec<Pose>,
    /// Depth of the patch centre along the first camera's optical axis (m).
    depth_m: Vec<f64>,
}

/// Streams one sequence through every constraint's pipeline.
fn run_sequence(
    seq: &TtcSequence,
    config: &SyntheticConfig,
    progress: &ProgressBar,
) -> Result<(Vec<ConstraintRun>, Truth, Duration)> {
    let (w, h) = (seq.config().width, seq.config().height);
    let blank = || GrayImage::new(w, h, 0.0).map_err(|e| anyhow!("{e}"));
    let mut buffer: Vec<GrayImage> = (0..RENDER_CHUNK).map(|_| blank()).collect::<Result<_>>()?;
    let mut chunk_start = 0usize;
    let mut chunk_len = 0usize;
    let mut render = Duration::ZERO;
    let mut render_chunk = |start: usize, buffer: &mut [GrayImage]| -> Result<usize> {
        let t0 = Instant::now();
        let n = RENDER_CHUNK.min(seq.frame_count().saturating_sub(start));
        buffer[..n]
            .par_iter_mut()
            .enumerate()
            .try_for_each(|(i, img)| seq.render_frame_into(start + i, img))
            .map_err(|e| anyhow!("rendering: {e}"))?;
        render += t0.elapsed();
        Ok(n)
    };
    chunk_len = chunk_len.max(render_chunk(0, &mut buffer)?);
    let (x, y, pw, ph) = seq
        .patch_window_px(PATCH_SIZE_PX)
        .map_err(|e| anyhow!("{e}"))?;
    let rect = Rect::new(x, y, pw, ph);
    let mut runs = config
        .constraints
        .iter()
        .map(|&c| ConstraintRun::new(c, *seq.pinhole(), &buffer[0], 0.0, rect, &config.params))
        .collect::<Result<Vec<_>>>()?;
    let mut truth = Truth {
        t_s: Vec::with_capacity(seq.frame_count()),
        poses: Vec::with_capacity(seq.frame_count()),
        depth_m: Vec::with_capacity(seq.frame_count()),
    };
    let fixed_from_world = seq.world_from_camera(0.0).rotation.inverse();
    let true_depth = |t_s: f64| {
        (fixed_from_world * (seq.patch_centre_m() - seq.world_from_camera(t_s).translation.vector))
            .z
    };
    let gt = |t_s: f64| {
        let p = seq.world_from_camera(t_s);
        Pose {
            stamp_ns: (t_s * 1e9).round() as i64,
            frame_id: "world".into(),
            position: p.translation.vector,
            orientation: p.rotation,
        }
    };
    truth.t_s.push(0.0);
    truth.poses.push(gt(0.0));
    truth.depth_m.push(true_depth(0.0));
    progress.inc(1);
    // Events are gathered per chunk of rendered frames, then each pipeline consumes the
    // chunk's events in one go, timed per call (wall clock) and per chunk (thread CPU
    // time: insensitive to other processes taking the core).
    let mut pending: Vec<Event> = Vec::with_capacity(RENDER_CHUNK * 16);
    let flush = |pending: &mut Vec<Event>,
                 buffer: &[GrayImage],
                 chunk_start: usize,
                 runs: &mut [ConstraintRun]| {
        for r in runs.iter_mut() {
            let cpu0 = thread_cpu_time();
            for e in pending.iter() {
                match *e {
                    Event::Gyro { t_s, gyro_rps } => r.push_gyro(t_s, gyro_rps),
                    Event::Accel { t_s, accel_mps2 } => r.push_accel(t_s, accel_mps2),
                    Event::Frame { index: 0, .. } => {}
                    Event::Frame { t_s, index } => r.push_frame(t_s, &buffer[index - chunk_start]),
                }
            }
            r.cpu = match (r.cpu, cpu0, thread_cpu_time()) {
                (Some(c), Some(a), Some(b)) => Some(c + b.saturating_sub(a)),
                _ => None,
            };
        }
        pending.clear();
    };
    let events = seq.events().map_err(|e| anyhow!("{e}"))?;
    for event in events {
        if let Event::Frame { t_s, index } = event {
            if index >= chunk_start + chunk_len {
                flush(&mut pending, &buffer, chunk_start, &mut runs);
                chunk_start = index;
                chunk_len = render_chunk(index, &mut buffer)?;
            }
            if index > 0 {
                truth.t_s.push(t_s);
                truth.poses.push(gt(t_s));
                truth.depth_m.push(true_depth(t_s));
                progress.inc(1);
            }
        }
        pending.push(event);
    }
    flush(&mut pending, &buffer, chunk_start, &mut runs);
    Ok((runs, truth, render))
}

/// ATE of a run against the truth; `None` with fewer than 3 positions.
fn run_ate(run: &ConstraintRun, truth_t: &[f64], truth_p: &[Vector3<f64>]) -> Option<AteReport> {
    let (t, p): (Vec<f64>, Vec<Vector3<f64>>) = run
        .estimates
        .iter()
        .filter_map(|e| e.position.map(|p| (e.t_s, Vector3::from(p))))
        .unzip();
    if t.len() < 3 {
        return None;
    }
    evaluate_ate(&t, &p, truth_t, truth_p).ok()
}

fn summarize(
    seq: &TtcSequence,
    index: usize,
    runs: &[ConstraintRun],
    truth: &Truth,
    out: Option<&Path>,
) -> Result<SequenceResult> {
    let spec = seq.spec();
    let stats = seq.motion_stats();
    let truth_p: Vec<Vector3<f64>> = truth.poses.iter().map(|p| p.position).collect();
    let mut summaries = Vec::new();
    for run in runs {
        let ate = run_ate(run, &truth.t_s, &truth_p);
        let with_position = run
            .estimates
            .iter()
            .filter(|e| e.position.is_some())
            .count();
        let mut series = Vec::new();
        for e in &run.estimates {
            let (Some(d), Some(k)) = (e.depth, truth.t_s.iter().position(|&t| t == e.t_s)) else {
                continue;
            };
            series.push((e.t_s, d, truth.depth_m[k]));
        }
        let depth = (!series.is_empty()).then(|| {
            let mut ratios: Vec<f64> = series.iter().map(|&(_, d, z)| d / z).collect();
            let rms = (ratios.iter().map(|r| (r - 1.0).powi(2)).sum::<f64>() / ratios.len() as f64)
                .sqrt();
            ratios.sort_by(f64::total_cmp);
            DepthReport {
                rms_relative_error: rms,
                median_ratio: ratios[ratios.len() / 2],
                series,
            }
        });
        let mut modes = [0usize; 3];
        for e in &run.estimates {
            match e.mode {
                EstimateMode::Observed { .. } => modes[0] += 1,
                EstimateMode::DeadReckoning => modes[1] += 1,
                EstimateMode::Waiting => modes[2] += 1,
            }
        }
        summaries.push(RunSummary {
            constraint: constraint_name(run.constraint),
            ate,
            coverage: with_position as f64 / (run.frames.max(2) - 1) as f64,
            failed_frames: run.failed_frames,
            first_error: run.first_error.clone(),
            fps: run.fps(),
            depth,
            unusable_tracks: run.estimates.iter().filter(|e| !e.track_usable).count(),
            modes,
        });
    }
    let ate_of = |name: &str| {
        summaries
            .iter()
            .find(|s| s.constraint == name)
            .and_then(|s| s.ate.as_ref().map(|a| a.ate_cm))
    };
    let result = SequenceResult {
        name: spec.name.clone(),
        duration_s: spec.duration_s,
        length_m: stats.length_m,
        distance_m: spec.distance_m,
        rms_acceleration_mps2: stats.rms_acceleration_mps2,
        frames: seq.frame_count(),
        ate_phi_cm: ate_of("phi"),
        ate_tau_cm: ate_of("tau"),
        dissertation_ate_phi_cm: DISSERTATION_ATE_PHI_CM.get(index).copied(),
        dissertation_ate_tau_cm: DISSERTATION_ATE_TAU_CM.get(index).copied(),
        runs: summaries,
    };
    if let Some(dir) = out {
        hal::tum::write_tum(
            dir.join(format!("{}_groundtruth.tum", spec.name)),
            &truth.poses,
        )
        .map_err(|e| anyhow!("{e}"))?;
        for run in runs {
            hal::tum::write_tum(
                dir.join(format!(
                    "{}_{}.tum",
                    spec.name,
                    constraint_name(run.constraint)
                )),
                &run.tum_poses(),
            )
            .map_err(|e| anyhow!("{e}"))?;
        }
        plot_sequence(
            &dir.join(format!("{}.png", spec.name)),
            &spec.name,
            &truth_p,
            &result.runs,
        )?;
    }
    Ok(result)
}

/// A figure like Fig. 2.1: top view of the ground truth and the aligned estimates, and
/// the l2 error of each constraint over time.
pub fn plot_sequence(
    path: &Path,
    name: &str,
    truth: &[Vector3<f64>],
    runs: &[RunSummary],
) -> Result<()> {
    // The ground truth over the span the estimates cover (the first run's pairs).
    let shown: Vec<(f64, f64)> = runs.iter().find_map(|r| r.ate.as_ref()).map_or_else(
        || truth.iter().map(|p| (p.x, p.y)).collect(),
        |a| a.reference.iter().map(|p| (p.x, p.y)).collect(),
    );
    let mut top = Panel::new(
        "top view (world x-y; estimates aligned in SE(3))",
        "x (m)",
        "y (m)",
    )
    .equal_aspect()
    .series(Series::line("ground truth", shown).colour(7));
    let mut err = Panel::new("instantaneous error", "t (s)", "l2 error (cm)");
    for (k, run) in runs.iter().enumerate() {
        let Some(a) = &run.ate else { continue };
        let label = format!("{}-constraint (ATE {:.2} cm)", run.constraint, a.ate_cm);
        top = top.series(
            Series::line(
                label.clone(),
                a.aligned.iter().map(|p| (p.x, p.y)).collect(),
            )
            .colour(k),
        );
        err = err.series(
            Series::line(
                label,
                a.errors_m.iter().map(|&(t, e)| (t, 100.0 * e)).collect(),
            )
            .colour(k),
        );
    }
    let mut depth = Panel::new("depth of the patch centre", "t (s)", "depth (m)");
    if let Some(d) = runs.iter().find_map(|r| r.depth.as_ref()) {
        depth = depth.series(
            Series::line("truth", d.series.iter().map(|&(t, _, z)| (t, z)).collect()).colour(7),
        );
    }
    for (k, run) in runs.iter().enumerate() {
        if let Some(d) = &run.depth {
            depth = depth.series(
                Series::line(
                    format!("{}-constraint", run.constraint),
                    d.series.iter().map(|&(t, e, _)| (t, e)).collect(),
                )
                .colour(k),
            );
        }
    }
    Figure::new(format!("{name}: trajectory and error (cf. Fig. 2.1)"), 1)
        .panel(top)
        .panel(err)
        .panel(depth)
        .write_png(path, (900, 1500))
}

/// The table of a synthetic run, ours beside Table 2.1.
pub fn table(results: &SyntheticResults) -> String {
    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
    let mut t = Table::new([
        "seq",
        "duration (s)",
        "length (m)",
        "Phi ATE (cm)",
        "diss. Phi",
        "tau ATE (cm)",
        "diss. tau",
        "Phi Sim3 / scale",
        "tau Sim3 / scale",
    ]);
    for s in &results.sequences {
        let sim = |name: &str| {
            s.runs
                .iter()
                .find(|r| r.constraint == name)
                .and_then(|r| r.ate.as_ref())
                .map_or("-".to_string(), |a| {
                    format!("{:.2} / {:.3}", a.ate_sim3_cm, a.sim3_scale)
                })
        };
        t.row([
            s.name.clone(),
            format!("{:.2}", s.duration_s),
            format!("{:.2}", s.length_m),
            f(s.ate_phi_cm),
            f(s.dissertation_ate_phi_cm),
            f(s.ate_tau_cm),
            f(s.dissertation_ate_tau_cm),
            sim("phi"),
            sim("tau"),
        ]);
    }
    let n_phi = results
        .sequences
        .iter()
        .filter(|s| s.ate_phi_cm.is_some())
        .count();
    let n_tau = results
        .sequences
        .iter()
        .filter(|s| s.ate_tau_cm.is_some())
        .count();
    t.row([
        format!("mean ({n_phi}/{n_tau} of {})", results.sequences.len()),
        String::new(),
        String::new(),
        f(results.mean_ate_phi_cm),
        format!("{DISSERTATION_MEAN_ATE_PHI_CM:.2}"),
        f(results.mean_ate_tau_cm),
        format!("{DISSERTATION_MEAN_ATE_TAU_CM:.2}"),
    ]);
    let mut text = t.render();
    text.push_str(&format!(
        "\nspeed (pipeline incl. tracking, one thread, {} build): {:.0} frames/s = {:.1}x real time \
         (dissertation: {DISSERTATION_FPS:.0} frames/s = 6.5x; goal >= {GOAL_FPS:.0})\n",
        results.profile, results.fps, results.x_real_time
    ));
    if let Some(c) = results.fps_cpu {
        text.push_str(&format!(
            "  by thread CPU time: {c:.0} frames/s = {:.1}x real time (1-min load average {} on {})\n",
            c / 90.0,
            fmt_load(&results.load_average),
            results.machine
        ));
    }
    text.push_str("\ndepth of the patch centre vs truth (median ratio, RMS relative error), frames observed / dead-reckoned / waiting, unusable tracks:\n");
    for s in &results.sequences {
        for r in &s.runs {
            let (ratio, rel) = r.depth.as_ref().map_or((f64::NAN, f64::NAN), |d| {
                (d.median_ratio, d.rms_relative_error)
            });
            text.push_str(&format!(
                "  {} {}: ratio {ratio:.3}, rel. error {:.1} %, modes {:?}, unusable tracks {}\n",
                s.name,
                r.constraint,
                100.0 * rel,
                r.modes,
                r.unusable_tracks
            ));
        }
    }
    for s in &results.sequences {
        for r in &s.runs {
            if r.failed_frames > 0 {
                text.push_str(&format!(
                    "{} {}: coverage {:.0} %, {} failed frames{}\n",
                    s.name,
                    r.constraint,
                    100.0 * r.coverage,
                    r.failed_frames,
                    r.first_error
                        .as_ref()
                        .map_or(String::new(), |e| format!(", first error: {e}"))
                ));
            }
        }
    }
    text
}

/// The headline rows of a synthetic run.
pub fn headlines(results: &SyntheticResults) -> Vec<Headline> {
    let note = if results.quick {
        "quick settings (2 sequences of 4 s)"
    } else {
        "10 synthetic sequences shaped like Table 2.1"
    };
    let met =
        |v: Option<f64>, missing: &[String], goal: f64| v.map(|v| v <= goal && missing.is_empty());
    let note_for = |missing: &[String]| {
        if missing.is_empty() {
            note.to_string()
        } else {
            format!(
                "{note}; the pipeline failed on {} (not in the mean)",
                missing.join(", ")
            )
        }
    };
    vec![
        Headline::new(
            "mean ATE, Phi-constraint (cm)",
            results.mean_ate_phi_cm,
            Some(DISSERTATION_MEAN_ATE_PHI_CM),
            format!("<= {GOAL_ATE_PHI_CM}"),
            met(
                results.mean_ate_phi_cm,
                &results.missing_phi,
                GOAL_ATE_PHI_CM,
            ),
        )
        .note(note_for(&results.missing_phi)),
        Headline::new(
            "mean ATE, tau-constraint (cm)",
            results.mean_ate_tau_cm,
            Some(DISSERTATION_MEAN_ATE_TAU_CM),
            format!("<= {GOAL_ATE_TAU_CM}"),
            met(
                results.mean_ate_tau_cm,
                &results.missing_tau,
                GOAL_ATE_TAU_CM,
            ),
        )
        .note(note_for(&results.missing_tau)),
        Headline::new(
            "pipeline speed (frames/s, one thread)",
            Some(results.fps),
            Some(DISSERTATION_FPS),
            format!(">= {GOAL_FPS}"),
            Some(results.fps >= GOAL_FPS),
        )
        .note(format!(
            "{} build, wall clock; {} by thread CPU time; load {}",
            results.profile,
            results
                .fps_cpu
                .map_or("unavailable".to_string(), |c| format!("{c:.0} frames/s")),
            fmt_load(&results.load_average),
        )),
    ]
}

/// Runs the synthetic default (or quick) set, writes `results.json`, TUM files and plots
/// into `settings.out`, and returns the headline figures.
///
/// # Errors
/// As [`run_synthetic`].
pub fn reproduce(settings: &Settings) -> Result<Vec<Headline>> {
    let mut config = SyntheticConfig::new(settings.quick, settings.seed);
    config.out = Some(settings.out.clone());
    let results = run_synthetic(&config)?;
    Ok(headlines(&results))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ate_matches_a_hand_computed_case_after_a_rigid_motion() {
        // Reference: corners of a 2 m square. Estimate: the same corners with +-d along z
        // in a checker pattern (zero mean, no rotational component: the cross-covariance
        // is diag(4, 4, 0), so the optimal alignment is the identity), then moved by an
        // arbitrary rigid motion. By hand, every error is d after alignment: ATE = d.
        let d = 0.03;
        let reference = [
            Vector3::new(1.0, 1.0, 0.0),
            Vector3::new(-1.0, 1.0, 0.0),
            Vector3::new(-1.0, -1.0, 0.0),
            Vector3::new(1.0, -1.0, 0.0),
        ];
        let sign = [1.0, -1.0, 1.0, -1.0];
        let motion =
            nalgebra::Isometry3::new(Vector3::new(3.0, -2.0, 0.5), Vector3::new(0.3, -0.2, 1.1));
        let est: Vec<Vector3<f64>> = reference
            .iter()
            .zip(sign)
            .map(|(p, s)| motion * (p + Vector3::new(0.0, 0.0, s * d)))
            .collect();
        // Estimate stamps 4 ms late: still associated (evo's 10 ms).
        let ref_t = [0.0, 0.1, 0.2, 0.3];
        let est_t = ref_t.map(|t| t + 0.004);
        let r = evaluate_ate(&est_t, &est, &ref_t, &reference).unwrap();
        assert_eq!(r.pairs, 4);
        assert!((r.ate_cm - 100.0 * d).abs() < 1e-9, "{}", r.ate_cm);
        for &(_, e) in &r.errors_m {
            assert!((e - d).abs() < 1e-9);
        }
        // 20 ms late: nothing associates, an error rather than a number.
        let late = ref_t.map(|t| t + 0.02);
        assert!(evaluate_ate(&late, &est, &ref_t, &reference).is_err());
    }
}
