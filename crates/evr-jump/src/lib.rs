//! # evr-jump — uncalibrated jumping (chapter 3, 3.2.3.3 and 3.4.4)
//!
//! A legged robot that knows neither its mass, its leg strength, its actuator's lag,
//! gravity nor the gap oscillates for ten seconds while watching a line on the far
//! platform, identifies its leg dynamics, the distance and gravity in the embodied unit
//! of its own leg command, and plans a jump it plays open loop.
//!
//! | module | what | equations |
//! | --- | --- | --- |
//! | [`basis`] | first-order impulse responses, geometric time constants, truncated | (3.23) |
//! | [`identify`] | one QP on clarabel for `x0/d`, `v0/d`, `g/d`, `c_i >= 0`; DC-gain units; excitation | (3.23), (3.17), (3.37) |
//! | [`plan`] | projectile and the minimum-total-variation push | (3.24), (3.25) |
//! | [`line`] | colour-threshold row of the red line: `phi` | 3.4.4 |
//! | [`log`] | the `(t, u, phi)` measurement log and its CSV form | 3.4.4 |
//! | [`procedure`] | lift-off, climb, PID oscillation, tilt and open-loop jump against `hal` | 3.4.4 |
//!
//! See `docs/evr-jump.md` for the equation-to-code map and the choices made.

pub mod basis;
mod error;
pub mod identify;
pub mod line;
pub mod log;
pub mod plan;
pub mod procedure;

pub use basis::Basis;
pub use error::{Error, Result};
pub use identify::{Identification, IdentifyParams, identify};
pub use log::MeasurementLog;
pub use plan::{JumpPlan, PlanParams, plan_jump, projectile};
