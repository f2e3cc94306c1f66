//! `ttcdist-trajectory`: chapter 2's trajectory experiment (Table 2.1, Fig. 2.1) on
//! synthetic sequences (default) or on a real recording (`--euroc`, `--mcap`).
//!
//! ```text
//! cargo run --release --bin ttcdist-trajectory -- [--quick] [--seed N] [--out DIR]
//! cargo run --release --bin ttcdist-trajectory -- --euroc DIR [--rect x,y,w,h] -o DIR
//! ```

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, ValueEnum};
use embodied::cli::{self, RunArgs, flag};
use embodied::experiments::ttcdist_trajectory::real::{RealConfig, Source, run_real};
use embodied::experiments::ttcdist_trajectory::{
    Constraint, PhiSlant, PipelineParams, SyntheticConfig, constraint_name, headlines,
    run_synthetic, table,
};
use embodied_sim::worlds::ttc::ImuVariant;
use lk_tracker::Rect;
use ttcdist::bias::BiasEstimation;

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
/// same pipeline runs on the camera and IMU; the patch is --rect x,y,w,h or the most
/// textured 100x100 window near the centre; writes phi.tum / tau.tum and the ATE when
/// ground truth is present (EuRoC state_groundtruth_estimate0, or --pose-topic). A run
/// in which a constraint never produced a position (acceleration below the 2 m/s^2
/// gate throughout, a one-frame recording) exits 1; so does one whose ground truth could
/// not be aligned.
///
/// Without -o nothing is written.
///
/// --quick: Small settings for a smoke test: two 4 s sequences, no supersampling.
#[derive(Parser, Debug)]
#[command(name = "ttcdist-trajectory", version, about, long_about, after_help = cli::AFTER_HELP)]
struct Args {
    #[command(flatten)]
    run: RunArgs,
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
    #[arg(long = "rect", alias = "patch", value_parser = cli::check::parse_rect)]
    rect: Option<Rect>,
    /// Stop a recording after this many frames (at least 2).
    #[arg(long)]
    max_frames: Option<usize>,
    /// Read Phi from the affine as (2.3) literally (fronto-parallel plane, the
    /// dissertation's setting) instead of the default slanted-plane model (docs/ttcdist.md).
    #[arg(long)]
    fronto_parallel_phi: bool,
    /// The IMU of the synthetic sequences: ideal (chapter 2's simulation: noise, bias walk,
    /// 0.15 deg/s and 0.05 m/s^2 fixed biases), consumer (BMI055 turn-on biases up to
    /// 1 deg/s and 70 mg per axis, scale factor, misalignment, 2 cm lever arm) or tactical
    /// (the same with ADIS16448-scale biases, 0.1 deg/s and 0.05 m/s^2).
    #[arg(long, value_enum, default_value_t = ImuArg::Ideal)]
    imu: ImuArg,
    /// IMU bias estimation: online (ours, docs/ttcdist.md "IMU biases") or none (the
    /// dissertation's estimator).
    #[arg(long, value_enum, default_value_t = BiasArg::Online)]
    imu_bias: BiasArg,
    /// IMU stamps lag the motion they measure by this much (ms); the recording's camera-IMU
    /// time offset (camera_info has none; EuRoC's T_BS none either).
    #[arg(long, default_value_t = 0.0)]
    imu_time_offset_ms: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ImuArg {
    Ideal,
    Consumer,
    Tactical,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum BiasArg {
    Online,
    None,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Which {
    Phi,
    Tau,
    Both,
}

fn main() -> std::process::ExitCode {
    cli::run_main("ttcdist-trajectory", run)
}

fn run() -> Result<()> {
    let args = Args::parse();
    if let Some(n) = args.max_frames {
        flag("--max-frames", "").count(n, 2, usize::MAX)?;
    }
    let sequences = flag("--sequences", "").count(args.sequences, 1, 10)?;
    if let Some(p) = &args.intrinsics {
        anyhow::ensure!(p.is_file(), "--intrinsics {}: no such file", p.display());
    }
    if args.mcap.is_some() && args.intrinsics.is_none() {
        anyhow::bail!("--mcap needs --intrinsics FILE (camera_info, OpenCV or EuRoC YAML)");
    }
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
        bias: match args.imu_bias {
            BiasArg::Online => BiasEstimation::Online,
            BiasArg::None => BiasEstimation::None,
        },
        imu_time_offset_s: flag("--imu-time-offset-ms", "ms").within(
            args.imu_time_offset_ms,
            -1000.0,
            1000.0,
        )? * 1e-3,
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
    let out = args.run.out.prepare()?;
    if let Some(source) = source {
        let config = RealConfig {
            constraints,
            params: params.clone(),
            patch: args.rect,
            intrinsics: args.intrinsics.clone(),
            out: out.as_ref().map(|o| o.path().to_path_buf()),
            progress: true,
            max_frames: args.max_frames,
        };
        let r = run_real(&source, &config)?;
        let dir = out.map(cli::OutDir::commit).transpose()?;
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
                match (run.ate_cm, &run.ate_error) {
                    (Some(a), _) => format!("{a:.2} cm"),
                    (None, Some(e)) => format!("- (the alignment failed: {e})"),
                    (None, None) => "- (no ground truth)".to_string(),
                },
                100.0 * run.coverage,
                run.failed_frames,
                run.fps,
                run.first_error
                    .as_ref()
                    .map_or(String::new(), |e| format!(", first error: {e}"))
            );
        }
        for run in &r.runs {
            if let Some(b) = &run.imu_bias {
                let show = |c: &ttcdist::bias::Component, scale: f64| {
                    c.value().map_or("not observable".to_string(), |v| {
                        format!("{:.4}", v * scale)
                    })
                };
                println!(
                    "{}-constraint IMU biases ({} windows): gyro (deg/s) [{}, {}, {}], accelerometer (m/s^2) [{}, {}, {}]",
                    run.constraint,
                    b.windows,
                    show(&b.gyro_rps[0], 180.0 / std::f64::consts::PI),
                    show(&b.gyro_rps[1], 180.0 / std::f64::consts::PI),
                    show(&b.gyro_rps[2], 180.0 / std::f64::consts::PI),
                    show(&b.accel_mps2[0], 1.0),
                    show(&b.accel_mps2[1], 1.0),
                    show(&b.accel_mps2[2], 1.0),
                );
            }
        }
        if let Some(dir) = dir {
            println!("wrote {}", dir.display());
        }
        if let Some(why) = &r.ended_early {
            return cli::no_estimate(format!("ended early: {why}"));
        }
        return real_outcome(&r);
    }
    let mut config = SyntheticConfig::new(args.run.quick, args.run.seed);
    config.sequences = sequences;
    config.constraints = constraints;
    config.params = params;
    config.imu = match args.imu {
        ImuArg::Ideal => ImuVariant::Ideal,
        ImuArg::Consumer => ImuVariant::Consumer,
        ImuArg::Tactical => ImuVariant::Tactical,
    };
    config.out = out.as_ref().map(|o| o.path().to_path_buf());
    config.progress = true;
    let results = run_synthetic(&config)?;
    let dir = out.map(cli::OutDir::commit).transpose()?;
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
    if let Some(dir) = dir {
        eprintln!("ttcdist-trajectory: wrote {}", dir.display());
    }
    Ok(())
}

/// Exit status 1 (docs/cli.md) when a constraint estimated no position at all, or its
/// ground truth could not be aligned.
fn real_outcome(r: &embodied::experiments::ttcdist_trajectory::real::RealResults) -> Result<()> {
    for run in &r.runs {
        if run.coverage == 0.0 {
            return cli::no_estimate(format!(
                "the {}-constraint estimated no position in {} frames{}: the depth needs \
                 acceleration above the 2 m/s^2 gate on some axis within the 2 s window (a \
                 recording with more motion, or more frames)",
                run.constraint,
                r.frames,
                run.first_error
                    .as_ref()
                    .map_or(String::new(), |e| format!(" (first error: {e})"))
            ));
        }
        if let Some(e) = &run.ate_error {
            return cli::no_estimate(format!(
                "the {}-constraint's trajectory could not be aligned to the ground truth: {e}",
                run.constraint
            ));
        }
    }
    Ok(())
}
