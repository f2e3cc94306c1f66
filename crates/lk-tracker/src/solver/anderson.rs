//! Anderson acceleration (memory 1, type II) of the Gauss–Newton fixed-point iteration,
//! with inner products in the template Hessian's metric.

use crate::linalg::{MAX_COLS, Sym};

/// `a^T H b` over the leading `n x n` block of `h`.
fn h_dot(h: &Sym, n: usize, a: &[f64; MAX_COLS], b: &[f64; MAX_COLS]) -> f64 {
    let mut s = 0.0;
    for i in 0..n {
        let mut r = 0.0;
        for j in 0..n {
            r += h[i * MAX_COLS + j] * b[j];
        }
        s += a[i] * r;
    }
    s
}

/// Largest extrapolation [`anderson_step`] takes, in the `H` norm relative to the
/// Gauss–Newton step: a sequence contracting by `rho` per step is summed by `1 / (1 -
/// rho)`, so 10 covers `rho <= 0.9`, the slowest contraction chapter 5's blurred frames
/// show. Slower sequences are left to the plain steps.
const MAX_EXTRAPOLATION: f64 = 10.0;

/// The Anderson-accelerated increment (memory 1, type II) of the fixed-point iteration
/// `x <- x + f(x)`, `f` the Gauss–Newton step: with the previous step `f_prev` and the
/// increment `dx_prev` applied after it, `df = f - f_prev`,
/// `gamma = <df, f> / <df, df>` and the increment `f - gamma (dx_prev + df)`, inner
/// products in the template Hessian's metric (invariant to the parameters' units), when
/// the steps contract (`|f| < |f_prev|`). On a
/// linearly converging sequence (`f = rho f_prev` after the full step `dx_prev = f_prev`)
/// this is `f / (1 - rho)`: the rest of the geometric series at once (Aitken's
/// extrapolation). `None` when the steps grow,
/// the differences are degenerate or the increment would exceed [`MAX_EXTRAPOLATION`]
/// times the plain step.
pub(super) fn anderson_step(
    h: &Sym,
    n: usize,
    f: &[f64; MAX_COLS],
    f_prev: &[f64; MAX_COLS],
    dx_prev: &[f64; MAX_COLS],
) -> Option<[f64; MAX_COLS]> {
    let mut df = [0.0; MAX_COLS];
    for i in 0..n {
        df[i] = f[i] - f_prev[i];
    }
    let dfdf = h_dot(h, n, &df, &df);
    let ff = h_dot(h, n, f, f);
    // Only a contracting sequence has a limit to jump to: steps that grow (far from the
    // minimum, where the linearization is poor) are left to the plain steps.
    if !(dfdf > 1e-12 * ff && dfdf.is_finite() && ff < h_dot(h, n, f_prev, f_prev)) {
        return None;
    }
    let gamma = h_dot(h, n, &df, f) / dfdf;
    let mut out = [0.0; MAX_COLS];
    for i in 0..n {
        out[i] = f[i] - gamma * (dx_prev[i] + df[i]);
    }
    let oo = h_dot(h, n, &out, &out);
    (oo.is_finite() && oo <= MAX_EXTRAPOLATION * MAX_EXTRAPOLATION * ff).then_some(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// A metric with different scales per parameter (the extrapolation must not depend
    /// on it for a sequence along one direction).
    fn metric() -> Sym {
        let mut h = [0.0; MAX_COLS * MAX_COLS];
        for (i, d) in [4.0, 1.0, 0.25].into_iter().enumerate() {
            h[i * MAX_COLS + i] = d;
        }
        h[1] = 0.3;
        h[MAX_COLS] = 0.3;
        h
    }

    fn vec3(v: [f64; 3]) -> [f64; MAX_COLS] {
        let mut out = [0.0; MAX_COLS];
        out[..3].copy_from_slice(&v);
        out
    }

    #[test]
    fn anderson_step_sums_a_geometric_sequence() {
        // Steps f_prev, then rho f_prev after the full step f_prev: the limit is
        // f / (1 - rho) further on.
        let h = metric();
        let f_prev = vec3([0.3, -0.2, 0.5]);
        for rho in [0.2, 0.5, 0.85, -0.4] {
            let f = f_prev.map(|x| rho * x);
            let out = anderson_step(&h, 3, &f, &f_prev, &f_prev).unwrap();
            for i in 0..3 {
                let want = f[i] / (1.0 - rho);
                assert!((out[i] - want).abs() < 1e-12, "rho {rho}: {out:?}");
            }
        }
    }

    #[test]
    fn anderson_step_declines_growing_or_runaway_sequences() {
        let h = metric();
        let f_prev = vec3([0.3, -0.2, 0.5]);
        // Growing steps: no limit to jump to.
        let grow = f_prev.map(|x| 1.2 * x);
        assert!(anderson_step(&h, 3, &grow, &f_prev, &f_prev).is_none());
        // rho = 0.95 would extrapolate 20x: beyond the cap.
        let slow = f_prev.map(|x| 0.95 * x);
        assert!(anderson_step(&h, 3, &slow, &f_prev, &f_prev).is_none());
        // Equal steps: no difference to learn from.
        assert!(anderson_step(&h, 3, &f_prev, &f_prev, &f_prev).is_none());
    }
}
