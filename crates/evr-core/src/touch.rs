//! Uncalibrated touching (Fig. 3.2, 3.2.3.1, 3.4.2), against [`hal::Robot`]:
//!
//! 1. oscillate open loop (`A cos(w t)` along the optical axis, 1/3 Hz, 10 s) while
//!    measuring `Phi_W = 1 / (target width in normalized pixels)` by colour threshold;
//! 2. estimate `d/b` (the target's width in embodied units) with (3.11) over the last
//!    3 s window, converted to embodied units;
//! 3. approach at the safe speed `v_s` (embodied units per second) with PID control on
//!    `x/b = Phi_W d/b` (3.12: `b` cancels), centring the target laterally;
//! 4. detect contact from the touch sensor or from the visual stall (the estimated
//!    distance stops decreasing);
//! 5. the camera-to-target distance at contact, `Phi_W d/b`, is the body's extent in the
//!    approach direction, in embodied units. Touching from several directions gives the
//!    body's convex hull ([`crate::hull`]).

use hal::traits::Robot;

use crate::control::Pid;
use crate::error::{Error, Result};
use crate::estimate::EmbodiedState;
use crate::procedure::{MotionParams, Runner, TraceRow};
use crate::vision::{ColourClass, Feature};

pub use crate::procedure::AxisMap;

/// Settings of a touch.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TouchParams {
    /// Motion, estimation and control settings.
    pub motion: MotionParams,
    /// The target's colour.
    pub target: ColourClass,
    /// Time to keep measuring after contact (s); the extent is the median over it.
    pub settle_s: f64,
    /// A stall: the estimated distance decreased by less than a quarter of `v_s *
    /// stall_s` over the last `stall_s` seconds.
    pub stall_s: f64,
    /// The approach gives up after `factor * distance / v_s + 3 s`.
    pub timeout_factor: f64,
}

impl Default for TouchParams {
    /// [`MotionParams::default`] (mostly the dissertation's), and ours: a red target (the
    /// colour of the simulated one), 0.5 s settle, 1 s stall, timeout factor 1.5.
    fn default() -> Self {
        Self {
            motion: MotionParams::default(),
            target: ColourClass::new([0.85, 0.12, 0.1]),
            settle_s: 0.5,
            stall_s: 1.0,
            timeout_factor: 1.5,
        }
    }
}

/// How contact was detected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Contact {
    /// The touch sensor fired.
    Sensor,
    /// Vision saw the distance stop decreasing.
    VisualStall,
}

/// What a touch found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TouchOutcome {
    /// The measurement phase's estimate (3.11 converted): `d/b` is the target's width.
    pub measurement: EmbodiedState,
    /// Estimated distance to the target when the approach began (embodied).
    pub start_distance: f64,
    /// How contact was detected; `None` when the approach timed out.
    pub contact: Option<Contact>,
    /// Time of contact (s since the procedure began).
    pub t_contact_s: Option<f64>,
    /// Camera-to-target distance at contact: the body's extent (embodied).
    pub body_extent: Option<f64>,
    /// Every control step (Figs. 3.3, 3.4).
    pub trace: Vec<TraceRow>,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// The closed-loop approach shared by touching and clearing: drive the distance along
/// a ramp at `v_s` while centring laterally, until `done` says so or the time runs out.
/// Returns the contact kind, if any.
pub(crate) fn approach(
    runner: &mut Runner,
    robot: &mut dyn Robot,
    d_over_b: f64,
    timeout_s: f64,
    stall_s: Option<f64>,
    mut done: impl FnMut(f64) -> bool,
) -> Result<(f64, Option<Contact>)> {
    let (mut pid, mut lat): (Pid, Pid) = runner.controllers()?;
    let vs = runner.params.approach_speed;
    let dt = runner.params.control_period_s;
    let t_a = robot.now_s();
    let ((z_a, _), _) = runner.state(d_over_b, t_a)?;
    let mut history: Vec<(f64, f64)> = Vec::new();
    loop {
        let now = robot.now_s();
        if now - t_a > timeout_s {
            return Ok((z_a, None));
        }
        let ((z, vz), (x, vx)) = runner.state(d_over_b, now)?;
        if done(z) {
            return Ok((z_a, None));
        }
        let z_ref = z_a - vs * (now - t_a);
        let a_z = pid.update(z_ref - z, -vs - vz, dt);
        let a_x = lat.update(-x, -vx, dt);
        // Relative coordinates accelerate opposite to the camera.
        let touched = runner.step(robot, -a_z, -a_x)?;
        if let Some(r) = runner.trace.last_mut() {
            r.d_over_b = d_over_b;
            r.z_over_b = z;
            r.vz_over_b = vz;
            r.x_over_b = x;
            r.phase = 1;
        }
        if touched {
            return Ok((z_a, Some(Contact::Sensor)));
        }
        if let Some(ss) = stall_s {
            history.push((now, z));
            let old = history.iter().find(|(t, _)| now - t <= ss);
            if now - t_a > 2.0 + ss
                && let Some(&(_, z_old)) = old
                && z_old - z < 0.25 * vs * ss
            {
                return Ok((z_a, Some(Contact::VisualStall)));
            }
            let keep = history
                .iter()
                .position(|(t, _)| now - t <= ss + 0.5)
                .unwrap_or(0);
            history.drain(..keep);
        }
    }
}

/// Runs the touching procedure (see the module documentation) on `robot`, whose camera
/// looks at a flat target along the direction `params.motion.forward` moves it.
///
/// # Errors
/// [`Error::MissingDevice`] without a camera (with calibration) or actuators;
/// [`Error::TargetLost`] when the target is out of view for too long;
/// [`Error::NotExcited`] when the oscillation did not excite the estimator;
/// [`Error::InvalidArgument`] when the robot touches the target during the oscillation
/// (start farther away) or on bad settings; errors of the robot.
pub fn run(robot: &mut dyn Robot, params: &TouchParams) -> Result<TouchOutcome> {
    if !(params.settle_s > 0.0 && params.stall_s > 0.0 && params.timeout_factor > 0.0) {
        return Err(Error::invalid(
            "settle_s/stall_s/timeout_factor",
            "must be positive",
        ));
    }
    let mut runner = Runner::new(robot, params.motion.clone(), Feature::Target(params.target))?;
    let measurement = runner.measure_phase(robot)?;
    let d_over_b = measurement.d_over_b;
    let ((z0, _), _) = runner.state(d_over_b, robot.now_s())?;
    let vs = runner.params.approach_speed;
    let timeout = params.timeout_factor * z0.max(0.0) / vs + 3.0;
    let (start_distance, contact) = approach(
        &mut runner,
        robot,
        d_over_b,
        timeout,
        Some(params.stall_s),
        |_| false,
    )?;
    let t_contact_s = contact.map(|_| robot.now_s() - runner.t_start_s);
    // Rest, and measure the distance to the target from the frames at contact.
    let mut body_extent = None;
    if contact.is_some() {
        robot
            .actuator()
            .ok_or(Error::MissingDevice("actuator"))?
            .stop()?;
        runner.rest();
        let n = (params.settle_s / runner.params.control_period_s).round() as usize;
        let mut phis = Vec::new();
        for _ in 0..n.max(1) {
            runner.step(robot, 0.0, 0.0)?;
            if let Some(r) = runner.trace.last_mut() {
                r.phase = 2;
                r.d_over_b = d_over_b;
                if r.phi.is_finite() {
                    r.z_over_b = r.phi * d_over_b;
                    phis.push(r.phi * d_over_b);
                }
            }
        }
        body_extent = median(phis);
    }
    Ok(TouchOutcome {
        measurement,
        start_distance,
        contact,
        t_contact_s,
        body_extent,
        trace: runner.trace,
    })
}
