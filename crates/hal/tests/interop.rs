//! Interop with the reference Python implementation (`mcap` + `mcap-ros2-support`): a bag
//! their writer makes is read by hal, and a bag hal records is read by their reader, field
//! by field and bit for bit. Runs `tests/interop.py`; skips with a message only when
//! python3 or the packages are missing on a developer machine (under CI, where `.ci/run`
//! installs them, missing packages fail the test).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::Path;
use std::process::Command;

use common::mixed_messages;
use hal::mcap_log::{McapRecorder, RecorderOptions};
use hal::{FrameImage, McapReader, Message};
use serde_json::Value;

const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/interop.py");

/// `true` when python3 with both packages is available; prints why not otherwise, and
/// panics under CI, which must run this test for real.
fn python_ready() -> bool {
    let probe = Command::new("python3")
        .args(["-c", "import mcap, mcap_ros2"])
        .output();
    let problem = match probe {
        Ok(out) if out.status.success() => return true,
        Ok(out) => format!(
            "the Python packages are missing ({}); `pip install mcap==1.6.0 mcap-ros2-support==0.6.0`",
            String::from_utf8_lossy(&out.stderr).trim()
        ),
        Err(e) => format!("python3 could not be run ({e})"),
    };
    assert!(
        std::env::var_os("CI").is_none(),
        "interop test cannot run under CI: {problem}"
    );
    println!("SKIPPED interop test: {problem}");
    false
}

fn run_script(mode: &str, path: &Path) -> Value {
    let out = Command::new("python3")
        .arg(SCRIPT)
        .arg(mode)
        .arg(path)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "interop.py {mode} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("interop.py prints JSON")
}

fn f64_bits(v: &Value) -> u64 {
    v["f64"].as_u64().expect("a float as {\"f64\": bits}")
}

fn u64_of(v: &Value) -> u64 {
    v.as_u64().expect("an integer")
}

fn bytes_of(v: &Value) -> Vec<u8> {
    v.as_array()
        .expect("a byte list")
        .iter()
        .map(|b| u8::try_from(u64_of(b)).unwrap())
        .collect()
}

#[test]
fn bag_written_by_python_is_read_by_hal() {
    if !python_ready() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("python.mcap");
    let written = run_script("write", &path);
    let written = written.as_array().unwrap();

    let mut reader = McapReader::open(&path).unwrap();
    let records: Vec<_> = reader.by_ref().map(|r| r.unwrap()).collect();
    assert!(reader.warnings().is_empty(), "{:?}", reader.warnings());
    assert_eq!(records.len(), written.len());
    for (r, w) in records.iter().zip(written) {
        let msg = &w["msg"];
        assert_eq!(r.topic, w["topic"].as_str().unwrap());
        assert_eq!(r.log_time_ns as u64, u64_of(&w["log_time"]));
        let stamp = |m: &Value| {
            let s = &m["header"]["stamp"];
            u64_of(&s["sec"]) as i64 * 1_000_000_000 + u64_of(&s["nanosec"]) as i64
        };
        match &r.message {
            Message::Image(f) => {
                assert_eq!(f.stamp_ns, stamp(msg));
                assert_eq!(f.camera_id, msg["header"]["frame_id"].as_str().unwrap());
                let data = bytes_of(&msg["data"]);
                let (w_px, h_px) = (
                    u64_of(&msg["width"]) as usize,
                    u64_of(&msg["height"]) as usize,
                );
                let step = u64_of(&msg["step"]) as usize;
                assert_eq!((f.image.width(), f.image.height()), (w_px, h_px));
                match (msg["encoding"].as_str().unwrap(), &f.image) {
                    ("mono8", FrameImage::Gray(g)) => {
                        for y in 0..h_px {
                            for x in 0..w_px {
                                assert_eq!(g[(x, y)], f32::from(data[y * step + x]) / 255.0);
                            }
                        }
                    }
                    ("bgr8", FrameImage::Rgb(c)) => {
                        for x in 0..w_px {
                            let p = &data[3 * x..3 * x + 3];
                            assert_eq!(c[(x, 0)], [p[2], p[1], p[0]]);
                        }
                    }
                    ("32FC1", FrameImage::Gray(g)) => {
                        for x in 0..w_px {
                            let b = [
                                data[4 * x],
                                data[4 * x + 1],
                                data[4 * x + 2],
                                data[4 * x + 3],
                            ];
                            assert_eq!(g[(x, 0)].to_bits(), f32::from_le_bytes(b).to_bits());
                        }
                    }
                    (enc, img) => panic!("unexpected {enc} decoded as {img:?}"),
                }
            }
            Message::Imu(s) => {
                assert_eq!(s.stamp_ns, stamp(msg));
                let av = &msg["angular_velocity"];
                let la = &msg["linear_acceleration"];
                assert_eq!(s.gyro.x.to_bits(), f64_bits(&av["x"]));
                assert_eq!(s.gyro.y.to_bits(), f64_bits(&av["y"]));
                assert_eq!(s.gyro.z.to_bits(), f64_bits(&av["z"]));
                assert_eq!(s.accel.x.to_bits(), f64_bits(&la["x"]));
                assert_eq!(s.accel.y.to_bits(), f64_bits(&la["y"]));
                assert_eq!(s.accel.z.to_bits(), f64_bits(&la["z"]));
                assert_eq!(s.units, hal::ImuUnits::Si);
            }
            Message::Pose(p) => {
                assert_eq!(p.stamp_ns, stamp(msg));
                assert_eq!(p.frame_id, "world");
                let pos = &msg["pose"]["position"];
                assert_eq!(p.position.x.to_bits(), f64_bits(&pos["x"]));
                assert_eq!(p.position.z.to_bits(), f64_bits(&pos["z"]));
                let o = &msg["pose"]["orientation"];
                assert_eq!(p.orientation.k.to_bits(), f64_bits(&o["z"]));
                assert_eq!(p.orientation.w.to_bits(), f64_bits(&o["w"]));
            }
            Message::Control(c) => {
                assert_eq!(c.stamp_ns, r.log_time_ns);
                assert_eq!(c.names(), ["vx", "wz"]);
                let data = msg["data"].as_array().unwrap();
                for (v, d) in c.values().iter().zip(data) {
                    assert_eq!(v.to_bits(), f64_bits(d));
                }
            }
            other => panic!("unexpected {other:?}"),
        }
    }
}

#[test]
fn bag_recorded_by_hal_is_read_by_python() {
    if !python_ready() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hal.mcap");
    let messages = mixed_messages(7, 300);
    let mut rec = McapRecorder::create(
        &path,
        RecorderOptions {
            chunk_size_bytes: 8192,
            ..RecorderOptions::default()
        },
    )
    .unwrap();
    for (t, m) in &messages {
        rec.write(t, m).unwrap();
    }
    rec.finish().unwrap();

    let read = run_script("read", &path);
    assert_eq!(
        u64_of(&read["summary_message_count"]),
        messages.len() as u64
    );
    let theirs = read["messages"].as_array().unwrap();
    assert_eq!(theirs.len(), messages.len());
    for ((topic, m), t) in messages.iter().zip(theirs) {
        assert_eq!(t["topic"].as_str().unwrap(), topic);
        assert_eq!(t["type"].as_str().unwrap(), m.ros_type());
        assert_eq!(u64_of(&t["log_time"]) as i64, m.stamp_ns());
        let msg = &t["msg"];
        match m {
            Message::Image(f) => {
                assert_eq!(msg["header"]["frame_id"].as_str().unwrap(), f.camera_id);
                assert_eq!(u64_of(&msg["width"]) as usize, f.image.width());
                let data = bytes_of(&msg["data"]);
                match &f.image {
                    FrameImage::Gray(g) => {
                        assert_eq!(msg["encoding"], "32FC1");
                        let ours: Vec<u8> =
                            g.as_slice().iter().flat_map(|v| v.to_le_bytes()).collect();
                        assert_eq!(data, ours);
                    }
                    FrameImage::Rgb(c) => {
                        assert_eq!(msg["encoding"], "rgb8");
                        assert_eq!(data, c.as_slice().as_flattened());
                    }
                }
            }
            Message::Tactile(f) => {
                assert_eq!(t["metadata"]["embodied.kind"], "tactile");
                assert_eq!(msg["header"]["frame_id"].as_str().unwrap(), f.sensor_id);
            }
            Message::Imu(s) => {
                let av = &msg["angular_velocity"];
                assert_eq!(f64_bits(&av["x"]), s.gyro.x.to_bits());
                assert_eq!(f64_bits(&av["z"]), s.gyro.z.to_bits());
                let la = &msg["linear_acceleration"];
                assert_eq!(f64_bits(&la["y"]), s.accel.y.to_bits());
                let expect_unknown = s.units == hal::ImuUnits::Unknown;
                assert_eq!(
                    t["metadata"].get("embodied.imu_units").is_some(),
                    expect_unknown
                );
                let sec = u64_of(&msg["header"]["stamp"]["sec"]) as i64;
                let ns = u64_of(&msg["header"]["stamp"]["nanosec"]) as i64;
                assert_eq!(sec * 1_000_000_000 + ns, s.stamp_ns);
            }
            Message::Pose(p) => {
                let o = &msg["pose"]["orientation"];
                assert_eq!(f64_bits(&o["x"]), p.orientation.i.to_bits());
                assert_eq!(f64_bits(&o["w"]), p.orientation.w.to_bits());
                assert_eq!(
                    f64_bits(&msg["pose"]["position"]["y"]),
                    p.position.y.to_bits()
                );
            }
            Message::Control(c) => {
                assert_eq!(msg["layout"]["dim"][0]["label"], "vx,vy,wz");
                let data = msg["data"].as_array().unwrap();
                let bits: Vec<u64> = data.iter().map(f64_bits).collect();
                let ours: Vec<u64> = c.values().iter().map(|v| v.to_bits()).collect();
                assert_eq!(bits, ours);
            }
        }
    }
}
