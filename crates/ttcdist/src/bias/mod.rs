//! IMU biases: estimated rather than ignored (issue 29).
//!
//! The dissertation's estimator ([`BiasEstimation::None`]) leaves both biases alone: a
//! constant accelerometer bias is absorbed by the per-window gravity `g` of (2.7)/(2.8)
//! as long as the camera does not rotate, and the gyro bias rotates the fixed frame in
//! which `X = x Z` is expressed. [`BiasEstimation::Online`] corrects the gyro and the
//! accelerometer by a running estimate before they enter the pipeline and refines it
//! from the [`window`] joint least squares (the residual biases as extra unknowns of
//! (2.8) over all three axes), fused over windows by an information filter with
//! forgetting (the biases walk). A recording that begins at rest can seed the filter
//! with [`Standstill`] (the mean gyro is the gyro bias; the accelerometer's norm against
//! `|g|` gives the bias along gravity).
//!
//! | module | what |
//! | --- | --- |
//! | [`window`] | the 13-unknown window least squares and its observability check |
//! | [`filter`] | the fusion over windows, the drift of the fixed frame |
//! | [`standstill`] | the standstill initialisation |

pub mod filter;
pub mod standstill;
pub mod window;

use serde::{Deserialize, Serialize};

pub use filter::{BiasFilter, ImuBiasEstimate};
pub use standstill::{Standstill, StandstillParams};
pub use window::{Component, WindowBias};

/// Whether and how the IMU biases are estimated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum BiasEstimation {
    /// The dissertation's estimator: biases not estimated.
    None,
    /// Estimated online from the windows (see the module documentation).
    #[default]
    Online,
}

/// Settings of the online bias estimation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BiasParams {
    /// Joint window solves every this many grid samples: 10 (10 Hz at 100 Hz).
    pub solve_every: usize,
    /// Time constant of the filter's forgetting (s): 30 (the bias walk is slow; a
    /// turn-on bias is constant).
    pub forget_s: f64,
    /// Prior standard deviation of the gyro bias around zero (rad/s): 2 deg/s.
    pub prior_gyro_rps: f64,
    /// Prior standard deviation of the accelerometer bias (m/s^2): 1.
    pub prior_accel_mps2: f64,
    /// Largest standard deviation of a gyro-bias component still reported (rad/s):
    /// 0.05 deg/s.
    pub max_std_gyro_rps: f64,
    /// Largest standard deviation of an accelerometer-bias component still reported
    /// (m/s^2): 0.05.
    pub max_std_accel_mps2: f64,
    /// Report positions in the fixed frame re-integrated with the latest gyro bias (the
    /// camera orientation at the first frame as a correct gyro would have integrated
    /// it): removes the rotation drift accumulated while the estimate converged.
    pub reframe: bool,
    /// Estimate the accelerometer bias too (else only the gyro's): off. Without
    /// `exact_lag` its feedback diverges; with both on the
    /// accelerometer estimates follow the heading gyro bias's error (the two are
    /// correlated through the rotation that fixation ties to the lateral motion) and
    /// are reported as observed with too small a deviation, so `tests/bias.rs` fails;
    /// figures in `docs/results/ttcdist/2026-12-22-consumer-imu.md`.
    pub accel: bool,
    /// Factor on each window's information before fusion: 1. Below 1 for residuals
    /// correlated in time (the windows' deviations assume white residuals).
    pub information_scale: f64,
    /// Length of the joint solve's window (s), at least the depth window's: 2 (the depth
    /// window). The heading gyro bias's signature grows with the window (its drift
    /// `dw t` against the per-window velocity and the bounded drift of a scale-factor
    /// error); longer windows are not the default because on the noise-free sequence of
    /// `tests/bias.rs` they left the heading component outside 20 % of the truth
    /// (measured with `exact_lag` on).
    pub window_s: f64,
    /// The longer window is used only after this many windows of the depth window's
    /// length have been fused: 0.
    pub long_after_windows: usize,
    /// Fuse only the components each window observes (its own deviation within the
    /// bounds above): off.
    pub observed_only: bool,
    /// Corrections that changed within a window enter the joint solve as a known
    /// drift ([`window::Sample::lag`], relative to the latest correction) instead of
    /// their mean: off. On, the accelerometer feedback no longer diverges, but the
    /// spurious heading estimate on `tests/issue5_regression.rs`'s noise-free slanted
    /// patch (no longer damped by the mean) takes its depth error past the test's
    /// bound.
    pub exact_lag: bool,
}

impl Default for BiasParams {
    fn default() -> Self {
        Self {
            solve_every: 10,
            forget_s: 30.0,
            prior_gyro_rps: 2.0_f64.to_radians(),
            prior_accel_mps2: 1.0,
            max_std_gyro_rps: 0.05_f64.to_radians(),
            max_std_accel_mps2: 0.05,
            reframe: false,
            accel: false,
            information_scale: 1.0,
            window_s: 2.0,
            long_after_windows: 0,
            observed_only: false,
            exact_lag: false,
        }
    }
}

/// A starting bias estimate (e.g. from [`Standstill`]): values and their standard
/// deviations per camera axis (an infinite deviation: nothing known).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InitialBias {
    /// Gyro bias (rad/s).
    pub gyro_rps: [f64; 3],
    /// Its standard deviation per axis (rad/s).
    pub gyro_std_rps: [f64; 3],
    /// Accelerometer bias (m/s^2).
    pub accel_mps2: [f64; 3],
    /// Its information matrix (rank one along gravity after a standstill), row major.
    pub accel_information: [[f64; 3]; 3],
}
