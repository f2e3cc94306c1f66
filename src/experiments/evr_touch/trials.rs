//! One touch, a trial (a touch with the camera panned each way: the body's width is the
//! sum of the two extents) and a cell of Tables 3.1 and 3.2.

use std::sync::Arc;

use anyhow::{Context, Result};
use embodied_sim::worlds::evr::{EvrParams, EvrRobot, Look, touch_scene};
use evr_core::TraceRow;
use evr_core::touch::{self, Contact, TouchParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::recorder::{Recorder, configured, motion_for};

/// One touch in simulation.
#[derive(Debug, Clone, Serialize)]
pub struct TouchRun {
    /// Which side.
    pub look: String,
    /// Estimated target width (embodied) and its truth.
    pub target_embodied: f64,
    /// Truth (embodied).
    pub target_true_embodied: f64,
    /// Estimated camera-to-body extent (embodied), when contact was made.
    pub extent_embodied: Option<f64>,
    /// Truth (embodied).
    pub extent_true_embodied: f64,
    /// How contact was detected.
    pub contact: Option<Contact>,
    /// Whether the simulator registered a touch of the target.
    pub touched_in_sim: bool,
    /// The procedure's trace (only kept for plotted trials).
    #[serde(skip)]
    pub trace: Vec<TraceRow>,
    /// Ground truth `(t, distance, lateral)` (only kept for plotted trials).
    #[serde(skip)]
    pub truth: Vec<(f64, f64, f64)>,
}

/// Touches a `target_cm` target from `start_cm` with the camera looking `look`, on a
/// robot configured as `template` (its gain and look are replaced).
///
/// # Errors
/// When the simulation or the procedure fails.
pub fn touch_once(
    look: Look,
    start_cm: f64,
    target_cm: f64,
    b: f64,
    template: &EvrParams,
    seed: u64,
    keep_trace: bool,
) -> Result<TouchRun> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let lateral_m = rng.random_range(-0.02..0.02);
    let (params, plane_m) = configured(template, b, look, start_cm / 100.0);
    let scene = touch_scene(
        &params,
        target_cm / 100.0,
        start_cm / 100.0,
        lateral_m,
        seed,
    )?;
    let extent_true_m = params.camera_to_body_m(look);
    let mut robot = EvrRobot::new(Arc::new(scene), params, seed ^ 0x9e37)?;
    let tp = TouchParams {
        motion: motion_for(look),
        ..TouchParams::default()
    };
    let mut rec = Recorder::new(&mut robot, plane_m, lateral_m);
    let out = touch::run(&mut rec, &tp).with_context(|| {
        format!("touch from {start_cm} cm, target {target_cm} cm, b = {b}, {look:?}")
    })?;
    let truth = std::mem::take(&mut rec.truth);
    let touched_in_sim = robot.touch_events().iter().any(|e| e.solid == "target");
    Ok(TouchRun {
        look: format!("{look:?}"),
        target_embodied: out.measurement.d_over_b,
        target_true_embodied: target_cm / 100.0 / b,
        extent_embodied: out.body_extent,
        extent_true_embodied: extent_true_m / b,
        contact: out.contact,
        touched_in_sim,
        trace: if keep_trace { out.trace } else { Vec::new() },
        truth: if keep_trace { truth } else { Vec::new() },
    })
}

/// One trial: a touch on each side.
#[derive(Debug, Clone, Serialize)]
pub struct Trial {
    /// Seed.
    pub seed: u64,
    /// Target width error (%, mean over both touches).
    pub target_err_pct: f64,
    /// Body width error (%; `None` when a touch made no contact).
    pub body_err_pct: Option<f64>,
    /// Estimated body width (embodied) and truth.
    pub body_embodied: Option<f64>,
    /// Truth (embodied).
    pub body_true_embodied: f64,
    /// Both touches.
    pub touches: Vec<TouchRun>,
}

/// Runs a trial (left and right touch) on a robot configured as `template`.
///
/// # Errors
/// When a touch fails.
pub fn trial(
    start_cm: f64,
    target_cm: f64,
    b: f64,
    template: &EvrParams,
    seed: u64,
    keep_trace: bool,
) -> Result<Trial> {
    let l = touch_once(
        Look::Left,
        start_cm,
        target_cm,
        b,
        template,
        seed,
        keep_trace,
    )?;
    let r = touch_once(
        Look::Right,
        start_cm,
        target_cm,
        b,
        template,
        seed.wrapping_add(0x51_7cc1),
        keep_trace,
    )?;
    let terr = |t: &TouchRun| {
        100.0 * (t.target_embodied - t.target_true_embodied).abs() / t.target_true_embodied
    };
    let body_true = l.extent_true_embodied + r.extent_true_embodied;
    let body = match (l.extent_embodied, r.extent_embodied) {
        (Some(a), Some(c)) => Some(a + c),
        _ => None,
    };
    Ok(Trial {
        seed,
        target_err_pct: 0.5 * (terr(&l) + terr(&r)),
        body_err_pct: body.map(|w| 100.0 * (w - body_true).abs() / body_true),
        body_embodied: body,
        body_true_embodied: body_true,
        touches: vec![l, r],
    })
}

/// One cell of the tables.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    /// `"3.1"` or `"3.2"`.
    pub table: String,
    /// Start distance (cm).
    pub start_cm: f64,
    /// Target width (cm).
    pub target_cm: f64,
    /// Gain.
    pub b: f64,
    /// Mean absolute target width error (%).
    pub target_err_pct: f64,
    /// Mean absolute body width error (%), over trials with contact on both sides.
    pub body_err_pct: Option<f64>,
    /// Target spans this many pixels at the start (120 degrees across the image width).
    pub target_px_at_start: f64,
    /// The dissertation's target error for this cell (%).
    pub dissertation_target_err_pct: Option<f64>,
    /// The dissertation's body error (%).
    pub dissertation_body_err_pct: Option<f64>,
    /// Every trial.
    pub trials: Vec<Trial>,
}

/// The simulated robot: the dissertation's platform ([`EvrParams::default`]), or with
/// `quick` a 384x216 camera (same 120 degree field of view), 1 row and 2 rays per
/// pixel, so a quick run stays short in a debug build.
pub fn robot_template(quick: bool) -> EvrParams {
    if quick {
        EvrParams {
            image_size: (384, 216),
            roi_rows: 1,
            subpixels: 2,
            ..EvrParams::default()
        }
    } else {
        EvrParams::default()
    }
}

/// Whether the open-loop oscillation (`0.5 b` m toward the target) would reach it.
pub fn oscillation_hits(start_cm: f64, b: f64, camera_to_body_m: f64) -> bool {
    start_cm / 100.0 - 0.5 * b < camera_to_body_m + 0.05
}

/// Pixels the target spans at the start (120 degrees across `width_px`).
pub fn target_px(start_cm: f64, target_cm: f64, width_px: usize) -> f64 {
    let f = 0.5 * width_px as f64 / (60f64.to_radians()).tan();
    f * target_cm / start_cm
}
