//! Closed-loop control in embodied units (3.12): with `u = K x/b` the unknown gain `b`
//! cancels, `x'' = -K x` in any unit, so gains are chosen as if `b = 1`.

use crate::error::{Error, Result};

/// PID gains in embodied units (per s^2, per s^3, per s).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PidGains {
    /// Position gain (1/s^2).
    pub kp: f64,
    /// Integral gain (1/s^3).
    pub ki: f64,
    /// Velocity gain (1/s).
    pub kd: f64,
}

impl PidGains {
    /// PD gains placing both closed-loop poles of `x'' = u` at `-omega` (critically
    /// damped): `kp = omega^2`, `kd = 2 omega`.
    pub fn critically_damped(omega_rad_s: f64) -> Self {
        Self {
            kp: omega_rad_s * omega_rad_s,
            ki: 0.0,
            kd: 2.0 * omega_rad_s,
        }
    }

    /// PID gains placing all three poles of `x'' = u` (with the integrator) at `-omega`:
    /// `(s + omega)^3 = s^3 + 3 omega s^2 + 3 omega^2 s + omega^3`.
    pub fn triple_pole(omega_rad_s: f64) -> Self {
        Self {
            kp: 3.0 * omega_rad_s * omega_rad_s,
            ki: omega_rad_s.powi(3),
            kd: 3.0 * omega_rad_s,
        }
    }
}

/// A PID controller on an embodied position error: `u = kp e + ki ∫e + kd e'`, with the
/// integral clamped to `integral_limit` (anti-windup).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    gains: PidGains,
    integral: f64,
    integral_limit: f64,
}

impl Pid {
    /// A controller with zero integral state.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on negative or non-finite gains or limit.
    pub fn new(gains: PidGains, integral_limit: f64) -> Result<Self> {
        let ok = [gains.kp, gains.ki, gains.kd, integral_limit]
            .iter()
            .all(|g| g.is_finite() && *g >= 0.0);
        if !ok {
            return Err(Error::invalid("gains", "must be finite and >= 0"));
        }
        Ok(Self {
            gains,
            integral: 0.0,
            integral_limit,
        })
    }

    /// The gains.
    pub fn gains(&self) -> PidGains {
        self.gains
    }

    /// Resets the integral.
    pub fn reset(&mut self) {
        self.integral = 0.0;
    }

    /// The acceleration command (embodied units) for the position error `e = x_ref/b -
    /// x/b`, its rate `e_dot`, over a step of `dt_s`.
    pub fn update(&mut self, e: f64, e_dot: f64, dt_s: f64) -> f64 {
        if e.is_finite() && dt_s.is_finite() && dt_s > 0.0 {
            self.integral =
                (self.integral + e * dt_s).clamp(-self.integral_limit, self.integral_limit);
        }
        self.gains.kp * e + self.gains.ki * self.integral + self.gains.kd * e_dot
    }
}
