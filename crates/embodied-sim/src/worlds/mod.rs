//! The chapters' simulated worlds, one module family each.

pub mod insertion;
