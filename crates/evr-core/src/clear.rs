//! Uncalibrated clearing (Fig. 3.6, 3.2.3.2, 3.4.3), against [`hal::Robot`]: with the
//! body's width `w/b` known from touches ([`crate::touch`]), oscillate in front of an
//! opening while measuring `Phi_W = 1 / (opening width in normalized pixels)` between
//! the inner edges of its two coloured sides, estimate the opening's width `d/b` with
//! (3.11), and decide (3.21): the robot fits iff `w/b < |X_l/b - X_r/b|` (here with a
//! relative safety margin). If it fits, it passes through with the touching controller,
//! centring on the opening (dead-reckoning on the efference copy once the edges leave
//! the field of view); otherwise it stops and says so.

use hal::traits::Robot;

use crate::error::{Error, Result};
use crate::estimate::EmbodiedState;
use crate::procedure::{MotionParams, Runner, TraceRow};
use crate::touch::approach;
use crate::vision::{ColourClass, Feature};

/// Settings of a clearing attempt.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ClearParams {
    /// Motion, estimation and control settings (the camera looks at the opening).
    pub motion: MotionParams,
    /// Colour of the opening's sides.
    pub sides: ColourClass,
    /// Relative margin of the decision: fits iff `w/b (1 + margin) < opening/b`.
    pub margin: f64,
    /// How far past the opening to drive (embodied units, along the optical axis).
    pub pass_beyond: f64,
    /// The approach gives up after `factor * distance / v_s + 3 s`.
    pub timeout_factor: f64,
}

impl Default for ClearParams {
    /// Forward-looking camera (`ax` forward, `-ay` to the right) on
    /// [`MotionParams::default`]; ours (the dissertation reports no decisions): blue
    /// sides, a 2% margin so that an opening within 2% of the body is refused, and 0.6
    /// embodied units past the opening.
    fn default() -> Self {
        Self {
            motion: MotionParams {
                forward: crate::procedure::AxisMap::new("ax", 1.0),
                lateral: Some(crate::procedure::AxisMap::new("ay", -1.0)),
                ..MotionParams::default()
            },
            sides: ColourClass::new([0.1, 0.25, 0.85]),
            margin: 0.02,
            pass_beyond: 0.6,
            timeout_factor: 1.5,
        }
    }
}

/// What a clearing attempt found and did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ClearOutcome {
    /// The measurement phase's estimate: `d/b` is the opening's width (embodied).
    pub measurement: EmbodiedState,
    /// The body's width it was compared with (embodied).
    pub body_width: f64,
    /// The decision (3.21).
    pub fits: bool,
    /// Whether it drove `pass_beyond` past the opening (by its own estimate); `false`
    /// when it did not fit (it stopped) or timed out.
    pub drove_through: bool,
    /// Every control step (Fig. 3.7).
    pub trace: Vec<TraceRow>,
}

/// Runs the clearing procedure (see the module documentation).
///
/// # Errors
/// As [`crate::touch::run`], and [`Error::InvalidArgument`] for a non-positive body
/// width.
pub fn run(robot: &mut dyn Robot, params: &ClearParams, body_width: f64) -> Result<ClearOutcome> {
    if !(body_width > 0.0 && body_width.is_finite()) {
        return Err(Error::invalid(
            "body_width",
            "must be positive (embodied units)",
        ));
    }
    if !(params.margin >= 0.0 && params.pass_beyond >= 0.0 && params.timeout_factor > 0.0) {
        return Err(Error::invalid(
            "margin/pass_beyond/timeout_factor",
            "must be >= 0",
        ));
    }
    let calib = robot
        .camera()
        .ok_or(Error::MissingDevice("camera"))?
        .calibration()
        .ok_or(Error::MissingDevice("camera calibration"))?;
    let feature = Feature::Opening {
        sides: params.sides,
        reference_px: 0.5 * (calib.width() as f64 - 1.0),
    };
    let mut runner = Runner::new(robot, params.motion.clone(), feature)?;
    let measurement = runner.measure_phase(robot)?;
    let opening = measurement.d_over_b;
    let fits = body_width * (1.0 + params.margin) < opening;
    let mut drove_through = false;
    if fits {
        let ((z0, _), _) = runner.state(opening, robot.now_s())?;
        let vs = runner.params.approach_speed;
        let timeout = params.timeout_factor * (z0.max(0.0) + params.pass_beyond) / vs + 3.0;
        runner.blind_ok = true;
        let beyond = params.pass_beyond;
        let (_, contact) = approach(&mut runner, robot, opening, timeout, None, |z| {
            if z < -beyond {
                drove_through = true;
                true
            } else {
                false
            }
        })?;
        let _ = contact;
    }
    robot
        .actuator()
        .ok_or(Error::MissingDevice("actuator"))?
        .stop()?;
    runner.rest();
    Ok(ClearOutcome {
        measurement,
        body_width,
        fits,
        drove_through,
        trace: runner.trace,
    })
}
