//! The traits a procedure drives: sensors, actuators, a clock, and a [`Robot`] that
//! bundles them and advances time.
//!
//! # Timing contract
//!
//! - **The robot owns time.** [`Clock::now_ns`] is the robot's time, in nanoseconds, and
//!   it changes only inside [`Robot::step`]. A procedure never sleeps or reads the wall
//!   clock: it calls `step(dt_ns)`, which returns once the robot's time has advanced by at
//!   least `dt_ns`. A simulator integrates its dynamics over `dt_ns` (as fast as it can),
//!   a real robot blocks until its clock has advanced, a replayed log moves its cursor.
//!   `step` returns the new time, which may exceed `now + dt_ns` (a real robot that was
//!   late, a replay that jumps to its next message); code must use the returned time, not
//!   assume the requested one.
//! - **Commands are held.** A [`Control`] given to [`Actuator::command`] takes effect at
//!   the next `step` and holds (zero-order hold) until the next command.
//! - **Sensors queue.** Each `poll_*` method appends, oldest first, every sample whose
//!   stamp lies after the previous poll's newest one and at or before `now_ns()`. Stamps
//!   of one sensor do not decrease. A sensor may drop samples that were not polled for a
//!   long time (its documented buffer length); it never invents them.
//! - Stamps of samples are measurement times on the robot's clock (a camera frame's
//!   exposure, not its arrival), so sensor latency shows as samples arriving one or more
//!   steps after their stamp.
//!
//! Polling appends to a caller-owned `Vec`, so a loop that clears and reuses its buffers
//! allocates nothing for IMU samples in steady state.

use crate::Result;
use crate::msg::{Control, ImageFrame, ImuSample, Pose, TactileFrame};

/// A source of the robot's time.
pub trait Clock {
    /// The current time (ns) on the robot's clock: the time reached by the last
    /// [`Robot::step`].
    fn now_ns(&self) -> i64;

    /// The current time in seconds (for algorithms, which work in `f64` seconds).
    fn now_s(&self) -> f64 {
        self.now_ns() as f64 * 1e-9
    }
}

/// A camera that delivers time-stamped frames.
pub trait Camera {
    /// The camera's id (the `camera_id` of its frames).
    fn camera_id(&self) -> &str;

    /// Appends every frame taken since the last poll (see the timing contract).
    ///
    /// # Errors
    /// When the device fails ([`crate::Error::Device`]) or its data are unreadable.
    fn poll_frames(&mut self, out: &mut Vec<ImageFrame>) -> Result<()>;

    /// The intrinsics and image size, when known.
    fn calibration(&self) -> Option<embodied_core::camera::Camera> {
        None
    }

    /// The newest frame taken since the last poll, dropping older ones; `None` when there
    /// is none.
    ///
    /// # Errors
    /// As [`Camera::poll_frames`].
    fn latest_frame(&mut self) -> Result<Option<ImageFrame>> {
        let mut frames = Vec::new();
        self.poll_frames(&mut frames)?;
        Ok(frames.pop())
    }
}

/// An inertial measurement unit.
pub trait Imu {
    /// Appends every sample taken since the last poll (see the timing contract).
    ///
    /// # Errors
    /// When the device fails or its data are unreadable.
    fn poll_imu(&mut self, out: &mut Vec<ImuSample>) -> Result<()>;
}

/// Actuators that take a named vector of inputs in embodied units.
pub trait Actuator {
    /// The names the actuators accept, in order (e.g. `["vx", "vy", "wz"]`).
    fn actuator_names(&self) -> &[String];

    /// Sets the command held from the next [`Robot::step`] on.
    ///
    /// # Errors
    /// [`crate::Error::InvalidArgument`] when the command names an unknown actuator or
    /// leaves out one that must be given; [`crate::Error::Device`] when the device fails.
    fn command(&mut self, control: &Control) -> Result<()>;

    /// Commands every actuator to rest (zero input) from the next step on.
    ///
    /// # Errors
    /// When the device fails.
    fn stop(&mut self) -> Result<()>;
}

/// A vision-based tactile sensor.
pub trait TactileSensor {
    /// Appends every frame taken since the last poll (see the timing contract).
    ///
    /// # Errors
    /// When the device fails or its data are unreadable.
    fn poll_tactile(&mut self, out: &mut Vec<TactileFrame>) -> Result<()>;
}

/// A robot: what a procedure needs, behind one object that owns time. The simulator, a
/// replayed log and a real robot all implement it, so a procedure cannot tell them apart.
///
/// Only [`Robot::step`] is required; a robot exposes the devices it has by overriding the
/// accessors, which return `None` by default.
pub trait Robot: Clock {
    /// Advances the robot's time by at least `dt_ns` (> 0), applying the held commands,
    /// and returns the new time (see the timing contract).
    ///
    /// # Errors
    /// [`crate::Error::InvalidArgument`] for `dt_ns <= 0`, [`crate::Error::EndOfData`]
    /// when a replay has run out, [`crate::Error::Device`] when the robot fails.
    fn step(&mut self, dt_ns: i64) -> Result<i64>;

    /// The robot's (main) camera.
    fn camera(&mut self) -> Option<&mut dyn Camera> {
        None
    }

    /// The robot's IMU.
    fn imu(&mut self) -> Option<&mut dyn Imu> {
        None
    }

    /// The robot's actuators.
    fn actuator(&mut self) -> Option<&mut dyn Actuator> {
        None
    }

    /// The robot's tactile sensor.
    fn tactile(&mut self) -> Option<&mut dyn TactileSensor> {
        None
    }

    /// The true pose at `now_ns()`, where it is known (a simulator, a replay with
    /// ground truth); never used by a procedure, only by its evaluation.
    fn ground_truth(&self) -> Option<Pose> {
        None
    }
}
