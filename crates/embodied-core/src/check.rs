//! Argument checks and the error-enum shape shared by the workspace's crates.
//!
//! Every crate's error enum opens with the same `InvalidArgument { name, reason }` variant;
//! [`crate_error!`](crate::crate_error) writes it (with the `Result` alias and the
//! `Error::invalid` shorthand) so that each crate states only its own variants, and the
//! checks here return an [`InvalidArgument`] that `?` turns into that variant.

/// Parameter `name` is outside its domain, because `reason`: what the checks return, and
/// what every crate's `Error::InvalidArgument` is built from (`?` converts).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid argument `{name}`: {reason}")]
pub struct InvalidArgument {
    /// The parameter's name, as in the function signature or struct field.
    pub name: &'static str,
    /// What is wrong with it and what is expected instead.
    pub reason: String,
}

/// `Ok` when `value` is finite and `> 0`.
///
/// # Errors
/// [`InvalidArgument`] `(name, "must be positive and finite, got ...")` otherwise.
pub fn positive(name: &'static str, value: f64) -> Result<(), InvalidArgument> {
    require(value.is_finite() && value > 0.0, name, || {
        format!("must be positive and finite, got {value}")
    })
}

/// As [`positive`], with the unit named in the message (`"m"`, `"pixels"`).
///
/// # Errors
/// [`InvalidArgument`] `(name, "must be positive and finite (unit), got ...")` unless
/// `value` is finite and `> 0`.
pub fn positive_in(name: &'static str, value: f64, unit: &str) -> Result<(), InvalidArgument> {
    require(value.is_finite() && value > 0.0, name, || {
        format!("must be positive and finite ({unit}), got {value}")
    })
}

/// `Ok` when `value` is finite and `>= 0`.
///
/// # Errors
/// [`InvalidArgument`] `(name, "must be finite and >= 0, got ...")` otherwise.
pub fn non_negative(name: &'static str, value: f64) -> Result<(), InvalidArgument> {
    require(value.is_finite() && value >= 0.0, name, || {
        format!("must be finite and >= 0, got {value}")
    })
}

/// `Ok` when `ok`, else the [`InvalidArgument`] of `name` with the reason `reason()`.
///
/// # Errors
/// As said.
pub fn require(
    ok: bool,
    name: &'static str,
    reason: impl FnOnce() -> String,
) -> Result<(), InvalidArgument> {
    if ok {
        Ok(())
    } else {
        Err(InvalidArgument {
            name,
            reason: reason(),
        })
    }
}

/// Defines a crate's `Error` enum with the shared `InvalidArgument { name, reason }` variant
/// first (named `InvalidParameter` after a leading `invalid_parameter;`), then the variants
/// given; also the `Result<T, E = Error>` alias, the crate-private
/// shorthand `Error::invalid(name, reason)` and the `From<InvalidArgument>` the checks of
/// [`check`](crate::check) need. The caller derives `thiserror::Error` itself (so that
/// `#[error(transparent)]` variants resolve in its own scope).
///
/// ```
/// embodied_core::crate_error! {
///     /// Everything that can go wrong here.
///     #[derive(Debug, thiserror::Error)]
///     #[non_exhaustive]
///     pub enum Error {
///         /// The device did not answer.
///         #[error("device `{0}` is silent")]
///         Silent(String),
///     }
/// }
///
/// fn rate(hz: f64) -> Result<f64> {
///     embodied_core::check::positive("rate_hz", hz)?;
///     Ok(hz)
/// }
/// assert!(matches!(rate(-1.0), Err(Error::InvalidArgument { name: "rate_hz", .. })));
/// assert!(Error::invalid("x", "why").to_string().contains("invalid argument `x`: why"));
/// ```
#[macro_export]
macro_rules! crate_error {
    (
        $(#[$meta:meta])*
        pub enum Error { $($variants:tt)* }
    ) => {
        $crate::crate_error! {
            @variant InvalidArgument "invalid argument `{name}`: {reason}";
            $(#[$meta])*
            pub enum Error { $($variants)* }
        }
    };
    (
        invalid_parameter;
        $(#[$meta:meta])*
        pub enum Error { $($variants:tt)* }
    ) => {
        $crate::crate_error! {
            @variant InvalidParameter "invalid parameter `{name}`: {reason}";
            $(#[$meta])*
            pub enum Error { $($variants)* }
        }
    };
    (
        @variant $invalid:ident $message:literal;
        $(#[$meta:meta])*
        pub enum Error { $($variants:tt)* }
    ) => {
        /// Result alias of this crate.
        pub type Result<T, E = Error> = ::std::result::Result<T, E>;

        $(#[$meta])*
        pub enum Error {
            /// A parameter is outside its domain (a zero size, a negative rate, a NaN, ...).
            #[error($message)]
            $invalid {
                /// The parameter's name, as in the function signature or struct field.
                name: &'static str,
                /// What is wrong with it and what is expected instead.
                reason: String,
            },
            $($variants)*
        }

        impl Error {
            /// Shorthand for the invalid-argument variant.
            #[allow(dead_code)]
            pub(crate) fn invalid(name: &'static str, reason: impl Into<String>) -> Self {
                Error::$invalid {
                    name,
                    reason: reason.into(),
                }
            }
        }

        impl From<$crate::check::InvalidArgument> for Error {
            fn from(e: $crate::check::InvalidArgument) -> Self {
                Error::$invalid {
                    name: e.name,
                    reason: e.reason,
                }
            }
        }
    };
}
