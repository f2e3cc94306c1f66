//! The one error type of `amc-stabilize`.

/// Result alias of `amc-stabilize`.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in `amc-stabilize` on bad input. None of these is a panic;
/// a failed rotation estimate is not an error but a [`lk_tracker::Status`] in the output.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is outside its domain.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParameter {
        /// The parameter's name (a field of [`crate::StabilizerParams`] or an argument).
        name: &'static str,
        /// What is wrong and what is expected instead.
        reason: String,
    },
    /// A frame (or image) does not have the size it must have.
    #[error(
        "{what} is {got_width} x {got_height} px but must be {expected_width} x {expected_height} px; resize it or build the stabilizer for that size"
    )]
    FrameSize {
        /// Which image.
        what: &'static str,
        /// Required width (px).
        expected_width: usize,
        /// Required height (px).
        expected_height: usize,
        /// Given width (px).
        got_width: usize,
        /// Given height (px).
        got_height: usize,
    },
    /// A camera model cannot be used (e.g. its image circle leaves no pixels).
    #[error("camera: {0}")]
    Camera(String),
    /// An error of the geometry/image core.
    #[error(transparent)]
    Core(#[from] embodied_core::Error),
    /// An error of the Lucas–Kanade solver on bad input.
    #[error(transparent)]
    Tracker(#[from] lk_tracker::Error),
}

impl Error {
    /// Shorthand for [`Error::InvalidParameter`].
    pub(crate) fn invalid(name: &'static str, reason: impl Into<String>) -> Self {
        Self::InvalidParameter {
            name,
            reason: reason.into(),
        }
    }

    /// Checks an image size.
    pub(crate) fn check_size(
        what: &'static str,
        expected: (usize, usize),
        got: (usize, usize),
    ) -> Result<()> {
        if expected == got {
            Ok(())
        } else {
            Err(Self::FrameSize {
                what,
                expected_width: expected.0,
                expected_height: expected.1,
                got_width: got.0,
                got_height: got.1,
            })
        }
    }
}
