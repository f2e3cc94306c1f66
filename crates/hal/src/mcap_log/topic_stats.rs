//! Per-topic counts, types and time ranges of an MCAP file, read from its records.

use std::collections::BTreeMap;
use std::io::BufReader;
use std::path::Path;

use super::{ReaderOptions, guarded_next, linear_options, open_mcap_file};
use crate::{Error, Result};

/// Statistics of one topic of a log.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct TopicStats {
    /// The topic.
    pub name: String,
    /// Its type (schema name, e.g. `sensor_msgs/msg/Image`).
    #[serde(rename = "type")]
    pub type_name: String,
    /// The message encoding (`cdr` for ROS 2).
    pub encoding: String,
    /// Number of messages.
    pub count: u64,
    /// Earliest log time (ns).
    pub first_ns: i64,
    /// Latest log time (ns).
    pub last_ns: i64,
}

impl TopicStats {
    /// Mean message rate (Hz) over the topic's time range; `None` with fewer than two
    /// messages or a zero range.
    pub fn rate_hz(&self) -> Option<f64> {
        let span = self.last_ns.checked_sub(self.first_ns)?;
        (self.count >= 2 && span > 0).then(|| (self.count - 1) as f64 / (span as f64 * 1e-9))
    }
}

/// Counts, types and time ranges of every topic of an MCAP file, from its records (the
/// summary is not needed and not trusted). Payloads are not decoded.
///
/// Returns the topics sorted by name, and the damage description when the file is
/// damaged (the statistics then cover the intact messages before it).
///
/// # Errors
/// [`Error::Io`] when the file cannot be opened; [`Error::InvalidArgument`] when it is not
/// an MCAP file.
pub fn topic_stats(path: impl AsRef<Path>) -> Result<(Vec<TopicStats>, Option<String>)> {
    let path = path.as_ref();
    let file = open_mcap_file(path)?;
    let mut reader = mcap::io::MessageReader::new_with_options(
        BufReader::new(file),
        linear_options(&ReaderOptions::default()),
    );
    let mut stats: BTreeMap<String, TopicStats> = BTreeMap::new();
    let mut recovered = 0;
    while let Some(item) = guarded_next(&mut reader) {
        let msg = match item {
            Ok(m) => m,
            Err(reason) => {
                let damage = Error::Damaged {
                    recovered,
                    reason,
                    partial: None,
                };
                return Ok((stats.into_values().collect(), Some(damage.to_string())));
            }
        };
        recovered += 1;
        let t = i64::try_from(msg.log_time).unwrap_or(i64::MAX);
        let channel = &msg.channel;
        let entry = stats
            .entry(channel.topic.clone())
            .or_insert_with(|| TopicStats {
                name: channel.topic.clone(),
                type_name: channel
                    .schema
                    .as_ref()
                    .map_or(String::new(), |s| s.name.clone()),
                encoding: channel.message_encoding.clone(),
                count: 0,
                first_ns: t,
                last_ns: t,
            });
        entry.count += 1;
        entry.first_ns = entry.first_ns.min(t);
        entry.last_ns = entry.last_ns.max(t);
    }
    Ok((stats.into_values().collect(), None))
}
