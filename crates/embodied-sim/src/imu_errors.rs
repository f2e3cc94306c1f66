//! What a real IMU adds beyond white noise and bias walk: a turn-on bias per axis (drawn
//! from a seed at power-up, constant afterwards but for the walk), scale-factor errors,
//! axis misalignment and the lever arm between the IMU and the camera.
//!
//! Measurement model (extends [`crate::imu`]'s): with `T = (I + diag(s)) (I + [m]x)` per
//! sensor (`s` the scale-factor errors, `m` a small rotation of the sensor axes against
//! the camera axes; first order in both),
//!
//! - gyro: `T_g omega + b_g + n_g`,
//! - accelerometer: `T_a (f_c + alpha x r + omega x (omega x r)) + b_a + n_a`, where
//!   `f_c = R^T (a - g)` is the specific force at the camera origin, `r` the IMU origin in
//!   the camera frame (`lever_arm_m`) and `alpha` the angular acceleration (body frame;
//!   central differences of the trajectory's exact rate, step 0.1 ms).
//!
//! The turn-on biases are added to [`ImuNoise`](crate::ImuNoise)'s initial biases. Each
//! axis gets a random sign and a magnitude uniform in `[max/2, max]`, so every axis
//! carries a bias of the datasheet's order (a uniform draw in `[-max, max]` leaves some
//! axes near zero, where "recovered within 20 %" says nothing).

use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::trajectory::Trajectory;

/// Turn-on bias bounds per axis (the datasheets' "zero-rate offset" / "zero-g offset").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnOnBias {
    /// Largest gyro turn-on bias per axis (rad/s).
    pub gyro_max_rps: f64,
    /// Largest accelerometer turn-on bias per axis (m/s^2).
    pub accel_max_mps2: f64,
    /// Seed of the draw (mixed with the IMU's seed, so sequences differ).
    pub seed: u64,
}

impl TurnOnBias {
    /// A consumer MEMS IMU, the Bosch BMI055 of the D435i (BST-BMI055-DS000): gyro
    /// zero-rate offset +-1 deg/s, accelerometer zero-g offset +-70 mg.
    pub fn bmi055() -> Self {
        Self {
            gyro_max_rps: 1.0_f64.to_radians(),
            accel_max_mps2: 0.070 * crate::imu::STANDARD_GRAVITY_MPS2,
            seed: 0,
        }
    }

    /// A factory-calibrated tactical-grade MEMS IMU of the class of EuRoC's ADIS16448,
    /// at the scale of issue 29's EuRoC-format recordings: gyro 0.1 deg/s, accelerometer
    /// 0.05 m/s^2 per axis.
    pub fn adis16448() -> Self {
        Self {
            gyro_max_rps: 0.1_f64.to_radians(),
            accel_max_mps2: 0.05,
            seed: 0,
        }
    }

    /// The drawn `(gyro_rps, accel_mps2)` biases for an IMU seeded with `imu_seed`.
    pub fn draw(&self, imu_seed: u64) -> (Vector3<f64>, Vector3<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ imu_seed ^ 0x7a2f_0b1a_5e00_d1ce);
        let mut one = |max: f64| {
            let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
            sign * max * rng.random_range(0.5..=1.0)
        };
        let g = Vector3::new(
            one(self.gyro_max_rps),
            one(self.gyro_max_rps),
            one(self.gyro_max_rps),
        );
        let a = Vector3::new(
            one(self.accel_max_mps2),
            one(self.accel_max_mps2),
            one(self.accel_max_mps2),
        );
        (g, a)
    }
}

/// Deterministic sensor errors: scale factor, misalignment, lever arm (all zero by
/// default: the ideal IMU of chapter 2's simulation).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuErrors {
    /// Gyro scale-factor errors per axis (dimensionless, e.g. 0.01 = 1 %).
    pub gyro_scale: Vector3<f64>,
    /// Gyro axes' misalignment against the camera axes (a small rotation vector, rad).
    pub gyro_misalignment_rad: Vector3<f64>,
    /// Accelerometer scale-factor errors per axis.
    pub accel_scale: Vector3<f64>,
    /// Accelerometer axes' misalignment (rad).
    pub accel_misalignment_rad: Vector3<f64>,
    /// The IMU origin in the camera frame (m); the trajectory is the camera's.
    pub lever_arm_m: Vector3<f64>,
}

impl ImuErrors {
    /// Small consumer-grade errors: 0.5 % / -0.3 % / 0.4 % gyro and 0.3 % / 0.5 % /
    /// -0.4 % accelerometer scale, 2-3 mrad misalignment (the BMI055's datasheet gives
    /// sensitivity tolerances of +-1-2 % and cross-axis sensitivity of ~1 %; these are
    /// the residuals a factory calibration leaves) and a 2 cm lever arm (a D435i's IMU
    /// sits about that far from its left imager).
    pub fn consumer() -> Self {
        Self {
            gyro_scale: Vector3::new(0.005, -0.003, 0.004),
            gyro_misalignment_rad: Vector3::new(0.002, -0.003, 0.0025),
            accel_scale: Vector3::new(0.003, 0.005, -0.004),
            accel_misalignment_rad: Vector3::new(-0.0025, 0.002, 0.003),
            lever_arm_m: Vector3::new(-0.02, 0.005, -0.01),
        }
    }

    /// `T = (I + diag(s)) (I + [m]x)`.
    fn transform(scale: &Vector3<f64>, misalignment: &Vector3<f64>) -> Matrix3<f64> {
        Matrix3::from_diagonal(&(Vector3::repeat(1.0) + scale))
            * (Matrix3::identity() + misalignment.cross_matrix())
    }

    /// The gyro's view of a body rate.
    pub(crate) fn gyro(&self, omega: Vector3<f64>) -> Vector3<f64> {
        Self::transform(&self.gyro_scale, &self.gyro_misalignment_rad) * omega
    }

    /// The accelerometer's view of the camera's specific force `f_c` at `t_s`.
    pub(crate) fn accel<T: Trajectory + ?Sized>(
        &self,
        trajectory: &T,
        t_s: f64,
        f_c: Vector3<f64>,
    ) -> Vector3<f64> {
        let mut f = f_c;
        let r = self.lever_arm_m;
        if r != Vector3::zeros() {
            let w = trajectory.angular_velocity_rps(t_s);
            let h = 1e-4;
            let alpha = (trajectory.angular_velocity_rps(t_s + h)
                - trajectory.angular_velocity_rps(t_s - h))
                / (2.0 * h);
            f += alpha.cross(&r) + w.cross(&w.cross(&r));
        }
        Self::transform(&self.accel_scale, &self.accel_misalignment_rad) * f
    }

    /// Whether every figure is finite.
    pub(crate) fn is_finite(&self) -> bool {
        [
            self.gyro_scale,
            self.gyro_misalignment_rad,
            self.accel_scale,
            self.accel_misalignment_rad,
            self.lever_arm_m,
        ]
        .iter()
        .all(|v| v.iter().all(|c| c.is_finite()))
    }
}
