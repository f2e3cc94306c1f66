//! What a user wants to know before trusting a recording (`log-info --check`): samples
//! that are NaN or infinite, stamps that go backwards or repeat, gaps far longer than a
//! topic's usual period, EuRoC images that are listed but missing, and messages a reader
//! had to skip. Each problem names its topic, how often it occurs and where it first does.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use crate::euroc::Euroc;
use crate::mcap_log::{McapReader, Warning};
use crate::msg::{FrameImage, Message};
use crate::{Error, Result};

/// A gap is a step between stamps longer than this many times the topic's median step.
pub const GAP_FACTOR: f64 = 5.0;

/// What kind of problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ProblemKind {
    /// A sample (IMU, pose, grey pixel) is NaN or infinite.
    NonFinite,
    /// A stamp before the previous one on the topic.
    NonMonotonic,
    /// A stamp equal to the previous one on the topic.
    Duplicate,
    /// A step between stamps over [`GAP_FACTOR`] times the topic's median step.
    Gap,
    /// A file that the dataset lists is not there.
    MissingFile,
    /// Messages a reader skipped (a type it does not decode, undecodable payloads).
    Skipped,
    /// The file is damaged; what follows the damage was not checked.
    Damaged,
}

/// One problem of a recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Problem {
    /// The topic (EuRoC: `cam0`, `imu0`, ...), or the file for damage.
    pub topic: String,
    /// What kind.
    pub kind: ProblemKind,
    /// How many messages (or steps, files) have it.
    pub count: usize,
    /// Where it first occurs, in words.
    pub first: String,
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let what = match self.kind {
            ProblemKind::NonFinite => "NaN or infinite samples",
            ProblemKind::NonMonotonic => "stamps before the previous one",
            ProblemKind::Duplicate => "duplicate stamps",
            ProblemKind::Gap => "gaps",
            ProblemKind::MissingFile => "listed files missing",
            ProblemKind::Skipped => "skipped",
            ProblemKind::Damaged => "damaged",
        };
        write!(
            f,
            "{}: {} {what} (first: {})",
            self.topic, self.count, self.first
        )
    }
}

/// Per topic: stamps in file order and the first non-finite sample.
#[derive(Default)]
struct TopicTrack {
    stamps: Vec<i64>,
    non_finite: usize,
    first_non_finite: Option<usize>,
}

impl TopicTrack {
    fn push(&mut self, stamp_ns: i64, finite: bool) {
        if !finite {
            self.non_finite += 1;
            self.first_non_finite.get_or_insert(self.stamps.len());
        }
        self.stamps.push(stamp_ns);
    }

    fn problems(&self, topic: &str, out: &mut Vec<Problem>) {
        let mut add = |kind, count: usize, first: String| {
            if count > 0 {
                out.push(Problem {
                    topic: topic.to_string(),
                    kind,
                    count,
                    first,
                });
            }
        };
        add(
            ProblemKind::NonFinite,
            self.non_finite,
            format!("message {}", self.first_non_finite.unwrap_or(0)),
        );
        let steps: Vec<(usize, i64)> = self
            .stamps
            .windows(2)
            .enumerate()
            .map(|(i, w)| (i + 1, w[1] - w[0]))
            .collect();
        let back: Vec<_> = steps.iter().filter(|s| s.1 < 0).collect();
        let same: Vec<_> = steps.iter().filter(|s| s.1 == 0).collect();
        let at = |i: usize| format!("message {i}, {} ns", self.stamps[i]);
        add(
            ProblemKind::NonMonotonic,
            back.len(),
            back.first().map_or_else(String::new, |s| at(s.0)),
        );
        add(
            ProblemKind::Duplicate,
            same.len(),
            same.first().map_or_else(String::new, |s| at(s.0)),
        );
        let mut forward: Vec<i64> = steps.iter().map(|s| s.1).filter(|&d| d > 0).collect();
        if forward.len() >= 2 {
            forward.sort_unstable();
            let median = forward[forward.len() / 2] as f64;
            let gaps: Vec<_> = steps
                .iter()
                .filter(|s| s.1 as f64 > GAP_FACTOR * median)
                .collect();
            add(
                ProblemKind::Gap,
                gaps.len(),
                gaps.first().map_or_else(String::new, |s| {
                    format!(
                        "{} ms before message {} (usual step {:.3} ms)",
                        s.1 as f64 * 1e-6,
                        s.0,
                        median * 1e-6
                    )
                }),
            );
        }
    }
}

fn finite(message: &Message) -> bool {
    match message {
        Message::Imu(s) => s.gyro.iter().chain(s.accel.iter()).all(|v| v.is_finite()),
        Message::Pose(p) => {
            p.position.iter().all(|v| v.is_finite())
                && p.orientation.coords.iter().all(|v| v.is_finite())
        }
        Message::Image(f) => match &f.image {
            FrameImage::Gray(g) => g.as_slice().iter().all(|v| v.is_finite()),
            FrameImage::Rgb(_) => true,
        },
        Message::Control(_) | Message::Tactile(_) => true,
    }
}

/// The problems of the MCAP file or EuRoC folder at `path` (empty when there are none),
/// in topic order.
///
/// # Errors
/// [`Error::Io`] when the path cannot be read; the EuRoC reader's errors for a folder
/// that is not a dataset; MCAP's for a file that is not one. Damage is a problem, not an
/// error: the messages before it are checked.
pub fn check_log(path: impl AsRef<Path>) -> Result<Vec<Problem>> {
    let path = path.as_ref();
    let mut tracks: BTreeMap<String, TopicTrack> = BTreeMap::new();
    let mut problems = Vec::new();
    if std::fs::metadata(path)
        .map_err(|e| Error::io(path, e))?
        .is_dir()
    {
        let ds = Euroc::open(path)?;
        for cam in &ds.cameras {
            let track = tracks.entry(cam.name.clone()).or_default();
            let mut missing = Vec::new();
            for (stamp_ns, file) in &cam.frames {
                track.push(*stamp_ns, true);
                if !file.is_file() {
                    missing.push(file);
                }
            }
            if let Some(first) = missing.first() {
                problems.push(Problem {
                    topic: cam.name.clone(),
                    kind: ProblemKind::MissingFile,
                    count: missing.len(),
                    first: first.display().to_string(),
                });
            }
        }
        let imu = tracks.entry("imu0".into()).or_default();
        for s in &ds.imu {
            imu.push(s.stamp_ns, finite(&Message::Imu(*s)));
        }
        let truth = tracks
            .entry("state_groundtruth_estimate0".into())
            .or_default();
        for p in &ds.ground_truth {
            truth.push(p.stamp_ns, finite(&Message::Pose(p.clone())));
        }
    } else {
        let mut reader = McapReader::open(path)?;
        for item in reader.by_ref() {
            match item {
                Ok(r) => {
                    let ok = finite(&r.message);
                    tracks
                        .entry(r.topic)
                        .or_default()
                        .push(r.message.stamp_ns(), ok);
                }
                Err(e) => problems.push(Problem {
                    topic: path.display().to_string(),
                    kind: ProblemKind::Damaged,
                    count: 1,
                    first: e.to_string(),
                }),
            }
        }
        for w in reader.warnings() {
            if let Warning::UnknownType { topic, skipped, .. }
            | Warning::Undecodable { topic, skipped, .. } = w
            {
                problems.push(Problem {
                    topic: topic.clone(),
                    kind: ProblemKind::Skipped,
                    count: *skipped,
                    first: w.to_string(),
                });
            }
        }
    }
    for (topic, track) in &tracks {
        track.problems(topic, &mut problems);
    }
    problems.sort_by(|a, b| a.topic.cmp(&b.topic));
    Ok(problems)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_back_duplicate_and_gap_are_each_counted_once_where_they_are() {
        let mut t = TopicTrack::default();
        // 1 ms steps, one back (at 4), one repeat (at 6), one 20 ms gap (at 8), a NaN.
        for (i, s) in [0, 1, 2, 3, 2, 4, 4, 5, 25, 26].into_iter().enumerate() {
            t.push(s * 1_000_000, i != 7);
        }
        let mut p = Vec::new();
        t.problems("/imu", &mut p);
        let kinds: Vec<_> = p.iter().map(|p| (p.kind, p.count)).collect();
        assert_eq!(
            kinds,
            [
                (ProblemKind::NonFinite, 1),
                (ProblemKind::NonMonotonic, 1),
                (ProblemKind::Duplicate, 1),
                (ProblemKind::Gap, 1),
            ]
        );
        assert_eq!(p[0].first, "message 7");
        assert!(p[1].first.starts_with("message 4,"), "{}", p[1].first);
        assert!(
            p[3].first.starts_with("20 ms before message 8"),
            "{}",
            p[3].first
        );
        // A regular topic has none.
        let mut regular = TopicTrack::default();
        for s in 0..50 {
            regular.push(s * 5_000_000, true);
        }
        let mut none = Vec::new();
        regular.problems("/imu", &mut none);
        assert!(none.is_empty(), "{none:?}");
    }
}
