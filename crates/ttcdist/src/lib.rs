//! # ttcdist — distance from time-to-contact (chapter 2)
//!
//! Work in progress; see issue 5 and `docs/ttcdist.md`.
