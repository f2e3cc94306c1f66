//! Dense linear least squares on faer, with rank and conditioning checks.
//!
//! Every estimator of the dissertation ends in an over-determined linear system
//! `A x ≈ b`: the tau- and Phi-constraints (2.7, 2.8) per axis, the embodied-unit estimators
//! (3.10, 3.11, 3.16) over a sliding window. A least-squares answer is only worth having when
//! the data determine every unknown, so [`solve`] checks the design matrix before it answers:
//!
//! - it computes the singular values of `A` (through the `n x n` triangular factor `R` of a
//!   thin QR, or the eigenvalues of `A'A` for the normal equations), so the check costs
//!   `O(n^3)` on top of the `O(m n^2)` factorization;
//! - a singular value below `rank_tolerance * sigma_max` makes the problem
//!   [`Error::RankDeficient`];
//! - a condition number `sigma_max / sigma_min` above `max_condition` makes it
//!   [`Error::IllConditioned`].
//!
//! Two methods: Householder QR (the default, backward stable) and Cholesky of the normal
//! equations `A'A x = A'b`, which is what the dissertation's implementation used. The
//! normal equations square the condition number, so prefer QR unless reproducing.
//!
//! ```
//! use embodied_core::lsq::{LeastSquares, LsqParams};
//! // Fit y = 2 + 3 t through exact samples.
//! let mut ls = LeastSquares::new(2).unwrap();
//! for i in 0..10 {
//!     let t = i as f64 * 0.1;
//!     ls.push_row(&[1.0, t], 2.0 + 3.0 * t).unwrap();
//! }
//! let sol = ls.solve(&LsqParams::default()).unwrap();
//! assert!((sol.x[0] - 2.0).abs() < 1e-12 && (sol.x[1] - 3.0).abs() < 1e-12);
//! ```

use faer::linalg::solvers::SolveLstsq;
use faer::{Mat, MatRef, Side};

use crate::{Error, Result};

/// How the least-squares problem is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LsqMethod {
    /// Householder QR of `A` (backward stable; condition number of the problem is `cond(A)`).
    #[default]
    Qr,
    /// Cholesky of the normal equations `A'A x = A'b`, as the dissertation's implementation
    /// did. Cheaper for very tall `A`, but the system's condition number is `cond(A)^2`.
    NormalCholesky,
}

/// Parameters of [`solve`] (faer-style parameter struct with `Default`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LsqParams {
    /// Factorization to use.
    pub method: LsqMethod,
    /// A singular value `sigma_i < rank_tolerance * sigma_max` counts as zero; any zero
    /// singular value makes the problem [`Error::RankDeficient`]. Default `1e-12`.
    pub rank_tolerance: f64,
    /// Largest acceptable condition number `sigma_max / sigma_min` of `A`; above it the
    /// problem is [`Error::IllConditioned`]. Default `1e10`. Use `f64::INFINITY` to accept
    /// any full-rank problem.
    pub max_condition: f64,
}

impl Default for LsqParams {
    fn default() -> Self {
        Self {
            method: LsqMethod::Qr,
            rank_tolerance: 1e-12,
            max_condition: 1e10,
        }
    }
}

/// The answer of a least-squares solve.
#[derive(Debug, Clone, PartialEq)]
pub struct LsqSolution {
    /// The minimizer `x` of `|A x - b|^2`, one entry per column of `A`.
    pub x: Vec<f64>,
    /// Root-mean-square residual `sqrt(|A x - b|^2 / m)`, in the units of `b`.
    pub residual_rms: f64,
    /// Condition number `sigma_max / sigma_min` of `A` (2-norm).
    pub condition: f64,
    /// Singular values of `A`, largest first.
    pub singular_values: Vec<f64>,
}

/// An over-determined linear system assembled row by row.
///
/// Rows are stored contiguously; [`LeastSquares::clear`] keeps the allocation, so a
/// sliding-window estimator that rebuilds its system every step allocates nothing in steady
/// state except inside the factorization.
#[derive(Debug, Clone)]
pub struct LeastSquares {
    cols: usize,
    /// Row-major design matrix, `rows * cols` entries.
    a: Vec<f64>,
    b: Vec<f64>,
}

impl LeastSquares {
    /// An empty system with `cols` unknowns. Errors when `cols == 0`.
    pub fn new(cols: usize) -> Result<Self> {
        if cols == 0 {
            return Err(Error::invalid(
                "cols",
                "a least-squares problem needs at least one unknown",
            ));
        }
        Ok(Self {
            cols,
            a: Vec::new(),
            b: Vec::new(),
        })
    }

    /// An empty system with room for `rows` rows.
    pub fn with_capacity(cols: usize, rows: usize) -> Result<Self> {
        let mut ls = Self::new(cols)?;
        ls.a.reserve(rows * cols);
        ls.b.reserve(rows);
        Ok(ls)
    }

    /// Appends the equation `row . x = rhs`. Errors on a row of the wrong length or a
    /// non-finite entry (the system is left unchanged).
    pub fn push_row(&mut self, row: &[f64], rhs: f64) -> Result<()> {
        if row.len() != self.cols {
            return Err(Error::DimensionMismatch {
                what: "least-squares row length",
                expected: self.cols,
                got: row.len(),
            });
        }
        if let Some(index) = row.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "least-squares row",
                index,
            });
        }
        if !rhs.is_finite() {
            return Err(Error::NonFinite {
                what: "least-squares right-hand side",
                index: self.b.len(),
            });
        }
        self.a.extend_from_slice(row);
        self.b.push(rhs);
        Ok(())
    }

    /// Number of unknowns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Number of equations pushed so far.
    pub fn rows(&self) -> usize {
        self.b.len()
    }

    /// Removes every row, keeping the allocation.
    pub fn clear(&mut self) {
        self.a.clear();
        self.b.clear();
    }

    /// Solves the system in the least-squares sense. See [`solve`].
    pub fn solve(&self, params: &LsqParams) -> Result<LsqSolution> {
        let a = MatRef::from_row_major_slice(&self.a, self.rows(), self.cols);
        solve_checked_finite(a, &self.b, params)
    }
}

/// Solves `min_x |A x - b|^2` for a dense `A` (`m x n`, any layout) and `b` (`m`).
///
/// Errors: [`Error::DimensionMismatch`] when `b` has the wrong length,
/// [`Error::NonFinite`] on NaN or infinity in `A` or `b`, [`Error::RankDeficient`] when the
/// columns of `A` are (numerically) dependent — including `m < n` — and
/// [`Error::IllConditioned`] when the condition number exceeds `params.max_condition`.
pub fn solve(a: MatRef<'_, f64>, b: &[f64], params: &LsqParams) -> Result<LsqSolution> {
    if b.len() != a.nrows() {
        return Err(Error::DimensionMismatch {
            what: "least-squares right-hand side length",
            expected: a.nrows(),
            got: b.len(),
        });
    }
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            if !a[(i, j)].is_finite() {
                return Err(Error::NonFinite {
                    what: "least-squares design matrix (column-major index)",
                    index: j * a.nrows() + i,
                });
            }
        }
    }
    if let Some(index) = b.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite {
            what: "least-squares right-hand side",
            index,
        });
    }
    solve_checked_finite(a, b, params)
}

fn validate_params(params: &LsqParams) -> Result<()> {
    if !(params.rank_tolerance >= 0.0 && params.rank_tolerance < 1.0) {
        return Err(Error::invalid(
            "rank_tolerance",
            format!("must lie in [0, 1), got {}", params.rank_tolerance),
        ));
    }
    if params.max_condition.is_nan() || params.max_condition < 1.0 {
        return Err(Error::invalid(
            "max_condition",
            format!(
                "must be at least 1 (a condition number is never smaller), got {}",
                params.max_condition
            ),
        ));
    }
    Ok(())
}

/// Classifies singular values (any order) into rank, condition, or an error.
fn check_singular_values(
    mut singular_values: Vec<f64>,
    cols: usize,
    params: &LsqParams,
) -> Result<(Vec<f64>, f64)> {
    singular_values.sort_by(|x, y| y.total_cmp(x));
    let sigma_max = singular_values.first().copied().unwrap_or(0.0);
    let sigma_min = singular_values.last().copied().unwrap_or(0.0);
    let threshold = params.rank_tolerance * sigma_max;
    let rank = singular_values
        .iter()
        .filter(|&&s| s > threshold && s > 0.0)
        .count();
    let ratio = if sigma_max > 0.0 {
        sigma_min / sigma_max
    } else {
        0.0
    };
    if rank < cols {
        return Err(Error::RankDeficient {
            rank,
            cols,
            ratio,
            tolerance: params.rank_tolerance,
        });
    }
    let condition = sigma_max / sigma_min;
    if condition > params.max_condition {
        return Err(Error::IllConditioned {
            condition,
            max_condition: params.max_condition,
        });
    }
    Ok((singular_values, condition))
}

fn solve_checked_finite(a: MatRef<'_, f64>, b: &[f64], params: &LsqParams) -> Result<LsqSolution> {
    validate_params(params)?;
    let (m, n) = (a.nrows(), a.ncols());
    if n == 0 {
        return Err(Error::invalid(
            "A",
            "a least-squares problem needs at least one unknown",
        ));
    }
    if m < n {
        // Fewer equations than unknowns: the rank is at most m < n. Report the actual rank.
        let singular_values = if m == 0 {
            Vec::new()
        } else {
            a.singular_values()
                .map_err(|_| Error::invalid("A", "singular value decomposition did not converge"))?
        };
        let sigma_max = singular_values.iter().copied().fold(0.0, f64::max);
        let rank = singular_values
            .iter()
            .filter(|&&s| s > params.rank_tolerance * sigma_max && s > 0.0)
            .count();
        return Err(Error::RankDeficient {
            rank,
            cols: n,
            ratio: 0.0,
            tolerance: params.rank_tolerance,
        });
    }
    let x = match params.method {
        LsqMethod::Qr => {
            let qr = a.qr();
            let r = qr.thin_R();
            let singular_values = r.singular_values().map_err(|_| {
                Error::invalid("A", "singular value decomposition did not converge")
            })?;
            let (singular_values, condition) = check_singular_values(singular_values, n, params)?;
            let rhs = MatRef::from_column_major_slice(b, m, 1);
            let x = qr.solve_lstsq(rhs);
            (
                x.col(0).iter().copied().collect::<Vec<_>>(),
                singular_values,
                condition,
            )
        }
        LsqMethod::NormalCholesky => {
            let ata: Mat<f64> = a.transpose() * a;
            let eigenvalues = ata.self_adjoint_eigenvalues(Side::Lower).map_err(|_| {
                Error::invalid("A", "eigenvalue decomposition of A'A did not converge")
            })?;
            // sigma_i(A) = sqrt(lambda_i(A'A)); round-off can make tiny eigenvalues negative.
            let singular_values = eigenvalues.iter().map(|&l| l.max(0.0).sqrt()).collect();
            let (singular_values, condition) = check_singular_values(singular_values, n, params)?;
            let rhs = MatRef::from_column_major_slice(b, m, 1);
            let atb: Mat<f64> = a.transpose() * rhs;
            let llt = ata.llt(Side::Lower).map_err(|_| Error::RankDeficient {
                rank: n.saturating_sub(1),
                cols: n,
                ratio: 0.0,
                tolerance: params.rank_tolerance,
            })?;
            let x = faer::linalg::solvers::Solve::solve(&llt, &atb);
            (
                x.col(0).iter().copied().collect::<Vec<_>>(),
                singular_values,
                condition,
            )
        }
    };
    let (x, singular_values, condition) = x;
    let mut sum_sq = 0.0;
    for (i, &bi) in b.iter().enumerate() {
        let mut ri = -bi;
        for (j, &xj) in x.iter().enumerate() {
            ri += a[(i, j)] * xj;
        }
        sum_sq += ri * ri;
    }
    Ok(LsqSolution {
        x,
        residual_rms: (sum_sq / m as f64).sqrt(),
        condition,
        singular_values,
    })
}
