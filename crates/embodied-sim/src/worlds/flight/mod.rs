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
//!   renders instantaneous rows, a rolling shutter without blur).
//!
//! Ground truth: frame `i` starts its readout at `t_i = i / fps`; its orientation is the
//! camera's at the middle row, `t_i + (h - 1) / 2 * line_time`, and
//! [`FlightFrame::orientation_0i`] is `R_0i = R_w0^T R_wi`, the rotation from camera frame
//! `i` to camera frame 0 (the dissertation's `R_{0,i}`, Algorithm 1).
//!
//! Frames are rendered one at a time ([`FlightSequence::render`] is a pure function of
//! the frame index), so a sequence is never held in memory and frames can be rendered in
//! parallel by the caller. Everything is deterministic in the seed.

mod calibrate;
mod config;
mod motion;
mod scenes;
mod sequence;
#[cfg(test)]
mod tests;

pub use calibrate::flight_trajectory;
pub use config::BenchmarkConfig;
pub use motion::{
    Flapping, FlightTrajectory, SlowMotion, Wave, frame_angular_velocity_rms_dps, speed_rms_mps,
};
pub use scenes::build_scene;
pub use sequence::{FlightFrame, FlightSequence, exposure_offset};

use rand::Rng;
use rand_chacha::ChaCha8Rng;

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
