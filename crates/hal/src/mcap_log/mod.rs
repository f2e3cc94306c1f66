//! MCAP recording and replay with ROS 2 encodings.
//!
//! [`McapRecorder`] writes chunked, compressed (zstd by default, or lz4) files with a
//! summary and message indexes, profile `ros2`, schema encoding `ros2msg` and message
//! encoding `cdr`, so Foxglove, rosbag2 (`ros2 bag play`) and the Python
//! `mcap-ros2-support` reader open them. Message types (see [`crate::ros2`]):
//!
//! | [`Message`] | ROS 2 type | notes |
//! | --- | --- | --- |
//! | `Image` | `sensor_msgs/msg/Image` | `camera_id` in `header.frame_id`; grey as `32FC1` by default ([`GrayEncoding`]) |
//! | `Tactile` | `sensor_msgs/msg/Image` | channel metadata `embodied.kind = tactile` |
//! | `Imu` | `sensor_msgs/msg/Imu` | unknown units: channel metadata `embodied.imu_units = unknown` |
//! | `Pose` | `geometry_msgs/msg/PoseStamped` | |
//! | `Control` | `std_msgs/msg/Float64MultiArray` | names in the label of one dimension; stamp = log time |
//!
//! [`McapReader`] reads any MCAP file front to back without needing its summary (a robot
//! that lost power leaves none), so bags recorded by `ros2 bag record -s mcap` replay
//! through it. It checks every chunk's CRC before handing out its messages and stops at the
//! first damage (truncation, CRC mismatch, corrupt record) with [`Error::Damaged`], which
//! says how many intact messages came before. Messages of other types are skipped, and
//! stamps that do not increase on a topic are noted; both are reported as [`Warning`]s
//! (returned, never printed).

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, Write};
use std::path::Path;

use mcap::records::MessageHeader;
use mcap::sans_io::LinearReaderOptions;

use crate::msg::{ImuUnits, Message, TactileFrame};
use crate::ros2::{self, GrayEncoding};
use crate::{Error, Result};

mod topic_check;
mod topic_stats;

pub use topic_check::{explain_empty_topic, skipped_summary};
pub use topic_stats::{TopicStats, topic_stats};

/// Channel metadata key that marks image topics carrying [`TactileFrame`]s.
pub const KIND_KEY: &str = "embodied.kind";
/// Channel metadata key that records [`ImuUnits::Unknown`].
pub const IMU_UNITS_KEY: &str = "embodied.imu_units";

/// Chunk compression of a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    /// zstd: smaller files (the `mcap` CLI's and rosbag2's choice).
    #[default]
    Zstd,
    /// lz4: faster to write and read.
    Lz4,
    /// Uncompressed chunks.
    None,
}

/// Options of [`McapRecorder`].
#[derive(Debug, Clone)]
pub struct RecorderOptions {
    /// Chunk compression.
    pub compression: Compression,
    /// Uncompressed bytes per chunk before it is compressed and written (the unit that
    /// power loss can cost). Default 1 MiB.
    pub chunk_size_bytes: u64,
    /// How grey images are encoded. Default [`GrayEncoding::Float32`] (lossless).
    pub gray_encoding: GrayEncoding,
    /// `header.frame_id` of IMU messages. Default `imu`.
    pub imu_frame_id: String,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            compression: Compression::Zstd,
            chunk_size_bytes: 1 << 20,
            gray_encoding: GrayEncoding::Float32,
            imu_frame_id: "imu".to_string(),
        }
    }
}

/// What a topic carries: its ROS type plus how `hal` interprets it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum ChannelKind {
    Image,
    Tactile,
    Imu(ImuUnits),
    Pose,
    Control,
}

impl ChannelKind {
    fn of(message: &Message) -> Self {
        match message {
            Message::Image(_) => ChannelKind::Image,
            Message::Tactile(_) => ChannelKind::Tactile,
            Message::Imu(s) => ChannelKind::Imu(s.units),
            Message::Pose(_) => ChannelKind::Pose,
            Message::Control(_) => ChannelKind::Control,
        }
    }

    fn describe(self) -> String {
        match self {
            ChannelKind::Image => format!("{} (camera images)", ros2::IMAGE_TYPE),
            ChannelKind::Tactile => format!("{} (tactile images)", ros2::IMAGE_TYPE),
            ChannelKind::Imu(u) => format!("{} ({u:?} units)", ros2::IMU_TYPE),
            ChannelKind::Pose => ros2::POSE_STAMPED_TYPE.to_string(),
            ChannelKind::Control => ros2::FLOAT64_MULTI_ARRAY_TYPE.to_string(),
        }
    }

    fn metadata(self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        match self {
            ChannelKind::Tactile => {
                m.insert(KIND_KEY.to_string(), "tactile".to_string());
            }
            ChannelKind::Imu(ImuUnits::Unknown) => {
                m.insert(IMU_UNITS_KEY.to_string(), "unknown".to_string());
            }
            _ => {}
        }
        m
    }
}

/// Writes [`Message`]s to an MCAP file with ROS 2 encodings (see the module doc).
///
/// Call [`McapRecorder::finish`] at the end: it writes the summary and index. A recorder
/// dropped without it still tries to finish (ignoring errors); a process that dies leaves
/// a file that [`McapReader`] reads up to the last complete chunk.
pub struct McapRecorder<W: Write + Seek> {
    writer: mcap::Writer<W>,
    options: RecorderOptions,
    schemas: HashMap<&'static str, u16>,
    channels: HashMap<String, (u16, ChannelKind, u32)>,
}

impl McapRecorder<BufWriter<File>> {
    /// Creates (or truncates) the file at `path` and starts a recording.
    ///
    /// # Errors
    /// [`Error::Io`] when the file cannot be created, [`Error::Mcap`] when the header
    /// cannot be written.
    pub fn create(path: impl AsRef<Path>, options: RecorderOptions) -> Result<Self> {
        let path = path.as_ref();
        let file = File::create(path).map_err(|e| Error::io(path, e))?;
        Self::new(BufWriter::new(file), options)
    }
}

impl<W: Write + Seek> McapRecorder<W> {
    /// Starts a recording into `sink`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a zero chunk size, [`Error::Mcap`] when the header
    /// cannot be written.
    pub fn new(sink: W, options: RecorderOptions) -> Result<Self> {
        if options.chunk_size_bytes == 0 {
            return Err(Error::invalid(
                "chunk_size_bytes",
                "must be positive (1 MiB is a good size)",
            ));
        }
        let compression = match options.compression {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        };
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("embodied-hal/", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            .chunk_size(Some(options.chunk_size_bytes))
            .create(sink)?;
        Ok(Self {
            writer,
            options,
            schemas: HashMap::new(),
            channels: HashMap::new(),
        })
    }

    /// Writes `message` on `topic` with log and publish time equal to its stamp.
    ///
    /// # Errors
    /// As [`McapRecorder::write_at`].
    pub fn write(&mut self, topic: &str, message: &Message) -> Result<()> {
        self.write_at(topic, message.stamp_ns(), message)
    }

    /// Writes `message` on `topic` with log time `log_time_ns` (when it was received;
    /// publish time = its stamp). A [`Control`](crate::Control) has no header, so its
    /// stamp is the log time on reading.
    ///
    /// # Errors
    /// [`Error::StampOutOfRange`] for negative times (MCAP times are unsigned) or a stamp
    /// beyond `int32` seconds, [`Error::TopicTypeMismatch`] when the topic already carries
    /// another kind of message, [`Error::InvalidArgument`] for an empty topic,
    /// [`Error::Mcap`] when writing fails.
    pub fn write_at(&mut self, topic: &str, log_time_ns: i64, message: &Message) -> Result<()> {
        if topic.is_empty() {
            return Err(Error::invalid("topic", "a topic name must not be empty"));
        }
        let unsigned = |ns: i64| {
            u64::try_from(ns).map_err(|_| Error::StampOutOfRange {
                stamp_ns: ns,
                reason: "MCAP log and publish times are unsigned nanoseconds",
            })
        };
        let log_time = unsigned(log_time_ns)?;
        let publish_time = unsigned(message.stamp_ns())?;
        let data = match message {
            Message::Image(f) => ros2::encode_image(f, self.options.gray_encoding)?,
            Message::Tactile(TactileFrame {
                stamp_ns,
                sensor_id,
                image,
            }) => ros2::to_cdr(
                ros2::IMAGE_TYPE,
                &ros2::image_to_ros(*stamp_ns, sensor_id, image, self.options.gray_encoding)?,
            )?,
            Message::Imu(s) => ros2::encode_imu(s, &self.options.imu_frame_id)?,
            Message::Pose(p) => ros2::encode_pose(p)?,
            Message::Control(c) => ros2::encode_control(c)?,
        };
        let kind = ChannelKind::of(message);
        let (channel_id, sequence) = self.channel(topic, kind, message.ros_type())?;
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id,
                sequence,
                log_time,
                publish_time,
            },
            &data,
        )?;
        Ok(())
    }

    /// The channel of `topic` (created on first use) and the next sequence number.
    fn channel(
        &mut self,
        topic: &str,
        kind: ChannelKind,
        type_name: &'static str,
    ) -> Result<(u16, u32)> {
        if let Some((id, existing, seq)) = self.channels.get_mut(topic) {
            if *existing != kind {
                return Err(Error::TopicTypeMismatch {
                    topic: topic.to_string(),
                    existing: existing.describe(),
                    attempted: kind.describe(),
                });
            }
            *seq = seq.wrapping_add(1);
            return Ok((*id, *seq));
        }
        let schema_id = match self.schemas.get(type_name) {
            Some(id) => *id,
            None => {
                let text = ros2::schema_text(type_name).unwrap_or_default();
                let id = self
                    .writer
                    .add_schema(type_name, "ros2msg", text.as_bytes())?;
                self.schemas.insert(type_name, id);
                id
            }
        };
        let id = self
            .writer
            .add_channel(schema_id, topic, "cdr", &kind.metadata())?;
        self.channels.insert(topic.to_string(), (id, kind, 0));
        Ok((id, 0))
    }

    /// Writes the last chunk, the summary (schemas, channels, statistics, chunk indexes)
    /// and the footer, and returns the sink.
    ///
    /// # Errors
    /// [`Error::Mcap`] when writing fails.
    pub fn finish(mut self) -> Result<W> {
        self.writer.finish()?;
        Ok(self.writer.into_inner())
    }
}

/// One message read from a log.
#[derive(Debug, Clone, PartialEq)]
pub struct LogRecord {
    /// The topic.
    pub topic: String,
    /// When the recorder received it (ns).
    pub log_time_ns: i64,
    /// When it was published (ns).
    pub publish_time_ns: i64,
    /// The channel's sequence number.
    pub sequence: u32,
    /// The decoded message.
    pub message: Message,
}

/// Something a reader skipped or noticed; reading went on.
#[derive(Debug, Clone, PartialEq)]
pub enum Warning {
    /// Messages of a type (or message encoding) `hal` does not decode were skipped.
    UnknownType {
        /// The topic.
        topic: String,
        /// The schema name (empty when the channel has no schema).
        schema_name: String,
        /// The channel's message encoding.
        message_encoding: String,
        /// How many messages were skipped.
        skipped: usize,
    },
    /// Messages of a known type whose payload could not be decoded were skipped.
    Undecodable {
        /// The topic.
        topic: String,
        /// The first failure.
        reason: String,
        /// How many messages were skipped.
        skipped: usize,
    },
    /// Stamps on a topic that do not increase strictly.
    NonMonotonicStamps {
        /// The topic.
        topic: String,
        /// How many messages had a stamp at or before the previous one.
        count: usize,
        /// Index (within the topic's decoded messages) of the first of them.
        first_index: usize,
        /// The stamp before it (ns).
        previous_ns: i64,
        /// Its stamp (ns).
        stamp_ns: i64,
    },
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Warning::UnknownType {
                topic,
                schema_name,
                message_encoding,
                skipped,
            } => write!(
                f,
                "skipped {skipped} messages on `{topic}`: type `{schema_name}` ({message_encoding}) is not one hal decodes"
            ),
            Warning::Undecodable {
                topic,
                reason,
                skipped,
            } => write!(
                f,
                "skipped {skipped} undecodable messages on `{topic}` (first: {reason})"
            ),
            Warning::NonMonotonicStamps {
                topic,
                count,
                first_index,
                previous_ns,
                stamp_ns,
            } => write!(
                f,
                "{count} stamps on `{topic}` do not increase (first at message {first_index}: {stamp_ns} ns after {previous_ns} ns); sort or de-duplicate before estimating"
            ),
        }
    }
}

/// Collects warnings, one per (topic, kind), with counts.
#[derive(Debug, Default)]
struct Warnings {
    list: Vec<Warning>,
    unknown: HashMap<String, usize>,
    undecodable: HashMap<String, usize>,
    non_monotonic: HashMap<String, usize>,
}

impl Warnings {
    fn unknown(&mut self, topic: &str, schema_name: &str, message_encoding: &str) {
        Self::count(&mut self.list, &mut self.unknown, topic, || {
            Warning::UnknownType {
                topic: topic.to_string(),
                schema_name: schema_name.to_string(),
                message_encoding: message_encoding.to_string(),
                skipped: 1,
            }
        });
    }

    fn undecodable(&mut self, topic: &str, reason: String) {
        Self::count(&mut self.list, &mut self.undecodable, topic, || {
            Warning::Undecodable {
                topic: topic.to_string(),
                reason,
                skipped: 1,
            }
        });
    }

    fn non_monotonic(&mut self, topic: &str, index: usize, previous_ns: i64, stamp_ns: i64) {
        Self::count(&mut self.list, &mut self.non_monotonic, topic, || {
            Warning::NonMonotonicStamps {
                topic: topic.to_string(),
                count: 1,
                first_index: index,
                previous_ns,
                stamp_ns,
            }
        });
    }

    /// Adds one to the count of `topic`'s warning of this kind (`seen` maps a topic to its
    /// place in `list`), or pushes the topic's `first` warning.
    fn count(
        list: &mut Vec<Warning>,
        seen: &mut HashMap<String, usize>,
        topic: &str,
        first: impl FnOnce() -> Warning,
    ) {
        if let Some(&i) = seen.get(topic) {
            if let Some(
                Warning::UnknownType { skipped: n, .. }
                | Warning::Undecodable { skipped: n, .. }
                | Warning::NonMonotonicStamps { count: n, .. },
            ) = list.get_mut(i)
            {
                *n += 1;
            }
            return;
        }
        seen.insert(topic.to_string(), list.len());
        list.push(first());
    }
}

/// Options of [`McapReader`].
#[derive(Debug, Clone)]
pub struct ReaderOptions {
    /// Largest record or (compressed or decompressed) chunk accepted, in bytes; a larger
    /// one is treated as damage rather than allocated. Default 1 GiB.
    pub record_length_limit: usize,
}

impl Default for ReaderOptions {
    fn default() -> Self {
        Self {
            record_length_limit: 1 << 30,
        }
    }
}

fn linear_options(options: &ReaderOptions) -> LinearReaderOptions {
    LinearReaderOptions::default()
        .with_prevalidate_chunk_crcs(true)
        .with_validate_data_section_crc(true)
        .with_record_length_limit(options.record_length_limit)
}

/// Reads an MCAP file front to back, decoding the four supported ROS 2 types (see the
/// module doc). An iterator of [`LogRecord`]s in file order; after damage it yields one
/// [`Error::Damaged`] and ends.
pub struct McapReader<R: Read> {
    inner: mcap::io::MessageReader<R>,
    recovered: usize,
    warnings: Warnings,
    /// Per topic: (decoded messages, last stamp).
    last_stamp: HashMap<String, (usize, i64)>,
    /// Set after the damage error: nothing more is read.
    done: bool,
}

impl McapReader<BufReader<File>> {
    /// Opens the file at `path`.
    ///
    /// # Errors
    /// [`Error::Io`] when it cannot be opened; [`Error::InvalidArgument`] when it is not
    /// an MCAP file (it does not begin with MCAP's magic bytes).
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let file = open_mcap_file(path)?;
        Ok(Self::new(BufReader::new(file), ReaderOptions::default()))
    }
}

/// The bytes every MCAP file begins (and ends) with.
const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Opens `path` for reading after checking that it begins with [`MCAP_MAGIC`], so that a
/// file of another format is named as such instead of read as a damaged recording.
fn open_mcap_file(path: &Path) -> Result<File> {
    let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut head = [0u8; 8];
    let mut read = 0;
    while read < head.len() {
        match file.read(&mut head[read..]) {
            Ok(0) => break,
            Ok(n) => read += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(Error::io(path, e)),
        }
    }
    if head[..read] != MCAP_MAGIC[..] {
        let what = if read == 0 {
            "is empty".to_string()
        } else {
            "does not begin with MCAP's magic bytes".to_string()
        };
        return Err(Error::InvalidArgument {
            name: "path",
            reason: format!(
                "{} {what}, so it is not an MCAP file; give a .mcap recording (ROS 2: \
                 `ros2 bag record -s mcap`, or `ros2 bag convert` for a .db3 bag)",
                path.display()
            ),
        });
    }
    file.seek(std::io::SeekFrom::Start(0))
        .map_err(|e| Error::io(path, e))?;
    Ok(file)
}

impl<R: Read> McapReader<R> {
    /// Reads from `source`.
    pub fn new(source: R, options: ReaderOptions) -> Self {
        Self {
            inner: mcap::io::MessageReader::new_with_options(source, linear_options(&options)),
            recovered: 0,
            warnings: Warnings::default(),
            last_stamp: HashMap::new(),
            done: false,
        }
    }

    /// How many messages have been decoded and handed out so far.
    pub fn recovered(&self) -> usize {
        self.recovered
    }

    /// The warnings so far (skipped types, undecodable payloads, non-monotonic stamps).
    pub fn warnings(&self) -> &[Warning] {
        &self.warnings.list
    }

    fn decode(&mut self, msg: &mcap::Message<'_>) -> Option<Message> {
        let channel = &msg.channel;
        let topic = channel.topic.as_str();
        let schema_name = channel.schema.as_ref().map_or("", |s| s.name.as_str());
        let known = ros2::canonical_type(schema_name).filter(|_| channel.message_encoding == "cdr");
        let Some(type_name) = known else {
            self.warnings
                .unknown(topic, schema_name, &channel.message_encoding);
            return None;
        };
        let log_time_ns = i64::try_from(msg.log_time).unwrap_or(i64::MAX);
        let meta = |k: &str| channel.metadata.get(k).map(String::as_str);
        let decoded = match type_name {
            ros2::IMAGE_TYPE => ros2::decode_image(&msg.data).map(|f| {
                if meta(KIND_KEY) == Some("tactile") {
                    Message::Tactile(TactileFrame {
                        stamp_ns: f.stamp_ns,
                        sensor_id: f.camera_id,
                        image: f.image,
                    })
                } else {
                    Message::Image(f)
                }
            }),
            ros2::IMU_TYPE => {
                let units = if meta(IMU_UNITS_KEY) == Some("unknown") {
                    ImuUnits::Unknown
                } else {
                    ImuUnits::Si
                };
                ros2::decode_imu(&msg.data, units).map(|(s, _)| Message::Imu(s))
            }
            ros2::POSE_STAMPED_TYPE => ros2::decode_pose(&msg.data).map(Message::Pose),
            _ => ros2::decode_control(&msg.data, log_time_ns).map(Message::Control),
        };
        match decoded {
            Ok(m) => Some(m),
            Err(e) => {
                self.warnings.undecodable(topic, e.to_string());
                None
            }
        }
    }

    fn check_stamp(&mut self, topic: &str, stamp_ns: i64) {
        match self.last_stamp.get_mut(topic) {
            Some((count, last)) => {
                if stamp_ns <= *last {
                    let (index, previous) = (*count, *last);
                    self.warnings
                        .non_monotonic(topic, index, previous, stamp_ns);
                }
                *count += 1;
                *last = stamp_ns;
            }
            None => {
                self.last_stamp.insert(topic.to_string(), (1, stamp_ns));
            }
        }
    }
}

/// The next message of the `mcap` crate's reader, with a panic inside it (it has
/// arithmetic that overflows on some malformed records, found by `fuzz/`'s `mcap_read`)
/// turned into a damage description. The reader must not be used after an `Err`.
fn guarded_next<R: Read>(
    inner: &mut mcap::io::MessageReader<R>,
) -> Option<std::result::Result<mcap::Message<'static>, String>> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| inner.next())) {
        Ok(None) => None,
        Ok(Some(Ok(m))) => Some(Ok(m)),
        Ok(Some(Err(e))) => Some(Err(describe_damage(&e))),
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            Some(Err(format!(
                "a malformed record made the MCAP parser fail ({what})"
            )))
        }
    }
}

impl<R: Read> Iterator for McapReader<R> {
    type Item = Result<LogRecord>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        loop {
            match guarded_next(&mut self.inner)? {
                Ok(msg) => {
                    let Some(message) = self.decode(&msg) else {
                        continue;
                    };
                    let topic = msg.channel.topic.clone();
                    self.check_stamp(&topic, message.stamp_ns());
                    self.recovered += 1;
                    return Some(Ok(LogRecord {
                        topic,
                        log_time_ns: i64::try_from(msg.log_time).unwrap_or(i64::MAX),
                        publish_time_ns: i64::try_from(msg.publish_time).unwrap_or(i64::MAX),
                        sequence: msg.sequence,
                        message,
                    }));
                }
                Err(reason) => {
                    self.done = true;
                    return Some(Err(Error::Damaged {
                        recovered: self.recovered,
                        reason,
                        partial: None,
                    }));
                }
            }
        }
    }
}

fn describe_damage(e: &mcap::McapError) -> String {
    match e {
        mcap::McapError::BadMagic => "bad magic: this is not an MCAP file".to_string(),
        mcap::McapError::UnexpectedEof => {
            "the file ends in the middle of a record (truncated: recording stopped or copy incomplete)".to_string()
        }
        other => other.to_string(),
    }
}

/// Every decoded message of a log, with the reader's warnings.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recording {
    /// The messages, in file order.
    pub records: Vec<LogRecord>,
    /// What was skipped or noticed.
    pub warnings: Vec<Warning>,
}

impl Recording {
    /// The messages of one topic, in file order.
    pub fn topic<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a Message> + 'a {
        self.records
            .iter()
            .filter(move |r| r.topic == topic)
            .map(|r| &r.message)
    }

    /// The topics, in order of first appearance.
    pub fn topics(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for r in &self.records {
            if !out.contains(&r.topic.as_str()) {
                out.push(&r.topic);
            }
        }
        out
    }
}

/// Reads a whole MCAP file into memory.
///
/// # Errors
/// [`Error::Io`] when the file cannot be opened; [`Error::Damaged`] with `partial` holding
/// every message before the damage when the file is truncated or corrupt.
pub fn read_recording(path: impl AsRef<Path>) -> Result<Recording> {
    let reader = McapReader::open(path)?;
    collect(reader)
}

/// Reads every message of `reader` into a [`Recording`] (see [`read_recording`]).
///
/// # Errors
/// [`Error::Damaged`] with `partial` set when the data are damaged.
pub fn collect<R: Read>(mut reader: McapReader<R>) -> Result<Recording> {
    let mut records = Vec::new();
    for item in reader.by_ref() {
        match item {
            Ok(r) => records.push(r),
            Err(Error::Damaged {
                recovered, reason, ..
            }) => {
                let partial = Recording {
                    records,
                    warnings: reader.warnings().to_vec(),
                };
                return Err(Error::Damaged {
                    recovered,
                    reason,
                    partial: Some(Box::new(partial)),
                });
            }
            Err(e) => return Err(e),
        }
    }
    Ok(Recording {
        records,
        warnings: reader.warnings().to_vec(),
    })
}
