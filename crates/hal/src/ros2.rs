//! ROS 2 message encodings: the CDR wire format of `sensor_msgs/msg/Image`,
//! `sensor_msgs/msg/Imu`, `geometry_msgs/msg/PoseStamped` and
//! `std_msgs/msg/Float64MultiArray`, their `ros2msg` schema texts, and conversions to and
//! from the [`crate::msg`] types.
//!
//! A serialized message is a 4-byte encapsulation header (`00 01 00 00` for little-endian
//! CDR, `00 00 00 00` for big-endian) followed by the message in classic CDR (XCDR1), with
//! every primitive aligned to its size relative to the end of the header. This is what
//! rosbag2, Foxglove and `mcap-ros2-support` read and write. The CDR itself is done by
//! the `cdr-encoding` crate (RustDDS's serde implementation), over the structs below; this
//! module adds the header, the schemas and the conversions.
//!
//! Decoding never panics and never allocates more than the payload's size: lengths are
//! checked against the bytes present.

use byteorder::{BigEndian, LittleEndian};
use cdr_encoding::{from_bytes, to_vec};
use embodied_core::image::{GrayImage, Image, RgbImage};
use nalgebra::{Quaternion as NaQuaternion, UnitQuaternion, Vector3 as NaVector3};
use serde::{Deserialize, Serialize};

use crate::msg::{Control, FrameImage, ImageFrame, ImuSample, ImuUnits, Pose};
use crate::{Error, Result};

/// ROS 2 type name of images.
pub const IMAGE_TYPE: &str = "sensor_msgs/msg/Image";
/// ROS 2 type name of IMU samples.
pub const IMU_TYPE: &str = "sensor_msgs/msg/Imu";
/// ROS 2 type name of stamped poses.
pub const POSE_STAMPED_TYPE: &str = "geometry_msgs/msg/PoseStamped";
/// ROS 2 type name of control vectors.
pub const FLOAT64_MULTI_ARRAY_TYPE: &str = "std_msgs/msg/Float64MultiArray";

const SEPARATOR: &str =
    "================================================================================\n";

const TIME_DEF: &str = "int32 sec\nuint32 nanosec\n";
const HEADER_DEF: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const QUATERNION_DEF: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const VECTOR3_DEF: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const POINT_DEF: &str = "float64 x\nfloat64 y\nfloat64 z\n";

fn dependency(name: &str, def: &str) -> String {
    format!("{SEPARATOR}MSG: {name}\n{def}")
}

/// The `ros2msg` schema text (the message definition followed by its dependencies, as
/// rosbag2 writes it) of one of the four supported types, or `None` for another name.
pub fn schema_text(type_name: &str) -> Option<String> {
    let header = || {
        dependency("std_msgs/Header", HEADER_DEF) + &dependency("builtin_interfaces/Time", TIME_DEF)
    };
    Some(match type_name {
        IMAGE_TYPE => format!(
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n{}",
            header()
        ),
        IMU_TYPE => format!(
            "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n{}{}{}",
            header(),
            dependency("geometry_msgs/Quaternion", QUATERNION_DEF),
            dependency("geometry_msgs/Vector3", VECTOR3_DEF)
        ),
        POSE_STAMPED_TYPE => format!(
            "std_msgs/Header header\ngeometry_msgs/Pose pose\n{}{}{}{}",
            header(),
            dependency(
                "geometry_msgs/Pose",
                "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"
            ),
            dependency("geometry_msgs/Point", POINT_DEF),
            dependency("geometry_msgs/Quaternion", QUATERNION_DEF)
        ),
        FLOAT64_MULTI_ARRAY_TYPE => format!(
            "std_msgs/MultiArrayLayout layout\nfloat64[] data\n{}{}",
            dependency(
                "std_msgs/MultiArrayLayout",
                "std_msgs/MultiArrayDimension[] dim\nuint32 data_offset\n"
            ),
            dependency(
                "std_msgs/MultiArrayDimension",
                "string label\nuint32 size\nuint32 stride\n"
            )
        ),
        _ => return None,
    })
}

/// The canonical type name (`pkg/msg/Name`) of a schema name, accepting the short form
/// `pkg/Name` that some tools write.
pub fn canonical_type(name: &str) -> Option<&'static str> {
    [
        IMAGE_TYPE,
        IMU_TYPE,
        POSE_STAMPED_TYPE,
        FLOAT64_MULTI_ARRAY_TYPE,
    ]
    .into_iter()
    .find(|t| *t == name || t.replacen("/msg/", "/", 1) == name)
}

/// The byte order named by an encapsulation header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Endian {
    /// `00 01`: little-endian CDR.
    Little,
    /// `00 00`: big-endian CDR.
    Big,
}

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second (`< 1e9` when well formed).
    pub nanosec: u32,
}

impl Time {
    /// The time of a nanosecond stamp (seconds rounded down, so negative stamps work).
    ///
    /// # Errors
    /// [`Error::StampOutOfRange`] when the seconds do not fit `int32` (beyond 2038).
    pub fn from_ns(stamp_ns: i64) -> Result<Self> {
        let sec = stamp_ns.div_euclid(1_000_000_000);
        let nanosec = stamp_ns.rem_euclid(1_000_000_000) as u32;
        let sec = i32::try_from(sec).map_err(|_| Error::StampOutOfRange {
            stamp_ns,
            reason: "ROS 2 time has int32 seconds (1901..2038)",
        })?;
        Ok(Self { sec, nanosec })
    }

    /// The stamp in nanoseconds.
    pub fn to_ns(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    /// Measurement time.
    pub stamp: Time,
    /// Frame (or sensor) id.
    pub frame_id: String,
}

/// `sensor_msgs/msg/Image`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RosImage {
    /// Stamp and camera frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (`mono8`, `rgb8`, `32FC1`, ...).
    pub encoding: String,
    /// 1 when multi-byte pixels are big-endian.
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// `step * height` bytes of pixels.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `geometry_msgs/msg/Vector3` (and `geometry_msgs/msg/Point`, which has the same
/// layout).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `sensor_msgs/msg/Imu`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RosImu {
    /// Stamp and IMU frame.
    pub header: Header,
    /// Orientation estimate (unused by `hal`: covariance `[-1, 0, ...]`).
    pub orientation: Quaternion,
    /// Row-major 3x3; element 0 is -1 when there is no orientation estimate.
    pub orientation_covariance: [f64; 9],
    /// rad/s.
    pub angular_velocity: Vector3,
    /// Row-major 3x3 (all zero: unknown).
    pub angular_velocity_covariance: [f64; 9],
    /// m/s^2.
    pub linear_acceleration: Vector3,
    /// Row-major 3x3 (all zero: unknown).
    pub linear_acceleration_covariance: [f64; 9],
}

/// `geometry_msgs/msg/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RosPose {
    /// Position (a `geometry_msgs/Point`).
    pub position: Vector3,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// The pose.
    pub pose: RosPose,
}

/// `std_msgs/msg/MultiArrayDimension`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    /// Label (for a [`Control`]: the comma-separated actuator names).
    pub label: String,
    /// Size of this dimension.
    pub size: u32,
    /// Stride of this dimension.
    pub stride: u32,
}

/// `std_msgs/msg/MultiArrayLayout`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    /// Dimensions, outermost first.
    pub dim: Vec<MultiArrayDimension>,
    /// Offset of the first element in `data`.
    pub data_offset: u32,
}

/// `std_msgs/msg/Float64MultiArray`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Float64MultiArray {
    /// Shape.
    pub layout: MultiArrayLayout,
    /// Values.
    pub data: Vec<f64>,
}

/// Serializes a value as little-endian CDR with its encapsulation header.
///
/// # Errors
/// [`Error::Cdr`] when the serializer refuses the value.
pub fn to_cdr<T: Serialize>(type_name: &'static str, value: &T) -> Result<Vec<u8>> {
    let body = to_vec::<T, LittleEndian>(value).map_err(|e| Error::Cdr {
        type_name,
        reason: e.to_string(),
    })?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Deserializes a CDR payload (encapsulation header first; either byte order).
///
/// # Errors
/// [`Error::Cdr`] when the header is missing or not plain CDR, or the bytes do not hold a
/// `T`.
pub fn from_cdr<'de, T: Deserialize<'de>>(type_name: &'static str, bytes: &'de [u8]) -> Result<T> {
    let err = |reason: String| Error::Cdr { type_name, reason };
    let Some((header, body)) = bytes.split_first_chunk::<4>() else {
        return Err(err(format!(
            "{} bytes is too short for the 4-byte encapsulation header",
            bytes.len()
        )));
    };
    let endian = match (header[0], header[1]) {
        (0x00, 0x01) => Endian::Little,
        (0x00, 0x00) => Endian::Big,
        (a, b) => {
            return Err(err(format!(
                "encapsulation {a:02x} {b:02x} is not plain CDR (00 00 or 00 01); XCDR2 and parameter lists are not supported"
            )));
        }
    };
    let decoded = match endian {
        Endian::Little => from_bytes::<T, LittleEndian>(body),
        Endian::Big => from_bytes::<T, BigEndian>(body),
    };
    decoded
        .map(|(value, _consumed)| value)
        .map_err(|e| err(e.to_string()))
}

/// How grey frames are written into `sensor_msgs/msg/Image`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GrayEncoding {
    /// `32FC1`: the `f32` values bit for bit (lossless; Foxglove shows it scaled).
    #[default]
    Float32,
    /// `mono8`: `round(255 v)` after clamping to `[0, 1]` (what cameras publish).
    Mono8,
    /// `mono16`: `round(65535 v)` after clamping to `[0, 1]`.
    Mono16,
}

/// A `sensor_msgs/msg/Image` of a frame (little-endian pixels, rows unpadded).
///
/// # Errors
/// [`Error::StampOutOfRange`] for a stamp beyond `int32` seconds, [`Error::InvalidArgument`]
/// for an image too large for `uint32` sizes.
pub fn image_to_ros(
    stamp_ns: i64,
    frame_id: &str,
    image: &FrameImage,
    gray: GrayEncoding,
) -> Result<RosImage> {
    let (w, h) = (image.width(), image.height());
    let (encoding, bpp, data): (&str, usize, Vec<u8>) = match image {
        FrameImage::Rgb(img) => ("rgb8", 3, img.as_slice().as_flattened().to_vec()),
        FrameImage::Gray(img) => match gray {
            GrayEncoding::Float32 => (
                "32FC1",
                4,
                img.as_slice()
                    .iter()
                    .flat_map(|v| v.to_le_bytes())
                    .collect(),
            ),
            GrayEncoding::Mono8 => (
                "mono8",
                1,
                img.as_slice()
                    .iter()
                    .map(|&v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
                    .collect(),
            ),
            GrayEncoding::Mono16 => (
                "mono16",
                2,
                img.as_slice()
                    .iter()
                    .flat_map(|&v| ((v.clamp(0.0, 1.0) * 65535.0).round() as u16).to_le_bytes())
                    .collect(),
            ),
        },
    };
    let too_big = || Error::invalid("image", format!("{w} x {h} pixels exceed uint32 sizes"));
    Ok(RosImage {
        header: Header {
            stamp: Time::from_ns(stamp_ns)?,
            frame_id: frame_id.to_string(),
        },
        height: u32::try_from(h).map_err(|_| too_big())?,
        width: u32::try_from(w).map_err(|_| too_big())?,
        encoding: encoding.to_string(),
        is_bigendian: 0,
        step: u32::try_from(w * bpp).map_err(|_| too_big())?,
        data,
    })
}

/// The pixels of a `sensor_msgs/msg/Image`: grey encodings (`mono8`, `8UC1`, `mono16`,
/// `16UC1`, `32FC1`) as [`FrameImage::Gray`] (integers scaled to `[0, 1]`, floats as they
/// are), colour ones (`rgb8`, `8UC3`, `bgr8`, `rgba8`, `bgra8`) as [`FrameImage::Rgb`]
/// (alpha dropped). Row padding (`step` larger than a row) is skipped.
///
/// # Errors
/// [`Error::UnsupportedImageEncoding`] for another encoding, [`Error::Malformed`] when
/// the sizes are zero or `step * height` exceeds the data.
pub fn image_from_ros(msg: &RosImage) -> Result<FrameImage> {
    let malformed = |reason: String| Error::Malformed {
        type_name: IMAGE_TYPE,
        reason,
    };
    let enc = msg.encoding.as_str();
    let bpp: usize = match enc {
        "mono8" | "8UC1" => 1,
        "mono16" | "16UC1" => 2,
        "32FC1" => 4,
        "rgb8" | "bgr8" | "8UC3" => 3,
        "rgba8" | "bgra8" => 4,
        _ => {
            return Err(Error::UnsupportedImageEncoding {
                encoding: msg.encoding.clone(),
            });
        }
    };
    let (w, h, step) = (msg.width as usize, msg.height as usize, msg.step as usize);
    if w == 0 || h == 0 {
        return Err(malformed(format!("image of {w} x {h} pixels")));
    }
    let row_bytes = w
        .checked_mul(bpp)
        .ok_or_else(|| malformed(format!("width {w} overflows")))?;
    if step < row_bytes {
        return Err(malformed(format!(
            "step {step} is smaller than width {w} x {bpp} bytes"
        )));
    }
    let needed = step
        .checked_mul(h - 1)
        .and_then(|n| n.checked_add(row_bytes))
        .ok_or_else(|| malformed(format!("step {step} x height {h} overflows")))?;
    if msg.data.len() < needed {
        return Err(malformed(format!(
            "{} data bytes, but {w} x {h} pixels with step {step} need {needed}",
            msg.data.len()
        )));
    }
    let big = msg.is_bigendian != 0;
    let rows = (0..h).map(|y| &msg.data[y * step..y * step + row_bytes]);
    let image = match enc {
        "mono8" | "8UC1" => {
            FrameImage::Gray(gray_from_rows(w, h, rows, 1, |p| f32::from(p[0]) / 255.0)?)
        }
        "mono16" | "16UC1" => FrameImage::Gray(gray_from_rows(w, h, rows, 2, |p| {
            let v = if big {
                u16::from_be_bytes([p[0], p[1]])
            } else {
                u16::from_le_bytes([p[0], p[1]])
            };
            f32::from(v) / 65535.0
        })?),
        "32FC1" => FrameImage::Gray(gray_from_rows(w, h, rows, 4, |p| {
            let b = [p[0], p[1], p[2], p[3]];
            if big {
                f32::from_be_bytes(b)
            } else {
                f32::from_le_bytes(b)
            }
        })?),
        _ => {
            let order: fn(&[u8]) -> [u8; 3] = match enc {
                "bgr8" | "bgra8" => |p| [p[2], p[1], p[0]],
                _ => |p| [p[0], p[1], p[2]],
            };
            let data: Vec<[u8; 3]> = rows.flat_map(|r| r.chunks_exact(bpp).map(order)).collect();
            FrameImage::Rgb(RgbImage::from_vec(w, h, data)?)
        }
    };
    Ok(image)
}

fn gray_from_rows<'a>(
    w: usize,
    h: usize,
    rows: impl Iterator<Item = &'a [u8]>,
    bpp: usize,
    f: impl Fn(&[u8]) -> f32,
) -> Result<GrayImage> {
    let data: Vec<f32> = rows.flat_map(|r| r.chunks_exact(bpp).map(&f)).collect();
    Ok(Image::from_vec(w, h, data)?)
}

/// Encodes an [`ImageFrame`] (its `camera_id` becomes `header.frame_id`).
///
/// # Errors
/// As [`image_to_ros`] and [`to_cdr`].
pub fn encode_image(frame: &ImageFrame, gray: GrayEncoding) -> Result<Vec<u8>> {
    to_cdr(
        IMAGE_TYPE,
        &image_to_ros(frame.stamp_ns, &frame.camera_id, &frame.image, gray)?,
    )
}

/// Decodes a `sensor_msgs/msg/Image` payload into an [`ImageFrame`].
///
/// # Errors
/// As [`from_cdr`] and [`image_from_ros`].
pub fn decode_image(bytes: &[u8]) -> Result<ImageFrame> {
    let msg: RosImage = from_cdr(IMAGE_TYPE, bytes)?;
    Ok(ImageFrame {
        stamp_ns: msg.header.stamp.to_ns(),
        camera_id: msg.header.frame_id.clone(),
        image: image_from_ros(&msg)?,
    })
}

fn vec3(v: &NaVector3<f64>) -> Vector3 {
    Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn na_vec3(v: &Vector3) -> NaVector3<f64> {
    NaVector3::new(v.x, v.y, v.z)
}

/// Encodes an [`ImuSample`] as `sensor_msgs/msg/Imu` in frame `frame_id` (no orientation:
/// `orientation_covariance[0] = -1`; other covariances zero, meaning unknown). The units
/// are not in the message (ROS promises SI); the MCAP writer records
/// [`ImuUnits::Unknown`] in the channel's metadata.
///
/// # Errors
/// As [`Time::from_ns`] and [`to_cdr`].
pub fn encode_imu(sample: &ImuSample, frame_id: &str) -> Result<Vec<u8>> {
    let mut orientation_covariance = [0.0; 9];
    orientation_covariance[0] = -1.0;
    let msg = RosImu {
        header: Header {
            stamp: Time::from_ns(sample.stamp_ns)?,
            frame_id: frame_id.to_string(),
        },
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        },
        orientation_covariance,
        angular_velocity: vec3(&sample.gyro),
        angular_velocity_covariance: [0.0; 9],
        linear_acceleration: vec3(&sample.accel),
        linear_acceleration_covariance: [0.0; 9],
    };
    to_cdr(IMU_TYPE, &msg)
}

/// Decodes a `sensor_msgs/msg/Imu` payload; returns the sample (in `units`) and its
/// `frame_id`.
///
/// # Errors
/// As [`from_cdr`].
pub fn decode_imu(bytes: &[u8], units: ImuUnits) -> Result<(ImuSample, String)> {
    let msg: RosImu = from_cdr(IMU_TYPE, bytes)?;
    Ok((
        ImuSample {
            stamp_ns: msg.header.stamp.to_ns(),
            gyro: na_vec3(&msg.angular_velocity),
            accel: na_vec3(&msg.linear_acceleration),
            units,
        },
        msg.header.frame_id,
    ))
}

/// Encodes a [`Pose`] as `geometry_msgs/msg/PoseStamped`.
///
/// # Errors
/// As [`Time::from_ns`] and [`to_cdr`].
pub fn encode_pose(pose: &Pose) -> Result<Vec<u8>> {
    let q = pose.orientation.quaternion();
    let msg = PoseStamped {
        header: Header {
            stamp: Time::from_ns(pose.stamp_ns)?,
            frame_id: pose.frame_id.clone(),
        },
        pose: RosPose {
            position: vec3(&pose.position),
            orientation: Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        },
    };
    to_cdr(POSE_STAMPED_TYPE, &msg)
}

/// Decodes a `geometry_msgs/msg/PoseStamped` payload. The quaternion is taken as written
/// when it is unit to 1e-6 (so a round trip is exact) and normalized otherwise.
///
/// # Errors
/// As [`from_cdr`]; [`Error::Malformed`] for a zero or non-finite quaternion.
pub fn decode_pose(bytes: &[u8]) -> Result<Pose> {
    let msg: PoseStamped = from_cdr(POSE_STAMPED_TYPE, bytes)?;
    let o = msg.pose.orientation;
    let q = NaQuaternion::new(o.w, o.x, o.y, o.z);
    let norm = q.norm();
    if !norm.is_finite() || norm < 1e-12 {
        return Err(Error::Malformed {
            type_name: POSE_STAMPED_TYPE,
            reason: format!(
                "orientation ({}, {}, {}, {}) is not a rotation",
                o.x, o.y, o.z, o.w
            ),
        });
    }
    let orientation = if (norm - 1.0).abs() < 1e-6 {
        UnitQuaternion::new_unchecked(q)
    } else {
        UnitQuaternion::new_normalize(q)
    };
    Ok(Pose {
        stamp_ns: msg.header.stamp.to_ns(),
        frame_id: msg.header.frame_id,
        position: na_vec3(&msg.pose.position),
        orientation,
    })
}

/// Encodes a [`Control`] as `std_msgs/msg/Float64MultiArray`: one dimension whose label
/// is the comma-separated actuator names. The message has no header; its stamp travels as
/// the MCAP log time.
///
/// # Errors
/// As [`to_cdr`]; [`Error::InvalidArgument`] for more than `u32::MAX` values.
pub fn encode_control(control: &Control) -> Result<Vec<u8>> {
    let n = u32::try_from(control.values().len())
        .map_err(|_| Error::invalid("control", "more than u32::MAX values"))?;
    let msg = Float64MultiArray {
        layout: MultiArrayLayout {
            dim: vec![MultiArrayDimension {
                label: control.names().join(","),
                size: n,
                stride: n,
            }],
            data_offset: 0,
        },
        data: control.values().to_vec(),
    };
    to_cdr(FLOAT64_MULTI_ARRAY_TYPE, &msg)
}

/// Decodes a `std_msgs/msg/Float64MultiArray` payload as a [`Control`] stamped
/// `stamp_ns`. The names come from the label of a single dimension when it lists one name
/// per value (as [`encode_control`] writes); otherwise they are `u0, u1, ...`, and the
/// values start at `data_offset`.
///
/// # Errors
/// As [`from_cdr`]; [`Error::Malformed`] when `data_offset` exceeds the data.
pub fn decode_control(bytes: &[u8], stamp_ns: i64) -> Result<Control> {
    let msg: Float64MultiArray = from_cdr(FLOAT64_MULTI_ARRAY_TYPE, bytes)?;
    let offset = msg.layout.data_offset as usize;
    if offset > msg.data.len() {
        return Err(Error::Malformed {
            type_name: FLOAT64_MULTI_ARRAY_TYPE,
            reason: format!("data_offset {offset} exceeds the {} values", msg.data.len()),
        });
    }
    let values = msg.data[offset..].to_vec();
    let from_label = match msg.layout.dim.as_slice() {
        [d] if values.is_empty() && d.label.is_empty() => Some(Vec::new()),
        [d] if !d.label.is_empty() => {
            let names: Vec<String> = d.label.split(',').map(str::to_string).collect();
            (names.len() == values.len()).then_some(names)
        }
        _ => None,
    };
    let generated = || (0..values.len()).map(|i| format!("u{i}")).collect();
    let names = from_label.unwrap_or_else(generated);
    match Control::new(stamp_ns, names, values.clone()) {
        Ok(c) => Ok(c),
        // A label with repeated or empty names: fall back to generated ones.
        Err(_) => Control::new(stamp_ns, generated(), values),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_round_trips_negative_and_positive_stamps() {
        for ns in [
            0,
            1,
            -1,
            1_500_000_000,
            -1_500_000_001,
            1_700_000_000_123_456_789,
        ] {
            assert_eq!(Time::from_ns(ns).unwrap().to_ns(), ns);
        }
        assert!(Time::from_ns(i64::MAX).is_err());
    }

    #[test]
    fn cdr_layout_of_header_matches_ros() {
        // stamp (8 bytes), frame_id length 4 + "ab\0", as rosidl/fastcdr write it.
        let bytes = to_cdr(
            "std_msgs/msg/Header",
            &Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: "ab".into(),
            },
        )
        .unwrap();
        assert_eq!(
            bytes,
            [
                0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0
            ]
        );
        let back: Header = from_cdr("std_msgs/msg/Header", &bytes).unwrap();
        assert_eq!(back.frame_id, "ab");
    }

    #[test]
    fn big_endian_payload_decodes() {
        let mut bytes = vec![0, 0, 0, 0];
        bytes.extend_from_slice(&7i32.to_be_bytes());
        bytes.extend_from_slice(&9u32.to_be_bytes());
        bytes.extend_from_slice(&1u32.to_be_bytes());
        bytes.push(0);
        let h: Header = from_cdr("std_msgs/msg/Header", &bytes).unwrap();
        assert_eq!(h.stamp, Time { sec: 7, nanosec: 9 });
        assert_eq!(h.frame_id, "");
    }

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        assert!(decode_image(&[]).is_err());
        assert!(decode_image(&[0, 1, 0, 0, 0xff, 0xff, 0xff, 0xff]).is_err());
        assert!(decode_image(&[0, 7, 0, 0, 0, 0, 0, 0]).is_err());
        // A sequence length of 4 G with no bytes behind it.
        let mut bytes = vec![0, 1, 0, 0];
        bytes.extend_from_slice(&[0u8; 8]);
        bytes.extend_from_slice(&u32::MAX.to_le_bytes());
        assert!(decode_control(&bytes, 0).is_err());
    }

    #[test]
    fn bgr_and_padded_rows_convert() {
        let msg = RosImage {
            height: 2,
            width: 1,
            encoding: "bgr8".into(),
            step: 4,
            data: vec![1, 2, 3, 99, 4, 5, 6],
            ..Default::default()
        };
        let FrameImage::Rgb(img) = image_from_ros(&msg).unwrap() else {
            panic!("expected RGB")
        };
        assert_eq!(img.as_slice(), &[[3, 2, 1], [6, 5, 4]]);
        let short = RosImage {
            data: vec![1, 2, 3],
            ..msg
        };
        assert!(matches!(
            image_from_ros(&short),
            Err(Error::Malformed { .. })
        ));
    }

    #[test]
    fn schemas_exist_for_the_four_types_and_short_names_resolve() {
        for t in [
            IMAGE_TYPE,
            IMU_TYPE,
            POSE_STAMPED_TYPE,
            FLOAT64_MULTI_ARRAY_TYPE,
        ] {
            assert!(schema_text(t).unwrap().contains('\n'));
        }
        assert_eq!(canonical_type("sensor_msgs/Image"), Some(IMAGE_TYPE));
        assert_eq!(canonical_type("sensor_msgs/msg/CameraInfo"), None);
    }
}
