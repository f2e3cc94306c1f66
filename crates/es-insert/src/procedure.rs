//! The insertion procedure (section 4.3): the extremum seeking controller (4.4, 4.5) wiggles
//! the tip pose `[X Y Z alpha beta gamma]` (m, rad; intrinsic x-y-z Euler angles) to
//! minimize the objective (4.3) built from the calibrated arm's position and the tactile
//! strain (4.1); it stops at success (`L_insertion < 0.5 mm`) and aborts at the strain
//! safety limit or the time limit.
//!
//! `hal` has a tactile-sensor trait but no arm pose command and readback, so the procedure
//! runs against the small [`Rig`] trait below: command a tip pose and advance one tick,
//! read the measured pose and, when one arrived, the tactile frame. The simulator's
//! insertion world implements it through an adapter in the experiment, a real arm through
//! `es-insert control --stdio`. [`Controller`] is the per-tick state machine both use.

use embodied_core::image::GrayImage;

use crate::esc::{Esc, EscParams};
use crate::objective::{DISSERTATION_LAMBDA_M_PER_PX, DISSERTATION_SUCCESS_MARGIN_M, Objective};
use crate::strain::{StrainParams, StrainReading, TactileStrain};
use crate::stuck::{BackoffParams, StuckDetector};
use crate::{Error, Result};

/// A tip pose `[X Y Z alpha beta gamma]` (m, rad).
pub type Pose6 = [f64; 6];

/// `[x y z a b c]` (mm, degrees: the wire's and the world's units) to `[X Y Z alpha beta
/// gamma]` (m, rad).
pub fn si_from_mm_deg(p: &[f64; 6]) -> Pose6 {
    [
        p[0] * 1e-3,
        p[1] * 1e-3,
        p[2] * 1e-3,
        p[3].to_radians(),
        p[4].to_radians(),
        p[5].to_radians(),
    ]
}

/// `[X Y Z alpha beta gamma]` (m, rad) to `[x y z a b c]` (mm, degrees).
pub fn mm_deg_from_si(p: &Pose6) -> [f64; 6] {
    [
        p[0] * 1e3,
        p[1] * 1e3,
        p[2] * 1e3,
        p[3].to_degrees(),
        p[4].to_degrees(),
        p[5].to_degrees(),
    ]
}

/// What the rig reports after a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Time (s).
    pub t_s: f64,
    /// The calibrated arm's measured tip pose.
    pub pose: Pose6,
    /// Whether a new tactile frame arrived in this tick ([`Rig::frame`] holds it).
    pub new_frame: bool,
}

/// An arm holding the object in a tactile grasp, advanced one tick at a time.
pub trait Rig {
    /// The current measurement without moving (the first call delivers the reference
    /// tactile frame).
    ///
    /// # Errors
    /// When the rig fails ([`Error::Rig`]).
    fn read(&mut self) -> Result<Measurement>;

    /// Commands the tip pose and advances one tick.
    ///
    /// # Errors
    /// When the rig fails ([`Error::Rig`]).
    fn step(&mut self, command: &Pose6) -> Result<Measurement>;

    /// The last tactile frame.
    fn frame(&self) -> &GrayImage;
}

/// Parameters of the procedure (the dissertation's as `Default`).
#[derive(Debug, Clone, PartialEq)]
pub struct InsertParams {
    /// The controller (dissertation: [`EscParams::dissertation`]).
    pub esc: EscParams,
    /// The strain measurement.
    pub strain: StrainParams,
    /// `lambda` of (4.3) (m / px). Default 0.0005.
    pub lambda_m_per_px: f64,
    /// Success margin on `L_insertion` (m). Default 0.5 mm.
    pub success_margin_m: f64,
    /// Abort when the corner-displacement norm exceeds this (px). The dissertation names a
    /// limit without its value; default 60 px (about 1 mm of shear at every corner, a
    /// quarter of what makes the simulated key slip in the grasp).
    pub strain_limit_px: f64,
    /// Abort after this long (s). Default 1500 (the dissertation's slowest success took
    /// 1360 s).
    pub time_limit_s: f64,
    /// The stuck detector with back-off (`None`: the dissertation's plain controller).
    pub backoff: Option<BackoffParams>,
}

impl Default for InsertParams {
    fn default() -> Self {
        Self {
            esc: EscParams::dissertation(),
            strain: StrainParams::default(),
            lambda_m_per_px: DISSERTATION_LAMBDA_M_PER_PX,
            success_margin_m: DISSERTATION_SUCCESS_MARGIN_M,
            strain_limit_px: 60.0,
            time_limit_s: 1500.0,
            backoff: None,
        }
    }
}

/// Why a trial was aborted.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum Abort {
    /// The strain exceeded the safety limit.
    StrainLimit {
        /// The corner-displacement norm seen (px).
        strain_px: f64,
        /// The limit (px).
        limit_px: f64,
    },
    /// The time limit passed.
    TimeLimit {
        /// Time since the start (s).
        elapsed_s: f64,
    },
}

impl Abort {
    /// `"strain_limit"` or `"time_limit"`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Abort::StrainLimit { .. } => "strain_limit",
            Abort::TimeLimit { .. } => "time_limit",
        }
    }
}

/// The controller's state after a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum State {
    /// Wiggling and descending.
    Seeking,
    /// The last frame did not register: the estimate holds.
    Holding {
        /// Why the frame did not register.
        status: lk_tracker::Status,
    },
    /// Done: `L_insertion < 0.5 mm` (the controller's claim, from the arm's position).
    Succeeded,
    /// Aborted.
    Aborted(Abort),
}

impl State {
    /// Whether the trial is over.
    pub fn is_final(&self) -> bool {
        matches!(self, State::Succeeded | State::Aborted(_))
    }

    /// `"seeking"`, `"holding"`, `"succeeded"`, `"aborted"`.
    pub fn as_str(&self) -> &'static str {
        match self {
            State::Seeking => "seeking",
            State::Holding { .. } => "holding",
            State::Succeeded => "succeeded",
            State::Aborted(_) => "aborted",
        }
    }
}

/// One tick's decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// The tip pose to command next (4.4).
    pub command: Pose6,
    /// The state.
    pub state: State,
    /// The objective (4.3) of this tick's frame, when one arrived and registered.
    pub loss: Option<f64>,
    /// This tick's strain reading, when a frame arrived.
    pub strain: Option<StrainReading>,
    /// Whether the stuck detector backed off at this tick.
    pub backed_off: bool,
}

/// The per-tick controller (see the module docs).
#[derive(Debug, Clone)]
pub struct Controller {
    params: InsertParams,
    objective: Objective,
    esc: Esc,
    strain: TactileStrain,
    stuck: Option<StuckDetector>,
    t0_s: f64,
    state: State,
    command: Pose6,
    frames: usize,
    unregistered: usize,
    max_strain_px: f64,
}

impl Controller {
    /// A controller starting at measured pose `start` at time `t0_s`, `depth_m` to insert.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on invalid parameters or a non-finite start; the
    /// controller must have six channels.
    pub fn new(params: InsertParams, start: Pose6, t0_s: f64, depth_m: f64) -> Result<Self> {
        if params.esc.channels.len() != 6 {
            return Err(Error::invalid(
                "esc",
                format!(
                    "the insertion controller wiggles 6 coordinates, got {} channels",
                    params.esc.channels.len()
                ),
            ));
        }
        embodied_core::check::positive("strain_limit_px", params.strain_limit_px)?;
        embodied_core::check::positive("time_limit_s", params.time_limit_s)?;
        if !t0_s.is_finite() {
            return Err(Error::invalid(
                "t0_s",
                format!("must be finite, got {t0_s}"),
            ));
        }
        let objective = Objective {
            y0_m: start[1],
            depth_m,
            lambda_m_per_px: params.lambda_m_per_px,
            success_margin_m: params.success_margin_m,
        };
        objective.validate()?;
        let esc = Esc::new(params.esc.clone(), &start)?;
        let strain = TactileStrain::new(params.strain.clone())?;
        let stuck = params.backoff.map(StuckDetector::new).transpose()?;
        Ok(Self {
            objective,
            esc,
            strain,
            stuck,
            t0_s,
            state: State::Seeking,
            command: start,
            frames: 0,
            unregistered: 0,
            max_strain_px: 0.0,
            params,
        })
    }

    /// The objective.
    pub fn objective(&self) -> &Objective {
        &self.objective
    }

    /// The estimate `theta_hat`.
    pub fn estimate(&self) -> Pose6 {
        let e = self.esc.estimate();
        [e[0], e[1], e[2], e[3], e[4], e[5]]
    }

    /// The controller's low-passed demodulated signal per channel (the gradient estimate
    /// up to the factor `b_i Re G_hpf(w_i) / 2`; see [`Esc::gradient_signal`]).
    pub fn gradient_signal(&self) -> &[f64] {
        self.esc.gradient_signal()
    }

    /// The state.
    pub fn state(&self) -> State {
        self.state
    }

    /// Frames seen, frames that did not register, largest corner norm seen (px), back-offs.
    pub fn counts(&self) -> (usize, usize, f64, usize) {
        (
            self.frames,
            self.unregistered,
            self.max_strain_px,
            self.stuck.as_ref().map_or(0, |s| s.backoffs()),
        )
    }

    /// One tick: the measured pose at `t_s` and the tactile frame if one arrived.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a non-finite pose or a time going back;
    /// [`Error::Tracker`] when the tracker refuses the frame.
    pub fn on_tick(
        &mut self,
        t_s: f64,
        pose: &Pose6,
        frame: Option<&GrayImage>,
    ) -> Result<Decision> {
        if let Some(bad) = pose.iter().find(|v| !v.is_finite()) {
            return Err(Error::invalid("pose", format!("must be finite, got {bad}")));
        }
        let mut decision = Decision {
            command: self.command,
            state: self.state,
            loss: None,
            strain: None,
            backed_off: false,
        };
        if self.state.is_final() {
            return Ok(decision);
        }
        if let Some(frame) = frame {
            self.frames += 1;
            let reading = self.strain.update(frame)?;
            decision.strain = Some(reading);
            match reading {
                StrainReading::Registered {
                    strain_px,
                    corner_norm_px,
                    ..
                } => {
                    self.max_strain_px = self.max_strain_px.max(corner_norm_px);
                    if corner_norm_px > self.params.strain_limit_px {
                        self.state = State::Aborted(Abort::StrainLimit {
                            strain_px: corner_norm_px,
                            limit_px: self.params.strain_limit_px,
                        });
                        decision.state = self.state;
                        return Ok(decision);
                    }
                    let loss = self.objective.loss(pose[1], strain_px);
                    self.esc.update(t_s, loss)?;
                    decision.loss = Some(loss);
                    self.state = State::Seeking;
                    let estimate = self.estimate();
                    if let Some(stuck) = self.stuck.as_mut() {
                        if stuck.observe(t_s, pose[1], strain_px > 0.0) {
                            let retry = stuck.back_off(&estimate);
                            self.esc.set_estimate(&retry)?;
                            self.esc.hold();
                            decision.backed_off = true;
                        }
                    }
                }
                StrainReading::Unregistered { status } => {
                    self.unregistered += 1;
                    self.esc.hold();
                    self.state = State::Holding { status };
                }
            }
        }
        if self.objective.succeeded(pose[1]) {
            self.state = State::Succeeded;
        } else if t_s - self.t0_s >= self.params.time_limit_s {
            self.state = State::Aborted(Abort::TimeLimit {
                elapsed_s: t_s - self.t0_s,
            });
        } else {
            let mut command = [0.0; 6];
            self.esc.modulated_into(t_s, &mut command)?;
            self.command = command;
        }
        decision.command = self.command;
        decision.state = self.state;
        Ok(decision)
    }
}

/// One row of a trial's trace (at every registered frame), for Fig. 4.4.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TraceRow {
    /// Time since the start (s).
    pub t_s: f64,
    /// The objective (4.3).
    pub loss: f64,
    /// The strain after the dead band (px).
    pub strain_px: f64,
    /// The estimate `theta_hat` (m, rad).
    pub estimate: Pose6,
}

/// How a trial ended.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Outcome {
    /// The controller declared success (`L_insertion < 0.5 mm` from the arm's position).
    pub succeeded: bool,
    /// Why it aborted, if it did.
    pub abort: Option<Abort>,
    /// Time from the start to the end (s).
    pub time_s: f64,
    /// Ticks taken.
    pub ticks: usize,
    /// Tactile frames seen.
    pub frames: usize,
    /// Frames that did not register.
    pub unregistered_frames: usize,
    /// Largest corner-displacement norm seen (px).
    pub max_strain_px: f64,
    /// Back-offs of the stuck detector.
    pub backoffs: usize,
    /// The final estimate (m, rad).
    pub estimate: Pose6,
}

/// Runs one insertion on `rig`, `depth_m` to go from where the tip is, and returns how it
/// ended; `trace` (if given) receives a row per registered frame.
///
/// # Errors
/// As [`Controller::new`] and [`Controller::on_tick`], and the rig's errors.
pub fn insert(
    rig: &mut dyn Rig,
    params: &InsertParams,
    depth_m: f64,
    mut trace: Option<&mut Vec<TraceRow>>,
) -> Result<Outcome> {
    let first = rig.read()?;
    let mut controller = Controller::new(params.clone(), first.pose, first.t_s, depth_m)?;
    let mut m = first;
    let mut ticks = 0;
    loop {
        let frame = m.new_frame.then(|| rig.frame());
        let d = controller.on_tick(m.t_s, &m.pose, frame)?;
        if let (Some(trace), Some(loss), Some(StrainReading::Registered { strain_px, .. })) =
            (trace.as_deref_mut(), d.loss, d.strain)
        {
            trace.push(TraceRow {
                t_s: m.t_s - first.t_s,
                loss,
                strain_px,
                estimate: controller.estimate(),
            });
        }
        if d.state.is_final() {
            break;
        }
        m = rig.step(&d.command)?;
        ticks += 1;
    }
    let (frames, unregistered_frames, max_strain_px, backoffs) = controller.counts();
    let (succeeded, abort) = match controller.state() {
        State::Succeeded => (true, None),
        State::Aborted(a) => (false, Some(a)),
        _ => (false, None),
    };
    Ok(Outcome {
        succeeded,
        abort,
        time_s: m.t_s - first.t_s,
        ticks,
        frames,
        unregistered_frames,
        max_strain_px,
        backoffs,
        estimate: controller.estimate(),
    })
}
