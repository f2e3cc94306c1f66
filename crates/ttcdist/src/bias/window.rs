//! The joint window least squares of the Phi-constraint (2.8) over all three axes with
//! the IMU's residual biases as extra unknowns, and its observability check.
//!
//! Unknowns (13): `Z0`, `V0 = X'(0)` (3), `g` (3), the residual gyro bias `dw` (3, camera
//! frame, rad/s) and the residual accelerometer bias `da` (3, m/s^2). The inputs are
//! already corrected by the current bias estimate, so the residuals are small and the
//! problem is linearized in them. With `R(t)` the gyro rotation (fixed_from_camera), the
//! fixed frame drifts from the true one by `E = I + [eps]x`, `eps(t) = M(t) dw`,
//! `M(t) = int_0^t R`; then `X_true = X - eps x X`, `a_true = a - eps x a - R da`, and
//! (2.8) in the true frame of the window start reads, per axis `i`,
//!
//! ```text
//! Z0 (Q_i(t) - Q_i(0)) - t V0_i + g_i t^2/2
//!     + (Z0^ [Q(t)]x M(t) + J{[a]x M}(t))_i . dw  -  J{R}_i(t) . da  =  -J{a_i}(t)
//! ```
//!
//! where `Q = X / Z0` is the Phi column plus the first frame's centre over `Phi_33(0)`
//! and `Z0^` the depth already observed by the per-axis solves (the product `Z0 dw` is
//! the only bilinear term). See `docs/ttcdist.md`, "IMU biases", for what is observable
//! when: `dw` across gravity through `J{[a]x M} ~ g t^3/6` (always), `dw` along gravity
//! only through the motion (`[Q]x M` with `Q` varying, and the motion part of `a`), `da`
//! only through the rotation within the window (`J{R - R(0)}`; without rotation it is
//! `g`).
//!
//! The corrections may change within a window (the filter updates them every
//! `solve_every` samples): with `BiasParams::exact_lag` each [`Sample`] carries `lag`, the latest correction minus
//! the one it was formed with, so the residual at that sample is `delta + lag` and the
//! known part (`int R lag_g` in `eps`, `R lag_a` in `a`) moves to the right-hand side.
//! Taking the window's mean correction instead (the default, `lag` zero) leaves a
//! kinked drift the solve cannot fit, and with the accelerometer fed back it makes
//! the accelerometer estimate run away.
//!
//! Observability is judged per component from the posterior standard deviation
//! `sigma sqrt((N^-1)_jj)` (`N` the normal matrix, `sigma` the residual RMS, at least
//! [`RESIDUAL_FLOOR_M`]): a component
//! whose deviation exceeds its bound is [`Component::NotObservable`], not a number.

use embodied_core::signal::double_integral_into;
use nalgebra::{Matrix3, SMatrix, SVector};

use crate::constraints::cumulative_integral_into;

/// Number of unknowns of the joint problem.
pub const UNKNOWNS: usize = 13;
/// Floor of the residual RMS in the deviations (m): exact data (a residual of zero)
/// would make every determined-or-not direction look certain; 0.1 mm is below any
/// tracked patch's position noise.
pub const RESIDUAL_FLOOR_M: f64 = 1e-4;
/// Index of the first gyro-bias unknown.
const W0: usize = 7;
/// Index of the first accelerometer-bias unknown.
const A0: usize = 10;

/// One bias component of a window or of the filter.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum Component {
    /// Determined: value and its standard deviation.
    Observed {
        /// The value (rad/s or m/s^2).
        value: f64,
        /// Its standard deviation.
        std: f64,
    },
    /// Not determined by the data: its standard deviation exceeds the bound.
    NotObservable {
        /// The standard deviation the data would give it.
        std: f64,
    },
}

impl Component {
    /// The value when observed.
    pub fn value(&self) -> Option<f64> {
        match *self {
            Self::Observed { value, .. } => Some(value),
            Self::NotObservable { .. } => None,
        }
    }
}

/// The outcome of one joint window solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowBias {
    /// Residual gyro bias per camera axis (rad/s).
    pub gyro: [Component; 3],
    /// Residual accelerometer bias per camera axis (m/s^2).
    pub accel: [Component; 3],
    /// Residual gyro and accelerometer bias estimates (all six, observable or not).
    pub delta: SVector<f64, 6>,
    /// Their information matrix (inverse covariance, 6x6).
    pub information: SMatrix<f64, 6, 6>,
    /// RMS residual of the 3 n rows (m).
    pub residual_rms: f64,
    /// Depth at the window start of the joint solve (m).
    pub z0: f64,
}

/// Bounds of the observability check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Largest gyro-bias standard deviation reported as observed (rad/s).
    pub gyro_std_rps: f64,
    /// Largest accelerometer-bias standard deviation reported as observed (m/s^2).
    pub accel_std_mps2: f64,
}

/// One grid sample of the joint problem.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    /// `Q = X / Z0` (fixed frame, window-relative depth scale).
    pub q: [f64; 3],
    /// Specific force in the fixed frame (bias-corrected with the current estimate).
    pub a: [f64; 3],
    /// `R` = fixed_from_camera.
    pub r: Matrix3<f64>,
    /// The reference correction (gyro then accelerometer, camera frame) minus the one
    /// applied when this sample was formed: zero when the corrections did not change
    /// within the window. The residual bias at this sample is `delta + lag`, and the
    /// solve's `delta` is relative to the reference (the caller's latest correction).
    pub lag: [f64; 6],
}

/// Reusable buffers of the joint solve (no allocation per solve).
#[derive(Debug, Clone)]
pub struct JointSolver {
    /// `M(t) = int R`, 9 series.
    m: Vec<[f64; 9]>,
    /// `J{[a]x M}`, 9 series, and `J{R}`, 9 series, and `J{a}`, 3 series.
    jam: Vec<[f64; 9]>,
    jr: Vec<[f64; 9]>,
    ja: Vec<[f64; 3]>,
    /// The known part of the residual from the samples' `lag`: `int R lag_g` (3),
    /// `J{[a]x int R lag_g}` (3), `J{R lag_a}` (3).
    known: Vec<[f64; 9]>,
    series: Vec<f64>,
    out: Vec<f64>,
}

impl JointSolver {
    /// Buffers for windows of `n` samples.
    pub fn new(n: usize) -> Self {
        Self {
            m: vec![[0.0; 9]; n],
            jam: vec![[0.0; 9]; n],
            jr: vec![[0.0; 9]; n],
            ja: vec![[0.0; 3]; n],
            known: vec![[0.0; 9]; n],
            series: vec![0.0; n],
            out: vec![0.0; n],
        }
    }

    /// Cumulative integral (`double = false`) or double integral of one scalar series.
    fn integrate(&mut self, f: impl Fn(usize) -> f64, n: usize, h: f64, double: bool) {
        for k in 0..n {
            self.series[k] = f(k);
        }
        if double {
            // The window is >= 4 samples (checked by the params), so this cannot fail.
            if double_integral_into(&self.series[..n], h, &mut self.out[..n]).is_err() {
                self.out[..n].fill(0.0);
            }
        } else {
            cumulative_integral_into(&self.series[..n], h, &mut self.out[..n]);
        }
    }

    /// Solves the window `samples` (spacing `h_s`) with the depth `z0_hat` observed by
    /// the per-axis solves; `None` when the window is too short or degenerate.
    #[allow(clippy::needless_range_loop)]
    pub fn solve(
        &mut self,
        samples: &[Sample],
        h_s: f64,
        z0_hat: f64,
        bounds: &Bounds,
    ) -> Option<WindowBias> {
        let n = samples.len();
        if n < 4 || self.m.len() < n || !(z0_hat.is_finite() && z0_hat > 0.0) {
            return None;
        }
        for e in 0..9 {
            let (r, c) = (e / 3, e % 3);
            self.integrate(|k| samples[k].r[(r, c)], n, h_s, false);
            for k in 0..n {
                self.m[k][e] = self.out[k];
            }
            self.integrate(|k| samples[k].r[(r, c)], n, h_s, true);
            for k in 0..n {
                self.jr[k][e] = self.out[k];
            }
        }
        for e in 0..9 {
            let (r, c) = (e / 3, e % 3);
            // ([a]x M)_{rc} = sum_l [a]x_{rl} M_{lc}.
            let m = &self.m;
            let f = |k: usize| {
                let a = samples[k].a;
                let ax = [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]];
                (0..3).map(|l| ax[r][l] * m[k][3 * l + c]).sum::<f64>()
            };
            for k in 0..n {
                self.series[k] = f(k);
            }
            if double_integral_into(&self.series[..n], h_s, &mut self.out[..n]).is_err() {
                return None;
            }
            for k in 0..n {
                self.jam[k][e] = self.out[k];
            }
        }
        for i in 0..3 {
            self.integrate(|k| samples[k].a[i], n, h_s, true);
            for k in 0..n {
                self.ja[k][i] = self.out[k];
            }
        }
        // The known drift from corrections that changed within the window (`lag`):
        // eps_known = int R lag_g enters like `M dw`, `R lag_a` like `R da`.
        let lagged = samples.iter().any(|s| s.lag.iter().any(|v| *v != 0.0));
        if lagged {
            for i in 0..3 {
                let f = |k: usize| {
                    let (r, l) = (&samples[k].r, &samples[k].lag);
                    r[(i, 0)] * l[0] + r[(i, 1)] * l[1] + r[(i, 2)] * l[2]
                };
                self.integrate(f, n, h_s, false);
                for k in 0..n {
                    self.known[k][i] = self.out[k];
                }
                let f = |k: usize| {
                    let (r, l) = (&samples[k].r, &samples[k].lag);
                    r[(i, 0)] * l[3] + r[(i, 1)] * l[4] + r[(i, 2)] * l[5]
                };
                self.integrate(f, n, h_s, true);
                for k in 0..n {
                    self.known[k][6 + i] = self.out[k];
                }
            }
            for i in 0..3 {
                let (j, l) = ((i + 1) % 3, (i + 2) % 3);
                let known = &self.known;
                // (a x eps_known)_i
                let f = |k: usize| {
                    let a = samples[k].a;
                    a[j] * known[k][l] - a[l] * known[k][j]
                };
                for k in 0..n {
                    self.series[k] = f(k);
                }
                if double_integral_into(&self.series[..n], h_s, &mut self.out[..n]).is_err() {
                    return None;
                }
                for k in 0..n {
                    self.known[k][3 + i] = self.out[k];
                }
            }
        } else {
            self.known[..n].fill([0.0; 9]);
        }
        // Normal equations, row by row.
        let mut ata = SMatrix::<f64, UNKNOWNS, UNKNOWNS>::zeros();
        let mut atb = SVector::<f64, UNKNOWNS>::zeros();
        let q0 = samples[0].q;
        let mut row = SVector::<f64, UNKNOWNS>::zeros();
        let mut rows = 0usize;
        let mut bb = 0.0;
        for k in 0..n {
            let t = k as f64 * h_s;
            let s = &samples[k];
            let q = s.q;
            let qx = [[0.0, -q[2], q[1]], [q[2], 0.0, -q[0]], [-q[1], q[0], 0.0]];
            for i in 0..3 {
                row.fill(0.0);
                row[0] = q[i] - q0[i];
                row[1 + i] = -t;
                row[4 + i] = 0.5 * t * t;
                for j in 0..3 {
                    let qm: f64 = (0..3).map(|l| qx[i][l] * self.m[k][3 * l + j]).sum();
                    row[W0 + j] = z0_hat * qm + self.jam[k][3 * i + j];
                    row[A0 + j] = -self.jr[k][3 * i + j];
                }
                let mk = &self.known[k];
                let (j, l) = ((i + 1) % 3, (i + 2) % 3);
                let q_x_mk = q[j] * mk[l] - q[l] * mk[j];
                let b = -self.ja[k][i] - z0_hat * q_x_mk - mk[3 + i] + mk[6 + i];
                ata.ger(1.0, &row, &row, 1.0);
                atb.axpy(b, &row, 1.0);
                bb += b * b;
                rows += 1;
            }
        }
        // Column scaling and a tiny ridge: a direction the data do not determine gets a
        // huge posterior deviation (reported as not observable) instead of a failed
        // factorization.
        let mut d = SVector::<f64, UNKNOWNS>::zeros();
        for j in 0..UNKNOWNS {
            let v = ata[(j, j)];
            if !v.is_finite() {
                return None;
            }
            // An all-zero column (e.g. Z0 of a camera at rest) keeps scale 1: the ridge
            // alone holds it, and its deviation comes out huge.
            d[j] = if v > 0.0 { 1.0 / v.sqrt() } else { 1.0 };
        }
        let mut g = ata;
        for r in 0..UNKNOWNS {
            for c in 0..UNKNOWNS {
                g[(r, c)] *= d[r] * d[c];
            }
            g[(r, r)] += 1e-12;
        }
        let chol = g.cholesky()?;
        let y = chol.solve(&atb.component_mul(&d));
        let x = y.component_mul(&d);
        // Residual sum of squares: b'b - 2 x'A'b + x'A'A x.
        let ss = (bb - 2.0 * x.dot(&atb) + (ata * x).dot(&x)).max(0.0);
        let dof = rows.saturating_sub(UNKNOWNS).max(1);
        let sigma2 = (ss / dof as f64).max(RESIDUAL_FLOOR_M * RESIDUAL_FLOOR_M);
        let inv = chol.inverse();
        // Covariance of the six bias unknowns: sigma^2 D (G^-1) D on their block.
        let mut cov = SMatrix::<f64, 6, 6>::zeros();
        for r in 0..6 {
            for c in 0..6 {
                cov[(r, c)] = sigma2 * inv[(W0 + r, W0 + c)] * d[W0 + r] * d[W0 + c];
            }
        }
        let information = cov.try_inverse().unwrap_or_else(SMatrix::zeros);
        let delta = SVector::<f64, 6>::from_fn(|r, _| x[W0 + r]);
        let comp = |j: usize, bound: f64| {
            let std = cov[(j, j)].max(0.0).sqrt();
            if std <= bound && std.is_finite() {
                Component::Observed {
                    value: delta[j],
                    std,
                }
            } else {
                Component::NotObservable { std }
            }
        };
        Some(WindowBias {
            gyro: [0, 1, 2].map(|j| comp(j, bounds.gyro_std_rps)),
            accel: [3, 4, 5].map(|j| comp(j, bounds.accel_std_mps2)),
            delta,
            information,
            residual_rms: (ss / rows.max(1) as f64).sqrt(),
            z0: x[0],
        })
    }
}
