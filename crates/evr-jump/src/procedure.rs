//! The measurement and jump procedure of 3.4.4 against `hal`: find lift-off, climb to
//! the top of the stroke, oscillate with PID around the middle, log `(t, u, phi)`; then
//! settle to the bottom, tilt, and play a plan open loop with the legs off after it.
//!
//! Two choices of ours where the dissertation leaves the procedure open, both so that the
//! body stays inside the model (3.22) — foot on the ground, away from the stroke's ends —
//! at every gap, lag, gain and resolution of the sweeps: the top of the stroke is where
//! `phi` stops rising (a stall, robust to pixel quantization: at 3 m one pixel is 3 cm of
//! height), and the oscillation's amplitude is rehearsed before the log and the PID's
//! reference scaled so the body's own peak-to-peak is half the stroke (a PID's tracking
//! gain at 1 Hz is not 1, and an oscillation that hits the stroke's end lifts the foot).
//!
//! The robot exposes a camera and the actuators `leg` (command, embodied units),
//! `legs_on` (1 or 0: 0 cuts the leg force at once) and `tilt_rad` (legs tilted forward
//! from vertical). Feedback is vision only: the PID regulates `phi`, with errors in
//! multiples of `phi` at the bottom position and commands in multiples of the lift-off
//! command, so its gains hold for any distance to the line and any leg gain (both
//! scales cancel); they depend only on gravity and the body's height.

use hal::msg::{Control, ImageFrame};
use hal::traits::Robot;

use crate::error::{Error, Result};
use crate::line::LineDetector;
use crate::log::MeasurementLog;
use crate::plan::JumpPlan;

/// Settings of [`measure`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasureParams {
    /// Control step (s). Default 0.001.
    pub dt_s: f64,
    /// First command of the lift-off search (embodied units). Default 0.05.
    pub ramp_start: f64,
    /// The search command doubles every this many seconds. Default 0.5.
    pub ramp_doubling_s: f64,
    /// Rise of `phi` that counts as lift-off, as a fraction of `phi` at the bottom.
    /// Default 0.01.
    pub lift_fraction: f64,
    /// Climb and descent rate of the PID reference, fractions of bottom `phi` per
    /// second. Default 1.
    pub climb_rate: f64,
    /// The top of the stroke: `phi` has not risen for this long while the reference
    /// climbs (s). Default 0.5 (longer than one pixel's worth of climb at 4 m).
    pub top_stall_s: f64,
    /// Time held at the middle before the oscillation: the log's head (s). Default 4.
    pub history_s: f64,
    /// Oscillation period (s). Default 1.
    pub period_s: f64,
    /// Oscillation duration (s). Default 10.
    pub oscillation_s: f64,
    /// Amplitude as a fraction of the stroke (bottom to top). Default 0.25.
    pub amplitude_fraction: f64,
    /// Rehearsals of two periods each before the log; after each, the reference's
    /// amplitude is scaled by the ratio of the wanted to the seen peak-to-peak `phi`
    /// (clamped to `[0.2, 3]` of the nominal). Default 2; 0 plays the nominal amplitude.
    pub rehearsals: usize,
    /// PID gains in lift-off commands per bottom-`phi` of error (and per second).
    pub kp: f64,
    /// Integral gain.
    pub ki: f64,
    /// Derivative gain (s).
    pub kd: f64,
    /// The line detector.
    pub detector: LineDetector,
}

impl MeasureParams {
    /// Defaults for a camera with `fy_px`, `cy_px`.
    pub fn new(fy_px: f64, cy_px: f64) -> Self {
        Self {
            dt_s: 1e-3,
            ramp_start: 0.05,
            ramp_doubling_s: 0.5,
            lift_fraction: 0.01,
            climb_rate: 1.0,
            top_stall_s: 0.5,
            history_s: 4.0,
            period_s: 1.0,
            oscillation_s: 10.0,
            amplitude_fraction: 0.25,
            rehearsals: 2,
            kp: 0.05,
            ki: 0.05,
            kd: 0.05,
            detector: LineDetector::red(fy_px, cy_px),
        }
    }
}

/// What [`measure`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// The log from `history_s` before the oscillation to its end.
    pub log: MeasurementLog,
    /// `phi` at the bottom and top of the stroke.
    pub phi_bottom: f64,
    /// `phi` at the top of the stroke.
    pub phi_top: f64,
    /// Peak-to-peak `phi` over the oscillation: times `d_embodied` it is `d_m`.
    pub phi_peak_to_peak: f64,
    /// The lift-off command (embodied units).
    pub lift_command: f64,
    /// Robot time of the log's row 0 (ns): row `k`'s frame was stamped
    /// `log_start_ns + k dt`.
    pub log_start_ns: i64,
}

const NAMES: [&str; 3] = ["leg", "legs_on", "tilt_rad"];

/// A robot session: time, the last `phi`, and the three actuators.
struct Session<'a> {
    robot: &'a mut dyn Robot,
    det: LineDetector,
    dt_ns: i64,
    frames: Vec<ImageFrame>,
    phi: Option<f64>,
    new_frame: bool,
    tilt_rad: f64,
    legs_on: bool,
}

impl Session<'_> {
    fn step(&mut self, u: f64) -> Result<()> {
        let now = self.robot.now_ns();
        let names = NAMES.iter().map(|s| s.to_string()).collect();
        let on = if self.legs_on { 1.0 } else { 0.0 };
        let ctrl = Control::new(now, names, vec![u, on, self.tilt_rad])?;
        self.robot
            .actuator()
            .ok_or_else(|| Error::Procedure("the robot has no actuators".into()))?
            .command(&ctrl)?;
        self.robot.step(self.dt_ns)?;
        let cam = self
            .robot
            .camera()
            .ok_or_else(|| Error::Procedure("the robot has no camera".into()))?;
        self.frames.clear();
        cam.poll_frames(&mut self.frames)?;
        self.new_frame = false;
        if let Some(f) = self.frames.last() {
            if let Some(p) = self.det.phi(f)? {
                self.phi = Some(p);
                self.new_frame = true;
            }
        }
        Ok(())
    }

    fn phi(&self) -> Result<f64> {
        self.phi
            .ok_or_else(|| Error::Procedure("the camera has not seen the line".into()))
    }
}

/// PID on `phi` in normalized units; the derivative from frame differences, smoothed.
struct Pid {
    kp: f64,
    ki: f64,
    kd: f64,
    integral: f64,
    deriv: f64,
    last: Option<(f64, f64)>,
}

impl Pid {
    fn update(&mut self, err: f64, t: f64, new: bool, dt: f64) -> f64 {
        if new {
            if let Some((e0, t0)) = self.last {
                let raw = (err - e0) / (t - t0).max(dt);
                self.deriv += 0.5 * (raw - self.deriv);
            }
            self.last = Some((err, t));
        }
        self.integral += err * dt;
        self.kp * err + self.ki * self.integral + self.kd * self.deriv
    }
}

/// Runs the measurement phase (3.4.4) and returns the log and the stroke.
///
/// # Errors
/// [`Error::Procedure`] when the robot lacks a device, never sees the line, never lifts
/// off or never reaches the top; errors of the robot and the detector.
pub fn measure(robot: &mut dyn Robot, p: &MeasureParams) -> Result<Measurement> {
    let dt = p.dt_s;
    let mut s = Session {
        robot,
        det: p.detector,
        dt_ns: (dt * 1e9).round() as i64,
        frames: Vec::new(),
        phi: None,
        new_frame: false,
        tilt_rad: 0.0,
        legs_on: true,
    };
    // Bottom: rest for 0.2 s.
    for _ in 0..200 {
        s.step(0.0)?;
    }
    let bottom = s.phi()?;
    if bottom.is_nan() || bottom <= 0.0 {
        return Err(Error::Procedure(format!(
            "the line must be below the optical axis at rest (phi = {bottom})"
        )));
    }
    // Lift-off: exponential ramp until phi rises.
    let mut u = p.ramp_start;
    let growth = (std::f64::consts::LN_2 * dt / p.ramp_doubling_s).exp();
    let mut steps = 0usize;
    while s.phi()? < bottom * (1.0 + p.lift_fraction) {
        u *= growth;
        s.step(u)?;
        steps += 1;
        if steps > 120_000 {
            return Err(Error::Procedure(
                "no lift-off within 120 s of rising command".into(),
            ));
        }
    }
    let lift = u;
    let mut pid = Pid {
        kp: p.kp,
        ki: p.ki,
        kd: p.kd,
        integral: 0.0,
        deriv: 0.0,
        last: None,
    };
    let mut t = 0.0;
    let mut reference = s.phi()?;
    let mut ctl = |s: &mut Session<'_>, reference: f64, t: f64| -> Result<f64> {
        let err = (reference - s.phi()?) / bottom;
        let u = lift * (1.0 + pid.update(err, t, s.new_frame, dt)).max(0.0);
        s.step(u)?;
        Ok(u)
    };
    // Climb until phi stalls: the top of the stroke.
    let mut top = reference;
    let mut last_rise = t;
    loop {
        reference += p.climb_rate * bottom * dt;
        ctl(&mut s, reference, t)?;
        t += dt;
        let phi = s.phi()?;
        if phi > top {
            top = phi;
            last_rise = t;
        }
        if t - last_rise > p.top_stall_s {
            break;
        }
        if t > 60.0 {
            return Err(Error::Procedure(
                "the top of the stroke was not found within 60 s".into(),
            ));
        }
    }
    let mid = 0.5 * (bottom + top);
    let amp = p.amplitude_fraction * (top - bottom);
    // Back to the middle.
    reference = s.phi()?;
    while (reference - mid).abs() > p.climb_rate * bottom * dt {
        reference -= (reference - mid).signum() * p.climb_rate * bottom * dt;
        ctl(&mut s, reference, t)?;
        t += dt;
    }
    // Rehearse the oscillation; scale the reference to the wanted peak-to-peak.
    let mut scale = 1.0f64;
    let n_rehearsal = (2.0 * p.period_s / dt).round() as usize;
    for _ in 0..p.rehearsals {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for k in 0..n_rehearsal {
            let r = mid + scale * amp * (std::f64::consts::TAU * k as f64 * dt / p.period_s).sin();
            ctl(&mut s, r, t)?;
            t += dt;
            if 2 * k > n_rehearsal {
                let ph = s.phi()?;
                lo = lo.min(ph);
                hi = hi.max(ph);
            }
        }
        if hi > lo {
            scale = (scale * 2.0 * amp / (hi - lo)).clamp(0.2, 3.0);
        }
    }
    let amp = scale * amp;
    // Log: history at the middle, then the oscillation.
    let n_hist = (p.history_s / dt).round() as usize;
    let n_osc = (p.oscillation_s / dt).round() as usize;
    let mut log = MeasurementLog {
        dt_s: dt,
        u: Vec::with_capacity(n_hist + n_osc + 1),
        phi: Vec::with_capacity(n_hist + n_osc + 1),
    };
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let log_start_ns = s.robot.now_ns();
    for k in 0..=(n_hist + n_osc) {
        let tau = k as f64 * dt - p.history_s;
        let r = if tau > 0.0 {
            mid + amp * (std::f64::consts::TAU * tau / p.period_s).sin()
        } else {
            mid
        };
        // Row k holds the command over [k dt, (k+1) dt) and the frame seen at k dt.
        log.phi
            .push(if s.new_frame || k == 0 { s.phi } else { None });
        let u = ctl(&mut s, r, t)?;
        log.u.push(u);
        t += dt;
        if tau > 0.0 {
            let ph = s.phi()?;
            lo = lo.min(ph);
            hi = hi.max(ph);
        }
    }
    Ok(Measurement {
        log,
        phi_bottom: bottom,
        phi_top: top,
        phi_peak_to_peak: hi - lo,
        log_start_ns,
        lift_command: lift,
    })
}

/// Settles the body onto the bottom of the stroke (a command falling from just under
/// `settle_command`, the lift-off command), tilts the legs to `launch_angle_rad` above
/// the horizontal and plays `ctrl` (one entry per `dt_s`) open loop, switching the legs
/// off after it; then keeps stepping for `after_s`.
///
/// # Errors
/// Errors of the robot; [`Error::Procedure`] when a device is missing;
/// [`Error::InvalidArgument`] for a non-positive step.
pub fn jump(
    robot: &mut dyn Robot,
    ctrl: &[f64],
    dt_s: f64,
    launch_angle_rad: f64,
    settle_command: f64,
    after_s: f64,
) -> Result<()> {
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(Error::invalid(
            "dt_s",
            format!("must be positive, got {dt_s}"),
        ));
    }
    let dt = dt_s;
    let mut s = Session {
        robot,
        det: LineDetector::red(1.0, 0.0),
        dt_ns: (dt * 1e9).round() as i64,
        frames: Vec::new(),
        phi: None,
        new_frame: false,
        tilt_rad: 0.0,
        legs_on: true,
    };
    let n_settle = (1.5 / dt) as usize;
    for k in 0..n_settle {
        let f = 0.97 - 0.2 * (k as f64 / n_settle as f64);
        s.step(settle_command * f)?;
    }
    s.tilt_rad = std::f64::consts::FRAC_PI_2 - launch_angle_rad;
    for _ in 0..(0.5 / dt) as usize {
        s.step(0.0)?;
    }
    for &u in ctrl {
        s.step(u)?;
    }
    s.legs_on = false;
    for _ in 0..(after_s / dt) as usize {
        s.step(0.0)?;
    }
    Ok(())
}

/// [`jump`] with a plan and the measurement that produced it.
///
/// # Errors
/// As [`jump`].
pub fn jump_plan(
    robot: &mut dyn Robot,
    plan: &JumpPlan,
    m: &Measurement,
    after_s: f64,
) -> Result<()> {
    jump(
        robot,
        &plan.ctrl,
        plan.dt_s,
        plan.launch_angle_rad,
        m.lift_command,
        plan.t_flight_s + after_s,
    )
}
