//! `evr-touch`: uncalibrated touching in simulation (chapter 3, Tables 3.1 and 3.2).
//!
//! ```text
//! cargo run --release --bin evr-touch -- [--quick] [--seed N] [--trials N] [-o DIR] [--force]
//! ```

use anyhow::Result;
use clap::Parser;
use embodied::cli::{self, RunArgs, flag};
use embodied::experiments::evr_touch;

/// Uncalibrated touching (Fig. 3.2) on a simulated RoboMaster-like base: an open-loop
/// 1/3 Hz oscillation for 10 s, the target's width in embodied units from (3.11) over a
/// 3 s window, a PID approach at 0.3 embodied units/s, and the body's extent at contact.
///
/// Reproduces Table 3.1 (starts 50-350 cm from a 15 cm target, b = 0.5, 1, 2, skipping
/// the starts where the oscillation would hit the target) and the target-width half of
/// Table 3.2 (3.75, 7.5, 15 cm at 150 cm). Writes results.json and the figures
/// (Figs. 3.3-3.5, 3.9) into --out and prints our table beside the dissertation's.
///
/// --quick: Small settings (one cell, one trial, a 384x216 camera): for tests and CI.
#[derive(Parser, Debug)]
#[command(name = "evr-touch", version, about, long_about, after_help = cli::AFTER_HELP)]
struct Args {
    /// Trials per cell, at least 1 (default 5, 1 with --quick).
    #[arg(long)]
    trials: Option<usize>,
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
    cli::run_experiment("evr-touch", &args.run, 2, |settings| {
        evr_touch::run(settings, trials)
    })
}

fn main() -> std::process::ExitCode {
    cli::run_main("evr-touch", run)
}
