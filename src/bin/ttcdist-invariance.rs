//! `ttcdist-invariance`: Fig. 2.4 in simulation — closed-loop control on the
//! Phi-constraint with measured acceleration vs efference copies, actuator gain b in
//! {1, 2}.
//!
//! ```text
//! cargo run --release --bin ttcdist-invariance -- [--quick] [--seed N] [-o DIR] [--force] [--b 1 --b 2]
//! ```

use anyhow::Result;
use clap::Parser;
use embodied::cli::{self, RunArgs, flag};
use embodied::experiments::ttcdist_invariance::{
    InvarianceParams, headlines, print_table, run_all,
};

/// Drive a simulated camera robot to unit distance from a visual target with the
/// Phi-constraint's estimate (K = diag(2, 2), tuned for b = 1), once with measured
/// acceleration and once with efference copies, for each actuator gain b. Prints
/// overshoot, settling time and final error per run and writes results.json,
/// errors.csv and errors.png (the four error curves of Fig. 2.4).
///
/// The robot is a double integrator behind a 0.2 s transport delay and a 0.15 s
/// first-order lag. Phi comes from the target's projected corners with pixel noise.
///
/// --quick: Shorter closed-loop time (12 s instead of 20 s).
#[derive(Parser, Debug)]
#[command(name = "ttcdist-invariance", version, about, long_about, after_help = cli::AFTER_HELP, allow_negative_numbers = true)]
struct Args {
    #[command(flatten)]
    run: RunArgs,
    /// Actuator gains to try (repeatable, each 0.1 to 10); default 1 and 2.
    #[arg(long = "b")]
    gains: Vec<f64>,
}

fn run() -> Result<()> {
    let args = Args::parse();
    let mut params = InvarianceParams::new(args.run.quick);
    if !args.gains.is_empty() {
        for &b in &args.gains {
            flag("--b", "").within(b, 0.1, 10.0)?;
        }
        params.gains = args.gains.clone();
    }
    let out = args.run.out.prepare_or("results/ttcdist-invariance")?;
    let runs = run_all(&params, args.run.seed, args.run.quick, out.path())?;
    let dir = out.commit()?;
    print_table(&runs);
    for h in headlines(&runs, &params) {
        println!(
            "{}: {} (goal {}, {}) {}",
            h.figure,
            h.ours.map_or("-".into(), |v| format!("{v:.3}")),
            h.goal,
            match h.met {
                Some(true) => "met",
                Some(false) => "NOT met",
                None => "-",
            },
            h.note
        );
    }
    println!("wrote {}", dir.display());
    Ok(())
}

fn main() -> std::process::ExitCode {
    cli::run_main("ttcdist-invariance", run)
}
