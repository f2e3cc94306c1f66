//! Closed-loop control on the constraint's estimate, and efference copies (2.5,
//! Corollary 2.5.1).
//!
//! The controller drives the fixated point to a target position `X*` in the
//! rotation-compensated camera frame (Fig. 2.4: unit distance, `X* = [0, 0, 1]`) with the
//! linear law `u = K [X^ - X*, X'^]` per axis, `K = diag(kp, kd)` (the dissertation's
//! `K = diag(2, 2)`), where `u` is the commanded **camera** acceleration (`X'' = -b u` for
//! the point, `b` the unknown actuator gain). Fed back through the estimator as an
//! efference copy (`a^m := u`, [`crate::Feedback::EfferenceCopy`]) the estimate is
//! `X^ = X / b` and the closed loop `X'' = -K (X - b X*)`: its eigenvalues do not depend
//! on `b` (Corollary 2.5.1); with measured acceleration they are those of `b K`.

use serde::{Deserialize, Serialize};

/// A PD law on the estimate, per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PdController {
    /// Position gain (1/s^2).
    pub kp: f64,
    /// Velocity gain (1/s).
    pub kd: f64,
    /// Target point position `X*` (estimate units).
    pub target: [f64; 3],
    /// Axes controlled (x, y, z).
    pub axes: [bool; 3],
}

impl Default for PdController {
    /// `K = diag(2, 2)` on the depth axis, target unit distance.
    fn default() -> Self {
        Self {
            kp: 2.0,
            kd: 2.0,
            target: [0.0, 0.0, 1.0],
            axes: [false, false, true],
        }
    }
}

impl PdController {
    /// Commanded camera acceleration `u = kp (X^ - X*) + kd X'^` (fixed frame) from the
    /// point's estimated position and velocity.
    pub fn command(&self, point: [f64; 3], point_velocity: [f64; 3]) -> [f64; 3] {
        let mut u = [0.0; 3];
        for i in 0..3 {
            if self.axes[i] {
                u[i] = self.kp * (point[i] - self.target[i]) + self.kd * point_velocity[i];
            }
        }
        u
    }
}
