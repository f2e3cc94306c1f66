//! # hal
//!
//! The hardware abstraction of *embodied*: what a procedure (touch, jump, insert) drives,
//! and the files real robots leave behind. Chapter code is written once against these
//! traits and runs unchanged on the simulator (`embodied-sim`), on a replayed log, or on
//! a real robot.
//!
//! A recording made and read back in memory: every message returns as it was written.
//!
//! ```
//! use hal::mcap_log::{McapReader, McapRecorder, ReaderOptions, RecorderOptions, collect};
//! use hal::{ImuSample, Message};
//! use nalgebra::Vector3;
//!
//! # fn main() -> hal::Result<()> {
//! let mut recorder = McapRecorder::new(std::io::Cursor::new(Vec::new()), RecorderOptions::default())?;
//! for i in 0..5 {
//!     let gyro_rps = Vector3::new(0.0, 0.1 * i as f64, 0.0);
//!     let sample = ImuSample::si(i * 5_000_000, gyro_rps, Vector3::new(0.0, 0.0, 9.81));
//!     recorder.write("/imu", &Message::Imu(sample))?;
//! }
//! let bytes = recorder.finish()?.into_inner();
//! let recording = collect(McapReader::new(bytes.as_slice(), ReaderOptions::default()))?;
//! let stamps: Vec<i64> = recording.topic("/imu").map(Message::stamp_ns).collect();
//! assert_eq!(stamps, [0, 5_000_000, 10_000_000, 15_000_000, 20_000_000]);
//! # Ok(()) }
//! ```
//!
//! | module | what |
//! | --- | --- |
//! | [`msg`] | message types with `i64` nanosecond stamps: [`ImageFrame`], [`ImuSample`], [`Control`], [`Pose`], [`TactileFrame`] |
//! | [`traits`] | [`Camera`], [`Imu`], [`Actuator`], [`TactileSensor`], [`Clock`], [`Robot`] and the timing contract |
//! | [`ros2`] | ROS 2 CDR encodings and `ros2msg` schemas of the four message types |
//! | [`mcap_log`] | MCAP recording ([`McapRecorder`]) and replay ([`McapReader`]), damage-tolerant |
//! | [`euroc`] | EuRoC / ASL dataset folders |
//! | [`calib`] | camera intrinsics from ROS `camera_info` YAML and OpenCV FileStorage YAML; the undistorted pinhole and `camera_from_body` of a calibration |
//! | [`tum`] | TUM trajectory files (read and write; orientation sequences) |
//! | [`gcsv`] | Gyroflow `.gcsv` gyro logs from estimated orientations |
//! | [`video`] | PNG/JPEG frame folders, video files through the `ffmpeg` program, and [`video::FrameSource`] over both and MCAP image topics |
//! | [`info`] | topic statistics of a log or dataset (what `log-info` prints) |
//! | [`check`] | what to know before trusting a recording: non-finite samples, stamps out of order, gaps, missing files (`log-info --check`) |
//! | [`replay`] | a recording behind the [`Robot`] trait ([`replay::Replay`]) |
//!
//! Conventions (DESIGN.md): stamps are `i64` nanoseconds (`stamp_ns`); units in names or
//! types; nothing panics on outside input: every fallible call returns [`Result`] with an
//! [`Error`] that says what was wrong and what to do.

pub mod calib;
pub mod check;
mod error;
pub mod euroc;
pub mod gcsv;
pub mod info;
pub mod mcap_log;
pub mod msg;
pub mod replay;
pub mod ros2;
mod text;
pub mod traits;
pub mod tum;
pub mod video;

pub use error::{Error, Result};
pub use mcap_log::{McapReader, McapRecorder, Recording};
pub use msg::{Control, FrameImage, ImageFrame, ImuSample, ImuUnits, Message, Pose, TactileFrame};
pub use traits::{Actuator, Camera, Clock, Imu, Robot, TactileSensor};
