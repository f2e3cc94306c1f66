//! Standstill initialisation: a recording that begins with the sensor at rest gives the
//! gyro bias as the mean gyro reading, and the accelerometer bias along gravity as
//! `(|mean a| - |g|)` in the direction of the mean (the two components across gravity
//! are indistinguishable from a tilt at rest), as VIO systems initialise.
//!
//! Rest is judged from the spread of the samples: every axis' standard deviation below
//! the bounds (the default bounds are a few times a BMI055's white noise at 400/250 Hz:
//! 0.005 rad/s and 0.023 m/s^2 per sample, so hand tremor or a drive-by counts as motion).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::InitialBias;
use crate::{Error, Result};

/// Settings of the standstill check.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StandstillParams {
    /// Span at the start of the recording that must be at rest (s): 0.5.
    pub duration_s: f64,
    /// Largest per-axis standard deviation of the gyro at rest (rad/s): 0.02.
    pub max_gyro_std_rps: f64,
    /// Largest per-axis standard deviation of the accelerometer at rest (m/s^2): 0.1.
    pub max_accel_std_mps2: f64,
    /// Magnitude of gravity (m/s^2): 9.81.
    pub gravity_mps2: f64,
}

impl Default for StandstillParams {
    fn default() -> Self {
        Self {
            duration_s: 0.5,
            max_gyro_std_rps: 0.02,
            max_accel_std_mps2: 0.1,
            gravity_mps2: 9.81,
        }
    }
}

/// Running sums of one 3-axis stream.
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    n: usize,
    sum: Vector3<f64>,
    sq: Vector3<f64>,
}

impl Moments {
    fn push(&mut self, v: [f64; 3]) {
        let v = Vector3::from(v);
        self.n += 1;
        self.sum += v;
        self.sq += v.component_mul(&v);
    }
    fn mean(&self) -> Vector3<f64> {
        self.sum / self.n.max(1) as f64
    }
    /// Largest per-axis standard deviation.
    fn max_std(&self) -> f64 {
        let m = self.mean();
        let var = self.sq / self.n.max(1) as f64 - m.component_mul(&m);
        var.iter().fold(0.0f64, |a, v| a.max(v.max(0.0).sqrt()))
    }
}

/// The standstill check over the first `duration_s` of a recording.
#[derive(Debug, Clone)]
pub struct Standstill {
    params: StandstillParams,
    t0_s: f64,
    gyro: Moments,
    accel: Moments,
}

impl Standstill {
    /// A check of the span `[t0_s, t0_s + duration_s]`.
    pub fn new(t0_s: f64, params: StandstillParams) -> Self {
        Self {
            params,
            t0_s,
            gyro: Moments::default(),
            accel: Moments::default(),
        }
    }

    fn inside(&self, t_s: f64) -> bool {
        t_s >= self.t0_s && t_s <= self.t0_s + self.params.duration_s
    }

    /// A gyro sample (camera frame, rad/s); samples outside the span are ignored.
    pub fn push_gyro(&mut self, t_s: f64, gyro_rps: [f64; 3]) {
        if self.inside(t_s) {
            self.gyro.push(gyro_rps);
        }
    }

    /// An accelerometer sample (camera frame, m/s^2); outside the span ignored.
    pub fn push_accel(&mut self, t_s: f64, accel_mps2: [f64; 3]) {
        if self.inside(t_s) {
            self.accel.push(accel_mps2);
        }
    }

    /// The initial biases, when the span was at rest.
    ///
    /// # Errors
    /// [`Error::NotAtRest`] when a stream moved (or has fewer than 10 samples in the span).
    pub fn result(&self) -> Result<InitialBias> {
        let (g_std, a_std) = (self.gyro.max_std(), self.accel.max_std());
        let few = self.gyro.n < 10 || self.accel.n < 10;
        if few || g_std > self.params.max_gyro_std_rps || a_std > self.params.max_accel_std_mps2 {
            return Err(Error::NotAtRest {
                duration_s: self.params.duration_s,
                gyro_std_rps: g_std,
                accel_std_mps2: a_std,
                samples: self.gyro.n.min(self.accel.n),
            });
        }
        let w = self.gyro.mean();
        let a = self.accel.mean();
        let norm = a.norm();
        let u = a / norm.max(1e-9);
        let b_a = u * (norm - self.params.gravity_mps2);
        // Deviations of the means, floored (the bias walks; scale factors enter the norm).
        let gs = (g_std / (self.gyro.n as f64).sqrt()).max(1e-5);
        let as_ = (a_std / (self.accel.n as f64).sqrt()).max(0.01);
        let info = u * u.transpose() / (as_ * as_);
        Ok(InitialBias {
            gyro_rps: [w.x, w.y, w.z],
            gyro_std_rps: [gs; 3],
            accel_mps2: [b_a.x, b_a.y, b_a.z],
            accel_information: [0, 1, 2].map(|r| [0, 1, 2].map(|c| info[(r, c)])),
        })
    }
}
