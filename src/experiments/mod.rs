//! The dissertation's experiments as library functions, so that each experiment binary in
//! `src/bin/` is a thin `clap` front end and `reproduce` can run them all in one process.
//!
//! Every experiment module exposes
//!
//! ```ignore
//! pub fn reproduce(settings: &Settings) -> anyhow::Result<Vec<Headline>>
//! ```
//!
//! which runs the experiment with its default parameters (or its `--quick` ones), writes
//! its `results.json` (and plots, CSVs, trajectories) into `settings.out`, and returns the
//! headline figures that `reproduce` puts into its summary table beside the
//! dissertation's. [`ALL`] lists them in the dissertation's order; a chapter adds its
//! experiments there.

use std::path::PathBuf;

use serde::Serialize;

pub mod amc_stabilize;
pub mod es_insert;
pub mod evr_clear;
pub mod evr_jump;
pub mod evr_touch;
pub mod ttcdist_invariance;
pub mod ttcdist_trajectory;

/// What `reproduce` passes to every experiment.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Small settings (seconds, not minutes): for tests and CI.
    pub quick: bool,
    /// Seed of every random thing in the experiment.
    pub seed: u64,
    /// Folder for `results.json`, plots and logs (created if missing).
    pub out: PathBuf,
}

/// One headline figure of an experiment: ours beside the dissertation's and the goal.
#[derive(Debug, Clone, Serialize)]
pub struct Headline {
    /// What is measured, with its unit, e.g. `"mean ATE, Phi-constraint (cm)"`.
    pub figure: String,
    /// Our value (`None` when it could not be measured; `note` says why).
    pub ours: Option<f64>,
    /// The dissertation's value, where it gives one.
    pub dissertation: Option<f64>,
    /// The project's goal in words, e.g. `"<= 3"` (empty when there is none).
    pub goal: String,
    /// Whether our value meets the goal (`None` without a goal or a value).
    pub met: Option<bool>,
    /// Anything the reader needs to interpret the row (e.g. "quick settings").
    pub note: String,
}

impl Headline {
    /// A headline with a value, an optional dissertation figure and a goal check.
    pub fn new(
        figure: impl Into<String>,
        ours: Option<f64>,
        dissertation: Option<f64>,
        goal: impl Into<String>,
        met: Option<bool>,
    ) -> Self {
        Self {
            figure: figure.into(),
            ours,
            dissertation,
            goal: goal.into(),
            met,
            note: String::new(),
        }
    }

    /// The same headline with a note.
    pub fn note(mut self, note: impl Into<String>) -> Self {
        self.note = note.into();
        self
    }
}

/// An experiment that `reproduce` runs.
#[derive(Debug, Clone, Copy)]
pub struct Experiment {
    /// The binary's name (and the results sub-folder), e.g. `"ttcdist-trajectory"`.
    pub name: &'static str,
    /// Chapter and figure/table it reproduces, e.g. `"ch. 2, Table 2.1"`.
    pub reproduces: &'static str,
    /// Runs it.
    pub run: fn(&Settings) -> anyhow::Result<Vec<Headline>>,
    /// `Some(why)`: too long for `reproduce`'s default run (which the README promises in
    /// about an hour on 2 cores); it runs with `--quick`, `--only NAME` or `--all`.
    pub long: Option<&'static str>,
}

/// Every experiment, in the dissertation's order.
pub const ALL: &[Experiment] = &[
    Experiment {
        name: "ttcdist-trajectory",
        reproduces: "ch. 2, Table 2.1 (ATE and speed)",
        run: ttcdist_trajectory::reproduce,
        long: None,
    },
    Experiment {
        name: "ttcdist-invariance",
        reproduces: "ch. 2, Fig. 2.4 (efference-copy invariance)",
        run: ttcdist_invariance::reproduce,
        long: None,
    },
    Experiment {
        name: "evr-touch",
        reproduces: "ch. 3, Tables 3.1 and 3.2 (touching)",
        run: evr_touch::reproduce,
        long: None,
    },
    Experiment {
        name: "evr-clear",
        reproduces: "ch. 3, Table 3.2 and Fig. 3.6 (clearing)",
        run: evr_clear::reproduce,
        long: None,
    },
    Experiment {
        name: "evr-jump",
        reproduces: "ch. 3, Figs. 3.11 and 3.12 (jumping)",
        run: evr_jump::reproduce,
        long: None,
    },
    Experiment {
        name: "es-insert",
        reproduces: "ch. 4, Tables 4.1, 4.2, 4.4 and Fig. 4.4 (insertion)",
        run: es_insert::reproduce,
        long: Some(
            "its 450-trial campaign of 100-1500 simulated seconds each costs days of CPU in \
             this world (docs/es-insert.md)",
        ),
    },
    Experiment {
        name: "amc-stabilize",
        reproduces: "ch. 5, Tables 5.1 and 5.2 (stabilization)",
        run: amc_stabilize::reproduce,
        long: None,
    },
];
