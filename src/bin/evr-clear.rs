//! `evr-clear`: uncalibrated clearing in simulation (chapter 3, Table 3.2, Fig. 3.6).
//!
//! ```text
//! cargo run --release --bin evr-clear -- [--quick] [--seed N] [--trials N] [--turning-radius-cm R] [-o DIR] [--force]
//! ```

use anyhow::Result;
use clap::Parser;
use embodied::cli::{self, RunArgs, flag};
use embodied::experiments::evr_clear;

/// Uncalibrated clearing (Fig. 3.6) on a simulated RoboMaster-like base: the robot
/// measures its width by touching, oscillates in front of an opening between two blue
/// panels to measure the opening in embodied units (3.11), decides whether it fits
/// (3.21), and passes through with the touching controller if it does.
///
/// Reproduces the opening half of Table 3.2 (12.5, 25, 37.5 cm at 150 cm, b = 0.5, 1, 2)
/// and sweeps openings from 0.7x to 1.5x the body's width. Writes results.json and
/// figures (Figs. 3.7, 3.8) into --out.
///
/// --quick: Small settings (b = 1, the 37.5 cm opening, one sweep point, a 384x216 camera): for tests and CI.
#[derive(Parser, Debug)]
#[command(name = "evr-clear", version, about, long_about, after_help = cli::AFTER_HELP, allow_negative_numbers = true)]
struct Args {
    /// Trials per Table 3.2 cell, at least 1 (default 5, 1 with --quick).
    #[arg(long)]
    trials: Option<usize>,
    /// Distance of the camera's optical centre from its pan axis (cm, 0 to 20). 0 (a
    /// nodal mount) lets the touches see the full body width; the dissertation's mount
    /// had 3.15.
    #[arg(long, default_value_t = 0.0)]
    turning_radius_cm: f64,
    #[command(flatten)]
    run: RunArgs,
}

fn run() -> Result<()> {
    let args = Args::parse();
    let trials = flag("--trials", "").count(
        args.trials.unwrap_or(if args.run.quick { 1 } else { 5 }),
        1,
        usize::MAX,
    )?;
    let radius_cm = flag("--turning-radius-cm", "cm").within(args.turning_radius_cm, 0.0, 20.0)?;
    cli::run_experiment("evr-clear", &args.run, 2, |settings| {
        evr_clear::run(settings, trials, radius_cm / 100.0)
    })
}

fn main() -> std::process::ExitCode {
    cli::run_main("evr-clear", run)
}
