//! The actuator basis of (3.23): first-order impulse responses `e^{-t/tau_i}/tau_i`
//! (unit DC gain before truncation), time constants geometric between two bounds,
//! truncated at a fixed length, and their responses to a held (zero-order-hold) input.

use crate::error::{Error, Result};

/// The basis of (3.23).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Basis {
    /// Time constants `tau_i` (s), increasing.
    pub taus_s: Vec<f64>,
    /// Length at which each impulse response is cut (s). Cutting removes the tail
    /// `e^{-T/tau_i}` of each response's DC gain, so the gain of basis `i` is
    /// `1 - e^{-T/tau_i}` (3.4e-4 short of 1 at 0.5 s and 4 s); [`Basis::dc_gain`] uses
    /// the truncated gains.
    pub truncate_s: f64,
}

impl Basis {
    /// `count` time constants geometric from `tau_min_s` to `tau_max_s`, cut at
    /// `truncate_s` (the dissertation: 50, 0.008 s, 0.5 s, 4 s).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] unless `0 < tau_min <= tau_max`, `count >= 1` and
    /// `truncate_s > 0` (all finite); `count == 1` needs `tau_min == tau_max`.
    pub fn geometric(
        count: usize,
        tau_min_s: f64,
        tau_max_s: f64,
        truncate_s: f64,
    ) -> Result<Self> {
        let ok = tau_min_s.is_finite()
            && tau_max_s.is_finite()
            && tau_min_s > 0.0
            && tau_max_s >= tau_min_s;
        if !ok || count == 0 || (count == 1 && tau_max_s != tau_min_s) {
            return Err(Error::invalid(
                "taus",
                format!(
                    "need count >= 1 and 0 < tau_min <= tau_max, got {count} from {tau_min_s} to {tau_max_s} s"
                ),
            ));
        }
        if !(truncate_s.is_finite() && truncate_s > 0.0) {
            return Err(Error::invalid(
                "truncate_s",
                format!("must be positive, got {truncate_s}"),
            ));
        }
        let ratio = if count > 1 {
            (tau_max_s / tau_min_s).powf(1.0 / (count - 1) as f64)
        } else {
            1.0
        };
        let taus_s = (0..count)
            .map(|i| tau_min_s * ratio.powi(i as i32))
            .collect();
        Ok(Self { taus_s, truncate_s })
    }

    /// The dissertation's basis: 50 time constants from 0.008 to 0.5 s, cut at 4 s.
    pub fn dissertation() -> Self {
        // Valid constants: cannot fail.
        Self::geometric(50, 0.008, 0.5, 4.0).unwrap_or_else(|_| Self {
            taus_s: vec![0.1],
            truncate_s: 4.0,
        })
    }

    /// Number of basis functions.
    pub fn len(&self) -> usize {
        self.taus_s.len()
    }

    /// Always `false` (a basis has at least one function).
    pub fn is_empty(&self) -> bool {
        self.taus_s.is_empty()
    }

    /// DC gain `Σ c_i (1 - e^{-T/tau_i})` of the combination `c` of truncated responses.
    pub fn dc_gain(&self, c: &[f64]) -> f64 {
        self.taus_s
            .iter()
            .zip(c)
            .map(|(tau, c)| c * (1.0 - (-self.truncate_s / tau).exp()))
            .sum()
    }

    /// The impulse response `Σ c_i e^{-t/tau_i}/tau_i` (cut at `truncate_s`) at `t_s`.
    pub fn impulse(&self, c: &[f64], t_s: f64) -> f64 {
        if !(0.0..self.truncate_s).contains(&t_s) {
            return 0.0;
        }
        self.taus_s
            .iter()
            .zip(c)
            .map(|(tau, c)| c * (-t_s / tau).exp() / tau)
            .sum()
    }

    /// The step response `Σ c_i (1 - e^{-min(t, T)/tau_i})` at `t_s >= 0`.
    pub fn step(&self, c: &[f64], t_s: f64) -> f64 {
        let t = t_s.clamp(0.0, self.truncate_s);
        self.taus_s
            .iter()
            .zip(c)
            .map(|(tau, c)| c * (1.0 - (-t / tau).exp()))
            .sum()
    }

    /// Responses of every truncated basis function to the input `u` held over each step
    /// of `dt_s` (zero-order hold, as a robot applies commands): `out[i][k]` is
    /// `(f_i * u)(k dt)`, exact at the samples. `out` is resized to `len() x u.len()`.
    ///
    /// The recursion `y[k+1] = a y[k] + (1 - a) u[k]`, `a = e^{-dt/tau}`, is the exact
    /// discretization of `tau y' = u - y` under a held input; the truncated response is
    /// `y(t) - e^{-T/tau} y(t - T)` (the cut impulse is `f(t) - e^{-T/tau} f(t - T)`).
    pub fn responses_into(&self, u: &[f64], dt_s: f64, out: &mut Vec<Vec<f64>>) {
        let n = u.len();
        let lag = (self.truncate_s / dt_s).round() as usize;
        out.resize_with(self.len(), Vec::new);
        for (tau, y) in self.taus_s.iter().zip(out.iter_mut()) {
            y.clear();
            y.resize(n, 0.0);
            let a = (-dt_s / tau).exp();
            for k in 1..n {
                y[k] = a * y[k - 1] + (1.0 - a) * u[k - 1];
            }
            let tail = (-(lag as f64) * dt_s / tau).exp();
            if tail > 0.0 {
                for k in (lag..n).rev() {
                    y[k] -= tail * y[k - lag];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometric_spacing_hits_both_ends() {
        let b = Basis::dissertation();
        assert_eq!(b.len(), 50);
        assert!((b.taus_s[0] - 0.008).abs() < 1e-15 && (b.taus_s[49] - 0.5).abs() < 1e-12);
        let r = b.taus_s[1] / b.taus_s[0];
        assert!(b.taus_s.windows(2).all(|w| (w[1] / w[0] - r).abs() < 1e-12));
    }

    #[test]
    fn held_step_response_is_one_minus_exponential() {
        let b = Basis::geometric(1, 0.1, 0.1, 4.0).unwrap();
        let u = vec![1.0; 1001];
        let mut out = Vec::new();
        b.responses_into(&u, 1e-3, &mut out);
        for k in [0usize, 1, 37, 500, 1000] {
            let t = k as f64 * 1e-3;
            assert!(
                (out[0][k] - (1.0 - (-t / 0.1).exp())).abs() < 1e-12,
                "k {k}"
            );
        }
    }

    #[test]
    fn truncation_stops_the_response_after_the_cut() {
        // An impulse-like pulse at t = 0: after the cut the truncated response is zero.
        let b = Basis::geometric(1, 0.5, 0.5, 1.0).unwrap();
        let mut u = vec![0.0; 2000];
        u[0] = 1.0;
        let mut out = Vec::new();
        b.responses_into(&u, 1e-3, &mut out);
        assert!(out[0][500] > 0.0);
        assert!(out[0][1500].abs() < 1e-15 && out[0][1999].abs() < 1e-15);
        assert!((b.dc_gain(&[1.0]) - (1.0 - (-2.0f64).exp())).abs() < 1e-15);
    }
}
