//! Why a topic gave no messages: the error a caller returns when the topic it was told
//! to read (`--image-topic`, `--imu-topic`, ...) yields nothing, naming the topic, what
//! was skipped and why, and the topics the log does hold.

use std::path::Path;

use super::{McapReader, Warning, topic_stats};
use crate::Error;

/// The [`Error::EmptyTopic`] for `topic` of the MCAP log at `path`, from which a caller
/// wanted messages of type `wanted` and got none. Reads the log again (an error path):
/// the reason is that the topic is missing, carries another type, or had every message
/// skipped (the reader's [`Warning`] for it, with the count and the first failure).
/// When the log cannot be read at all, that error is returned instead.
pub fn explain_empty_topic(path: impl AsRef<Path>, topic: &str, wanted: &str) -> Error {
    let path = path.as_ref();
    let stats = match topic_stats(path) {
        Ok((stats, _)) => stats,
        Err(e) => return e,
    };
    let present: Vec<String> = stats
        .iter()
        .map(|s| format!("{} ({}, {})", s.name, s.type_name, s.count))
        .collect();
    let reason = match stats.iter().find(|s| s.name == topic) {
        None => format!("the log has no topic `{topic}`"),
        Some(s) if s.type_name != wanted => {
            format!("it carries {} messages of type {}", s.count, s.type_name)
        }
        Some(s) => skipped_on(path, topic)
            .unwrap_or_else(|| format!("its {} messages could not be decoded", s.count)),
    };
    Error::EmptyTopic {
        path: path.to_path_buf(),
        topic: topic.to_string(),
        wanted: wanted.to_string(),
        reason,
        present,
    }
}

/// The reader's warnings about `topic`, as text, when it skipped messages there.
fn skipped_on(path: &Path, topic: &str) -> Option<String> {
    let mut reader = McapReader::open(path).ok()?;
    for _ in reader.by_ref() {}
    skipped_summary(reader.warnings(), topic)
}

/// The `warnings` that say messages of `topic` were skipped (a type hal does not decode,
/// or undecodable payloads: each with its count and first reason), joined as one text;
/// `None` when none were.
pub fn skipped_summary(warnings: &[Warning], topic: &str) -> Option<String> {
    let notes: Vec<String> = warnings
        .iter()
        .filter(|w| match w {
            Warning::UnknownType { topic: t, .. } | Warning::Undecodable { topic: t, .. } => {
                t == topic
            }
            Warning::NonMonotonicStamps { .. } => false,
        })
        .map(ToString::to_string)
        .collect();
    (!notes.is_empty()).then(|| notes.join("; "))
}
