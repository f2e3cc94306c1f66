//! # hal
//!
//! The hardware abstraction of *embodied*: what a procedure (touch, jump, insert) drives,
//! and the files real robots leave behind. Chapter code is written once against these
//! traits and runs unchanged on the simulator (`embodied-sim`), on a replayed log, or on
//! a real robot.
//!
//! | module | what |
//! | --- | --- |
//! | [`msg`] | message types with `i64` nanosecond stamps: [`ImageFrame`], [`ImuSample`], [`Control`], [`Pose`], [`TactileFrame`] |
//! | [`traits`] | [`Camera`], [`Imu`], [`Actuator`], [`TactileSensor`], [`Clock`], [`Robot`] and the timing contract |
//! | [`ros2`] | ROS 2 CDR encodings and `ros2msg` schemas of the four message types |
//! | [`mcap_log`] | MCAP recording ([`McapRecorder`]) and replay ([`McapReader`]), damage-tolerant |
//! | [`euroc`] | EuRoC / ASL dataset folders |
//! | [`calib`] | camera intrinsics from ROS `camera_info` YAML and OpenCV FileStorage YAML |
//! | [`tum`] | TUM trajectory files (read and write) |
//! | [`video`] | PNG/JPEG frame folders, and video files through the `ffmpeg` program |
//! | [`info`] | topic statistics of a log or dataset (what `log-info` prints) |
//! | [`replay`] | a recording behind the [`Robot`] trait ([`replay::Replay`]) |
//!
//! Conventions (DESIGN.md): stamps are `i64` nanoseconds (`stamp_ns`); units in names or
//! types; nothing panics on outside input: every fallible call returns [`Result`] with an
//! [`Error`] that says what was wrong and what to do.

pub mod calib;
mod error;
pub mod euroc;
pub mod info;
pub mod mcap_log;
pub mod msg;
pub mod replay;
pub mod ros2;
pub mod traits;
pub mod tum;
pub mod video;

pub use error::{Error, Result};
pub use mcap_log::{McapReader, McapRecorder, Recording};
pub use msg::{Control, FrameImage, ImageFrame, ImuSample, ImuUnits, Message, Pose, TactileFrame};
pub use traits::{Actuator, Camera, Clock, Imu, Robot, TactileSensor};
