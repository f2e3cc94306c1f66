//! End-to-end tests of the `log-info` binary on an MCAP file recorded with `hal`, on a
//! truncated copy of it, and on a missing path.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

use hal::mcap_log::{McapRecorder, RecorderOptions};
use hal::msg::{ImuSample, Message};
use nalgebra::Vector3;

fn run(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_log-info"))
        .args(args)
        .output()
        .expect("log-info runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).to_string(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// 200 IMU samples at 200 Hz on /imu, starting at 1 s.
fn write_imu_log(path: &std::path::Path) {
    let mut rec = McapRecorder::create(
        path,
        RecorderOptions {
            chunk_size_bytes: 2048,
            ..RecorderOptions::default()
        },
    )
    .unwrap();
    for i in 0..200i64 {
        let stamp_ns = 1_000_000_000 + i * 5_000_000;
        let s = ImuSample::si(
            stamp_ns,
            Vector3::new(0.1, 0.0, 0.0),
            Vector3::new(0.0, 0.0, 9.81),
        );
        rec.write("/imu", &Message::Imu(s)).unwrap();
    }
    rec.finish().unwrap();
}

#[test]
fn json_lists_topics_with_counts_and_time_range() {
    let dir = std::env::temp_dir().join(format!("embodied-log-info-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("imu.mcap");
    write_imu_log(&path);
    let (code, stdout, stderr) = run(&[path.to_str().unwrap(), "--json"]);
    assert_eq!(code, Some(0), "{stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let topics = json["topics"].as_array().unwrap();
    assert_eq!(topics.len(), 1, "{json}");
    let t = &topics[0];
    assert_eq!(t["name"], "/imu");
    assert_eq!(t["type"], "sensor_msgs/msg/Imu");
    assert_eq!(t["count"], 200);
    assert_eq!(t["first_ns"], 1_000_000_000i64);
    assert_eq!(t["last_ns"], 1_000_000_000i64 + 199 * 5_000_000);

    // The table names the topic and its rate.
    let (code, stdout, _) = run(&[path.to_str().unwrap()]);
    assert_eq!(code, Some(0));
    assert!(
        stdout.contains("/imu") && stdout.contains("200"),
        "{stdout}"
    );

    // A truncated copy: intact messages summarized, damage reported, exit status 2.
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let (code, stdout, stderr) = run(&[cut.to_str().unwrap(), "--json"]);
    assert_eq!(code, Some(2), "stdout {stdout} stderr {stderr}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let count = json["topics"][0]["count"].as_u64().unwrap();
    assert!(count > 0 && count < 200, "recovered {count} of 200");
}

#[test]
fn missing_path_is_a_clear_error() {
    let (code, _, stderr) = run(&["/nonexistent/run.mcap"]);
    assert_eq!(code, Some(1));
    assert!(stderr.contains("/nonexistent/run.mcap"), "{stderr}");
}
