//! `log-info`: what is in a log, like `ros2 bag info`.
//!
//! For an MCAP file (ROS 2 bag, or one recorded by `hal`) or a EuRoC folder, prints the
//! topics with their message types, counts, rates and time ranges; `--json` prints the
//! same as one JSON object (`{"topics": [{"name", "type", "count", "first_ns",
//! "last_ns", ...}], ...}`). A truncated or corrupt MCAP file is summarized up to the
//! damage, which is reported, and the exit status is then 2.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

/// Print the topics, message types, counts, rates and time range of an MCAP log or a
/// EuRoC dataset folder.
#[derive(Parser, Debug)]
#[command(
    name = "log-info",
    version,
    after_help = "Examples:\n  log-info run.mcap\n  log-info ~/data/MH_01_easy --json\n\nExit status: 0 when the whole log was read, 2 when it is damaged (the summary then covers the intact messages before the damage), 1 on other errors."
)]
struct Args {
    /// An MCAP file, or a EuRoC folder (the one that holds `mav0/`, or `mav0` itself).
    path: PathBuf,

    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

fn format_time(ns: i64) -> String {
    hal::tum::format_seconds(ns)
}

fn main() -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("log-info: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> anyhow::Result<ExitCode> {
    let args = Args::parse();
    // hal's errors name the path and say what to do; print them as they are.
    let info = hal::info::log_info(&args.path)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&info)?);
    } else {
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
    if let Some(damage) = &info.damage {
        eprintln!("log-info: {damage}");
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}
