//! The flight's motion: the pilot's slow motion composed with flapping shake,
//! `R = R_slow exp(phi_flap(t))`, with exact derivatives, and the RMS figures it is
//! calibrated by.

use std::f64::consts::TAU;

use embodied_core::so3;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::scene::camera_looking_at;
use crate::trajectory::{Sinusoid, Trajectory};
use crate::{Error, Result};

/// A scalar sinusoid `amplitude sin(2 pi freq_hz t + phase_rad)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wave {
    /// Amplitude (rad for angles).
    pub amplitude: f64,
    /// Frequency (Hz).
    pub freq_hz: f64,
    /// Phase at `t = 0` (rad).
    pub phase_rad: f64,
}

impl Wave {
    fn eval(&self, t: f64) -> (f64, f64, f64) {
        let w = TAU * self.freq_hz;
        let (s, c) = (w * t + self.phase_rad).sin_cos();
        (
            self.amplitude * s,
            self.amplitude * w * c,
            -self.amplitude * w * w * s,
        )
    }
}

fn eval_vec(s: &Sinusoid, t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let w = TAU * s.freq_hz;
    let (sn, c) = (w * t + s.phase_rad).sin_cos();
    (
        s.amplitude * sn,
        s.amplitude * (w * c),
        s.amplitude * (-w * w * sn),
    )
}

fn sum_vec(terms: &[Sinusoid], t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    terms.iter().fold(
        (Vector3::zeros(), Vector3::zeros(), Vector3::zeros()),
        |(a, b, c), s| {
            let (x, dx, ddx) = eval_vec(s, t);
            (a + x, b + dx, c + ddx)
        },
    )
}

/// The pilot's slow motion: position `p(t) = start + drift t + sum position_terms`
/// (world), orientation `Rz(psi(t)) R_level Rx(pitch) exp(tau(t))` with heading
/// `psi(t) = heading + yaw_rate t + sum yaw_terms` about world z, `R_level` a level camera
/// looking along world +x, a constant pitch (positive looks up) and small body tilts
/// `tau(t) = sum tilt_terms` (camera frame).
#[derive(Debug, Clone, PartialEq)]
pub struct SlowMotion {
    /// Position at `t = 0` apart from the sinusoids (world, m).
    pub start_m: Vector3<f64>,
    /// Constant velocity (world, m/s).
    pub drift_mps: Vector3<f64>,
    /// Position sinusoids (world, m).
    pub position_terms: Vec<Sinusoid>,
    /// Heading at `t = 0` (rad about world z from world +x).
    pub heading_rad: f64,
    /// Constant yaw rate (rad/s).
    pub yaw_rate_rps: f64,
    /// Heading sinusoids (rad).
    pub yaw_terms: Vec<Wave>,
    /// Constant pitch (rad, about the camera x axis; positive looks up).
    pub pitch_rad: f64,
    /// Tilt sinusoids (camera-frame rotation vector, rad).
    pub tilt_terms: Vec<Sinusoid>,
}

/// Flapping shake: rotation vector `phi(t) = sum_k a_k (.) sin(k theta(t) + phase_k)`
/// (camera frame, per axis) with the wing-beat phase `theta(t) = 2 pi f0 t + (df / fm)
/// sin(2 pi fm t)` (instantaneous frequency `f0 + df cos(2 pi fm t)`), times `scale`; and
/// vertical bobbing `b sin(theta(t) + phase_b)` (world z).
#[derive(Debug, Clone, PartialEq)]
pub struct Flapping {
    /// Mean wing-beat frequency `f0` (Hz).
    pub freq_hz: f64,
    /// Frequency deviation `df` (Hz).
    pub freq_deviation_hz: f64,
    /// Modulation frequency `fm` (Hz).
    pub modulation_hz: f64,
    /// Per harmonic `k = 1, 2, ...`: amplitude per camera axis (rad) and phase per axis.
    pub harmonics: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// A common factor on every rotation amplitude (set by calibration).
    pub scale: f64,
    /// Bobbing amplitude (m).
    pub bob_amplitude_m: f64,
    /// Bobbing phase (rad).
    pub bob_phase_rad: f64,
}

impl Flapping {
    /// `theta, theta', theta''`.
    fn phase(&self, t: f64) -> (f64, f64, f64) {
        let wm = TAU * self.modulation_hz;
        let (s, c) = (wm * t).sin_cos();
        // Without modulation the deviation is a constant offset, not a modulation.
        let (dev, ratio) = if self.modulation_hz > 0.0 {
            (
                self.freq_deviation_hz,
                self.freq_deviation_hz / self.modulation_hz,
            )
        } else {
            (0.0, 0.0)
        };
        (
            TAU * self.freq_hz * t + ratio * s,
            TAU * (self.freq_hz + dev * c),
            -TAU * dev * wm * s,
        )
    }

    /// `phi, phi'`.
    fn rotation(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let (th, dth, _) = self.phase(t);
        let mut phi = Vector3::zeros();
        let mut dphi = Vector3::zeros();
        for (i, (amp, ph)) in self.harmonics.iter().enumerate() {
            let k = (i + 1) as f64;
            for axis in 0..3 {
                let (s, c) = (k * th + ph[axis]).sin_cos();
                phi[axis] += self.scale * amp[axis] * s;
                dphi[axis] += self.scale * amp[axis] * c * k * dth;
            }
        }
        (phi, dphi)
    }

    /// Bobbing height and its first two derivatives.
    fn bob(&self, t: f64) -> (f64, f64, f64) {
        let (th, dth, ddth) = self.phase(t);
        let (s, c) = (th + self.bob_phase_rad).sin_cos();
        let b = self.bob_amplitude_m;
        (b * s, b * c * dth, -b * s * dth * dth + b * c * ddth)
    }
}

/// A flight: [`SlowMotion`] composed with optional [`Flapping`],
/// `world_from_camera(t) = (p(t) + bob(t) z, R_slow(t) exp(phi(t)))`, with exact
/// derivatives (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct FlightTrajectory {
    /// The pilot's motion.
    pub slow: SlowMotion,
    /// The shake (None for the hand-held sequence).
    pub flapping: Option<Flapping>,
    level: UnitQuaternion<f64>,
}

impl FlightTrajectory {
    /// A flight from its two parts.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on non-finite numbers or negative frequencies.
    pub fn new(slow: SlowMotion, flapping: Option<Flapping>) -> Result<Self> {
        let finite_vec = |v: &Vector3<f64>| v.iter().all(|c| c.is_finite());
        let ok = finite_vec(&slow.start_m)
            && finite_vec(&slow.drift_mps)
            && slow.heading_rad.is_finite()
            && slow.yaw_rate_rps.is_finite()
            && slow.pitch_rad.is_finite()
            && slow
                .position_terms
                .iter()
                .chain(&slow.tilt_terms)
                .all(|s| finite_vec(&s.amplitude) && s.freq_hz.is_finite() && s.freq_hz >= 0.0)
            && slow
                .yaw_terms
                .iter()
                .all(|w| w.amplitude.is_finite() && w.freq_hz.is_finite() && w.freq_hz >= 0.0);
        if !ok {
            return Err(Error::invalid(
                "slow",
                "every number must be finite and every frequency >= 0",
            ));
        }
        if let Some(f) = &flapping {
            let ok = f.freq_hz.is_finite()
                && f.freq_hz > 0.0
                && f.freq_deviation_hz.is_finite()
                && f.freq_deviation_hz.abs() < f.freq_hz
                && f.modulation_hz.is_finite()
                && f.modulation_hz >= 0.0
                && f.scale.is_finite()
                && f.bob_amplitude_m.is_finite()
                && f.harmonics
                    .iter()
                    .all(|(a, p)| finite_vec(a) && finite_vec(p));
            if !ok {
                return Err(Error::invalid(
                    "flapping",
                    "needs finite numbers, f0 > 0 and |df| < f0",
                ));
            }
        }
        let level = camera_looking_at(&Vector3::zeros(), &Vector3::x(), &Vector3::z())?.rotation;
        Ok(Self {
            slow,
            flapping,
            level,
        })
    }

    /// The same rotations without any translation (the camera stays at its start
    /// position): the rotation-only model of (5.3)-(5.4) then holds exactly, up to the
    /// rolling shutter, which isolates the estimator's error from translation parallax.
    pub fn rotation_only(&self) -> Self {
        let mut t = self.clone();
        t.slow.start_m += sum_vec(&t.slow.position_terms, 0.0).0;
        t.slow.position_terms.clear();
        t.slow.drift_mps = Vector3::zeros();
        if let Some(f) = &mut t.flapping {
            f.bob_amplitude_m = 0.0;
        }
        t
    }

    fn heading(&self, t: f64) -> (f64, f64, f64) {
        self.slow.yaw_terms.iter().fold(
            (
                self.slow.heading_rad + self.slow.yaw_rate_rps * t,
                self.slow.yaw_rate_rps,
                0.0,
            ),
            |(a, b, c), w| {
                let (x, dx, ddx) = w.eval(t);
                (a + x, b + dx, c + ddx)
            },
        )
    }

    /// `A B` of the module's formula: heading, level camera and pitch.
    fn yaw_level_pitch(&self, psi: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), psi)
            * self.level
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), self.slow.pitch_rad)
    }
}

impl Trajectory for FlightTrajectory {
    fn world_from_body(&self, t_s: f64) -> Isometry3<f64> {
        let (p, _, _) = sum_vec(&self.slow.position_terms, t_s);
        let mut pos = self.slow.start_m + self.slow.drift_mps * t_s + p;
        let (psi, _, _) = self.heading(t_s);
        let (tau, _, _) = sum_vec(&self.slow.tilt_terms, t_s);
        let mut q = self.yaw_level_pitch(psi) * so3::exp_quat(&tau);
        if let Some(f) = &self.flapping {
            pos.z += f.bob(t_s).0;
            q *= so3::exp_quat(&f.rotation(t_s).0);
        }
        Isometry3::from_parts(Translation3::from(pos), q)
    }

    fn velocity_mps(&self, t_s: f64) -> Vector3<f64> {
        let mut v = self.slow.drift_mps + sum_vec(&self.slow.position_terms, t_s).1;
        if let Some(f) = &self.flapping {
            v.z += f.bob(t_s).1;
        }
        v
    }

    fn acceleration_mps2(&self, t_s: f64) -> Vector3<f64> {
        let mut a = sum_vec(&self.slow.position_terms, t_s).2;
        if let Some(f) = &self.flapping {
            a.z += f.bob(t_s).2;
        }
        a
    }

    fn angular_velocity_rps(&self, t_s: f64) -> Vector3<f64> {
        // R = A B C D: A = Rz(psi), B = level * pitch, C = exp(tau), D = exp(phi);
        // omega = (B C D)^T psi' z + D^T J_r(tau) tau' + J_r(phi) phi'.
        let (_, dpsi, _) = self.heading(t_s);
        let (tau, dtau, _) = sum_vec(&self.slow.tilt_terms, t_s);
        let b = self.yaw_level_pitch(0.0);
        let c = so3::exp_quat(&tau);
        let (d, w_flap) = match &self.flapping {
            Some(f) => {
                let (phi, dphi) = f.rotation(t_s);
                (so3::exp_quat(&phi), so3::right_jacobian(&phi) * dphi)
            }
            None => (UnitQuaternion::identity(), Vector3::zeros()),
        };
        let bcd = b * c * d;
        bcd.inverse_transform_vector(&(Vector3::z() * dpsi))
            + d.inverse_transform_vector(&(so3::right_jacobian(&tau) * dtau))
            + w_flap
    }
}

/// The image-based angular-velocity RMS (deg/s) of a trajectory sampled at `fps` for
/// `duration_s`: `|log(R_{i-1}^T R_i)| * fps` over consecutive samples, as computed from
/// frame orientations (the dissertation's "Image" row; harmonics above the Nyquist rate
/// alias as they do for a camera). Samples at `t_i = i / fps + offset_s`.
pub fn frame_angular_velocity_rms_dps(
    trajectory: &dyn Trajectory,
    fps: f64,
    duration_s: f64,
    offset_s: f64,
) -> f64 {
    let n = (duration_s * fps).round() as usize;
    if n < 2 {
        return 0.0;
    }
    let mut prev = trajectory.world_from_body(offset_s).rotation;
    let mut acc = 0.0;
    for i in 1..n {
        let q = trajectory
            .world_from_body(i as f64 / fps + offset_s)
            .rotation;
        let w = so3::log_quat(&(prev.inverse() * q)).norm() * fps;
        acc += w * w;
        prev = q;
    }
    (acc / (n - 1) as f64).sqrt().to_degrees()
}

/// The speed RMS (m/s) of a trajectory sampled at `fps` for `duration_s`.
pub fn speed_rms_mps(trajectory: &dyn Trajectory, fps: f64, duration_s: f64) -> f64 {
    let n = (duration_s * fps).round().max(1.0) as usize;
    let acc: f64 = (0..n)
        .map(|i| trajectory.velocity_mps(i as f64 / fps).norm_squared())
        .sum();
    (acc / n as f64).sqrt()
}
