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
//! | [`identify`](mod@identify) | one QP on clarabel for `x0/d`, `v0/d`, `g/d`, `c_i >= 0`; DC-gain units; excitation | (3.23), (3.17), (3.37) |
//! | [`plan`] | projectile and the minimum-total-variation push | (3.24), (3.25) |
//! | [`line`](mod@line) | colour-threshold row of the red line: `phi` | 3.4.4 |
//! | [`log`] | the `(t, u, phi)` measurement log and its CSV form | 3.4.4 |
//! | [`log_mcap`] | the same log as ROS 2 MCAP: topics `/evr_jump/u` and `/evr_jump/phi` | 3.4.4 |
//! | [`procedure`] | lift-off, climb, PID oscillation, tilt and open-loop jump against `hal` | 3.4.4 |
//!
//! See `docs/evr-jump.md` for the equation-to-code map and the choices made, and
//! `examples/quickstart.rs` for the whole procedure in the rapier world.
//!
//! ```
//! use evr_jump::{Basis, projectile};
//! // (3.24): at 45 degrees the launch speed squared is d g.
//! let (v, t_f) = projectile(3.0, 9.81, 45f64.to_radians()).unwrap();
//! assert!((v * v - 3.0 * 9.81).abs() < 1e-9 && t_f > 0.0);
//! // (3.23)'s basis: 50 time constants from 8 ms to 0.5 s.
//! let basis = Basis::dissertation();
//! assert_eq!(basis.len(), 50);
//! ```

pub mod basis;
mod error;
pub mod identify;
pub mod line;
pub mod log;
pub mod log_mcap;
pub mod plan;
pub mod procedure;

pub use basis::Basis;
pub use error::{Error, Result};
pub use identify::{Identification, IdentifyParams, identify};
pub use log::MeasurementLog;
pub use plan::{JumpPlan, PlanParams, plan_jump, projectile};
