//! `reproduce`: runs every experiment of the dissertation that exists, with its default
//! settings, and prints one summary table of ours against the dissertation's headline
//! figures.
//!
//! ```text
//! cargo run --release --bin reproduce -- [--quick] [--seed N] [-o DIR] [--force] [--only NAME]
//! ```

use std::time::Instant;

use anyhow::Result;
use clap::Parser;
use embodied::cli::{self, RunArgs};
use embodied::experiments::{ALL, Headline, Settings};
use embodied::report::{Table, machine_description, write_json};
use serde::Serialize;

/// Run every experiment of "Fundamentals of Embodied Representation" in simulation and
/// summarize ours against the dissertation's figures.
///
/// Each experiment writes its own `results.json`, plots and logs into `OUT/<name>/`;
/// `OUT/summary.json` collects the headline figures. An experiment that fails is reported
/// and the others still run. The same experiments run alone, with all their options, as
/// their own binaries (`ttcdist-trajectory --help`, ...). Exits 1 when an experiment
/// failed or measured nothing (the summary says which).
///
/// An experiment too long for a default run (`--list` marks it) is listed in the summary
/// as not run; `--only NAME` or `--all` runs it with its defaults, `--quick` runs it quick.
///
/// --quick: Small settings (each experiment's `--quick`): a smoke run in minutes.
#[derive(Parser, Debug)]
#[command(name = "reproduce", version, about, long_about, after_help = cli::AFTER_HELP)]
struct Args {
    #[command(flatten)]
    run: RunArgs,
    /// Run only the experiments whose name contains this (repeatable).
    #[arg(long)]
    only: Vec<String>,
    /// Also run the experiments too long for a default run (`--list` marks them).
    #[arg(long)]
    all: bool,
    /// List the experiments and exit.
    #[arg(long)]
    list: bool,
}

#[derive(Debug, Serialize)]
struct ExperimentOutcome {
    name: &'static str,
    reproduces: &'static str,
    seconds: f64,
    /// `None` when it ran; the error otherwise.
    error: Option<String>,
    /// Why it was left out of this run (too long for a default run), if it was.
    skipped: Option<&'static str>,
    headlines: Vec<Headline>,
}

#[derive(Debug, Serialize)]
struct Summary {
    quick: bool,
    seed: u64,
    machine: String,
    experiments: Vec<ExperimentOutcome>,
}

fn fmt_value(v: Option<f64>) -> String {
    match v {
        Some(v) if v.abs() >= 1000.0 => format!("{v:.0}"),
        Some(v) if v.abs() >= 10.0 => format!("{v:.1}"),
        Some(v) => format!("{v:.2}"),
        None => "-".into(),
    }
}

fn main() -> std::process::ExitCode {
    cli::run_main("reproduce", run)
}

fn run() -> Result<()> {
    let args = Args::parse();
    if args.list {
        for e in ALL {
            match e.long {
                None => println!("{:<22} {}", e.name, e.reproduces),
                Some(why) => println!(
                    "{:<22} {} [long: not in the default run; {why}]",
                    e.name, e.reproduces
                ),
            }
        }
        return Ok(());
    }
    let selected: Vec<_> = ALL
        .iter()
        .filter(|e| args.only.is_empty() || args.only.iter().any(|o| e.name.contains(o.as_str())))
        .collect();
    if selected.is_empty() {
        anyhow::bail!(
            "no experiment matches --only {:?}; `reproduce --list` lists them",
            args.only
        );
    }
    let out = args.run.out.prepare_or("results")?;
    let mut outcomes = Vec::new();
    for e in selected {
        // Named with --only, or --all, or quick: runs. Otherwise a long one is left out.
        if let (Some(why), false) = (e.long, args.all || args.run.quick || !args.only.is_empty()) {
            eprintln!(
                "== {} left out: {why}; `reproduce --only {}` runs it",
                e.name, e.name
            );
            outcomes.push(ExperimentOutcome {
                name: e.name,
                reproduces: e.reproduces,
                seconds: 0.0,
                error: None,
                skipped: Some(why),
                headlines: Vec::new(),
            });
            continue;
        }
        eprintln!("== {} ({})", e.name, e.reproduces);
        let settings = Settings {
            quick: args.run.quick,
            seed: args.run.seed,
            out: out.path().join(e.name),
        };
        let start = Instant::now();
        let result = (e.run)(&settings);
        let seconds = start.elapsed().as_secs_f64();
        let (error, headlines) = match result {
            Ok(h) => (None, h),
            Err(err) => {
                let message = embodied::report::error_chain(&err);
                eprintln!("   {} failed: {message}", e.name);
                (Some(message), Vec::new())
            }
        };
        outcomes.push(ExperimentOutcome {
            name: e.name,
            reproduces: e.reproduces,
            seconds,
            error,
            skipped: None,
            headlines,
        });
    }

    // Notes go under the table as numbered footnotes, so the table stays narrow.
    let mut table = Table::new([
        "experiment",
        "figure",
        "ours",
        "dissertation",
        "goal",
        "met",
        "note",
    ])
    .left_aligned(2);
    let mut notes: Vec<String> = Vec::new();
    for o in &outcomes {
        if let Some(err) = &o.error {
            table.row([o.name.to_string(), format!("not run: {err}")]);
            continue;
        }
        if o.skipped.is_some() {
            table.row([
                o.name.to_string(),
                format!(
                    "not in the default run (long): `reproduce --only {}`",
                    o.name
                ),
            ]);
            continue;
        }
        for h in &o.headlines {
            let met = match h.met {
                Some(true) => "yes",
                Some(false) => "NO",
                None => "",
            };
            let note = if h.note.is_empty() {
                String::new()
            } else {
                let k = match notes.iter().position(|n| *n == h.note) {
                    Some(k) => k,
                    None => {
                        notes.push(h.note.clone());
                        notes.len() - 1
                    }
                };
                format!("[{}]", k + 1)
            };
            table.row([
                o.name.to_string(),
                h.figure.clone(),
                fmt_value(h.ours),
                fmt_value(h.dissertation),
                h.goal.clone(),
                met.to_string(),
                note,
            ]);
        }
    }
    println!(
        "Summary{} (seed {}; {})",
        if args.run.quick {
            ", quick settings"
        } else {
            ""
        },
        args.run.seed,
        machine_description()
    );
    print!("{}", table.render());
    for (k, n) in notes.iter().enumerate() {
        println!("[{}] {n}", k + 1);
    }
    let summary = Summary {
        quick: args.run.quick,
        seed: args.run.seed,
        machine: machine_description(),
        experiments: outcomes,
    };
    write_json(&out.path().join("summary.json"), &summary)?;
    let dir = out.commit()?;
    eprintln!("wrote {}", dir.join("summary.json").display());
    let failed: Vec<&str> = summary
        .experiments
        .iter()
        .filter(|o| {
            o.skipped.is_none()
                && (o.error.is_some() || o.headlines.iter().all(|h| h.ours.is_none()))
        })
        .map(|o| o.name)
        .collect();
    if !failed.is_empty() {
        return cli::no_estimate(format!(
            "{} failed or measured nothing (see the table)",
            failed.join(", ")
        ));
    }
    Ok(())
}
