//! Identification (3.23): the line's image row as a linear function of the initial
//! state, gravity and the actuator's impulse response on a non-negative basis, solved as
//! one QP on clarabel; then (3.17): every quantity divided by the DC gain of `g/d`, which
//! puts it in the embodied unit of the leg command.
//!
//! Model, with the body's vertical acceleration `g * u - g_grav` and `phi = X_2 / d`:
//!
//! `phi(t) = x0/d + t v0/d - t^2/2 g_grav/d + Σ_i c_i ∬_0^t (f_i * u)`
//!
//! where `f_i(t) = e^{-t/tau_i}/tau_i` cut at 4 s and `g/d = Σ c_i f_i`, `c_i >= 0`. The
//! inner integrals run on the control grid (the input held over each step), the loss on
//! the camera frames in `[loss_start_s, T]`, so 4 s of history feed every convolution.

use std::time::Instant;

use embodied_core::qp::{Qp, QpParams, QpStatus};
use embodied_core::signal::double_integral_into;
use nalgebra::{DMatrix, SymmetricEigen};

use crate::basis::Basis;
use crate::error::{Error, Result};
use crate::log::MeasurementLog;

/// Settings of [`identify`].
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifyParams {
    /// The actuator basis (default: the dissertation's 50 responses, 0.008-0.5 s, 4 s).
    pub basis: Basis,
    /// Start of the loss interval (s); the log's time 0 is this long before it needs
    /// to be for the convolutions to see the whole history. Default 4 s.
    pub loss_start_s: f64,
    /// Smallest acceptable `lambda_min / lambda_max` of the normalized Gram matrix of
    /// `{1, t, t^2/2, ∬(u - mean u)}` (3.37). Default `1e-9`.
    pub excitation_tolerance: f64,
    /// Solver settings (default: `QpParams`'s). The interior point only has to find the
    /// optimum's support: [`identify`] then solves the non-negative least squares on it
    /// exactly (the optimum of (3.23) sits on a face with most `c_i = 0`, which an
    /// interior-point method reaches only slowly).
    pub qp: QpParams,
}

impl Default for IdentifyParams {
    fn default() -> Self {
        Self {
            basis: Basis::dissertation(),
            loss_start_s: 4.0,
            excitation_tolerance: 1e-9,
            qp: QpParams::default(),
        }
    }
}

/// The result of [`identify`], in the embodied unit of the leg command (3.17).
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    /// Distance to the line `d / DC(g)` (embodied units).
    pub d_embodied: f64,
    /// Gravity `g_grav / DC(g)` (embodied units: the command that balances it).
    pub g_bias: f64,
    /// Initial height `X_2(0) / DC(g)` relative to the line.
    pub x0_embodied: f64,
    /// Initial vertical velocity `X_2'(0) / DC(g)`.
    pub v0_embodied: f64,
    /// DC gain of `g/d`, `Σ c_i (1 - e^{-T/tau_i})` (1/distance-unit of vision).
    pub dc_gain_over_d: f64,
    /// Coefficients of the identified response normalized to unit DC gain.
    pub coefficients: Vec<f64>,
    /// The basis they multiply.
    pub basis: Basis,
    /// `lambda_min / lambda_max` of the excitation check (3.37).
    pub excitation: f64,
    /// RMS residual over the loss frames (normalized image units).
    pub residual_rms: f64,
    /// Camera frames in the loss interval.
    pub frames: usize,
    /// How clarabel solved the QP.
    pub qp_status: QpStatus,
    /// Interior-point iterations.
    pub qp_iterations: u32,
    /// Wall time of the QP solve (ms).
    pub qp_ms: f64,
    /// Wall time of the whole identification, regressors included (ms).
    pub total_ms: f64,
}

impl Identification {
    /// The identified step response (unit DC gain) at `t_s`.
    pub fn step_response(&self, t_s: f64) -> f64 {
        self.basis.step(&self.coefficients, t_s)
    }

    /// The identified impulse response (unit DC gain) at `t_s` (1/s).
    pub fn impulse_response(&self, t_s: f64) -> f64 {
        self.basis.impulse(&self.coefficients, t_s)
    }
}

/// Normalized Gram ratio `lambda_min / lambda_max` of the columns of `a` (rows x cols).
fn gram_ratio(a: &DMatrix<f64>) -> f64 {
    let g = a.transpose() * a;
    let n = g.nrows();
    let s: Vec<f64> = (0..n).map(|i| g[(i, i)]).collect();
    if s.iter().any(|d| !(d.is_finite() && *d > 0.0)) {
        return 0.0;
    }
    let gn = DMatrix::from_fn(n, n, |i, j| g[(i, j)] / (s[i] * s[j]).sqrt());
    let eig = SymmetricEigen::new(gn).eigenvalues;
    let (lo, hi) = (eig.min(), eig.max());
    if hi > 0.0 { (lo / hi).max(0.0) } else { 0.0 }
}

/// Identifies `d`, `g_b` and the leg's impulse response from a measurement log (3.23,
/// 3.17, 3.37). See the module docs for the model.
///
/// # Errors
/// [`Error::InvalidLog`] for a malformed log or one with too few frames after
/// `loss_start_s` (naming the last line); [`Error::NotExcited`] when the input does not
/// excite the model; [`Error::NoDcGain`] when the fit has no positive DC gain;
/// [`Error::Core`] when the QP fails.
pub fn identify(log: &MeasurementLog, params: &IdentifyParams) -> Result<Identification> {
    let start = Instant::now();
    log.validate()?;
    let dt = log.dt_s;
    let nb = params.basis.len();
    let cols = 3 + nb;
    let frames: Vec<usize> = (0..log.len())
        .filter(|&k| log.phi[k].is_some() && k as f64 * dt >= params.loss_start_s - 0.5 * dt)
        .collect();
    if frames.len() < cols + 1 {
        return Err(Error::log(
            log.len() + 1,
            format!(
                "{} camera frames after {} s, need at least {} (the log must run past the loss start with phi at the frames)",
                frames.len(),
                params.loss_start_s,
                cols + 1
            ),
        ));
    }
    // Excitation (3.37) on {1, t, t^2/2, ∬(u - mean u)}: the same span as with ∬u (the
    // mean's double integral is a multiple of t^2/2), measured without the mean's bulk.
    let mean_u = log.u.iter().sum::<f64>() / log.len() as f64;
    let centred: Vec<f64> = log.u.iter().map(|u| u - mean_u).collect();
    let mut scratch = vec![0.0; log.len()];
    double_integral_into(&centred, dt, &mut scratch)?;
    let t_of = |k: usize| k as f64 * dt;
    let ex = DMatrix::from_fn(frames.len(), 4, |r, c| {
        let t = t_of(frames[r]);
        match c {
            0 => 1.0,
            1 => t,
            2 => 0.5 * t * t,
            _ => scratch[frames[r]],
        }
    });
    let excitation = gram_ratio(&ex);
    if excitation.is_nan() || excitation <= params.excitation_tolerance {
        return Err(Error::NotExcited {
            ratio: excitation,
            tolerance: params.excitation_tolerance,
        });
    }
    // Design matrix [1, t, -t^2/2, J_1..J_nb] on the loss frames.
    let mut a = DMatrix::<f64>::zeros(frames.len(), cols);
    for (r, &k) in frames.iter().enumerate() {
        let t = t_of(k);
        a[(r, 0)] = 1.0;
        a[(r, 1)] = t;
        a[(r, 2)] = -0.5 * t * t;
    }
    let mut responses = Vec::new();
    params.basis.responses_into(&log.u, dt, &mut responses);
    for (i, y) in responses.iter().enumerate() {
        double_integral_into(y, dt, &mut scratch)?;
        for (r, &k) in frames.iter().enumerate() {
            a[(r, 3 + i)] = scratch[k];
        }
    }
    let phi: Vec<f64> = frames.iter().filter_map(|&k| log.phi[k]).collect();
    // Columns scaled to unit norm (positive scales keep c >= 0).
    let scale: Vec<f64> = (0..cols)
        .map(|j| {
            let n = a.column(j).norm();
            if n > 0.0 { 1.0 / n } else { 1.0 }
        })
        .collect();
    for (j, s) in scale.iter().enumerate() {
        a.column_mut(j).scale_mut(*s);
    }
    let phi_v = nalgebra::DVector::from_column_slice(&phi);
    // ||A x - phi||^2 = ||R x - Q' phi||^2 + const with A = QR: the QP's equalities carry
    // R (the condition of A, not of A'A), its objective the residual r = R x - Q' phi.
    let qr = a.clone().qr();
    let r_mat = qr.r();
    let qtb = qr.q().transpose() * &phi_v;
    let mut qp = Qp::new(2 * cols)?;
    for i in 0..cols {
        qp.add_quadratic(cols + i, cols + i, 2.0)?;
        let mut row: Vec<(usize, f64)> = (i..cols)
            .map(|j| (j, r_mat[(i, j)]))
            .filter(|e| e.1 != 0.0)
            .collect();
        row.push((cols + i, -1.0));
        qp.add_equality(&row, qtb[i])?;
    }
    for i in 0..nb {
        qp.set_nonnegative(3 + i)?;
    }
    let t_qp = Instant::now();
    let sol = qp.solve(&params.qp)?;
    let qp_ms = t_qp.elapsed().as_secs_f64() * 1e3;
    let x_scaled = polish(&r_mat, &qtb, &sol.x[..cols], 3);
    let resid = &a * &x_scaled - &phi_v;
    let residual_rms = (resid.norm_squared() / phi.len() as f64).sqrt();
    let x: Vec<f64> = x_scaled.iter().zip(&scale).map(|(x, s)| x * s).collect();
    let c: Vec<f64> = x[3..].iter().map(|c| c.max(0.0)).collect();
    let dc = params.basis.dc_gain(&c);
    if !(dc > 0.0 && dc.is_finite()) {
        return Err(Error::NoDcGain { dc_gain_over_d: dc });
    }
    Ok(Identification {
        d_embodied: 1.0 / dc,
        g_bias: x[2] / dc,
        x0_embodied: x[0] / dc,
        v0_embodied: x[1] / dc,
        dc_gain_over_d: dc,
        coefficients: c.iter().map(|c| c / dc).collect(),
        basis: params.basis.clone(),
        excitation,
        residual_rms,
        frames: frames.len(),
        qp_status: sol.status,
        qp_iterations: sol.iterations,
        qp_ms,
        total_ms: start.elapsed().as_secs_f64() * 1e3,
    })
}

/// Refines the interior-point solution to the exact optimum of the non-negative least
/// squares `min ||R x - b||`, `x_j >= 0` for `j >= free` (Lawson-Hanson's active set,
/// warm-started on the QP's support): an interior-point method approaches the many zero
/// coefficients of (3.23) only slowly, and the DC gain, extrapolated from the excited
/// band, is sensitive to the last digits of the fit. Works on the small triangular
/// factor `R` of the scaled design matrix (`cols x cols`), never on the frames. Returns
/// the QP's own point when the refinement does not lower the loss.
fn polish(
    r: &DMatrix<f64>,
    b: &nalgebra::DVector<f64>,
    x0: &[f64],
    free: usize,
) -> nalgebra::DVector<f64> {
    let cols = r.ncols();
    let loss = |x: &nalgebra::DVector<f64>| (r * x - b).norm_squared();
    let qp_point = nalgebra::DVector::from_column_slice(x0);
    let max_c = x0[free..].iter().fold(0.0f64, |m, v| m.max(*v));
    let mut passive: Vec<bool> = (0..cols)
        .map(|j| j < free || x0[j] > 1e-3 * max_c)
        .collect();
    let mut x = nalgebra::DVector::from_iterator(
        cols,
        (0..cols).map(|j| match (j < free, passive[j]) {
            (true, _) => x0[j],
            (false, true) => x0[j].max(0.0),
            (false, false) => 0.0,
        }),
    );
    let solve_on = |passive: &[bool]| -> Option<(Vec<usize>, nalgebra::DVector<f64>)> {
        let idx: Vec<usize> = (0..cols).filter(|&j| passive[j]).collect();
        let sub = DMatrix::from_fn(r.nrows(), idx.len(), |i, c| r[(i, idx[c])]);
        let svd = sub.svd(true, true);
        let tol = 1e-14 * svd.singular_values.max();
        svd.solve(b, tol).ok().map(|z| (idx, z))
    };
    let grad_tol = 1e-13 * (r.transpose() * b).amax().max(f64::MIN_POSITIVE);
    for _ in 0..10 * cols {
        let Some((idx, z)) = solve_on(&passive) else {
            break;
        };
        // Inner loop: step toward z until a coefficient reaches zero; drop it.
        let mut alpha = 1.0f64;
        let mut hit = None;
        for (k, &j) in idx.iter().enumerate() {
            if j >= free && z[k] <= 0.0 {
                let t = x[j] / (x[j] - z[k]);
                if t < alpha {
                    alpha = t;
                    hit = Some(j);
                }
            }
        }
        for (k, &j) in idx.iter().enumerate() {
            x[j] += alpha * (z[k] - x[j]);
        }
        if let Some(j) = hit {
            passive[j] = false;
            x[j] = 0.0;
            for &j in &idx {
                if j >= free && x[j] <= 0.0 {
                    passive[j] = false;
                    x[j] = 0.0;
                }
            }
            continue;
        }
        // Outer loop: free the coefficient whose gradient most lowers the loss.
        let w = r.transpose() * (b - r * &x);
        let best = (free..cols)
            .filter(|&j| !passive[j])
            .max_by(|&i, &j| w[i].total_cmp(&w[j]));
        match best {
            Some(j) if w[j] > grad_tol => passive[j] = true,
            _ => break,
        }
    }
    if loss(&x) <= loss(&qp_point) {
        x
    } else {
        qp_point
    }
}
