//! Convex quadratic programs through clarabel.
//!
//! ```text
//! minimize    1/2 x' P x + q' x
//! subject to  A_eq x  = b_eq
//!             A_in x <= b_in
//!             x_i >= 0   for i in the non-negative set
//!             b_k - A_k x  in  SOC_k  for each second-order cone k
//! ```
//!
//! where `SOC = {(s_0, s_1..) : s_0 >= |(s_1, ..)|}` (Lorentz cone). Second-order cones
//! carry the exact Coulomb friction cones of chapter 4's contact solver (Pang & Tedrake's
//! convex quasi-static time stepping); without cones the problem is a plain QP.
//!
//! Chapter 3 needs two of these: the identification of actuator dynamics on a non-negative
//! basis (3.23) and the minimum-total-variation jump input (3.25). The dissertation solved
//! them with CVXOPT; we use clarabel, an interior-point solver written in Rust. This module
//! is a thin typed layer: it assembles clarabel's sparse (CSC) matrices and cones from
//! rows, validates the input, and maps the solver's status to [`QpStatus`] or an
//! [`Error`]. `P` must be symmetric positive semi-definite; entries are accumulated, so a
//! quadratic term may be added in pieces.
//! A program of fixed shape solved again and again (a control loop's) is a [`FixedQp`]:
//! dense rows rewritten in place, one clarabel solver kept between solves.
//!
//! Accuracy: an interior-point method meets its tolerance on the duality gap. Where a
//! constraint is active with a zero multiplier (a degenerate problem), the primal solution
//! approaches the boundary only like the square root of that tolerance (about 1e-4 at the
//! default 1e-8).
//!
//! ```
//! use embodied_core::qp::{Qp, QpParams};
//! // min (x0 - 1)^2 + (x1 + 2)^2  s.t.  x0 + x1 = 1,  x >= 0   (answer: x = (1, 0))
//! let mut qp = Qp::new(2).unwrap();
//! qp.add_quadratic(0, 0, 2.0).unwrap();
//! qp.add_quadratic(1, 1, 2.0).unwrap();
//! qp.set_linear(&[-2.0, 4.0]).unwrap();
//! qp.add_equality(&[(0, 1.0), (1, 1.0)], 1.0).unwrap();
//! qp.set_all_nonnegative();
//! let sol = qp.solve(&QpParams::default()).unwrap();
//! assert!((sol.x[0] - 1.0).abs() < 1e-6 && sol.x[1].abs() < 1e-6, "{:?}", sol.x);
//! ```

use std::collections::BTreeMap;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use crate::{Error, Result};

mod fixed;

pub use fixed::{FixedQp, FixedQpSolution};

/// How a QP that returned a solution was solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpStatus {
    /// Solved to the requested tolerances.
    Solved,
    /// Solved to clarabel's reduced ("almost") tolerances.
    AlmostSolved,
}

/// Solver parameters (faer-style struct with `Default`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpParams {
    /// Iteration limit of the interior-point method. Default 200.
    pub max_iterations: u32,
    /// Absolute and relative duality-gap / feasibility tolerance. Default `1e-8`.
    pub tolerance: f64,
    /// Accept clarabel's `AlmostSolved` as an answer (with [`QpStatus::AlmostSolved`]).
    /// Default `true`.
    pub accept_almost_solved: bool,
}

impl Default for QpParams {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            tolerance: 1e-8,
            accept_almost_solved: true,
        }
    }
}

/// The answer of [`Qp::solve`].
#[derive(Debug, Clone, PartialEq)]
pub struct QpSolution {
    /// The minimizer.
    pub x: Vec<f64>,
    /// Objective `1/2 x'Px + q'x` at `x`.
    pub objective: f64,
    /// How it was solved.
    pub status: QpStatus,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Lagrange multipliers of the equalities, in the order they were added. With them,
    /// stationarity reads `P x + q + A_eq' nu + A_in' lambda - mu = 0`.
    pub equality_duals: Vec<f64>,
    /// Multipliers (>= 0) of the inequalities `A_in x <= b_in`, in the order added.
    pub inequality_duals: Vec<f64>,
    /// Multipliers (>= 0) of the bounds `x_i >= 0`, one per variable (0 for free variables).
    pub nonnegativity_duals: Vec<f64>,
    /// Multipliers of the second-order cones, in the order added; each lies in its cone
    /// (the cone is self-dual), and stationarity gains `+ A_k' z_k`.
    pub cone_duals: Vec<Vec<f64>>,
}

/// A sparse row: `(column, coefficient)` pairs; repeated columns add up.
pub type SparseRow<'a> = &'a [(usize, f64)];

/// A convex QP under construction. See the [module docs](self).
#[derive(Debug, Clone)]
pub struct Qp {
    n: usize,
    /// Upper-triangular entries of `P`, `(row, col) -> value` with `row <= col`.
    p_upper: BTreeMap<(usize, usize), f64>,
    q: Vec<f64>,
    eq_rows: Vec<Vec<(usize, f64)>>,
    eq_rhs: Vec<f64>,
    in_rows: Vec<Vec<(usize, f64)>>,
    in_rhs: Vec<f64>,
    nonnegative: Vec<bool>,
    /// Second-order cones: rows `A_k` and right-hand sides `b_k`, `b_k - A_k x in SOC`.
    soc_rows: Vec<Vec<Vec<(usize, f64)>>>,
    soc_rhs: Vec<Vec<f64>>,
}

impl Qp {
    /// An empty problem in `n` variables (`P = 0`, `q = 0`, no constraints).
    pub fn new(n: usize) -> Result<Self> {
        if n == 0 {
            return Err(Error::invalid("n", "a QP needs at least one variable"));
        }
        Ok(Self {
            n,
            p_upper: BTreeMap::new(),
            q: vec![0.0; n],
            eq_rows: Vec::new(),
            eq_rhs: Vec::new(),
            in_rows: Vec::new(),
            in_rhs: Vec::new(),
            nonnegative: vec![false; n],
            soc_rows: Vec::new(),
            soc_rhs: Vec::new(),
        })
    }

    /// Number of variables.
    pub fn num_variables(&self) -> usize {
        self.n
    }

    fn check_index(&self, what: &'static str, index: usize) -> Result<()> {
        if index >= self.n {
            return Err(Error::invalid(
                what,
                format!(
                    "index {index} out of range for a QP in {} variables",
                    self.n
                ),
            ));
        }
        Ok(())
    }

    fn check_finite(what: &'static str, index: usize, value: f64) -> Result<()> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(Error::NonFinite { what, index })
        }
    }

    /// Adds `value` to the symmetric pair `P[i][j]` and `P[j][i]` (once, on the diagonal).
    /// The objective gains `value * x_i x_j` for `i != j` and `value/2 * x_i^2` for `i == j`.
    pub fn add_quadratic(&mut self, i: usize, j: usize, value: f64) -> Result<()> {
        self.check_index("i", i)?;
        self.check_index("j", j)?;
        Self::check_finite("quadratic term", i * self.n + j, value)?;
        *self.p_upper.entry((i.min(j), i.max(j))).or_insert(0.0) += value;
        Ok(())
    }

    /// Adds a dense symmetric `P` given row-major (`n * n` entries). Only the upper
    /// triangle is read; errors when the matrix is not symmetric to `1e-12` relative.
    pub fn add_quadratic_dense(&mut self, p_row_major: &[f64]) -> Result<()> {
        let n = self.n;
        if p_row_major.len() != n * n {
            return Err(Error::DimensionMismatch {
                what: "dense P entries (n*n)",
                expected: n * n,
                got: p_row_major.len(),
            });
        }
        if let Some(index) = p_row_major.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "dense P",
                index,
            });
        }
        let scale = p_row_major.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        for i in 0..n {
            for j in (i + 1)..n {
                let (a, b) = (p_row_major[i * n + j], p_row_major[j * n + i]);
                if (a - b).abs() > 1e-12 * scale.max(f64::MIN_POSITIVE) {
                    return Err(Error::invalid(
                        "P",
                        format!("not symmetric: P[{i}][{j}] = {a} but P[{j}][{i}] = {b}"),
                    ));
                }
            }
        }
        for i in 0..n {
            for j in i..n {
                let v = p_row_major[i * n + j];
                if v != 0.0 {
                    *self.p_upper.entry((i, j)).or_insert(0.0) += v;
                }
            }
        }
        Ok(())
    }

    /// Sets the linear term `q` (`n` entries).
    pub fn set_linear(&mut self, q: &[f64]) -> Result<()> {
        if q.len() != self.n {
            return Err(Error::DimensionMismatch {
                what: "linear term q",
                expected: self.n,
                got: q.len(),
            });
        }
        if let Some(index) = q.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "linear term q",
                index,
            });
        }
        self.q.copy_from_slice(q);
        Ok(())
    }

    /// Adds `value` to `q[i]`.
    pub fn add_linear(&mut self, i: usize, value: f64) -> Result<()> {
        self.check_index("i", i)?;
        Self::check_finite("linear term", i, value)?;
        self.q[i] += value;
        Ok(())
    }

    fn validated_row(&self, row: SparseRow<'_>, rhs: f64) -> Result<Vec<(usize, f64)>> {
        for (k, &(col, coef)) in row.iter().enumerate() {
            self.check_index("constraint column", col)?;
            Self::check_finite("constraint coefficient", k, coef)?;
        }
        Self::check_finite("constraint right-hand side", 0, rhs)?;
        Ok(row.to_vec())
    }

    /// Adds the equality `sum coef * x[col] = rhs`.
    pub fn add_equality(&mut self, row: SparseRow<'_>, rhs: f64) -> Result<()> {
        let row = self.validated_row(row, rhs)?;
        self.eq_rows.push(row);
        self.eq_rhs.push(rhs);
        Ok(())
    }

    /// Adds the inequality `sum coef * x[col] <= rhs`.
    pub fn add_inequality(&mut self, row: SparseRow<'_>, rhs: f64) -> Result<()> {
        let row = self.validated_row(row, rhs)?;
        self.in_rows.push(row);
        self.in_rhs.push(rhs);
        Ok(())
    }

    /// Adds the equality `a . x = rhs` from a dense row of `n` coefficients.
    pub fn add_equality_dense(&mut self, a: &[f64], rhs: f64) -> Result<()> {
        let row = self.dense_to_sparse(a)?;
        self.add_equality(&row, rhs)
    }

    /// Adds the inequality `a . x <= rhs` from a dense row of `n` coefficients.
    pub fn add_inequality_dense(&mut self, a: &[f64], rhs: f64) -> Result<()> {
        let row = self.dense_to_sparse(a)?;
        self.add_inequality(&row, rhs)
    }

    fn dense_to_sparse(&self, a: &[f64]) -> Result<Vec<(usize, f64)>> {
        if a.len() != self.n {
            return Err(Error::DimensionMismatch {
                what: "dense constraint row",
                expected: self.n,
                got: a.len(),
            });
        }
        Ok(a.iter()
            .enumerate()
            .filter(|(_, v)| **v != 0.0)
            .map(|(j, &v)| (j, v))
            .collect())
    }

    /// Adds the second-order cone constraint `(b_0 - a_0.x) >= |(b_1 - a_1.x, ..)|`, one
    /// sparse row `a_j` and right-hand side `b_j` per cone coordinate (at least 2; the
    /// first is the cone's axis).
    pub fn add_second_order_cone(&mut self, rows: &[SparseRow<'_>], rhs: &[f64]) -> Result<()> {
        if rows.len() != rhs.len() {
            return Err(Error::DimensionMismatch {
                what: "second-order cone right-hand sides (one per row)",
                expected: rows.len(),
                got: rhs.len(),
            });
        }
        if rows.len() < 2 {
            return Err(Error::invalid(
                "rows",
                format!(
                    "a second-order cone needs at least 2 coordinates, got {}",
                    rows.len()
                ),
            ));
        }
        let mut cone = Vec::with_capacity(rows.len());
        for (row, &b) in rows.iter().zip(rhs) {
            cone.push(self.validated_row(row, b)?);
        }
        self.soc_rows.push(cone);
        self.soc_rhs.push(rhs.to_vec());
        Ok(())
    }

    /// Number of second-order cones added.
    pub fn num_second_order_cones(&self) -> usize {
        self.soc_rows.len()
    }

    /// Constrains `x[i] >= 0`.
    pub fn set_nonnegative(&mut self, i: usize) -> Result<()> {
        self.check_index("i", i)?;
        self.nonnegative[i] = true;
        Ok(())
    }

    /// Constrains every variable to be non-negative.
    pub fn set_all_nonnegative(&mut self) {
        self.nonnegative.iter_mut().for_each(|b| *b = true);
    }

    /// Objective `1/2 x'Px + q'x` at `x` (`x` must have `n` entries).
    pub fn objective(&self, x: &[f64]) -> Result<f64> {
        if x.len() != self.n {
            return Err(Error::DimensionMismatch {
                what: "x",
                expected: self.n,
                got: x.len(),
            });
        }
        let mut value: f64 = self.q.iter().zip(x).map(|(q, x)| q * x).sum();
        for (&(i, j), &p) in &self.p_upper {
            value += if i == j {
                0.5 * p * x[i] * x[i]
            } else {
                p * x[i] * x[j]
            };
        }
        Ok(value)
    }

    /// Solves the QP. Errors: [`Error::QpInfeasible`] when no point satisfies the
    /// constraints (or the objective is unbounded below), [`Error::QpUnsolved`] when the
    /// solver stops for another reason (iteration limit, numerical trouble), and
    /// [`Error::InvalidArgument`] on invalid parameters.
    pub fn solve(&self, params: &QpParams) -> Result<QpSolution> {
        let settings = settings_for(params, true)?;
        let n = self.n;
        // P in CSC, upper triangle (clarabel's convention).
        let mut p_i = Vec::with_capacity(self.p_upper.len());
        let mut p_j = Vec::with_capacity(self.p_upper.len());
        let mut p_v = Vec::with_capacity(self.p_upper.len());
        for (&(i, j), &v) in &self.p_upper {
            p_i.push(i);
            p_j.push(j);
            p_v.push(v);
        }
        let p = CscMatrix::new_from_triplets(n, n, p_i, p_j, p_v);

        // Constraint rows stacked as [eq; ineq; -I (nonneg)], slacks in the cones
        // Zero(n_eq) x Nonnegative(n_in + n_nonneg): A x + s = b.
        let nonneg_vars: Vec<usize> = (0..n).filter(|&i| self.nonnegative[i]).collect();
        let (n_eq, n_in, n_nn) = (self.eq_rows.len(), self.in_rows.len(), nonneg_vars.len());
        let n_soc: usize = self.soc_rhs.iter().map(Vec::len).sum();
        let m = n_eq + n_in + n_nn + n_soc;
        let (mut a_i, mut a_j, mut a_v) = (Vec::new(), Vec::new(), Vec::new());
        let mut b = Vec::with_capacity(m);
        for (r, row) in self.eq_rows.iter().chain(&self.in_rows).enumerate() {
            for &(col, coef) in row {
                a_i.push(r);
                a_j.push(col);
                a_v.push(coef);
            }
        }
        b.extend_from_slice(&self.eq_rhs);
        b.extend_from_slice(&self.in_rhs);
        for (k, &var) in nonneg_vars.iter().enumerate() {
            a_i.push(n_eq + n_in + k);
            a_j.push(var);
            a_v.push(-1.0);
            b.push(0.0);
        }
        let mut r = n_eq + n_in + n_nn;
        for (cone, rhs) in self.soc_rows.iter().zip(&self.soc_rhs) {
            for row in cone {
                for &(col, coef) in row {
                    a_i.push(r);
                    a_j.push(col);
                    a_v.push(coef);
                }
                r += 1;
            }
            b.extend_from_slice(rhs);
        }
        let a = CscMatrix::new_from_triplets(m, n, a_i, a_j, a_v);
        let mut cones = Vec::with_capacity(2 + self.soc_rhs.len());
        if n_eq > 0 {
            cones.push(SupportedConeT::ZeroConeT(n_eq));
        }
        if n_in + n_nn > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(n_in + n_nn));
        }
        cones.extend(
            self.soc_rhs
                .iter()
                .map(|rhs| SupportedConeT::SecondOrderConeT(rhs.len())),
        );
        let mut solver = DefaultSolver::new(&p, &self.q, &a, &b, &cones, settings)
            .map_err(|e| Error::invalid("QP data", e.to_string()))?;
        solver.solve();
        let sol = &solver.solution;
        let status = status_of(sol.status, params.accept_almost_solved, sol.iterations)?;
        let x = sol.x.clone();
        let mut nonnegativity_duals = vec![0.0; n];
        for (k, &var) in nonneg_vars.iter().enumerate() {
            nonnegativity_duals[var] = sol.z[n_eq + n_in + k];
        }
        let mut offset = n_eq + n_in + n_nn;
        let cone_duals = self
            .soc_rhs
            .iter()
            .map(|rhs| {
                let z = sol.z[offset..offset + rhs.len()].to_vec();
                offset += rhs.len();
                z
            })
            .collect();
        Ok(QpSolution {
            objective: self.objective(&x)?,
            x,
            status,
            iterations: sol.iterations,
            equality_duals: sol.z[..n_eq].to_vec(),
            inequality_duals: sol.z[n_eq..n_eq + n_in].to_vec(),
            nonnegativity_duals,
            cone_duals,
        })
    }
}

/// clarabel's settings for `params` (validated); `presolve` off keeps the problem's shape
/// so that its data can be updated in place.
fn settings_for(params: &QpParams, presolve: bool) -> Result<DefaultSettings<f64>> {
    if !(params.tolerance > 0.0 && params.tolerance < 1.0) {
        return Err(Error::invalid(
            "tolerance",
            format!("must lie in (0, 1), got {}", params.tolerance),
        ));
    }
    DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(params.max_iterations)
        .tol_gap_abs(params.tolerance)
        .tol_gap_rel(params.tolerance)
        .tol_feas(params.tolerance)
        .presolve_enable(presolve)
        .input_sparse_dropzeros(false)
        .build()
        .map_err(|e| Error::invalid("QpParams", e.to_string()))
}

/// Maps clarabel's status to ours: a solution, or the error that says why there is none.
fn status_of(
    status: SolverStatus,
    accept_almost_solved: bool,
    iterations: u32,
) -> Result<QpStatus> {
    match status {
        SolverStatus::Solved => Ok(QpStatus::Solved),
        SolverStatus::AlmostSolved if accept_almost_solved => Ok(QpStatus::AlmostSolved),
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Err(Error::QpInfeasible {
                kind: "primal infeasible (no point satisfies the constraints)",
                status: format!("{status:?}"),
            })
        }
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
            Err(Error::QpInfeasible {
                kind: "dual infeasible (the objective is unbounded below)",
                status: format!("{status:?}"),
            })
        }
        other => Err(Error::QpUnsolved {
            status: format!("{other:?}"),
            iterations,
        }),
    }
}
