//! The one error type of `amc-stabilize`.

embodied_core::crate_error! {
    invalid_parameter;
    /// Everything that can go wrong in `amc-stabilize` on bad input. None of these is a panic;
    /// a failed rotation estimate is not an error but a [`lk_tracker::Status`] in the output.
    #[derive(Debug, thiserror::Error)]
    #[non_exhaustive]
    pub enum Error {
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
}

impl Error {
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
