//! # embodied (root package)
//!
//! The experiment binaries of the workspace live in `src/bin/`; this library holds what
//! they share ([`report`]: result tables and `results.json` writing) so that each binary
//! stays a thin wiring of the library crates, and [`plot`]: PNG/SVG figures).

pub mod cli;
pub mod experiments;
pub mod plot;
pub mod report;
