//! Small dense symmetric systems (at most [`MAX_COLS`] unknowns) on fixed-size arrays, so
//! the per-iteration Gauss–Newton solve allocates nothing.

use nalgebra::DMatrix;

use crate::warp::MAX_WARP_PARAMS;

/// Largest number of unknowns: warp parameters plus gain and bias.
pub(crate) const MAX_COLS: usize = MAX_WARP_PARAMS + 2;

/// A row-major `MAX_COLS x MAX_COLS` matrix of which the leading `n x n` block is used.
pub(crate) type Sym = [f64; MAX_COLS * MAX_COLS];

/// The Cholesky factor `L` (`H = L L^T`) of a symmetric positive definite `n x n` block.
#[derive(Clone, Debug)]
pub(crate) struct Cholesky {
    l: Sym,
    n: usize,
}

impl Cholesky {
    /// Factors the leading `n x n` block of `h` (only its lower triangle is read).
    /// `None` unless every pivot exceeds `1e-12` times its diagonal entry (numerically
    /// positive definite).
    pub(crate) fn factor(h: &Sym, n: usize) -> Option<Self> {
        let mut l = [0.0; MAX_COLS * MAX_COLS];
        for j in 0..n {
            let mut d = h[j * MAX_COLS + j];
            for k in 0..j {
                d -= l[j * MAX_COLS + k] * l[j * MAX_COLS + k];
            }
            let diag = h[j * MAX_COLS + j];
            if !(d > 1e-12 * diag.abs() && d.is_finite()) {
                return None;
            }
            let ljj = d.sqrt();
            l[j * MAX_COLS + j] = ljj;
            for i in j + 1..n {
                let mut s = h[i * MAX_COLS + j];
                for k in 0..j {
                    s -= l[i * MAX_COLS + k] * l[j * MAX_COLS + k];
                }
                l[i * MAX_COLS + j] = s / ljj;
            }
        }
        Some(Self { l, n })
    }

    /// Solves `H x = b` for the first `n` entries.
    pub(crate) fn solve(&self, b: &[f64; MAX_COLS]) -> [f64; MAX_COLS] {
        let (l, n) = (&self.l, self.n);
        let mut y = [0.0; MAX_COLS];
        for i in 0..n {
            let mut s = b[i];
            for k in 0..i {
                s -= l[i * MAX_COLS + k] * y[k];
            }
            y[i] = s / l[i * MAX_COLS + i];
        }
        let mut x = [0.0; MAX_COLS];
        for i in (0..n).rev() {
            let mut s = y[i];
            for k in i + 1..n {
                s -= l[k * MAX_COLS + i] * x[k];
            }
            x[i] = s / l[i * MAX_COLS + i];
        }
        x
    }
}

/// Conditioning of a Gauss–Newton Hessian that does not depend on the units of the
/// parameters: the ratio `lambda_min / lambda_max` of the Jacobi-scaled matrix
/// `D^-1/2 H D^-1/2` (`D = diag(H)`), in `[0, 1]`; 0 when a diagonal entry is not positive.
pub(crate) fn scaled_eigen_ratio(h: &Sym, n: usize) -> f64 {
    let mut d = [0.0f64; MAX_COLS];
    for (i, di) in d.iter_mut().enumerate().take(n) {
        *di = h[i * MAX_COLS + i];
    }
    if d[..n.min(MAX_COLS)]
        .iter()
        .any(|&v| !(v > 0.0 && v.is_finite()))
    {
        return 0.0;
    }
    let entry = |i: usize, j: usize| h[i.max(j) * MAX_COLS + i.min(j)] / (d[i] * d[j]).sqrt();
    let ratio = |min: f64, max: f64| if max > 0.0 { (min / max).max(0.0) } else { 0.0 };
    // Fixed-size matrices for the sizes the solver uses (no allocation: a template reset
    // inside tracking allocates nothing); the same eigenvalue algorithm as the dynamic one.
    macro_rules! fixed {
        ($($n:literal),*) => {
            match n {
                $($n => {
                    let eig = nalgebra::SMatrix::<f64, $n, $n>::from_fn(entry).symmetric_eigenvalues();
                    return ratio(eig.min(), eig.max());
                })*
                _ => {}
            }
        };
    }
    fixed!(2, 3, 4, 5, 6, 8, 10);
    let eig = DMatrix::from_fn(n, n, entry).symmetric_eigenvalues();
    ratio(eig.min(), eig.max())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_a_spd_system() {
        let n = 3;
        let mut h = [0.0; MAX_COLS * MAX_COLS];
        let a = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        for i in 0..3 {
            for j in 0..3 {
                h[i * MAX_COLS + j] = a[i][j];
            }
        }
        let mut b = [0.0; MAX_COLS];
        b[..3].copy_from_slice(&[1.0, 2.0, 3.0]);
        let x = Cholesky::factor(&h, n).unwrap().solve(&b);
        for i in 0..3 {
            let r: f64 = (0..3).map(|j| a[i][j] * x[j]).sum::<f64>() - b[i];
            assert!(r.abs() < 1e-12, "row {i} residual {r}");
        }
    }

    #[test]
    fn cholesky_rejects_a_singular_matrix() {
        let mut h = [0.0; MAX_COLS * MAX_COLS];
        h[0] = 1.0;
        h[1] = 1.0;
        h[MAX_COLS] = 1.0;
        h[MAX_COLS + 1] = 1.0;
        assert!(Cholesky::factor(&h, 2).is_none());
    }

    #[test]
    fn eigen_ratio_is_scale_free() {
        let mut h = [0.0; MAX_COLS * MAX_COLS];
        h[0] = 1e6;
        h[MAX_COLS + 1] = 1e-3;
        assert!((scaled_eigen_ratio(&h, 2) - 1.0).abs() < 1e-12);
        h[1] = 0.5 * (1e6f64 * 1e-3).sqrt();
        h[MAX_COLS] = h[1];
        // Scaled matrix [[1, 0.5], [0.5, 1]]: eigenvalues 0.5, 1.5.
        assert!((scaled_eigen_ratio(&h, 2) - 1.0 / 3.0).abs() < 1e-12);
    }
}
