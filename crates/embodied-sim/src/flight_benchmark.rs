//! Chapter 5's synthetic flight benchmark: fifteen sequences named after the
//! dissertation's (Tables 5.1 and 5.2: UD, LR, FB, Yaw, Circle1, Circle2, FF1, FF2, FF3,
//! Hand in a motion-capture room; Hall, Stairs, Atrium1, Atrium2, Lab indoors), rendered
//! frame by frame from textured scenes with depth, as an HDZero-like rolling-shutter
//! fisheye camera on a tailless ornithopter would see them.
//!
//! What is simulated, and why:
//!
//! - **Scenes with depth.** Each scene is a room of textured walls, floor and ceiling
//!   with free-standing textured panels, pillars or furniture at 1–4 m, so the
//!   translational part of the optical flow has real parallax (the rotation-only model of
//!   (5.3)–(5.4) is an approximation here, as on the real robot).
//! - **Motion** ([`FlightTrajectory`]): a slow "pilot" motion (up-down, left-right,
//!   front-back, yaw in place, circles, free flight, corridor and stair flights, a smooth
//!   hand-held motion) composed with flapping shake `R = R_slow exp(phi_flap(t))`:
//!   rotation about every camera axis at a wing-beat frequency drawn in 12–20 Hz, slowly
//!   frequency-modulated (the two wing pairs are driven independently), with three
//!   harmonics (amplitude `1/k^2`), plus vertical bobbing. Amplitudes are calibrated so
//!   the *image-based* angular-velocity RMS (from consecutive frame orientations at 60 fps,
//!   as the dissertation's "Image" row) matches Table 5.1/5.2, and the speed RMS matches
//!   the "V RMS" row (0.6–1.7 m/s). Every derivative is exact.
//! - **Camera**: 1280 x 720 at 60 fps, a Kannala–Brandt fisheye of about 133 deg
//!   horizontal (153 deg diagonal) field of view ([`BenchmarkConfig::camera`]), rolling
//!   shutter with an 8 ms readout (row `v` is exposed at `t_i + v * line_time`), Gaussian
//!   noise and occasional corrupted rows (a wireless link's dropouts).
//! - **Exposure (motion blur)**: a real 60 fps camera integrates light over an exposure,
//!   so a shaking camera's frames are blurred; each row averages
//!   [`BenchmarkConfig::exposure_samples`] renders spread over
//!   `[t_v - exposure/2, t_v + exposure/2]` (default 8 ms, [`DEFAULT_EXPOSURE_S`]; 0
//!   renders instantaneous rows exactly as before exposures were simulated).
//!
//! Ground truth: frame `i` starts its readout at `t_i = i / fps`; its orientation is the
//! camera's at the middle row, `t_i + (h - 1) / 2 * line_time`, and
//! [`FlightFrame::orientation_0i`] is `R_0i = R_w0^T R_wi`, the rotation from camera frame
//! `i` to camera frame 0 (the dissertation's `R_{0,i}`, Algorithm 1).
//!
//! Frames are rendered one at a time ([`FlightSequence::render`] is a pure function of
//! the frame index), so a sequence is never held in memory and frames can be rendered in
//! parallel by the caller. Everything is deterministic in the seed.

use std::f64::consts::{PI, TAU};

use embodied_core::camera::{Camera, KannalaBrandt};
use embodied_core::image::RgbImage;
use embodied_core::so3;
use embodied_core::texture::natural_texture;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::render::{RenderParams, Renderer, Shutter};
use crate::scene::{Plane, Scene, camera_looking_at};
use crate::trajectory::{Sinusoid, Trajectory};
use crate::{Error, Result};

/// The frame rate at which amplitudes are calibrated (the dissertation's camera, Hz).
pub const CALIBRATION_FPS: f64 = 60.0;
/// The duration over which amplitudes are calibrated (s): the dissertation's ~20 s.
pub const CALIBRATION_DURATION_S: f64 = 20.0;

/// The benchmark's exposure time (s): half the 60 fps frame period (a "180 degree
/// shutter"), a typical indoor auto-exposure of a small FPV sensor at 60 fps, which under
/// indoor lighting runs between about 1/250 s and the frame period (1/60 s).
pub const DEFAULT_EXPOSURE_S: f64 = 0.008;

/// Temporal samples per row of the benchmark's exposure.
pub const DEFAULT_EXPOSURE_SAMPLES: usize = 4;

/// Where a sequence is flown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SceneKind {
    /// A 10 x 10 x 4 m motion-capture room with textured walls and free-standing panels
    /// 2.5–3.8 m from its centre (Table 5.1's ten sequences).
    MocapRoom,
    /// A 2.6 m wide, 3 m high, 34 m long corridor with doors and posters.
    Hall,
    /// A 3 m wide stairwell rising at 30 deg.
    Stairs,
    /// A 24 x 24 x 12 m atrium with four pillars and hanging banners.
    Atrium,
    /// An 8 x 7 x 3 m laboratory with tables, shelves and boards.
    Lab,
}

/// The pilot's slow motion of a sequence (before flapping is added).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotionKind {
    /// Up and down.
    UpDown,
    /// Left and right.
    LeftRight,
    /// Front and back.
    FrontBack,
    /// Yawing back and forth in place.
    Yaw,
    /// Flying a 1 m circle, heading along the tangent.
    CircleFollow,
    /// Flying a 1.2 m circle while facing one way.
    CircleFixed,
    /// Free flight: random smooth wandering in 3D with yaw.
    Free,
    /// Held in hand: tilting about each axis and a figure 8, no flapping.
    Hand,
    /// Forward along a corridor.
    Corridor,
    /// Up a stairwell.
    Climb,
    /// Wandering in a large space with wide yaw.
    Wander,
}

/// One benchmark sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SequenceSpec {
    /// The dissertation's name (Tables 5.1 and 5.2).
    pub name: &'static str,
    /// Its table: 1 (motion-capture room) or 2 (indoor).
    pub table: u8,
    /// The scene.
    pub scene: SceneKind,
    /// The pilot's motion.
    pub motion: MotionKind,
    /// Whether the wings flap (false only for Hand).
    pub flapping: bool,
    /// Target image-based angular-velocity RMS (deg/s): the table's "omega RMS, Image".
    pub target_w_rms_dps: f64,
    /// Target angular-velocity RMS of the slow motion alone (deg/s), about the table's
    /// stabilized-view figure.
    pub target_slow_w_rms_dps: f64,
    /// Target speed RMS (m/s): the table's "V RMS, MoCap" (chosen in 0.6–1.1 for Table
    /// 5.2, which has none).
    pub target_speed_rms_mps: f64,
}

const fn spec(
    name: &'static str,
    table: u8,
    scene: SceneKind,
    motion: MotionKind,
    w: f64,
    slow_w: f64,
    v: f64,
) -> SequenceSpec {
    SequenceSpec {
        name,
        table,
        scene,
        motion,
        flapping: !matches!(motion, MotionKind::Hand),
        target_w_rms_dps: w,
        target_slow_w_rms_dps: slow_w,
        target_speed_rms_mps: v,
    }
}

/// The fifteen sequences, in the dissertation's order.
pub const SEQUENCES: [SequenceSpec; 15] = {
    use MotionKind as M;
    use SceneKind as S;
    [
        spec("UD", 1, S::MocapRoom, M::UpDown, 85.0, 22.0, 0.908),
        spec("LR", 1, S::MocapRoom, M::LeftRight, 97.0, 35.0, 1.157),
        spec("FB", 1, S::MocapRoom, M::FrontBack, 88.0, 30.0, 1.294),
        spec("Yaw", 1, S::MocapRoom, M::Yaw, 157.0, 115.0, 0.815),
        spec(
            "Circle1",
            1,
            S::MocapRoom,
            M::CircleFollow,
            128.0,
            85.0,
            1.410,
        ),
        spec(
            "Circle2",
            1,
            S::MocapRoom,
            M::CircleFixed,
            93.0,
            38.0,
            1.576,
        ),
        spec("FF1", 1, S::MocapRoom, M::Free, 107.0, 55.0, 1.338),
        spec("FF2", 1, S::MocapRoom, M::Free, 105.0, 55.0, 1.313),
        spec("FF3", 1, S::MocapRoom, M::Free, 124.0, 70.0, 1.658),
        spec("Hand", 1, S::MocapRoom, M::Hand, 92.0, 92.0, 0.591),
        spec("Hall", 2, S::Hall, M::Corridor, 80.0, 18.0, 0.9),
        spec("Stairs", 2, S::Stairs, M::Climb, 99.0, 28.0, 0.7),
        spec("Atrium1", 2, S::Atrium, M::Wander, 101.0, 45.0, 1.0),
        spec("Atrium2", 2, S::Atrium, M::Wander, 110.0, 50.0, 1.1),
        spec("Lab", 2, S::Lab, M::Wander, 80.0, 22.0, 0.6),
    ]
};

/// The sequence called `name` (case-insensitive).
pub fn sequence(name: &str) -> Option<SequenceSpec> {
    SEQUENCES
        .iter()
        .find(|s| s.name.eq_ignore_ascii_case(name))
        .copied()
}

/// Rendering settings shared by every sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchmarkConfig {
    /// Image width (pixels); the lens scales with it.
    pub width: usize,
    /// Image height (pixels).
    pub height: usize,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Length of each sequence (s).
    pub duration_s: f64,
    /// Rays per pixel along each axis.
    pub supersample: usize,
    /// Additive Gaussian noise per channel (`[0, 1]` scale).
    pub noise_sigma: f32,
    /// Mean number of corrupted rows per frame.
    pub corrupted_rows_per_frame: f64,
    /// Rolling-shutter readout time, first to last row (s); 0 for a global shutter.
    pub readout_s: f64,
    /// Texture coarseness: every texel is this many times the default size (1 = full
    /// detail; larger builds scenes faster, for tests).
    pub texel_scale: f64,
    /// Exposure time of every row (s; motion blur), at most the frame period; 0 renders
    /// instantaneous rows (no blur, the benchmark before exposures were simulated). Row
    /// `v` integrates over `[t_v - exposure/2, t_v + exposure/2]`, `t_v` its rolling-shutter
    /// time, so the ground truth (the middle row's pose at its `t_v`) is the exposure's
    /// centre.
    pub exposure_s: f64,
    /// Temporal samples per row across the exposure (>= 1; used when `exposure_s > 0`):
    /// sample `k` of row `v` at `t_v + exposure ((k + phi_v) / samples - 1/2)`, with the
    /// per-row phase `phi_v = frac(v / golden ratio)` (stratified: neighbouring rows,
    /// averaged by a box downsampling, sample different instants); one sample is the
    /// centre. The render costs `samples` times as much.
    pub exposure_samples: usize,
}

impl Default for BenchmarkConfig {
    fn default() -> Self {
        Self::full()
    }
}

impl BenchmarkConfig {
    /// The dissertation's camera: 1280 x 720 at 60 fps for 20 s, 1 ray per pixel (the
    /// stabilizer works at 4x downsampling, whose box filter anti-aliases), noise
    /// 1.5/255, 0.3 corrupted rows per frame on average, 8 ms rolling-shutter readout,
    /// and an 8 ms exposure ([`DEFAULT_EXPOSURE_S`]) in [`DEFAULT_EXPOSURE_SAMPLES`]
    /// temporal samples.
    pub fn full() -> Self {
        Self {
            width: 1280,
            height: 720,
            fps: 60.0,
            duration_s: 20.0,
            supersample: 1,
            noise_sigma: 1.5 / 255.0,
            corrupted_rows_per_frame: 0.3,
            readout_s: 0.008,
            texel_scale: 1.0,
            exposure_s: DEFAULT_EXPOSURE_S,
            exposure_samples: DEFAULT_EXPOSURE_SAMPLES,
        }
    }

    /// [`BenchmarkConfig::full`] with instantaneous exposures (no motion blur), as the
    /// benchmark rendered before exposures were simulated.
    pub fn full_without_blur() -> Self {
        Self {
            exposure_s: 0.0,
            ..Self::full()
        }
    }

    /// Quick settings for tests and smoke runs: 640 x 360 (the same lens, scaled), 2 s.
    pub fn quick() -> Self {
        Self {
            width: 640,
            height: 360,
            duration_s: 2.0,
            ..Self::full()
        }
    }

    /// Frames per sequence.
    pub fn num_frames(&self) -> usize {
        (self.duration_s * self.fps).round().max(0.0) as usize
    }

    /// The benchmark's fisheye: Kannala–Brandt with `fx = fy = 560 * width / 1280`,
    /// principal point at the image centre, `k = [-0.01, 0, 0, 0]`: about 133 deg
    /// horizontal and 153 deg diagonal field of view at 16:9.
    ///
    /// # Errors
    /// [`Error::Core`] on a zero size.
    pub fn camera(&self) -> Result<Camera> {
        let f = 560.0 * self.width as f64 / 1280.0;
        let cx = 0.5 * self.width as f64 - 0.5;
        let cy = 0.5 * self.height as f64 - 0.5;
        let model = KannalaBrandt::new(f, f, cx, cy, [-0.01, 0.0, 0.0, 0.0])?;
        Ok(Camera::new(self.width, self.height, model)?)
    }

    fn validate(&self) -> Result<()> {
        if self.width < 8 || self.height < 8 {
            return Err(Error::invalid(
                "width/height",
                format!(
                    "need at least 8 x 8 pixels, got {} x {}",
                    self.width, self.height
                ),
            ));
        }
        if !(self.texel_scale.is_finite() && self.texel_scale >= 1.0) {
            return Err(Error::invalid(
                "texel_scale",
                format!("must be >= 1, got {}", self.texel_scale),
            ));
        }
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(Error::invalid(
                "fps",
                format!("must be positive, got {}", self.fps),
            ));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err(Error::invalid(
                "duration_s",
                format!("must be positive, got {}", self.duration_s),
            ));
        }
        if !(self.readout_s.is_finite() && self.readout_s >= 0.0 && self.readout_s < 1.0 / self.fps)
        {
            return Err(Error::invalid(
                "readout_s",
                format!(
                    "must lie in [0, 1/fps) = [0, {:.4}) s, got {}",
                    1.0 / self.fps,
                    self.readout_s
                ),
            ));
        }
        if !(self.exposure_s.is_finite()
            && self.exposure_s >= 0.0
            && self.exposure_s <= 1.0 / self.fps)
        {
            return Err(Error::invalid(
                "exposure_s",
                format!(
                    "must lie in [0, 1/fps] = [0, {:.4}] s, got {}",
                    1.0 / self.fps,
                    self.exposure_s
                ),
            ));
        }
        if !(1..=64).contains(&self.exposure_samples) {
            return Err(Error::invalid(
                "exposure_samples",
                format!("must lie in 1..=64, got {}", self.exposure_samples),
            ));
        }
        if !(self.corrupted_rows_per_frame.is_finite()
            && self.corrupted_rows_per_frame >= 0.0
            && self.corrupted_rows_per_frame <= self.height as f64)
        {
            return Err(Error::invalid(
                "corrupted_rows_per_frame",
                format!(
                    "must lie in [0, height], got {}",
                    self.corrupted_rows_per_frame
                ),
            ));
        }
        Ok(())
    }

    /// Time between the readouts of consecutive rows (s).
    pub fn line_time_s(&self) -> f64 {
        self.readout_s / self.height as f64
    }
}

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

/// SplitMix64 step.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// FNV-1a of a name, for per-sequence seeds.
fn name_hash(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// A random RGB texture: a natural grey texture mapped between a dark and a light colour.
fn colour_texture(width: usize, height: usize, rng: &mut ChaCha8Rng) -> Result<RgbImage> {
    let grey = natural_texture(width, height, rng.random())?;
    let dark = [0; 3].map(|_| uniform(rng, 0.0, 0.35));
    let light = [0; 3].map(|_| uniform(rng, 0.55, 1.0));
    let data = grey
        .as_slice()
        .iter()
        .map(|&g| {
            let g = g as f64;
            [0, 1, 2].map(|k| ((dark[k] * (1.0 - g) + light[k] * g) * 255.0).round() as u8)
        })
        .collect();
    Ok(RgbImage::from_vec(width, height, data)?)
}

/// Builds scenes: textured rectangles given by centre, normal and size.
struct SceneBuilder {
    scene: Scene,
    rng: ChaCha8Rng,
    texel_scale: f64,
}

/// Longest texture side (texels): bounds memory (a 2048 x 2048 RGB texture is 12 MB).
const MAX_TEXELS: usize = 2048;

impl SceneBuilder {
    fn new(seed: u64, texel_scale: f64) -> Result<Self> {
        let mut scene = Scene::new();
        scene.set_background([0.5, 0.5, 0.5])?;
        Ok(Self {
            scene,
            rng: ChaCha8Rng::seed_from_u64(seed),
            texel_scale,
        })
    }

    /// A textured `width_m x height_m` rectangle centred at `centre` facing along
    /// `normal` (its texture's x along `right`), with texels of about `texel_m`.
    fn rect(
        &mut self,
        centre: Vector3<f64>,
        normal: Vector3<f64>,
        right: Vector3<f64>,
        width_m: f64,
        height_m: f64,
        texel_m: f64,
    ) -> Result<()> {
        let z = normal.normalize();
        let x = (right - z * right.dot(&z)).normalize();
        let y = z.cross(&x);
        let rot =
            nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, z]));
        let pose = Isometry3::from_parts(
            Translation3::from(centre),
            UnitQuaternion::from_rotation_matrix(&rot),
        );
        let texel = (texel_m * self.texel_scale)
            .max(width_m / MAX_TEXELS as f64)
            .max(height_m / MAX_TEXELS as f64);
        let tw = ((width_m / texel).round() as usize).max(2);
        let th = ((height_m / texel).round() as usize).max(2);
        let tex = colour_texture(tw, th, &mut self.rng)?;
        // Texel size so that the texture spans the rectangle exactly (width-wise).
        let plane = Plane::textured_rgb(pose, tex, width_m / tw as f64)?;
        self.scene.add_plane(plane);
        Ok(())
    }

    /// A box room `[x0, x1] x [y0, y1] x [0, h]`: four walls, floor, ceiling.
    fn room(&mut self, x: (f64, f64), y: (f64, f64), h: f64, texel_m: f64) -> Result<()> {
        let (cx, cy) = (0.5 * (x.0 + x.1), 0.5 * (y.0 + y.1));
        let (wx, wy) = (x.1 - x.0, y.1 - y.0);
        let up = Vector3::z();
        self.rect(Vector3::new(cx, cy, 0.0), up, Vector3::x(), wx, wy, texel_m)?;
        self.rect(Vector3::new(cx, cy, h), -up, Vector3::x(), wx, wy, texel_m)?;
        self.rect(
            Vector3::new(x.0, cy, 0.5 * h),
            Vector3::x(),
            -Vector3::y(),
            wy,
            h,
            texel_m,
        )?;
        self.rect(
            Vector3::new(x.1, cy, 0.5 * h),
            -Vector3::x(),
            Vector3::y(),
            wy,
            h,
            texel_m,
        )?;
        self.rect(
            Vector3::new(cx, y.0, 0.5 * h),
            Vector3::y(),
            Vector3::x(),
            wx,
            h,
            texel_m,
        )?;
        self.rect(
            Vector3::new(cx, y.1, 0.5 * h),
            -Vector3::y(),
            -Vector3::x(),
            wx,
            h,
            texel_m,
        )?;
        Ok(())
    }

    /// A vertical panel at `(x, y)` facing the point `(fx, fy)`.
    fn panel(&mut self, at: (f64, f64), facing: (f64, f64), w: f64, h: f64, z0: f64) -> Result<()> {
        let n = Vector3::new(facing.0 - at.0, facing.1 - at.1, 0.0);
        let right = Vector3::z().cross(&n);
        self.rect(
            Vector3::new(at.0, at.1, z0 + 0.5 * h),
            n,
            -right,
            w,
            h,
            0.004,
        )
    }

    fn finish(self) -> Scene {
        self.scene
    }
}

/// The scene of `kind`, deterministic in `seed`; texels `texel_scale` (>= 1) times their
/// default size (see [`BenchmarkConfig::texel_scale`]).
///
/// # Errors
/// [`Error::InvalidArgument`] for a `texel_scale` below 1 or not finite.
pub fn build_scene(kind: SceneKind, seed: u64, texel_scale: f64) -> Result<Scene> {
    if !(texel_scale.is_finite() && texel_scale >= 1.0) {
        return Err(Error::invalid(
            "texel_scale",
            format!("must be >= 1, got {texel_scale}"),
        ));
    }
    let mut b = SceneBuilder::new(mix(seed ^ 0x5CE0_E000 ^ kind as u64), texel_scale)?;
    match kind {
        SceneKind::MocapRoom => {
            b.room((-5.0, 5.0), (-5.0, 5.0), 4.0, 0.008)?;
            // Six free-standing panels around the centre, 2.5-3.8 m away.
            for i in 0..6 {
                let az = TAU * (i as f64 + uniform(&mut b.rng, -0.2, 0.2)) / 6.0;
                let r = uniform(&mut b.rng, 2.5, 3.8);
                let (w, h) = (uniform(&mut b.rng, 0.8, 1.5), uniform(&mut b.rng, 1.0, 2.2));
                let z0 = uniform(&mut b.rng, 0.0, 0.8);
                b.panel((r * az.cos(), r * az.sin()), (0.0, 0.0), w, h, z0)?;
            }
        }
        SceneKind::Hall => {
            let (x0, x1, hw, h) = (-3.0, 31.0, 1.3, 3.0);
            let len = x1 - x0;
            // Walls, floor and ceiling in two tiles each (texture size limit).
            for tile in 0..2 {
                let c = x0 + len * (0.25 + 0.5 * tile as f64);
                let l = 0.5 * len;
                b.rect(
                    Vector3::new(c, hw, 0.5 * h),
                    -Vector3::y(),
                    -Vector3::x(),
                    l,
                    h,
                    0.008,
                )?;
                b.rect(
                    Vector3::new(c, -hw, 0.5 * h),
                    Vector3::y(),
                    Vector3::x(),
                    l,
                    h,
                    0.008,
                )?;
                b.rect(
                    Vector3::new(c, 0.0, 0.0),
                    Vector3::z(),
                    Vector3::x(),
                    l,
                    2.0 * hw,
                    0.008,
                )?;
                b.rect(
                    Vector3::new(c, 0.0, h),
                    -Vector3::z(),
                    Vector3::x(),
                    l,
                    2.0 * hw,
                    0.008,
                )?;
            }
            b.rect(
                Vector3::new(x1, 0.0, 0.5 * h),
                -Vector3::x(),
                Vector3::y(),
                2.0 * hw,
                h,
                0.004,
            )?;
            b.rect(
                Vector3::new(x0, 0.0, 0.5 * h),
                Vector3::x(),
                -Vector3::y(),
                2.0 * hw,
                h,
                0.004,
            )?;
            // Doors and posters a few centimetres in front of the walls.
            for i in 0..6 {
                let side = if i % 2 == 0 { 1.0 } else { -1.0 };
                let x = uniform(&mut b.rng, 1.0, 26.0);
                let (w, hh) = (uniform(&mut b.rng, 0.8, 1.2), uniform(&mut b.rng, 0.8, 2.1));
                let depth = uniform(&mut b.rng, 0.03, 0.25);
                let y = side * (hw - depth);
                let z0 = uniform(&mut b.rng, 0.0, 0.6);
                b.panel((x, y), (x, 0.0), w, hh, z0)?;
            }
        }
        SceneKind::Stairs => {
            let (hw, slope) = (1.5, 30.0_f64.to_radians());
            // Landing floor x in [-3, 2], then the flight rising at 30 deg to x = 16.
            b.rect(
                Vector3::new(-0.5, 0.0, 0.0),
                Vector3::z(),
                Vector3::x(),
                5.0,
                2.0 * hw,
                0.008,
            )?;
            let run = 14.0;
            let len = run / slope.cos();
            let rise = run * slope.tan();
            let up_slope = Vector3::new(-slope.sin(), 0.0, slope.cos());
            let along = Vector3::new(slope.cos(), 0.0, slope.sin());
            let c = Vector3::new(2.0 + 0.5 * run, 0.0, 0.5 * rise);
            b.rect(c, up_slope, along, len, 2.0 * hw, 0.008)?;
            // Inclined ceiling 4.5 m above the flight, flat ceiling over the landing.
            b.rect(c + up_slope * 4.5, -up_slope, along, len, 2.0 * hw, 0.01)?;
            b.rect(
                Vector3::new(-0.5, 0.0, 4.5),
                -Vector3::z(),
                Vector3::x(),
                5.0,
                2.0 * hw,
                0.01,
            )?;
            // Side walls (tall enough for the flight) and the back wall.
            let wall_h = rise + 6.0;
            for side in [-1.0, 1.0] {
                for tile in 0..2 {
                    let xc = -3.0 + 19.0 * (0.25 + 0.5 * tile as f64);
                    b.rect(
                        Vector3::new(xc, side * hw, 0.5 * wall_h),
                        Vector3::new(0.0, -side, 0.0),
                        Vector3::x(),
                        9.5,
                        wall_h,
                        0.012,
                    )?;
                }
            }
            b.rect(
                Vector3::new(-3.0, 0.0, 0.5 * wall_h),
                Vector3::x(),
                -Vector3::y(),
                2.0 * hw,
                wall_h,
                0.01,
            )?;
            b.rect(
                Vector3::new(16.0, 0.0, 0.5 * wall_h),
                -Vector3::x(),
                Vector3::y(),
                2.0 * hw,
                wall_h,
                0.01,
            )?;
            // A handrail panel near each wall.
            for side in [-1.0, 1.0] {
                b.rect(
                    c + up_slope * 0.9 + Vector3::new(0.0, side * (hw - 0.15), 0.0),
                    Vector3::new(0.0, -side, 0.0),
                    along,
                    len,
                    0.12,
                    0.004,
                )?;
            }
        }
        SceneKind::Atrium => {
            b.room((-12.0, 12.0), (-12.0, 12.0), 12.0, 0.02)?;
            for (px, py) in [(4.0, 4.0), (-4.0, 4.0), (-4.0, -4.0), (4.0, -4.0)] {
                let (sx, sy) = (f64::signum(px), f64::signum(py));
                let half = 0.4;
                // The two faces seen from the central square.
                b.rect(
                    Vector3::new(px - sx * half, py, 6.0),
                    Vector3::new(-sx, 0.0, 0.0),
                    Vector3::new(0.0, sx, 0.0),
                    2.0 * half,
                    12.0,
                    0.006,
                )?;
                b.rect(
                    Vector3::new(px, py - sy * half, 6.0),
                    Vector3::new(0.0, -sy, 0.0),
                    Vector3::new(-sy, 0.0, 0.0),
                    2.0 * half,
                    12.0,
                    0.006,
                )?;
            }
            // Hanging banners between the pillars.
            for i in 0..4 {
                let az = TAU * (i as f64 + 0.5) / 4.0;
                let r = uniform(&mut b.rng, 5.0, 7.0);
                let z0 = uniform(&mut b.rng, 2.0, 5.0);
                b.panel((r * az.cos(), r * az.sin()), (0.0, 0.0), 1.6, 3.0, z0)?;
            }
        }
        SceneKind::Lab => {
            b.room((-4.0, 4.0), (-3.5, 3.5), 3.0, 0.006)?;
            // Tables (horizontal tops) and shelves/boards (vertical panels).
            for (x, y) in [(2.3, 1.8), (-2.3, 1.8), (2.3, -1.8), (-2.3, -1.8)] {
                b.rect(
                    Vector3::new(x, y, 0.8),
                    Vector3::z(),
                    Vector3::x(),
                    1.4,
                    0.8,
                    0.004,
                )?;
            }
            for i in 0..5 {
                let az = TAU * (i as f64 + uniform(&mut b.rng, -0.25, 0.25)) / 5.0;
                let r = uniform(&mut b.rng, 2.0, 2.8);
                let (w, h) = (uniform(&mut b.rng, 0.6, 1.4), uniform(&mut b.rng, 0.8, 1.8));
                let z0 = uniform(&mut b.rng, 0.0, 0.9);
                b.panel((r * az.cos(), 0.8 * r * az.sin()), (0.0, 0.0), w, h, z0)?;
            }
        }
    }
    Ok(b.finish())
}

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

/// The time of exposure sample `k` of `samples` of row `v` relative to the row's
/// rolling-shutter time (s): `exposure ((k + phi_v) / samples - 1/2)`, `phi_v =
/// frac(v / golden ratio)` (1/2 for a single sample); see
/// [`BenchmarkConfig::exposure_samples`].
pub fn exposure_offset(exposure_s: f64, samples: usize, v: usize, k: usize) -> f64 {
    let phase = if samples <= 1 {
        0.5
    } else {
        (v as f64 * 0.618_033_988_749_894_9).fract()
    };
    exposure_s * ((k as f64 + phase) / samples.max(1) as f64 - 0.5)
}

/// One rendered frame with its ground truth.
#[derive(Debug, Clone)]
pub struct FlightFrame {
    /// Frame index from 0.
    pub index: usize,
    /// Start of the frame's readout (first row), `index / fps` (s).
    pub t_s: f64,
    /// The image.
    pub image: RgbImage,
    /// The camera's pose at the middle row (`world_from_camera`).
    pub world_from_camera: Isometry3<f64>,
    /// `R_0i`: rotation from this frame's camera frame to frame 0's (middle rows).
    pub orientation_0i: UnitQuaternion<f64>,
}

/// A renderable sequence: scene, calibrated flight, camera and renderer.
#[derive(Debug, Clone)]
pub struct FlightSequence {
    spec: SequenceSpec,
    config: BenchmarkConfig,
    seed: u64,
    scene: Scene,
    trajectory: FlightTrajectory,
    renderer: Renderer,
    world_from_cam0: UnitQuaternion<f64>,
}

impl FlightSequence {
    /// Builds the scene, flight and renderer of `spec` (textures are generated here:
    /// about a second at full settings).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on bad settings (a size under 8 pixels, a rate or
    /// duration not positive, a readout longer than a frame, corrupted rows outside
    /// `[0, height]`).
    pub fn new(spec: &SequenceSpec, config: &BenchmarkConfig, seed: u64) -> Result<Self> {
        config.validate()?;
        // The mocap room is one room for all ten of its sequences.
        let scene_seed = match spec.scene {
            SceneKind::MocapRoom => seed,
            _ => seed ^ name_hash(spec.name),
        };
        let scene = build_scene(spec.scene, scene_seed, config.texel_scale)?;
        let trajectory = flight_trajectory(spec, seed)?;
        let renderer = Renderer::new(
            config.camera()?,
            RenderParams {
                supersample: config.supersample,
                noise_sigma: config.noise_sigma,
                corrupted_row_probability: config.corrupted_rows_per_frame / config.height as f64,
            },
        )?;
        let mut s = Self {
            spec: *spec,
            config: *config,
            seed,
            scene,
            trajectory,
            renderer,
            world_from_cam0: UnitQuaternion::identity(),
        };
        s.world_from_cam0 = s.world_from_camera(0).rotation;
        Ok(s)
    }

    /// The same sequence flown without translation ([`FlightTrajectory::rotation_only`]).
    pub fn rotation_only(mut self) -> Self {
        self.trajectory = self.trajectory.rotation_only();
        self.world_from_cam0 = self.world_from_camera(0).rotation;
        self
    }

    /// The sequence's description.
    pub fn spec(&self) -> &SequenceSpec {
        &self.spec
    }

    /// The rendering settings.
    pub fn config(&self) -> &BenchmarkConfig {
        &self.config
    }

    /// The camera (full-resolution intrinsics).
    pub fn camera(&self) -> &Camera {
        self.renderer.camera()
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The flight.
    pub fn trajectory(&self) -> &FlightTrajectory {
        &self.trajectory
    }

    /// Frames in the sequence.
    pub fn num_frames(&self) -> usize {
        self.config.num_frames()
    }

    /// Frame rate (Hz).
    pub fn fps(&self) -> f64 {
        self.config.fps
    }

    /// Start of frame `index`'s readout (s).
    pub fn frame_time_s(&self, index: usize) -> f64 {
        index as f64 / self.config.fps
    }

    /// The time at which frame `index`'s middle row is exposed (its ground-truth time).
    pub fn middle_row_time_s(&self, index: usize) -> f64 {
        self.frame_time_s(index)
            + 0.5 * (self.config.height as f64 - 1.0) * self.config.line_time_s()
    }

    /// The camera's pose at frame `index`'s middle row.
    pub fn world_from_camera(&self, index: usize) -> Isometry3<f64> {
        self.trajectory
            .world_from_body(self.middle_row_time_s(index))
    }

    /// Ground truth `R_0i` of frame `index` (see [`FlightFrame::orientation_0i`]).
    pub fn orientation_0i(&self, index: usize) -> UnitQuaternion<f64> {
        self.world_from_cam0.inverse() * self.world_from_camera(index).rotation
    }

    /// The frame-based angular-velocity RMS of the ground truth over this sequence's
    /// frames (deg/s), as [`frame_angular_velocity_rms_dps`].
    pub fn true_angular_velocity_rms_dps(&self) -> f64 {
        frame_angular_velocity_rms_dps(
            &self.trajectory,
            self.config.fps,
            self.config.duration_s,
            self.middle_row_time_s(0),
        )
    }

    /// The speed RMS over this sequence (m/s).
    pub fn speed_rms_mps(&self) -> f64 {
        speed_rms_mps(&self.trajectory, self.config.fps, self.config.duration_s)
    }

    /// Renders frame `index` (a pure function of the index and the seed).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for an index past the end.
    pub fn render(&self, index: usize) -> Result<FlightFrame> {
        if index >= self.num_frames() {
            return Err(Error::invalid(
                "index",
                format!("frame {index} is past the last ({})", self.num_frames()),
            ));
        }
        let t0 = self.frame_time_s(index);
        let lt = self.config.line_time_s();
        let traj = &self.trajectory;
        let pose_at_row = |v: usize| traj.world_from_body(t0 + v as f64 * lt);
        let frame_seed = mix(mix(self.seed ^ name_hash(self.spec.name)) ^ index as u64);
        let (exposure, samples) = (self.config.exposure_s, self.config.exposure_samples);
        let image = if exposure > 0.0 {
            let pose_at = |v: usize, k: usize| {
                traj.world_from_body(t0 + v as f64 * lt + exposure_offset(exposure, samples, v, k))
            };
            let shutter = Shutter::Exposure {
                pose_at: &pose_at,
                samples,
            };
            self.renderer
                .render(&self.scene, shutter, None, frame_seed)?
        } else {
            let shutter = Shutter::Rolling(&pose_at_row);
            self.renderer
                .render(&self.scene, shutter, None, frame_seed)?
        };
        Ok(FlightFrame {
            index,
            t_s: t0,
            image,
            world_from_camera: self.world_from_camera(index),
            orientation_0i: self.orientation_0i(index),
        })
    }

    /// The frames in order, rendered one at a time.
    pub fn frames(&self) -> impl Iterator<Item = Result<FlightFrame>> + '_ {
        (0..self.num_frames()).map(|i| self.render(i))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    /// Distance from a point to a finite plane rectangle.
    fn distance_to_plane(p: &Vector3<f64>, plane: &Plane) -> f64 {
        let local = plane
            .world_from_plane()
            .inverse_transform_point(&(*p).into());
        let dx = (local.x.abs() - 0.5 * plane.width_m()).max(0.0);
        let dy = (local.y.abs() - 0.5 * plane.height_m()).max(0.0);
        (dx * dx + dy * dy + local.z * local.z).sqrt()
    }

    #[test]
    fn fifteen_sequences_with_the_dissertations_names() {
        let names: Vec<&str> = SEQUENCES.iter().map(|s| s.name).collect();
        assert_eq!(
            names,
            [
                "UD", "LR", "FB", "Yaw", "Circle1", "Circle2", "FF1", "FF2", "FF3", "Hand", "Hall",
                "Stairs", "Atrium1", "Atrium2", "Lab"
            ]
        );
        assert_eq!(sequence("atrium2").unwrap().name, "Atrium2");
        assert!(sequence("nope").is_none());
    }

    #[test]
    fn flights_hit_their_targets_and_stay_clear_of_every_surface() {
        for spec in &SEQUENCES {
            let traj = flight_trajectory(spec, 7).unwrap();
            let w = frame_angular_velocity_rms_dps(&traj, 60.0, 20.0, 0.0);
            let v = speed_rms_mps(&traj, 60.0, 20.0);
            assert!(
                (w / spec.target_w_rms_dps - 1.0).abs() < 0.03,
                "{}: image-based omega RMS {w:.1} vs {}",
                spec.name,
                spec.target_w_rms_dps
            );
            assert!(
                (78.0..=160.0).contains(&w),
                "{}: omega RMS {w:.1} outside Table 5.1's range",
                spec.name
            );
            assert!(
                (v / spec.target_speed_rms_mps - 1.0).abs() < 0.03 && (0.55..=1.7).contains(&v),
                "{}: speed RMS {v:.3} vs {}",
                spec.name,
                spec.target_speed_rms_mps
            );
            // The camera never comes within 40 cm of a surface.
            let scene = build_scene(spec.scene, 7, 64.0).unwrap();
            let mut closest = f64::INFINITY;
            for i in 0..(20 * 20) {
                let p = traj.world_from_body(i as f64 / 20.0).translation.vector;
                for plane in scene.planes() {
                    closest = closest.min(distance_to_plane(&p, plane));
                }
            }
            assert!(
                closest > 0.4,
                "{}: {closest:.2} m from a surface",
                spec.name
            );
        }
    }

    #[test]
    fn flapping_dominates_the_angular_velocity_spectrum_between_12_and_20_hz() {
        let spec = sequence("FF2").unwrap();
        let traj = flight_trajectory(&spec, 3).unwrap();
        // Power of omega_x (pitch) at 0.25 Hz resolution over 4 s at 1 kHz.
        let n = 4000;
        let wx: Vec<f64> = (0..n)
            .map(|i| traj.angular_velocity_rps(i as f64 / 1000.0).x)
            .collect();
        let power = |f: f64| {
            let (mut re, mut im) = (0.0, 0.0);
            for (i, w) in wx.iter().enumerate() {
                let a = TAU * f * i as f64 / 1000.0;
                re += w * a.cos();
                im += w * a.sin();
            }
            re * re + im * im
        };
        let freqs: Vec<f64> = (1..400).map(|k| k as f64 * 0.25).collect();
        let best = freqs
            .iter()
            .copied()
            .max_by(|a, b| power(*a).total_cmp(&power(*b)))
            .unwrap();
        assert!((11.0..=21.5).contains(&best), "peak at {best} Hz");
    }

    #[test]
    fn derivatives_match_finite_differences() {
        for name in ["Yaw", "Circle1", "Hand", "Stairs"] {
            let traj = flight_trajectory(&sequence(name).unwrap(), 5).unwrap();
            let h = 1e-6;
            for &t in &[0.1, 3.7, 11.2] {
                let p = |t| traj.world_from_body(t).translation.vector;
                let v_fd = (p(t + h) - p(t - h)) / (2.0 * h);
                assert!((v_fd - traj.velocity_mps(t)).norm() < 1e-5, "{name} v");
                let a_fd = (traj.velocity_mps(t + h) - traj.velocity_mps(t - h)) / (2.0 * h);
                assert!((a_fd - traj.acceleration_mps2(t)).norm() < 1e-3, "{name} a");
                let q0 = traj.world_from_body(t - h).rotation;
                let q1 = traj.world_from_body(t + h).rotation;
                let w_fd = so3::log_quat(&(q0.inverse() * q1)) / (2.0 * h);
                let w = traj.angular_velocity_rps(t);
                assert!((w_fd - w).norm() < 1e-5 * (1.0 + w.norm()), "{name} omega");
            }
        }
    }

    #[test]
    fn frames_render_deterministically_with_real_depth() {
        let config = BenchmarkConfig {
            width: 96,
            height: 54,
            duration_s: 0.1,
            texel_scale: 4.0,
            ..BenchmarkConfig::full()
        };
        let spec = sequence("Lab").unwrap();
        let seq = FlightSequence::new(&spec, &config, 11).unwrap();
        assert_eq!(seq.num_frames(), 6);
        let a = seq.render(3).unwrap();
        let b = FlightSequence::new(&spec, &config, 11)
            .unwrap()
            .render(3)
            .unwrap();
        assert_eq!(a.image, b.image);
        assert_eq!(a.orientation_0i, b.orientation_0i);
        let c = FlightSequence::new(&spec, &config, 12)
            .unwrap()
            .render(3)
            .unwrap();
        assert_ne!(a.image, c.image);
        assert!(seq.render(6).is_err());
        // Textured: grey levels spread over a good part of the range.
        let g = a.image.to_gray();
        let (lo, hi) = g
            .as_slice()
            .iter()
            .fold((1.0f32, 0.0f32), |(l, h), &v| (l.min(v), h.max(v)));
        assert!(hi - lo > 0.4, "contrast {lo}..{hi}");
        // Frame 0's ground truth is the identity; depths in view differ by > 2x.
        assert!(seq.orientation_0i(0).angle() < 1e-12);
        let cam = seq.camera();
        let pose = seq.world_from_camera(0);
        let mut depths = Vec::new();
        for v in (0..54).step_by(6) {
            for u in (0..96).step_by(8) {
                let ray = cam
                    .unproject(&nalgebra::Vector2::new(u as f64, v as f64))
                    .unwrap()
                    .normalize();
                if let Some((_, s, _, _)) = seq
                    .scene()
                    .cast(&pose.translation.vector, &(pose.rotation * ray))
                {
                    depths.push(s);
                }
            }
        }
        let max = depths.iter().copied().fold(0.0, f64::max);
        let min = depths.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(max > 2.0 * min, "depths {min:.2}..{max:.2} m");
    }

    #[test]
    fn bad_settings_are_errors() {
        let spec = sequence("UD").unwrap();
        let bad = [
            BenchmarkConfig {
                width: 4,
                ..BenchmarkConfig::quick()
            },
            BenchmarkConfig {
                fps: 0.0,
                ..BenchmarkConfig::quick()
            },
            BenchmarkConfig {
                readout_s: 0.1,
                ..BenchmarkConfig::quick()
            },
            BenchmarkConfig {
                corrupted_rows_per_frame: -1.0,
                ..BenchmarkConfig::quick()
            },
            BenchmarkConfig {
                exposure_s: 0.02,
                ..BenchmarkConfig::quick()
            },
            BenchmarkConfig {
                exposure_s: -0.001,
                ..BenchmarkConfig::quick()
            },
            BenchmarkConfig {
                exposure_samples: 0,
                ..BenchmarkConfig::quick()
            },
        ];
        for c in bad {
            assert!(FlightSequence::new(&spec, &c, 1).is_err(), "{c:?}");
        }
    }

    #[test]
    fn exposure_samples_span_each_rows_window_around_its_rolling_shutter_time() {
        let e = 0.008;
        assert_eq!(exposure_offset(e, 1, 17, 0), 0.0);
        for k in [2, 4, 7] {
            for v in 0..50 {
                let offs: Vec<f64> = (0..k).map(|i| exposure_offset(e, k, v, i)).collect();
                assert!(
                    offs.iter().all(|o| (-0.5 * e..=0.5 * e).contains(o)),
                    "{offs:?}"
                );
                // Evenly spaced by e / k, centred on the row time to within e / (2 k).
                for w in offs.windows(2) {
                    assert!((w[1] - w[0] - e / k as f64).abs() < 1e-12);
                }
                let mean = offs.iter().sum::<f64>() / k as f64;
                assert!(mean.abs() <= 0.5 * e / k as f64 + 1e-12);
            }
            // Four neighbouring rows sample different instants (stratified).
            let firsts: Vec<f64> = (0..4).map(|v| exposure_offset(e, k, v, 0)).collect();
            for (i, a) in firsts.iter().enumerate() {
                for b in &firsts[i + 1..] {
                    assert!((a - b).abs() > 0.1 * e / k as f64, "{firsts:?}");
                }
            }
        }
    }

    #[test]
    fn an_exposure_blurs_a_flapping_flight_and_zero_exposure_is_instantaneous() {
        let base = BenchmarkConfig {
            width: 160,
            height: 90,
            duration_s: 0.1,
            texel_scale: 4.0,
            noise_sigma: 0.0,
            corrupted_rows_per_frame: 0.0,
            ..BenchmarkConfig::full()
        };
        let spec = sequence("FF2").unwrap();
        let gradient_rms = |img: &RgbImage| {
            let g = img.to_gray();
            let (w, h) = g.dimensions();
            let d = g.as_slice();
            let mut acc = 0.0f64;
            for y in 0..h - 1 {
                for x in 0..w - 1 {
                    let i = y * w + x;
                    let (gx, gy) = (d[i + 1] - d[i], d[i + w] - d[i]);
                    acc += f64::from(gx * gx + gy * gy);
                }
            }
            (acc / ((w - 1) * (h - 1)) as f64).sqrt()
        };
        let render = |exposure_s: f64, exposure_samples: usize| {
            let c = BenchmarkConfig {
                exposure_s,
                exposure_samples,
                ..base
            };
            FlightSequence::new(&spec, &c, 3)
                .unwrap()
                .render(4)
                .unwrap()
        };
        let sharp = render(0.0, 4);
        // Zero exposure: the instantaneous rolling-shutter render of the row poses.
        let seq = FlightSequence::new(
            &spec,
            &BenchmarkConfig {
                exposure_s: 0.0,
                ..base
            },
            3,
        )
        .unwrap();
        let lt = base.line_time_s();
        let t0 = seq.frame_time_s(4);
        let direct = seq
            .renderer
            .render(
                seq.scene(),
                Shutter::Rolling(&|v| seq.trajectory().world_from_body(t0 + v as f64 * lt)),
                None,
                mix(mix(3 ^ name_hash("FF2")) ^ 4),
            )
            .unwrap();
        assert_eq!(sharp.image, direct);
        // One sample at the centre of the window: the same instants as no exposure.
        assert_eq!(render(0.008, 1).image, sharp.image);
        // A 16 ms exposure of the shaking camera blurs: the gradients drop.
        let blurred = render(1.0 / 60.0, 8);
        let (g0, g1) = (gradient_rms(&sharp.image), gradient_rms(&blurred.image));
        assert!(g1 < 0.9 * g0, "gradient RMS {g1} blurred vs {g0} sharp");
        // The ground truth is the exposure's centre: unchanged.
        assert_eq!(blurred.orientation_0i, sharp.orientation_0i);
    }
}
