//! The crate's error type.

/// Errors of `ttcdist`. Every variant says what was wrong and what to do.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An axis (or every axis) had too little acceleration in the window for the
    /// constraint to determine depth (the excitation gate of section 2.6.1). Move the
    /// camera (accelerate) along the axis, or lower the threshold.
    #[error(
        "axis {axis} is not excited: bias-corrected acceleration RMS {power:.3} is below the threshold {threshold:.3} (accelerate along this axis, or lower excitation_threshold_mps2)"
    )]
    NotExcited {
        /// 0 = x, 1 = y, 2 = z; 3 means "no axis" (all axes gated out).
        axis: usize,
        /// Root-mean-square of the bias-corrected acceleration over the window.
        power: f64,
        /// The gate's threshold.
        threshold: f64,
    },
    /// The window least-squares problem is ill posed (2.9.3: with gravity unknown the
    /// acceleration must not be constant over the window, i.e. jerk must be non-zero).
    #[error(
        "axis {axis}: the window least-squares problem is ill posed (condition number {condition:.3e} above {max_condition:.1e}); the acceleration is (nearly) constant over the window (2.9.3: jerk must be non-zero)"
    )]
    IllPosed {
        /// 0 = x, 1 = y, 2 = z.
        axis: usize,
        /// Condition number of the column-scaled design matrix.
        condition: f64,
        /// The accepted maximum.
        max_condition: f64,
    },
    /// The span a standstill initialisation needs at rest was not at rest.
    #[error(
        "the first {duration_s} s are not at rest (largest per-axis std: gyro {gyro_std_rps:.4} rad/s, accelerometer {accel_std_mps2:.4} m/s^2, {samples} samples): no standstill initialisation; start the recording with the sensor still, or leave the biases to the online estimate"
    )]
    NotAtRest {
        /// The span checked (s).
        duration_s: f64,
        /// Largest per-axis gyro standard deviation (rad/s).
        gyro_std_rps: f64,
        /// Largest per-axis accelerometer standard deviation (m/s^2).
        accel_std_mps2: f64,
        /// Samples of the sparser stream in the span.
        samples: usize,
    },
    /// The patch tracker lost the patch at this frame; the frame was not used.
    #[error(
        "tracking lost at t = {t_s:.6} s: {status} (re-initialize the pipeline on a textured planar patch)"
    )]
    Tracking {
        /// Frame time.
        t_s: f64,
        /// Tracker status.
        status: lk_tracker::Status,
    },
    /// A parameter or input value is invalid.
    #[error("invalid argument `{name}`: {reason}")]
    InvalidArgument {
        /// Name of the parameter.
        name: &'static str,
        /// Why it is invalid and what is expected.
        reason: String,
    },
    /// Samples of one stream must arrive in non-decreasing time order.
    #[error(
        "{stream} sample at t = {t_s:.9} s arrives before the previous one at {previous_s:.9} s; push samples in time order"
    )]
    TimeOrder {
        /// Which stream ("gyro", "accel", "control", "frame").
        stream: &'static str,
        /// The offending time.
        t_s: f64,
        /// The previous time of that stream.
        previous_s: f64,
    },
    /// An error of `embodied-core` (signal processing, least squares, geometry).
    #[error(transparent)]
    Core(#[from] embodied_core::Error),
    /// An error of the patch tracker.
    #[error(transparent)]
    Tracker(#[from] lk_tracker::Error),
}

/// `Result` with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl From<embodied_core::check::InvalidArgument> for Error {
    fn from(e: embodied_core::check::InvalidArgument) -> Self {
        Self::invalid(e.name, e.reason)
    }
}

impl Error {
    pub(crate) fn invalid(name: &'static str, reason: impl Into<String>) -> Self {
        Self::InvalidArgument {
            name,
            reason: reason.into(),
        }
    }
}

pub(crate) fn check_finite(name: &'static str, v: &[f64]) -> Result<()> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(Error::invalid(name, format!("must be finite, got {v:?}")))
    }
}
