//! The synthetic benchmark of section 5.4: every sequence rendered frame by frame and fed
//! to the smooth and saccade stabilizers, the metrics of section 5.4.2 on the three
//! streams, `metrics.csv`, `results.json` and the Fig. 5.4 plot.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use amc_stabilize::metrics::{FrameMetrics, SequenceMetrics};
use amc_stabilize::{Mode, Parallelism, StabilizedFrame, Stabilizer, StabilizerParams};
use anyhow::{Context, Result, bail};
use embodied_core::so3;
use embodied_sim::worlds::flight::{BenchmarkConfig, FlightSequence, SEQUENCES, SequenceSpec};
use indicatif::ProgressBar;
use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

use super::figures::{PlotData, plot_fig54};
use super::reference::{BASELINE_NOTE, Reference};
use super::results::{BenchmarkReport, RenderSettings, SequenceResult, SequenceTruth, Stream};
use super::sharpness::Oracle;
use super::side_by_side::SideBySide;
use super::tables::headlines;
use super::user_input::check_output_folder;
use super::vidstab::compare_vidstab;
use crate::experiments::Settings;
use crate::report::{machine_description, progress, write_json};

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
    /// last `N_avg` frames so warped and averaged): see [`SHARPNESS_NOTE`](super::SHARPNESS_NOTE).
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

/// `[w, x, y, z]` of `q`.
fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    so3::quat_to_wxyz(q)
}

/// The angle between the orientations `a` (`[w, x, y, z]`) and `b` (deg; NaN when `a`
/// is not a quaternion).
fn angle_between_deg(a: [f64; 4], b: &UnitQuaternion<f64>) -> f64 {
    match so3::quat_from_wxyz(a) {
        Ok(qa) => (qa.inverse() * b).angle().to_degrees(),
        Err(_) => f64::NAN,
    }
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

/// The benchmark's stabilizer: defaults, on the calling thread only (`parallel: Parallelism::Serial`),
/// so `fps_stab` / `fps_sacc` are one-core figures like the goal's; `readout_s > 0` with
/// `--rolling-shutter-model`.
pub(super) fn params_for(mode: Mode, quick_downsample: usize, readout_s: f64) -> StabilizerParams {
    StabilizerParams {
        mode,
        downsample: quick_downsample,
        parallel: Parallelism::Serial,
        rolling_shutter_readout_s: readout_s,
        ..StabilizerParams::default()
    }
}

/// The readout time the benchmark's stabilizer is given (0 without
/// `--rolling-shutter-model`).
pub(super) fn stabilizer_readout_s(opts: &BenchmarkOptions, config: &BenchmarkConfig) -> f64 {
    if opts.rolling_shutter_model {
        config.readout_s
    } else {
        0.0
    }
}

/// The sequences `opts` names (all fifteen, or the quick pair, when it names none).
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
            embodied_sim::worlds::flight::sequence(n).with_context(|| {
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

/// The rendering of `opts`: the quick or full benchmark with its overrides.
pub(super) fn config_for(opts: &BenchmarkOptions) -> BenchmarkConfig {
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
                for (name, m) in Stream::ORACLE.iter().zip(r) {
                    let _ = writeln!(csv, "{},{},{},,", spec.name, name, m.csv_row());
                }
            }
            for (k, r) in rows.iter().enumerate() {
                let _ = writeln!(
                    csv,
                    "{},{},{},{},{}",
                    spec.name,
                    Stream::BENCHMARK[k],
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
            ..SequenceResult::from_metrics(spec.name, Stream::BENCHMARK[k], &run.metrics)
        });
    }
    if let Some(o) = &oracle {
        for (stream, m) in Stream::ORACLE.into_iter().zip(&o.metrics) {
            results.push(SequenceResult::from_metrics(spec.name, stream, m));
        }
    }
    Ok((results, truth, plot_data, [runs[1].time, runs[2].time], n))
}

/// The header of `metrics.csv`.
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
            config,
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
