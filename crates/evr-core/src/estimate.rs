//! Sliding-window estimators of the state in embodied units: (3.10), the unbiased form
//! (3.11) with its conversion back, and the state estimate once the scale is known.
//!
//! Every estimator takes the `Phi_W` samples of one window (stamps `t_s`, values `phi`),
//! the input track `u` (embodied units of acceleration of the observed coordinate, see
//! [`crate::input`]) and [`WindowParams`]. The window starts at `t0 = t_s[0]`. The inner
//! double integral `∬_{t0}^{t} u` is exact (piecewise-linear input); the outer integral is
//! discretized with trapezoid weights over the `Phi_W` stamps (equal weights for a steady
//! frame rate), giving a weighted linear least-squares problem solved by Cholesky on the
//! normal equations (as the dissertation did, 3.4.2) after column normalization.
//!
//! Uniqueness (3.5.1, 3.5.2, 3.37): the Gram matrix of the column-normalized regressors
//! must be positive definite; its smallest eigenvalue relative to its largest is checked
//! against [`WindowParams::excitation_tolerance`] and [`Error::NotExcited`] is returned
//! below it (zero input gives a zero column: ratio 0).

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use crate::error::{Error, Result, check_finite};
use crate::input::InputTrack;

/// Settings shared by the window estimators.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct WindowParams {
    /// Smallest acceptable `lambda_min / lambda_max` of the normalized Gram matrix (3.37).
    pub excitation_tolerance: f64,
    /// Fewest `Phi_W` samples a window may have.
    pub min_samples: usize,
}

impl Default for WindowParams {
    /// Tolerance `1e-9`, at least 8 samples.
    fn default() -> Self {
        Self {
            excitation_tolerance: 1e-9,
            min_samples: 8,
        }
    }
}

/// The state in embodied units of `u` (the unknowns of (3.10)): `x/b`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct EmbodiedState {
    /// Characteristic scale of vision `d/b` (e.g. the target's width).
    pub d_over_b: f64,
    /// Window start (s).
    pub t0_s: f64,
    /// Position `x1(t0)/b`.
    pub x0_over_b: f64,
    /// Velocity `x2(t0)/b` (per s).
    pub v0_over_b: f64,
    /// Window end (s): the last `Phi_W` stamp.
    pub t_end_s: f64,
    /// Position at the window end, `x1(t_end)/b`.
    pub x_end_over_b: f64,
    /// Velocity at the window end, `x2(t_end)/b`.
    pub v_end_over_b: f64,
    /// `lambda_min / lambda_max` of the normalized Gram matrix (3.37).
    pub excitation: f64,
}

/// The state in multiples of the characteristic scale `d` (the unknowns of (3.11)).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ScaledState {
    /// `b/d`: the input gain in multiples of the scale.
    pub b_over_d: f64,
    /// Window start (s).
    pub t0_s: f64,
    /// `x1(t0)/d`.
    pub x0_over_d: f64,
    /// `x2(t0)/d`.
    pub v0_over_d: f64,
    /// Window end (s).
    pub t_end_s: f64,
    /// `x1(t_end)/d`.
    pub x_end_over_d: f64,
    /// `x2(t_end)/d`.
    pub v_end_over_d: f64,
    /// `lambda_min / lambda_max` of the normalized Gram matrix (3.37).
    pub excitation: f64,
}

impl ScaledState {
    /// Converts to embodied units by dividing by `b/d` (3.11 -> 3.10 unknowns):
    /// `d/b = 1 / (b/d)`, `x/b = (x/d) / (b/d)`. Division does not commute with
    /// expectation, so this is slightly biased, but consistent (3.5.3).
    ///
    /// # Errors
    /// [`Error::NonPositiveScale`] when `b/d <= 0`.
    pub fn to_embodied(&self) -> Result<EmbodiedState> {
        if !(self.b_over_d > 0.0 && self.b_over_d.is_finite()) {
            return Err(Error::NonPositiveScale {
                name: "b/d",
                value: self.b_over_d,
            });
        }
        let k = 1.0 / self.b_over_d;
        Ok(EmbodiedState {
            d_over_b: k,
            t0_s: self.t0_s,
            x0_over_b: self.x0_over_d * k,
            v0_over_b: self.v0_over_d * k,
            t_end_s: self.t_end_s,
            x_end_over_b: self.x_end_over_d * k,
            v_end_over_b: self.v_end_over_d * k,
            excitation: self.excitation,
        })
    }
}

/// Trapezoid weights of the outer integral over stamps `t` (sum = `t_last - t_first`).
pub(crate) fn trapezoid_weight(t: &[f64], k: usize) -> f64 {
    let n = t.len();
    if n < 2 {
        return 1.0;
    }
    let left = if k > 0 { t[k] - t[k - 1] } else { 0.0 };
    let right = if k + 1 < n { t[k + 1] - t[k] } else { 0.0 };
    0.5 * (left + right)
}

/// Checks a window's samples.
fn check_window(t_s: &[f64], phi: &[f64], params: &WindowParams) -> Result<()> {
    if t_s.len() != phi.len() {
        return Err(Error::invalid("t_s/phi", "need one stamp per Phi_W sample"));
    }
    let need = params.min_samples.max(3);
    if t_s.len() < need {
        return Err(Error::TooFewSamples {
            got: t_s.len(),
            need,
        });
    }
    check_finite("t_s", t_s)?;
    check_finite("phi", phi)?;
    if t_s.windows(2).any(|w| w[1] <= w[0]) {
        return Err(Error::invalid("t_s", "stamps must increase"));
    }
    if !(params.excitation_tolerance >= 0.0 && params.excitation_tolerance < 1.0) {
        return Err(Error::invalid("excitation_tolerance", "must lie in [0, 1)"));
    }
    Ok(())
}

/// Solves a 3x3 weighted normal-equation system after column normalization, with the
/// excitation check (3.37). Returns the solution and `lambda_min/lambda_max`.
fn solve3(g: &Matrix3<f64>, rhs: &Vector3<f64>, tolerance: f64) -> Result<(Vector3<f64>, f64)> {
    let diag = g.diagonal();
    if diag.iter().any(|&d| !(d > 0.0 && d.is_finite())) {
        return Err(Error::NotExcited {
            ratio: 0.0,
            tolerance,
        });
    }
    let s = diag.map(|d| 1.0 / d.sqrt());
    let gn = Matrix3::from_fn(|i, j| g[(i, j)] * s[i] * s[j]);
    let eig = SymmetricEigen::new(gn).eigenvalues;
    let (lo, hi) = (eig.min(), eig.max());
    let ratio = if hi > 0.0 { (lo / hi).max(0.0) } else { 0.0 };
    if !(ratio > tolerance && ratio.is_finite()) {
        return Err(Error::NotExcited { ratio, tolerance });
    }
    let rn = rhs.component_mul(&s);
    let chol = gn
        .cholesky()
        .ok_or(Error::NotExcited { ratio, tolerance })?;
    let y = chol.solve(&rn);
    Ok((y.component_mul(&s), ratio))
}

/// Accumulates the weighted normal equations of a window. `row(k)` gives the regressors
/// and the dependent variable of sample `k`.
fn normal3(
    t_s: &[f64],
    mut row: impl FnMut(usize) -> Result<([f64; 3], f64)>,
) -> Result<(Matrix3<f64>, Vector3<f64>)> {
    let mut g = Matrix3::zeros();
    let mut r = Vector3::zeros();
    for k in 0..t_s.len() {
        let w = trapezoid_weight(t_s, k);
        let (a, y) = row(k)?;
        let a = Vector3::from(a);
        g += w * a * a.transpose();
        r += w * y * a;
    }
    Ok((g, r))
}

/// The input's integrals `(∫u, ∬u)` from the window start at every stamp, and at the end.
fn input_integrals(
    input: &InputTrack,
    t_s: &[f64],
    first: &mut Vec<f64>,
    second: &mut Vec<f64>,
) -> Result<()> {
    first.resize(t_s.len(), 0.0);
    second.resize(t_s.len(), 0.0);
    input.integrals_into(t_s[0], t_s, first, second)
}

/// Reusable buffers of the window estimators (so a sliding window allocates nothing in
/// steady state).
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    first: Vec<f64>,
    second: Vec<f64>,
}

/// (3.10): `min Σ w_k (Phi_k d/b - x1(t0)/b - (t_k - t0) x2(t0)/b - ∬u)^2` over
/// `d/b, x1(t0)/b, x2(t0)/b`. `Phi_W` is a regressor here, so noise in it biases the
/// estimate (use [`estimate_unbiased`] for noisy `Phi_W`).
///
/// # Errors
/// [`Error::TooFewSamples`], [`Error::NotExcited`] (e.g. zero input), non-finite or
/// unordered samples, an input track that does not cover the window.
pub fn estimate_embodied(
    t_s: &[f64],
    phi: &[f64],
    input: &InputTrack,
    params: &WindowParams,
    scratch: &mut Scratch,
) -> Result<EmbodiedState> {
    check_window(t_s, phi, params)?;
    input_integrals(input, t_s, &mut scratch.first, &mut scratch.second)?;
    let t0 = t_s[0];
    let (g, r) = normal3(t_s, |k| {
        Ok(([phi[k], -1.0, -(t_s[k] - t0)], scratch.second[k]))
    })?;
    let (x, excitation) = solve3(&g, &r, params.excitation_tolerance)?;
    let n = t_s.len() - 1;
    let h = t_s[n] - t0;
    Ok(EmbodiedState {
        d_over_b: x[0],
        t0_s: t0,
        x0_over_b: x[1],
        v0_over_b: x[2],
        t_end_s: t_s[n],
        x_end_over_b: x[1] + h * x[2] + scratch.second[n],
        v_end_over_b: x[2] + scratch.first[n],
        excitation,
    })
}

/// (3.11), unbiased under zero-mean noise in `Phi_W` (3.5.3):
/// `min Σ w_k (Phi_k - x1(t0)/d - (t_k - t0) x2(t0)/d - (b/d) ∬u)^2`.
/// Convert with [`ScaledState::to_embodied`].
///
/// # Errors
/// As [`estimate_embodied`].
pub fn estimate_unbiased(
    t_s: &[f64],
    phi: &[f64],
    input: &InputTrack,
    params: &WindowParams,
    scratch: &mut Scratch,
) -> Result<ScaledState> {
    check_window(t_s, phi, params)?;
    input_integrals(input, t_s, &mut scratch.first, &mut scratch.second)?;
    let t0 = t_s[0];
    let (g, r) = normal3(t_s, |k| Ok(([1.0, t_s[k] - t0, scratch.second[k]], phi[k])))?;
    let (x, excitation) = solve3(&g, &r, params.excitation_tolerance)?;
    let n = t_s.len() - 1;
    let h = t_s[n] - t0;
    Ok(ScaledState {
        b_over_d: x[2],
        t0_s: t0,
        x0_over_d: x[0],
        v0_over_d: x[1],
        t_end_s: t_s[n],
        x_end_over_d: x[0] + h * x[1] + x[2] * scratch.second[n],
        v_end_over_d: x[1] + x[2] * scratch.first[n],
        excitation,
    })
}

/// Position and velocity in embodied units once `d/b` is known: `Phi_k d/b` is a direct
/// measurement of `x1/b` (3.2.2.1), and `x1(t0)/b, x2(t0)/b` are fitted to
/// `Phi_k d/b - ∬u` over the window. Needs no excitation (1 and `t - t0` are always
/// independent), so it works during a constant-speed approach.
///
/// # Errors
/// [`Error::TooFewSamples`] (fewer than 2 samples), [`Error::NonPositiveScale`] for
/// `d/b <= 0`, unordered or non-finite samples, an input track that does not cover them.
pub fn estimate_with_scale(
    t_s: &[f64],
    phi: &[f64],
    input: &InputTrack,
    d_over_b: f64,
    scratch: &mut Scratch,
) -> Result<EmbodiedState> {
    let params = WindowParams {
        excitation_tolerance: 0.0,
        min_samples: 2,
    };
    if t_s.len() < 2 {
        return Err(Error::TooFewSamples {
            got: t_s.len(),
            need: 2,
        });
    }
    if t_s.len() != phi.len() {
        return Err(Error::invalid("t_s/phi", "need one stamp per Phi_W sample"));
    }
    if !(d_over_b > 0.0 && d_over_b.is_finite()) {
        return Err(Error::NonPositiveScale {
            name: "d/b",
            value: d_over_b,
        });
    }
    check_finite("t_s", t_s)?;
    check_finite("phi", phi)?;
    let _ = params;
    input_integrals(input, t_s, &mut scratch.first, &mut scratch.second)?;
    let t0 = t_s[0];
    let (mut s00, mut s01, mut s11, mut r0, mut r1) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for k in 0..t_s.len() {
        let w = trapezoid_weight(t_s, k);
        let dt = t_s[k] - t0;
        let y = phi[k] * d_over_b - scratch.second[k];
        s00 += w;
        s01 += w * dt;
        s11 += w * dt * dt;
        r0 += w * y;
        r1 += w * dt * y;
    }
    let det = s00 * s11 - s01 * s01;
    if !(det > 1e-12 * s00 * s11.max(f64::MIN_POSITIVE) && det.is_finite()) {
        return Err(Error::invalid("t_s", "the window has no duration"));
    }
    let x0 = (s11 * r0 - s01 * r1) / det;
    let v0 = (s00 * r1 - s01 * r0) / det;
    let n = t_s.len() - 1;
    let h = t_s[n] - t0;
    Ok(EmbodiedState {
        d_over_b,
        t0_s: t0,
        x0_over_b: x0,
        v0_over_b: v0,
        t_end_s: t_s[n],
        x_end_over_b: x0 + h * v0 + scratch.second[n],
        v_end_over_b: v0 + scratch.first[n],
        excitation: 1.0,
    })
}
