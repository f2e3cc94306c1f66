//! The machinery the touching and clearing procedures share, written against
//! [`hal::Robot`]: emulated acceleration commands on a camera axis, the efference copy
//! pushed into sliding windows, per-frame `Phi_W` measurement, the open-loop oscillation
//! of the measurement phase (Fig. 3.2 A) and the embodied closed-loop approach (Fig. 3.2
//! C, (3.12)).

use hal::msg::{Control, ImageFrame, TactileFrame};
use hal::traits::Robot;

use crate::control::{Pid, PidGains};
use crate::error::{Error, Result};
use crate::estimate::{EmbodiedState, WindowParams};
use crate::input::Segment;
use crate::sliding::SlidingWindow;
use crate::vision::{Extent, Feature, VisionScratch, measure};

/// An actuator that moves the robot along one camera axis: its name and the sign that
/// turns "toward +axis" into its input.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AxisMap {
    /// Actuator name (one of [`hal::Actuator::actuator_names`]).
    pub name: String,
    /// `+1` or `-1`.
    pub sign: f64,
}

impl AxisMap {
    /// A map for `name` with `sign`.
    pub fn new(name: &str, sign: f64) -> Self {
        Self {
            name: name.to_string(),
            sign,
        }
    }
}

/// Settings shared by the measurement and approach phases.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MotionParams {
    /// Moves the camera along its optical axis (toward the scene for positive input).
    pub forward: AxisMap,
    /// Moves the camera along its x axis (to the right); `None` to leave it alone.
    pub lateral: Option<AxisMap>,
    /// When the base emulates acceleration with a leaky integrator of this time constant
    /// (its own software, 3.4.1; seconds, not a unit of distance), the procedure feeds the
    /// leak forward so the commanded acceleration is the effected one, and its efference
    /// copy follows the integrator exactly. `None` for a true acceleration input.
    pub leak_time_constant_s: Option<f64>,
    /// Control period (s).
    pub control_period_s: f64,
    /// Period of the open-loop sinusoidal acceleration (s): 3 s (1/3 Hz).
    pub oscillation_period_s: f64,
    /// Duration of the oscillation (s): 10 s.
    pub oscillation_s: f64,
    /// Amplitude of the acceleration (embodied units): `0.25 w^2` oscillates 25 cm at
    /// `b = 1`. The input `A cos(w t)` toward the scene moves the camera `2 A / w^2 b`
    /// toward it and back.
    pub oscillation_accel: f64,
    /// Sliding window (s): 3 s.
    pub window_s: f64,
    /// Excitation check and minimum samples.
    pub window: WindowParams,
    /// Span of the known-scale state estimate during the approach (s).
    pub state_span_s: f64,
    /// Approach speed (embodied units per s): 0.3.
    pub approach_speed: f64,
    /// Gains on the distance (along the optical axis), as if `b = 1`.
    pub gains: PidGains,
    /// Gains on the lateral offset.
    pub lateral_gains: PidGains,
    /// Largest acceleration command (embodied units).
    pub max_accel: f64,
    /// Frames without the feature after which the procedure gives up (s).
    pub lost_after_s: f64,
}

impl Default for MotionParams {
    /// A camera looking left on an omnidirectional base (`ay` forward, `ax` lateral).
    /// The dissertation's (3.4.1, 3.4.2): the 10 s leak, a 1/3 Hz oscillation for 10 s of
    /// 25 cm amplitude at `b = 1`, the 3 s window, the approach at 0.3 embodied units per
    /// second. Ours (the text does not give them): the 10 ms control period, the 0.6 s
    /// span of the state fit, the PID gains, the 2 units/s^2 acceleration limit and the
    /// 1 s without a measurement that counts as lost.
    fn default() -> Self {
        let w = 2.0 * std::f64::consts::PI / 3.0;
        Self {
            forward: AxisMap::new("ay", 1.0),
            lateral: Some(AxisMap::new("ax", 1.0)),
            leak_time_constant_s: Some(10.0),
            control_period_s: 0.01,
            oscillation_period_s: 3.0,
            oscillation_s: 10.0,
            oscillation_accel: 0.25 * w * w,
            window_s: 3.0,
            window: WindowParams::default(),
            state_span_s: 0.6,
            approach_speed: 0.3,
            gains: PidGains::triple_pole(1.5),
            lateral_gains: PidGains::critically_damped(1.5),
            max_accel: 2.0,
            lost_after_s: 1.0,
        }
    }
}

/// One time step of the record (for plots like Figs. 3.3, 3.4, 3.7).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TraceRow {
    /// Time (s).
    pub t_s: f64,
    /// Acceleration toward the scene (embodied units).
    pub u_forward: f64,
    /// Lateral acceleration (embodied units).
    pub u_lateral: f64,
    /// The newest `Phi_W` (NaN when none).
    pub phi: f64,
    /// Estimated scale `d/b` (NaN before the first estimate).
    pub d_over_b: f64,
    /// Estimated distance along the optical axis (embodied).
    pub z_over_b: f64,
    /// Estimated velocity along the optical axis (embodied per s).
    pub vz_over_b: f64,
    /// Estimated lateral position (embodied).
    pub x_over_b: f64,
    /// 0 measuring, 1 approaching, 2 in contact / done.
    pub phase: u8,
}

/// The running state of a procedure on one robot.
pub(crate) struct Runner {
    pub(crate) params: MotionParams,
    feature: Feature,
    names: Vec<String>,
    control: Control,
    /// Leaky-integrator states of the forward and lateral commands.
    v_cmd: [f64; 2],
    pub(crate) z_window: SlidingWindow,
    pub(crate) x_window: SlidingWindow,
    frames: Vec<ImageFrame>,
    tactile: Vec<TactileFrame>,
    vision: VisionScratch,
    calibration: embodied_core::camera::Camera,
    pub(crate) last_extent: Option<(f64, Extent)>,
    pub(crate) trace: Vec<TraceRow>,
    pub(crate) t_start_s: f64,
    /// Allow frames without the feature (dead reckoning on the efference copy).
    pub(crate) blind_ok: bool,
    /// Dead-reckoned state `[z, vz, x, vx]` (embodied) at the current time.
    dr: Option<[f64; 4]>,
}

impl Runner {
    pub(crate) fn new(
        robot: &mut dyn Robot,
        params: MotionParams,
        feature: Feature,
    ) -> Result<Self> {
        if !(params.control_period_s > 0.0 && params.control_period_s.is_finite()) {
            return Err(Error::invalid("control_period_s", "must be positive"));
        }
        if let Some(tau) = params.leak_time_constant_s
            && !(tau > 0.0 && tau.is_finite())
        {
            return Err(Error::invalid("leak_time_constant_s", "must be positive"));
        }
        let calibration = robot
            .camera()
            .ok_or(Error::MissingDevice("camera"))?
            .calibration()
            .ok_or(Error::MissingDevice("camera calibration"))?;
        let act = robot.actuator().ok_or(Error::MissingDevice("actuator"))?;
        let names: Vec<String> = act.actuator_names().to_vec();
        let mut needed = vec![&params.forward.name];
        if let Some(l) = &params.lateral {
            needed.push(&l.name);
        }
        for n in needed {
            if !names.contains(n) {
                return Err(Error::invalid(
                    "forward/lateral",
                    format!("the robot has no actuator `{n}`; it has {names:?}"),
                ));
            }
        }
        let control = Control::new(0, names.clone(), vec![0.0; names.len()])?;
        let t_start_s = robot.now_s();
        Ok(Self {
            z_window: SlidingWindow::new(params.window_s, params.window)?,
            x_window: SlidingWindow::new(params.window_s, params.window)?,
            params,
            feature,
            names,
            control,
            v_cmd: [0.0; 2],
            frames: Vec::new(),
            tactile: Vec::new(),
            vision: VisionScratch::default(),
            calibration,
            last_extent: None,
            trace: Vec::new(),
            t_start_s,
            blind_ok: false,
            dr: None,
        })
    }

    /// Applies accelerations of the camera (embodied, toward the scene and to the right)
    /// for one control period; returns whether the touch sensor reports contact. The
    /// windows hold the scene's position relative to the camera, whose acceleration is
    /// the opposite.
    pub(crate) fn step(&mut self, robot: &mut dyn Robot, a_fwd: f64, a_lat: f64) -> Result<bool> {
        let p = &self.params;
        let a = [
            a_fwd.clamp(-p.max_accel, p.max_accel),
            if p.lateral.is_some() {
                a_lat.clamp(-p.max_accel, p.max_accel)
            } else {
                0.0
            },
        ];
        let leak = p.leak_time_constant_s;
        let u = [0, 1].map(|k| a[k] + leak.map_or(0.0, |tau| self.v_cmd[k] / tau));
        let vals = self.control.values_mut();
        vals.iter_mut().for_each(|v| *v = 0.0);
        for (k, map) in [Some(&p.forward), p.lateral.as_ref()].iter().enumerate() {
            if let Some(m) = map
                && let Some(i) = self.names.iter().position(|n| n == &m.name)
            {
                vals[i] = m.sign * u[k];
            }
        }
        let t0_ns = robot.now_ns();
        self.control.stamp_ns = t0_ns;
        robot
            .actuator()
            .ok_or(Error::MissingDevice("actuator"))?
            .command(&self.control)?;
        let t1_ns = robot.step((self.params.control_period_s * 1e9).round() as i64)?;
        let (t0, t1) = (t0_ns as f64 * 1e-9, t1_ns as f64 * 1e-9);
        let h = t1 - t0;
        // Efference copy: the acceleration the integrator effected over the step.
        let decay = leak.map_or(1.0, |tau| (-h / tau).exp());
        for (v, uk) in self.v_cmd.iter_mut().zip(u) {
            *v = match leak {
                Some(tau) => *v * decay + tau * uk * (1.0 - decay),
                None => *v + uk * h,
            };
        }
        // Z (distance) decreases when accelerating toward the scene.
        self.z_window
            .push_input(Segment::new(t0, t1, -a[0], -a[0] * decay))?;
        // The target's lateral position relative to the camera moves opposite to it.
        self.x_window
            .push_input(Segment::new(t0, t1, -a[1], -a[1] * decay))?;
        if let Some(dr) = &mut self.dr {
            let (az, ax) = (-a[0], -a[1]);
            dr[0] += dr[1] * h + 0.5 * az * h * h;
            dr[1] += az * h;
            dr[2] += dr[3] * h + 0.5 * ax * h * h;
            dr[3] += ax * h;
        }
        // Frames.
        self.frames.clear();
        robot
            .camera()
            .ok_or(Error::MissingDevice("camera"))?
            .poll_frames(&mut self.frames)?;
        let mut phi_now = f64::NAN;
        for f in &self.frames {
            if let Some(e) = measure(f, &self.calibration, &self.feature, &mut self.vision)?
                && e.width() > 0.0
            {
                let t = f.stamp_ns as f64 * 1e-9;
                let phi = e.phi();
                self.z_window.push_phi(t, phi)?;
                self.x_window.push_phi(t, e.centre() * phi)?;
                self.last_extent = Some((t, e));
                phi_now = phi;
                if let Feature::Opening { sides, .. } = self.feature {
                    let fx = self.calibration.width() as f64;
                    let _ = fx;
                    let cx_px = self.centre_px(e.centre());
                    self.feature = Feature::Opening {
                        sides,
                        reference_px: cx_px,
                    };
                }
            }
        }
        if let Some((t, _)) = self.last_extent {
            if t1 - t > self.params.lost_after_s && !self.blind_ok {
                return Err(Error::TargetLost(format!(
                    "no frame showed it for {:.2} s",
                    t1 - t
                )));
            }
        } else if t1 - self.t_start_s > self.params.lost_after_s {
            return Err(Error::TargetLost("no frame has shown it".into()));
        }
        // Touch sensor.
        let mut touched = false;
        if let Some(ts) = robot.tactile() {
            self.tactile.clear();
            ts.poll_tactile(&mut self.tactile)?;
            touched = self.tactile.iter().any(|f| match &f.image {
                hal::msg::FrameImage::Gray(g) => g.as_slice().iter().any(|&v| v > 0.5),
                hal::msg::FrameImage::Rgb(g) => g.as_slice().iter().any(|v| v[0] > 127),
            });
        }
        self.trace.push(TraceRow {
            t_s: t1 - self.t_start_s,
            u_forward: a[0],
            u_lateral: a[1],
            phi: phi_now,
            d_over_b: f64::NAN,
            z_over_b: f64::NAN,
            vz_over_b: f64::NAN,
            x_over_b: f64::NAN,
            phase: 0,
        });
        Ok(touched)
    }

    fn centre_px(&self, x_norm: f64) -> f64 {
        match self.calibration.model() {
            embodied_core::camera::CameraModel::Pinhole(p) => p.cx() + p.fx() * x_norm,
            _ => {
                let cy = self.calibration.height() as f64 * 0.5;
                self.calibration
                    .project(&nalgebra::Vector3::new(x_norm, 0.0, 1.0))
                    .map_or(self.calibration.width() as f64 * 0.5, |p| {
                        let _ = cy;
                        p.x
                    })
            }
        }
    }

    /// After [`hal::Actuator::stop`]: the integrator is at rest.
    pub(crate) fn rest(&mut self) {
        self.v_cmd = [0.0; 2];
        self.dr = None;
    }

    /// The open-loop measurement phase: `A cos(w t)` toward the scene for the
    /// oscillation time; then (3.11) over the last window, converted to embodied units.
    /// Records the sliding-window estimate at every frame (Fig. 3.3).
    pub(crate) fn measure_phase(&mut self, robot: &mut dyn Robot) -> Result<EmbodiedState> {
        let w = 2.0 * std::f64::consts::PI / self.params.oscillation_period_s;
        let steps = (self.params.oscillation_s / self.params.control_period_s).round() as usize;
        let t_start = robot.now_s();
        let mut last = None;
        for _ in 0..steps {
            // The cosine at the middle of the hold, so the held input has no mean offset.
            let t = robot.now_s() - t_start + 0.5 * self.params.control_period_s;
            let a = self.params.oscillation_accel * (w * t).cos();
            let touched = self.step(robot, a, 0.0)?;
            if touched {
                return Err(Error::invalid(
                    "start",
                    "the robot touched the scene during the open-loop oscillation; start farther away",
                ));
            }
            let full = robot.now_s() - t_start >= self.params.window_s;
            if full && self.trace.last().is_some_and(|r| r.phi.is_finite()) {
                if let Ok(s) = self
                    .z_window
                    .estimate_unbiased()
                    .and_then(|s| s.to_embodied())
                {
                    last = Some(s);
                    let row = self.trace.last_mut().map(|r| {
                        r.d_over_b = s.d_over_b;
                        r.z_over_b = s.x_end_over_b;
                        r.vz_over_b = s.v_end_over_b;
                    });
                    let _ = row;
                }
            }
        }
        match self.z_window.estimate_unbiased() {
            Ok(s) => s.to_embodied(),
            Err(e) => last.ok_or(e),
        }
    }

    /// The state along the optical axis and laterally (embodied) at `now_s`, given
    /// `d/b`: `((z, vz), (x, vx))`. Fitted over the newest frames (known scale) and
    /// propagated to now with the efference copy; with no recent frame and
    /// [`Runner::blind_ok`], dead-reckoned on the efference copy alone.
    pub(crate) fn state(&mut self, d_over_b: f64, now_s: f64) -> Result<((f64, f64), (f64, f64))> {
        let span = self.params.state_span_s;
        let fresh = self
            .last_extent
            .is_some_and(|(t, _)| now_s - t < 2.0 * self.params.control_period_s + 0.1);
        if fresh || !self.blind_ok || self.dr.is_none() {
            let z = self.z_window.estimate_with_scale(d_over_b, span)?;
            let x = self.x_window.estimate_with_scale(d_over_b, span)?;
            let (zn, vzn) = self.z_window.propagate(&z, now_s)?;
            let (xn, vxn) = self.x_window.propagate(&x, now_s)?;
            self.dr = Some([zn, vzn, xn, vxn]);
        }
        let dr = self.dr.unwrap_or([f64::NAN; 4]);
        Ok(((dr[0], dr[1]), (dr[2], dr[3])))
    }

    /// A controller for the distance and one for the lateral offset.
    pub(crate) fn controllers(&self) -> Result<(Pid, Pid)> {
        Ok((
            Pid::new(self.params.gains, 1.0)?,
            Pid::new(self.params.lateral_gains, 1.0)?,
        ))
    }
}
