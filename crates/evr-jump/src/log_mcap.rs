//! The measurement log as ROS 2 MCAP: the same signals as the CSV on two topics of
//! `std_msgs/msg/Float64MultiArray` (hal's [`hal::msg::Control`] messages),
//! stamped by the MCAP log time:
//!
//! | topic | when | value |
//! | --- | --- | --- |
//! | [`U_TOPIC`] `/evr_jump/u` | every control step, at its start | `leg`: the command held over the step |
//! | [`PHI_TOPIC`] `/evr_jump/phi` | every camera frame | `phi`: the line's normalized image row |
//!
//! Time 0 is the first command's stamp (4 s before the oscillation, as in the CSV). The
//! commands must lie on a uniform grid; each frame's stamp is put on the step it falls
//! on (within a tenth of a step).

use std::path::Path;

use hal::mcap_log::{McapRecorder, RecorderOptions, Recording, read_recording};
use hal::msg::{Control, Message};

use crate::error::{Error, Result};
use crate::log::MeasurementLog;

/// Topic of the leg commands.
pub const U_TOPIC: &str = "/evr_jump/u";
/// Topic of the line's image row.
pub const PHI_TOPIC: &str = "/evr_jump/phi";

fn mcap_error(topic: &str, reason: impl Into<String>) -> Error {
    Error::InvalidMcap {
        topic: topic.to_string(),
        reason: reason.into(),
    }
}

/// `(stamp_ns, value named name)` of every Control message on `topic`.
fn series(rec: &Recording, topic: &str, name: &str) -> Result<Vec<(i64, f64)>> {
    let mut out = Vec::new();
    for (i, m) in rec.topic(topic).enumerate() {
        let Message::Control(c) = m else {
            return Err(mcap_error(
                topic,
                format!("message {i} is not a Float64MultiArray"),
            ));
        };
        let v = c
            .get(name)
            .or_else(|| (c.values().len() == 1).then(|| c.values()[0]));
        let v =
            v.ok_or_else(|| mcap_error(topic, format!("message {i} has no value named `{name}`")))?;
        out.push((c.stamp_ns, v));
    }
    if out.is_empty() {
        return Err(mcap_error(
            topic,
            format!("no messages; the log has topics {:?}", rec.topics()),
        ));
    }
    Ok(out)
}

impl MeasurementLog {
    /// The log from a recording (see the module docs).
    ///
    /// # Errors
    /// [`Error::InvalidMcap`] naming the topic: missing, not `Float64MultiArray`, without
    /// the named value, commands off a uniform grid or fewer than two, a frame off the
    /// grid or outside the commands' span; then [`MeasurementLog::validate`]'s errors.
    pub fn from_recording(rec: &Recording) -> Result<Self> {
        let u = series(rec, U_TOPIC, "leg")?;
        let phi = series(rec, PHI_TOPIC, "phi")?;
        if u.len() < 2 {
            return Err(mcap_error(U_TOPIC, "fewer than two commands"));
        }
        let t0 = u[0].0;
        let dt_ns = u[1].0 - t0;
        if dt_ns <= 0 {
            return Err(mcap_error(U_TOPIC, "stamps do not increase"));
        }
        for (k, &(t, _)) in u.iter().enumerate() {
            let want = t0 + k as i64 * dt_ns;
            if (t - want).abs() * 10 > dt_ns {
                return Err(mcap_error(
                    U_TOPIC,
                    format!(
                        "command {k} at {t} ns is off the {dt_ns} ns grid (expected {want} ns)"
                    ),
                ));
            }
        }
        let mut log = MeasurementLog {
            dt_s: dt_ns as f64 * 1e-9,
            u: u.iter().map(|p| p.1).collect(),
            phi: vec![None; u.len()],
        };
        for (i, &(t, p)) in phi.iter().enumerate() {
            let k = ((t - t0) as f64 / dt_ns as f64).round();
            let off = (t - t0) as f64 - k * dt_ns as f64;
            if k < 0.0 || k as usize >= log.len() || off.abs() * 10.0 > dt_ns as f64 {
                return Err(mcap_error(
                    PHI_TOPIC,
                    format!("frame {i} at {t} ns is off the commands' grid or outside their span"),
                ));
            }
            log.phi[k as usize] = Some(p);
        }
        log.validate()?;
        Ok(log)
    }

    /// Reads an MCAP file (see the module docs).
    ///
    /// # Errors
    /// [`Error::Hal`] when the file cannot be read or is damaged; as
    /// [`MeasurementLog::from_recording`].
    pub fn read_mcap(path: &Path) -> Result<Self> {
        Self::from_recording(&read_recording(path)?)
    }

    /// Writes the log as MCAP with time 0 at `start_ns` (see the module docs).
    ///
    /// # Errors
    /// [`Error::Hal`] when the file cannot be written.
    pub fn write_mcap(&self, path: &Path, start_ns: i64) -> Result<()> {
        let mut rec = McapRecorder::create(path, RecorderOptions::default())?;
        let dt_ns = self.dt_s * 1e9;
        for (k, (u, phi)) in self.u.iter().zip(&self.phi).enumerate() {
            let t = start_ns + (k as f64 * dt_ns).round() as i64;
            if let Some(p) = phi {
                let m = Control::new(t, vec!["phi".into()], vec![*p])?;
                rec.write(PHI_TOPIC, &Message::Control(m))?;
            }
            let m = Control::new(t, vec!["leg".into()], vec![*u])?;
            rec.write(U_TOPIC, &Message::Control(m))?;
        }
        rec.finish()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log() -> MeasurementLog {
        MeasurementLog {
            dt_s: 1e-3,
            u: (0..50).map(|k| 40.0 + (k as f64 * 0.3).sin()).collect(),
            phi: (0..50)
                .map(|k| (k % 17 == 0).then_some(0.1 + 1e-3 * k as f64))
                .collect(),
        }
    }

    #[test]
    fn round_trip_keeps_every_value() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.mcap");
        log().write_mcap(&path, 1_000_000_000).unwrap();
        let back = MeasurementLog::read_mcap(&path).unwrap();
        assert_eq!(back.u, log().u);
        assert_eq!(back.phi, log().phi);
        assert!((back.dt_s - 1e-3).abs() < 1e-15);
    }

    #[test]
    fn a_missing_topic_is_named_with_the_topics_present() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.mcap");
        let mut rec = McapRecorder::create(&path, RecorderOptions::default()).unwrap();
        for k in 0..3 {
            let m = Control::new(k * 1_000_000, vec!["leg".into()], vec![1.0]).unwrap();
            rec.write(U_TOPIC, &Message::Control(m)).unwrap();
        }
        rec.finish().unwrap();
        match MeasurementLog::read_mcap(&path) {
            Err(Error::InvalidMcap { topic, reason }) => {
                assert_eq!(topic, PHI_TOPIC);
                assert!(reason.contains(U_TOPIC), "{reason}");
            }
            other => panic!("expected InvalidMcap, got {other:?}"),
        }
    }
}
