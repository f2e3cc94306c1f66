//! `insertion-world`: chapter 4's insertion world for an outside controller, and its
//! campaign statistics.
//!
//! `--stdio` serves the line protocol of `embodied_sim::worlds::insertion::protocol`: one
//! JSON command per line on stdin (`{"pose_mm_deg": [x, y, z, a, b, c]}`), one JSON tick
//! report per line on stdout. `--campaign` runs the seeded random campaign of
//! `embodied_sim::worlds::insertion::campaign` and prints its penetration and solver
//! statistics. `--list` names the locks and assemblies `--lock` takes.

use std::io::{BufWriter, Write};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Parser;
use rayon::prelude::*;

use embodied::cli::{self, RunArgs, flag};
use embodied::report::{Table, machine_description, progress, write_json};
use embodied_sim::worlds::insertion::campaign::{
    CampaignParams, CampaignReport, DITHER_AMPLITUDE, DITHER_HZ, run_trial, start_pose,
};
use embodied_sim::worlds::insertion::protocol::{self, NoTactile};
use embodied_sim::worlds::insertion::world::pose_from_mm_deg;
use embodied_sim::worlds::insertion::{Fixture, InsertionWorld, WorldParams};

/// Drive chapter 4's simulated insertion world (locks and peg-in-hole assemblies) over
/// JSON lines (--stdio), or run its random campaign (--campaign) and write its
/// penetration and solver statistics to --out.
///
/// Protocol: one JSON object per line in, `{"pose_mm_deg": [x, y, z, a, b, c]}` (mm,
/// intrinsic x-y-z Euler degrees; `[0, 0, 0, 0, 0, 0]` holds the object aligned, tip at the
/// face, insertion along -y); one per tick out: `{"t_s", "pose_mm_deg" (measured),
/// "inserted", "flagged", "tactile"}`. A bad line ends the session with exit status 2 naming its number.
///
/// Examples: `insertion-world --list`;
/// `echo '{"pose_mm_deg": [0, -5, 0, 0, 0, 0]}' | insertion-world --stdio --lock dimpled`;
/// `insertion-world --campaign --trials 100 --seed 7 -o out/campaign`.
///
/// --quick: Small campaign settings (10 trials of 3 s): for tests and CI.
#[derive(Parser, Debug)]
#[command(
    name = "insertion-world",
    version,
    about,
    long_about,
    after_help = cli::AFTER_HELP,
    allow_negative_numbers = true
)]
struct Args {
    /// Serve the line protocol on stdin/stdout.
    #[arg(long)]
    stdio: bool,

    /// Run the random campaign, print its statistics and write results.json into --out
    /// (default results/insertion-world).
    #[arg(long, conflicts_with = "stdio")]
    campaign: bool,

    /// Print the locks and assemblies and exit.
    #[arg(long)]
    list: bool,

    /// The lock or assembly (see --list).
    #[arg(long, default_value = "pin-tumbler")]
    lock: String,

    /// Start pose of the gripper for --stdio: x,y,z,a,b,c (mm, degrees).
    #[arg(long, value_delimiter = ',', num_args = 6, allow_negative_numbers = true, default_values_t = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0])]
    start: Vec<f64>,

    /// Campaign trials (1 to 100000).
    #[arg(long, default_value_t = 100)]
    trials: usize,

    /// Simulated seconds per campaign trial (above 0 s, at most 3600 s).
    #[arg(long, default_value_t = 20.0)]
    seconds: f64,

    /// No progress bar or progress lines.
    #[arg(long)]
    no_progress: bool,

    #[command(flatten)]
    run: RunArgs,
}

fn main() -> std::process::ExitCode {
    cli::run_main("insertion-world", || run(Args::parse()))
}

fn run(args: Args) -> Result<()> {
    if args.list {
        let mut table = Table::new(["name", "what"]).left_aligned(2);
        for f in Fixture::ALL {
            table.row([f.name(), f.describe()]);
        }
        print!("{}", table.render());
        return Ok(());
    }
    let fixture =
        Fixture::from_name(&args.lock).with_context(|| format!("--lock {}", args.lock))?;
    if args.stdio {
        serve(&args, fixture)
    } else if args.campaign {
        campaign(&args, fixture)
    } else {
        anyhow::bail!("nothing to do: give --stdio, --campaign or --list (see --help)")
    }
}

fn serve(args: &Args, fixture: Fixture) -> Result<()> {
    let start: [f64; 6] = args
        .start
        .as_slice()
        .try_into()
        .map_err(|_| anyhow::anyhow!("--start needs 6 numbers x,y,z,a,b,c (mm, deg)"))?;
    let gripper = pose_from_mm_deg(&start).context("--start")?;
    let mut world = InsertionWorld::from_setup(fixture.build()?, WorldParams::default(), gripper)?;
    let stdin = std::io::stdin().lock();
    let stdout = BufWriter::new(std::io::stdout().lock());
    protocol::serve(&mut world, &mut NoTactile, stdin, stdout)?;
    Ok(())
}

fn campaign(args: &Args, fixture: Fixture) -> Result<()> {
    let (trials, seconds) = if args.run.quick {
        (10, 3.0)
    } else {
        (
            flag("--trials", "").count(args.trials, 1, 100_000)?,
            flag("--seconds", "s").positive_up_to(args.seconds, 3600.0)?,
        )
    };
    let dir = args.run.out.prepare_or("results/insertion-world")?;
    let params = CampaignParams {
        fixture,
        trials,
        seed: args.run.seed,
        duration_s: seconds,
        ..CampaignParams::default()
    };
    let bar = progress(
        Some(trials as u64),
        fixture.name(),
        "trials",
        !args.no_progress,
    );
    let started = Instant::now();
    let results = (0..trials)
        .into_par_iter()
        .map(|i| {
            let r = run_trial(&params, start_pose(&params, i));
            bar.inc(1);
            r
        })
        .collect::<Result<Vec<_>, _>>()
        .context("a campaign trial failed")?;
    bar.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    let report = CampaignReport { trials: results };
    let (ticks, substeps, flagged, failed) = report.counts();
    let mut table = Table::new(["figure", "value"]).left_aligned(1);
    let rows: Vec<(&str, String)> = vec![
        ("fixture", fixture.name().to_string()),
        ("trials", trials.to_string()),
        ("simulated s per trial", format!("{seconds}")),
        ("seed", args.run.seed.to_string()),
        ("ticks / substeps", format!("{ticks} / {substeps}")),
        (
            "penetration max (um)",
            format!("{:.2}", 1e3 * report.max_penetration_mm()),
        ),
        (
            "penetration p99 (um)",
            format!("{:.2}", 1e3 * report.penetration_quantile_mm(0.99)),
        ),
        (
            "flagged substeps",
            format!(
                "{flagged} ({:.4} %)",
                100.0 * flagged as f64 / substeps.max(1) as f64
            ),
        ),
        ("failed programs", failed.to_string()),
        (
            "trials with a flagged substep",
            report.flagged_trials().to_string(),
        ),
        (
            "trials inserted (scripted push, no controller)",
            report.inserted_trials().to_string(),
        ),
        ("wall time (s)", format!("{wall_s:.1}")),
        (
            "wall time per tick (ms, all threads)",
            format!("{:.3}", 1e3 * wall_s / ticks.max(1) as f64),
        ),
    ];
    for (k, v) in &rows {
        table.row([k.to_string(), v.clone()]);
    }
    print!("{}", table.render());
    {
        let json = serde_json::json!({
            "fixture": fixture.name(),
            "seed": args.run.seed,
            "trials": trials,
            "duration_s": seconds,
            "max_offset_mm": params.max_offset_mm,
            "max_angle_deg": params.max_angle_deg,
            "push_speed_mm_s": params.push_speed_mm_s,
            "dither_amplitude_mm_deg": DITHER_AMPLITUDE,
            "dither_hz": DITHER_HZ,
            "dt_s": params.world.dt_s,
            "penetration_tolerance_mm": params.world.solver.penetration_tolerance_mm,
            "ticks": ticks,
            "substeps": substeps,
            "penetration_max_mm": report.max_penetration_mm(),
            "penetration_p99_mm": report.penetration_quantile_mm(0.99),
            "flagged_substeps": flagged,
            "failed_programs": failed,
            "flagged_trials": report.flagged_trials(),
            "inserted_trials": report.inserted_trials(),
            "wall_s": wall_s,
            "machine": machine_description(),
            "per_trial": report.trials.iter().map(|t| serde_json::json!({
                "start_mm_deg": t.start_mm_deg,
                "depth_mm": t.depth_mm,
                "inserted": t.inserted,
                "substeps": t.substeps,
                "flagged_substeps": t.flagged_substeps,
                "failed_substeps": t.failed_substeps,
                "max_penetration_mm": t.tick_penetration_mm.iter().copied().fold(0.0, f64::max),
                "slip_mm": t.slip_mm,
            })).collect::<Vec<_>>(),
        });
        write_json(&dir.path().join("results.json"), &json)?;
    }
    let dir = dir.commit()?;
    println!("results in {}", dir.display());
    std::io::stdout().flush()?;
    Ok(())
}
