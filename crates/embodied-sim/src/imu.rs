//! An IMU model: gyro and accelerometer sampled from a [`Trajectory`]'s exact
//! derivatives, with white noise, bias random walk, separate rates and a time offset.
//!
//! Measurement model (the IMU frame is the trajectory's body frame), sample `k` of a
//! stream at rate `r`, stamped `s_k = k / r` on the robot's clock and measuring the
//! motion at `t_k = s_k - time_offset_s`:
//!
//! - gyro: `omega_body(t_k) + b_g + n_g`,
//! - accelerometer: `R(t_k)^T (a(t_k) - g) + b_a + n_a`, with `g = (0, 0, -9.81)` m/s^2 in
//!   the world (z up), so a resting IMU reads `+9.81` along its up axis,
//!
//! where `n ~ N(0, sigma^2 r)` per axis (`sigma` the noise density) and the bias walks
//! `b_{k+1} = b_k + N(0, sigma_b^2 / r)` (`sigma_b` the bias random walk density).
//!
//! Default noise figures ([`ImuNoise::consumer`]): white-noise densities from the
//! Bosch BMI055 datasheet (BST-BMI055-DS000, the IMU in the Intel RealSense D435i that
//! chapter 2 used): gyro 0.014 deg/s/sqrt(Hz) = 2.44e-4 rad/s/sqrt(Hz), accelerometer
//! 150 ug/sqrt(Hz) = 1.47e-3 m/s^2/sqrt(Hz). Datasheets give no bias random walk; the
//! defaults take the figures of the EuRoC MAV dataset's calibrated ADIS16448
//! (`imu0/sensor.yaml`: 1.9393e-5 rad/s^2/sqrt(Hz) and 3.0e-3 m/s^3/sqrt(Hz)), the values
//! VIO systems are usually run with for a MEMS IMU of this class.
//!
//! Turn-on biases, scale factors, misalignment and the lever arm are
//! [`crate::imu_errors`]' (all off by default).

use embodied_core::check::non_negative;
use hal::msg::ImuSample;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::imu_errors::{ImuErrors, TurnOnBias};
use crate::trajectory::Trajectory;
use crate::{Error, Result};

/// Standard gravity (m/s^2).
pub const STANDARD_GRAVITY_MPS2: f64 = 9.81;

/// Noise of an IMU (see the module documentation for the model and the defaults' source).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuNoise {
    /// Gyro white-noise density (rad/s/sqrt(Hz)).
    pub gyro_noise_density: f64,
    /// Gyro bias random walk (rad/s^2/sqrt(Hz)).
    pub gyro_bias_random_walk: f64,
    /// Accelerometer white-noise density (m/s^2/sqrt(Hz)).
    pub accel_noise_density: f64,
    /// Accelerometer bias random walk (m/s^3/sqrt(Hz)).
    pub accel_bias_random_walk: f64,
    /// Gyro bias at `t = 0` (rad/s).
    pub gyro_bias_initial_rps: Vector3<f64>,
    /// Accelerometer bias at `t = 0` (m/s^2).
    pub accel_bias_initial_mps2: Vector3<f64>,
}

impl ImuNoise {
    /// A noise-free, bias-free IMU.
    pub fn none() -> Self {
        Self {
            gyro_noise_density: 0.0,
            gyro_bias_random_walk: 0.0,
            accel_noise_density: 0.0,
            accel_bias_random_walk: 0.0,
            gyro_bias_initial_rps: Vector3::zeros(),
            accel_bias_initial_mps2: Vector3::zeros(),
        }
    }

    /// A consumer MEMS IMU (BMI055 noise densities, EuRoC ADIS16448 bias walks; zero
    /// initial bias).
    pub fn consumer() -> Self {
        Self {
            gyro_noise_density: 0.014_f64.to_radians(),
            gyro_bias_random_walk: 1.9393e-5,
            accel_noise_density: 150e-6 * STANDARD_GRAVITY_MPS2,
            accel_bias_random_walk: 3.0e-3,
            gyro_bias_initial_rps: Vector3::zeros(),
            accel_bias_initial_mps2: Vector3::zeros(),
        }
    }
}

impl Default for ImuNoise {
    /// [`ImuNoise::consumer`].
    fn default() -> Self {
        Self::consumer()
    }
}

/// IMU settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuParams {
    /// Gyro sample rate (Hz); the D435i's 400 Hz by default.
    pub gyro_rate_hz: f64,
    /// Accelerometer sample rate (Hz); the D435i's 250 Hz by default.
    pub accel_rate_hz: f64,
    /// Noise and bias.
    pub noise: ImuNoise,
    /// Stamps lag the motion they measure by this much (s); may be negative.
    pub time_offset_s: f64,
    /// Gravity in the world frame (m/s^2).
    pub gravity_mps2: Vector3<f64>,
    /// Turn-on biases drawn from the IMU's seed and added to the initial biases
    /// (`None`: only `noise`'s initial biases).
    pub turn_on: Option<TurnOnBias>,
    /// Scale factor, misalignment and lever arm (none by default).
    pub errors: ImuErrors,
}

impl Default for ImuParams {
    /// 400 Hz gyro, 250 Hz accelerometer, consumer noise, no offset, `g = (0, 0, -9.81)`.
    fn default() -> Self {
        Self {
            gyro_rate_hz: 400.0,
            accel_rate_hz: 250.0,
            noise: ImuNoise::consumer(),
            time_offset_s: 0.0,
            gravity_mps2: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY_MPS2),
            turn_on: None,
            errors: ImuErrors::default(),
        }
    }
}

impl ImuParams {
    /// The biases at `t = 0` of an IMU seeded with `seed`: `noise`'s initial biases plus
    /// the turn-on draw, `(gyro_rps, accel_mps2)`.
    pub fn initial_biases(&self, seed: u64) -> (Vector3<f64>, Vector3<f64>) {
        let (g, a) = self
            .turn_on
            .map_or((Vector3::zeros(), Vector3::zeros()), |t| t.draw(seed));
        (
            self.noise.gyro_bias_initial_rps + g,
            self.noise.accel_bias_initial_mps2 + a,
        )
    }
}

/// The noise-free specific force (m/s^2) of a trajectory in its body frame at `t_s`:
/// `R^T (a - g)`.
pub fn specific_force_mps2<T: Trajectory + ?Sized>(
    trajectory: &T,
    t_s: f64,
    gravity_mps2: &Vector3<f64>,
) -> Vector3<f64> {
    let r = trajectory.world_from_body(t_s).rotation;
    r.inverse_transform_vector(&(trajectory.acceleration_mps2(t_s) - gravity_mps2))
}

/// One sensor stream: its sample counter, noise generator and bias.
#[derive(Debug, Clone)]
struct Stream {
    rate_hz: f64,
    next_k: i64,
    rng: ChaCha8Rng,
    bias: Vector3<f64>,
    white_sigma: f64,
    walk_sigma: f64,
}

impl Stream {
    fn stamp_ns(&self, k: i64) -> i64 {
        (k as f64 * 1e9 / self.rate_hz).round() as i64
    }

    fn normal3(&mut self) -> Vector3<f64> {
        let mut v = Vector3::zeros();
        for c in v.iter_mut() {
            *c = StandardNormal.sample(&mut self.rng);
        }
        v
    }

    /// The next sample's stamp (ns) and value, from `truth(t_s)`.
    fn next(&mut self, offset_s: f64, truth: impl Fn(f64) -> Vector3<f64>) -> (i64, Vector3<f64>) {
        let stamp_ns = self.stamp_ns(self.next_k);
        let t_s = stamp_ns as f64 * 1e-9 - offset_s;
        let mut value = truth(t_s) + self.bias;
        if self.white_sigma > 0.0 {
            value += self.normal3() * self.white_sigma;
        }
        if self.walk_sigma > 0.0 {
            let step = self.normal3() * self.walk_sigma;
            self.bias += step;
        }
        self.next_k += 1;
        (stamp_ns, value)
    }
}

/// A simulated IMU on a trajectory. It yields separate gyro and accelerometer streams
/// ([`SimImu::next_gyro`], [`SimImu::next_accel`]) and, through hal's [`hal::Imu`],
/// combined [`ImuSample`]s at the gyro's stamps whose accelerometer value is linearly
/// interpolated between the two neighbouring accelerometer samples (what the RealSense
/// driver's `unite_imu_method: linear_interpolation` publishes).
#[derive(Debug, Clone)]
pub struct SimImu<T> {
    trajectory: T,
    params: ImuParams,
    gyro: Stream,
    accel: Stream,
    /// Accelerometer samples around the next combined stamp.
    accel_prev: Option<(i64, Vector3<f64>)>,
    accel_next: Option<(i64, Vector3<f64>)>,
    /// Combined samples are delivered up to this time (ns).
    now_ns: i64,
}

impl<T: Trajectory> SimImu<T> {
    /// An IMU riding `trajectory`, its noise drawn from `seed`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a non-positive or non-finite rate, a negative or
    /// non-finite noise figure, or a non-finite offset or gravity.
    pub fn new(trajectory: T, params: ImuParams, seed: u64) -> Result<Self> {
        for (name, r) in [
            ("gyro_rate_hz", params.gyro_rate_hz),
            ("accel_rate_hz", params.accel_rate_hz),
        ] {
            if !(r.is_finite() && r > 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("must be positive (Hz), got {r}"),
                ));
            }
        }
        let n = &params.noise;
        for (name, v) in [
            ("gyro_noise_density", n.gyro_noise_density),
            ("gyro_bias_random_walk", n.gyro_bias_random_walk),
            ("accel_noise_density", n.accel_noise_density),
            ("accel_bias_random_walk", n.accel_bias_random_walk),
        ] {
            non_negative(name, v)?;
        }
        let finite = params.time_offset_s.is_finite()
            && params.gravity_mps2.iter().all(|c| c.is_finite())
            && n.gyro_bias_initial_rps.iter().all(|c| c.is_finite())
            && n.accel_bias_initial_mps2.iter().all(|c| c.is_finite())
            && params.errors.is_finite()
            && params.turn_on.is_none_or(|t| {
                t.gyro_max_rps.is_finite()
                    && t.gyro_max_rps >= 0.0
                    && t.accel_max_mps2.is_finite()
                    && t.accel_max_mps2 >= 0.0
            });
        if !finite {
            return Err(Error::invalid(
                "time_offset_s/gravity_mps2/initial biases/errors/turn_on",
                "must be finite (turn-on bounds >= 0)",
            ));
        }
        let (gyro_bias0, accel_bias0) = params.initial_biases(seed);
        let stream = |rate_hz: f64, density: f64, walk: f64, bias: Vector3<f64>, s: u64| Stream {
            rate_hz,
            next_k: 0,
            rng: ChaCha8Rng::seed_from_u64(s),
            bias,
            white_sigma: density * rate_hz.sqrt(),
            walk_sigma: walk / rate_hz.sqrt(),
        };
        Ok(Self {
            gyro: stream(
                params.gyro_rate_hz,
                n.gyro_noise_density,
                n.gyro_bias_random_walk,
                gyro_bias0,
                seed,
            ),
            accel: stream(
                params.accel_rate_hz,
                n.accel_noise_density,
                n.accel_bias_random_walk,
                accel_bias0,
                seed ^ 0x9e37_79b9_7f4a_7c15,
            ),
            trajectory,
            params,
            accel_prev: None,
            accel_next: None,
            now_ns: 0,
        })
    }

    /// The settings.
    pub fn params(&self) -> &ImuParams {
        &self.params
    }

    /// The trajectory the IMU rides.
    pub fn trajectory(&self) -> &T {
        &self.trajectory
    }

    /// The current gyro bias (rad/s), i.e. the one of the next gyro sample.
    pub fn gyro_bias_rps(&self) -> Vector3<f64> {
        self.gyro.bias
    }

    /// The current accelerometer bias (m/s^2).
    pub fn accel_bias_mps2(&self) -> Vector3<f64> {
        self.accel.bias
    }

    /// The next gyro sample: stamp (ns) and angular velocity (rad/s, IMU frame).
    pub fn next_gyro(&mut self) -> (i64, Vector3<f64>) {
        let traj = &self.trajectory;
        let errors = self.params.errors;
        self.gyro.next(self.params.time_offset_s, |t| {
            errors.gyro(traj.angular_velocity_rps(t))
        })
    }

    /// The next accelerometer sample: stamp (ns) and specific force (m/s^2, IMU frame).
    pub fn next_accel(&mut self) -> (i64, Vector3<f64>) {
        let traj = &self.trajectory;
        let g = self.params.gravity_mps2;
        let errors = self.params.errors;
        self.accel.next(self.params.time_offset_s, |t| {
            errors.accel(traj, t, specific_force_mps2(traj, t, &g))
        })
    }

    /// Sets the time (ns) up to which [`hal::Imu::poll_imu`] delivers samples (the
    /// owning robot's clock).
    pub fn set_now_ns(&mut self, now_ns: i64) {
        self.now_ns = now_ns;
    }

    /// Appends every combined sample stamped at or before `until_ns` not yet delivered.
    pub fn samples_until(&mut self, until_ns: i64, out: &mut Vec<ImuSample>) {
        while self.gyro.stamp_ns(self.gyro.next_k) <= until_ns {
            let (stamp_ns, gyro) = self.next_gyro();
            // Bring the accelerometer pair around the stamp: prev <= stamp <= next.
            loop {
                match self.accel_next {
                    Some((t, _)) if t >= stamp_ns => break,
                    _ => {
                        self.accel_prev = self.accel_next;
                        self.accel_next = Some(self.next_accel());
                    }
                }
            }
            let accel = match (self.accel_prev, self.accel_next) {
                (Some((t0, a0)), Some((t1, a1))) if t1 > t0 => {
                    let w = (stamp_ns - t0) as f64 / (t1 - t0) as f64;
                    a0 + (a1 - a0) * w
                }
                (_, Some((_, a1))) => a1,
                _ => Vector3::zeros(),
            };
            out.push(ImuSample::si(stamp_ns, gyro, accel));
        }
    }
}

impl<T: Trajectory> hal::Imu for SimImu<T> {
    fn poll_imu(&mut self, out: &mut Vec<ImuSample>) -> hal::Result<()> {
        let now = self.now_ns;
        self.samples_until(now, out);
        Ok(())
    }
}
