//! The synthetic sequences shaped like Table 2.1, rendered in parallel chunks and
//! streamed through every constraint's pipeline on one thread.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use embodied_core::image::GrayImage;
use embodied_sim::worlds::ttc::{
    Event, ImuVariant, SequenceConfig, SequenceSpec, TtcSequence, table_2_1,
};
use hal::msg::Pose;
use indicatif::ProgressBar;
use lk_tracker::Rect;
use nalgebra::Vector3;
use rayon::prelude::*;

use super::figures::plot_sequence;
use super::results::{BiasReport, DepthReport, RunSummary, SequenceResult, SyntheticResults};
use super::run::{AteReport, ConstraintRun, evaluate_ate};
use super::{
    Constraint, DISSERTATION_ATE_PHI_CM, DISSERTATION_ATE_TAU_CM, DISSERTATION_FPS,
    DISSERTATION_MEAN_ATE_PHI_CM, DISSERTATION_MEAN_ATE_TAU_CM, EstimateMode, PATCH_SIZE_PX,
    PipelineParams, bar, constraint_name,
};
use crate::report::{machine_description, mean, write_json};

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
    /// Pipeline settings (the constraint field is set per run; the IMU's lever arm is
    /// taken from the simulated IMU, as a calibration file would give it).
    pub params: PipelineParams,
    /// The IMU the sequences carry: [`ImuVariant::Ideal`] (chapter 2's simulation) or a
    /// consumer IMU with turn-on biases (issue 29).
    pub imu: ImuVariant,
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
            imu: ImuVariant::Ideal,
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
        let mut c = SequenceConfig::with_imu(self.imu);
        if self.quick {
            c.supersample = 1;
        }
        c
    }
}

/// CPU time of the calling thread (Linux `/proc/thread-self/schedstat`), `None` elsewhere.
pub(super) fn thread_cpu_time() -> Option<Duration> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = text.split_whitespace().next()?.parse().ok()?;
    Some(Duration::from_nanos(ns))
}

/// The 1-minute load average (Linux), to judge how contended a speed figure is.
pub(super) fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Frames rendered ahead in parallel (bounded memory: this many full frames).
const RENDER_CHUNK: usize = 24;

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
    let mean_of = |f: fn(&SequenceResult) -> Option<f64>| mean(results.iter().filter_map(f));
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
        imu: format!("{:?}", config.imu),
        sequence_config: format!("{seq_config:?}"),
        mean_ate_phi_cm: mean_of(|r| r.ate_phi_cm),
        mean_ate_tau_cm: mean_of(|r| r.ate_tau_cm),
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
    let params = PipelineParams {
        imu_lever_arm_m: seq.config().imu.errors.lever_arm_m.into(),
        ..config.params.clone()
    };
    let mut runs = config
        .constraints
        .iter()
        .map(|&c| ConstraintRun::new(c, *seq.pinhole(), &buffer[0], 0.0, rect, &params))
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
        let (true_g, true_a) = seq.initial_imu_biases();
        let imu_bias = run
            .estimates
            .iter()
            .rev()
            .find_map(|e| e.imu_bias)
            .map(|b| BiasReport::new(&b, &true_g, &true_a));
        summaries.push(RunSummary {
            imu_bias,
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
