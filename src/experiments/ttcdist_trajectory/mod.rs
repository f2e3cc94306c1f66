//! `ttcdist-trajectory`: metric trajectory estimation with the Phi- and tau-constraints
//! (chapter 2, section 2.6.1, Table 2.1 and Fig. 2.1).
//!
//! By default, ten synthetic sequences shaped like Table 2.1
//! ([`embodied_sim::worlds::ttc`]: durations 8-40 s, path lengths 7-35 m, a D435i-like
//! 848x480 grey camera at 90 fps, gyro 400 Hz and accelerometer 250 Hz with BMI055 noise
//! and bias, pixel noise 2/255, one fixated textured planar patch in a textured scene)
//! are rendered and streamed through [`ttcdist::Pipeline`] once per constraint. Each
//! sequence's ATE (2.10) is computed after a rigid SE(3) Umeyama alignment (no scale) of
//! the positions associated by time, the way `evo_ape tum --align` computes it. Speed is
//! the pipeline's throughput (every `push_*` call, tracking included; rendering excluded)
//! on one thread.
//!
//! [`real`] runs the same pipeline on EuRoC folders and MCAP logs.
//!
//! | module | what |
//! | --- | --- |
//! | [`run`] | [`ConstraintRun`]: one pipeline over a stream, timed; [`AteReport`] |
//! | [`synthetic`] | the Table 2.1-shaped sequences rendered and streamed through it |
//! | [`results`] | what `results.json` holds |
//! | [`tables`] | the table beside Table 2.1 and the headline rows |
//! | [`figures`] | the Fig. 2.1-like figure of a sequence |
//! | [`real`] | EuRoC folders and MCAP logs |

use anyhow::Result;
pub use ttcdist::{Constraint, EstimateMode, PhiSlant, PipelineParams};

use super::{Headline, Settings};
use crate::report::progress;

pub mod figures;
pub mod real;
pub mod results;
pub mod run;
pub mod synthetic;
pub mod tables;

pub use figures::plot_sequence;
pub use results::{DepthReport, RunSummary, SequenceResult, SyntheticResults};
pub use run::{AteReport, ConstraintRun, EstimatePoint, evaluate_ate};
pub use synthetic::{SyntheticConfig, run_synthetic};
pub use tables::{headlines, table};

/// Table 2.1: ATE (cm) of the Phi-constraint per sequence.
pub const DISSERTATION_ATE_PHI_CM: [f64; 10] =
    [3.77, 5.79, 7.60, 7.32, 7.40, 5.71, 1.42, 3.28, 2.86, 2.42];
/// Table 2.1: ATE (cm) of the tau-constraint per sequence.
pub const DISSERTATION_ATE_TAU_CM: [f64; 10] = [
    8.07, 6.91, 12.33, 10.21, 16.82, 7.21, 10.70, 4.32, 2.38, 3.24,
];
/// Section 2.7.1: the mean ATE (cm) the text states for the Phi-constraint (the table's
/// own mean is 4.76).
pub const DISSERTATION_MEAN_ATE_PHI_CM: f64 = 5.4;
/// Section 2.7.1: the mean ATE (cm) the text states for the tau-constraint (the table's
/// own mean is 8.22).
pub const DISSERTATION_MEAN_ATE_TAU_CM: f64 = 8.5;
/// Section 2.7.1: the Python implementation's speed (frames per second, one thread).
pub const DISSERTATION_FPS: f64 = 588.0;
/// The goals.
pub const GOAL_ATE_PHI_CM: f64 = 3.0;
/// The goal for the tau-constraint's mean ATE (cm).
pub const GOAL_ATE_TAU_CM: f64 = 5.0;
/// The speed goal (frames per second, whole pipeline, one core).
pub const GOAL_FPS: f64 = 5000.0;
/// Side of the tracked window in the first frame (pixels), as in section 2.6.1.
pub const PATCH_SIZE_PX: usize = 100;
/// Largest stamp difference for associating estimate and reference poses (s), evo's
/// default `--t_max_diff`.
pub const MAX_TIME_DIFF_S: f64 = 0.01;

/// The short name of a constraint (`phi`, `tau`).
pub fn constraint_name(c: Constraint) -> &'static str {
    match c {
        Constraint::Phi => "phi",
        Constraint::Tau => "tau",
    }
}

/// The frames progress bar of a run.
pub(crate) fn bar(len: u64, show: bool) -> indicatif::ProgressBar {
    progress(Some(len), "frames", "frames", show)
}

/// Runs the synthetic default (or quick) set, writes `results.json`, TUM files and plots
/// into `settings.out`, and returns the headline figures.
///
/// # Errors
/// As [`run_synthetic`].
pub fn reproduce(settings: &Settings) -> Result<Vec<Headline>> {
    let mut config = SyntheticConfig::new(settings.quick, settings.seed);
    config.out = Some(settings.out.clone());
    let results = run_synthetic(&config)?;
    Ok(headlines(&results))
}
