//! Bad input never panics: seeded byte mutations of a recorded MCAP file and of CDR
//! payloads go through the reader and the decoders (a quick, deterministic cousin of the
//! cargo-fuzz targets in `fuzz/`). Every message the reader hands out before its error
//! must be one that was recorded.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::io::Cursor;

use common::{Seq, assert_same, mixed_messages};
use hal::mcap_log::{Compression, McapReader, McapRecorder, ReaderOptions, RecorderOptions};
use hal::ros2;
use hal::{Error, ImuUnits, Message};

#[test]
fn mutated_mcap_files_give_intact_messages_then_at_most_one_error() {
    let messages = mixed_messages(11, 300);
    for compression in [Compression::Zstd, Compression::None] {
        let mut rec = McapRecorder::new(
            Cursor::new(Vec::new()),
            RecorderOptions {
                compression,
                chunk_size_bytes: 2048,
                ..RecorderOptions::default()
            },
        )
        .unwrap();
        for (t, m) in &messages {
            rec.write(t, m).unwrap();
        }
        let bytes = rec.finish().unwrap().into_inner();
        let mut rng = Seq(5);
        for round in 0..150 {
            let mut damaged = bytes.clone();
            for _ in 0..1 + round % 3 {
                let at = (rng.next_u64() % damaged.len() as u64) as usize;
                damaged[at] ^= 1 << (rng.next_u64() % 8);
            }
            let options = ReaderOptions {
                record_length_limit: 1 << 22,
            };
            let mut reader = McapReader::new(Cursor::new(&damaged), options);
            let mut errors = 0;
            let mut delivered: Vec<Message> = Vec::new();
            for item in reader.by_ref() {
                match item {
                    Ok(r) => {
                        assert_eq!(errors, 0, "nothing after the error");
                        delivered.push(r.message);
                    }
                    Err(Error::Damaged { recovered, .. }) => {
                        assert_eq!(recovered, delivered.len());
                        errors += 1;
                    }
                    Err(e) => panic!("unexpected error kind {e}"),
                }
            }
            assert!(errors <= 1);
            // Chunks are CRC-checked, so what comes out was recorded (a flipped bit in an
            // uncompressed record outside a chunk could still slip through as a changed
            // stamp; this file has none: every message is in a chunk).
            let recorded: Vec<&Message> = messages.iter().map(|(_, m)| m).collect();
            let mut cursor = 0;
            for m in &delivered {
                while cursor < recorded.len() && recorded[cursor] != m {
                    cursor += 1;
                }
                assert!(
                    cursor < recorded.len(),
                    "round {round}: a message that was never recorded"
                );
                assert_same(recorded[cursor], m);
            }
        }
    }
}

#[test]
fn decoders_survive_truncated_and_mutated_payloads() {
    let messages = mixed_messages(12, 60);
    let mut rng = Seq(9);
    for (_, m) in &messages {
        let payload = match m {
            Message::Image(f) => ros2::encode_image(f, ros2::GrayEncoding::Mono8).unwrap(),
            Message::Imu(s) => ros2::encode_imu(s, "imu").unwrap(),
            Message::Pose(p) => ros2::encode_pose(p).unwrap(),
            Message::Control(c) => ros2::encode_control(c).unwrap(),
            Message::Tactile(_) => continue,
        };
        for cut in 0..payload.len() {
            let p = &payload[..cut];
            let _ = ros2::decode_image(p);
            let _ = ros2::decode_imu(p, ImuUnits::Si);
            let _ = ros2::decode_pose(p);
            let _ = ros2::decode_control(p, 0);
        }
        for _ in 0..40 {
            let mut p = payload.clone();
            let at = (rng.next_u64() % p.len() as u64) as usize;
            p[at] = rng.next_u64() as u8;
            let _ = ros2::decode_image(&p);
            let _ = ros2::decode_imu(&p, ImuUnits::Si);
            let _ = ros2::decode_pose(&p);
            let _ = ros2::decode_control(&p, 0);
        }
    }
}

/// Regression (found by `fuzz/` `mcap_read`): a record inside an uncompressed chunk that
/// claims to be longer than the chunk made the `mcap` crate's reader overflow a
/// subtraction and panic; hal reports it as damage instead.
#[test]
fn record_longer_than_its_chunk_is_damage_not_a_panic() {
    let messages = mixed_messages(13, 100);
    let mut rec = McapRecorder::new(
        Cursor::new(Vec::new()),
        RecorderOptions {
            compression: Compression::None,
            chunk_size_bytes: 2048,
            ..RecorderOptions::default()
        },
    )
    .unwrap();
    for (t, m) in &messages {
        rec.write(t, m).unwrap();
    }
    let mut bytes = rec.finish().unwrap().into_inner();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let start = summary.chunk_indexes[1].chunk_start_offset as usize;
    // Chunk: opcode, length, start, end, uncompressed size, crc (+33), compression "" ,
    // records length (+41), records (+49: first record's opcode, its length at +50).
    assert_eq!(bytes[start], 0x06);
    bytes[start + 33..start + 37].fill(0); // "no CRC", so the chunk is not rejected first
    let records_len = u64::from_le_bytes(bytes[start + 41..start + 49].try_into().unwrap());
    let too_long = records_len + 50;
    bytes[start + 50..start + 58].copy_from_slice(&too_long.to_le_bytes());
    let mut reader = McapReader::new(Cursor::new(&bytes), ReaderOptions::default());
    let results: Vec<_> = reader.by_ref().collect();
    let errors: Vec<_> = results.iter().filter(|r| r.is_err()).collect();
    assert_eq!(errors.len(), 1, "one damage error");
    assert!(matches!(errors[0], Err(Error::Damaged { .. })));
    assert!(results.last().unwrap().is_err(), "the error comes last");
}

#[test]
fn a_file_that_is_not_mcap_is_named_so_and_a_cut_mcap_file_is_damage() {
    use hal::mcap_log::{read_recording, topic_stats};
    let dir = tempfile::tempdir().unwrap();
    let text = dir.path().join("notes.txt");
    std::fs::write(&text, "t,x,y\n0,1,2\n").unwrap();
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    for (path, what) in [
        (&text, "does not begin with MCAP's magic"),
        (&empty, "is empty"),
    ] {
        for err in [
            read_recording(path).unwrap_err(),
            topic_stats(path).unwrap_err(),
            McapReader::open(path).err().unwrap(),
        ] {
            let message = err.to_string();
            assert!(
                matches!(err, Error::InvalidArgument { name: "path", .. }),
                "{message}"
            );
            assert!(message.contains(what), "{message}");
            assert!(message.contains("not an MCAP file"), "{message}");
        }
    }
    // A real recording cut after its magic is still a damaged recording, not another format.
    let mut rec = McapRecorder::new(Cursor::new(Vec::new()), RecorderOptions::default()).unwrap();
    for (t, m) in &mixed_messages(3, 20) {
        rec.write(t, m).unwrap();
    }
    let bytes = rec.finish().unwrap().into_inner();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    assert!(matches!(read_recording(&cut), Err(Error::Damaged { .. })));
    let (_, damage) = topic_stats(&cut).unwrap();
    assert!(damage.is_some());
}

/// An MCAP file with `count` `sensor_msgs/msg/Image` messages on `/cam` whose encoding is
/// `encoding`, written with the `mcap` crate directly (hal's
/// recorder only writes encodings it can read back).
fn log_with_image_encoding(path: &std::path::Path, encoding: &str, count: u32) {
    let mut w = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(path).unwrap(),
    ))
    .unwrap();
    let schema = w.add_schema(ros2::IMAGE_TYPE, "ros2msg", b"").unwrap();
    let cam = w
        .add_channel(schema, "/cam", "cdr", &Default::default())
        .unwrap();
    for i in 0..count {
        let img = ros2::RosImage {
            header: ros2::Header::default(),
            height: 2,
            width: 2,
            encoding: encoding.to_string(),
            is_bigendian: 0,
            step: 4,
            data: vec![0; 8],
        };
        let data = ros2::to_cdr(ros2::IMAGE_TYPE, &img).unwrap();
        let header = mcap::records::MessageHeader {
            channel_id: cam,
            sequence: i,
            log_time: u64::from(i) * 1_000_000,
            publish_time: u64::from(i) * 1_000_000,
        };
        w.write_to_known_channel(&header, &data).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn an_empty_topic_is_explained_with_the_skips_and_the_topics_present() {
    use hal::mcap_log::explain_empty_topic;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("yuv.mcap");
    log_with_image_encoding(&path, "yuv422_yuy2", 3);
    // Every frame undecodable: the count skipped and why.
    let text = explain_empty_topic(&path, "/cam", ros2::IMAGE_TYPE).to_string();
    assert!(
        text.contains("no sensor_msgs/msg/Image messages on `/cam`"),
        "{text}"
    );
    assert!(text.contains("skipped 3"), "{text}");
    assert!(text.contains("yuv422_yuy2"), "{text}");
    assert!(text.contains("/cam (sensor_msgs/msg/Image, 3)"), "{text}");
    // A topic that is not there: said so, and the ones that are listed.
    let err = explain_empty_topic(&path, "/camera/image_raw", ros2::IMAGE_TYPE);
    match &err {
        Error::EmptyTopic {
            reason, present, ..
        } => {
            assert!(
                reason.contains("has no topic `/camera/image_raw`"),
                "{reason}"
            );
            assert_eq!(present, &["/cam (sensor_msgs/msg/Image, 3)"]);
        }
        other => panic!("expected EmptyTopic, got {other}"),
    }
    // A topic of another type.
    let text = explain_empty_topic(&path, "/cam", ros2::IMU_TYPE).to_string();
    assert!(
        text.contains("carries 3 messages of type sensor_msgs/msg/Image"),
        "{text}"
    );
}

#[test]
fn image_data_shorter_than_step_times_height_is_skipped_with_a_reason() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("short.mcap");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(&path).unwrap(),
    ))
    .unwrap();
    let schema = w.add_schema(ros2::IMAGE_TYPE, "ros2msg", b"").unwrap();
    let cam = w
        .add_channel(schema, "/cam", "cdr", &Default::default())
        .unwrap();
    let img = ros2::RosImage {
        height: 4,
        width: 4,
        encoding: "mono8".into(),
        step: 4,
        data: vec![0; 10], // 16 needed
        ..ros2::RosImage::default()
    };
    let data = ros2::to_cdr(ros2::IMAGE_TYPE, &img).unwrap();
    let header = mcap::records::MessageHeader {
        channel_id: cam,
        sequence: 0,
        log_time: 0,
        publish_time: 0,
    };
    w.write_to_known_channel(&header, &data).unwrap();
    w.finish().unwrap();
    let mut reader = McapReader::open(&path).unwrap();
    assert_eq!(reader.by_ref().count(), 0);
    let text = hal::mcap_log::explain_empty_topic(&path, "/cam", ros2::IMAGE_TYPE).to_string();
    assert!(text.contains("skipped 1 undecodable"), "{text}");
}
