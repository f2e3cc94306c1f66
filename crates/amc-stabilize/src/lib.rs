//! # amc-stabilize — Artificial Microsaccade Compensation (chapter 5)
//!
//! Work in progress; see issue 7 and `docs/amc-stabilize.md`.
