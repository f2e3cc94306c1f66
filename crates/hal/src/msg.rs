//! Message types: what sensors produce and actuators take, each stamped with `i64`
//! nanoseconds (DESIGN.md: nanoseconds at the edges, seconds inside algorithms).
//!
//! Stamps are the time the measurement was taken (a frame's exposure, an IMU sample) or
//! the command was issued, on the clock of the [`crate::Clock`] that produced them. They
//! may be negative in memory; MCAP files need them non-negative (see
//! [`crate::mcap_log`]).

use embodied_core::image::{GrayImage, RgbImage};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::{Error, Result};

/// The pixels of a frame: grey levels in `[0, 1]` or 8-bit RGB.
#[derive(Debug, Clone, PartialEq)]
pub enum FrameImage {
    /// `f32` grey levels in `[0, 1]` (the compute type of `embodied-core`).
    Gray(GrayImage),
    /// 8-bit RGB, channels `[r, g, b]`.
    Rgb(RgbImage),
}

impl FrameImage {
    /// Width in pixels.
    pub fn width(&self) -> usize {
        match self {
            FrameImage::Gray(i) => i.width(),
            FrameImage::Rgb(i) => i.width(),
        }
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        match self {
            FrameImage::Gray(i) => i.height(),
            FrameImage::Rgb(i) => i.height(),
        }
    }

    /// The frame as grey levels: a copy of a grey frame, or RGB converted with the
    /// Rec. 601 weights of `embodied-core`.
    pub fn to_gray(&self) -> GrayImage {
        match self {
            FrameImage::Gray(i) => i.clone(),
            FrameImage::Rgb(i) => i.to_gray(),
        }
    }

    /// The frame as 8-bit RGB: an RGB frame as it is, grey levels clamped to `[0, 1]`
    /// and quantized to `round(255 v)` in all three channels.
    pub fn into_rgb(self) -> RgbImage {
        match self {
            FrameImage::Rgb(c) => c,
            FrameImage::Gray(g) => g.map(|v| {
                let b = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
                [b, b, b]
            }),
        }
    }
}

/// One camera image with its stamp and the id of the camera that took it.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageFrame {
    /// Exposure time (ns). For a rolling shutter, the first row's.
    pub stamp_ns: i64,
    /// Which camera (the ROS `header.frame_id`, e.g. `cam0`).
    pub camera_id: String,
    /// The pixels.
    pub image: FrameImage,
}

/// The units of an [`ImuSample`]'s vectors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ImuUnits {
    /// Gyro in rad/s, accelerometer in m/s^2 (what ROS `sensor_msgs/Imu` promises).
    #[default]
    Si,
    /// The sensor's own units, with an unknown scale per axis (raw counts, or an
    /// uncalibrated gain). Embodied estimators that need no metric scale accept these.
    Unknown,
}

/// One IMU sample: angular velocity and specific force (acceleration minus gravity, as
/// an accelerometer measures it) in the IMU frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Sample time (ns).
    pub stamp_ns: i64,
    /// Angular velocity, in rad/s when `units` is [`ImuUnits::Si`].
    pub gyro: Vector3<f64>,
    /// Specific force, in m/s^2 when `units` is [`ImuUnits::Si`].
    pub accel: Vector3<f64>,
    /// The units of `gyro` and `accel`.
    pub units: ImuUnits,
}

impl ImuSample {
    /// A sample in SI units: gyro in rad/s, accelerometer in m/s^2.
    pub fn si(stamp_ns: i64, gyro_rps: Vector3<f64>, accel_mps2: Vector3<f64>) -> Self {
        Self {
            stamp_ns,
            gyro: gyro_rps,
            accel: accel_mps2,
            units: ImuUnits::Si,
        }
    }

    /// A sample in the sensor's own, unknown units.
    pub fn unknown_units(stamp_ns: i64, gyro: Vector3<f64>, accel: Vector3<f64>) -> Self {
        Self {
            stamp_ns,
            gyro,
            accel,
            units: ImuUnits::Unknown,
        }
    }

    /// Angular velocity in rad/s, or `None` when the units are unknown.
    pub fn gyro_rps(&self) -> Option<Vector3<f64>> {
        (self.units == ImuUnits::Si).then_some(self.gyro)
    }

    /// Specific force in m/s^2, or `None` when the units are unknown.
    pub fn accel_mps2(&self) -> Option<Vector3<f64>> {
        (self.units == ImuUnits::Si).then_some(self.accel)
    }
}

/// A command: a named vector of actuator inputs in embodied units (the units of the
/// robot's own action, e.g. the velocity command `u` whose gain `b` is unknown).
///
/// Invariant: as many names as values, every name non-empty, unique and free of commas
/// (the names travel as one comma-separated label in `std_msgs/Float64MultiArray`).
#[derive(Debug, Clone, PartialEq)]
pub struct Control {
    /// When the command was issued (ns).
    pub stamp_ns: i64,
    names: Vec<String>,
    values: Vec<f64>,
}

impl Control {
    /// A command with the given actuator names and values.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when the lengths differ, or a name is empty, repeated
    /// or contains a comma.
    pub fn new(stamp_ns: i64, names: Vec<String>, values: Vec<f64>) -> Result<Self> {
        if names.len() != values.len() {
            return Err(Error::invalid(
                "names/values",
                format!(
                    "{} names for {} values; give one name per actuator input",
                    names.len(),
                    values.len()
                ),
            ));
        }
        for (i, name) in names.iter().enumerate() {
            if name.is_empty() || name.contains(',') {
                return Err(Error::invalid(
                    "names",
                    format!("name {i} ({name:?}) must be non-empty and free of commas"),
                ));
            }
            if names[..i].contains(name) {
                return Err(Error::invalid(
                    "names",
                    format!("name {name:?} appears twice"),
                ));
            }
        }
        Ok(Self {
            stamp_ns,
            names,
            values,
        })
    }

    /// The actuator names, in the order of [`Control::values`].
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The inputs (embodied units), one per name.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The inputs, to change in place (the names stay).
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.values
    }

    /// The input of the named actuator.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.values[i])
    }
}

/// A pose, typically ground truth: the body's position and orientation in the frame
/// `frame_id` (that is, `frame_from_body`). Metres for ground truth from a motion-capture
/// system; a simulator may use any unit it documents.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// When the pose held (ns).
    pub stamp_ns: i64,
    /// The parent frame (ROS `header.frame_id`, e.g. `world`).
    pub frame_id: String,
    /// The body's origin in the parent frame.
    pub position: Vector3<f64>,
    /// The body's orientation: rotates body-frame vectors into the parent frame.
    pub orientation: UnitQuaternion<f64>,
}

impl Pose {
    /// The rigid transform `frame_from_body`.
    pub fn frame_from_body(&self) -> Isometry3<f64> {
        Isometry3::from_parts(Translation3::from(self.position), self.orientation)
    }
}

/// One frame of a vision-based tactile sensor (a GelSight-like gel imaged by a camera):
/// the strain of chapter 4 is measured by registering these frames to the first.
#[derive(Debug, Clone, PartialEq)]
pub struct TactileFrame {
    /// Capture time (ns).
    pub stamp_ns: i64,
    /// Which sensor (e.g. `finger_left`).
    pub sensor_id: String,
    /// The gel image.
    pub image: FrameImage,
}

/// Any of the messages `hal` records and replays.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    /// A camera image.
    Image(ImageFrame),
    /// An IMU sample.
    Imu(ImuSample),
    /// A pose (ground truth).
    Pose(Pose),
    /// An actuator command.
    Control(Control),
    /// A tactile image.
    Tactile(TactileFrame),
}

impl Message {
    /// The message's stamp (ns).
    pub fn stamp_ns(&self) -> i64 {
        match self {
            Message::Image(m) => m.stamp_ns,
            Message::Imu(m) => m.stamp_ns,
            Message::Pose(m) => m.stamp_ns,
            Message::Control(m) => m.stamp_ns,
            Message::Tactile(m) => m.stamp_ns,
        }
    }

    /// The ROS 2 type this message is recorded as.
    pub fn ros_type(&self) -> &'static str {
        match self {
            Message::Image(_) | Message::Tactile(_) => crate::ros2::IMAGE_TYPE,
            Message::Imu(_) => crate::ros2::IMU_TYPE,
            Message::Pose(_) => crate::ros2::POSE_STAMPED_TYPE,
            Message::Control(_) => crate::ros2::FLOAT64_MULTI_ARRAY_TYPE,
        }
    }
}

embodied_core::enum_from!(Message {
    Image(ImageFrame),
    Imu(ImuSample),
    Pose(Pose),
    Control(Control),
    Tactile(TactileFrame),
});

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_rejects_bad_names() {
        let ok = Control::new(0, vec!["vx".into(), "vy".into()], vec![1.0, 2.0]).unwrap();
        assert_eq!(ok.get("vy"), Some(2.0));
        assert!(Control::new(0, vec!["a,b".into()], vec![1.0]).is_err());
        assert!(Control::new(0, vec!["a".into(), "a".into()], vec![1.0, 2.0]).is_err());
        assert!(Control::new(0, vec!["a".into()], vec![]).is_err());
        assert!(Control::new(0, vec![String::new()], vec![1.0]).is_err());
    }

    #[test]
    fn imu_units_gate_si_accessors() {
        let s = ImuSample::unknown_units(1, Vector3::x(), Vector3::y());
        assert_eq!(s.gyro_rps(), None);
        let s = ImuSample::si(1, Vector3::x(), Vector3::y());
        assert_eq!(s.accel_mps2(), Some(Vector3::y()));
    }
}
