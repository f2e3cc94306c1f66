//! `ttcdist-trajectory`: chapter 2's trajectory experiment (Table 2.1, Fig. 2.1) on
//! synthetic sequences (default) or on a real recording (`--euroc`, `--mcap`).
//!
//! ```text
//! cargo run --release --bin ttcdist-trajectory -- [--quick] [--seed N] [--out DIR]
//! cargo run --release --bin ttcdist-trajectory -- --euroc DIR [--patch x,y,w,h] --out DIR
//! ```

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, ValueEnum};
use embodied::experiments::ttcdist_trajectory::real::{RealConfig, Source, run_real};
use embodied::experiments::ttcdist_trajectory::{
    Constraint, PhiSlant, PipelineParams, SyntheticConfig, constraint_name, headlines,
    run_synthetic, table,
};
use lk_tracker::Rect;

/// Metric trajectory estimation with the Phi- and tau-constraints (chapter 2).
///
/// By default renders ten synthetic sequences shaped like Table 2.1 (durations 8-40 s,
/// path lengths 7-35 m, accelerations mostly above 2 m/s^2, one fixated textured planar
/// patch in a textured scene, 848x480 grey at 90 fps, gyro 400 Hz, accelerometer 250 Hz,
/// BMI055-like IMU noise and bias, pixel noise 2/255) and runs both constraints on each.
/// Prints the ATE per sequence and constraint beside Table 2.1's, the durations and path
/// lengths, and the pipeline's speed (frames per second of every push call, tracking
/// included, one thread, and x real time). ATE is (2.10) after a rigid SE(3) Umeyama
/// alignment without scale of time-associated positions, as `evo_ape tum --align`.
///
/// With --out DIR: results.json, per sequence the ground-truth and estimated TUM files
/// (seqN_groundtruth.tum, seqN_phi.tum, seqN_tau.tum) and a plot like Fig. 2.1
/// (seqN.png).
///
/// On a real recording (--euroc DIR, or --mcap FILE --image-topic T --imu-topic T), the
/// same pipeline runs on the camera and IMU; the patch is --patch x,y,w,h or the most
/// textured 100x100 window near the centre; writes phi.tum / tau.tum and the ATE when
/// ground truth is present (EuRoC state_groundtruth_estimate0, or --pose-topic).
#[derive(Parser, Debug)]
#[command(name = "ttcdist-trajectory", version, about, long_about)]
struct Args {
    /// Small settings for a smoke test: two 4 s sequences, no supersampling.
    #[arg(long)]
    quick: bool,
    /// Seed of the scenes, motions, image noise and IMU noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder: results.json, TUM files, plots.
    #[arg(short = 'o', long)]
    out: Option<PathBuf>,
    /// Number of synthetic sequences (1-10, from seq1).
    #[arg(long, default_value_t = 10)]
    sequences: usize,
    /// Which constraint(s) to run.
    #[arg(long, value_enum, default_value_t = Which::Both)]
    constraint: Which,
    /// A EuRoC / ASL folder (the one holding mav0/): cam0 + imu0.
    #[arg(long, conflicts_with = "mcap")]
    euroc: Option<PathBuf>,
    /// An MCAP log (needs --image-topic, --imu-topic and --intrinsics).
    #[arg(long, requires_all = ["image_topic", "imu_topic"])]
    mcap: Option<PathBuf>,
    /// Image topic of the MCAP log.
    #[arg(long)]
    image_topic: Option<String>,
    /// IMU topic of the MCAP log.
    #[arg(long)]
    imu_topic: Option<String>,
    /// Ground-truth camera pose topic of the MCAP log (optional).
    #[arg(long)]
    pose_topic: Option<String>,
    /// Intrinsics (ROS camera_info YAML, OpenCV YAML, EuRoC sensor.yaml).
    #[arg(long)]
    intrinsics: Option<PathBuf>,
    /// The tracked window in the first frame, x,y,w,h (pixels); automatic by default.
    #[arg(long, value_parser = parse_rect)]
    patch: Option<Rect>,
    /// Stop a recording after this many frames.
    #[arg(long)]
    max_frames: Option<usize>,
    /// Read Phi from the affine as (2.3) literally (fronto-parallel plane, the
    /// dissertation's setting) instead of the default slanted-plane model (docs/ttcdist.md).
    #[arg(long)]
    fronto_parallel_phi: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Which {
    Phi,
    Tau,
    Both,
}

fn parse_rect(s: &str) -> Result<Rect, String> {
    let v: Vec<usize> = s
        .split(',')
        .map(|p| p.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("`{s}` is not x,y,w,h in whole pixels"))?;
    match v.as_slice() {
        &[x, y, w, h] if w > 0 && h > 0 => Ok(Rect::new(x, y, w, h)),
        _ => Err(format!("`{s}` is not x,y,w,h with w, h > 0")),
    }
}

fn main() {
    if let Err(e) = run() {
        eprintln!(
            "ttcdist-trajectory: error: {}",
            embodied::report::error_chain(&e)
        );
        std::process::exit(1);
    }
}

fn run() -> Result<()> {
    let args = Args::parse();
    let constraints = match args.constraint {
        Which::Phi => vec![Constraint::Phi],
        Which::Tau => vec![Constraint::Tau],
        Which::Both => vec![Constraint::Phi, Constraint::Tau],
    };
    if cfg!(debug_assertions) {
        eprintln!(
            "ttcdist-trajectory: note: a debug build; run with --release for meaningful speed figures"
        );
    }
    let params = PipelineParams {
        phi_slant: if args.fronto_parallel_phi {
            PhiSlant::FrontoParallel
        } else {
            PhiSlant::Planar
        },
        ..PipelineParams::default()
    };
    let source = match (&args.euroc, &args.mcap) {
        (Some(dir), _) => Some(Source::Euroc(dir.clone())),
        (None, Some(path)) => Some(Source::Mcap {
            path: path.clone(),
            image_topic: args
                .image_topic
                .clone()
                .context("--image-topic is needed")?,
            imu_topic: args.imu_topic.clone().context("--imu-topic is needed")?,
            pose_topic: args.pose_topic.clone(),
        }),
        (None, None) => None,
    };
    if let Some(source) = source {
        let config = RealConfig {
            constraints,
            params: params.clone(),
            patch: args.patch,
            intrinsics: args.intrinsics.clone(),
            out: args.out.clone(),
            progress: true,
            max_frames: args.max_frames,
        };
        let r = run_real(&source, &config)?;
        println!(
            "{}: {} frames ({:.1} fps), patch {:?}{}",
            r.source,
            r.frames,
            r.camera_fps,
            r.patch,
            if r.patch_automatic {
                " (automatic)"
            } else {
                ""
            }
        );
        for run in &r.runs {
            println!(
                "{}-constraint: ATE {}, coverage {:.0} %, {} failed frames, {:.0} frames/s{}",
                run.constraint,
                run.ate_cm
                    .map_or("- (no ground truth)".to_string(), |a| format!("{a:.2} cm")),
                100.0 * run.coverage,
                run.failed_frames,
                run.fps,
                run.first_error
                    .as_ref()
                    .map_or(String::new(), |e| format!(", first error: {e}"))
            );
        }
        return Ok(());
    }
    anyhow::ensure!(
        (1..=10).contains(&args.sequences),
        "--sequences must be 1 to 10"
    );
    let mut config = SyntheticConfig::new(args.quick, args.seed);
    config.sequences = args.sequences;
    config.constraints = constraints;
    config.params = params;
    config.out = args.out.clone();
    config.progress = true;
    let results = run_synthetic(&config)?;
    println!(
        "ttcdist-trajectory: {} synthetic sequences (seed {}), constraints {}",
        results.sequences.len(),
        results.seed,
        config
            .constraints
            .iter()
            .map(|&c| constraint_name(c))
            .collect::<Vec<_>>()
            .join(", ")
    );
    print!("{}", table(&results));
    let mut t =
        embodied::report::Table::new(["headline", "ours", "dissertation", "goal", "met", "note"]);
    for h in headlines(&results) {
        t.row([
            h.figure,
            h.ours.map_or("-".into(), |v| format!("{v:.2}")),
            h.dissertation.map_or("-".into(), |v| format!("{v:.2}")),
            h.goal,
            h.met
                .map_or("-".into(), |m| if m { "yes" } else { "no" }.to_string()),
            h.note,
        ]);
    }
    print!("\n{}", t.render());
    if let Some(out) = &args.out {
        eprintln!("ttcdist-trajectory: wrote {}", out.display());
    }
    Ok(())
}
