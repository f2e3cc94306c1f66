//! # es-insert — extremum seeking controlled wiggling for tactile insertion (chapter 4)
//!
//! One control law with one set of parameters inserts keys into locks and pegs into holes
//! by wiggling the held object's 6-DOF pose, guided by the strain a tactile sensor sees.
//!
//! | module | what | equations |
//! | --- | --- | --- |
//! | [`esc`] | the generic extremum seeking controller, exact at irregular ticks, any number of channels | (4.4), (4.5) |
//! | [`strain`] | tactile strain: homography LK (4 corners) of each frame to the first, dead band | (4.1) |
//! | [`objective`] | `L = L_insertion + lambda L_strain`, success at `L_insertion < 0.5 mm` | (4.2), (4.3) |
//! | [`procedure`] | the [`Rig`] trait, the per-tick [`Controller`], [`insert`]: stop at success, abort at strain or time limits | 4.3 |
//! | [`cmaes`] | the CMA-ES baseline: sampled poses, sigma adaptation off, moves cut at the strain limit | 4.4 |
//! | [`protocol`] | `es-insert control --stdio`: the controller behind JSON lines | 4.3 |
//! | [`stuck`] | beyond the dissertation: stuck/wedged detector with back-off and retry | 4.5 (failure modes) |
//!
//! See `docs/es-insert.md` for the equation-to-code map and the choices made.
//!
//! ```
//! use es_insert::esc::{Channel, Esc, EscParams};
//! // Minimize (x - 1)^2 with one channel: amplitude 0.1, 1 Hz.
//! let params = EscParams {
//!     channels: vec![Channel { amplitude: 0.1, frequency_hz: 1.0, gain: 5.0 }],
//!     high_pass_hz: 0.5,
//!     low_pass_hz: 2.0,
//! };
//! let mut esc = Esc::new(params, &[0.0]).unwrap();
//! for k in 0..6000 {
//!     let t = k as f64 * 0.01;
//!     let x = esc.modulated(t).unwrap()[0];
//!     esc.update(t, (x - 1.0).powi(2)).unwrap();
//! }
//! assert!((esc.estimate()[0] - 1.0).abs() < 0.05, "{:?}", esc.estimate());
//! ```

pub mod cmaes;
mod error;
pub mod esc;
pub mod objective;
pub mod procedure;
pub mod protocol;
pub mod strain;
pub mod stuck;

pub use cmaes::{CmaParams, insert_cma};
pub use error::{Error, Result};
pub use esc::{Channel, Esc, EscParams};
pub use objective::Objective;
pub use procedure::{
    Abort, Controller, Decision, InsertParams, Measurement, Outcome, Pose6, Rig, State, TraceRow,
    insert,
};
pub use strain::{StrainParams, StrainReading, TactileStrain};
pub use stuck::{BackoffParams, StuckDetector};
