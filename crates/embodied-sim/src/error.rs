//! The one error type of `embodied-sim`.

/// Result alias of `embodied-sim`.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in `embodied-sim`. None of these is a panic.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is outside its domain (a zero size, a negative rate, a NaN pose, ...).
    #[error("invalid argument `{name}`: {reason}")]
    InvalidArgument {
        /// The parameter's name, as in the function signature or struct field.
        name: &'static str,
        /// What is wrong with it and what is expected instead.
        reason: String,
    },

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

impl Error {
    /// An [`Error::InvalidArgument`].
    pub(crate) fn invalid(name: &'static str, reason: impl Into<String>) -> Self {
        Error::InvalidArgument {
            name,
            reason: reason.into(),
        }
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
