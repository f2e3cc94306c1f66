//! # embodied-sim
//!
//! Simulated worlds of *embodied* behind the `hal` traits, so chapter code written
//! against `hal` runs unchanged here, on a replayed log, or on a real robot.
//!
//! A first frame: a red square 2 m in front of a pinhole camera, rendered grey with a
//! global shutter; the square's edge lands where the pinhole projection puts it.
//!
//! ```
//! use embodied_core::camera::{Camera, Pinhole};
//! use embodied_core::image::GrayImage;
//! use embodied_sim::{Plane, RenderParams, Renderer, Scene, Shutter, camera_looking_at};
//! use nalgebra::{Isometry3, UnitQuaternion, Vector3};
//!
//! // World z up; the square faces the camera (its normal along world x).
//! let mut scene = Scene::new();
//! let facing_x = UnitQuaternion::from_euler_angles(0.0, std::f64::consts::FRAC_PI_2, 0.0);
//! let square = Isometry3::from_parts(Vector3::new(2.0, 0.0, 1.0).into(), facing_x);
//! scene.add_plane(Plane::flat(square, 1.0, 1.0, [1.0, 0.0, 0.0])?);
//! let eye = camera_looking_at(&Vector3::new(0.0, 0.0, 1.0), &Vector3::new(2.0, 0.0, 1.0), &Vector3::z())?;
//!
//! let camera = Camera::new(80, 60, Pinhole::new(50.0, 50.0, 39.5, 29.5)?)?;
//! let renderer = Renderer::new(camera, RenderParams::default())?;
//! let image: GrayImage = renderer.render(&scene, Shutter::Global(&eye), None, 0)?;
//!
//! // The edge at u = cx + f * 0.5 m / 2 m = 52 px: pixel 51 inside, 53 outside.
//! let red_luma = 0.299;
//! assert!((image[(51, 30)] - red_luma).abs() < 1e-6);
//! assert_eq!(image[(53, 30)], 0.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The generic simulator:
//!
//! | module | what |
//! | --- | --- |
//! | [`scene`] | planes (textured or flat-coloured rectangles) and boxes (solids to touch) |
//! | [`render`] | a supersampling ray caster for pinhole and fisheye cameras: [`Renderer::render_into`] with a [`Shutter`] (global, rolling, exposure), a region, noise and corrupted rows; grey f32 or RGB8 |
//! | [`trajectory`] | 6-DOF trajectories with exact derivatives; hand-held, mobile-robot and flapping-flight generators |
//! | [`imu`] | gyro and accelerometer from a trajectory: gravity, white noise, bias random walk, separate rates, time offset |
//! | [`rig`] | a trajectory-driven camera + IMU behind [`hal::Robot`] (chapter 2's hand-held sensor, chapter 5's flyer) |
//! | [`robot`] | an omnidirectional base with unknown input gain, leaky-integrator acceleration commands, pan-tilt camera and parry contact |
//!
//! The chapter worlds built on it, under [`worlds`]:
//!
//! | module | what |
//! | --- | --- |
//! | [`worlds::ttc`] | chapter 2's ten Table 2.1-shaped hand-held sequences (fixated patch, IMU, streamed events) |
//! | [`worlds::invariance`] | chapter 2's closed loop of Fig. 2.4: delayed, lagged actuator with unknown gain, visual target, IMU and frames |
//! | [`worlds::evr`] | chapter 3's touching and clearing worlds and the simulated robot behind `hal::Robot` |
//! | [`worlds::jump`] | chapter 3's jumping robot on rapier3d: piston legs with a lagged actuator, a gap, a red line on the far platform |
//! | [`worlds::insertion`] | chapter 4's insertion world: quasi-static contact with Coulomb friction, compliant grasp, peg-in-hole assemblies |
//! | [`worlds::flight`] | chapter 5's fifteen shaking-flight sequences (fisheye, rolling shutter, exposure, corrupted rows) |
//!
//! Conventions (DESIGN.md): world z up; camera frame x right, y down, z forward; SI units
//! in names; `f64` geometry, `f32` pixels. Every random thing takes a seed and the same
//! seed gives the same numbers. Nothing panics on caller input: fallible calls return
//! [`Result`] with an [`Error`].

mod error;
pub mod imu;
pub mod imu_errors;
pub mod render;
pub mod rig;
pub mod robot;
pub mod scene;
pub mod trajectory;
pub mod worlds;

pub use error::{Error, Result};
pub use imu::{ImuNoise, ImuParams, SimImu};
pub use imu_errors::{ImuErrors, TurnOnBias};
pub use render::{Pixel, Region, RenderParams, Renderer, Shutter};
pub use rig::{PixelFormat, SimCameraParams, TrajectoryRig};
pub use robot::{CommandMode, OmniBase, OmniBaseParams, PanTilt, TouchEvent, TouchPhase};
pub use scene::{Material, Plane, Scene, Solid, camera_looking_at};
pub use trajectory::{Sinusoid, SinusoidTrajectory, Trajectory};
