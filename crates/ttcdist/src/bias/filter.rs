//! Fusion of the windows' residual biases into one estimate, and the drift of the fixed
//! frame that the gyro bias caused before it was known.
//!
//! State: the six biases `b = (b_g, b_a)` (camera axes) and their information `L`. A
//! window solved relative to the corrections `b_used` in use at its end (the samples
//! formed under earlier corrections carry the difference as a known `lag`,
//! [`super::window::Sample`]) measures `b_used + delta` with information `kappa S` ([`WindowBias`]), where
//! `kappa = solve interval / window length` discounts the overlap of successive windows
//! (each sample is in `1 / kappa` of them). Between updates the information decays
//! towards the prior, `L <- f L + (1 - f) L0`, `f = exp(-dt / forget_s)`, since the biases
//! walk; then `L' = L + kappa S`, `b' = L'^-1 (L b + kappa S (b_used + delta))`.
//!
//! Fixed-frame drift: a gyro corrected by `b^(s)` while the bias was `b` rotates the
//! fixed frame by `eps(t) = int_0^t R(s) (b - b^(s)) ds` (first order). Taking the latest
//! estimate for `b`, `eps = (int R) b^ - int R b^(s)` is two running sums per gyro sample;
//! [`BiasFilter::frame_drift`] gives it, and reported positions `X - eps x X` are in the
//! first frame's orientation as a correct gyro would have integrated it.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use serde::Serialize;

use super::window::{Component, WindowBias};
use super::{BiasParams, InitialBias};

/// The bias estimate a [`crate::Estimate`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ImuBiasEstimate {
    /// Gyro bias per camera axis (rad/s).
    pub gyro_rps: [Component; 3],
    /// Accelerometer bias per camera axis (m/s^2).
    pub accel_mps2: [Component; 3],
    /// Windows fused so far.
    pub windows: usize,
}

/// The information filter over windows (see the module documentation).
#[derive(Debug, Clone)]
pub struct BiasFilter {
    params: BiasParams,
    b: SVector<f64, 6>,
    info: SMatrix<f64, 6, 6>,
    prior: SMatrix<f64, 6, 6>,
    last_t: Option<f64>,
    windows: usize,
    int_r: Matrix3<f64>,
    int_rb: Vector3<f64>,
}

impl BiasFilter {
    /// A filter starting from the prior of `params` or from `initial`.
    pub fn new(params: BiasParams, initial: Option<&InitialBias>) -> Self {
        let mut prior = SMatrix::<f64, 6, 6>::zeros();
        for j in 0..3 {
            prior[(j, j)] = 1.0 / params.prior_gyro_rps.powi(2);
            prior[(3 + j, 3 + j)] = 1.0 / params.prior_accel_mps2.powi(2);
        }
        let mut b = SVector::<f64, 6>::zeros();
        let mut info = prior;
        if let Some(init) = initial {
            for j in 0..3 {
                let s = init.gyro_std_rps[j];
                if s.is_finite() && s > 0.0 {
                    info[(j, j)] += 1.0 / (s * s);
                }
                for k in 0..3 {
                    info[(3 + j, 3 + k)] += init.accel_information[j][k];
                }
            }
            // The initial values, weighted by their information against the prior at 0.
            let mut rhs = SVector::<f64, 6>::zeros();
            for j in 0..3 {
                rhs[j] = (info[(j, j)] - prior[(j, j)]) * init.gyro_rps[j];
                for k in 0..3 {
                    rhs[3 + j] += init.accel_information[j][k] * init.accel_mps2[k];
                }
            }
            if let Some(c) = info.cholesky() {
                b = c.solve(&rhs);
            }
        }
        Self {
            params,
            b,
            info,
            prior,
            last_t: None,
            windows: 0,
            int_r: Matrix3::zeros(),
            int_rb: Vector3::zeros(),
        }
    }

    /// Windows fused so far.
    pub fn windows(&self) -> usize {
        self.windows
    }

    /// The current gyro bias estimate (rad/s).
    pub fn gyro_bias(&self) -> Vector3<f64> {
        Vector3::new(self.b[0], self.b[1], self.b[2])
    }

    /// The current accelerometer bias estimate (m/s^2).
    pub fn accel_bias(&self) -> Vector3<f64> {
        Vector3::new(self.b[3], self.b[4], self.b[5])
    }

    /// Fuses one window solved at `t_s` relative to `used` (gyro then accelerometer, the
    /// corrections at the window's end); `kappa` is the solve interval over the window length.
    pub fn update(&mut self, t_s: f64, window: &WindowBias, used: &SVector<f64, 6>, kappa: f64) {
        let f = match self.last_t {
            Some(t) => (-(t_s - t).max(0.0) / self.params.forget_s).exp(),
            None => 1.0,
        };
        self.last_t = Some(t_s);
        let mut s = window.information * kappa;
        if !self.params.accel {
            for r in 0..6 {
                for c in 0..6 {
                    if r >= 3 || c >= 3 {
                        s[(r, c)] = 0.0;
                    }
                }
            }
        }
        // Only the components the window itself observes: many windows that each leave
        // a direction undetermined add up, under the white-residual assumption, to a
        // confident estimate of whatever model error that direction picks up.
        if self.params.observed_only {
            for j in 0..6 {
                let observed = if j < 3 {
                    window.gyro[j].value().is_some()
                } else {
                    window.accel[j - 3].value().is_some()
                };
                if !observed {
                    for c in 0..6 {
                        s[(j, c)] = 0.0;
                        s[(c, j)] = 0.0;
                    }
                }
            }
        }
        // The window measures the gyro part alone when the accelerometer is not
        // estimated; otherwise both, correlated.
        let meas = used + window.delta;
        let base = self.info * f + self.prior * (1.0 - f);
        let total = base + s;
        let rhs = base * self.b + s * meas;
        if let Some(c) = total.cholesky() {
            let b = c.solve(&rhs);
            if b.iter().all(|v| v.is_finite()) {
                self.b = b;
                self.info = total;
                self.windows += 1;
            }
        }
    }

    /// Accumulates the fixed frame's drift over a gyro interval `dt_s` at rotation `r`
    /// (fixed_from_camera) with the correction `b_used` applied.
    pub fn track_rotation(&mut self, dt_s: f64, r: &Matrix3<f64>, b_used: &Vector3<f64>) {
        self.int_r += r * dt_s;
        self.int_rb += r * b_used * dt_s;
    }

    /// The rotation vector `eps` by which the fixed frame has drifted from the first
    /// frame's true orientation, given the latest gyro bias (first order).
    pub fn frame_drift(&self) -> Vector3<f64> {
        self.int_r * self.gyro_bias() - self.int_rb
    }

    /// The estimate with its observability per component.
    pub fn estimate(&self) -> ImuBiasEstimate {
        let cov = self.info.try_inverse().unwrap_or_else(SMatrix::zeros);
        let comp = |j: usize, bound: f64| {
            let std = cov[(j, j)].max(0.0).sqrt();
            if std <= bound {
                Component::Observed {
                    value: self.b[j],
                    std,
                }
            } else {
                Component::NotObservable { std }
            }
        };
        ImuBiasEstimate {
            gyro_rps: [0, 1, 2].map(|j| comp(j, self.params.max_std_gyro_rps)),
            accel_mps2: [3, 4, 5].map(|j| {
                if self.params.accel {
                    comp(j, self.params.max_std_accel_mps2)
                } else {
                    Component::NotObservable { std: f64::INFINITY }
                }
            }),
            windows: self.windows,
        }
    }
}
