//! `evr-touch`: uncalibrated touching in simulation (chapter 3, Tables 3.1 and 3.2).
//!
//! ```text
//! cargo run --release --bin evr-touch -- [--quick] [--seed N] [--trials N] [--out DIR]
//! ```

use std::path::PathBuf;

use anyhow::Result;
use clap::Parser;
use embodied::experiments::{Settings, evr_touch};
use embodied::report::Table;

/// Uncalibrated touching (Fig. 3.2) on a simulated RoboMaster-like base: an open-loop
/// 1/3 Hz oscillation for 10 s, the target's width in embodied units from (3.11) over a
/// 3 s window, a PID approach at 0.3 embodied units/s, and the body's extent at contact.
///
/// Reproduces Table 3.1 (starts 50-350 cm from a 15 cm target, b = 0.5, 1, 2, skipping
/// the starts where the oscillation would hit the target) and the target-width half of
/// Table 3.2 (3.75, 7.5, 15 cm at 150 cm). Writes results.json and the figures
/// (Figs. 3.3-3.5, 3.9) into --out and prints our table beside the dissertation's.
#[derive(Parser, Debug)]
#[command(name = "evr-touch", version, about, long_about)]
struct Args {
    /// Small settings (one cell, one trial, a 384x216 camera): for tests and CI.
    #[arg(long)]
    quick: bool,
    /// Seed of the image noise and target placement.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Trials per cell (default 5, 1 with --quick).
    #[arg(long)]
    trials: Option<usize>,
    /// Output folder.
    #[arg(short = 'o', long, default_value = "results/evr-touch")]
    out: PathBuf,
}

fn main() -> Result<()> {
    let args = Args::parse();
    let settings = Settings {
        quick: args.quick,
        seed: args.seed,
        out: args.out,
    };
    let trials = args.trials.unwrap_or(if args.quick { 1 } else { 5 });
    let headlines = evr_touch::run(&settings, trials)?;
    let mut t = Table::new(["figure", "ours", "dissertation", "goal", "met"]).left_aligned(1);
    for h in &headlines {
        t.row([
            h.figure.clone(),
            h.ours.map_or("-".into(), |v| format!("{v:.2}")),
            h.dissertation.map_or("-".into(), |v| format!("{v:.2}")),
            h.goal.clone(),
            h.met
                .map_or("-".into(), |m| if m { "yes".into() } else { "no".into() }),
        ]);
    }
    println!("{}", t.render());
    println!("results in {}", settings.out.display());
    Ok(())
}
