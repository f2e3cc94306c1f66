//! Tests of chapter 4's insertion world against physics and geometry: Coulomb friction,
//! non-penetration and force balance, grasp slip, step-size independence, Whitney's
//! wedging, chamfers, and non-penetration along seeded campaign trials.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod campaign;
mod common;
mod contact_physics;
mod locks;
mod penetration;
mod protocol;

mod peg_in_hole;
