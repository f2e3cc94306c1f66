//! Smooth 6-DOF trajectories with exact derivatives, and generators for the motions of
//! the dissertation's experiments.
//!
//! A [`Trajectory`] gives the body's pose `world_from_body` at time `t_s`, its velocity
//! and acceleration (world frame) and its angular velocity (body frame, what a gyro
//! measures), all in closed form. [`SinusoidTrajectory`] is a sum of sinusoids in
//! position and in a rotation vector: `p(t) = p0 + v0 t + sum a_i sin(2 pi f_i t +
//! phase_i)`, `R(t) = R0 exp(phi(t))` with `phi(t) = sum b_j sin(2 pi f_j t + phase_j)`;
//! its body angular velocity is `J_r(phi) dphi/dt` (the right Jacobian of SO(3)).
//!
//! Generators (each takes a seed):
//! - [`hand_held_fixating`]: a hand-held camera moving in front of a planar patch while
//!   turning to keep it centred (chapter 2's sequences).
//! - [`mobile_robot`]: a camera on a planar mobile base oscillating toward a target
//!   (chapter 3's open-loop 1/3 Hz excitation).
//! - [`flapping_flight`]: a camera on a flapping-wing robot, shaken by 12–20 Hz
//!   rotations with harmonics (chapter 5).

use std::f64::consts::TAU;

use embodied_core::check::{non_negative, positive as check_positive};
use embodied_core::so3;
use nalgebra::{Isometry3, Translation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::scene::camera_looking_at;
use crate::{Error, Result};

/// A rigid-body motion with exact derivatives.
pub trait Trajectory {
    /// The body's pose at `t_s` (s): `world_from_body`, metres.
    fn world_from_body(&self, t_s: f64) -> Isometry3<f64>;

    /// The body origin's velocity in the world frame (m/s).
    fn velocity_mps(&self, t_s: f64) -> Vector3<f64>;

    /// The body origin's acceleration in the world frame (m/s^2), gravity not included.
    fn acceleration_mps2(&self, t_s: f64) -> Vector3<f64>;

    /// The angular velocity in the body frame (rad/s): `R^T dR/dt = hat(omega)`.
    fn angular_velocity_rps(&self, t_s: f64) -> Vector3<f64>;

    /// The angular velocity in the world frame (rad/s): `R omega`.
    fn angular_velocity_world_rps(&self, t_s: f64) -> Vector3<f64> {
        self.world_from_body(t_s).rotation * self.angular_velocity_rps(t_s)
    }
}

/// Forwards [`Trajectory`] through the smart pointers a rig or robot may hold it by.
macro_rules! forward_trajectory {
    ($($ptr:ty),*) => {$(
        impl<T: Trajectory + ?Sized> Trajectory for $ptr {
            fn world_from_body(&self, t_s: f64) -> Isometry3<f64> {
                (**self).world_from_body(t_s)
            }
            fn velocity_mps(&self, t_s: f64) -> Vector3<f64> {
                (**self).velocity_mps(t_s)
            }
            fn acceleration_mps2(&self, t_s: f64) -> Vector3<f64> {
                (**self).acceleration_mps2(t_s)
            }
            fn angular_velocity_rps(&self, t_s: f64) -> Vector3<f64> {
                (**self).angular_velocity_rps(t_s)
            }
        }
    )*};
}

forward_trajectory!(Box<T>, &T, std::sync::Arc<T>);

/// A trajectory that starts at rest: the body holds the inner trajectory's pose at
/// `s = 0` for `rest_s`, then speeds up smoothly over `ramp_s` to the inner motion, through
/// the time warp `s(t)` with `s' = 3x^2 - 2x^3`, `x = (t - rest_s) / ramp_s` on the ramp
/// (so velocity and acceleration are continuous), `s' = 1` after it. Derivatives stay
/// exact: `v = v_in(s) s'`, `a = a_in(s) s'^2 + v_in(s) s''`, `omega = omega_in(s) s'`.
/// For recordings that begin, as VIO recordings usually do, with the sensor still
/// (standstill initialisation of IMU biases). `rest_s = ramp_s = 0` is the inner
/// trajectory itself.
#[derive(Debug, Clone, PartialEq)]
pub struct StartAtRest<T> {
    /// The motion after the rest.
    pub inner: T,
    /// Duration of the rest (s).
    pub rest_s: f64,
    /// Duration of the smooth start (s).
    pub ramp_s: f64,
}

impl<T> StartAtRest<T> {
    /// `(s, s', s'')` at `t_s`.
    fn warp(&self, t_s: f64) -> (f64, f64, f64) {
        if self.rest_s == 0.0 && self.ramp_s == 0.0 {
            return (t_s, 1.0, 0.0);
        }
        let u = t_s - self.rest_s;
        if u < 0.0 {
            return (0.0, 0.0, 0.0);
        }
        if u >= self.ramp_s {
            return (0.5 * self.ramp_s + u - self.ramp_s, 1.0, 0.0);
        }
        let r = self.ramp_s;
        let x = u / r;
        (
            r * (x * x * x - 0.5 * x * x * x * x),
            3.0 * x * x - 2.0 * x * x * x,
            (6.0 * x - 6.0 * x * x) / r,
        )
    }
}

impl<T: Trajectory> Trajectory for StartAtRest<T> {
    fn world_from_body(&self, t_s: f64) -> Isometry3<f64> {
        self.inner.world_from_body(self.warp(t_s).0)
    }
    fn velocity_mps(&self, t_s: f64) -> Vector3<f64> {
        let (s, ds, _) = self.warp(t_s);
        self.inner.velocity_mps(s) * ds
    }
    fn acceleration_mps2(&self, t_s: f64) -> Vector3<f64> {
        let (s, ds, dds) = self.warp(t_s);
        self.inner.acceleration_mps2(s) * (ds * ds) + self.inner.velocity_mps(s) * dds
    }
    fn angular_velocity_rps(&self, t_s: f64) -> Vector3<f64> {
        let (s, ds, _) = self.warp(t_s);
        self.inner.angular_velocity_rps(s) * ds
    }
}

/// One vector sinusoid `amplitude sin(2 pi freq_hz t + phase_rad)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sinusoid {
    /// Amplitude vector (m for positions, rad for rotation vectors).
    pub amplitude: Vector3<f64>,
    /// Frequency (Hz).
    pub freq_hz: f64,
    /// Phase at `t = 0` (rad).
    pub phase_rad: f64,
}

impl Sinusoid {
    /// Value, first and second time derivative at `t_s`.
    fn eval(&self, t_s: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let w = TAU * self.freq_hz;
        let (s, c) = (w * t_s + self.phase_rad).sin_cos();
        (
            self.amplitude * s,
            self.amplitude * (w * c),
            self.amplitude * (-w * w * s),
        )
    }
}

/// A sum-of-sinusoids trajectory (see the module documentation for the formulas).
#[derive(Debug, Clone, PartialEq)]
pub struct SinusoidTrajectory {
    /// `p0` and `R0`: the pose at rest.
    pub world_from_base: Isometry3<f64>,
    /// A constant drift `v0` (m/s, world frame).
    pub drift_mps: Vector3<f64>,
    /// Position terms (m, world frame).
    pub position_terms: Vec<Sinusoid>,
    /// Rotation-vector terms (rad, in the base frame `R0`).
    pub rotation_terms: Vec<Sinusoid>,
}

impl SinusoidTrajectory {
    /// A trajectory resting at `world_from_base`.
    pub fn fixed(world_from_base: Isometry3<f64>) -> Self {
        Self {
            world_from_base,
            drift_mps: Vector3::zeros(),
            position_terms: Vec::new(),
            rotation_terms: Vec::new(),
        }
    }

    /// Checks that every number is finite and every frequency non-negative.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        let pose_ok = self
            .world_from_base
            .translation
            .vector
            .iter()
            .all(|c| c.is_finite())
            && self
                .world_from_base
                .rotation
                .coords
                .iter()
                .all(|c| c.is_finite());
        if !pose_ok {
            return Err(Error::invalid("world_from_base", "pose must be finite"));
        }
        if !self.drift_mps.iter().all(|c| c.is_finite()) {
            return Err(Error::invalid("drift_mps", "must be finite"));
        }
        for (name, terms) in [
            ("position_terms", &self.position_terms),
            ("rotation_terms", &self.rotation_terms),
        ] {
            for (i, s) in terms.iter().enumerate() {
                let ok = s.amplitude.iter().all(|c| c.is_finite())
                    && s.freq_hz.is_finite()
                    && s.freq_hz >= 0.0
                    && s.phase_rad.is_finite();
                if !ok {
                    return Err(Error::invalid(
                        name,
                        format!("term {i} must be finite with a frequency >= 0 Hz"),
                    ));
                }
            }
        }
        Ok(())
    }

    fn sum(terms: &[Sinusoid], t_s: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        terms.iter().fold(
            (Vector3::zeros(), Vector3::zeros(), Vector3::zeros()),
            |(a, b, c), s| {
                let (x, dx, ddx) = s.eval(t_s);
                (a + x, b + dx, c + ddx)
            },
        )
    }
}

impl Trajectory for SinusoidTrajectory {
    fn world_from_body(&self, t_s: f64) -> Isometry3<f64> {
        let (p, _, _) = Self::sum(&self.position_terms, t_s);
        let (phi, _, _) = Self::sum(&self.rotation_terms, t_s);
        let position = self.world_from_base.translation.vector + self.drift_mps * t_s + p;
        Isometry3::from_parts(
            Translation3::from(position),
            self.world_from_base.rotation * so3::exp_quat(&phi),
        )
    }

    fn velocity_mps(&self, t_s: f64) -> Vector3<f64> {
        self.drift_mps + Self::sum(&self.position_terms, t_s).1
    }

    fn acceleration_mps2(&self, t_s: f64) -> Vector3<f64> {
        Self::sum(&self.position_terms, t_s).2
    }

    fn angular_velocity_rps(&self, t_s: f64) -> Vector3<f64> {
        let (phi, dphi, _) = Self::sum(&self.rotation_terms, t_s);
        so3::right_jacobian(&phi) * dphi
    }
}

fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

fn check_range(name: &'static str, lo: f64, hi: f64) -> Result<()> {
    if lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= hi {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            format!("need 0 < lo <= hi, got [{lo}, {hi}]"),
        ))
    }
}

/// Settings of [`hand_held_fixating`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandHeldParams {
    /// Centre of the fixated planar patch (world, m).
    pub target_m: Vector3<f64>,
    /// Direction the camera looks in at rest (world; need not be unit).
    pub view_direction: Vector3<f64>,
    /// Camera-to-target distance at rest (m).
    pub distance_m: f64,
    /// Peak amplitude of each lateral (camera x, y) position term (m).
    pub lateral_amplitude_m: f64,
    /// Peak amplitude of each position term along the optical axis (m).
    pub axial_amplitude_m: f64,
    /// Peak amplitude of each roll term about the optical axis (rad).
    pub roll_amplitude_rad: f64,
    /// Frequencies are drawn uniformly from this range (Hz).
    pub freq_range_hz: (f64, f64),
    /// Sinusoid terms per axis.
    pub terms_per_axis: usize,
}

impl Default for HandHeldParams {
    /// A patch 1 m ahead along world +x at 1 m height, +-15 cm lateral and +-20 cm
    /// axial motion at 0.2–1.0 Hz, 2 terms per axis (like the hand-held sequences of
    /// chapter 2, whose accelerations exceed the 2 m/s^2 excitation gate).
    fn default() -> Self {
        Self {
            target_m: Vector3::new(1.0, 0.0, 1.0),
            view_direction: Vector3::x(),
            distance_m: 1.0,
            lateral_amplitude_m: 0.15,
            axial_amplitude_m: 0.2,
            roll_amplitude_rad: 0.05,
            freq_range_hz: (0.2, 1.0),
            terms_per_axis: 2,
        }
    }
}

/// A hand-held camera (frame x right, y down, z forward) moving in front of a planar
/// patch while turning to keep the patch centre on its optical axis (chapter 2).
///
/// Each lateral position term `a` (camera frame) comes with the rotation term
/// `(a_y / Z, -a_x / Z, 0)` of the same frequency and phase, which keeps the patch centre
/// on the axis to first order in `a / Z` (`Z` = `distance_m`); the fixation is therefore
/// approximate, exact at rest: with the defaults (two terms per axis, so up to 30 cm
/// sideways while up to 40 cm nearer or farther) the patch centre stays within about
/// 0.1 rad of the optical axis.
///
/// # Errors
/// [`Error::InvalidArgument`] on non-finite or non-positive settings, or a view
/// direction parallel to world z.
pub fn hand_held_fixating(params: &HandHeldParams, seed: u64) -> Result<SinusoidTrajectory> {
    check_positive("distance_m", params.distance_m)?;
    check_range(
        "freq_range_hz",
        params.freq_range_hz.0,
        params.freq_range_hz.1,
    )?;
    for (name, v) in [
        ("lateral_amplitude_m", params.lateral_amplitude_m),
        ("axial_amplitude_m", params.axial_amplitude_m),
        ("roll_amplitude_rad", params.roll_amplitude_rad),
    ] {
        non_negative(name, v)?;
    }
    let dir = params.view_direction;
    let n = dir.norm();
    if !(n.is_finite() && n > 0.0) {
        return Err(Error::invalid(
            "view_direction",
            "must be finite and non-zero",
        ));
    }
    let eye = params.target_m - dir * (params.distance_m / n);
    let base = camera_looking_at(&eye, &params.target_m, &Vector3::z())?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (f_lo, f_hi) = params.freq_range_hz;
    let z = params.distance_m;
    let mut traj = SinusoidTrajectory::fixed(base);
    for axis in 0..4 {
        for _ in 0..params.terms_per_axis {
            let freq_hz = uniform(&mut rng, f_lo, f_hi);
            let phase_rad = uniform(&mut rng, 0.0, TAU);
            let scale = uniform(&mut rng, 0.5, 1.0);
            let mut a_cam = Vector3::zeros();
            match axis {
                0 => a_cam.x = scale * params.lateral_amplitude_m,
                1 => a_cam.y = scale * params.lateral_amplitude_m,
                2 => a_cam.z = scale * params.axial_amplitude_m,
                _ => {
                    traj.rotation_terms.push(Sinusoid {
                        amplitude: Vector3::new(0.0, 0.0, scale * params.roll_amplitude_rad),
                        freq_hz,
                        phase_rad,
                    });
                    continue;
                }
            }
            traj.position_terms.push(Sinusoid {
                amplitude: base.rotation * a_cam,
                freq_hz,
                phase_rad,
            });
            if axis < 2 {
                traj.rotation_terms.push(Sinusoid {
                    amplitude: Vector3::new(a_cam.y / z, -a_cam.x / z, 0.0),
                    freq_hz,
                    phase_rad,
                });
            }
        }
    }
    Ok(traj)
}

/// Settings of [`mobile_robot`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MobileRobotParams {
    /// The camera's rest position (world, m); it moves in the horizontal plane through it.
    pub start_m: Vector3<f64>,
    /// Heading at rest (rad, about world z from world x): the camera looks this way.
    pub heading_rad: f64,
    /// Amplitude of the forward-backward oscillation (m).
    pub amplitude_m: f64,
    /// Its frequency (Hz).
    pub freq_hz: f64,
    /// Amplitude of each random sideways term (m).
    pub lateral_amplitude_m: f64,
    /// Amplitude of each random yaw term (rad).
    pub yaw_amplitude_rad: f64,
    /// Random terms (sideways and yaw each), at 0.5–2 times `freq_hz`.
    pub random_terms: usize,
}

impl Default for MobileRobotParams {
    /// Chapter 3's open-loop excitation: 25 cm at 1/3 Hz toward a target along world
    /// +x, camera 0.3 m above the floor, 2 cm sideways and 0.03 rad yaw wobble.
    fn default() -> Self {
        Self {
            start_m: Vector3::new(0.0, 0.0, 0.3),
            heading_rad: 0.0,
            amplitude_m: 0.25,
            freq_hz: 1.0 / 3.0,
            lateral_amplitude_m: 0.02,
            yaw_amplitude_rad: 0.03,
            random_terms: 1,
        }
    }
}

/// A camera (x right, y down, z forward, level) on a planar mobile base: it oscillates
/// along its heading, wobbles sideways and in yaw, and stays at its start height
/// (chapter 3).
///
/// # Errors
/// [`Error::InvalidArgument`] on non-finite settings or a non-positive frequency.
pub fn mobile_robot(params: &MobileRobotParams, seed: u64) -> Result<SinusoidTrajectory> {
    check_positive("freq_hz", params.freq_hz)?;
    if !params.heading_rad.is_finite() || !params.start_m.iter().all(|c| c.is_finite()) {
        return Err(Error::invalid("start_m/heading_rad", "must be finite"));
    }
    let forward = Vector3::new(params.heading_rad.cos(), params.heading_rad.sin(), 0.0);
    let left = Vector3::new(-forward.y, forward.x, 0.0);
    let base = camera_looking_at(&params.start_m, &(params.start_m + forward), &Vector3::z())?;
    let mut traj = SinusoidTrajectory::fixed(base);
    traj.position_terms.push(Sinusoid {
        amplitude: forward * params.amplitude_m,
        freq_hz: params.freq_hz,
        phase_rad: 0.0,
    });
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..params.random_terms {
        traj.position_terms.push(Sinusoid {
            amplitude: left * params.lateral_amplitude_m * uniform(&mut rng, 0.5, 1.0),
            freq_hz: params.freq_hz * uniform(&mut rng, 0.5, 2.0),
            phase_rad: uniform(&mut rng, 0.0, TAU),
        });
        // Camera y points down, so yaw about world z is a rotation about camera -y.
        traj.rotation_terms.push(Sinusoid {
            amplitude: Vector3::new(0.0, -1.0, 0.0)
                * params.yaw_amplitude_rad
                * uniform(&mut rng, 0.5, 1.0),
            freq_hz: params.freq_hz * uniform(&mut rng, 0.5, 2.0),
            phase_rad: uniform(&mut rng, 0.0, TAU),
        });
    }
    Ok(traj)
}

/// Settings of [`flapping_flight`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlappingParams {
    /// The camera's pose at `t = 0` (x right, y down, z forward).
    pub world_from_start: Isometry3<f64>,
    /// Forward speed along the camera's optical axis at rest (m/s).
    pub forward_speed_mps: f64,
    /// The flapping frequency is drawn uniformly from this range (Hz).
    pub flap_freq_range_hz: (f64, f64),
    /// Peak rotation amplitude per axis at the fundamental (rad).
    pub rotation_amplitude_rad: f64,
    /// Harmonics (the fundamental counts as the first); harmonic `k` has amplitude
    /// `1 / k^2` of the fundamental's.
    pub harmonics: usize,
    /// Vertical bobbing amplitude at the flapping frequency (m).
    pub bob_amplitude_m: f64,
}

impl Default for FlappingParams {
    /// 12–20 Hz flapping, 1.5 degrees per axis, three harmonics, 5 mm bobbing, 1 m/s
    /// forward, camera 1 m above the ground looking along world +x.
    fn default() -> Self {
        let world_from_start = camera_looking_at(
            &Vector3::new(0.0, 0.0, 1.0),
            &Vector3::new(1.0, 0.0, 1.0),
            &Vector3::z(),
        )
        .unwrap_or_else(|_| Isometry3::identity());
        Self {
            world_from_start,
            forward_speed_mps: 1.0,
            flap_freq_range_hz: (12.0, 20.0),
            rotation_amplitude_rad: 1.5_f64.to_radians(),
            harmonics: 3,
            bob_amplitude_m: 0.005,
        }
    }
}

/// A camera on a flapping-wing robot: steady forward flight shaken by rotations at a
/// flapping frequency and its harmonics about every axis, plus vertical bobbing
/// (chapter 5's microsaccade-compensation input).
///
/// # Errors
/// [`Error::InvalidArgument`] on non-finite settings or a bad frequency range.
pub fn flapping_flight(params: &FlappingParams, seed: u64) -> Result<SinusoidTrajectory> {
    let (lo, hi) = params.flap_freq_range_hz;
    check_range("flap_freq_range_hz", lo, hi)?;
    for (name, v) in [
        ("forward_speed_mps", params.forward_speed_mps),
        ("rotation_amplitude_rad", params.rotation_amplitude_rad),
        ("bob_amplitude_m", params.bob_amplitude_m),
    ] {
        if !v.is_finite() {
            return Err(Error::invalid(name, "must be finite"));
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let f0 = uniform(&mut rng, lo, hi);
    let base = params.world_from_start;
    let mut traj = SinusoidTrajectory::fixed(base);
    traj.drift_mps = base.rotation * Vector3::z() * params.forward_speed_mps;
    traj.position_terms.push(Sinusoid {
        amplitude: Vector3::z() * params.bob_amplitude_m,
        freq_hz: f0,
        phase_rad: uniform(&mut rng, 0.0, TAU),
    });
    for k in 1..=params.harmonics {
        let kf = k as f64;
        for axis in 0..3 {
            let mut amplitude = Vector3::zeros();
            amplitude[axis] =
                params.rotation_amplitude_rad * uniform(&mut rng, 0.5, 1.0) / (kf * kf);
            traj.rotation_terms.push(Sinusoid {
                amplitude,
                freq_hz: kf * f0,
                phase_rad: uniform(&mut rng, 0.0, TAU),
            });
        }
    }
    Ok(traj)
}
