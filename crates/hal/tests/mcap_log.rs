//! MCAP record/replay: bit-exact round trips, damage tolerance (truncation, CRC mismatch),
//! files without a summary, unknown types and non-monotonic stamps.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;
use std::io::Cursor;

use common::{assert_same, mixed_messages};
use hal::mcap_log::{
    Compression, LogRecord, McapReader, McapRecorder, ReaderOptions, RecorderOptions, Warning,
    collect, read_recording,
};
use hal::ros2::{self, GrayEncoding};
use hal::{Error, ImuSample, Message};
use nalgebra::Vector3;

fn record(messages: &[(String, Message)], options: RecorderOptions) -> Vec<u8> {
    let mut rec = McapRecorder::new(Cursor::new(Vec::new()), options).unwrap();
    for (topic, m) in messages {
        rec.write(topic, m).unwrap();
    }
    rec.finish().unwrap().into_inner()
}

fn read_all(bytes: &[u8]) -> (Vec<LogRecord>, Option<Error>, Vec<Warning>) {
    let mut reader = McapReader::new(Cursor::new(bytes), ReaderOptions::default());
    let mut ok = Vec::new();
    let mut err = None;
    for item in reader.by_ref() {
        match item {
            Ok(r) => ok.push(r),
            Err(e) => err = Some(e),
        }
    }
    (ok, err, reader.warnings().to_vec())
}

fn small_chunks(compression: Compression) -> RecorderOptions {
    RecorderOptions {
        compression,
        chunk_size_bytes: 4096,
        ..RecorderOptions::default()
    }
}

#[test]
fn round_trip_preserves_every_message_bit_for_bit() {
    let messages = mixed_messages(1, 600);
    for compression in [Compression::Zstd, Compression::Lz4, Compression::None] {
        let bytes = record(&messages, small_chunks(compression));
        let (records, err, warnings) = read_all(&bytes);
        assert!(err.is_none(), "{compression:?}: {err:?}");
        assert!(warnings.is_empty(), "{warnings:?}");
        assert_eq!(records.len(), messages.len());
        for ((topic, m), r) in messages.iter().zip(&records) {
            assert_eq!(&r.topic, topic);
            assert_same(m, &r.message);
            assert_eq!(r.log_time_ns, m.stamp_ns());
        }

        // The stored payloads are exactly what encoding the read-back messages gives.
        let stored: Vec<Vec<u8>> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap().data.into_owned())
            .collect();
        for (r, payload) in records.iter().zip(&stored) {
            let again = match &r.message {
                Message::Image(f) => ros2::encode_image(f, GrayEncoding::Float32).unwrap(),
                Message::Tactile(t) => ros2::to_cdr(
                    ros2::IMAGE_TYPE,
                    &ros2::image_to_ros(t.stamp_ns, &t.sensor_id, &t.image, GrayEncoding::Float32)
                        .unwrap(),
                )
                .unwrap(),
                Message::Imu(s) => ros2::encode_imu(s, "imu").unwrap(),
                Message::Pose(p) => ros2::encode_pose(p).unwrap(),
                Message::Control(c) => ros2::encode_control(c).unwrap(),
            };
            assert_eq!(&again, payload);
        }

        // Chunked, indexed, with a summary that counts every message.
        let summary = mcap::Summary::read(&bytes)
            .unwrap()
            .expect("a summary section");
        assert!(
            summary.chunk_indexes.len() > 3,
            "{}",
            summary.chunk_indexes.len()
        );
        let stats = summary.stats.expect("statistics");
        assert_eq!(stats.message_count, messages.len() as u64);
        if let Some(c) = summary.chunk_indexes.first() {
            let expected = match compression {
                Compression::Zstd => "zstd",
                Compression::Lz4 => "lz4",
                Compression::None => "",
            };
            assert_eq!(c.compression, expected);
        }
    }
}

#[test]
fn read_recording_collects_topics_and_metadata_kinds() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("log.mcap");
    let messages = mixed_messages(2, 200);
    let mut rec = McapRecorder::create(&path, RecorderOptions::default()).unwrap();
    for (t, m) in &messages {
        rec.write(t, m).unwrap();
    }
    rec.finish().unwrap();
    let recording = read_recording(&path).unwrap();
    assert_eq!(recording.records.len(), messages.len());
    assert!(
        recording
            .topic("/tactile")
            .all(|m| matches!(m, Message::Tactile(_)))
    );
    assert!(
        recording
            .topic("/imu_raw")
            .all(|m| matches!(m, Message::Imu(s) if s.units == hal::ImuUnits::Unknown))
    );
    assert!(recording.topics().contains(&"/cmd"));
}

#[test]
fn truncated_file_yields_its_intact_messages_then_an_error() {
    let messages = mixed_messages(3, 1000);
    let bytes = record(&messages, small_chunks(Compression::Zstd));
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let data_end = summary
        .chunk_indexes
        .iter()
        .map(|c| c.chunk_start_offset + c.chunk_length)
        .max()
        .unwrap() as usize;
    let mut previous = 0;
    let mut cuts: Vec<usize> = (1..40)
        .map(|i| i * bytes.len() / 40)
        .chain([data_end, 9, 0])
        .collect();
    cuts.sort_unstable();
    for cut in cuts {
        let (records, err, _) = read_all(&bytes[..cut]);
        let Some(Error::Damaged {
            recovered,
            ref reason,
            ..
        }) = err
        else {
            panic!("cut at {cut}: expected Damaged, got {err:?}");
        };
        assert_eq!(recovered, records.len(), "cut at {cut}");
        assert!(!reason.is_empty());
        for ((_, m), r) in messages.iter().zip(&records) {
            assert_same(m, &r.message);
        }
        if cut >= data_end {
            assert_eq!(records.len(), messages.len(), "cut after the data section");
        }
        if cut > bytes.len() / 2 && cut < data_end {
            assert!(
                records.len() > messages.len() / 4,
                "cut at {cut}: {}",
                records.len()
            );
        }
        if cut <= data_end {
            assert!(
                records.len() >= previous,
                "more bytes never give fewer messages"
            );
            previous = records.len();
        }
    }
    // The collecting reader hands the intact part back inside the error.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.mcap");
    std::fs::write(&path, &bytes[..bytes.len() * 2 / 3]).unwrap();
    match read_recording(&path) {
        Err(Error::Damaged {
            recovered,
            partial: Some(partial),
            ..
        }) => {
            assert_eq!(partial.records.len(), recovered);
            assert!(recovered > 0);
        }
        other => panic!("expected Damaged with partial, got {other:?}"),
    }
}

#[test]
fn crc_mismatch_stops_before_the_damaged_chunk() {
    let messages = mixed_messages(4, 800);
    for compression in [Compression::None, Compression::Zstd] {
        let bytes = record(&messages, small_chunks(compression));
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let k = summary.chunk_indexes.len() / 2;
        let chunk = &summary.chunk_indexes[k];
        let start = chunk.chunk_start_offset as usize;
        let end = start + chunk.chunk_length as usize;
        // Messages of the chunks before chunk k: what a file cut at its start holds.
        let (before, _, _) = read_all(&bytes[..start]);
        assert!(!before.is_empty());

        let mut damaged = bytes.clone();
        damaged[end - 20] ^= 0x5a;
        let (records, err, _) = read_all(&damaged);
        let Some(Error::Damaged {
            recovered, reason, ..
        }) = err
        else {
            panic!("{compression:?}: expected Damaged, got {err:?}");
        };
        assert_eq!(recovered, before.len(), "{compression:?}: {reason}");
        assert_eq!(records.len(), before.len());
        if compression == Compression::None {
            assert!(reason.contains("CRC"), "{reason}");
        }
        for ((_, m), r) in messages.iter().zip(&records) {
            assert_same(m, &r.message);
        }
    }
}

#[test]
fn unknown_types_are_skipped_with_warnings_and_stamps_checked() {
    let bytes = foreign_file_bytes();
    let (records, err, warnings) = read_all(&bytes);
    assert!(err.is_none(), "{err:?}");
    assert_eq!(records.len(), 6, "the six IMU samples");
    assert!(records.iter().all(|r| r.topic == "/imu"));
    let unknown: Vec<_> = warnings
        .iter()
        .filter_map(|w| match w {
            Warning::UnknownType { topic, skipped, .. } => Some((topic.as_str(), *skipped)),
            _ => None,
        })
        .collect();
    assert_eq!(unknown, vec![("/chatter", 6), ("/json", 6)]);
    let non_mono = warnings
        .iter()
        .find_map(|w| match w {
            Warning::NonMonotonicStamps {
                count,
                first_index,
                previous_ns,
                stamp_ns,
                ..
            } => Some((*count, *first_index, *previous_ns, *stamp_ns)),
            _ => None,
        })
        .expect("a non-monotonic warning");
    assert_eq!(non_mono, (2, 3, 30, 25));
    assert!(
        warnings
            .iter()
            .any(|w| matches!(w, Warning::Undecodable { skipped: 1, .. }))
    );
    for w in &warnings {
        assert!(!w.to_string().is_empty());
    }
    // collect() returns the same, with the warnings.
    let rec = collect(McapReader::new(
        Cursor::new(&bytes),
        ReaderOptions::default(),
    ))
    .unwrap();
    assert_eq!(rec.records.len(), 6);
    assert_eq!(rec.warnings.len(), warnings.len());
}

/// A file written the way other tools might: no chunks, no summary, channels of types
/// hal does not decode, an IMU whose stamps go backwards once, and a corrupt payload.
fn foreign_file_bytes() -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("foreign.mcap");
    {
        let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        let mut w = mcap::WriteOptions::new()
            .use_chunks(false)
            .emit_summary_records(false)
            .emit_summary_offsets(false)
            .emit_statistics(false)
            .emit_chunk_indexes(false)
            .emit_message_indexes(false)
            .create(file)
            .unwrap();
        write_foreign(&mut w);
        w.finish().unwrap();
    }
    std::fs::read(&path).unwrap()
}

fn write_foreign<W: std::io::Write + std::io::Seek>(w: &mut mcap::Writer<W>) {
    let imu_schema = w
        .add_schema(
            "sensor_msgs/Imu",
            "ros2msg",
            ros2::schema_text(ros2::IMU_TYPE).unwrap().as_bytes(),
        )
        .unwrap();
    let imu = w
        .add_channel(imu_schema, "/imu", "cdr", &BTreeMap::new())
        .unwrap();
    let string_schema = w
        .add_schema("std_msgs/msg/String", "ros2msg", b"string data")
        .unwrap();
    let chatter = w
        .add_channel(string_schema, "/chatter", "cdr", &BTreeMap::new())
        .unwrap();
    let json = w.add_channel(0, "/json", "json", &BTreeMap::new()).unwrap();
    let header = |channel_id, sequence, t: u64| mcap::records::MessageHeader {
        channel_id,
        sequence,
        log_time: t,
        publish_time: t,
    };
    let stamps = [10, 20, 30, 25, 40, 40];
    for (i, t) in stamps.iter().enumerate() {
        let s = ImuSample::si(*t, Vector3::new(i as f64, 0.0, 0.0), Vector3::zeros());
        let data = ros2::encode_imu(&s, "imu").unwrap();
        w.write_to_known_channel(&header(imu, i as u32, 100 + i as u64), &data)
            .unwrap();
        for ch in [chatter, json] {
            w.write_to_known_channel(
                &header(ch, i as u32, 100 + i as u64),
                b"\0\x01\0\0\x01\0\0\0\0",
            )
            .unwrap();
        }
    }
    w.write_to_known_channel(&header(imu, 99, 200), &[0, 1, 0, 0, 7])
        .unwrap();
}

#[test]
fn recorder_rejects_what_cannot_be_stored() {
    let mut rec = McapRecorder::new(Cursor::new(Vec::new()), RecorderOptions::default()).unwrap();
    let imu = Message::Imu(ImuSample::si(5, Vector3::zeros(), Vector3::zeros()));
    rec.write("/imu", &imu).unwrap();
    let pose_on_imu = Message::Pose(hal::Pose {
        stamp_ns: 6,
        frame_id: "w".into(),
        position: Vector3::zeros(),
        orientation: nalgebra::UnitQuaternion::identity(),
    });
    assert!(matches!(
        rec.write("/imu", &pose_on_imu),
        Err(Error::TopicTypeMismatch { .. })
    ));
    let unknown_units = Message::Imu(ImuSample::unknown_units(
        7,
        Vector3::zeros(),
        Vector3::zeros(),
    ));
    assert!(matches!(
        rec.write("/imu", &unknown_units),
        Err(Error::TopicTypeMismatch { .. })
    ));
    let negative = Message::Imu(ImuSample::si(-1, Vector3::zeros(), Vector3::zeros()));
    assert!(matches!(
        rec.write("/imu", &negative),
        Err(Error::StampOutOfRange { .. })
    ));
    assert!(rec.write("", &imu).is_err());
    assert!(
        McapRecorder::new(
            Cursor::new(Vec::new()),
            RecorderOptions {
                chunk_size_bytes: 0,
                ..RecorderOptions::default()
            }
        )
        .is_err()
    );
    // Errors left the recorder usable.
    rec.write("/imu", &imu).unwrap();
    let bytes = rec.finish().unwrap().into_inner();
    assert_eq!(read_all(&bytes).0.len(), 2);
}

#[test]
fn not_an_mcap_file_is_a_clear_error() {
    let (records, err, _) = read_all(b"this is a text file, not a log");
    assert!(records.is_empty());
    let e = err.expect("an error");
    assert!(e.to_string().contains("not an MCAP file"), "{e}");
    let missing = McapReader::open("/nonexistent/dir/log.mcap");
    assert!(matches!(missing, Err(Error::Io { .. })));
}
