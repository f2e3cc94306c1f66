//! The tau- and Phi-constraints as window least squares, one axis at a time (2.6-2.8).
//!
//! Sign conventions. `X` is the fixated point in the rotation-compensated camera frame,
//! `a^m = R a_c^m` the accelerometer's specific force rotated into the fixed frame and
//! `g` the gravitational acceleration in the fixed frame, so `a^m = -X'' - g` (a camera at
//! rest reads `-g`, "up"). With `J{.}` the double integral of (2.6) from the window start:
//!
//! * Phi-constraint (2.8), axis `i`, unknowns `(Z0, X'0_i, g_i)`:
//!   `(Phi_i3(t) - d_i3) Z0 - t X'0_i + J{a^m_i}(t) + g_i t^2/2 = 0`
//! * tau-constraint (2.7), unknowns `(Z0, g_i)`:
//!   `E_i3(t) Z0 + J{a^m_i}(t) + g_i t^2/2 = 0`, `E = Phi - I - t [0 0 F(0)]`, with Phi
//!   integrated from F ([`tau_effect_into`]: `Phi_FZ = exp(int F_Z)`,
//!   `Phi_i3 = int F_i Phi_FZ`, (2.2)).
//!
//! Both are solved by normal equations of the column-scaled design matrix (2 or 3
//! unknowns: a closed-form symmetric eigen-decomposition gives the condition number; no
//! allocation). A problem whose scaled condition number exceeds `max_condition` is
//! [`Error::IllPosed`]: by 2.9.3 that happens exactly when the acceleration is constant
//! over the window (zero jerk) — the gravity column `t^2/2` and the ramp `t` then span
//! `Phi - I`. Before solving, the excitation gate (section 2.6.1) rejects an axis whose
//! bias-corrected acceleration RMS `sqrt(mean((a - mean a)^2))` is below the threshold
//! ([`Error::NotExcited`]); the dissertation calls this "average power ... below
//! 2 m/s^2", whose unit is that of an RMS.

use embodied_core::signal::double_integral_into;

use crate::{Error, Result};

/// The solution of one axis' window problem.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AxisSolution {
    /// Depth of the fixated point at the window start (same units as the acceleration's
    /// double integral: metres, or effort units with efference copies).
    pub z0: f64,
    /// Velocity of the point along this axis at the window start (`X'0_i`; for the
    /// tau-constraint `F_i(0) Z0`).
    pub dz0: f64,
    /// Gravity (or, with efference copies, the constant input bias) along this axis.
    pub g: f64,
    /// RMS residual of the constraint over the window (units of `J{a}`).
    pub residual_rms: f64,
    /// The bias-corrected acceleration RMS used by the excitation gate.
    pub excitation_power: f64,
    /// Condition number of the column-scaled design matrix.
    pub condition: f64,
}

/// Parameters of the window solve.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WindowParams {
    /// Excitation gate: minimum bias-corrected acceleration RMS (2.0 m/s^2, section 2.6.1).
    pub excitation_threshold_mps2: f64,
    /// Largest accepted condition number of the column-scaled design matrix.
    pub max_condition: f64,
}

impl Default for WindowParams {
    fn default() -> Self {
        Self {
            excitation_threshold_mps2: 2.0,
            max_condition: 1e6,
        }
    }
}

/// RMS of the bias-corrected (mean-removed) acceleration, the gate's "average power".
pub fn excitation_power(accel: &[f64]) -> f64 {
    if accel.is_empty() {
        return 0.0;
    }
    let n = accel.len() as f64;
    let mean = accel.iter().sum::<f64>() / n;
    (accel.iter().map(|a| (a - mean) * (a - mean)).sum::<f64>() / n).sqrt()
}

/// Cumulative integral `int_0^t f` on a uniform grid, exact for cubics (the per-interval
/// weights of [`embodied_core::signal::double_integral`]). Needs `out.len() == f.len()`.
pub fn cumulative_integral_into(f: &[f64], h_s: f64, out: &mut [f64]) {
    let n = f.len().min(out.len());
    if n == 0 {
        return;
    }
    out[0] = 0.0;
    let mut acc = 0.0;
    for i in 0..n - 1 {
        let int = if n < 4 {
            0.5 * (f[i] + f[i + 1])
        } else if i == 0 {
            (9.0 * f[0] + 19.0 * f[1] - 5.0 * f[2] + f[3]) / 24.0
        } else if i + 2 == n {
            (f[i - 2] - 5.0 * f[i - 1] + 19.0 * f[i] + 9.0 * f[i + 1]) / 24.0
        } else {
            (-f[i - 1] + 13.0 * f[i] + 13.0 * f[i + 1] - f[i + 2]) / 24.0
        };
        acc += h_s * int;
        out[i + 1] = acc;
    }
}

/// The tau-constraint's "action's effect" `E_i3(t) = Phi_i3(t) - d_i3 - t F_i(0)` for the
/// axis `axis` over a window of frequency-of-contact samples `f` (rows `[F_X, F_Y, F_Z]`,
/// spacing `h_s`), Phi integrated from F by (2.2). `scratch` and `out` have `f.len()`
/// entries (`scratch` twice that).
pub fn tau_effect_into(
    f: &[[f64; 3]],
    h_s: f64,
    axis: usize,
    scratch: &mut [f64],
    out: &mut [f64],
) {
    let n = f.len();
    let (phi_fz, tmp) = scratch.split_at_mut(n);
    // Phi_FZ = exp(int F_Z).
    for (o, fk) in out.iter_mut().zip(f) {
        *o = fk[2];
    }
    cumulative_integral_into(&out[..n], h_s, phi_fz);
    for p in phi_fz.iter_mut() {
        *p = p.exp();
    }
    if axis == 2 {
        for k in 0..n {
            out[k] = phi_fz[k] - 1.0 - k as f64 * h_s * f[0][2];
        }
    } else {
        for k in 0..n {
            tmp[k] = f[k][axis] * phi_fz[k];
        }
        cumulative_integral_into(&tmp[..n], h_s, out);
        for (k, o) in out.iter_mut().enumerate().take(n) {
            *o -= k as f64 * h_s * f[0][axis];
        }
    }
}

/// Reusable buffers for window solves (no allocation per solve).
#[derive(Debug, Clone, Default)]
pub struct WindowSolver {
    j: Vec<f64>,
}

impl WindowSolver {
    /// A solver for windows of up to `capacity` samples (it grows if needed).
    pub fn new(capacity: usize) -> Self {
        Self {
            j: vec![0.0; capacity],
        }
    }

    fn prepare(&mut self, accel: &[f64], h_s: f64, coeff_len: usize) -> Result<()> {
        if accel.len() != coeff_len {
            return Err(Error::invalid(
                "accel",
                format!(
                    "window lengths differ: {} acceleration samples, {coeff_len} constraint samples",
                    accel.len()
                ),
            ));
        }
        if accel.len() < 4 {
            return Err(Error::invalid("accel", "a window needs at least 4 samples"));
        }
        if self.j.len() < accel.len() {
            self.j.resize(accel.len(), 0.0);
        }
        double_integral_into(accel, h_s, &mut self.j[..accel.len()])?;
        Ok(())
    }

    fn gate(axis: usize, accel: &[f64], params: &WindowParams) -> Result<f64> {
        let power = excitation_power(accel);
        if power < params.excitation_threshold_mps2 || !power.is_finite() {
            return Err(Error::NotExcited {
                axis,
                power,
                threshold: params.excitation_threshold_mps2,
            });
        }
        Ok(power)
    }

    /// [`gate`](Self::gate) then [`prepare`](Self::prepare): the excitation power and
    /// `J{a}` of the window.
    fn excited_window(
        &mut self,
        axis: usize,
        accel: &[f64],
        h_s: f64,
        len: usize,
        params: &WindowParams,
    ) -> Result<(f64, &[f64])> {
        let power = Self::gate(axis, accel, params)?;
        self.prepare(accel, h_s, len)?;
        Ok((power, &self.j[..accel.len()]))
    }

    /// Phi-constraint (2.8) along `axis` (0 = x, 1 = y, 2 = z): `phi_col[k]` is
    /// `Phi_i3(t_k) - d_i3` relative to the window start (0 at `k = 0`), `accel[k]` is
    /// `a^m_i(t_k)`, samples `h_s` apart.
    ///
    /// # Errors
    /// [`Error::NotExcited`] below the excitation gate, [`Error::IllPosed`] when the
    /// acceleration is constant (2.9.3), [`Error::InvalidArgument`] on bad lengths.
    pub fn solve_phi(
        &mut self,
        axis: usize,
        phi_col: &[f64],
        accel: &[f64],
        h_s: f64,
        params: &WindowParams,
    ) -> Result<AxisSolution> {
        let (power, j) = self.excited_window(axis, accel, h_s, phi_col.len(), params)?;
        let n = accel.len();
        let cols = |k: usize| {
            let t = k as f64 * h_s;
            [phi_col[k], -t, 0.5 * t * t]
        };
        let (x, residual_rms, condition) = lsq3(n, cols, |k| -j[k], axis, params)?;
        Ok(AxisSolution {
            z0: x[0],
            dz0: x[1],
            g: x[2],
            residual_rms,
            excitation_power: power,
            condition,
        })
    }

    /// tau-constraint (2.7) along `axis`: `effect[k]` is `E_i3(t_k)`
    /// ([`tau_effect_into`]), `f0` the frequency of contact `F_i(0)` at the window start.
    ///
    /// # Errors
    /// As [`solve_phi`](Self::solve_phi).
    pub fn solve_tau(
        &mut self,
        axis: usize,
        effect: &[f64],
        f0: f64,
        accel: &[f64],
        h_s: f64,
        params: &WindowParams,
    ) -> Result<AxisSolution> {
        let (power, j) = self.excited_window(axis, accel, h_s, effect.len(), params)?;
        let n = accel.len();
        let cols = |k: usize| {
            let t = k as f64 * h_s;
            [effect[k], 0.5 * t * t, 0.0]
        };
        let (x, residual_rms, condition) = lsq2(n, cols, |k| -j[k], axis, params)?;
        Ok(AxisSolution {
            z0: x[0],
            dz0: f0 * x[0],
            g: x[1],
            residual_rms,
            excitation_power: power,
            condition,
        })
    }
    /// The depth rate at the window start and gravity along z when `Z0` is already known
    /// (from any excited axis): the z row of the Phi-constraint (2.8),
    /// `(Phi_33(t)/Phi_33(0) - 1) Z0 - t Z'0 + J{a^m_z}(t) + g_z t^2/2 = 0`, in least squares
    /// for `(Z'0, g_z)`. Unlike [`solve_phi`](Self::solve_phi) along z this needs no
    /// excitation (`t` and `t^2/2` are independent on any window), so the observer gets a
    /// lag-free rate observation from the whole window even when z is gated out.
    /// `phi33_col[k]` is `Phi_33(t_k)/Phi_33(0) - 1`. Returns `(Z'0, g_z)`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on bad lengths, [`Error::IllPosed`] for a degenerate
    /// window.
    pub fn solve_rate_known_depth(
        &mut self,
        phi33_col: &[f64],
        z0: f64,
        accel: &[f64],
        h_s: f64,
        params: &WindowParams,
    ) -> Result<(f64, f64)> {
        self.prepare(accel, h_s, phi33_col.len())?;
        let n = accel.len();
        let j = &self.j[..n];
        let cols = |k: usize| {
            let t = k as f64 * h_s;
            [-t, 0.5 * t * t, 0.0]
        };
        let (x, _, _) = lsq2(n, cols, |k| -(phi33_col[k] * z0 + j[k]), 2, params)?;
        Ok((x[0], x[1]))
    }
}

/// Least squares with 3 columns given row by row; returns (x, rms residual, condition).
fn lsq3(
    n: usize,
    cols: impl Fn(usize) -> [f64; 3],
    rhs: impl Fn(usize) -> f64,
    axis: usize,
    params: &WindowParams,
) -> Result<([f64; 3], f64, f64)> {
    lsq_n::<3>(n, cols, rhs, axis, params)
}

fn lsq2(
    n: usize,
    cols: impl Fn(usize) -> [f64; 3],
    rhs: impl Fn(usize) -> f64,
    axis: usize,
    params: &WindowParams,
) -> Result<([f64; 3], f64, f64)> {
    lsq_n::<2>(n, cols, rhs, axis, params)
}

// Small dense linear algebra reads best with explicit indices.
#[allow(clippy::needless_range_loop)]
fn lsq_n<const M: usize>(
    n: usize,
    cols: impl Fn(usize) -> [f64; 3],
    rhs: impl Fn(usize) -> f64,
    axis: usize,
    params: &WindowParams,
) -> Result<([f64; 3], f64, f64)> {
    let mut ata = [[0.0f64; 3]; 3];
    let mut atb = [0.0f64; 3];
    for k in 0..n {
        let c = cols(k);
        let b = rhs(k);
        for r in 0..M {
            atb[r] += c[r] * b;
            for s in 0..M {
                ata[r][s] += c[r] * c[s];
            }
        }
    }
    // Column scaling D = diag(1/||c_j||).
    let mut d = [1.0f64; 3];
    for r in 0..M {
        if !(ata[r][r] > 0.0 && ata[r][r].is_finite()) {
            return Err(Error::IllPosed {
                axis,
                condition: f64::INFINITY,
                max_condition: params.max_condition,
            });
        }
        d[r] = 1.0 / ata[r][r].sqrt();
    }
    let mut g = [[0.0f64; 3]; 3];
    for r in 0..M {
        for s in 0..M {
            g[r][s] = ata[r][s] * d[r] * d[s];
        }
    }
    let (lmin, lmax) = sym_eig_range::<M>(&g);
    let condition = if lmin > 0.0 {
        (lmax / lmin).sqrt()
    } else {
        f64::INFINITY
    };
    if condition.is_nan() || condition > params.max_condition {
        return Err(Error::IllPosed {
            axis,
            condition,
            max_condition: params.max_condition,
        });
    }
    // Cholesky solve of G y = D A^T b, x = D y.
    let mut l = [[0.0f64; 3]; 3];
    for i in 0..M {
        for j in 0..=i {
            let mut s = g[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if s <= 0.0 {
                    return Err(Error::IllPosed {
                        axis,
                        condition: f64::INFINITY,
                        max_condition: params.max_condition,
                    });
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut y = [0.0f64; 3];
    for i in 0..M {
        let mut s = atb[i] * d[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    for i in (0..M).rev() {
        let mut s = y[i];
        for k in i + 1..M {
            s -= l[k][i] * y[k];
        }
        y[i] = s / l[i][i];
    }
    let mut x = [0.0f64; 3];
    for i in 0..M {
        x[i] = y[i] * d[i];
    }
    let mut ss = 0.0;
    for k in 0..n {
        let c = cols(k);
        let mut r = -rhs(k);
        for i in 0..M {
            r += c[i] * x[i];
        }
        ss += r * r;
    }
    Ok((x, (ss / n.max(1) as f64).sqrt(), condition))
}

/// Smallest and largest eigenvalue of the leading `M x M` block of a symmetric matrix
/// (M = 2: closed form; M = 3: the trigonometric solution of the characteristic cubic).
#[allow(clippy::needless_range_loop)]
fn sym_eig_range<const M: usize>(a: &[[f64; 3]; 3]) -> (f64, f64) {
    if M == 2 {
        let (p, q, r) = (a[0][0], a[0][1], a[1][1]);
        let m = 0.5 * (p + r);
        let d = (0.25 * (p - r) * (p - r) + q * q).sqrt();
        return (m - d, m + d);
    }
    let p1 = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    let q = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
    if p1 == 0.0 {
        let e = [a[0][0], a[1][1], a[2][2]];
        return (
            e.iter().copied().fold(f64::INFINITY, f64::min),
            e.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        );
    }
    let p2 = (a[0][0] - q).powi(2) + (a[1][1] - q).powi(2) + (a[2][2] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let mut b = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            b[i][j] = (a[i][j] - if i == j { q } else { 0.0 }) / p;
        }
    }
    let det_b = b[0][0] * (b[1][1] * b[2][2] - b[1][2] * b[2][1])
        - b[0][1] * (b[1][0] * b[2][2] - b[1][2] * b[2][0])
        + b[0][2] * (b[1][0] * b[2][1] - b[1][1] * b[2][0]);
    let r = (det_b / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let e1 = q + 2.0 * p * phi.cos();
    let e3 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos();
    // For nearly singular matrices the closed form loses the small eigenvalue to
    // cancellation; bound it below by det / (e1 e2) computed directly.
    let e2 = 3.0 * q - e1 - e3;
    let det_a = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
    let lmin = if e1 * e2 > 0.0 { det_a / (e1 * e2) } else { e3 };
    (lmin, e1)
}
