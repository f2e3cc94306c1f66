//! The time-ordered IMU and frame events of a sequence, generated lazily (no images).

use super::TtcSequence;
use crate::imu::SimImu;
use crate::trajectory::{SinusoidTrajectory, StartAtRest};

/// One time-ordered event of a sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// A gyro sample: angular velocity (rad/s, camera frame).
    Gyro {
        /// Stamp (s).
        t_s: f64,
        /// Angular velocity (rad/s).
        gyro_rps: [f64; 3],
    },
    /// An accelerometer sample: specific force (m/s^2, camera frame).
    Accel {
        /// Stamp (s).
        t_s: f64,
        /// Specific force (m/s^2).
        accel_mps2: [f64; 3],
    },
    /// A frame: render it with [`TtcSequence::render_frame_into`].
    Frame {
        /// Stamp (s).
        t_s: f64,
        /// Frame index.
        index: usize,
    },
}

impl Event {
    /// The event's stamp (s).
    pub fn t_s(&self) -> f64 {
        match *self {
            Event::Gyro { t_s, .. } | Event::Accel { t_s, .. } | Event::Frame { t_s, .. } => t_s,
        }
    }
}

/// The time-ordered events of a [`TtcSequence`] (see [`TtcSequence::events`]); on equal
/// stamps the order is gyro, accelerometer, frame.
pub struct EventStream<'a> {
    pub(super) seq: &'a TtcSequence,
    pub(super) imu: SimImu<&'a StartAtRest<SinusoidTrajectory>>,
    pub(super) gyro: Option<(f64, [f64; 3])>,
    pub(super) accel: Option<(f64, [f64; 3])>,
    pub(super) next_frame: usize,
}

impl std::fmt::Debug for EventStream<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EventStream")
            .field("sequence", &self.seq.spec.name)
            .field("next_frame", &self.next_frame)
            .finish_non_exhaustive()
    }
}

impl Iterator for EventStream<'_> {
    type Item = Event;

    fn next(&mut self) -> Option<Event> {
        let end_s = self.seq.spec.duration_s;
        if self.gyro.is_none() {
            let (t, g) = self.imu.next_gyro();
            self.gyro = Some((t as f64 * 1e-9, [g.x, g.y, g.z]));
        }
        if self.accel.is_none() {
            let (t, a) = self.imu.next_accel();
            self.accel = Some((t as f64 * 1e-9, [a.x, a.y, a.z]));
        }
        let (tg, g) = self.gyro?;
        let (ta, a) = self.accel?;
        let tf = if self.next_frame < self.seq.frames {
            self.seq.frame_time_s(self.next_frame)
        } else {
            f64::INFINITY
        };
        let tg = if tg <= end_s { tg } else { f64::INFINITY };
        let ta = if ta <= end_s { ta } else { f64::INFINITY };
        if tg.is_infinite() && ta.is_infinite() && tf.is_infinite() {
            return None;
        }
        if tg <= ta && tg <= tf {
            self.gyro = None;
            Some(Event::Gyro {
                t_s: tg,
                gyro_rps: g,
            })
        } else if ta <= tf {
            self.accel = None;
            Some(Event::Accel {
                t_s: ta,
                accel_mps2: a,
            })
        } else {
            let index = self.next_frame;
            self.next_frame += 1;
            Some(Event::Frame { t_s: tf, index })
        }
    }
}
