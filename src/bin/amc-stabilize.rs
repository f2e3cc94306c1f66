//! `amc-stabilize`: Artificial Microsaccade Compensation (chapter 5) on a video, a folder
//! of frames or an MCAP image topic; or, without an input, the synthetic flight benchmark
//! of Tables 5.1/5.2 with the dissertation's figures beside ours.
//!
//! ```text
//! amc-stabilize INPUT [-o DIR] [--force] [--mode smooth|saccade] [--intrinsics FILE]
//! amc-stabilize [--synthetic] [--quick] [--seed N] [-o DIR] [--compare-vidstab]
//! ```

use std::path::PathBuf;

use amc_stabilize::{Mode, OutputSize};
use anyhow::Result;
use clap::{Parser, ValueEnum};
use embodied::cli::{self, OutArgs, flag};
use embodied::experiments::amc_stabilize::user_input::check_output_folder;
use embodied::experiments::amc_stabilize::{
    BenchmarkOptions, InputOptions, SequenceResult, headlines_text, run_benchmark, sharpness_text,
    stabilize_input, tables_text,
};

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ModeArg {
    /// A smoothly rotating view, for people (5.11).
    Smooth,
    /// A fixed view that saccades, for robots (5.15).
    Saccade,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum OutputArg {
    /// The processing resolution with margins cropped (240 x 134 from 1280 x 720).
    Processing,
    /// The input resolution, same field of view as `processing`.
    Full,
    /// The margin crop at full resolution.
    FullCrop,
}

/// Stabilize violently shaking video with Artificial Microsaccade Compensation (chapter 5):
/// the camera's rotation is estimated directly from the pixels (inverse-compositional
/// Lucas–Kanade on SO(3)), a stable view follows it (smooth) or holds still and saccades,
/// and the last 6 frames are warped to the view and averaged.
///
/// With INPUT (a video file read through ffmpeg, a folder of PNG/JPEG frames, a EuRoC
/// folder's cam0, or an .mcap file with an image topic) it writes into --out: the stabilized video (or PNG frames),
/// metrics.csv, results.json, metrics.png, the estimated orientation as a TUM file
/// (orientation_tum.txt) and as a Gyroflow gyro log (<input>.gcsv: angular velocity
/// between consecutive frames, rad/s, camera axes x right, y down, z forward).
///
/// Without INPUT (or with --synthetic) it renders the synthetic flight benchmark (fifteen
/// sequences named as the dissertation's, 1280x720 at 60 fps, fisheye, rolling shutter,
/// 12-20 Hz flapping) and prints Tables 5.1/5.2 with the dissertation's figures beside
/// ours, plus results.json, metrics.csv and a Fig. 5.4-style plot.
#[derive(Parser, Debug)]
#[command(name = "amc-stabilize", version, about, long_about, after_help = cli::AFTER_HELP, allow_negative_numbers = true)]
struct Args {
    /// Video file, folder of frames, EuRoC folder, or .mcap file; none = the synthetic
    /// benchmark.
    input: Option<PathBuf>,
    #[command(flatten)]
    out: OutArgs,
    /// View mode for INPUT (the benchmark runs both).
    #[arg(long, value_enum, default_value_t = ModeArg::Smooth)]
    mode: ModeArg,
    /// Camera intrinsics: ROS camera_info YAML (plumb_bob or equidistant = Kannala-Brandt),
    /// OpenCV YAML or EuRoC sensor.yaml.
    #[arg(long)]
    intrinsics: Option<PathBuf>,
    /// Horizontal field of view assumed without --intrinsics (deg, pinhole; above 0,
    /// below 180).
    #[arg(long = "hfov-deg", alias = "hfov", default_value_t = 100.0)]
    hfov_deg: f64,
    /// MCAP image topic (default: the first image topic).
    #[arg(long = "image-topic", alias = "topic")]
    image_topic: Option<String>,
    /// Frame rate of a folder of frames (Hz, above 0, at most 1000).
    #[arg(long, default_value_t = 60.0)]
    fps: f64,
    /// Output frame size for INPUT.
    #[arg(long = "output-size", alias = "output", value_enum, default_value_t = OutputArg::Full)]
    output_size: OutputArg,
    /// Processing downsampling for INPUT (1 to 16; the dissertation's 4: 1280x720 ->
    /// 320x180).
    #[arg(long, default_value_t = 4)]
    downsample: usize,
    /// Write PNG frames instead of a video.
    #[arg(long)]
    frames: bool,
    /// Stop INPUT after this many frames (at least 1).
    #[arg(long)]
    max_frames: Option<usize>,
    /// The camera's rolling-shutter readout time, first row to last (ms, 0 to 1000; 0 = global
    /// shutter, Algorithm 1 as published). With a readout time the stabilizer also
    /// estimates the angular velocity during each frame and reports the orientation of the
    /// middle row. Phones and action cameras read 1080p in about 10-30 ms; Gyroflow's lens
    /// profiles list it as "frame readout time".
    #[arg(long, default_value_t = 0.0)]
    rolling_shutter_ms: f64,
    /// Run the synthetic benchmark (also the default without INPUT).
    #[arg(long)]
    synthetic: bool,
    /// Benchmark: small settings (FF2 and Hall, 2 s each, 640x360 downsampled 2x).
    #[arg(long)]
    quick: bool,
    /// Benchmark: seed of scenes, flights, noise and corrupted rows.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Benchmark: sequences to run (comma separated; default all fifteen).
    #[arg(long, value_delimiter = ',')]
    sequences: Vec<String>,
    /// Benchmark: sequence length (s; default 20, 2 with --quick).
    #[arg(long)]
    duration: Option<f64>,
    /// Benchmark: the sequence plotted like Fig. 5.4 (default FF2).
    #[arg(long)]
    plot_sequence: Option<String>,
    /// Benchmark: write the plotted sequence as a side-by-side video (none | stab | sacc).
    #[arg(long)]
    video: bool,
    /// Benchmark: also run ffmpeg's vidstab on the plotted sequence and compare.
    #[arg(long)]
    compare_vidstab: bool,
    /// Benchmark: fly every sequence without translation (pure rotation), to separate the
    /// estimator's error from translation-induced drift.
    #[arg(long)]
    rotation_only: bool,
    /// Benchmark: rendered width (height 9/16 of it; default 1280, 640 with --quick).
    #[arg(long)]
    width: Option<usize>,
    /// Benchmark: texture coarseness factor (>= 1; larger builds scenes faster).
    #[arg(long)]
    texel_scale: Option<f64>,
    /// Benchmark: exposure time per row (ms; motion blur; default 8 = half the frame
    /// period; 0 = instantaneous rows, the benchmark without motion blur).
    #[arg(long)]
    exposure_ms: Option<f64>,
    /// Benchmark: temporal samples per exposure (default 4).
    #[arg(long)]
    exposure_samples: Option<usize>,
    /// Benchmark: the simulated camera's rolling-shutter readout (ms; default 8; 0 =
    /// global shutter).
    #[arg(long)]
    readout_ms: Option<f64>,
    /// Benchmark: give the stabilizer the simulated camera's readout time (the
    /// rolling-shutter model of --rolling-shutter-ms).
    #[arg(long)]
    rolling_shutter_model: bool,
    /// Benchmark: mean corrupted rows per frame (default 0.3).
    #[arg(long)]
    corrupted_rows: Option<f64>,
    /// Benchmark: also measure the sharpness decomposition streams gt1 (one frame warped
    /// by its true rotation) and gt6 (N_avg frames so warped and averaged) and print the
    /// decomposition of the sharpness loss.
    #[arg(long)]
    sharpness_study: bool,
    /// vidstabtransform smoothing (frames).
    #[arg(long, default_value_t = 30)]
    vidstab_smoothing: usize,
}

fn main() -> std::process::ExitCode {
    cli::run_main("amc-stabilize", run)
}

/// Every numeric flag in its range, before any frame is read or rendered.
fn check_flags(args: &Args) -> Result<()> {
    let hfov = flag("--hfov-deg", "deg");
    hfov.between(hfov.above(args.hfov_deg, 0.0)?, 0.0, 180.0)?;
    flag("--fps", "Hz").positive_up_to(args.fps, 1000.0)?;
    flag("--downsample", "").count(args.downsample, 1, 16)?;
    if let Some(n) = args.max_frames {
        flag("--max-frames", "").count(n, 1, usize::MAX)?;
    }
    flag("--rolling-shutter-ms", "ms").within(args.rolling_shutter_ms, 0.0, 1000.0)?;
    flag("--vidstab-smoothing", "frames").count(args.vidstab_smoothing, 1, 1000)?;
    if let Some(d) = args.duration {
        flag("--duration", "s").positive_up_to(d, 3600.0)?;
    }
    if let Some(w) = args.width {
        flag("--width", "px").count(w, 64, 7680)?;
    }
    if let Some(t) = args.texel_scale {
        flag("--texel-scale", "").within(t, 1.0, 64.0)?;
    }
    for (name, v) in [
        ("--exposure-ms", args.exposure_ms),
        ("--readout-ms", args.readout_ms),
    ] {
        if let Some(ms) = v {
            flag(name, "ms").within(ms, 0.0, 1000.0)?;
        }
    }
    if let Some(n) = args.exposure_samples {
        flag("--exposure-samples", "").count(n, 1, 64)?;
    }
    if let Some(r) = args.corrupted_rows {
        flag("--corrupted-rows", "rows per frame").within(r, 0.0, 100.0)?;
    }
    Ok(())
}

/// The metrics table of `rows`, with the angular-velocity column when `w_rms` is set.
fn metrics_table(rows: &[SequenceResult], w_rms: bool) -> String {
    let mut headers = vec!["stream", "NF RMS (px)", "dI RMS", "sharpness", "valid (%)"];
    if w_rms {
        headers.push("w RMS (deg/s)");
    }
    let mut t = embodied::report::Table::new(headers);
    let f = |v: Option<f64>, d: usize| v.map(|x| format!("{x:.d$}")).unwrap_or("-".into());
    for r in rows {
        let mut cells = vec![
            r.mode.to_string(),
            f(r.nf_rms, 3),
            f(r.di_rms, 4),
            f(r.sharpness, 4),
            f(r.valid_pct, 1),
        ];
        if w_rms {
            cells.push(f(r.w_rms_dps, 0));
        }
        t.row(cells);
    }
    t.render()
}

fn run() -> Result<()> {
    let args = Args::parse();
    check_flags(&args)?;
    if cfg!(debug_assertions) {
        eprintln!("amc-stabilize: note: a debug build; use --release for speed figures");
    }
    match (&args.input, args.synthetic) {
        (Some(input), false) => {
            anyhow::ensure!(
                input.exists(),
                "{} does not exist: give a video file, a folder of PNG/JPEG frames, a EuRoC \
                 folder or an .mcap file",
                input.display()
            );
            let target = args.out.dir_or("results/amc-stabilize");
            check_output_folder(&target)?;
            let out = args.out.prepare_or("results/amc-stabilize")?;
            let report = stabilize_input(&InputOptions {
                input: input.clone(),
                out: out.path().to_path_buf(),
                mode: match args.mode {
                    ModeArg::Smooth => Mode::Smooth,
                    ModeArg::Saccade => Mode::Saccade,
                },
                intrinsics: args.intrinsics.clone(),
                default_hfov_deg: args.hfov_deg,
                topic: args.image_topic.clone(),
                fps: args.fps,
                output: match args.output_size {
                    OutputArg::Processing => OutputSize::Processing,
                    OutputArg::Full => OutputSize::Full,
                    OutputArg::FullCrop => OutputSize::FullCrop,
                },
                downsample: args.downsample,
                frames: args.frames,
                max_frames: args.max_frames,
                rolling_shutter_readout_s: args.rolling_shutter_ms / 1000.0,
                progress: true,
            })?;
            let dir = out.commit()?;
            println!(
                "{}: {} frames at {:.1} fps; stabilizer {:.0} fps\n{}",
                report.input,
                report.frames,
                report.fps,
                report.fps_stabilizer,
                metrics_table(&report.sequences, true)
            );
            for file in &report.files {
                println!("wrote {}", dir.join(file).display());
            }
            if let Some(why) = &report.stopped_early {
                return cli::no_estimate(format!(
                    "the input broke off: {why}; the files above cover the {} frames before it",
                    report.frames
                ));
            }
            if let Some(why) = &report.shortfall {
                return cli::no_estimate(format!(
                    "{why}; the files above cover the {} frames that could be read",
                    report.frames
                ));
            }
        }
        (input, _) => {
            if input.is_some() {
                anyhow::bail!("give either INPUT or --synthetic, not both");
            }
            let out = args.out.prepare_or("results/amc-stabilize")?;
            let report = run_benchmark(&BenchmarkOptions {
                quick: args.quick,
                seed: args.seed,
                out: out.path().to_path_buf(),
                sequences: args.sequences.clone(),
                duration_s: args.duration,
                plot_sequence: args.plot_sequence.clone(),
                write_video: args.video,
                compare_vidstab: args.compare_vidstab,
                vidstab_smoothing: args.vidstab_smoothing,
                progress: true,
                rotation_only: args.rotation_only,
                width: args.width,
                texel_scale: args.texel_scale,
                exposure_s: args.exposure_ms.map(|ms| ms / 1000.0),
                exposure_samples: args.exposure_samples,
                readout_s: args.readout_ms.map(|ms| ms / 1000.0),
                rolling_shutter_model: args.rolling_shutter_model,
                corrupted_rows_per_frame: args.corrupted_rows,
                oracle: args.sharpness_study,
            })?;
            print!("{}", tables_text(&report.sequences, &report.truth));
            println!(
                "stabilizer speed: smooth {:.0} fps, saccade {:.0} fps (dissertation 67 / 77 fps)\n",
                report.fps_stab, report.fps_sacc
            );
            print!("{}", headlines_text(&report.headlines));
            if args.quick {
                println!(
                    "\n(--quick: two short, small sequences, to check that everything runs; the goals \
                     are those of the full benchmark, which is the same command without --quick)"
                );
            }
            if args.sharpness_study {
                println!("\n{}", sharpness_text(&report.sequences));
            }
            let dir = out.commit()?;
            if let Some(v) = &report.vidstab {
                println!(
                    "\nvidstab comparison on {}:\n{}",
                    v.sequence,
                    metrics_table(&v.rows, false)
                );
                for c in &v.commands {
                    println!("  {c}");
                }
            }
            println!("\nwrote {}", dir.join("results.json").display());
        }
    }
    Ok(())
}
