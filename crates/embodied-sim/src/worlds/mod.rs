//! The chapter worlds, each built on the generic simulator beside them.

pub mod invariance;
