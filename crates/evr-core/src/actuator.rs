//! Unknown actuator dynamics: the multi-input estimator (3.16) on a finite basis of
//! impulse responses (3.32), its excitation condition (3.37), and the conversion (3.17)
//! to the units of one actuator's DC gain.
//!
//! Model (3.15): `Phi_W(t) d = X(t0) + (t - t0) X'(t0) + ∬_{t0}^{t} (G * u)`, with
//! `g_pj = d Σ_k c_kpj f_k`. Dividing by `d` makes every unknown unique given excitation:
//! `x0/d`, `v0/d` and the coefficients `c_kpj` of `G/d`, one independent least-squares
//! problem per output component `p` sharing one design matrix. The convolution uses the
//! whole input history given (also before the window start), so no initial actuator
//! state is neglected as long as the history is longer than the impulse responses.
//!
//! Basis functions have unit DC gain: a first-order response `f(t) = e^{-t/tau}/tau`
//! (the jumping robot's legs, 3.23) or a delayed delta `delta(t - D)` (FIR, the textbook
//! special case, 3.5.5). The DC gain of `g_pj / d` is then `Σ_k c_kpj`.

use nalgebra::{DMatrix, SymmetricEigen};

use crate::error::{Error, Result, check_finite};
use crate::estimate::trapezoid_weight;
use crate::input::{InputTrack, Segment};

/// One impulse response of the basis (unit DC gain).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum BasisFunction {
    /// `e^{-t/tau}/tau` (a first-order lag with time constant `tau_s`).
    FirstOrder {
        /// Time constant (s).
        tau_s: f64,
    },
    /// `delta(t - delay)` (a pure delay; a basis of these is an FIR filter).
    Delay {
        /// Delay (s), rounded to the input grid.
        delay_s: f64,
    },
}

/// The data of one window of (3.16).
#[derive(Debug, Clone, Copy)]
pub struct ActuatorProblem<'a> {
    /// Step of the input grid (s); inputs are held over each step (zero-order hold).
    pub input_dt_s: f64,
    /// Time of input sample 0 (s). The history before the window start feeds the
    /// convolution.
    pub input_t0_s: f64,
    /// `M` input channels (embodied units), each sampled on the grid.
    pub inputs: &'a [&'a [f64]],
    /// `Phi_W` stamps (s), increasing; the window starts at the first.
    pub phi_t_s: &'a [f64],
    /// `P` output components of `Phi_W` (e.g. the three axes), each one per stamp.
    pub phi: &'a [&'a [f64]],
    /// The basis `f_1..f_N`.
    pub basis: &'a [BasisFunction],
    /// Smallest acceptable `lambda_min / lambda_max` of the normalized Gram matrix.
    pub excitation_tolerance: f64,
}

/// The solution of (3.16) for every output component.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ActuatorEstimate {
    /// Window start (s).
    pub t0_s: f64,
    /// `X_p(t0)/d` per output component.
    pub x0_over_d: Vec<f64>,
    /// `X'_p(t0)/d` per output component.
    pub v0_over_d: Vec<f64>,
    /// `c[p][j][k]`: coefficient of basis `k` for input `j` on output `p` (`G/d`).
    pub coefficients: Vec<Vec<Vec<f64>>>,
    /// `lambda_min / lambda_max` of the normalized Gram matrix (3.37).
    pub excitation: f64,
    /// RMS residual per output component (units of `Phi_W`).
    pub residual_rms: Vec<f64>,
}

/// Quantities of (3.17): state in the units of input `j`'s DC gain on output `p`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct InActuatorUnits {
    /// DC gain of `g_pj / d`: `Σ_k c_kpj`.
    pub dc_gain_over_d: f64,
    /// `d / DC(g_pj)`: the characteristic scale in the actuator's embodied unit.
    pub d: f64,
    /// `X_p(t0) / DC(g_pj)`.
    pub x0: f64,
    /// `X'_p(t0) / DC(g_pj)`.
    pub v0: f64,
}

impl ActuatorEstimate {
    /// The DC gain `Σ_k c_kpj` of `g_pj/d`.
    pub fn dc_gain_over_d(&self, p: usize, j: usize) -> Option<f64> {
        Some(self.coefficients.get(p)?.get(j)?.iter().sum())
    }

    /// (3.17): divides the estimates by the DC gain of `g_pj/d`, giving distance in the
    /// embodied units of input `j`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for an output or input out of range,
    /// [`Error::NonPositiveScale`] when the DC gain is zero or negative.
    pub fn in_units_of(&self, p: usize, j: usize) -> Result<InActuatorUnits> {
        let dc = self
            .dc_gain_over_d(p, j)
            .ok_or_else(|| Error::invalid("p/j", "output or input index out of range"))?;
        if !(dc > 0.0 && dc.is_finite()) {
            return Err(Error::NonPositiveScale {
                name: "DC gain of g/d",
                value: dc,
            });
        }
        Ok(InActuatorUnits {
            dc_gain_over_d: dc,
            d: 1.0 / dc,
            x0: self.x0_over_d[p] / dc,
            v0: self.v0_over_d[p] / dc,
        })
    }
}

/// `(f_k * u_j)` on the input grid as a track (linear for first-order responses, held
/// for delays).
fn filtered_track(basis: &BasisFunction, u: &[f64], dt: f64, t0: f64) -> Result<InputTrack> {
    let n = u.len();
    let mut tr = InputTrack::new();
    // Grid interval k, from u0 to u1.
    let step =
        |k: usize, u0, u1| Segment::new(t0 + k as f64 * dt, t0 + (k + 1) as f64 * dt, u0, u1);
    match *basis {
        BasisFunction::FirstOrder { tau_s } => {
            // Exact ZOH discretization of y' = (u - y)/tau with unit DC gain.
            let a = (-dt / tau_s).exp();
            let mut y = 0.0;
            for (k, &uk) in u.iter().enumerate() {
                let y1 = a * y + (1.0 - a) * uk;
                tr.push(step(k, y, y1))?;
                y = y1;
            }
        }
        BasisFunction::Delay { delay_s } => {
            let d = (delay_s / dt).round() as usize;
            for k in 0..n {
                let v = if k >= d { u[k - d] } else { 0.0 };
                tr.push(step(k, v, v))?;
            }
        }
    }
    Ok(tr)
}

/// Solves (3.32) for every output component (see the module documentation).
///
/// # Errors
/// [`Error::NotExcited`] when the normalized Gram matrix of the regressors
/// `{1, t - t0, f_k * ∬u_j}` is not positive definite to the tolerance (3.37) — for
/// example zero input, linearly dependent inputs or basis functions;
/// [`Error::TooFewSamples`] with fewer samples than unknowns; invalid or non-finite
/// data, and `Phi_W` stamps outside the input grid.
pub fn estimate_actuator(problem: &ActuatorProblem<'_>) -> Result<ActuatorEstimate> {
    let pr = problem;
    if !(pr.input_dt_s.is_finite() && pr.input_dt_s > 0.0) {
        return Err(Error::invalid("input_dt_s", "must be positive (s)"));
    }
    if pr.inputs.is_empty() || pr.basis.is_empty() || pr.phi.is_empty() {
        return Err(Error::invalid(
            "inputs/basis/phi",
            "need at least one input, one basis function and one output",
        ));
    }
    for b in pr.basis {
        let ok = match *b {
            BasisFunction::FirstOrder { tau_s } => tau_s.is_finite() && tau_s > 0.0,
            BasisFunction::Delay { delay_s } => delay_s.is_finite() && delay_s >= 0.0,
        };
        if !ok {
            return Err(Error::invalid(
                "basis",
                format!("{b:?} is not a valid basis function"),
            ));
        }
    }
    let n_in = pr.inputs[0].len();
    for u in pr.inputs {
        if u.len() != n_in {
            return Err(Error::invalid(
                "inputs",
                "all channels need the same length",
            ));
        }
        check_finite("inputs", u)?;
    }
    let t = pr.phi_t_s;
    for p in pr.phi {
        if p.len() != t.len() {
            return Err(Error::invalid(
                "phi",
                "need one value per stamp in each component",
            ));
        }
        check_finite("phi", p)?;
    }
    check_finite("phi_t_s", t)?;
    if t.windows(2).any(|w| w[1] <= w[0]) {
        return Err(Error::invalid("phi_t_s", "stamps must increase"));
    }
    let m = pr.inputs.len();
    let nb = pr.basis.len();
    let cols = 2 + m * nb;
    if t.len() < cols + 1 {
        return Err(Error::TooFewSamples {
            got: t.len(),
            need: cols + 1,
        });
    }
    let t0 = t[0];
    // Design matrix (weighted later).
    let mut a = DMatrix::<f64>::zeros(t.len(), cols);
    for (k, &tk) in t.iter().enumerate() {
        a[(k, 0)] = 1.0;
        a[(k, 1)] = tk - t0;
    }
    let mut first = vec![0.0; t.len()];
    let mut second = vec![0.0; t.len()];
    for (j, u) in pr.inputs.iter().enumerate() {
        for (kb, b) in pr.basis.iter().enumerate() {
            let tr = filtered_track(b, u, pr.input_dt_s, pr.input_t0_s)?;
            tr.integrals_into(t0, t, &mut first, &mut second)?;
            for (k, v) in second.iter().enumerate() {
                a[(k, 2 + j * nb + kb)] = *v;
            }
        }
    }
    let w: Vec<f64> = (0..t.len()).map(|k| trapezoid_weight(t, k)).collect();
    let mut g = DMatrix::<f64>::zeros(cols, cols);
    let mut rhs = DMatrix::<f64>::zeros(cols, pr.phi.len());
    for k in 0..t.len() {
        for i in 0..cols {
            let wa = w[k] * a[(k, i)];
            for jj in 0..cols {
                g[(i, jj)] += wa * a[(k, jj)];
            }
            for (p, phi) in pr.phi.iter().enumerate() {
                rhs[(i, p)] += wa * phi[k];
            }
        }
    }
    // Excitation (3.37) on the column-normalized Gram matrix.
    let tol = pr.excitation_tolerance;
    let diag: Vec<f64> = (0..cols).map(|i| g[(i, i)]).collect();
    if diag.iter().any(|&d| !(d > 0.0 && d.is_finite())) {
        return Err(Error::NotExcited {
            ratio: 0.0,
            tolerance: tol,
        });
    }
    let s: Vec<f64> = diag.iter().map(|d| 1.0 / d.sqrt()).collect();
    let gn = DMatrix::from_fn(cols, cols, |i, j| g[(i, j)] * s[i] * s[j]);
    let eig = SymmetricEigen::new(gn.clone()).eigenvalues;
    let (lo, hi) = (eig.min(), eig.max());
    let ratio = if hi > 0.0 { (lo / hi).max(0.0) } else { 0.0 };
    if !(ratio > tol && ratio.is_finite()) {
        return Err(Error::NotExcited {
            ratio,
            tolerance: tol,
        });
    }
    let rn = DMatrix::from_fn(cols, pr.phi.len(), |i, p| rhs[(i, p)] * s[i]);
    let chol = gn.cholesky().ok_or(Error::NotExcited {
        ratio,
        tolerance: tol,
    })?;
    let yn = chol.solve(&rn);
    let x = DMatrix::from_fn(cols, pr.phi.len(), |i, p| yn[(i, p)] * s[i]);
    let mut est = ActuatorEstimate {
        t0_s: t0,
        x0_over_d: Vec::new(),
        v0_over_d: Vec::new(),
        coefficients: Vec::new(),
        excitation: ratio,
        residual_rms: Vec::new(),
    };
    for (p, phi) in pr.phi.iter().enumerate() {
        est.x0_over_d.push(x[(0, p)]);
        est.v0_over_d.push(x[(1, p)]);
        est.coefficients.push(
            (0..m)
                .map(|j| (0..nb).map(|kb| x[(2 + j * nb + kb, p)]).collect())
                .collect(),
        );
        let mut ss = 0.0;
        for k in 0..t.len() {
            let pred: f64 = (0..cols).map(|i| a[(k, i)] * x[(i, p)]).sum();
            ss += (phi[k] - pred).powi(2);
        }
        est.residual_rms.push((ss / t.len() as f64).sqrt());
    }
    Ok(est)
}
