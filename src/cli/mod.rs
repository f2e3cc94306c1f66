//! What every binary of the root package shares at its edges, so that they behave the
//! same (docs/cli.md): [`run_main`] maps a run's result to the exit status and prints
//! errors as `prog: error: cause: cause`; [`output`] prepares `-o/--out` folders and
//! `--json` files before any work and replaces them only at the end; [`check`] range-checks
//! flags in their own names and units. Progress goes through [`crate::report::progress`].

pub mod check;
pub mod output;

use std::fmt;
use std::process::ExitCode;

pub use check::{FlagError, flag};
pub use output::{OutArgs, OutDir, OutFile, OutputError};

/// `--quick`, `--seed N`, `-o/--out DIR` and `--force`: the flags every experiment binary
/// shares, spelt and documented once (each binary's description says what its `--quick`
/// settings are).
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// Small settings for tests and CI (the description above says which).
    #[arg(long)]
    pub quick: bool,
    /// Seed of every random thing in the run: the same seed gives the same numbers.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub out: OutArgs,
}

/// The `--help` epilogue of every binary: exit status and output policy (docs/cli.md).
pub const AFTER_HELP: &str = "\
Exit status: 0 done; 1 ran to the end but produced no estimate or only part of one, or \
a check found problems (a warning says why; the output folder is written for \
inspection); 2 refused or failed: a bad flag, an \
unreadable, damaged or unsupported input, an output that cannot be written (nothing \
is replaced then).

Output: -o/--out DIR is prepared before any work. A DIR that exists must be empty or \
an earlier run's output (it holds .embodied-out); another folder is refused unless \
--force. Results are written into DIR.partial-<pid> beside it and renamed to DIR at the \
end, so a run never mixes with an earlier one and a failed run leaves the old DIR as it \
was. --json FILE is written beside FILE and renamed over it at the end.

Progress: a bar on a terminal; a line every few seconds on stderr otherwise.";

/// Exit status 1: the run went to its end but produced no estimate. The message says why
/// and what to change; the binary has written (committed) its output before returning it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NoEstimate(pub String);

impl fmt::Display for NoEstimate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for NoEstimate {}

/// Returns exit status 1 with `why` (a [`NoEstimate`]) from a binary's `run`.
pub fn no_estimate<T>(why: impl Into<String>) -> anyhow::Result<T> {
    Err(NoEstimate(why.into()).into())
}

/// Exit status 1 unless at least one of `headlines` holds a value: an experiment whose
/// every figure is missing ran, but estimated nothing (each headline's note says why).
pub fn require_estimates(headlines: &[crate::experiments::Headline]) -> anyhow::Result<()> {
    if headlines.iter().any(|h| h.ours.is_some()) {
        return Ok(());
    }
    let notes: Vec<&str> = headlines
        .iter()
        .map(|h| h.note.as_str())
        .filter(|n| !n.is_empty())
        .collect();
    no_estimate(if notes.is_empty() {
        "no figure could be measured".to_string()
    } else {
        format!("no figure could be measured: {}", notes.join("; "))
    })
}

/// The body of an experiment binary (evr-touch, evr-clear, evr-jump, ...): prepares
/// `run.out` (default `results/<name>`), runs `experiment` with the settings, commits the
/// folder, prints the headline table (values with `decimals` decimals) and returns exit
/// status 1 when no headline has a value ([`require_estimates`]).
pub fn run_experiment(
    name: &str,
    run: &RunArgs,
    decimals: usize,
    experiment: impl FnOnce(
        &crate::experiments::Settings,
    ) -> anyhow::Result<Vec<crate::experiments::Headline>>,
) -> anyhow::Result<()> {
    let dir = run.out.prepare_or(&format!("results/{name}"))?;
    let settings = crate::experiments::Settings {
        quick: run.quick,
        seed: run.seed,
        out: dir.path().to_path_buf(),
    };
    let headlines = experiment(&settings)?;
    let dir = dir.commit()?;
    println!("{}", crate::report::headline_table(&headlines, decimals));
    println!("results in {}", dir.display());
    require_estimates(&headlines)
}

/// The exit status for a run's result (docs/cli.md): 0 ok, 1 no estimate, 2 error.
pub fn exit_status(result: &anyhow::Result<()>) -> u8 {
    match result {
        Ok(()) => 0,
        Err(e) if e.downcast_ref::<NoEstimate>().is_some() => 1,
        Err(_) => 2,
    }
}

/// The one `main` of every binary: runs `run`, prints a failure as one line
/// `prog: error: outer: cause` ([`crate::report::error_chain`], no backtrace) or
/// `prog: warning: why` (exit status 1), and returns the documented exit status.
pub fn run_main(prog: &str, run: impl FnOnce() -> anyhow::Result<()>) -> ExitCode {
    let result = run();
    let status = exit_status(&result);
    if let Err(e) = &result {
        let what = if status == 1 { "warning" } else { "error" };
        eprintln!("{prog}: {what}: {}", crate::report::error_chain(e));
    }
    ExitCode::from(status)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_status_separates_no_estimate_from_errors() {
        assert_eq!(exit_status(&Ok(())), 0);
        let none: anyhow::Result<()> = no_estimate("coverage 0 %");
        assert_eq!(exit_status(&none), 1);
        // A context added on the way keeps the status.
        let wrapped = none.map_err(|e| e.context("phi-constraint"));
        assert_eq!(exit_status(&wrapped), 1);
        assert_eq!(exit_status(&Err(anyhow::anyhow!("damaged file"))), 2);
    }
}
