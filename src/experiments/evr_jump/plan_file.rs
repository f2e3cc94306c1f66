//! `evr-jump plan`: a plan from a measurement log recorded elsewhere (CSV, see
//! `evr_jump::log`), written as JSON that any robot able to play `ctrl` at `dt_s` uses.

use std::path::Path;

use anyhow::{Context, Result};
use evr_jump::{IdentifyParams, MeasurementLog, PlanParams, identify, plan_jump};
use serde::{Deserialize, Serialize};

/// The JSON `evr-jump plan` writes.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PlanFile {
    /// Control step (s).
    pub dt_s: f64,
    /// The whole open-loop leg command, gravity offset included (preload, then push);
    /// the legs are switched off after it.
    pub ctrl: Vec<f64>,
    /// Leading entries of `ctrl` that only hold the gravity offset.
    pub preload_steps: usize,
    /// Launch angle above the horizontal (deg): tilt the legs to it before playing.
    pub launch_angle_deg: f64,
    /// Distance to the line (embodied units).
    pub d_embodied: f64,
    /// Gravity (embodied units).
    pub g_bias: f64,
    /// Launch velocity (embodied units / s).
    pub v_launch: f64,
    /// Push displacement (embodied units).
    pub d_m: f64,
    /// Identification QP solve time (ms).
    pub identify_qp_ms: f64,
    /// Planning QP solve time (ms).
    pub qp_ms: f64,
}

/// Identifies and plans from the CSV log at `log_path` (or, for a `.mcap` file, the
/// same signals on `/evr_jump/u` and `/evr_jump/phi`, see `evr_jump::log_mcap`) (time 0 four seconds before the
/// oscillation; `d_m` from the oscillation's peak-to-peak `phi`).
pub fn plan_from_log(log_path: &Path, launch_angle_deg: f64) -> Result<PlanFile> {
    let is_mcap = log_path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
    let log = if is_mcap {
        MeasurementLog::read_mcap(log_path)
    } else {
        MeasurementLog::read_csv(log_path)
    }
    .with_context(|| format!("reading {}", log_path.display()))?;
    let params = IdentifyParams::default();
    let id = identify(&log, &params).context("identifying the leg, the distance and gravity")?;
    let ptp = log
        .phi_peak_to_peak(params.loss_start_s)
        .context("no camera frames during the oscillation")?;
    let plan = plan_jump(
        &id,
        ptp * id.d_embodied,
        &PlanParams {
            launch_angle_rad: launch_angle_deg.to_radians(),
            dt_s: log.dt_s,
            ..PlanParams::default()
        },
    )
    .context("planning the jump")?;
    Ok(PlanFile {
        dt_s: plan.dt_s,
        ctrl: plan.ctrl,
        preload_steps: plan.preload_steps,
        launch_angle_deg,
        d_embodied: id.d_embodied,
        g_bias: id.g_bias,
        v_launch: plan.v_launch,
        d_m: plan.d_m,
        identify_qp_ms: id.qp_ms,
        qp_ms: plan.qp_ms,
    })
}
