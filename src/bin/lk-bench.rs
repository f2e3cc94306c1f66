//! `lk-bench`: speed, accuracy and basin of convergence of the inverse-compositional
//! Lucas–Kanade solver for each warp, on fixed, seeded synthetic image pairs.
//!
//! ```text
//! cargo run --release --bin lk-bench -- [--json FILE] [--basin] [--quick]
//! ```

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Parser;
use embodied::cli::{self, OutFile, flag};
use embodied::report::{Table, machine_description, progress};
use indicatif::ProgressBar;
use lk_tracker::basin::{self, BasinConfig, WarpKind};
use lk_tracker::synth::{self, Problem, add_gaussian_noise, corner_rms_px};
use lk_tracker::{Affine, Homography, Rotation, Solver, Status, Translation, Warp};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Measure the LK solver on fixed, seeded synthetic pairs: solves per second (single
/// thread, warm-started within 0.5 px of the truth), corner accuracy without noise and with
/// Gaussian noise of sigma 2/255, and (with --basin) the basin of convergence per warp with
/// and without the pyramid.
///
/// Problems (the issue's sizes): affine on a 100x100 patch subsampled to 4000 px
/// (chapter 2); homography on a 320x240 frame with 10% margins (chapter 4); rotation on a
/// full 320x180 frame (chapter 5); translation on a 31x31 patch.
#[derive(Parser, Debug)]
#[command(name = "lk-bench", version, about, long_about, after_help = cli::AFTER_HELP)]
struct Args {
    /// Write every figure of the table as JSON to this file (its folder is checked before
    /// the work; the file is replaced at the end).
    #[arg(long)]
    json: Option<PathBuf>,
    /// Seed of the textures, true warps, initial guesses and noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Image pairs per warp (at least 1).
    #[arg(long, default_value_t = 8)]
    pairs: usize,
    /// Time spent timing each pair (s, above 0 and at most 60).
    #[arg(long, default_value_t = 0.25)]
    seconds_per_pair: f64,
    /// Also measure the basin of convergence (slower: a few minutes in release mode).
    #[arg(long)]
    basin: bool,
    /// Trials per basin magnitude (at least 1).
    #[arg(long, default_value_t = 40)]
    trials: usize,
    /// Small settings for a smoke test (2 pairs, short timing, 8 basin trials).
    #[arg(long)]
    quick: bool,
}

/// Figures of one warp.
#[derive(Debug, Serialize)]
struct WarpReport {
    warp: &'static str,
    problem: String,
    pixels: usize,
    /// Median over pairs of the solves per second (warm start).
    solves_per_s: f64,
    /// Median solve time (microseconds).
    median_us: f64,
    /// The issue's goal (solves per second), when it sets one.
    goal_solves_per_s: Option<f64>,
    /// Mean Gauss–Newton iterations of a warm-started solve.
    mean_iterations: f64,
    /// Corner RMS error (px) from the identity, noise-free: median and maximum over pairs.
    corner_rms_clean_median_px: f64,
    /// Maximum over pairs, noise-free.
    corner_rms_clean_max_px: f64,
    /// Corner RMS error (px), image noise sigma 2/255: median over pairs.
    corner_rms_noisy_median_px: f64,
    /// Maximum over pairs, with noise.
    corner_rms_noisy_max_px: f64,
    /// Pairs whose solves did not all end usable (converged or iteration limit).
    failed_pairs: usize,
}

#[derive(Debug, Serialize)]
struct BasinReport {
    warp: &'static str,
    perturbation: &'static str,
    unit: &'static str,
    pyramid_levels: usize,
    /// Largest magnitude up to which at least 95% of the trials succeeded.
    reach_95: Option<f64>,
    magnitudes: Vec<f64>,
    success_rates: Vec<f64>,
}

#[derive(Debug, Serialize)]
struct Results {
    binary: &'static str,
    machine: String,
    seed: u64,
    pairs: usize,
    seconds_per_pair: f64,
    noise_sigma: f64,
    warm_start_offset_px: f64,
    warps: Vec<WarpReport>,
    basin: Vec<BasinReport>,
}

const NOISE_SIGMA: f64 = 2.0 / 255.0;
const WARM_OFFSET_PX: f64 = 0.5;

fn main() -> std::process::ExitCode {
    cli::run_main("lk-bench", run)
}

fn run() -> Result<()> {
    let mut args = Args::parse();
    if args.quick {
        args.pairs = args.pairs.min(2);
        args.seconds_per_pair = args.seconds_per_pair.min(0.02);
        args.trials = args.trials.min(8);
    }
    flag("--pairs", "").count(args.pairs, 1, usize::MAX)?;
    flag("--trials", "").count(args.trials, 1, usize::MAX)?;
    flag("--seconds-per-pair", "s").positive_up_to(args.seconds_per_pair, 60.0)?;
    let json = args
        .json
        .as_deref()
        .map(|path| OutFile::prepare("--json", path))
        .transpose()?;
    if cfg!(debug_assertions) {
        eprintln!("lk-bench: note: a debug build; run with --release for meaningful speed figures");
    }
    let progress = progress(
        Some(4 * args.pairs as u64),
        "speed and accuracy",
        "solves",
        true,
    );
    let warps = vec![
        bench_warp(
            synth::translation_problem(args.seed)?,
            "31x31 patch, all pixels",
            None,
            &args,
            |_, rng| {
                Translation::from_params(
                    &(),
                    &[rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0)],
                )
            },
            |w, _, (dx, dy)| {
                let p = w.params();
                Translation::from_params(&(), &[p[0] + dx, p[1] + dy])
            },
            &progress,
        )?,
        bench_warp(
            synth::affine_problem(args.seed)?,
            "100x100 patch subsampled to 4000 px",
            Some(20_000.0),
            &args,
            |_, rng| {
                let mut p = [0.0; 6];
                for v in &mut p[..4] {
                    *v = rng.random_range(-0.02..0.02);
                }
                p[4] = rng.random_range(-2.0..2.0);
                p[5] = rng.random_range(-2.0..2.0);
                Affine::from_params(&(), &p)
            },
            |w, _, (dx, dy)| {
                let mut p = w.params();
                p[4] += dx;
                p[5] += dy;
                Affine::from_params(&(), &p)
            },
            &progress,
        )?,
        bench_warp(
            synth::homography_problem(args.seed)?,
            "320x240 frame, 10% margins (256x192 px)",
            Some(1_000.0),
            &args,
            |g, rng| {
                let p: Vec<f64> = (0..8).map(|_| rng.random_range(-2.0..2.0)).collect();
                Homography::from_params(g, &p)
            },
            |w, g, (dx, dy)| {
                let mut p = w.params();
                for (i, v) in p.iter_mut().enumerate() {
                    *v += if i % 2 == 0 { dx } else { dy };
                }
                Homography::from_params(g, &p)
            },
            &progress,
        )?,
        bench_warp(
            synth::rotation_problem(args.seed)?,
            "320x180 full frame",
            Some(1_000.0),
            &args,
            |g, rng| {
                let p: Vec<f64> = (0..3).map(|_| rng.random_range(-0.01..0.01)).collect();
                Rotation::from_params(g, &p)
            },
            |w, g, (dx, dy)| {
                // A rotation about y (x) moves the image by about fx * angle (fy * angle).
                let mut p = w.params();
                p[0] -= dy / g.fy();
                p[1] += dx / g.fx();
                Rotation::from_params(g, &p)
            },
            &progress,
        )?,
    ];
    progress.finish_and_clear();

    let mut table = Table::new([
        "warp",
        "problem",
        "solves/s",
        "goal",
        "median µs",
        "iters",
        "corner px (clean)",
        "corner px (σ=2/255)",
    ])
    .left_aligned(2);
    for w in &warps {
        table.row([
            w.warp.to_string(),
            w.problem.clone(),
            format!("{:.0}", w.solves_per_s),
            w.goal_solves_per_s
                .map_or("-".into(), |g| format!(">= {g:.0}")),
            format!("{:.1}", w.median_us),
            format!("{:.2}", w.mean_iterations),
            format!(
                "{:.4} (max {:.4})",
                w.corner_rms_clean_median_px, w.corner_rms_clean_max_px
            ),
            format!(
                "{:.4} (max {:.4})",
                w.corner_rms_noisy_median_px, w.corner_rms_noisy_max_px
            ),
        ]);
    }
    println!(
        "LK solver, one thread, {} pairs per warp, seed {}",
        args.pairs, args.seed
    );
    println!("machine: {}", machine_description());
    println!("accuracy goals: corner RMS < 0.02 px clean, < 0.1 px with noise sigma 2/255");
    print!("{}", table.render());

    let mut basin_reports = Vec::new();
    if args.basin {
        basin_reports = measure_basins(&args)?;
        let mut table = Table::new(["warp", "perturbation", "pyramid", "95% reach"]);
        for b in &basin_reports {
            table.row([
                b.warp.to_string(),
                b.perturbation.to_string(),
                b.pyramid_levels.to_string(),
                format_reach(b),
            ]);
        }
        println!();
        println!(
            "basin of convergence ({} trials per magnitude, success = corner RMS < 0.1 px)",
            args.trials
        );
        print!("{}", table.render());
    }

    if let Some(json) = &json {
        let results = Results {
            binary: "lk-bench",
            machine: machine_description(),
            seed: args.seed,
            pairs: args.pairs,
            seconds_per_pair: args.seconds_per_pair,
            noise_sigma: NOISE_SIGMA,
            warm_start_offset_px: WARM_OFFSET_PX,
            warps,
            basin: basin_reports,
        };
        json.write_json(&results)?;
        eprintln!("lk-bench: wrote {}", json.path().display());
    }
    Ok(())
}

/// "6 px", "20.0 deg", "30%", with ">=" when the largest magnitude tried still succeeded.
fn format_reach(b: &BasinReport) -> String {
    let Some(r) = b.reach_95 else {
        return "< smallest tried".to_string();
    };
    let at_top = b.magnitudes.last().is_some_and(|&m| m <= r);
    let value = match b.unit {
        "rad" => format!("{:.1} deg", r.to_degrees()),
        "ratio-1" => format!("{:.0}% scale", r * 100.0),
        unit => format!("{r} {unit}"),
    };
    if at_top { format!(">= {value}") } else { value }
}

fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}

/// Speed (warm start) and accuracy (cold start from the identity) of one warp.
fn bench_warp<W: Warp>(
    problem: Problem<W>,
    description: &str,
    goal: Option<f64>,
    args: &Args,
    truth: impl Fn(&W::Geometry, &mut ChaCha8Rng) -> lk_tracker::Result<W>,
    offset: impl Fn(&W, &W::Geometry, (f64, f64)) -> lk_tracker::Result<W>,
    progress: &ProgressBar,
) -> Result<WarpReport> {
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed ^ 0x1b_be4c);
    let mut solver = Solver::<W>::new(
        problem.template(),
        problem.rect,
        problem.geometry.clone(),
        problem.params.clone(),
    )
    .with_context(|| format!("building the {} solver", W::NAME))?;
    let identity = W::identity(&problem.geometry);
    let (mut rates, mut times_us, mut clean, mut noisy) = (vec![], vec![], vec![], vec![]);
    let (mut iterations, mut solves, mut failed_pairs) = (0usize, 0usize, 0usize);
    for pair in 0..args.pairs {
        let true_warp = truth(&problem.geometry, &mut rng)?;
        let image = problem.render(&true_warp)?;
        let angle = rng.random_range(0.0..std::f64::consts::TAU);
        let init = offset(
            &true_warp,
            &problem.geometry,
            (WARM_OFFSET_PX * angle.cos(), WARM_OFFSET_PX * angle.sin()),
        )?;
        // Speed: repeat the warm-started solve for the time budget.
        let budget = Duration::from_secs_f64(args.seconds_per_pair);
        let start = Instant::now();
        let (mut n, mut pair_ok) = (0usize, true);
        while n == 0 || start.elapsed() < budget {
            let (_, info) = solver.solve(&image, &init)?;
            iterations += info.iterations;
            pair_ok &= info.status.is_usable();
            n += 1;
        }
        let elapsed = start.elapsed().as_secs_f64();
        solves += n;
        rates.push(n as f64 / elapsed);
        times_us.push(elapsed / n as f64 * 1e6);
        // Accuracy: from the identity, clean and with noise.
        let (w, info) = solver.solve(&image, &identity)?;
        pair_ok &= info.status.is_usable();
        clean.push(corner_rms_px(&w, &true_warp, &problem.rect));
        let mut noisy_image = image.clone();
        add_gaussian_noise(
            &mut noisy_image,
            NOISE_SIGMA,
            args.seed.wrapping_add(pair as u64),
        )?;
        let (w, info) = solver.solve(&noisy_image, &identity)?;
        pair_ok &= info.status.is_usable() || info.status == Status::MaxIterations;
        noisy.push(corner_rms_px(&w, &true_warp, &problem.rect));
        failed_pairs += usize::from(!pair_ok);
        progress.inc(1);
    }
    let max = |v: &[f64]| v.iter().copied().fold(f64::NAN, f64::max);
    Ok(WarpReport {
        warp: W::NAME,
        problem: description.to_string(),
        pixels: solver.template_info().num_pixels,
        solves_per_s: median(&mut rates),
        median_us: median(&mut times_us),
        goal_solves_per_s: goal,
        mean_iterations: iterations as f64 / solves.max(1) as f64,
        corner_rms_clean_max_px: max(&clean),
        corner_rms_clean_median_px: median(&mut clean),
        corner_rms_noisy_max_px: max(&noisy),
        corner_rms_noisy_median_px: median(&mut noisy),
        failed_pairs,
    })
}

fn measure_basins(args: &Args) -> Result<Vec<BasinReport>> {
    let kinds = [
        WarpKind::Translation,
        WarpKind::Affine,
        WarpKind::Homography,
        WarpKind::Rotation,
    ];
    let jobs: Vec<(WarpKind, basin::Perturbation, usize)> = kinds
        .iter()
        .flat_map(|&k| {
            k.perturbations()
                .iter()
                .flat_map(move |&p| [1usize, 3].map(|levels| (k, p, levels)))
        })
        .collect();
    let progress = progress(
        Some(jobs.len() as u64),
        "basin of convergence",
        "solves",
        true,
    );
    let mut out = Vec::new();
    for (kind, perturbation, levels) in jobs {
        let config = BasinConfig {
            magnitudes: perturbation.default_magnitudes(),
            trials: args.trials,
            seed: args.seed,
            pyramid_levels: levels,
            ..BasinConfig::default()
        };
        let curve = basin::measure(kind, perturbation, &config)
            .with_context(|| format!("basin of {} / {}", kind.name(), perturbation.name()))?;
        out.push(BasinReport {
            warp: curve.warp,
            perturbation: perturbation.name(),
            unit: curve.unit,
            pyramid_levels: levels,
            reach_95: curve.reach_95,
            magnitudes: curve.points.iter().map(|p| p.magnitude).collect(),
            success_rates: curve.points.iter().map(|p| p.success_rate).collect(),
        });
        progress.inc(1);
    }
    progress.finish_and_clear();
    Ok(out)
}
