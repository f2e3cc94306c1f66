//! The one error type of evr-jump: bad input, a log without excitation, a jump the legs
//! cannot make, and failures of the solver or the robot underneath.

/// Result with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What went wrong, in the user's terms.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A parameter is outside its domain.
    #[error("invalid argument `{name}`: {reason}")]
    InvalidArgument {
        /// The parameter's name.
        name: &'static str,
        /// What is wrong and what is expected.
        reason: String,
    },

    /// The measurement log is malformed; `line` is 1-based in the file (0 when the log
    /// did not come from a file).
    #[error("measurement log, line {line}: {reason}")]
    InvalidLog {
        /// 1-based line of the file (0 for an in-memory log).
        line: usize,
        /// What is wrong there.
        reason: String,
    },

    /// The log does not excite the model (3.37): the normalized Gram matrix of
    /// `{1, t, t^2/2, double integral of u - mean u}` over the loss interval is not positive
    /// definite to the tolerance (a constant or zero input, or too few frames).
    #[error(
        "the log is not excited (3.37): lambda_min/lambda_max = {ratio:.3e} <= tolerance {tolerance:.1e}; oscillate the legs (the input must not be constant) over the loss interval"
    )]
    NotExcited {
        /// `lambda_min / lambda_max` of the normalized Gram matrix.
        ratio: f64,
        /// The tolerance it had to exceed.
        tolerance: f64,
    },

    /// The identified actuator has no positive DC gain, so no embodied unit (3.17).
    #[error("the identified actuator has DC gain {dc_gain_over_d:e} (g/d); no embodied unit")]
    NoDcGain {
        /// `∫ g / d` of the identified response.
        dc_gain_over_d: f64,
    },

    /// The legs cannot reach the launch velocity over `d_m` within the push (3.25).
    #[error(
        "the jump is out of reach: it needs launch velocity {needed_v:.4} but the legs reach at most {reachable_v:.4} over d_m = {d_m:.4} in {duration_s} s ({shortfall_percent:.1} % short; the farthest jump at this angle is {reachable_d:.4}, embodied units)"
    )]
    OutOfReach {
        /// Launch velocity the gap needs (embodied units / s).
        needed_v: f64,
        /// The most the legs can give under the command limit (embodied units / s).
        reachable_v: f64,
        /// `100 (needed - reachable) / needed`.
        shortfall_percent: f64,
        /// The farthest gap reachable at the launch angle (embodied units).
        reachable_d: f64,
        /// The push displacement (embodied units).
        d_m: f64,
        /// The push duration (s).
        duration_s: f64,
    },

    /// An MCAP measurement log does not hold the signals (see `log_mcap`).
    #[error("measurement log, topic {topic}: {reason}")]
    InvalidMcap {
        /// The topic at fault.
        topic: String,
        /// What is wrong.
        reason: String,
    },

    /// The procedure lost the line, or the robot lacks a device it needs.
    #[error("measurement procedure: {0}")]
    Procedure(String),

    /// A failure of the QP solver or the numerics underneath.
    #[error("numerics: {0}")]
    Core(#[from] embodied_core::Error),

    /// A failure of the robot or its devices.
    #[error("robot: {0}")]
    Hal(#[from] hal::Error),
}

impl Error {
    pub(crate) fn invalid(name: &'static str, reason: impl Into<String>) -> Self {
        Self::InvalidArgument {
            name,
            reason: reason.into(),
        }
    }

    pub(crate) fn log(line: usize, reason: impl Into<String>) -> Self {
        Self::InvalidLog {
            line,
            reason: reason.into(),
        }
    }
}
