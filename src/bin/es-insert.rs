//! `es-insert`: extremum seeking wiggling for tactile insertion (chapter 4) in the
//! simulated insertion world, and `es-insert control --stdio`, the controller alone behind
//! a line protocol.
//!
//! ```text
//! cargo run --release --bin es-insert -- [--quick] [--seed N] [-o DIR] [--force] [--trials N]
//! cargo run --release --bin es-insert -- control --stdio --depth-mm 22 < ticks.jsonl
//! ```

use std::io::{BufWriter, stdin, stdout};

use anyhow::Result;
use clap::{Parser, Subcommand};
use embodied::cli::{self, RunArgs, flag};
use embodied::experiments::es_insert as experiment;
use es_insert::InsertParams;

/// Extremum seeking wiggling for tactile insertion: keys into four locks and pegs into
/// holes, guided by the strain a simulated GelSight-like pad sees (homography LK, 4.1),
/// with the dissertation's one set of parameters (4.4, 4.5). Runs Table 4.1 (1-DOF
/// perturbations, 3 trials per cell, CMA-ES beside), Table 4.2 (30 random 6-DOF starts per
/// lock), Table 4.4 (vision-initialized starts; locks, assemblies chamfered and not), an
/// esc+backoff row (a stuck detector, beyond the dissertation) and Fig. 4.4; writes
/// results.json (one record per trial) and fig4_4.png into --out. Success counts only when
/// the world's ground truth agrees.
///
/// --quick: the dimpled lock only, one trial per cell and object, 4 s trials: for tests.
#[derive(Parser, Debug)]
#[command(name = "es-insert", version, about, long_about, after_help = cli::AFTER_HELP, allow_negative_numbers = true)]
struct Args {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: RunArgs,
    /// Trials per Table 4.1 cell, random starts per lock (4.2) and per object (4.4).
    #[arg(long)]
    trials: Option<usize>,
    /// Simulated time limit per trial (s; default 1500, --quick 4).
    #[arg(long)]
    time_limit_s: Option<f64>,
    /// Only these tables (comma-separated: 4.1, 4.2, 4.4).
    #[arg(long, value_delimiter = ',')]
    tables: Vec<String>,
    /// Leave out the esc+backoff row.
    #[arg(long)]
    no_backoff: bool,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The controller alone: JSON lines in ({"t_s", "pose_mm_deg": [x,y,z,a,b,c],
    /// "tactile_png": path or null}; the first line is the start), one JSON line out per
    /// line in ({"t_s", "command_mm_deg", "state", "reason", "loss", "strain_px",
    /// "estimate_mm_deg"}). insertion-world --stdio's tick reports are accepted as they are.
    Control {
        /// Serve the protocol on stdin/stdout.
        #[arg(long)]
        stdio: bool,
        /// Depth to insert from the first line's pose (mm): d of (4.2).
        #[arg(long)]
        depth_mm: f64,
        /// Abort above this strain (px).
        #[arg(long, default_value_t = 60.0)]
        strain_limit_px: f64,
        /// Abort after this long (s).
        #[arg(long, default_value_t = 1500.0)]
        time_limit_s: f64,
    },
}

fn run() -> Result<()> {
    let args = Args::parse();
    if let Some(Command::Control {
        stdio,
        depth_mm,
        strain_limit_px,
        time_limit_s,
    }) = args.command
    {
        if !stdio {
            anyhow::bail!("control: give --stdio (the only transport there is)");
        }
        let depth_mm = flag("--depth-mm", "mm").above(depth_mm, 0.0)?;
        let params = InsertParams {
            strain_limit_px: flag("--strain-limit-px", "px").above(strain_limit_px, 0.0)?,
            time_limit_s: flag("--time-limit-s", "s").above(time_limit_s, 0.0)?,
            ..InsertParams::default()
        };
        es_insert::protocol::serve(
            params,
            depth_mm * 1e-3,
            stdin().lock(),
            BufWriter::new(stdout().lock()),
        )?;
        return Ok(());
    }
    let mut tables = Vec::new();
    for t in &args.tables {
        tables.push(match t.as_str() {
            "4.1" => "4.1",
            "4.2" => "4.2",
            "4.4" => "4.4",
            other => anyhow::bail!("--tables: unknown table `{other}`; there are 4.1, 4.2, 4.4"),
        });
    }
    if let Some(n) = args.trials {
        flag("--trials", "").count(n, 1, 1000)?;
    }
    let time_limit_s = match args.time_limit_s {
        Some(t) => Some(flag("--time-limit-s", "s").above(t, 0.0)?),
        None => None,
    };
    cli::run_experiment("es-insert", &args.run, 1, |settings| {
        let mut config = experiment::Config::for_settings(settings);
        config.trials = args.trials;
        if let Some(t) = time_limit_s {
            config.time_limit_s = t;
        }
        if !tables.is_empty() {
            config.tables = tables.clone();
        }
        config.backoff = !args.no_backoff;
        experiment::reproduce_with(settings, &config)
    })
}

fn main() -> std::process::ExitCode {
    cli::run_main("es-insert", run)
}
