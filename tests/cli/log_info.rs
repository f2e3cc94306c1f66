//! End-to-end tests of the `log-info` binary on MCAP files recorded with `hal`: the
//! summary with rates, a truncated copy, and `--check` on a log with known problems.

use std::path::Path;

use hal::mcap_log::{McapRecorder, RecorderOptions};
use hal::msg::{ImuSample, Message};
use nalgebra::Vector3;

use super::run;

const LOG_INFO: &str = env!("CARGO_BIN_EXE_log-info");

/// 200 IMU samples at 200 Hz on /imu, starting at 1 s; `stamp(i)` may move sample `i`
/// and `accel_z(i)` set its vertical acceleration.
fn write_imu_log(path: &Path, stamp: impl Fn(i64) -> i64, accel_z: impl Fn(i64) -> f64) {
    let mut rec = McapRecorder::create(
        path,
        RecorderOptions {
            chunk_size_bytes: 2048,
            ..RecorderOptions::default()
        },
    )
    .unwrap();
    for i in 0..200i64 {
        let s = ImuSample::si(
            stamp(i),
            Vector3::new(0.1, 0.0, 0.0),
            Vector3::new(0.0, 0.0, accel_z(i)),
        );
        rec.write("/imu", &Message::Imu(s)).unwrap();
    }
    rec.finish().unwrap();
}

fn regular(i: i64) -> i64 {
    1_000_000_000 + i * 5_000_000
}

#[test]
fn json_lists_topics_with_counts_rates_and_time_range() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("imu.mcap");
    write_imu_log(&path, regular, |_| 9.81);
    let r = run(
        LOG_INFO,
        [path.as_os_str(), "--json".as_ref(), "--check".as_ref()],
    )
    .ok();
    let json: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    let topics = json["topics"].as_array().unwrap();
    assert_eq!(topics.len(), 1, "{json}");
    let t = &topics[0];
    assert_eq!(t["name"], "/imu");
    assert_eq!(t["type"], "sensor_msgs/msg/Imu");
    assert_eq!(t["count"], 200);
    assert_eq!(t["first_ns"], 1_000_000_000i64);
    assert_eq!(t["last_ns"], 1_000_000_000i64 + 199 * 5_000_000);
    // 199 steps of 5 ms.
    assert!((t["rate_hz"].as_f64().unwrap() - 200.0).abs() < 1e-9, "{t}");
    assert_eq!(json["problems"].as_array().unwrap().len(), 0, "{json}");

    // The table names the topic and its rate.
    let r = run(LOG_INFO, [&path]).ok();
    assert!(
        r.stdout.contains("/imu") && r.stdout.contains("200.00"),
        "{}",
        r.stdout
    );

    // A truncated copy: intact messages summarized, damage reported, exit status 2.
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let r = run(LOG_INFO, [cut.as_os_str(), "--json".as_ref()]).fails(2, "log-info: error: ");
    let json: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    let count = json["topics"][0]["count"].as_u64().unwrap();
    assert!(count > 0 && count < 200, "recovered {count} of 200");
}

#[test]
fn check_names_nan_samples_repeated_and_backward_stamps_and_gaps() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.mcap");
    // Sample 50 repeats 49's stamp, 100 goes 1 ms back, 150.. start after a 100 ms gap,
    // sample 120 has a NaN.
    let stamp = |i: i64| match i {
        50 => regular(49),
        100 => regular(99) - 1_000_000,
        i if i >= 150 => regular(i) + 100_000_000,
        i => regular(i),
    };
    write_imu_log(&path, stamp, |i| if i == 120 { f64::NAN } else { 9.81 });
    let r = run(LOG_INFO, [path.as_os_str(), "--check".as_ref()])
        .fails(1, "log-info: warning: --check found 4 problems");
    for phrase in [
        "/imu: 1 NaN or infinite samples (first: message 120)",
        "/imu: 1 duplicate stamps (first: message 50,",
        "/imu: 1 stamps before the previous one (first: message 100,",
        "/imu: 1 gaps (first: 105 ms before message 150",
    ] {
        assert!(r.stdout.contains(phrase), "{phrase:?} not in {}", r.stdout);
    }
    // Without --check the same log is only summarized.
    run(LOG_INFO, [&path]).ok();
}
