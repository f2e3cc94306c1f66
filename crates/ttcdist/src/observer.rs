//! The Luenberger observer of depth (2.9).
//!
//! State `(Z^, Z'^)`; input the depth acceleration `Z'' = -(a^m_Z + g_Z)` (sign convention
//! of [`crate::constraints`]); observations `(Z, Z')` from the window solves:
//!
//! `d/dt [Z^, Z'^] = [Z'^, Z''] + L [Z - Z^, Z' - Z'^]`, `L = diag(l1, l2)`
//! (dissertation: `L = diag(2, 20)`).
//!
//! Discretized per grid period `h` as predictor-corrector: the model is integrated exactly
//! for an input varying linearly over the period (`Z^- = Z^ + h Z'^ + h^2 (2 u0 + u1)/6`,
//! `Z'^- = Z'^ + h (u0 + u1)/2`), then corrected with the observation at the period's end
//! (`Z^ = Z^- + h l1 (Z - Z^-)`, `Z'^ = Z'^- + h l2 (Z' - Z'^-)`), stable for `h l < 2`.
//! (An explicit Euler step would leave a steady bias of `h Z'' / (2 l1)`, 1 cm at
//! 5 m/s^2 and 100 Hz.)
//! Without an observation the dissertation dead-reckons with F or Phi:
//! [`Luenberger::dead_reckon`] scales the depth by the Phi ratio `Z(t)/Z(t-h)` and sets
//! the rate to `F_Z Z`.

use crate::{Error, Result};

/// The observer (2.9).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Luenberger {
    /// Gains `[l1, l2]` (1/s).
    pub gain: [f64; 2],
    /// Depth estimate `Z^`, once initialized.
    pub z: Option<f64>,
    /// Depth rate estimate `Z'^`.
    pub dz: f64,
}

impl Luenberger {
    /// An uninitialized observer with gains `L = diag(gain)`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for negative or non-finite gains.
    pub fn new(gain: [f64; 2]) -> Result<Self> {
        if !gain.iter().all(|g| g.is_finite() && *g >= 0.0) {
            return Err(Error::invalid(
                "observer_gain",
                format!("gains must be finite and >= 0, got {gain:?}"),
            ));
        }
        Ok(Self {
            gain,
            z: None,
            dz: 0.0,
        })
    }

    /// One step of `h_s` with input `ddz0` at the start and `ddz1` at the end of the
    /// period and the observation `(z_obs, dz_obs)` at its end (2.9). The first
    /// observation initializes the state to it.
    pub fn observe(&mut self, h_s: f64, z_obs: f64, dz_obs: f64, ddz0: f64, ddz1: f64) {
        match self.z {
            None => {
                self.z = Some(z_obs);
                self.dz = dz_obs;
            }
            Some(z) => {
                let zp = z + h_s * self.dz + h_s * h_s * (2.0 * ddz0 + ddz1) / 6.0;
                let dzp = self.dz + 0.5 * h_s * (ddz0 + ddz1);
                self.z = Some(zp + h_s * self.gain[0] * (z_obs - zp));
                self.dz = dzp + h_s * self.gain[1] * (dz_obs - dzp);
            }
        }
    }

    /// Dead reckoning without an observation: `Z^ <- Z^ ratio` (`ratio = Phi_33(t) /
    /// Phi_33(t - h)`), `Z'^ <- F_Z Z^`.
    pub fn dead_reckon(&mut self, ratio: f64, f_z: f64) {
        if let Some(z) = self.z {
            let nz = z * ratio;
            self.z = Some(nz);
            self.dz = f_z * nz;
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn converges_on_known_signal_with_biased_start() {
        // True Z(t) = 2 + 0.5 sin(t); observations exact, input exact; start far off.
        let mut o = Luenberger::new([2.0, 20.0]).unwrap();
        let h = 0.01;
        o.z = Some(5.0);
        o.dz = -3.0;
        let mut err = 0.0;
        for k in 0..1000 {
            let t = k as f64 * h;
            let t1 = t + h;
            o.observe(
                h,
                2.0 + 0.5 * t1.sin(),
                0.5 * t1.cos(),
                -0.5 * t.sin(),
                -0.5 * t1.sin(),
            );
            err = (o.z.unwrap() - (2.0 + 0.5 * t1.sin())).abs();
        }
        assert!(err < 1e-6, "{err}");
    }
}
