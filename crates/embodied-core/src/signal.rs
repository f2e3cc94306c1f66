//! Signals in time (f64 throughout): time series with non-uniform stamps, linear
//! interpolation and resampling, cumulative integrals, the double-integral operator
//! `J{f}` of (2.6), exactly discretized first-order filters and a recursive bank of
//! exponential impulse responses (chapter 3's actuator basis, (3.23)).
//!
//! Times are `f64` seconds (`t_s`), periods `dt_s`, frequencies `_hz`. Every function
//! validates its input and returns an [`Error`] instead of panicking or producing NaN.

use crate::check::positive as check_positive;
use crate::error::check_len;
use crate::{Error, Result};

// ---------------------------------------------------------------------------------------
// Samples and validation
// ---------------------------------------------------------------------------------------

/// A value a [`TimeSeries`] can hold: a scalar or a small fixed-size vector, with the
/// vector-space operations linear interpolation and integration need.
pub trait Sample: Copy + std::fmt::Debug {
    /// The zero value.
    fn zero() -> Self;
    /// `self + other`, component-wise.
    fn plus(self, other: Self) -> Self;
    /// `s * self`, component-wise.
    fn scaled(self, s: f64) -> Self;
    /// Whether every component is finite.
    fn all_finite(&self) -> bool;

    /// `a + t (b - a)`: linear interpolation, `t` in `[0, 1]`.
    #[inline]
    fn lerp(a: Self, b: Self, t: f64) -> Self {
        a.plus(b.plus(a.scaled(-1.0)).scaled(t))
    }
}

impl Sample for f64 {
    #[inline]
    fn zero() -> Self {
        0.0
    }
    #[inline]
    fn plus(self, other: Self) -> Self {
        self + other
    }
    #[inline]
    fn scaled(self, s: f64) -> Self {
        s * self
    }
    #[inline]
    fn all_finite(&self) -> bool {
        self.is_finite()
    }
}

impl<const N: usize> Sample for [f64; N] {
    #[inline]
    fn zero() -> Self {
        [0.0; N]
    }
    #[inline]
    fn plus(self, other: Self) -> Self {
        std::array::from_fn(|i| self[i] + other[i])
    }
    #[inline]
    fn scaled(self, s: f64) -> Self {
        self.map(|v| s * v)
    }
    #[inline]
    fn all_finite(&self) -> bool {
        self.iter().all(|v| v.is_finite())
    }
}

impl<const D: usize> Sample for nalgebra::SVector<f64, D> {
    #[inline]
    fn zero() -> Self {
        Self::zeros()
    }
    #[inline]
    fn plus(self, other: Self) -> Self {
        self + other
    }
    #[inline]
    fn scaled(self, s: f64) -> Self {
        self * s
    }
    #[inline]
    fn all_finite(&self) -> bool {
        self.iter().all(|v| v.is_finite())
    }
}

/// Checks that stamps are finite and strictly increasing.
fn check_stamps(t_s: &[f64]) -> Result<()> {
    for (index, &t) in t_s.iter().enumerate() {
        if !t.is_finite() {
            return Err(Error::NonFinite { what: "t_s", index });
        }
        if index > 0 && t <= t_s[index - 1] {
            return Err(Error::NonMonotonicStamps { index, t_s: t });
        }
    }
    Ok(())
}

fn check_finite<V: Sample>(what: &'static str, values: &[V]) -> Result<()> {
    match values.iter().position(|v| !v.all_finite()) {
        Some(index) => Err(Error::NonFinite { what, index }),
        None => Ok(()),
    }
}

// ---------------------------------------------------------------------------------------
// Time series
// ---------------------------------------------------------------------------------------

/// Samples `values[k]` taken at times `t_s[k]` (seconds), non-uniformly spaced.
///
/// Invariants (checked by [`TimeSeries::new`]): at least one sample, equally many stamps
/// and values, stamps finite and strictly increasing, values finite.
///
/// `V` is `f64` for a scalar signal, or a small vector (`[f64; N]`,
/// `nalgebra::SVector<f64, D>`) for a multi-channel one such as a gyroscope.
///
/// Between samples the signal is taken as linear. **Times outside
/// `[first_t_s, last_t_s]` are an error**, never extrapolated or clamped: a caller that
/// wants clamping clamps the time first.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeSeries<V = f64> {
    t_s: Vec<f64>,
    values: Vec<V>,
}

impl<V: Sample> TimeSeries<V> {
    /// A series from stamps (seconds) and values.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if the lengths differ, [`Error::TooFewSamples`] if
    /// empty, [`Error::NonFinite`] for a NaN/infinite stamp (`what = "t_s"`) or value
    /// (`"values"`), [`Error::NonMonotonicStamps`] if a stamp is not after its predecessor.
    pub fn new(t_s: Vec<f64>, values: Vec<V>) -> Result<Self> {
        check_len(
            "time series values (one per stamp)",
            t_s.len(),
            values.len(),
        )?;
        if t_s.is_empty() {
            return Err(Error::TooFewSamples {
                what: "a time series",
                needed: 1,
                got: 0,
            });
        }
        check_stamps(&t_s)?;
        check_finite("values", &values)?;
        Ok(Self { t_s, values })
    }

    /// The stamps, seconds, strictly increasing.
    pub fn t_s(&self) -> &[f64] {
        &self.t_s
    }

    /// The values, one per stamp.
    pub fn values(&self) -> &[V] {
        &self.values
    }

    /// `(stamps, values)`.
    pub fn into_parts(self) -> (Vec<f64>, Vec<V>) {
        (self.t_s, self.values)
    }

    /// Number of samples, at least 1.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Always `false` (a series has at least one sample); for API symmetry with `len`.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// First stamp, seconds.
    pub fn first_t_s(&self) -> f64 {
        self.t_s[0]
    }

    /// Last stamp, seconds.
    pub fn last_t_s(&self) -> f64 {
        self.t_s[self.t_s.len() - 1]
    }

    fn check_in_range(&self, t_s: f64) -> Result<()> {
        let (a, b) = (self.first_t_s(), self.last_t_s());
        if t_s >= a && t_s <= b {
            Ok(())
        } else {
            Err(Error::invalid(
                "t_s",
                format!("time {t_s} s is outside the series' span [{a}, {b}] s (no extrapolation)"),
            ))
        }
    }

    /// Linear interpolation between the two samples `i`, `i + 1` around `t_s`, where `i`
    /// is the segment index (`t_s` must be in range).
    #[inline]
    fn lerp_segment(&self, i: usize, t_s: f64) -> V {
        if self.t_s.len() == 1 {
            return self.values[0];
        }
        let (t0, t1) = (self.t_s[i], self.t_s[i + 1]);
        V::lerp(self.values[i], self.values[i + 1], (t_s - t0) / (t1 - t0))
    }

    fn segment_of(&self, t_s: f64) -> usize {
        let n = self.t_s.len();
        self.t_s
            .partition_point(|&s| s <= t_s)
            .saturating_sub(1)
            .min(n.saturating_sub(2))
    }

    /// The linearly interpolated value at `t_s` (O(log N)).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] if `t_s` is outside `[first_t_s, last_t_s]` or NaN.
    pub fn interpolate(&self, t_s: f64) -> Result<V> {
        self.check_in_range(t_s)?;
        Ok(self.lerp_segment(self.segment_of(t_s), t_s))
    }

    /// [`interpolate`](Self::interpolate) at every time of `times_s` (any order) into
    /// `out`. Allocates nothing.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `out.len() != times_s.len()`;
    /// [`Error::InvalidArgument`] for the first time out of range (`out` is then
    /// partially written).
    pub fn interpolate_into(&self, times_s: &[f64], out: &mut [V]) -> Result<()> {
        check_len("interpolation output", times_s.len(), out.len())?;
        for (o, &t) in out.iter_mut().zip(times_s) {
            *o = self.interpolate(t)?;
        }
        Ok(())
    }

    /// Resamples to the uniform grid `t_k = t0_s + k / rate_hz`, `k = 0, 1, ...` while
    /// `t_k <= t1_s` (within 1e-9 of a period, so a `t1_s` on the grid is included), by
    /// linear interpolation. O(N + M).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] if `rate_hz` is not positive and finite, if
    /// `t0_s > t1_s`, if `[t0_s, t1_s]` is not inside the series' span, or if the grid
    /// would exceed 2^32 samples.
    pub fn resample_uniform(&self, rate_hz: f64, t0_s: f64, t1_s: f64) -> Result<TimeSeries<V>> {
        check_positive("rate_hz", rate_hz)?;
        self.check_in_range(t0_s)?;
        self.check_in_range(t1_s)?;
        if t0_s > t1_s {
            return Err(Error::invalid(
                "t0_s",
                format!("start {t0_s} s is after end {t1_s} s"),
            ));
        }
        let steps = ((t1_s - t0_s) * rate_hz + 1e-9).floor();
        if steps >= 4.294_967_296e9 {
            return Err(Error::invalid(
                "rate_hz",
                format!("{rate_hz} Hz over [{t0_s}, {t1_s}] s gives too many samples"),
            ));
        }
        let n = steps as usize + 1;
        let mut t_out = Vec::with_capacity(n);
        let mut v_out = Vec::with_capacity(n);
        let mut seg = self.segment_of(t0_s);
        let last_seg = self.t_s.len().saturating_sub(2);
        for k in 0..n {
            // Computed from k (not accumulated) so that the grid does not drift; the last
            // stamp may round a hair past t1_s and is pulled back onto it.
            let t = (t0_s + k as f64 / rate_hz).min(t1_s);
            while seg < last_seg && self.t_s[seg + 1] <= t {
                seg += 1;
            }
            t_out.push(t);
            v_out.push(self.lerp_segment(seg, t));
        }
        Ok(TimeSeries {
            t_s: t_out,
            values: v_out,
        })
    }

    /// The running trapezoidal integral `∫_{t_0}^{t_k} v(t) dt` on the series' own
    /// stamps (0 at the first stamp): exact for piecewise-linear signals, in particular
    /// for linear ones.
    pub fn cumulative_trapezoid(&self) -> TimeSeries<V> {
        let mut acc = V::zero();
        let mut values = Vec::with_capacity(self.values.len());
        values.push(acc);
        for k in 1..self.values.len() {
            let h = self.t_s[k] - self.t_s[k - 1];
            acc = acc.plus(self.values[k - 1].plus(self.values[k]).scaled(0.5 * h));
            values.push(acc);
        }
        TimeSeries {
            t_s: self.t_s.clone(),
            values,
        }
    }
}

// ---------------------------------------------------------------------------------------
// Integrals
// ---------------------------------------------------------------------------------------

/// The running trapezoidal integral of uniformly sampled `values` (period `dt_s`):
/// `out[0] = 0`, `out[k] = out[k-1] + dt_s (v[k-1] + v[k]) / 2`. Exact on linear
/// functions. An empty input gives an empty output.
///
/// # Errors
/// [`Error::InvalidArgument`] if `dt_s` is not positive and finite; [`Error::NonFinite`]
/// for a non-finite value.
pub fn cumulative_trapezoid(values: &[f64], dt_s: f64) -> Result<Vec<f64>> {
    let mut out = vec![0.0; values.len()];
    cumulative_trapezoid_into(values, dt_s, &mut out)?;
    Ok(out)
}

/// [`cumulative_trapezoid`] into `out` (same length as `values`). Allocates nothing.
///
/// # Errors
/// As [`cumulative_trapezoid`], plus [`Error::DimensionMismatch`] if the lengths differ.
pub fn cumulative_trapezoid_into(values: &[f64], dt_s: f64, out: &mut [f64]) -> Result<()> {
    check_positive("dt_s", dt_s)?;
    check_len("cumulative_trapezoid output", values.len(), out.len())?;
    check_finite("values", values)?;
    let mut acc = 0.0;
    for (k, o) in out.iter_mut().enumerate() {
        if k > 0 {
            acc += 0.5 * dt_s * (values[k - 1] + values[k]);
        }
        *o = acc;
    }
    Ok(())
}

/// The running trapezoidal integral over non-uniform stamps `t_s` (seconds):
/// `out[0] = 0`, `out[k] = out[k-1] + (t_k - t_{k-1}) (v[k-1] + v[k]) / 2`. Exact on
/// piecewise-linear functions.
///
/// # Errors
/// [`Error::DimensionMismatch`], [`Error::NonFinite`] or [`Error::NonMonotonicStamps`]
/// as for [`TimeSeries::new`] (empty input gives an empty output).
pub fn cumulative_trapezoid_stamped(t_s: &[f64], values: &[f64]) -> Result<Vec<f64>> {
    check_len("values (one per stamp)", t_s.len(), values.len())?;
    check_stamps(t_s)?;
    check_finite("values", values)?;
    let mut out = Vec::with_capacity(values.len());
    let mut acc = 0.0;
    for k in 0..values.len() {
        if k > 0 {
            acc += 0.5 * (t_s[k] - t_s[k - 1]) * (values[k - 1] + values[k]);
        }
        out.push(acc);
    }
    Ok(out)
}

/// Quadrature weights on four samples at offsets `OFFSET + 0..4` (in steps, relative to
/// the left end of the interval `[t_i, t_i + h]`), exact for cubics: `F` weights give
/// `∫ f / h`, `J` weights give `∫ (t_{i+1} - s) f(s) ds / h^2`. Derived by moment
/// matching (solving the Vandermonde system for the moments `1/(k+1)` and
/// `1/((k+1)(k+2))`, k = 0..3) in exact rational arithmetic.
struct Weights4 {
    offset: isize,
    f: [f64; 4],
    j: [f64; 4],
}

/// First interval: samples i, i+1, i+2, i+3.
const W_FIRST: Weights4 = Weights4 {
    offset: 0,
    f: [3.0 / 8.0, 19.0 / 24.0, -5.0 / 24.0, 1.0 / 24.0],
    j: [97.0 / 360.0, 19.0 / 60.0, -13.0 / 120.0, 1.0 / 45.0],
};
/// Interior intervals: samples i-1, i, i+1, i+2 (centred).
const W_CENTRED: Weights4 = Weights4 {
    offset: -1,
    f: [-1.0 / 24.0, 13.0 / 24.0, 13.0 / 24.0, -1.0 / 24.0],
    j: [-1.0 / 45.0, 43.0 / 120.0, 11.0 / 60.0, -7.0 / 360.0],
};
/// Last interval: samples i-2, i-1, i, i+1.
const W_LAST: Weights4 = Weights4 {
    offset: -2,
    f: [1.0 / 24.0, -5.0 / 24.0, 19.0 / 24.0, 3.0 / 8.0],
    j: [7.0 / 360.0, -1.0 / 10.0, 19.0 / 40.0, 19.0 / 180.0],
};

/// The double integral `J{f}(t) = ∫_0^t ∫_0^λ f(λ2) dλ2 dλ` of (2.6), for `f` sampled on
/// a uniform grid `t_k = k h` (the integration origin `t = 0` is the first sample),
/// returned at every grid point (`J[0] = 0`).
///
/// Scheme: with `F(t) = ∫_0^t f`,
/// `J(t_{i+1}) = J(t_i) + h F(t_i) + ∫_{t_i}^{t_{i+1}} (t_{i+1} - s) f(s) ds` and
/// `F(t_{i+1}) = F(t_i) + ∫_{t_i}^{t_{i+1}} f(s) ds`, where both per-interval integrals
/// use interpolatory weights on four samples around the interval (centred in the
/// interior, one-sided on the first and last intervals). The result is **exact for
/// polynomials of degree <= 3** (up to rounding) when there are at least 4 samples; with
/// 3 samples it is exact to degree 2 and with 2 samples to degree 1 (the weights of the
/// interpolating quadratic/line). Global error is O(h^4) for smooth `f`.
///
/// # Errors
/// [`Error::InvalidArgument`] if `h_s` is not positive and finite,
/// [`Error::NonFinite`] for a non-finite sample. An empty input gives an empty output.
pub fn double_integral(f: &[f64], h_s: f64) -> Result<Vec<f64>> {
    let mut out = vec![0.0; f.len()];
    double_integral_into(f, h_s, &mut out)?;
    Ok(out)
}

/// [`double_integral`] into `out` (same length as `f`). Allocates nothing.
///
/// # Errors
/// As [`double_integral`], plus [`Error::DimensionMismatch`] if the lengths differ.
pub fn double_integral_into(f: &[f64], h_s: f64, out: &mut [f64]) -> Result<()> {
    check_positive("h_s", h_s)?;
    check_len("double_integral output", f.len(), out.len())?;
    check_finite("f", f)?;
    let n = f.len();
    if n == 0 {
        return Ok(());
    }
    out[0] = 0.0;
    let (h, h2) = (h_s, h_s * h_s);
    let (mut j, mut big_f) = (0.0, 0.0);
    for i in 0..n - 1 {
        // Per-interval integrals, normalized by h and h^2 respectively.
        let (int_f, int_j) = match n {
            2 => (0.5 * (f[0] + f[1]), f[0] / 3.0 + f[1] / 6.0),
            3 if i == 0 => (
                5.0 / 12.0 * f[0] + 2.0 / 3.0 * f[1] - f[2] / 12.0,
                7.0 / 24.0 * f[0] + 0.25 * f[1] - f[2] / 24.0,
            ),
            3 => (
                -f[0] / 12.0 + 2.0 / 3.0 * f[1] + 5.0 / 12.0 * f[2],
                -f[0] / 24.0 + 5.0 / 12.0 * f[1] + 0.125 * f[2],
            ),
            _ => {
                let w = if i == 0 {
                    &W_FIRST
                } else if i + 2 == n {
                    &W_LAST
                } else {
                    &W_CENTRED
                };
                let start = (i as isize + w.offset) as usize;
                let s = &f[start..start + 4];
                (
                    w.f[0] * s[0] + w.f[1] * s[1] + w.f[2] * s[2] + w.f[3] * s[3],
                    w.j[0] * s[0] + w.j[1] * s[1] + w.j[2] * s[2] + w.j[3] * s[3],
                )
            }
        };
        j += h * big_f + h2 * int_j;
        big_f += h * int_f;
        out[i + 1] = j;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// First-order filters
// ---------------------------------------------------------------------------------------

/// First-order low-pass `y' = wc (u - y)`, `wc = 2 pi cutoff_hz`, discretized exactly
/// under a zero-order hold of the input (input constant over each period `dt_s`):
///
/// `y[k+1] = a y[k] + (1 - a) u[k]`, `a = exp(-wc dt_s)`.
///
/// Sample `k` is time `t = k dt_s` for both input and output: [`step`](Self::step)
/// takes `u[k]` and returns `y[k] = y(k dt_s)`, which depends on `u[0..k]` only (the
/// exact ZOH system has no direct feedthrough), then advances the state to `y[k+1]`.
/// From rest, a unit step gives `y[k] = 1 - exp(-wc k dt_s)` exactly.
#[derive(Clone, Debug, PartialEq)]
pub struct LowPass {
    cutoff_hz: f64,
    dt_s: f64,
    a: f64,
    y: f64,
}

impl LowPass {
    /// A low-pass at rest (`y = 0`).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] if `cutoff_hz` or `dt_s` is not positive and finite.
    pub fn new(cutoff_hz: f64, dt_s: f64) -> Result<Self> {
        check_positive("cutoff_hz", cutoff_hz)?;
        check_positive("dt_s", dt_s)?;
        let wc = 2.0 * std::f64::consts::PI * cutoff_hz;
        Ok(Self {
            cutoff_hz,
            dt_s,
            a: (-wc * dt_s).exp(),
            y: 0.0,
        })
    }

    /// The cutoff, Hz.
    pub fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }

    /// The sample period, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The discrete pole `a = exp(-2 pi cutoff_hz dt_s)`.
    pub fn pole(&self) -> f64 {
        self.a
    }

    /// The current output `y[k]` (the state).
    pub fn state(&self) -> f64 {
        self.y
    }

    /// Back to rest, `y = 0`.
    pub fn reset(&mut self) {
        self.y = 0.0;
    }

    /// Sets the state to `y0` (e.g. the first sample, to start without a transient).
    pub fn reset_to(&mut self, y0: f64) {
        self.y = y0;
    }

    /// Takes `u[k]`, returns `y[k]`, advances to `y[k+1] = a y[k] + (1 - a) u[k]`.
    #[inline]
    pub fn step(&mut self, u: f64) -> f64 {
        let y = self.y;
        self.y = self.a * y + (1.0 - self.a) * u;
        y
    }
}

/// First-order high-pass, defined as the input minus the [`LowPass`] of the same cutoff:
/// `y_hp(t) = u(t) - y_lp(t)`, i.e. `s / (s + wc)`, with the low-pass discretized
/// exactly under a zero-order hold.
///
/// Sample `k` is time `k dt_s`: [`step`](Self::step) takes `u[k]` and returns
/// `y_hp[k] = u[k] - y_lp[k]` (the value right after the held input switched to `u[k]`).
/// From rest, a unit step gives `y_hp[k] = exp(-wc k dt_s)` exactly.
#[derive(Clone, Debug, PartialEq)]
pub struct HighPass {
    low: LowPass,
}

impl HighPass {
    /// A high-pass at rest.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] if `cutoff_hz` or `dt_s` is not positive and finite.
    pub fn new(cutoff_hz: f64, dt_s: f64) -> Result<Self> {
        Ok(Self {
            low: LowPass::new(cutoff_hz, dt_s)?,
        })
    }

    /// The cutoff, Hz.
    pub fn cutoff_hz(&self) -> f64 {
        self.low.cutoff_hz
    }

    /// The sample period, s.
    pub fn dt_s(&self) -> f64 {
        self.low.dt_s
    }

    /// The internal low-pass state.
    pub fn low_pass_state(&self) -> f64 {
        self.low.y
    }

    /// Back to rest (low-pass state 0).
    pub fn reset(&mut self) {
        self.low.reset();
    }

    /// Sets the internal low-pass state, e.g. to the first input so that a constant
    /// input gives zero output from the start.
    pub fn reset_to(&mut self, low_pass_state: f64) {
        self.low.reset_to(low_pass_state);
    }

    /// Takes `u[k]`, returns `y_hp[k] = u[k] - y_lp[k]`, advances the low-pass.
    #[inline]
    pub fn step(&mut self, u: f64) -> f64 {
        u - self.low.step(u)
    }
}

/// The slice methods of a filter with `step(&mut self, u: f64) -> f64`.
macro_rules! filter_slices {
    ($($filter:ty),*) => {$(
        impl $filter {
            /// Filters a slice from the current state: `y[k]` for each `u[k]`.
            pub fn filter(&mut self, u: &[f64]) -> Vec<f64> {
                u.iter().map(|&v| self.step(v)).collect()
            }

            /// [`filter`](Self::filter) into `y`. Allocates nothing.
            ///
            /// # Errors
            /// [`Error::DimensionMismatch`] if `y.len() != u.len()` (the state is untouched).
            pub fn filter_into(&mut self, u: &[f64], y: &mut [f64]) -> Result<()> {
                check_len("filter output", u.len(), y.len())?;
                for (o, &v) in y.iter_mut().zip(u) {
                    *o = self.step(v);
                }
                Ok(())
            }
        }
    )*};
}

filter_slices!(LowPass, HighPass);

// ---------------------------------------------------------------------------------------
// Bank of exponential impulse responses
// ---------------------------------------------------------------------------------------

/// Convolution of one input with a bank of first-order impulse responses
/// `g_i(t) = (1/tau_i) exp(-t/tau_i)` (unit DC gain), the basis of chapter 3's actuator
/// model (3.23), in O(N M) time for N samples and M time constants.
///
/// The input `u` is sampled on the uniform grid `t_k = k dt_s` and **linearly interpolated
/// between samples (first-order hold)**; the output is the exact convolution
/// `y_i(t_k) = ∫_0^{t_k} g_i(t_k - s) u(s) ds` of that piecewise-linear input (zero before
/// `t_0`, so `y_i(t_0) = 0`), computed by the exact recursion
///
/// `y[k+1] = a y[k] + b0 u[k] + b1 u[k+1]`, with `x = dt_s / tau`, `a = exp(-x)`,
/// `b1 = 1 - (1 - a) / x`, `b0 = (1 - a) - b1` (so `b0 + b1 = 1 - a`: unit DC gain).
///
/// A unit step gives `1 - exp(-t/tau)` and a ramp `u = t` gives
/// `t - tau (1 - exp(-t/tau))`, both exactly. The responses are not truncated; the
/// response of `g_i` truncated at `T` (as in (3.23)) is exactly
/// `y_i(t) - exp(-T/tau_i) y_i(t - T)` (with `y_i = 0` before `t_0`), left to the caller.
#[derive(Clone, Debug, PartialEq)]
pub struct ExponentialBank {
    taus_s: Vec<f64>,
    dt_s: f64,
    /// `[a, b0, b1]` per time constant.
    coeffs: Vec<[f64; 3]>,
}

/// `b1 = 1 - (1 - e^{-x}) / x`, accurate for small `x` too.
fn foh_b1(x: f64) -> f64 {
    if x < 1e-4 {
        // Taylor series: x/2 - x^2/6 + x^3/24 - x^4/120.
        x * (0.5 - x * (1.0 / 6.0 - x * (1.0 / 24.0 - x / 120.0)))
    } else {
        1.0 + (-x).exp_m1() / x
    }
}

impl ExponentialBank {
    /// A bank with the time constants `taus_s` (seconds) on the grid of period `dt_s`.
    ///
    /// # Errors
    /// [`Error::TooFewSamples`] if `taus_s` is empty; [`Error::InvalidArgument`] if
    /// `dt_s` or any time constant is not positive and finite.
    pub fn new(taus_s: &[f64], dt_s: f64) -> Result<Self> {
        check_positive("dt_s", dt_s)?;
        if taus_s.is_empty() {
            return Err(Error::TooFewSamples {
                what: "an exponential bank (time constants)",
                needed: 1,
                got: 0,
            });
        }
        let mut coeffs = Vec::with_capacity(taus_s.len());
        for &tau in taus_s {
            check_positive("taus_s", tau)?;
            let x = dt_s / tau;
            let one_minus_a = -(-x).exp_m1();
            let b1 = foh_b1(x);
            coeffs.push([(-x).exp(), one_minus_a - b1, b1]);
        }
        Ok(Self {
            taus_s: taus_s.to_vec(),
            dt_s,
            coeffs,
        })
    }

    /// The time constants, seconds.
    pub fn taus_s(&self) -> &[f64] {
        &self.taus_s
    }

    /// The sample period, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Number of time constants M.
    pub fn len(&self) -> usize {
        self.taus_s.len()
    }

    /// Always `false` (a bank has at least one time constant).
    pub fn is_empty(&self) -> bool {
        self.taus_s.is_empty()
    }

    /// The recursion coefficients `[a, b0, b1]` of time constant `i`.
    pub fn coefficients(&self, i: usize) -> Option<[f64; 3]> {
        self.coeffs.get(i).copied()
    }

    /// All responses to `u` (N samples) as an N x M row-major matrix: entry `k * M + i`
    /// is `y_i(t_k)`. Row `k` is the regressor row of time `t_k` (the layout of a
    /// least-squares design matrix).
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite input sample.
    pub fn filter(&self, u: &[f64]) -> Result<Vec<f64>> {
        let mut out = vec![0.0; u.len() * self.len()];
        self.filter_into(u, &mut out)?;
        Ok(out)
    }

    /// [`filter`](Self::filter) into `out` of length N x M. Allocates nothing.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `out.len() != u.len() * M`; [`Error::NonFinite`]
    /// for a non-finite input sample.
    pub fn filter_into(&self, u: &[f64], out: &mut [f64]) -> Result<()> {
        let m = self.len();
        let expected = u
            .len()
            .checked_mul(m)
            .ok_or_else(|| Error::invalid("u", "samples x time constants overflows usize"))?;
        check_len(
            "exponential bank output (samples x time constants)",
            expected,
            out.len(),
        )?;
        check_finite("u", u)?;
        let Some(first) = out.get_mut(..m) else {
            return Ok(());
        };
        first.fill(0.0);
        for k in 1..u.len() {
            let (done, rest) = out.split_at_mut(k * m);
            let prev = &done[(k - 1) * m..];
            let next = &mut rest[..m];
            let (u0, u1) = (u[k - 1], u[k]);
            for ((y, &yp), &[a, b0, b1]) in next.iter_mut().zip(prev).zip(&self.coeffs) {
                *y = a * yp + b0 * u0 + b1 * u1;
            }
        }
        Ok(())
    }
}
