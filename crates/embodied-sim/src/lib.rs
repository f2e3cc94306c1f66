//! # embodied-sim
//!
//! Simulated worlds of *embodied* behind the `hal` traits, so chapter code written
//! against `hal` runs unchanged here, on a replayed log, or on a real robot.
//!
//! | module | what |
//! | --- | --- |
//! | [`scene`] | planes (textured or flat-coloured rectangles) and boxes (solids to touch) |
//! | [`render`] | a supersampling ray caster for pinhole and fisheye cameras: grey f32 or RGB8, noise, rolling shutter, corrupted rows |
//! | [`trajectory`] | 6-DOF trajectories with exact derivatives; hand-held, mobile-robot and flapping-flight generators |
//! | [`imu`] | gyro and accelerometer from a trajectory: gravity, white noise, bias random walk, separate rates, time offset |
//! | [`rig`] | a trajectory-driven camera + IMU behind [`hal::Robot`] (chapter 2's hand-held sensor, chapter 5's flyer) |
//! | [`robot`] | an omnidirectional base with unknown input gain, leaky-integrator acceleration commands, pan-tilt camera and parry contact |
//! | [`ttc_sequences`] | chapter 2's ten Table 2.1-shaped hand-held sequences (fixated patch, IMU, streamed events) |
//! | [`evr_world`] | chapter 3's touching and clearing worlds and the simulated robot behind `hal::Robot` |
//! | [`worlds`] | chapter worlds: [`worlds::jump`], the jumping robot on rapier3d (chapter 3) |
//! | [`flight_benchmark`] | chapter 5's fifteen shaking-flight sequences (fisheye, rolling shutter, corrupted rows) |
//!
//! Conventions (DESIGN.md): world z up; camera frame x right, y down, z forward; SI units
//! in names; `f64` geometry, `f32` pixels. Every random thing takes a seed and the same
//! seed gives the same numbers. Nothing panics on caller input: fallible calls return
//! [`Result`] with an [`Error`].

mod error;
pub mod evr_world;
pub mod flight_benchmark;
pub mod imu;
pub mod render;
pub mod rig;
pub mod robot;
pub mod scene;
pub mod trajectory;
pub mod ttc_sequences;
pub mod worlds;

pub use error::{Error, Result};
pub use imu::{ImuNoise, ImuParams, SimImu};
pub use render::{Region, RenderParams, Renderer};
pub use rig::{PixelFormat, SimCameraParams, TrajectoryRig};
pub use robot::{CommandMode, OmniBase, OmniBaseParams, PanTilt, TouchEvent, TouchPhase};
pub use scene::{Material, Plane, Scene, Solid, camera_looking_at};
pub use trajectory::{Sinusoid, SinusoidTrajectory, Trajectory};
