//! The one error type of `embodied-sim`.

embodied_core::crate_error! {
    /// Everything that can go wrong in `embodied-sim`. None of these is a panic.
    #[derive(Debug, thiserror::Error)]
    #[non_exhaustive]
    pub enum Error {
        /// An error of `embodied-core` (image or camera construction).
        #[error("embodied-core: {0}")]
        Core(#[from] embodied_core::Error),

        /// parry could not compute a contact between two shapes.
        #[error("contact query between the robot and `{solid}` is unsupported by parry")]
        ContactUnsupported {
            /// The name of the scene solid.
            solid: String,
        },
    }
}

impl From<Error> for hal::Error {
    fn from(e: Error) -> Self {
        match e {
            Error::InvalidArgument { name, reason } => hal::Error::InvalidArgument { name, reason },
            Error::Core(c) => hal::Error::Image(c),
            other => hal::Error::Device {
                device: "embodied-sim".into(),
                reason: other.to_string(),
            },
        }
    }
}
