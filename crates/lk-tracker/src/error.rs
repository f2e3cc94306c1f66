//! The one error type of `lk-tracker`.
//!
//! Bad input (an empty or out-of-bounds rectangle, a parameter vector of the wrong length,
//! images too small to interpolate, NaN) is an [`Error`]. An estimation that is ill-posed
//! or fails (an untextured patch, a patch that left the image, divergence) is *not* an
//! error: it is a [`Status`](crate::Status) in the solver's [`Info`](crate::Info), with the
//! numbers that say why.

embodied_core::crate_error! {
    invalid_parameter;
    /// Everything that can go wrong in `lk-tracker` on bad input. None of these is a panic.
    #[derive(Debug, thiserror::Error)]
    #[non_exhaustive]
    pub enum Error {
        /// The template rectangle has no pixels.
        #[error(
            "the template rectangle is empty ({width} x {height} px); give it a positive width and height"
        )]
        EmptyRect {
            /// Requested width (px).
            width: usize,
            /// Requested height (px).
            height: usize,
        },

        /// The template rectangle does not lie inside the template image.
        #[error(
            "the template rectangle x={x} y={y} w={width} h={height} does not fit in the {image_width} x {image_height} template image"
        )]
        RectOutsideTemplate {
            /// Left column of the rectangle.
            x: usize,
            /// Top row of the rectangle.
            y: usize,
            /// Rectangle width (px).
            width: usize,
            /// Rectangle height (px).
            height: usize,
            /// Template image width (px).
            image_width: usize,
            /// Template image height (px).
            image_height: usize,
        },

        /// A parameter vector has the wrong number of entries for its warp.
        #[error("the {warp} warp has {expected} parameters, got {got}")]
        ParamCount {
            /// The warp's name.
            warp: &'static str,
            /// Its number of parameters.
            expected: usize,
            /// The length given.
            got: usize,
        },

        /// An image is too small (bilinear interpolation needs 2 x 2 pixels; a pyramid level
        /// needs a few pixels of the rectangle).
        #[error("{what} is {width} x {height} px, it must be at least {min_width} x {min_height}")]
        ImageTooSmall {
            /// Which image.
            what: &'static str,
            /// Its width (px).
            width: usize,
            /// Its height (px).
            height: usize,
            /// The minimum width (px).
            min_width: usize,
            /// The minimum height (px).
            min_height: usize,
        },

        /// Fewer template pixels than the problem has unknowns.
        #[error("{got} template pixels cannot determine {needed} unknowns; select more pixels")]
        TooFewPixels {
            /// The number of unknowns (warp plus photometric parameters).
            needed: usize,
            /// The number of selected pixels.
            got: usize,
        },

        /// A NaN or infinity where a finite number is required.
        #[error("non-finite value in {what} at index {index}")]
        NonFinite {
            /// Which input.
            what: &'static str,
            /// Index of the first non-finite entry (row-major for images).
            index: usize,
        },


        /// A warp cannot be built, inverted or composed (a singular matrix, a degenerate
        /// quadrilateral, corners that do not determine a homography).
        #[error("degenerate {warp} warp: {reason}")]
        DegenerateWarp {
            /// The warp's name.
            warp: &'static str,
            /// What is degenerate.
            reason: String,
        },

        /// Two warps whose fixed geometry (intrinsics) differs cannot be composed.
        #[error("cannot compose {warp} warps with different geometry: {reason}")]
        GeometryMismatch {
            /// The warp's name.
            warp: &'static str,
            /// What differs.
            reason: String,
        },

        /// An error of `embodied-core` (image construction, camera intrinsics, textures).
        #[error(transparent)]
        Core(#[from] embodied_core::Error),
    }
}

impl Error {
    /// Shorthand for [`Error::DegenerateWarp`].
    pub(crate) fn degenerate(warp: &'static str, reason: impl Into<String>) -> Self {
        Self::DegenerateWarp {
            warp,
            reason: reason.into(),
        }
    }
}

/// `Err(ParamCount)` unless `got == expected`.
pub(crate) fn check_len(warp: &'static str, expected: usize, got: usize) -> Result<()> {
    if got == expected {
        Ok(())
    } else {
        Err(Error::ParamCount {
            warp,
            expected,
            got,
        })
    }
}

/// `Err(NonFinite)` at the first non-finite entry.
pub(crate) fn check_finite(what: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::NonFinite { what, index }),
        None => Ok(()),
    }
}
