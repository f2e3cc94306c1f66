//! The one error type of `hal`.
//!
//! Every fallible function of the crate returns [`Result<T>`]. Variants carry what a
//! caller needs to act on (the file, the line, the topic, how many messages were
//! recovered), and their messages say what was wrong and what to do about it.

use std::path::PathBuf;

embodied_core::crate_error! {
    /// Everything that can go wrong in `hal`. None of these is a panic.
    #[derive(Debug, thiserror::Error)]
    #[non_exhaustive]
    pub enum Error {
        /// Opening, reading or writing a file or folder failed.
        #[error("{path}: {source}")]
        Io {
            /// The file or folder.
            path: PathBuf,
            /// The underlying error.
            #[source]
            source: std::io::Error,
        },

        /// A text file (CSV, TUM, YAML) has a line or field that cannot be understood.
        #[error("{path}:{line}: {reason}")]
        Parse {
            /// The file.
            path: PathBuf,
            /// 1-based line number (0 when the whole file is at fault).
            line: usize,
            /// What was expected there.
            reason: String,
        },

        /// A YAML file is not valid YAML.
        #[error("{path}: not valid YAML: {reason}")]
        Yaml {
            /// The file.
            path: PathBuf,
            /// The parser's message, with line and column.
            reason: String,
        },

        /// A camera calibration uses a distortion model that `embodied-core` has no camera
        /// model for (e.g. `rational_polynomial` with non-zero k4..k6, thin-prism or tilt terms).
        #[error(
            "distortion model `{model}` with coefficients {coefficients:?} has no camera model in embodied-core (supported: pinhole, plumb_bob/radial-tangential with k1 k2 p1 p2 [k3], equidistant/Kannala-Brandt); undistort the images first (e.g. with OpenCV) and use the rectified pinhole intrinsics, or recalibrate with a supported model"
        )]
        UnsupportedDistortion {
            /// The model's name as written in the file.
            model: String,
            /// Its coefficients.
            coefficients: Vec<f64>,
        },

        /// An image file could not be read or written, or its pixels are invalid.
        #[error("image: {0}")]
        Image(#[from] embodied_core::Error),

        /// A CDR payload could not be decoded (or encoded) as the named ROS 2 type.
        #[error("CDR {type_name}: {reason}")]
        Cdr {
            /// The ROS 2 type, e.g. `sensor_msgs/msg/Image`.
            type_name: &'static str,
            /// What was wrong with the bytes or the value.
            reason: String,
        },

        /// A `sensor_msgs/msg/Image` uses a pixel encoding this crate does not convert.
        #[error(
            "image encoding `{encoding}` is not supported (supported: mono8, mono16, 32FC1, 8UC1, 16UC1, rgb8, bgr8, rgba8, bgra8, 8UC3); convert the topic (e.g. image_proc debayer) before replaying it"
        )]
        UnsupportedImageEncoding {
            /// The `encoding` field of the message.
            encoding: String,
        },

        /// A message is inconsistent with itself (e.g. `step * height` exceeds the data).
        #[error("malformed {type_name}: {reason}")]
        Malformed {
            /// The ROS 2 type.
            type_name: &'static str,
            /// What is inconsistent.
            reason: String,
        },

        /// A time stamp cannot be represented where it must go (ROS 2 `int32` seconds, MCAP
        /// unsigned log time).
        #[error("time stamp {stamp_ns} ns cannot be stored: {reason}")]
        StampOutOfRange {
            /// The stamp.
            stamp_ns: i64,
            /// Why.
            reason: &'static str,
        },

        /// A message was written to a topic that already carries another type.
        #[error(
            "topic `{topic}` already carries {existing}, cannot also write {attempted}; use one topic per message type"
        )]
        TopicTypeMismatch {
            /// The topic.
            topic: String,
            /// The type recorded first.
            existing: String,
            /// The type of the rejected message.
            attempted: String,
        },

        /// The MCAP library reported an error while writing, or while opening a file.
        #[error("MCAP: {0}")]
        Mcap(#[from] mcap::McapError),

        /// An MCAP file is damaged (truncated, a CRC mismatch, a corrupt record). Every
        /// intact message before the damage has been delivered (or is in `partial`).
        #[error(
            "MCAP file damaged after {recovered} intact messages: {reason}; the messages before the damage were read, the rest are lost (re-record, or salvage with `mcap recover`)"
        )]
        Damaged {
            /// How many messages were read before the damage.
            recovered: usize,
            /// What the damage is.
            reason: String,
            /// The recording up to the damage, when the error comes from a function that
            /// collects messages ([`crate::mcap_log::read_recording`]); `None` from the
            /// streaming reader, which has already handed out every message.
            partial: Option<Box<crate::mcap_log::Recording>>,
        },

        /// An external program (ffmpeg, ffprobe) is not installed.
        #[error("the program `{program}` was not found on PATH; {hint}")]
        ProgramMissing {
            /// The program's name.
            program: String,
            /// How to get it, or what to do instead.
            hint: &'static str,
        },

        /// An external program ran and failed.
        #[error("`{program}` failed: {reason}")]
        ProgramFailed {
            /// The program.
            program: String,
            /// Its exit status and the last lines of its stderr.
            reason: String,
        },

        /// A device (real or simulated) behind a `hal` trait failed.
        #[error("device `{device}`: {reason}")]
        Device {
            /// The device's name.
            device: String,
            /// What went wrong.
            reason: String,
        },

        /// A replayed log or dataset has no more data to advance to.
        #[error("end of data at {now_ns} ns: the replay has no more messages")]
        EndOfData {
            /// The clock's time when the data ran out.
            now_ns: i64,
        },

        /// A topic of a log yielded none of the messages a caller asked for: it is missing,
        /// carries another type, or every message on it was skipped.
        #[error("{path}: no {wanted} messages on `{topic}`: {reason}; the log's topics: {}", present.join(", "))]
        EmptyTopic {
            /// The log.
            path: PathBuf,
            /// The topic asked for.
            topic: String,
            /// The message type asked for (e.g. `sensor_msgs/msg/Image`).
            wanted: String,
            /// Why none came: the topic is missing, its type, or what was skipped and why.
            reason: String,
            /// Every topic of the log as `name (type, count)`.
            present: Vec<String>,
        },
    }
}

impl Error {
    /// Shorthand for [`Error::Io`].
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// Shorthand for [`Error::Parse`].
    pub(crate) fn parse(path: impl Into<PathBuf>, line: usize, reason: impl Into<String>) -> Self {
        Error::Parse {
            path: path.into(),
            line,
            reason: reason.into(),
        }
    }
}
