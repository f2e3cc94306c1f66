//! The one error type of es-insert: bad input (a parameter, a protocol line), and failures
//! of the tracker or the rig underneath. An estimate that failed (a tactile frame that does
//! not register) is not an error but a [`crate::StrainReading::Unregistered`] status.

embodied_core::crate_error! {
    /// What went wrong, in the user's terms.
    #[derive(Debug, thiserror::Error)]
    #[non_exhaustive]
    pub enum Error {
        /// A line of the control protocol is malformed; `field` names the offending field.
        #[error("protocol line {line}: field `{field}`: {reason}")]
        Protocol {
            /// 1-based line number.
            line: usize,
            /// The field at fault (`"line"` when the line is not a JSON object).
            field: &'static str,
            /// What is wrong and what is expected.
            reason: String,
        },
        /// The homography tracker refused its input (bad template, image size).
        #[error("tactile strain: the tracker failed")]
        Tracker(#[from] lk_tracker::Error),
        /// An image operation failed.
        #[error("image: {0}")]
        Core(#[from] embodied_core::Error),
        /// The rig (arm, tactile sensor, simulator) failed.
        #[error("rig: {0}")]
        Rig(String),
    }
}
