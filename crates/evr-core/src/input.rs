//! The control input `u(t)` (embodied units of acceleration) as a piecewise-linear track,
//! and its exact double integral `∬_{t0}^{t} u` — the inner integrals of (3.9)-(3.11).
//!
//! A commanded input is held between commands (zero-order hold: a segment with equal end
//! values); a sampled continuous signal is linear between samples; an emulated
//! acceleration that decays inside a hold (a leaky integrator's efference copy) is a
//! segment with different end values. Each segment is integrated analytically, so the
//! inner integrals carry no discretization error; only the outer integral is discretized
//! (one row per `Phi_W` sample), as the dissertation does (3.4.2).

use crate::error::{Error, Result};

/// One segment: `u` goes linearly from `u0` at `t0_s` to `u1` at `t1_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Start (s).
    pub t0_s: f64,
    /// End (s), `> t0_s`.
    pub t1_s: f64,
    /// Value at the start (embodied units).
    pub u0: f64,
    /// Value at the end (embodied units).
    pub u1: f64,
}

impl Segment {
    /// `u` from `u0` at `t0_s` to `u1` at `t1_s`.
    pub fn new(t0_s: f64, t1_s: f64, u0: f64, u1: f64) -> Self {
        Self { t0_s, t1_s, u0, u1 }
    }
}

/// Contiguous segments of one input channel, oldest first.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InputTrack {
    segments: Vec<Segment>,
}

impl InputTrack {
    /// An empty track.
    pub fn new() -> Self {
        Self::default()
    }

    /// A zero-order-hold track: `u[k]` holds over `[t_s[k], t_s[k+1])`, the last value
    /// until `t_end_s`.
    ///
    /// # Errors
    /// On length mismatch, non-finite values or non-increasing stamps.
    pub fn zero_order_hold(t_s: &[f64], u: &[f64], t_end_s: f64) -> Result<Self> {
        if t_s.len() != u.len() {
            return Err(Error::invalid("t_s/u", "need one stamp per input sample"));
        }
        let mut tr = Self::new();
        for k in 0..t_s.len() {
            let t1 = if k + 1 < t_s.len() {
                t_s[k + 1]
            } else {
                t_end_s
            };
            tr.push(Segment {
                t0_s: t_s[k],
                t1_s: t1,
                u0: u[k],
                u1: u[k],
            })?;
        }
        Ok(tr)
    }

    /// A linearly interpolated track through samples `(t_s[k], u[k])`.
    ///
    /// # Errors
    /// On length mismatch, non-finite values or non-increasing stamps.
    pub fn linear(t_s: &[f64], u: &[f64]) -> Result<Self> {
        if t_s.len() != u.len() {
            return Err(Error::invalid("t_s/u", "need one stamp per input sample"));
        }
        let mut tr = Self::new();
        for k in 1..t_s.len() {
            tr.push(Segment {
                t0_s: t_s[k - 1],
                t1_s: t_s[k],
                u0: u[k - 1],
                u1: u[k],
            })?;
        }
        Ok(tr)
    }

    /// Appends a segment; it must start where the last one ended (within 1 ns).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a gap, overlap, empty or non-finite segment.
    pub fn push(&mut self, s: Segment) -> Result<()> {
        if ![s.t0_s, s.t1_s, s.u0, s.u1].iter().all(|v| v.is_finite()) {
            return Err(Error::invalid("segment", "must be finite"));
        }
        if s.t1_s <= s.t0_s {
            return Err(Error::invalid(
                "segment",
                format!("must have t1 > t0, got [{}, {}]", s.t0_s, s.t1_s),
            ));
        }
        if let Some(last) = self.segments.last()
            && (s.t0_s - last.t1_s).abs() > 1e-9
        {
            return Err(Error::invalid(
                "segment",
                format!(
                    "must start where the track ends ({} s), got {} s",
                    last.t1_s, s.t0_s
                ),
            ));
        }
        self.segments.push(s);
        Ok(())
    }

    /// The segments.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// First covered time (s), if any.
    pub fn start_s(&self) -> Option<f64> {
        self.segments.first().map(|s| s.t0_s)
    }

    /// Last covered time (s), if any.
    pub fn end_s(&self) -> Option<f64> {
        self.segments.last().map(|s| s.t1_s)
    }

    /// Drops segments that end at or before `t_s` (keeps the one containing it).
    pub fn drop_before(&mut self, t_s: f64) {
        let n = self.segments.iter().take_while(|s| s.t1_s <= t_s).count();
        self.segments.drain(..n);
    }

    /// Clears the track (keeps the allocation).
    pub fn clear(&mut self) {
        self.segments.clear();
    }

    /// The value at `t_s` (right-continuous at segment joins).
    pub fn value(&self, t_s: f64) -> Option<f64> {
        let s = self
            .segments
            .iter()
            .find(|s| t_s >= s.t0_s && t_s < s.t1_s)
            .or_else(|| self.segments.last().filter(|s| t_s == s.t1_s))?;
        let f = (t_s - s.t0_s) / (s.t1_s - s.t0_s);
        Some(s.u0 + f * (s.u1 - s.u0))
    }

    /// Writes `∫_{t0}^{t} u` and `∬_{t0}^{t} u` (the double integral of (3.10)) at the
    /// increasing times `t_s` (all `>= t0_s`) into `first` and `second`. Exact for the
    /// piecewise-linear track. Allocates nothing.
    ///
    /// # Errors
    /// [`Error::OutsideInput`] when `t0_s` or a time is not covered by the track,
    /// [`Error::InvalidArgument`] on decreasing times or length mismatch.
    pub fn integrals_into(
        &self,
        t0_s: f64,
        t_s: &[f64],
        first: &mut [f64],
        second: &mut [f64],
    ) -> Result<()> {
        if first.len() != t_s.len() || second.len() != t_s.len() {
            return Err(Error::invalid("first/second", "need one slot per time"));
        }
        let (Some(start), Some(end)) = (self.start_s(), self.end_s()) else {
            return Err(Error::OutsideInput {
                t_s: t0_s,
                start_s: f64::NAN,
                end_s: f64::NAN,
            });
        };
        let tol = 1e-9;
        let outside = |t: f64| Error::OutsideInput {
            t_s: t,
            start_s: start,
            end_s: end,
        };
        if t0_s < start - tol || t0_s > end + tol {
            return Err(outside(t0_s));
        }
        // Integrate from t0 over segments, stopping at each requested time.
        let mut k = 0; // next requested time
        let (mut f1, mut f2) = (0.0, 0.0); // integrals at time `cur`
        let mut cur = t0_s;
        while k < t_s.len() && t_s[k] <= cur + tol {
            if t_s[k] < t0_s - tol {
                return Err(Error::invalid("t_s", "times must be >= t0_s"));
            }
            first[k] = 0.0;
            second[k] = 0.0;
            k += 1;
        }
        for s in &self.segments {
            if k == t_s.len() {
                break;
            }
            if s.t1_s <= cur {
                continue;
            }
            let slope = (s.u1 - s.u0) / (s.t1_s - s.t0_s);
            let val = |t: f64| s.u0 + slope * (t - s.t0_s);
            // Advance from `cur` to `to` inside this segment: u(cur + h) = a + slope h.
            let advance = |f1: f64, f2: f64, from: f64, to: f64| {
                let h = to - from;
                let a = val(from);
                let nf1 = f1 + a * h + 0.5 * slope * h * h;
                let nf2 = f2 + f1 * h + 0.5 * a * h * h + slope * h * h * h / 6.0;
                (nf1, nf2)
            };
            while k < t_s.len() && t_s[k] <= s.t1_s {
                if k > 0 && t_s[k] < t_s[k - 1] {
                    return Err(Error::invalid("t_s", "times must not decrease"));
                }
                let (a1, a2) = advance(f1, f2, cur, t_s[k]);
                first[k] = a1;
                second[k] = a2;
                k += 1;
            }
            let (a1, a2) = advance(f1, f2, cur, s.t1_s);
            f1 = a1;
            f2 = a2;
            cur = s.t1_s;
        }
        if k < t_s.len() {
            // Allow a time within tolerance of the end.
            while k < t_s.len() && t_s[k] <= end + tol {
                first[k] = f1;
                second[k] = f2;
                k += 1;
            }
            if k < t_s.len() {
                return Err(outside(t_s[k]));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn double_integral_of_a_held_constant_is_a_parabola() {
        let tr = InputTrack::zero_order_hold(&[0.0, 1.0], &[2.0, 2.0], 3.0).unwrap();
        let t = [0.5, 1.0, 2.5, 3.0];
        let (mut a, mut b) = ([0.0; 4], [0.0; 4]);
        tr.integrals_into(0.5, &t, &mut a, &mut b).unwrap();
        for (k, &ti) in t.iter().enumerate() {
            let h = ti - 0.5;
            assert!((a[k] - 2.0 * h).abs() < 1e-12);
            assert!((b[k] - h * h).abs() < 1e-12);
        }
    }

    #[test]
    fn linear_track_integrates_a_ramp_exactly() {
        // u = t on [0, 2]: ∬_0^t = t^3/6.
        let ts: Vec<f64> = (0..=20).map(|k| k as f64 * 0.1).collect();
        let tr = InputTrack::linear(&ts, &ts).unwrap();
        let q = [0.33, 1.0, 1.77, 2.0];
        let (mut a, mut b) = ([0.0; 4], [0.0; 4]);
        tr.integrals_into(0.0, &q, &mut a, &mut b).unwrap();
        for (k, &t) in q.iter().enumerate() {
            assert!((a[k] - t * t / 2.0).abs() < 1e-12);
            assert!((b[k] - t * t * t / 6.0).abs() < 1e-12);
        }
    }

    #[test]
    fn outside_the_track_is_an_error() {
        let tr = InputTrack::zero_order_hold(&[0.0], &[1.0], 1.0).unwrap();
        let (mut a, mut b) = ([0.0; 1], [0.0; 1]);
        assert!(matches!(
            tr.integrals_into(0.0, &[2.0], &mut a, &mut b),
            Err(Error::OutsideInput { .. })
        ));
    }
}
