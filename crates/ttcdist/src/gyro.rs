//! Rotation from the gyroscope, integrated on SO(3) (Fig. 2.2, section 2.4: "we estimate a
//! rotation matrix, R, using the gyroscope").
//!
//! `R(t)` is **fixed_from_camera**: the fixed frame is the camera orientation at the
//! integration origin `t0` (`R(t0) = I`), and `R' = R [w]x` with `w` the body (camera) rate.
//! Between two samples the rate is interpolated linearly, so one step is
//! `R_{i+1} = R_i exp((w_i + w_{i+1}) dt / 2)` (exact for a rate of constant direction
//! that varies linearly). Before the first sample and after the last one the nearest
//! rate is held.

use embodied_core::so3;
use nalgebra::{UnitQuaternion, Vector3};

use crate::error::check_finite;
use crate::{Error, Result};

/// Gyro states kept for interpolation of past times (400 Hz: 0.64 s).
const HISTORY: usize = 256;

#[derive(Debug, Clone, Copy)]
struct Node {
    t_s: f64,
    /// fixed_from_camera at `t_s`.
    q: UnitQuaternion<f64>,
    /// Rate at `t_s` (rad/s, camera frame).
    w: Vector3<f64>,
}

/// Integrates gyro samples into `R(t)` = fixed_from_camera and answers `R(t)` for any `t`
/// after the origin (interpolated inside the kept history, extrapolated with the last
/// rate after the last sample). No allocation after construction.
#[derive(Debug, Clone)]
pub struct GyroIntegrator {
    t0_s: f64,
    nodes: std::collections::VecDeque<Node>,
}

impl GyroIntegrator {
    /// An integrator with origin `t0_s` (`R(t0) = I`).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when `t0_s` is not finite.
    pub fn new(t0_s: f64) -> Result<Self> {
        check_finite("t0_s", &[t0_s])?;
        Ok(Self {
            t0_s,
            nodes: std::collections::VecDeque::with_capacity(HISTORY),
        })
    }

    /// The integration origin.
    pub fn t0_s(&self) -> f64 {
        self.t0_s
    }

    /// Time of the last sample, if any.
    pub fn last_t_s(&self) -> Option<f64> {
        self.nodes.back().map(|n| n.t_s)
    }

    /// Adds a gyro sample (camera frame, rad/s). Samples before the origin are ignored.
    ///
    /// # Errors
    /// [`Error::TimeOrder`] for a sample older than the previous one,
    /// [`Error::InvalidArgument`] for non-finite values.
    pub fn push(&mut self, t_s: f64, gyro_rps: [f64; 3]) -> Result<()> {
        check_finite("gyro sample", &[t_s, gyro_rps[0], gyro_rps[1], gyro_rps[2]])?;
        let w = Vector3::from(gyro_rps);
        let node = match self.nodes.back() {
            Some(last) => {
                if t_s < last.t_s {
                    return Err(Error::TimeOrder {
                        stream: "gyro",
                        t_s,
                        previous_s: last.t_s,
                    });
                }
                let dt = t_s - last.t_s;
                let q = last.q * so3::exp_quat(&((last.w + w) * (0.5 * dt)));
                Node { t_s, q, w }
            }
            None => {
                if t_s < self.t0_s {
                    // Before the origin: keep only the rate for the hold to the origin.
                    return Ok(());
                }
                let q = so3::exp_quat(&(w * (t_s - self.t0_s)));
                Node { t_s, q, w }
            }
        };
        if self.nodes.len() == HISTORY {
            self.nodes.pop_front();
        }
        self.nodes.push_back(node);
        Ok(())
    }

    /// The rate at `t_s` (rad/s, camera frame), linearly interpolated between samples
    /// and held outside them (zero before any sample).
    pub fn rate_at(&self, t_s: f64) -> Vector3<f64> {
        let n = self.nodes.len();
        if n == 0 {
            return Vector3::zeros();
        }
        if t_s >= self.nodes[n - 1].t_s {
            return self.nodes[n - 1].w;
        }
        if t_s <= self.nodes[0].t_s {
            return self.nodes[0].w;
        }
        let i = self.nodes.partition_point(|node| node.t_s <= t_s);
        let (a, b) = (self.nodes[i - 1], self.nodes[i]);
        let dt = b.t_s - a.t_s;
        if dt <= 0.0 {
            return b.w;
        }
        a.w + (b.w - a.w) * ((t_s - a.t_s) / dt)
    }

    /// `R(t)` = fixed_from_camera at `t_s`.
    ///
    /// Inside the history: interpolated with the linearly varying rate; after the last
    /// sample: the last rate held; before the first kept sample: the first kept one's
    /// rate held backwards (identity before any sample).
    pub fn rotation_at(&self, t_s: f64) -> UnitQuaternion<f64> {
        let Some(last) = self.nodes.back() else {
            return UnitQuaternion::identity();
        };
        if t_s >= last.t_s {
            return last.q * so3::exp_quat(&(last.w * (t_s - last.t_s)));
        }
        // Binary search for the interval [i, i+1] containing t_s.
        let n = self.nodes.len();
        let (mut lo, mut hi) = (0usize, n - 1);
        if t_s <= self.nodes[0].t_s {
            let first = self.nodes[0];
            return first.q * so3::exp_quat(&(first.w * (t_s - first.t_s)));
        }
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if self.nodes[mid].t_s <= t_s {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (a, b) = (self.nodes[lo], self.nodes[hi]);
        let dt = b.t_s - a.t_s;
        let tau = t_s - a.t_s;
        if dt <= 0.0 {
            return a.q;
        }
        // Integral of the linearly varying rate from t_a to t.
        let phi = a.w * tau + (b.w - a.w) * (0.5 * tau * tau / dt);
        a.q * so3::exp_quat(&phi)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn constant_rate_integrates_exactly() {
        let mut g = GyroIntegrator::new(0.0).unwrap();
        let w = [0.3, -0.2, 0.5];
        for k in 0..=400 {
            g.push(k as f64 / 400.0, w).unwrap();
        }
        let want = so3::exp_quat(&(Vector3::from(w) * 0.73));
        let got = g.rotation_at(0.73);
        assert!(got.angle_to(&want) < 1e-12, "{}", got.angle_to(&want));
        let want = so3::exp_quat(&(Vector3::from(w) * 1.1));
        assert!(g.rotation_at(1.1).angle_to(&want) < 1e-12);
    }

    #[test]
    fn varying_rate_second_order() {
        // Rate about a fixed axis varying in time: R(t) = exp(axis * theta(t)), theta = sin(t).
        let axis = Vector3::new(1.0, 2.0, -0.5).normalize();
        let mut g = GyroIntegrator::new(0.0).unwrap();
        for k in 0..=800 {
            let t = k as f64 / 400.0;
            let w = axis * t.cos();
            g.push(t, [w.x, w.y, w.z]).unwrap();
        }
        let want = so3::exp_quat(&(axis * 1.5f64.sin()));
        assert!(g.rotation_at(1.5).angle_to(&want) < 1e-6);
    }

    #[test]
    fn rejects_time_reversal() {
        let mut g = GyroIntegrator::new(0.0).unwrap();
        g.push(1.0, [0.0; 3]).unwrap();
        assert!(matches!(
            g.push(0.5, [0.0; 3]),
            Err(Error::TimeOrder { .. })
        ));
    }
}
