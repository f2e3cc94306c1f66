//! [`FixedQp`]: a convex program of fixed shape rewritten in place between solves.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SupportedConeT};

use super::{QpParams, QpStatus, settings_for, status_of};
use crate::{Error, Result};

/// A convex program of fixed shape whose numbers are rewritten in place between solves:
/// build once, rewrite, solve.
///
/// [`Qp`](super::Qp) assembles a new clarabel problem for every solve, which allocates its
/// matrices, cones, settings, KKT system and factorization each time. A control loop that
/// solves the same *shape* of program every tick (chapter 4's contact program: six
/// variables, one friction cone per contact point) builds a [`FixedQp`] once per shape:
///
/// ```text
/// minimize    1/2 x' P x + q' x
/// subject to  A_in x <= b_in
///             b_k - A_k x  in  SOC_k      for each second-order cone k
/// ```
///
/// with dense `P`, dense rows and every entry structural (explicit zeros are kept, so any
/// numbers fit the sparsity pattern). The clarabel solver is created on the first solve and
/// updated in place after that (clarabel's `update_P`, `update_q`, `update_A`, `update_b`
/// with presolve off), which keeps its equilibration of the first data: any positive
/// diagonal scaling leaves the answer unchanged, it only affects the conditioning.
///
/// ```
/// use embodied_core::qp::{FixedQp, QpParams};
/// // min 1/2 |x - (2, 1)|^2  s.t.  x0 + x1 <= 1   (answer: x = (1, 0))
/// let mut qp = FixedQp::new(2, 1, &[], &QpParams::default()).unwrap();
/// qp.set_quadratic(0, 0, 1.0).unwrap();
/// qp.set_quadratic(1, 1, 1.0).unwrap();
/// qp.set_linear(&[-2.0, -1.0]).unwrap();
/// qp.set_inequality(0, &[1.0, 1.0], 1.0).unwrap();
/// for _ in 0..2 {
///     let sol = qp.solve().unwrap();
///     assert!((sol.x[0] - 1.0).abs() < 1e-6 && sol.x[1].abs() < 1e-6, "{:?}", sol.x);
/// }
/// ```
pub struct FixedQp {
    n: usize,
    n_in: usize,
    /// Start row of each cone in the stacked constraint matrix, plus the total row count.
    cone_start: Vec<usize>,
    /// Upper triangle of `P` in CSC order: column `j` holds rows `0..=j`.
    p_upper: Vec<f64>,
    q: Vec<f64>,
    /// The stacked `[A_in; A_1; ..]` (`m x n`) column-major, i.e. in CSC order.
    a: Vec<f64>,
    b: Vec<f64>,
    settings: DefaultSettings<f64>,
    accept_almost_solved: bool,
    solver: Option<DefaultSolver<f64>>,
}

impl std::fmt::Debug for FixedQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FixedQp")
            .field("n", &self.n)
            .field("inequalities", &self.n_in)
            .field("cones", &(self.cone_start.len() - 1))
            .field("built", &self.solver.is_some())
            .finish()
    }
}

/// The answer of [`FixedQp::solve`], borrowed from the solver (nothing is copied).
#[derive(Debug, Clone, Copy)]
pub struct FixedQpSolution<'a> {
    /// The minimizer.
    pub x: &'a [f64],
    /// How it was solved.
    pub status: QpStatus,
    /// Interior-point iterations.
    pub iterations: u32,
    z: &'a [f64],
    n_in: usize,
    cone_start: &'a [usize],
}

impl<'a> FixedQpSolution<'a> {
    /// Multiplier (>= 0) of inequality `k`; stationarity reads
    /// `P x + q + A_in' lambda + sum_k A_k' z_k = 0`.
    pub fn inequality_dual(&self, k: usize) -> Option<f64> {
        (k < self.n_in).then(|| self.z[k])
    }

    /// Multiplier of second-order cone `k` (it lies in the cone, which is self-dual).
    pub fn cone_dual(&self, k: usize) -> Option<&'a [f64]> {
        let start = *self.cone_start.get(k)?;
        let end = *self.cone_start.get(k + 1)?;
        Some(&self.z[start..end])
    }
}

impl FixedQp {
    /// A program in `n` variables with `inequalities` rows `A_in x <= b_in` and one
    /// second-order cone per entry of `cone_dims` (each >= 2 coordinates, the first the
    /// cone's axis). Everything starts at zero.
    pub fn new(
        n: usize,
        inequalities: usize,
        cone_dims: &[usize],
        params: &QpParams,
    ) -> Result<Self> {
        if n == 0 {
            return Err(Error::invalid("n", "a QP needs at least one variable"));
        }
        if let Some(k) = cone_dims.iter().position(|&d| d < 2) {
            return Err(Error::invalid(
                "cone_dims",
                format!(
                    "a second-order cone needs at least 2 coordinates, cone {k} has {}",
                    cone_dims[k]
                ),
            ));
        }
        let mut cone_start = Vec::with_capacity(cone_dims.len() + 1);
        let mut row = inequalities;
        for &d in cone_dims {
            cone_start.push(row);
            row += d;
        }
        cone_start.push(row);
        let m = row;
        let settings = settings_for(params, false)?;
        Ok(Self {
            n,
            n_in: inequalities,
            cone_start,
            p_upper: vec![0.0; n * (n + 1) / 2],
            q: vec![0.0; n],
            a: vec![0.0; m * n],
            b: vec![0.0; m],
            settings,
            accept_almost_solved: params.accept_almost_solved,
            solver: None,
        })
    }

    /// Number of variables.
    pub fn num_variables(&self) -> usize {
        self.n
    }

    /// Number of second-order cones.
    pub fn num_cones(&self) -> usize {
        self.cone_start.len() - 1
    }

    fn rows(&self) -> usize {
        self.b.len()
    }

    /// Sets `P[i][j] = P[j][i] = value` (the objective holds `value x_i x_j` for `i != j`,
    /// `value/2 x_i^2` on the diagonal).
    pub fn set_quadratic(&mut self, i: usize, j: usize, value: f64) -> Result<()> {
        for (what, index) in [("i", i), ("j", j)] {
            if index >= self.n {
                return Err(Error::invalid(
                    what,
                    format!("index {index} out of range for {} variables", self.n),
                ));
            }
        }
        if !value.is_finite() {
            return Err(Error::NonFinite {
                what: "quadratic term",
                index: i * self.n + j,
            });
        }
        let (r, c) = (i.min(j), i.max(j));
        self.p_upper[c * (c + 1) / 2 + r] = value;
        Ok(())
    }

    /// Sets the linear term `q` (`n` entries).
    pub fn set_linear(&mut self, q: &[f64]) -> Result<()> {
        check_dense("linear term q", q, self.n)?;
        self.q.copy_from_slice(q);
        Ok(())
    }

    fn set_row(&mut self, row: usize, a: &[f64], rhs: f64) -> Result<()> {
        check_dense("constraint row", a, self.n)?;
        if !rhs.is_finite() {
            return Err(Error::NonFinite {
                what: "constraint right-hand side",
                index: row,
            });
        }
        let m = self.rows();
        for (j, &v) in a.iter().enumerate() {
            self.a[j * m + row] = v;
        }
        self.b[row] = rhs;
        Ok(())
    }

    /// Sets inequality `k`: `a . x <= rhs` (`a` dense, `n` entries).
    pub fn set_inequality(&mut self, k: usize, a: &[f64], rhs: f64) -> Result<()> {
        if k >= self.n_in {
            return Err(Error::invalid(
                "k",
                format!("inequality {k} out of range ({} inequalities)", self.n_in),
            ));
        }
        self.set_row(k, a, rhs)
    }

    /// Sets coordinate `coord` of cone `cone`: the slack `rhs - a . x` (`a` dense).
    pub fn set_cone_row(&mut self, cone: usize, coord: usize, a: &[f64], rhs: f64) -> Result<()> {
        let (start, end) = match (self.cone_start.get(cone), self.cone_start.get(cone + 1)) {
            (Some(&s), Some(&e)) => (s, e),
            _ => {
                return Err(Error::invalid(
                    "cone",
                    format!("cone {cone} out of range ({} cones)", self.num_cones()),
                ));
            }
        };
        if coord >= end - start {
            return Err(Error::invalid(
                "coord",
                format!(
                    "coordinate {coord} out of range for a cone of {}",
                    end - start
                ),
            ));
        }
        self.set_row(start + coord, a, rhs)
    }

    /// Solves the program as it stands. The first call creates the solver; later calls
    /// update its data in place. Errors as [`Qp::solve`](super::Qp::solve).
    pub fn solve(&mut self) -> Result<FixedQpSolution<'_>> {
        match &mut self.solver {
            Some(solver) => {
                let update = solver
                    .update_P(&self.p_upper)
                    .and_then(|()| solver.update_q(&self.q))
                    .and_then(|()| solver.update_A(&self.a))
                    .and_then(|()| solver.update_b(&self.b));
                update.map_err(|e| Error::invalid("FixedQp data", e.to_string()))?;
            }
            None => self.solver = Some(self.build()?),
        }
        // The match above leaves `self.solver` set on every path that reaches here.
        let Some(solver) = self.solver.as_mut() else {
            return Err(Error::invalid("FixedQp", "the solver was not built"));
        };
        solver.solve();
        let sol = &solver.solution;
        let status = status_of(sol.status, self.accept_almost_solved, sol.iterations)?;
        Ok(FixedQpSolution {
            x: &sol.x,
            status,
            iterations: sol.iterations,
            z: &sol.z,
            n_in: self.n_in,
            cone_start: &self.cone_start,
        })
    }

    /// The clarabel solver for the current data (dense patterns, zeros kept).
    fn build(&self) -> Result<DefaultSolver<f64>> {
        let (n, m) = (self.n, self.rows());
        let p = CscMatrix::new(
            n,
            n,
            (0..=n).map(|j| j * (j + 1) / 2).collect(),
            (0..n).flat_map(|j| 0..=j).collect(),
            self.p_upper.clone(),
        );
        let a = CscMatrix::new(
            m,
            n,
            (0..=n).map(|j| j * m).collect(),
            (0..n).flat_map(|_| 0..m).collect(),
            self.a.clone(),
        );
        let mut cones = Vec::with_capacity(1 + self.num_cones());
        if self.n_in > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(self.n_in));
        }
        cones.extend(
            self.cone_start
                .windows(2)
                .map(|w| SupportedConeT::SecondOrderConeT(w[1] - w[0])),
        );
        DefaultSolver::new(&p, &self.q, &a, &self.b, &cones, self.settings.clone())
            .map_err(|e| Error::invalid("FixedQp data", e.to_string()))
    }
}

fn check_dense(what: &'static str, v: &[f64], n: usize) -> Result<()> {
    if v.len() != n {
        return Err(Error::DimensionMismatch {
            what,
            expected: n,
            got: v.len(),
        });
    }
    if let Some(index) = v.iter().position(|x| !x.is_finite()) {
        return Err(Error::NonFinite { what, index });
    }
    Ok(())
}
