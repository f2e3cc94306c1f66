//! Each sequence's flight, drawn from its seed and scaled so its angular-velocity and
//! speed RMS match Tables 5.1/5.2.

use std::f64::consts::{PI, TAU};

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::Result;
use crate::trajectory::Sinusoid;

use super::*;

/// Random sinusoids: `count` terms with amplitudes `amp (.) U(0.5, 1)` per axis (an axis
/// with zero amplitude stays zero) at frequencies `U(f_lo, f_hi)`.
fn random_terms(
    rng: &mut ChaCha8Rng,
    count: usize,
    amp: Vector3<f64>,
    f_lo: f64,
    f_hi: f64,
) -> Vec<Sinusoid> {
    let mut out = Vec::with_capacity(3 * count);
    for _ in 0..count {
        for axis in 0..3 {
            if amp[axis] == 0.0 {
                continue;
            }
            let mut a = Vector3::zeros();
            a[axis] = amp[axis] * uniform(rng, 0.5, 1.0);
            out.push(Sinusoid {
                amplitude: a,
                freq_hz: uniform(rng, f_lo, f_hi),
                phase_rad: uniform(rng, 0.0, TAU),
            });
        }
    }
    out
}

fn random_waves(rng: &mut ChaCha8Rng, count: usize, amp: f64, f_lo: f64, f_hi: f64) -> Vec<Wave> {
    (0..count)
        .map(|_| Wave {
            amplitude: amp * uniform(rng, 0.5, 1.0),
            freq_hz: uniform(rng, f_lo, f_hi),
            phase_rad: uniform(rng, 0.0, TAU),
        })
        .collect()
}

/// The slow motion of `spec` before calibration (amplitudes in rough units).
fn slow_motion(spec: &SequenceSpec, rng: &mut ChaCha8Rng) -> SlowMotion {
    let mut m = SlowMotion {
        start_m: Vector3::new(0.0, 0.0, 1.5),
        drift_mps: Vector3::zeros(),
        position_terms: Vec::new(),
        heading_rad: uniform(rng, -PI, PI),
        yaw_rate_rps: 0.0,
        yaw_terms: random_waves(rng, 2, 0.1, 0.1, 0.4),
        pitch_rad: 0.0,
        tilt_terms: random_terms(rng, 2, Vector3::new(0.05, 0.0, 0.05), 0.2, 0.8),
    };
    let axis_term = |rng: &mut ChaCha8Rng, dir: Vector3<f64>, a: f64, f: (f64, f64)| Sinusoid {
        amplitude: dir * a,
        freq_hz: uniform(rng, f.0, f.1),
        phase_rad: uniform(rng, 0.0, TAU),
    };
    match spec.motion {
        MotionKind::UpDown | MotionKind::LeftRight | MotionKind::FrontBack => {
            // The main axis in the camera's resting frame, plus a slower wobble.
            let h = m.heading_rad;
            let fwd = Vector3::new(h.cos(), h.sin(), 0.0);
            let left = Vector3::new(-h.sin(), h.cos(), 0.0);
            let dir = match spec.motion {
                MotionKind::UpDown => Vector3::z(),
                MotionKind::LeftRight => left,
                _ => fwd,
            };
            let f = uniform(rng, 0.3, 0.4);
            m.position_terms.push(axis_term(rng, dir, 1.0, (f, f)));
            m.position_terms
                .push(axis_term(rng, dir, 0.3, (2.3 * f, 2.3 * f)));
            m.position_terms
                .extend(random_terms(rng, 1, Vector3::new(0.1, 0.1, 0.05), 0.1, 0.3));
        }
        MotionKind::Yaw => {
            m.yaw_terms = vec![
                Wave {
                    amplitude: 1.5,
                    freq_hz: uniform(rng, 0.2, 0.25),
                    phase_rad: uniform(rng, 0.0, TAU),
                },
                Wave {
                    amplitude: 0.5,
                    freq_hz: uniform(rng, 0.45, 0.6),
                    phase_rad: uniform(rng, 0.0, TAU),
                },
            ];
            m.position_terms = random_terms(rng, 2, Vector3::new(1.0, 1.0, 0.3), 0.15, 0.4);
        }
        MotionKind::CircleFollow | MotionKind::CircleFixed => {
            let follow = spec.motion == MotionKind::CircleFollow;
            let r = if follow { 1.0 } else { 1.2 };
            let omega = if follow { 1.45 } else { 1.3 };
            let f = omega / TAU;
            let phase = uniform(rng, 0.0, TAU);
            // p = c + r (cos(wt + a), sin(wt + a)): starts at c + r (cos a, sin a).
            m.position_terms.push(Sinusoid {
                amplitude: Vector3::x() * r,
                freq_hz: f,
                phase_rad: phase + 0.5 * PI,
            });
            m.position_terms.push(Sinusoid {
                amplitude: Vector3::y() * r,
                freq_hz: f,
                phase_rad: phase,
            });
            m.position_terms
                .extend(random_terms(rng, 1, Vector3::new(0.0, 0.0, 0.15), 0.2, 0.5));
            if follow {
                m.heading_rad = phase + 0.5 * PI;
                m.yaw_rate_rps = omega;
            }
        }
        MotionKind::Free => {
            m.position_terms = random_terms(rng, 3, Vector3::new(1.0, 1.0, 0.4), 0.1, 0.5);
            m.yaw_terms = random_waves(rng, 3, 0.6, 0.1, 0.5);
        }
        MotionKind::Hand => {
            m.start_m = Vector3::new(0.0, 0.0, 1.2);
            // Tilting about each axis (camera frame), 0.8-1.6 Hz, and a figure 8.
            m.tilt_terms = vec![
                axis_term(rng, Vector3::x(), 0.15, (0.8, 1.6)),
                axis_term(rng, Vector3::y(), 0.15, (0.8, 1.6)),
                axis_term(rng, Vector3::z(), 0.15, (0.8, 1.6)),
                // Hand tremor.
                axis_term(rng, Vector3::new(1.0, 0.7, 0.5), 0.003, (5.0, 8.0)),
            ];
            let f = uniform(rng, 0.25, 0.35);
            let h = m.heading_rad;
            let left = Vector3::new(-h.sin(), h.cos(), 0.0);
            m.position_terms.push(Sinusoid {
                amplitude: left * 0.5,
                freq_hz: f,
                phase_rad: 0.0,
            });
            m.position_terms.push(Sinusoid {
                amplitude: Vector3::z() * 0.25,
                freq_hz: 2.0 * f,
                phase_rad: 0.0,
            });
        }
        MotionKind::Corridor => {
            m.start_m = Vector3::new(-1.0, 0.0, 1.4);
            m.heading_rad = 0.0;
            m.drift_mps = Vector3::x();
            m.position_terms = random_terms(rng, 2, Vector3::new(0.0, 0.25, 0.2), 0.1, 0.4);
            m.yaw_terms = random_waves(rng, 2, 0.08, 0.1, 0.4);
        }
        MotionKind::Climb => {
            let slope = 30.0_f64.to_radians();
            m.start_m = Vector3::new(1.0, 0.0, 1.6);
            m.heading_rad = 0.0;
            m.pitch_rad = 0.25;
            m.drift_mps = Vector3::new(slope.cos(), 0.0, slope.sin());
            m.position_terms = random_terms(rng, 2, Vector3::new(0.0, 0.25, 0.15), 0.1, 0.4);
            m.yaw_terms = random_waves(rng, 2, 0.12, 0.1, 0.4);
        }
        MotionKind::Wander => {
            let big = spec.scene == SceneKind::Atrium;
            m.start_m = Vector3::new(0.0, 0.0, if big { 2.5 } else { 1.4 });
            let a = if big { 1.0 } else { 0.6 };
            m.position_terms = random_terms(rng, 3, Vector3::new(a, a, 0.3 * a), 0.1, 0.4);
            m.yaw_terms = random_waves(rng, 3, 0.5, 0.1, 0.4);
        }
    }
    m
}

fn flapping(rng: &mut ChaCha8Rng) -> Flapping {
    let f0 = uniform(rng, 12.0, 20.0);
    // Pitch shakes most, then roll, then yaw (camera x, z, y).
    let axis_weight = Vector3::new(1.0, 0.5, 0.8);
    let harmonics = (1..=3)
        .map(|k| {
            let kk = (k * k) as f64;
            let amp = Vector3::from_fn(|i, _| axis_weight[i] * uniform(rng, 0.6, 1.0) / kk);
            let phase = Vector3::from_fn(|_, _| uniform(rng, 0.0, TAU));
            (amp, phase)
        })
        .collect();
    Flapping {
        freq_hz: f0,
        freq_deviation_hz: uniform(rng, 0.5, 1.5),
        modulation_hz: uniform(rng, 0.2, 0.5),
        harmonics,
        scale: 0.01,
        bob_amplitude_m: 0.002,
        bob_phase_rad: uniform(rng, 0.0, TAU),
    }
}

/// The scale `s >= 0` with `g(s) = target` for `g(s)` close to `sqrt(g(0)^2 + (c s)^2)`
/// (an RMS of a fixed part and a part proportional to `s`): fixed-point iterations
/// `s <- s sqrt((target^2 - g0^2) / (g(s)^2 - g0^2))`, to a relative 1e-4.
fn solve_scale(target: f64, mut g: impl FnMut(f64) -> f64) -> f64 {
    let g0 = g(0.0);
    if target <= g0 {
        return 0.0;
    }
    let mut s = 1.0;
    for _ in 0..30 {
        let gs = g(s);
        if (gs / target - 1.0).abs() < 1e-4 {
            break;
        }
        if !(gs.is_finite() && gs > g0) {
            s *= 2.0;
            continue;
        }
        s *= ((target * target - g0 * g0) / (gs * gs - g0 * g0)).sqrt();
    }
    s
}

fn scaled_slow(base: &SlowMotion, v_scale: f64, w_scale: f64) -> SlowMotion {
    let mut m = base.clone();
    m.drift_mps *= v_scale;
    for s in &mut m.position_terms {
        s.amplitude *= v_scale;
    }
    // The yaw rate of a circle follows the tangent and is not scaled.
    for w in &mut m.yaw_terms {
        w.amplitude *= w_scale;
    }
    for s in &mut m.tilt_terms {
        s.amplitude *= w_scale;
    }
    m
}

/// The calibrated flight of `spec`, deterministic in `seed`: slow-rotation amplitudes
/// set so the slow motion's frame-based angular-velocity RMS is
/// [`SequenceSpec::target_slow_w_rms_dps`], then the flapping scale so that the whole
/// flight's is [`SequenceSpec::target_w_rms_dps`], then translation amplitudes so the
/// speed RMS is [`SequenceSpec::target_speed_rms_mps`]; all at [`CALIBRATION_FPS`] over
/// [`CALIBRATION_DURATION_S`].
///
/// # Errors
/// Only on internal inconsistencies.
pub fn flight_trajectory(spec: &SequenceSpec, seed: u64) -> Result<FlightTrajectory> {
    let mut rng = ChaCha8Rng::seed_from_u64(mix(seed ^ name_hash(spec.name)));
    let base = slow_motion(spec, &mut rng);
    let flap = spec.flapping.then(|| flapping(&mut rng));
    let (fps, dur) = (CALIBRATION_FPS, CALIBRATION_DURATION_S);
    let w_of = |m: SlowMotion, f: Option<Flapping>| -> f64 {
        FlightTrajectory::new(m, f)
            .map(|t| frame_angular_velocity_rms_dps(&t, fps, dur, 0.0))
            .unwrap_or(f64::INFINITY)
    };
    let w_scale = solve_scale(spec.target_slow_w_rms_dps, |s| {
        w_of(scaled_slow(&base, 1.0, s), None)
    });
    let slow = scaled_slow(&base, 1.0, w_scale);
    let flap = match flap {
        Some(f) => {
            let scale = solve_scale(spec.target_w_rms_dps, |s| {
                w_of(
                    slow.clone(),
                    Some(Flapping {
                        scale: s,
                        ..f.clone()
                    }),
                )
            });
            Some(Flapping { scale, ..f })
        }
        None => None,
    };
    let v_of = |m: SlowMotion| -> f64 {
        FlightTrajectory::new(m, flap.clone())
            .map(|t| speed_rms_mps(&t, fps, dur))
            .unwrap_or(f64::INFINITY)
    };
    let v_scale = solve_scale(spec.target_speed_rms_mps, |s| {
        v_of(scaled_slow(&slow, s, 1.0))
    });
    FlightTrajectory::new(scaled_slow(&slow, v_scale, 1.0), flap)
}
