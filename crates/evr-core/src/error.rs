//! Errors of the estimators and procedures.

embodied_core::crate_error! {
    /// What went wrong, and what to do about it.
    #[derive(Debug, thiserror::Error)]
    pub enum Error {
        /// A sample is NaN or infinite.
        #[error("`{name}` holds a non-finite value at index {index}")]
        NonFinite {
            /// Which input.
            name: &'static str,
            /// Where.
            index: usize,
        },

        /// Too few samples in the window to determine the unknowns.
        #[error(
            "{got} samples in the window, need at least {need}: widen the window or wait for more frames"
        )]
        TooFewSamples {
            /// Samples found.
            got: usize,
            /// Samples needed.
            need: usize,
        },

        /// The input did not excite the system (3.37): the Gram matrix of the (column
        /// normalized) regressors is not positive definite to the tolerance, so the
        /// embodied unknowns are not unique. Move (accelerate) during the window.
        #[error(
            "the input did not excite the system: smallest/largest eigenvalue of the Gram matrix is {ratio:.3e} (< {tolerance:.1e}); accelerate during the window (3.37)"
        )]
        NotExcited {
            /// `lambda_min / lambda_max` of the normalized Gram matrix.
            ratio: f64,
            /// The tolerance it fell below.
            tolerance: f64,
        },

        /// An estimated scale that must be positive is not (e.g. `b/d <= 0`), so the
        /// conversion to embodied units is meaningless: the sign convention of `u` or of
        /// `Phi_W` is wrong, or the data are mostly noise.
        #[error(
            "estimated `{name}` = {value:.3e} is not positive; check the sign of u and Phi_W, or excite more"
        )]
        NonPositiveScale {
            /// Which quantity.
            name: &'static str,
            /// Its value.
            value: f64,
        },

        /// The input track does not cover a requested time.
        #[error("the input track covers [{start_s}, {end_s}] s but {t_s} s was requested")]
        OutsideInput {
            /// Requested time (s).
            t_s: f64,
            /// First covered time (s).
            start_s: f64,
            /// Last covered time (s).
            end_s: f64,
        },

        /// Vision lost the target (or the opening) for too long.
        #[error("target not visible: {0}")]
        TargetLost(String),

        /// The robot lacks a device the procedure needs.
        #[error("the robot has no {0}; this procedure needs one")]
        MissingDevice(&'static str),

        /// The robot (or simulator) failed.
        #[error(transparent)]
        Hal(#[from] hal::Error),
    }
}

pub(crate) fn check_finite(name: &'static str, v: &[f64]) -> Result<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(Error::NonFinite { name, index }),
        None => Ok(()),
    }
}
