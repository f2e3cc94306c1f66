//! # evr-core — Embodied Visuomotor Representation (chapter 3)
//!
//! Work in progress; see issue 6 and `docs/evr-core.md`.
