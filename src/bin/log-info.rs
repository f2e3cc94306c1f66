//! `log-info`: what is in a log, like `ros2 bag info`.
//!
//! For an MCAP file (ROS 2 bag, or one recorded by `hal`) or a EuRoC folder, prints the
//! topics with their message types, counts, rates and time ranges; `--json` prints the
//! same as one JSON object (`{"topics": [{"name", "type", "count", "first_ns",
//! "last_ns", "rate_hz", ...}], ...}`); `--check` also looks for what would make a
//! recording untrustworthy (`hal::check`). A truncated or corrupt MCAP file is
//! summarized up to the damage, which is reported, and the exit status is then 2.

use std::path::PathBuf;

use anyhow::Result;
use clap::Parser;
use embodied::cli;

/// Print the topics, message types, counts, rates and time range of an MCAP log or a
/// EuRoC dataset folder.
///
/// With --check, also list the problems a user would want to know of before trusting
/// the recording: NaN or infinite samples, stamps that go backwards or repeat, gaps over
/// 5 times a topic's median period, EuRoC images listed but missing, messages skipped as
/// undecodable; the exit status is then 1 when there is any. A damaged MCAP file exits 2
/// (the summary covers the intact messages before the damage).
///
/// Examples: `log-info run.mcap`, `log-info ~/data/MH_01_easy --json --check`.
#[derive(Parser, Debug)]
#[command(
    name = "log-info",
    version,
    about,
    long_about,
    after_help = cli::AFTER_HELP
)]
struct Args {
    /// An MCAP file, or a EuRoC folder (the one that holds `mav0/`, or `mav0` itself).
    path: PathBuf,

    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,

    /// Also check the recording (see above); exit 1 when it has problems.
    #[arg(long)]
    check: bool,
}

fn format_time(ns: i64) -> String {
    hal::tum::format_seconds(ns)
}

fn main() -> std::process::ExitCode {
    cli::run_main("log-info", run)
}

fn print_table(info: &hal::info::LogInfo) {
    println!("Path:      {}", info.path);
    println!("Format:    {}", info.format);
    println!("Messages:  {}", info.message_count);
    println!("Duration:  {:.3} s", info.duration_s);
    if let (Some(a), Some(b)) = (info.first_ns, info.last_ns) {
        println!("Start:     {} s ({a} ns)", format_time(a));
        println!("End:       {} s ({b} ns)", format_time(b));
    }
    println!("Topics:    {}", info.topics.len());
    let name_w = info
        .topics
        .iter()
        .map(|t| t.name.len())
        .max()
        .unwrap_or(5)
        .max(5);
    let type_w = info
        .topics
        .iter()
        .map(|t| t.type_name.len())
        .max()
        .unwrap_or(4)
        .max(4);
    println!(
        "  {:name_w$}  {:type_w$}  {:>9}  {:>10}  {:>20}  {:>20}",
        "topic", "type", "count", "rate (Hz)", "first (s)", "last (s)"
    );
    for t in &info.topics {
        let rate = t.rate_hz().map_or("-".to_string(), |r| format!("{r:.2}"));
        println!(
            "  {:name_w$}  {:type_w$}  {:>9}  {:>10}  {:>20}  {:>20}",
            t.name,
            t.type_name,
            t.count,
            rate,
            format_time(t.first_ns),
            format_time(t.last_ns)
        );
    }
}

fn run() -> Result<()> {
    let args = Args::parse();
    // hal's errors name the path and say what to do; print them as they are.
    let info = hal::info::log_info(&args.path)?;
    let problems = if args.check {
        Some(hal::check::check_log(&args.path)?)
    } else {
        None
    };
    if args.json {
        // The summary, each topic with its rate, and with --check the problems.
        let mut json = serde_json::to_value(&info)?;
        if let Some(topics) = json["topics"].as_array_mut() {
            for (t, stats) in topics.iter_mut().zip(&info.topics) {
                t["rate_hz"] = serde_json::json!(stats.rate_hz());
            }
        }
        if let Some(problems) = &problems {
            json["problems"] = serde_json::to_value(problems)?;
        }
        println!("{}", serde_json::to_string_pretty(&json)?);
    } else {
        print_table(&info);
        if let Some(problems) = &problems {
            println!("Check:     {} problems", problems.len());
            for p in problems {
                println!("  {p}");
            }
        }
    }
    if let Some(damage) = &info.damage {
        anyhow::bail!("{damage}");
    }
    match problems.as_deref() {
        Some([]) | None => Ok(()),
        Some(p) => cli::no_estimate(format!(
            "--check found {} problems (listed above); the recording should be repaired or cut before estimating from it",
            p.len()
        )),
    }
}
