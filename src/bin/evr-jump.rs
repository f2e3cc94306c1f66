//! `evr-jump`: uncalibrated jumping (chapter 3, Figs. 3.11 and 3.12) in the rapier world,
//! and `evr-jump plan`, a jump plan from a measurement log recorded elsewhere.
//!
//! ```text
//! cargo run --release --bin evr-jump -- [--quick] [--seed N] [-o DIR] [--force]
//! cargo run --release --bin evr-jump -- plan --log FILE.csv --launch-angle-deg 70 --json plan.json
//! ```

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};
use embodied::cli::{self, OutFile, RunArgs, flag};
use embodied::experiments::evr_jump;

/// Uncalibrated jumping: a robot that knows neither its mass, leg strength, actuator lag,
/// gravity nor the gap oscillates for 10 s watching a red line on the far platform,
/// identifies its legs, the distance and gravity in the unit of its own leg command
/// (3.23, 3.17) and jumps with a minimum-total-variation push (3.24, 3.25). By default
/// runs the sweeps of Figs. 3.11/3.12 and writes results.json and figures into --out.
///
/// --quick: Small settings (two gaps and the quantization offsets): for tests and CI.
#[derive(Parser, Debug)]
#[command(name = "evr-jump", version, about, long_about, after_help = cli::AFTER_HELP)]
struct Args {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Plans a jump from a CSV log `t_s,u,phi` (one row per control step, phi empty
    /// between frames, time 0 four seconds before the oscillation) and writes the JSON
    /// plan (`dt_s`, `ctrl`, `d_embodied`, `g_bias`, `v_launch`, `d_m`, `qp_ms`). A
    /// `.mcap` log carries the same signals as `std_msgs/msg/Float64MultiArray` on
    /// `/evr_jump/u` (value `leg`, every control step) and `/evr_jump/phi` (value `phi`,
    /// every camera frame), stamped by the log time.
    Plan {
        /// The measurement log (CSV, or MCAP by its `.mcap` extension).
        #[arg(long)]
        log: PathBuf,
        /// Launch angle above the horizontal (deg, strictly between 0 and 90).
        #[arg(long, default_value_t = 70.0)]
        launch_angle_deg: f64,
        /// Where to write the plan (replaced at the end; its folder is checked first).
        #[arg(long)]
        json: PathBuf,
    },
}

fn run() -> Result<()> {
    let args = Args::parse();
    if let Some(Command::Plan {
        log,
        launch_angle_deg,
        json,
    }) = args.command
    {
        let angle_deg = flag("--launch-angle-deg", "deg").between(launch_angle_deg, 0.0, 90.0)?;
        let json = OutFile::prepare("--json", &json)?;
        let plan = evr_jump::plan_file::plan_from_log(&log, angle_deg)?;
        json.write_json(&plan)?;
        println!(
            "d = {:.4}, g_b = {:.4} (embodied), v_launch = {:.4}, d_m = {:.4}, {} control steps of {} s; QP {:.1} ms -> {}",
            plan.d_embodied,
            plan.g_bias,
            plan.v_launch,
            plan.d_m,
            plan.ctrl.len(),
            plan.dt_s,
            plan.qp_ms,
            json.path().display()
        );
        return Ok(());
    }
    cli::run_experiment("evr-jump", &args.run, 4, evr_jump::reproduce)
}

fn main() -> std::process::ExitCode {
    cli::run_main("evr-jump", run)
}
