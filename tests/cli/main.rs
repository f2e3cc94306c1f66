//! End-to-end tests of every binary of the root package, as one test binary (each root
//! test binary links the whole workspace): a module per binary for what it computes, and
//! `edges`, the table of edge cases of docs/cli.md (exit status, message, output policy)
//! run across the binaries.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::ffi::OsStr;
use std::path::Path;
use std::process::Command;

mod amc_stabilize;
mod edges;
mod evr_clear;
mod evr_touch;
mod insertion_world;
mod lk_bench;
mod lk_track;
mod log_info;
mod reproduce;
mod ttcdist_invariance;
mod ttcdist_trajectory;

/// What a run of a binary gave: its exit status and its output.
#[derive(Debug)]
pub struct Run {
    /// The exit status (`None` when killed by a signal).
    pub code: Option<i32>,
    /// Standard output.
    pub stdout: String,
    /// Standard error.
    pub stderr: String,
}

impl Run {
    /// Asserts exit status 0, showing stderr otherwise.
    #[track_caller]
    pub fn ok(self) -> Self {
        assert_eq!(self.code, Some(0), "stderr: {}", self.stderr);
        self
    }

    /// Asserts exit status `code` and that stderr holds `phrase`.
    #[track_caller]
    pub fn fails(self, code: i32, phrase: &str) -> Self {
        assert_eq!(self.code, Some(code), "stderr: {}", self.stderr);
        assert!(
            self.stderr.contains(phrase),
            "{phrase:?} not in: {}",
            self.stderr
        );
        self
    }
}

/// Runs the binary `exe` (an `env!("CARGO_BIN_EXE_...")`) with `args`, stderr piped (so
/// not a terminal) and `RUST_BACKTRACE=1` (so a backtrace would show).
pub fn run<S: AsRef<OsStr>>(exe: &str, args: impl IntoIterator<Item = S>) -> Run {
    let out = Command::new(exe)
        .args(args)
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap_or_else(|e| panic!("{exe} runs: {e}"));
    Run {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// The JSON file at `path`.
pub fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}
