//! The one error type of `embodied-core`.
//!
//! Every fallible function of the crate returns [`Result<T>`]. Variants carry the data a
//! caller needs to act (which argument, which index, what the condition number was), and
//! their messages say what to do about it.

use std::path::PathBuf;

crate::crate_error! {
    /// Everything that can go wrong in `embodied-core`. None of these is a panic.
    #[derive(Debug, thiserror::Error)]
    #[non_exhaustive]
    pub enum Error {
        /// Two inputs that must agree in size do not.
        #[error("dimension mismatch in {what}: expected {expected}, got {got}")]
        DimensionMismatch {
            /// Which quantity (e.g. "rhs rows").
            what: &'static str,
            /// The size that was required.
            expected: usize,
            /// The size that was given.
            got: usize,
        },

        /// Too few samples for the requested operation.
        #[error("{what} needs at least {needed} samples, got {got}")]
        TooFewSamples {
            /// The operation.
            what: &'static str,
            /// The minimum number of samples.
            needed: usize,
            /// The number given.
            got: usize,
        },

        /// Time stamps must increase strictly.
        #[error(
            "time stamps must increase strictly: stamp {index} ({t_s} s) is not after the one before it; sort or de-duplicate the series"
        )]
        NonMonotonicStamps {
            /// Index of the offending stamp.
            index: usize,
            /// Its value in seconds.
            t_s: f64,
        },

        /// A NaN or infinity where a finite number is required.
        #[error("non-finite value in {what} at index {index}")]
        NonFinite {
            /// Which input.
            what: &'static str,
            /// Index of the first non-finite entry.
            index: usize,
        },

        /// A least-squares matrix does not have full column rank.
        #[error(
            "least squares is rank deficient: numerical rank {rank} < {cols} unknowns (smallest/largest singular value {ratio:.3e} below tolerance {tolerance:.3e}); the data do not determine every unknown (excite more, or remove unknowns)"
        )]
        RankDeficient {
            /// Numerical rank.
            rank: usize,
            /// Number of unknowns (columns).
            cols: usize,
            /// sigma_min / sigma_max.
            ratio: f64,
            /// The relative tolerance under which a singular value counts as zero.
            tolerance: f64,
        },

        /// A least-squares problem is solvable but too badly conditioned to trust.
        #[error(
            "least squares is badly conditioned: condition number {condition:.3e} exceeds the limit {max_condition:.3e}; rescale the columns or excite the system more"
        )]
        IllConditioned {
            /// Estimated 2-norm condition number of the design matrix.
            condition: f64,
            /// The caller's limit.
            max_condition: f64,
        },

        /// The QP has no feasible point (primal infeasible) or is unbounded (dual infeasible).
        #[error("quadratic program is {kind} (solver status {status})")]
        QpInfeasible {
            /// "primal infeasible" or "dual infeasible (unbounded)".
            kind: &'static str,
            /// The solver's status, verbatim.
            status: String,
        },

        /// The QP solver stopped without a solution.
        #[error(
            "quadratic program was not solved: solver status {status} after {iterations} iterations"
        )]
        QpUnsolved {
            /// The solver's status, verbatim.
            status: String,
            /// Iterations taken.
            iterations: u32,
        },

        /// A point cannot be projected by a camera model (behind the camera, or outside the
        /// model's field of view).
        #[error("point ({x}, {y}, {z}) cannot be projected: {reason}")]
        NotProjectable {
            /// Camera-frame x.
            x: f64,
            /// Camera-frame y.
            y: f64,
            /// Camera-frame z.
            z: f64,
            /// Why.
            reason: &'static str,
        },

        /// A pixel cannot be unprojected (outside the model's image of the sphere).
        #[error("pixel ({u}, {v}) cannot be unprojected: {reason}")]
        NotUnprojectable {
            /// Pixel column.
            u: f64,
            /// Pixel row.
            v: f64,
            /// Why.
            reason: &'static str,
        },

        /// Reading or writing an image file failed.
        #[error("image file {path}: {source}")]
        ImageIo {
            /// The file.
            path: PathBuf,
            /// The underlying error.
            #[source]
            source: image::ImageError,
        },

        /// An image file larger than the pixel limit, refused before it is decoded.
        #[error(
            "image file {path}: {width} x {height} pixels is more than the limit of {max_pixels} pixels; \
             crop or downscale it first"
        )]
        ImageTooLarge {
            /// The file.
            path: PathBuf,
            /// Width from the file's header (px).
            width: u32,
            /// Height from the file's header (px).
            height: u32,
            /// The limit ([`crate::image::MAX_PIXELS`]).
            max_pixels: u64,
        },
    }
}

/// `Ok` when a size `got` equals the `expected` one, else [`Error::DimensionMismatch`].
pub(crate) fn check_len(what: &'static str, expected: usize, got: usize) -> Result<()> {
    if expected == got {
        Ok(())
    } else {
        Err(Error::DimensionMismatch {
            what,
            expected,
            got,
        })
    }
}
