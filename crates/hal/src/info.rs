//! What is in a log or dataset: topics, types, counts, rates and time range, like
//! `ros2 bag info` (the `log-info` binary prints this).

use std::path::Path;

use serde::Serialize;

use crate::euroc::Euroc;
use crate::mcap_log::{TopicStats, topic_stats};
use crate::ros2;
use crate::{Error, Result};

/// The contents of an MCAP file or EuRoC folder.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LogInfo {
    /// The file or folder.
    pub path: String,
    /// `mcap` or `euroc`.
    pub format: &'static str,
    /// Every topic, sorted by name (EuRoC: `cam0`, `imu0`,
    /// `state_groundtruth_estimate0`, typed as the ROS 2 messages they become).
    pub topics: Vec<TopicStats>,
    /// Total number of messages.
    pub message_count: u64,
    /// Earliest time over all topics (ns), `None` when empty.
    pub first_ns: Option<i64>,
    /// Latest time over all topics (ns), `None` when empty.
    pub last_ns: Option<i64>,
    /// `last - first` in seconds (0 when empty).
    pub duration_s: f64,
    /// The damage, when the MCAP file is truncated or corrupt (the statistics then cover
    /// the intact messages before it).
    pub damage: Option<String>,
}

fn stats_of(name: &str, type_name: &str, stamps: impl Iterator<Item = i64>) -> Option<TopicStats> {
    let mut out: Option<TopicStats> = None;
    for t in stamps {
        let s = out.get_or_insert_with(|| TopicStats {
            name: name.to_string(),
            type_name: type_name.to_string(),
            encoding: "euroc-csv".to_string(),
            count: 0,
            first_ns: t,
            last_ns: t,
        });
        s.count += 1;
        s.first_ns = s.first_ns.min(t);
        s.last_ns = s.last_ns.max(t);
    }
    out
}

/// Summarizes an MCAP file, or a EuRoC folder (a directory).
///
/// # Errors
/// [`Error::Io`] when the path cannot be read; the EuRoC reader's errors for a folder
/// that is not one. A damaged MCAP file is not an error here: see [`LogInfo::damage`].
pub fn log_info(path: impl AsRef<Path>) -> Result<LogInfo> {
    let path = path.as_ref();
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    let (format, topics, damage) = if meta.is_dir() {
        let ds = Euroc::open(path)?;
        let mut topics: Vec<TopicStats> = ds
            .cameras
            .iter()
            .filter_map(|c| stats_of(&c.name, ros2::IMAGE_TYPE, c.frames.iter().map(|f| f.0)))
            .collect();
        topics.extend(stats_of(
            "imu0",
            ros2::IMU_TYPE,
            ds.imu.iter().map(|s| s.stamp_ns),
        ));
        topics.extend(stats_of(
            "state_groundtruth_estimate0",
            ros2::POSE_STAMPED_TYPE,
            ds.ground_truth.iter().map(|p| p.stamp_ns),
        ));
        topics.sort_by(|a, b| a.name.cmp(&b.name));
        ("euroc", topics, None)
    } else {
        let (topics, damage) = topic_stats(path)?;
        ("mcap", topics, damage)
    };
    let first_ns = topics.iter().map(|t| t.first_ns).min();
    let last_ns = topics.iter().map(|t| t.last_ns).max();
    let duration_s = match (first_ns, last_ns) {
        (Some(a), Some(b)) => (b as f64 - a as f64) * 1e-9,
        _ => 0.0,
    };
    Ok(LogInfo {
        path: path.display().to_string(),
        format,
        message_count: topics.iter().map(|t| t.count).sum(),
        topics,
        first_ns,
        last_ns,
        duration_s,
        damage,
    })
}
