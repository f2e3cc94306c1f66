//! A recorded log as a [`Robot`]: procedures written against the `hal` traits run on a
//! replay exactly as on the simulator or a real robot.
//!
//! The replay's clock starts at the earliest stamp of the chosen topics; each
//! [`Robot::step`] advances it by `dt_ns`, and the sensors hand out the recorded samples
//! whose stamps the clock has passed (the timing contract of [`crate::traits`]).
//! Commands cannot change a recording: [`ReplayActuator`] keeps what the procedure
//! commanded (for comparing it with the recorded commands) and otherwise ignores it.

use crate::mcap_log::Recording;
use crate::msg::{Control, ImageFrame, ImuSample, Message, Pose, TactileFrame};
use crate::traits::{Actuator, Camera, Clock, Imu, Robot, TactileSensor};
use crate::{Error, Result};

/// Which topics of a recording feed which device; `None` leaves the device out.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReplayTopics {
    /// Images ([`Message::Image`]) for the camera.
    pub camera: Option<String>,
    /// IMU samples.
    pub imu: Option<String>,
    /// Tactile frames.
    pub tactile: Option<String>,
    /// Ground-truth poses.
    pub ground_truth: Option<String>,
    /// Recorded commands (their names become the actuator's names).
    pub control: Option<String>,
}

/// Items with stamps, handed out as the clock passes them.
#[derive(Debug, Clone)]
struct Stream<T> {
    items: Vec<T>,
    next: usize,
    now_ns: i64,
}

impl<T: Clone> Stream<T> {
    fn new(mut items: Vec<T>, stamp: impl Fn(&T) -> i64) -> Self {
        items.sort_by_key(&stamp);
        Self {
            items,
            next: 0,
            now_ns: i64::MIN,
        }
    }

    fn poll(&mut self, out: &mut Vec<T>, stamp: impl Fn(&T) -> i64) {
        while let Some(item) = self.items.get(self.next) {
            if stamp(item) > self.now_ns {
                break;
            }
            out.push(item.clone());
            self.next += 1;
        }
    }
}

/// The replayed camera.
#[derive(Debug, Clone)]
pub struct ReplayCamera {
    id: String,
    calibration: Option<embodied_core::camera::Camera>,
    stream: Stream<ImageFrame>,
}

impl Camera for ReplayCamera {
    fn camera_id(&self) -> &str {
        &self.id
    }

    fn poll_frames(&mut self, out: &mut Vec<ImageFrame>) -> Result<()> {
        self.stream.poll(out, |f| f.stamp_ns);
        Ok(())
    }

    fn calibration(&self) -> Option<embodied_core::camera::Camera> {
        self.calibration
    }
}

/// The replayed IMU.
#[derive(Debug, Clone)]
pub struct ReplayImu {
    stream: Stream<ImuSample>,
}

impl Imu for ReplayImu {
    fn poll_imu(&mut self, out: &mut Vec<ImuSample>) -> Result<()> {
        self.stream.poll(out, |s| s.stamp_ns);
        Ok(())
    }
}

/// The replayed tactile sensor.
#[derive(Debug, Clone)]
pub struct ReplayTactile {
    stream: Stream<TactileFrame>,
}

impl TactileSensor for ReplayTactile {
    fn poll_tactile(&mut self, out: &mut Vec<TactileFrame>) -> Result<()> {
        self.stream.poll(out, |f| f.stamp_ns);
        Ok(())
    }
}

/// Actuators of a replay: commands are checked against the names and kept, not applied.
#[derive(Debug, Clone, Default)]
pub struct ReplayActuator {
    names: Vec<String>,
    now_ns: i64,
    /// Every command received, in order (stops as zero commands stamped with the clock).
    pub commanded: Vec<Control>,
}

impl Actuator for ReplayActuator {
    fn actuator_names(&self) -> &[String] {
        &self.names
    }

    fn command(&mut self, control: &Control) -> Result<()> {
        if let Some(unknown) = control.names().iter().find(|n| !self.names.contains(n)) {
            return Err(Error::invalid(
                "control",
                format!("actuator `{unknown}` is not one of {:?}", self.names),
            ));
        }
        self.commanded.push(control.clone());
        Ok(())
    }

    fn stop(&mut self) -> Result<()> {
        let zeros = vec![0.0; self.names.len()];
        let stop = Control::new(self.now_ns, self.names.clone(), zeros)?;
        self.commanded.push(stop);
        Ok(())
    }
}

/// A recording behind the [`Robot`] trait.
#[derive(Debug, Clone)]
pub struct Replay {
    now_ns: i64,
    end_ns: i64,
    camera: Option<ReplayCamera>,
    imu: Option<ReplayImu>,
    tactile: Option<ReplayTactile>,
    actuator: Option<ReplayActuator>,
    ground_truth: Vec<Pose>,
}

impl Replay {
    /// A replay of `recording` with the devices `topics` names. The camera's calibration
    /// is `calibration` (logs do not carry one here).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when a named topic has no message of the expected kind,
    /// or no topic is named.
    pub fn new(
        recording: &Recording,
        topics: &ReplayTopics,
        calibration: Option<embodied_core::camera::Camera>,
    ) -> Result<Self> {
        fn pick<T>(
            recording: &Recording,
            topic: &Option<String>,
            f: impl Fn(&Message) -> Option<T>,
        ) -> Result<Option<Vec<T>>> {
            let Some(topic) = topic else {
                return Ok(None);
            };
            let items: Vec<T> = recording.topic(topic).filter_map(f).collect();
            if items.is_empty() {
                return Err(Error::invalid(
                    "topics",
                    format!(
                        "topic `{topic}` has no messages of the kind its device needs (topics: {:?})",
                        recording.topics()
                    ),
                ));
            }
            Ok(Some(items))
        }
        let frames = pick(recording, &topics.camera, |m| match m {
            Message::Image(f) => Some(f.clone()),
            _ => None,
        })?;
        let imu = pick(recording, &topics.imu, |m| match m {
            Message::Imu(s) => Some(*s),
            _ => None,
        })?;
        let tactile = pick(recording, &topics.tactile, |m| match m {
            Message::Tactile(f) => Some(f.clone()),
            _ => None,
        })?;
        let mut ground_truth = pick(recording, &topics.ground_truth, |m| match m {
            Message::Pose(p) => Some(p.clone()),
            _ => None,
        })?
        .unwrap_or_default();
        ground_truth.sort_by_key(|p| p.stamp_ns);
        let controls = pick(recording, &topics.control, |m| match m {
            Message::Control(c) => Some(c.clone()),
            _ => None,
        })?;

        let mut stamps: Vec<i64> = Vec::new();
        for s in [
            frames
                .iter()
                .flatten()
                .map(|f| f.stamp_ns)
                .collect::<Vec<_>>(),
            imu.iter().flatten().map(|s| s.stamp_ns).collect(),
            tactile.iter().flatten().map(|f| f.stamp_ns).collect(),
            ground_truth.iter().map(|p| p.stamp_ns).collect(),
        ] {
            stamps.extend(s.iter().min());
            stamps.extend(s.iter().max());
        }
        let (Some(&start), Some(&end)) = (stamps.iter().min(), stamps.iter().max()) else {
            return Err(Error::invalid(
                "topics",
                "name at least one sensor or ground-truth topic to replay",
            ));
        };
        let camera_id = frames
            .as_ref()
            .and_then(|f| f.first())
            .map(|f| f.camera_id.clone())
            .unwrap_or_default();
        let mut replay = Self {
            now_ns: start,
            end_ns: end,
            camera: frames.map(|f| ReplayCamera {
                id: camera_id,
                calibration,
                stream: Stream::new(f, |f: &ImageFrame| f.stamp_ns),
            }),
            imu: imu.map(|s| ReplayImu {
                stream: Stream::new(s, |s: &ImuSample| s.stamp_ns),
            }),
            tactile: tactile.map(|f| ReplayTactile {
                stream: Stream::new(f, |f: &TactileFrame| f.stamp_ns),
            }),
            actuator: controls.map(|c| ReplayActuator {
                names: c.first().map(|c| c.names().to_vec()).unwrap_or_default(),
                now_ns: start,
                commanded: Vec::new(),
            }),
            ground_truth,
        };
        replay.sync_clocks();
        Ok(replay)
    }

    /// The last stamp of the replayed data (ns).
    pub fn end_ns(&self) -> i64 {
        self.end_ns
    }

    /// The replayed actuator, to read back what was commanded.
    pub fn replay_actuator(&self) -> Option<&ReplayActuator> {
        self.actuator.as_ref()
    }

    fn sync_clocks(&mut self) {
        let now = self.now_ns;
        if let Some(c) = &mut self.camera {
            c.stream.now_ns = now;
        }
        if let Some(i) = &mut self.imu {
            i.stream.now_ns = now;
        }
        if let Some(t) = &mut self.tactile {
            t.stream.now_ns = now;
        }
        if let Some(a) = &mut self.actuator {
            a.now_ns = now;
        }
    }
}

impl Clock for Replay {
    fn now_ns(&self) -> i64 {
        self.now_ns
    }
}

impl Robot for Replay {
    fn step(&mut self, dt_ns: i64) -> Result<i64> {
        if dt_ns <= 0 {
            return Err(Error::invalid(
                "dt_ns",
                format!("a step must move time forward, got {dt_ns} ns"),
            ));
        }
        if self.now_ns >= self.end_ns {
            return Err(Error::EndOfData {
                now_ns: self.now_ns,
            });
        }
        self.now_ns = self.now_ns.saturating_add(dt_ns);
        self.sync_clocks();
        Ok(self.now_ns)
    }

    fn camera(&mut self) -> Option<&mut dyn Camera> {
        self.camera.as_mut().map(|c| c as &mut dyn Camera)
    }

    fn imu(&mut self) -> Option<&mut dyn Imu> {
        self.imu.as_mut().map(|i| i as &mut dyn Imu)
    }

    fn actuator(&mut self) -> Option<&mut dyn Actuator> {
        self.actuator.as_mut().map(|a| a as &mut dyn Actuator)
    }

    fn tactile(&mut self) -> Option<&mut dyn TactileSensor> {
        self.tactile.as_mut().map(|t| t as &mut dyn TactileSensor)
    }

    /// The latest ground-truth pose at or before the clock.
    fn ground_truth(&self) -> Option<Pose> {
        let i = self
            .ground_truth
            .partition_point(|p| p.stamp_ns <= self.now_ns);
        i.checked_sub(1).map(|i| self.ground_truth[i].clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcap_log::LogRecord;
    use nalgebra::Vector3;

    fn rec(topic: &str, message: Message) -> LogRecord {
        LogRecord {
            topic: topic.into(),
            log_time_ns: message.stamp_ns(),
            publish_time_ns: message.stamp_ns(),
            sequence: 0,
            message,
        }
    }

    #[test]
    fn replay_hands_out_samples_as_the_clock_passes_them() {
        let mut records: Vec<LogRecord> = (0..10)
            .map(|i| {
                rec(
                    "/imu",
                    Message::Imu(ImuSample::si(
                        1000 + i * 10,
                        Vector3::zeros(),
                        Vector3::zeros(),
                    )),
                )
            })
            .collect();
        records.push(rec(
            "/cmd",
            Message::Control(Control::new(1000, vec!["v".into()], vec![0.5]).unwrap()),
        ));
        let recording = Recording {
            records,
            warnings: Vec::new(),
        };
        let topics = ReplayTopics {
            imu: Some("/imu".into()),
            control: Some("/cmd".into()),
            ..ReplayTopics::default()
        };
        let mut robot = Replay::new(&recording, &topics, None).unwrap();
        assert_eq!(robot.now_ns(), 1000);
        let mut buf = Vec::new();
        robot.imu().unwrap().poll_imu(&mut buf).unwrap();
        assert_eq!(buf.len(), 1, "the sample at the start time");
        assert_eq!(robot.step(25).unwrap(), 1025);
        buf.clear();
        robot.imu().unwrap().poll_imu(&mut buf).unwrap();
        assert_eq!(
            buf.iter().map(|s| s.stamp_ns).collect::<Vec<_>>(),
            [1010, 1020]
        );
        let act = robot.actuator().unwrap();
        assert_eq!(act.actuator_names(), ["v"]);
        act.command(&Control::new(1025, vec!["v".into()], vec![1.0]).unwrap())
            .unwrap();
        assert!(
            act.command(&Control::new(1025, vec!["w".into()], vec![1.0]).unwrap())
                .is_err()
        );
        act.stop().unwrap();
        assert_eq!(robot.replay_actuator().unwrap().commanded.len(), 2);
        assert!(robot.camera().is_none());
        assert!(robot.step(0).is_err());
        while robot.step(100).is_ok() {}
        assert!(matches!(robot.step(1), Err(Error::EndOfData { .. })));
        assert!(Replay::new(&recording, &ReplayTopics::default(), None).is_err());
        let bad = ReplayTopics {
            camera: Some("/imu".into()),
            ..ReplayTopics::default()
        };
        assert!(Replay::new(&recording, &bad, None).is_err());
    }
}
