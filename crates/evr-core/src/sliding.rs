//! A sliding-window estimator that updates as samples arrive: `Phi_W` samples and input
//! segments are pushed as they come, samples older than the window are dropped, and
//! (3.10), (3.11) or the known-scale state estimate are solved on demand over the last
//! `window_s` seconds. Buffers are reused: steady-state updates allocate nothing.

use crate::error::{Error, Result};
use crate::estimate::{
    EmbodiedState, ScaledState, Scratch, WindowParams, estimate_embodied, estimate_unbiased,
    estimate_with_scale,
};
use crate::input::{InputTrack, Segment};

/// The sliding window (see the module documentation).
#[derive(Debug, Clone)]
pub struct SlidingWindow {
    window_s: f64,
    params: WindowParams,
    t_s: Vec<f64>,
    phi: Vec<f64>,
    input: InputTrack,
    scratch: Scratch,
}

impl SlidingWindow {
    /// A window of `window_s` seconds (3 s in the touching experiment, 3.4.2).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a non-positive window.
    pub fn new(window_s: f64, params: WindowParams) -> Result<Self> {
        if !(window_s.is_finite() && window_s > 0.0) {
            return Err(Error::invalid("window_s", "must be positive (s)"));
        }
        Ok(Self {
            window_s,
            params,
            t_s: Vec::with_capacity(256),
            phi: Vec::with_capacity(256),
            input: InputTrack::new(),
            scratch: Scratch::default(),
        })
    }

    /// The window length (s).
    pub fn window_s(&self) -> f64 {
        self.window_s
    }

    /// Appends an input segment (contiguous with the previous one).
    ///
    /// # Errors
    /// As [`InputTrack::push`].
    pub fn push_input(&mut self, segment: Segment) -> Result<()> {
        self.input.push(segment)?;
        self.trim();
        Ok(())
    }

    /// Appends a `Phi_W` sample (stamps must increase).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a non-finite or non-increasing sample.
    pub fn push_phi(&mut self, t_s: f64, phi: f64) -> Result<()> {
        if !(t_s.is_finite() && phi.is_finite()) {
            return Err(Error::invalid("phi", "sample must be finite"));
        }
        if self.t_s.last().is_some_and(|&l| t_s <= l) {
            return Err(Error::invalid("t_s", "Phi_W stamps must increase"));
        }
        self.t_s.push(t_s);
        self.phi.push(phi);
        self.trim();
        Ok(())
    }

    /// Drops everything (e.g. after losing the target).
    pub fn clear(&mut self) {
        self.t_s.clear();
        self.phi.clear();
        self.input.clear();
    }

    /// Samples in the window.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether the window holds no sample.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    fn trim(&mut self) {
        let newest = match (self.t_s.last(), self.input.end_s()) {
            (Some(&a), Some(b)) => a.max(b),
            (Some(&a), None) => a,
            (None, Some(b)) => b,
            (None, None) => return,
        };
        let start = newest - self.window_s;
        let n = self.t_s.iter().take_while(|&&t| t < start).count();
        if n > 0 {
            self.t_s.drain(..n);
            self.phi.drain(..n);
        }
        // Keep the input from the first kept sample on.
        if let Some(&t0) = self.t_s.first() {
            self.input.drop_before(t0.min(start));
        } else {
            self.input.drop_before(start);
        }
    }

    /// Index range of the `Phi_W` samples inside the input's coverage (the input may
    /// lag a frame).
    fn covered(&self) -> (usize, usize) {
        let (Some(s), Some(e)) = (self.input.start_s(), self.input.end_s()) else {
            return (0, 0);
        };
        let lo = self.t_s.iter().take_while(|&&t| t < s - 1e-9).count();
        let hi = self.t_s.iter().take_while(|&&t| t <= e + 1e-9).count();
        (lo, hi.max(lo))
    }

    /// (3.11) over the window.
    ///
    /// # Errors
    /// As [`estimate_unbiased`].
    pub fn estimate_unbiased(&mut self) -> Result<ScaledState> {
        let (lo, hi) = self.covered();
        estimate_unbiased(
            &self.t_s[lo..hi],
            &self.phi[lo..hi],
            &self.input,
            &self.params,
            &mut self.scratch,
        )
    }

    /// (3.10) over the window.
    ///
    /// # Errors
    /// As [`estimate_embodied`].
    pub fn estimate_embodied(&mut self) -> Result<EmbodiedState> {
        let (lo, hi) = self.covered();
        estimate_embodied(
            &self.t_s[lo..hi],
            &self.phi[lo..hi],
            &self.input,
            &self.params,
            &mut self.scratch,
        )
    }

    /// Position and velocity in embodied units over the last `span_s` seconds of the
    /// window, given `d/b` (see [`estimate_with_scale`]).
    ///
    /// # Errors
    /// As [`estimate_with_scale`].
    pub fn estimate_with_scale(&mut self, d_over_b: f64, span_s: f64) -> Result<EmbodiedState> {
        let (lo, hi) = self.covered();
        let t = &self.t_s[lo..hi];
        let start = t.last().map_or(0.0, |&l| l - span_s);
        let lo2 = lo + t.iter().take_while(|&&x| x < start).count();
        estimate_with_scale(
            &self.t_s[lo2..hi],
            &self.phi[lo2..hi],
            &self.input,
            d_over_b,
            &mut self.scratch,
        )
    }

    /// Propagates an embodied state estimated at `state.t_end_s` to `t_s` with the input
    /// in the window (exact double integral): `(x/b, v/b)` at `t_s`.
    ///
    /// # Errors
    /// [`Error::OutsideInput`] when the input does not cover `[t_end, t_s]`.
    pub fn propagate(&self, state: &EmbodiedState, t_s: f64) -> Result<(f64, f64)> {
        let (mut f, mut s) = ([0.0], [0.0]);
        let t = t_s.max(state.t_end_s);
        self.input
            .integrals_into(state.t_end_s, &[t], &mut f, &mut s)?;
        let h = t - state.t_end_s;
        Ok((
            state.x_end_over_b + state.v_end_over_b * h + s[0],
            state.v_end_over_b + f[0],
        ))
    }
}
