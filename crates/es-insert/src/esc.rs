//! The classical extremum seeking controller of (4.4) and (4.5), for any number of
//! channels and any scalar objective.
//!
//! ```text
//! theta(t)     = theta_hat(t) + diag{b} sin(w t)                               (4.4)
//! d/dt theta_hat = -diag{k} [ g_lpf * x_demod [ g_hpf * L ] ](t)                 (4.5)
//! ```
//!
//! `g_hpf` is the first-order high-pass `s / (s + a)`, `a = 2 pi f_hpf`; the demodulation
//! multiplies channel `i` by `sin(w_i t)`; `g_lpf` is the first-order low-pass
//! `c / (s + c)`, `c = 2 pi f_lpf`; the integrator's gain is `k_i`.
//!
//! **Exact discretization at irregular ticks.** The objective is only known at the sample
//! times `t_k` (the tactile frames, 10-16 Hz with jitter). Between two samples it is taken
//! as the straight line through them (a first-order hold), and the filters, the
//! demodulation and the integrator are integrated *exactly* over that line: with
//! `L(tau) = L0 + s tau`, the high-pass output is `y(tau) = s/a + C e^{-a tau}`,
//! `C = L0 - x_hpf - s/a`, so the demodulated signal is `Im sum_j beta_j e^{lambda_j tau}`
//! (`lambda_1 = i w`, `lambda_2 = i w - a`), whose low-pass and integral have closed
//! forms. The result depends only on the piecewise-linear signal, not on the tick times:
//! sampling the same signal at 10 Hz, at 100 Hz or at jittered times gives the same
//! trajectory to rounding (tested). No Euler step, no stability limit on the tick.

use nalgebra::Complex;

use crate::{Error, Result};

/// One channel of (4.4)/(4.5): modulation amplitude `b_i` (in the parameter's unit),
/// modulation frequency (Hz) and integrator gain `k_i`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Channel {
    /// Modulation amplitude `b_i` (parameter units).
    pub amplitude: f64,
    /// Modulation (and demodulation) frequency (Hz, > 0).
    pub frequency_hz: f64,
    /// Integrator gain `k_i` (parameter units per objective unit per second).
    pub gain: f64,
}

/// Parameters of the controller (with the dissertation's as [`EscParams::dissertation`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EscParams {
    /// The channels, one per parameter.
    pub channels: Vec<Channel>,
    /// Cut-off of the first-order high-pass (Hz). Dissertation: 0.7.
    pub high_pass_hz: f64,
    /// Cut-off of the first-order low-pass (Hz). Dissertation: 1.59.
    pub low_pass_hz: f64,
}

/// The dissertation's modulation amplitudes of `[X Y Z]` (m) and `[alpha beta gamma]`
/// (rad): `[0.2 0.2 0.5]` mm and `0.675` degrees (4.4).
pub const DISSERTATION_AMPLITUDE: [f64; 6] = [
    0.2e-3,
    0.2e-3,
    0.5e-3,
    0.675 * std::f64::consts::PI / 180.0,
    0.675 * std::f64::consts::PI / 180.0,
    0.675 * std::f64::consts::PI / 180.0,
];
/// The dissertation's modulation frequencies (Hz).
pub const DISSERTATION_FREQUENCY_HZ: [f64; 6] = [0.9, 0.83, 0.7, 1.05, 1.0, 0.95];
/// The dissertation's gains `k` (4.5); the objective is in metres (4.3).
pub const DISSERTATION_GAIN: [f64; 6] = [0.7, 1.1, 0.7, 10.0, 10.0, 10.0];

impl EscParams {
    /// Chapter 4's six channels on the tip pose `[X Y Z alpha beta gamma]` (m, rad), the
    /// objective (4.3) in metres, high-pass 0.7 Hz, low-pass 1.59 Hz.
    pub fn dissertation() -> Self {
        let channels = (0..6)
            .map(|i| Channel {
                amplitude: DISSERTATION_AMPLITUDE[i],
                frequency_hz: DISSERTATION_FREQUENCY_HZ[i],
                gain: DISSERTATION_GAIN[i],
            })
            .collect();
        Self {
            channels,
            high_pass_hz: 0.7,
            low_pass_hz: 1.59,
        }
    }

    /// Checks every number.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on no channel, a non-finite value, a frequency or
    /// cut-off `<= 0`.
    pub fn validate(&self) -> Result<()> {
        if self.channels.is_empty() {
            return Err(Error::invalid("channels", "at least one channel"));
        }
        embodied_core::check::positive("high_pass_hz", self.high_pass_hz)?;
        embodied_core::check::positive("low_pass_hz", self.low_pass_hz)?;
        for (i, c) in self.channels.iter().enumerate() {
            if !(c.frequency_hz.is_finite() && c.frequency_hz > 0.0) {
                return Err(Error::invalid(
                    "frequency_hz",
                    format!(
                        "channel {i}: must be finite and > 0 Hz, got {}",
                        c.frequency_hz
                    ),
                ));
            }
            if !(c.amplitude.is_finite() && c.gain.is_finite()) {
                return Err(Error::invalid(
                    "channels",
                    format!("channel {i}: amplitude and gain must be finite, got {c:?}"),
                ));
            }
        }
        Ok(())
    }
}

/// `(e^{z h} - 1) / z`, accurate for small `|z h|`.
fn phi1(z: Complex<f64>, h: f64) -> Complex<f64> {
    let zh = z * h;
    if zh.norm() < 1e-4 {
        Complex::new(h, 0.0) * (Complex::new(1.0, 0.0) + zh / 2.0 + zh * zh / 6.0)
    } else {
        ((zh).exp() - 1.0) / z
    }
}

/// The controller's state (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Esc {
    params: EscParams,
    theta_hat: Vec<f64>,
    /// High-pass state (the low-passed objective; the output is `L - x_hpf`).
    x_hpf: f64,
    /// Low-pass states, one per channel.
    x_lpf: Vec<f64>,
    /// The last sample `(t_s, L)`, the start of the next segment; `None` before the first
    /// sample or after [`Esc::hold`].
    last: Option<(f64, f64)>,
    /// Whether the high-pass has been initialized (by the first sample).
    started: bool,
}

impl Esc {
    /// A controller with estimate `theta0` (one value per channel), filters at rest.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on invalid parameters, a `theta0` of the wrong length or
    /// with a non-finite value.
    pub fn new(params: EscParams, theta0: &[f64]) -> Result<Self> {
        params.validate()?;
        let n = params.channels.len();
        check_vector("theta0", theta0, n)?;
        Ok(Self {
            params,
            theta_hat: theta0.to_vec(),
            x_hpf: 0.0,
            x_lpf: vec![0.0; n],
            last: None,
            started: false,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &EscParams {
        &self.params
    }

    /// The estimate `theta_hat` at the last sample.
    pub fn estimate(&self) -> &[f64] {
        &self.theta_hat
    }

    /// The low-passed demodulated signal per channel (the gradient estimate up to the
    /// factor `b_i Re G_hpf(w_i) / 2`).
    pub fn gradient_signal(&self) -> &[f64] {
        &self.x_lpf
    }

    /// Replaces the estimate (a back-off, a restart from elsewhere); the filters keep
    /// their state.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on the wrong length or a non-finite value.
    pub fn set_estimate(&mut self, theta: &[f64]) -> Result<()> {
        check_vector("theta", theta, self.theta_hat.len())?;
        self.theta_hat.copy_from_slice(theta);
        Ok(())
    }

    /// The applied parameters (4.4) at `t_s` into `out`: `theta_hat + b sin(2 pi f t)`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when `out` has the wrong length or `t_s` is not finite.
    pub fn modulated_into(&self, t_s: f64, out: &mut [f64]) -> Result<()> {
        if out.len() != self.theta_hat.len() {
            return Err(Error::invalid(
                "out",
                format!("needs {} values, got {}", self.theta_hat.len(), out.len()),
            ));
        }
        if !t_s.is_finite() {
            return Err(Error::invalid("t_s", format!("must be finite, got {t_s}")));
        }
        for ((o, th), c) in out
            .iter_mut()
            .zip(&self.theta_hat)
            .zip(&self.params.channels)
        {
            *o = th + c.amplitude * (std::f64::consts::TAU * c.frequency_hz * t_s).sin();
        }
        Ok(())
    }

    /// The applied parameters (4.4) at `t_s` (allocates; see [`Esc::modulated_into`]).
    ///
    /// # Errors
    /// As [`Esc::modulated_into`].
    pub fn modulated(&self, t_s: f64) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.theta_hat.len()];
        self.modulated_into(t_s, &mut out)?;
        Ok(out)
    }

    /// Forgets the last sample: the next [`Esc::update`] starts a new segment without
    /// integrating over the gap, so the estimate holds over it (a tactile frame that did
    /// not register gives no objective to act on).
    pub fn hold(&mut self) {
        self.last = None;
    }

    /// Takes the objective `loss` sampled at `t_s` and integrates (4.5) exactly over the
    /// straight line from the last sample. The first sample (and the first after a
    /// [`Esc::hold`]) only anchors the line (the very first also starts the high-pass at
    /// `loss`, as after a long constant input, so a large constant objective gives no
    /// transient). A sample at the same time as the last one replaces it.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a non-finite value or a time before the last sample's.
    pub fn update(&mut self, t_s: f64, loss: f64) -> Result<()> {
        if !(t_s.is_finite() && loss.is_finite()) {
            return Err(Error::invalid(
                "loss",
                format!("time and objective must be finite, got t = {t_s} s, L = {loss}"),
            ));
        }
        if !self.started {
            self.x_hpf = loss;
            self.started = true;
        }
        let Some((t0, l0)) = self.last else {
            self.last = Some((t_s, loss));
            return Ok(());
        };
        let h = t_s - t0;
        if h < 0.0 {
            return Err(Error::invalid(
                "t_s",
                format!("samples must not go back in time: {t_s} s after {t0} s"),
            ));
        }
        if h == 0.0 {
            self.last = Some((t_s, loss));
            return Ok(());
        }
        self.integrate(t0, l0, h, loss);
        self.last = Some((t_s, loss));
        Ok(())
    }

    /// Exact integration over `[t0, t0 + h]` of the line from `l0` to `l1`.
    fn integrate(&mut self, t0: f64, l0: f64, h: f64, l1: f64) {
        let tau = std::f64::consts::TAU;
        let a = tau * self.params.high_pass_hz;
        let c = tau * self.params.low_pass_hz;
        let s = (l1 - l0) / h;
        // High-pass output y(tau) = s/a + C e^{-a tau}.
        let big_c = l0 - self.x_hpf - s / a;
        let e_ah = (-a * h).exp();
        self.x_hpf = l1 - s / a - big_c * e_ah;
        let e_ch = (-c * h).exp();
        // (1 - e^{-c h}) / c, accurate for small c h.
        let one_minus_over_c = phi1(Complex::new(-c, 0.0), h).re;
        for ((theta, x), ch) in self
            .theta_hat
            .iter_mut()
            .zip(self.x_lpf.iter_mut())
            .zip(&self.params.channels)
        {
            let w = tau * ch.frequency_hz;
            let rot = Complex::from_polar(1.0, w * t0);
            let terms = [
                (rot * (s / a), Complex::new(0.0, w)),
                (rot * big_c, Complex::new(-a, w)),
            ];
            let mut x_end = e_ch * *x;
            let mut x_int = *x * one_minus_over_c;
            for (beta, lambda) in terms {
                let denom = lambda + c;
                let e_lh = (lambda * h).exp();
                x_end += c * (beta * (e_lh - e_ch) / denom).im;
                x_int += c * (beta * (phi1(lambda, h) - one_minus_over_c) / denom).im;
            }
            *x = x_end;
            *theta -= ch.gain * x_int;
        }
    }
}

fn check_vector(name: &'static str, v: &[f64], n: usize) -> Result<()> {
    if v.len() != n {
        return Err(Error::invalid(
            name,
            format!("needs one value per channel ({n}), got {}", v.len()),
        ));
    }
    if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
        return Err(Error::invalid(name, format!("must be finite, got {bad}")));
    }
    Ok(())
}
