//! The world of the gain-invariance experiment (chapter 2, section 2.6.2, Fig. 2.4): a
//! camera on a base that moves along its optical axis towards a square target.
//!
//! The base is a double integrator behind an actuator with a transport delay `T` and a
//! first-order lag `tau` (the command pipeline of a real base: latency and the chassis'
//! smoothing), and an unknown gain `b`:
//!
//! `u_applied = lag_tau(u(t - T))`, `c'' = b u_applied`.
//!
//! What the robot senses comes from the geometry, not from rendered images: the target's
//! `n x n` grid of points projected by a 640 x 480 pinhole camera with Gaussian pixel
//! noise, and a gyro and an accelerometer with white noise. The camera frame is the fixed
//! frame (no rotation): x right, y down (gravity), z towards the target, which sits at the
//! origin; the camera is at `z = -distance`.

use std::collections::VecDeque;

use embodied_core::camera::Pinhole;
use embodied_core::check;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::{Error, Result};

/// Image width of the camera (px).
pub const IMAGE_WIDTH_PX: f64 = 640.0;
/// Image height of the camera (px).
pub const IMAGE_HEIGHT_PX: f64 = 480.0;
/// Gravity in the camera frame (m/s^2, +y is down).
const GRAVITY_IN_CAMERA: [f64; 3] = [0.0, 9.81, 0.0];

/// The actuator between command and acceleration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Actuator {
    /// Transport delay `T` (s): the command applies this long after it is given.
    pub delay_s: f64,
    /// First-order lag `tau` (s) of the applied command.
    pub lag_s: f64,
}

/// Rates of the camera and the IMU.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensorRates {
    /// Camera frame rate (Hz).
    pub fps: f64,
    /// Accelerometer rate (Hz).
    pub accel_hz: f64,
    /// Gyro rate (Hz).
    pub gyro_hz: f64,
}

/// White noise of each sensor sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensorNoise {
    /// Accelerometer noise per sample and axis (m/s^2).
    pub accel_noise_mps2: f64,
    /// Gyro noise per sample and axis (rad/s).
    pub gyro_noise_rps: f64,
    /// Pixel noise of each projected target point and coordinate (px).
    pub pixel_noise_px: f64,
}

/// The square target and the camera that sees it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TargetView {
    /// The target's points: an `n x n` grid over the square, corners included (at
    /// least 2).
    #[serde(rename = "target_grid")]
    pub grid: usize,
    /// Focal length (px) of the 640 x 480 pinhole camera.
    pub focal_px: f64,
    /// Side of the square target (m).
    #[serde(rename = "target_side_m")]
    pub side_m: f64,
}

/// Parameters of [`InvarianceWorld`]. The JSON form is flat (the names the experiment's
/// `results.json` has always used).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InvarianceWorldParams {
    /// Delay and lag of the actuator.
    #[serde(flatten)]
    pub actuator: Actuator,
    /// Physics step (s).
    pub sim_dt_s: f64,
    /// Sensor rates.
    #[serde(flatten)]
    pub rates: SensorRates,
    /// Sensor noise.
    #[serde(flatten)]
    pub noise: SensorNoise,
    /// Target and camera.
    #[serde(flatten)]
    pub view: TargetView,
}

impl Default for InvarianceWorldParams {
    /// Ours, not the dissertation's (section 2.6.2 gives no plant): a 0.2 s delay and a
    /// 0.15 s lag, enough to leave the PD loop tuned for `b = 1` with little phase margin
    /// at `b = 2`; the D435i-like rates of chapter 2 (90 fps camera, 250 Hz accelerometer,
    /// 400 Hz gyro); modest noise; a 0.5 m target of 5 x 5 points seen at 600 px focal
    /// length.
    fn default() -> Self {
        Self {
            actuator: Actuator {
                delay_s: 0.2,
                lag_s: 0.15,
            },
            sim_dt_s: 1e-3,
            rates: SensorRates {
                fps: 90.0,
                accel_hz: 250.0,
                gyro_hz: 400.0,
            },
            noise: SensorNoise {
                accel_noise_mps2: 0.05,
                gyro_noise_rps: 0.005,
                pixel_noise_px: 0.2,
            },
            view: TargetView {
                grid: 5,
                focal_px: 600.0,
                side_m: 0.5,
            },
        }
    }
}

impl InvarianceWorldParams {
    fn check(&self) -> Result<()> {
        let positive = [
            ("sim_dt_s", self.sim_dt_s),
            ("lag_s", self.actuator.lag_s),
            ("fps", self.rates.fps),
            ("accel_hz", self.rates.accel_hz),
            ("gyro_hz", self.rates.gyro_hz),
            ("focal_px", self.view.focal_px),
            ("target_side_m", self.view.side_m),
        ];
        for (name, v) in positive {
            check::positive(name, v)?;
        }
        let non_negative = [
            ("delay_s", self.actuator.delay_s),
            ("accel_noise_mps2", self.noise.accel_noise_mps2),
            ("gyro_noise_rps", self.noise.gyro_noise_rps),
            ("pixel_noise_px", self.noise.pixel_noise_px),
        ];
        for (name, v) in non_negative {
            check::non_negative(name, v)?;
        }
        Ok(())
    }
}

/// Zero-mean Gaussian noise of standard deviation `.0`, by the Box–Muller transform (kept
/// rather than `rand_distr::Normal`, whose ziggurat draws other numbers from the same seed
/// and so would change every published run).
#[derive(Debug, Clone, Copy)]
struct Gaussian(f64);

impl Gaussian {
    fn sample(self, rng: &mut ChaCha8Rng) -> f64 {
        let u1: f64 = rng.random::<f64>().max(1e-300);
        let u2: f64 = rng.random::<f64>();
        self.0 * (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// The base, its actuator, the target and the sensors, stepped at `sim_dt_s`; every
/// noise sample comes from one seeded generator, in the order the methods are called.
#[derive(Debug, Clone)]
pub struct InvarianceWorld {
    params: InvarianceWorldParams,
    camera: Pinhole,
    rng: ChaCha8Rng,
    gain: f64,
    /// The target's points in its plane (m).
    points: Vec<[f64; 2]>,
    /// Commands `(t, u)` not yet superseded at the delayed time.
    commands: VecDeque<(f64, f64)>,
    lag_a: f64,
    u_applied: f64,
    /// Camera position and velocity along the optical axis (the target at 0).
    cz: f64,
    vz: f64,
    step: i64,
    next_gyro: i64,
    next_accel: i64,
    next_frame: i64,
}

impl InvarianceWorld {
    /// A world with actuator gain `gain_b` and the camera `start_distance_m` from the
    /// target, at rest, at `t = 0` with a zero command.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for non-positive rates, steps, lengths or a grid of
    /// fewer than 2 x 2 points, a non-finite gain or a start distance not positive.
    pub fn new(
        params: InvarianceWorldParams,
        gain_b: f64,
        start_distance_m: f64,
        seed: u64,
    ) -> Result<Self> {
        params.check()?;
        if params.view.grid < 2 {
            return Err(Error::invalid(
                "target_grid",
                format!("needs at least 2 x 2 points, got {}", params.view.grid),
            ));
        }
        if !gain_b.is_finite() {
            return Err(Error::invalid(
                "gain_b",
                format!("must be finite, got {gain_b}"),
            ));
        }
        check::positive("start_distance_m", start_distance_m)?;
        let f = params.view.focal_px;
        let camera = Pinhole::new(
            f,
            f,
            (IMAGE_WIDTH_PX - 1.0) / 2.0,
            (IMAGE_HEIGHT_PX - 1.0) / 2.0,
        )?;
        let m = params.view.grid;
        let half = 0.5 * params.view.side_m;
        let points = (0..m * m)
            .map(|i| {
                let (r, c) = ((i / m) as f64, (i % m) as f64);
                let step = params.view.side_m / (m - 1) as f64;
                [-half + c * step, -half + r * step]
            })
            .collect();
        let lag_a = (-params.sim_dt_s / params.actuator.lag_s).exp();
        Ok(Self {
            camera,
            rng: ChaCha8Rng::seed_from_u64(seed),
            gain: gain_b,
            points,
            commands: VecDeque::from([(0.0, 0.0)]),
            lag_a,
            u_applied: 0.0,
            cz: -start_distance_m,
            vz: 0.0,
            step: 0,
            next_gyro: 0,
            next_accel: 0,
            next_frame: 1,
            params,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &InvarianceWorldParams {
        &self.params
    }

    /// The camera's intrinsics.
    pub fn camera(&self) -> &Pinhole {
        &self.camera
    }

    /// Time of the latest physics step (s).
    pub fn t_s(&self) -> f64 {
        self.step as f64 * self.params.sim_dt_s
    }

    /// Distance from the camera to the target plane (m).
    pub fn distance_m(&self) -> f64 {
        -self.cz
    }

    /// The command the motors apply now, after delay and lag (what an efference copy
    /// reports, so that `X'' = b u` holds as Corollary 2.5.1 assumes).
    pub fn applied_command(&self) -> f64 {
        self.u_applied
    }

    /// Gives the actuator the command `u` (effort units) from time `t_s` on; commands
    /// arrive in time order.
    pub fn command(&mut self, t_s: f64, u: f64) {
        self.commands.push_back((t_s, u));
    }

    /// Advances the physics by one step and returns the camera's acceleration (m/s^2).
    pub fn step(&mut self) -> f64 {
        self.step += 1;
        let t_delayed = self.t_s() - self.params.actuator.delay_s;
        while self.commands.len() > 1 && self.commands[1].0 <= t_delayed {
            self.commands.pop_front();
        }
        let u_delayed = match self.commands.front() {
            Some(&(t, u)) if t <= t_delayed => u,
            _ => 0.0,
        };
        self.u_applied = self.lag_a * self.u_applied + (1.0 - self.lag_a) * u_delayed;
        let acc = self.gain * self.u_applied;
        self.vz += acc * self.params.sim_dt_s;
        self.cz += self.vz * self.params.sim_dt_s;
        acc
    }

    /// The next gyro sample due by the latest step, `(t_s, rad/s)` in the camera frame
    /// (the camera does not rotate: noise only); `None` when none is due.
    pub fn next_gyro(&mut self) -> Option<(f64, [f64; 3])> {
        let t = self.next_gyro as f64 / self.params.rates.gyro_hz;
        if t > self.t_s() {
            return None;
        }
        self.next_gyro += 1;
        let noise = Gaussian(self.params.noise.gyro_noise_rps);
        Some((t, [0.0; 3].map(|_: f64| noise.sample(&mut self.rng))))
    }

    /// The next accelerometer sample due by the latest step, `(t_s, m/s^2)`: the specific
    /// force `c'' - g` in the camera frame for the acceleration `acc_mps2` along the
    /// optical axis; `None` when none is due.
    pub fn next_accel(&mut self, acc_mps2: f64) -> Option<(f64, [f64; 3])> {
        let t = self.next_accel as f64 / self.params.rates.accel_hz;
        if t > self.t_s() {
            return None;
        }
        self.next_accel += 1;
        let noise = Gaussian(self.params.noise.accel_noise_mps2);
        let g = GRAVITY_IN_CAMERA;
        Some((
            t,
            [
                -g[0] + noise.sample(&mut self.rng),
                -g[1] + noise.sample(&mut self.rng),
                acc_mps2 - g[2] + noise.sample(&mut self.rng),
            ],
        ))
    }

    /// The time of the next camera frame when one is due by the latest step.
    pub fn next_frame(&mut self) -> Option<f64> {
        let t = self.next_frame as f64 / self.params.rates.fps;
        if t > self.t_s() + 1e-12 {
            return None;
        }
        self.next_frame += 1;
        Some(t)
    }

    /// The target's points projected into the image with pixel noise (px), into `out`
    /// (cleared first; no allocation once it has the capacity).
    pub fn project_target_into(&mut self, out: &mut Vec<[f64; 2]>) {
        out.clear();
        let noise = Gaussian(self.params.noise.pixel_noise_px);
        let f = self.params.view.focal_px;
        let (cx, cy) = (self.camera.cx(), self.camera.cy());
        let z = -self.cz;
        for c in &self.points {
            let u = f * c[0] / z + cx + noise.sample(&mut self.rng);
            let v = f * c[1] / z + cy + noise.sample(&mut self.rng);
            out.push([u, v]);
        }
    }

    /// Whether every point of `pixels` lies inside the image.
    pub fn in_image(pixels: &[[f64; 2]]) -> bool {
        pixels.iter().all(|c| {
            c[0] >= 0.0
                && c[1] >= 0.0
                && c[0] <= IMAGE_WIDTH_PX - 1.0
                && c[1] <= IMAGE_HEIGHT_PX - 1.0
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noiseless() -> InvarianceWorldParams {
        InvarianceWorldParams {
            noise: SensorNoise {
                accel_noise_mps2: 0.0,
                gyro_noise_rps: 0.0,
                pixel_noise_px: 0.0,
            },
            ..InvarianceWorldParams::default()
        }
    }

    #[test]
    fn a_held_command_reaches_the_analytic_step_response_of_delay_and_lag() {
        // u = 1 from t = 0: nothing moves before T, then u_applied = 1 - exp(-(t - T) /
        // tau) (discretized exactly by the step's lag factor), the acceleration b times
        // that.
        let p = noiseless();
        let (delay, lag) = (p.actuator.delay_s, p.actuator.lag_s);
        let mut w = InvarianceWorld::new(p, 2.0, 3.0, 1).unwrap();
        w.command(0.0, 1.0);
        let mut acc = 0.0;
        for _ in 0..1000 {
            acc = w.step();
            let t = w.t_s();
            if t < delay - 1e-9 {
                assert_eq!(acc, 0.0, "moved at {t} s before the delay");
            }
        }
        let expected = 2.0 * (1.0 - (-(1.0 - delay) / lag).exp());
        // The discrete lag starts one step late at most: within one step's change.
        assert!(
            (acc - expected).abs() < 2.0 * 1e-3 / lag,
            "{acc} vs {expected}"
        );
        assert!(w.distance_m() < 3.0);
    }

    #[test]
    fn the_noiseless_target_projects_to_the_pinhole_image_of_its_corners() {
        // At 3 m a 0.5 m square seen at f = 600 px spans 100 px, centred on (cx, cy).
        let mut w = InvarianceWorld::new(noiseless(), 1.0, 3.0, 1).unwrap();
        let mut px = Vec::new();
        w.project_target_into(&mut px);
        assert_eq!(px.len(), 25);
        let (cx, cy) = (w.camera().cx(), w.camera().cy());
        assert!((px[0][0] - (cx - 50.0)).abs() < 1e-9 && (px[0][1] - (cy - 50.0)).abs() < 1e-9);
        assert!((px[24][0] - (cx + 50.0)).abs() < 1e-9 && (px[24][1] - (cy + 50.0)).abs() < 1e-9);
        assert!(InvarianceWorld::in_image(&px));
        assert!(!InvarianceWorld::in_image(&[[-1.0, 10.0]]));
    }

    #[test]
    fn sensors_arrive_at_their_rates_and_the_accelerometer_sees_gravity() {
        let mut w = InvarianceWorld::new(noiseless(), 1.0, 3.0, 1).unwrap();
        let (mut gyro, mut accel, mut frames) = (0, 0, 0);
        for _ in 0..1000 {
            let acc = w.step();
            while let Some((_, g)) = w.next_gyro() {
                assert_eq!(g, [0.0; 3]);
                gyro += 1;
            }
            while let Some((_, a)) = w.next_accel(acc) {
                assert_eq!(a, [0.0, -9.81, 0.0]);
                accel += 1;
            }
            frames += usize::from(w.next_frame().is_some());
        }
        // One second: samples at k / rate for k = 0..=rate (frames from k = 1).
        assert_eq!((gyro, accel, frames), (401, 251, 90));
    }

    #[test]
    fn bad_parameters_are_named_errors() {
        let mut p = InvarianceWorldParams::default();
        p.rates.fps = 0.0;
        let err = InvarianceWorld::new(p, 1.0, 3.0, 1).unwrap_err();
        assert!(
            matches!(err, Error::InvalidArgument { name: "fps", .. }),
            "{err}"
        );
        let err = InvarianceWorld::new(InvarianceWorldParams::default(), 1.0, -1.0, 1).unwrap_err();
        assert!(matches!(
            err,
            Error::InvalidArgument {
                name: "start_distance_m",
                ..
            }
        ));
    }
}
