//! `evr-jump`: uncalibrated jumping (chapter 3, Figs. 3.11 and 3.12) in the rapier world.
//! Each trial measures (oscillation), identifies (3.23), plans (3.24, 3.25) and jumps;
//! the quantization bands re-identify the trial's log with `phi` from the ground truth
//! quantized as `p = round(p_gt + D) - D`, D in [-0.5, 0.5] in 26 steps.

pub mod plan_file;

use std::time::Instant;

use anyhow::{Context, Result};
use embodied_sim::worlds::jump::{JumpWorld, JumpWorldParams, Surface};
use evr_jump::line::quantize_phi;
use evr_jump::procedure::{MeasureParams, jump_plan, measure};
use evr_jump::{IdentifyParams, PlanParams, identify, plan_jump};
use rayon::prelude::*;
use serde::Serialize;

use super::{Headline, Settings};
use crate::plot::{Figure, Panel, Series};
use crate::report::{Table, progress, write_json};

/// One trial's record in `results.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Trial {
    /// Which sweep (`gap`, `time_constant`, `resolution`, `period`, `gravity`, `gain`, `quantization`).
    pub sweep: String,
    /// The swept value (m, s, px, s, m/s^2, gain, px offset D).
    pub value: f64,
    /// True `d / b` and its estimate (embodied units).
    pub d_true: f64,
    /// Estimated `d` (embodied units).
    pub d_est: f64,
    /// True `g / b`.
    pub gb_true: f64,
    /// Estimated `g_b`.
    pub gb_est: f64,
    /// The foot's first contact after take-off was the far platform (`None`: no jump,
    /// as in the quantization sweep).
    pub landed: Option<bool>,
    /// `|x_return - x_launch - d|` (m): the body's flight against the planned distance.
    pub land_err_m: Option<f64>,
    /// `x_return - x_line` (m): where the body came back to its launch height, against
    /// the line it aimed at (positive: beyond it).
    pub land_vs_line_m: Option<f64>,
    /// The body's speed when the legs switched off over the plan's `v_l` (in metres
    /// through the world's gain): what the identification and the push (3.25) deliver.
    pub launch_speed_ratio: Option<f64>,
    /// Identification + planning wall time (ms).
    pub plan_ms: f64,
    /// Identification QP (ms).
    pub identify_qp_ms: f64,
    /// Planning QP (ms).
    pub plan_qp_ms: f64,
    /// Largest relative d error over the 26 quantization offsets.
    pub d_quant_max_rel_err: Option<f64>,
    /// Largest relative g_b error over the 26 quantization offsets.
    pub gb_quant_max_rel_err: Option<f64>,
    /// The played leg command (embodied units), for the Fig. 3.11 panels.
    #[serde(skip)]
    pub ctrl: Vec<f64>,
    /// The body's `(x, z)` (m) over the jump, for the Fig. 3.11 panels.
    #[serde(skip)]
    pub trajectory: Vec<(f64, f64)>,
    /// An error that ended the trial, if any.
    pub error: Option<String>,
}

/// The 26 quantization offsets of Fig. 3.12.
fn offsets() -> Vec<f64> {
    (0..26).map(|i| -0.5 + i as f64 / 25.0).collect()
}

/// A trial spec: sweep name, value, world, oscillation period.
#[derive(Debug, Clone, Copy)]
struct Spec {
    sweep: &'static str,
    value: f64,
    world: JumpWorldParams,
    period_s: f64,
}

fn sweeps(quick: bool, seed: u64) -> Vec<Spec> {
    let nominal = JumpWorldParams {
        seed,
        ..JumpWorldParams::default()
    };
    let mut v = Vec::new();
    let mut add =
        |sweep: &'static str, values: &[f64], set: &dyn Fn(&mut JumpWorldParams, &mut f64, f64)| {
            for &x in values {
                let (mut w, mut period) = (nominal, 1.0);
                set(&mut w, &mut period, x);
                v.push(Spec {
                    sweep,
                    value: x,
                    world: w,
                    period_s: period,
                });
            }
        };
    if quick {
        add("gap", &[1.5, 3.0], &|w, _, x| w.line_distance_m = x);
        return v;
    }
    add("gap", &[1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0], &|w, _, x| {
        w.line_distance_m = x
    });
    add("time_constant", &[0.05, 0.1, 0.15, 0.2], &|w, _, x| {
        w.time_constant_s = x
    });
    add(
        "resolution",
        &[100.0, 150.0, 200.0, 300.0, 400.0],
        &|w, _, x| w.resolution_px = x as usize,
    );
    add("period", &[0.75, 1.0, 1.5, 2.0], &|_, p, x| *p = x);
    add("gravity", &[7.0, 9.81, 12.0], &|w, _, x| w.gravity_mps2 = x);
    add("gain", &[0.1, 0.2, 0.4], &|w, _, x| w.gain = x);
    v
}

/// Runs one trial; with `quantization`, also the 26 quantized identifications, and
/// returns them as extra records of the `quantization` sweep.
fn run_trial(spec: &Spec, quantization_records: bool) -> Result<(Trial, Vec<Trial>)> {
    let wp = spec.world;
    let mut world = JumpWorld::new(wp)?;
    let (fy, cy) = world.fy_cy_px();
    let mp = MeasureParams {
        period_s: spec.period_s,
        ..MeasureParams::new(fy, cy)
    };
    let m = measure(&mut world, &mp).context("measurement phase")?;
    let (d_true, gb_true) = (wp.line_distance_m / wp.gain, wp.gravity_mps2 / wp.gain);
    let ip = IdentifyParams::default();
    let t0 = Instant::now();
    let id = identify(&m.log, &ip).context("identification")?;
    let d_m = m.phi_peak_to_peak * id.d_embodied;
    let plan = plan_jump(
        &id,
        d_m,
        &PlanParams {
            max_command: Some(wp.max_command),
            ..PlanParams::default()
        },
    )
    .context("planning")?;
    let plan_ms = t0.elapsed().as_secs_f64() * 1e3;
    jump_plan(&mut world, &plan, &m, 1.5).context("jump")?;
    let out = world.outcome();
    let trajectory = world.jump_trajectory_m().to_vec();
    let landed = matches!(out.landing, Some((Surface::Far, _)));
    let land_err_m = out
        .return_x_m
        .map(|x| (x - out.launch_x_m - wp.line_distance_m).abs());
    let land_vs_line_m = out.return_x_m.map(|x| x - world.line_x_m());
    let (vx, vz) = out.launch_velocity_mps;
    let launch_speed_ratio = Some((vx * vx + vz * vz).sqrt() / (plan.v_launch * wp.gain));
    // Quantization: the same log with phi from the ground truth, quantized.
    let truth = world.phi_truth().to_vec();
    let stamp_to_phi: std::collections::HashMap<i64, f64> = truth.into_iter().collect();
    let log_start_ns = m.log_start_ns;
    let mut quant = Vec::new();
    let (mut dq, mut gq) = (0.0f64, 0.0f64);
    for offset in offsets() {
        let mut log = m.log.clone();
        for (k, p) in log.phi.iter_mut().enumerate() {
            if p.is_some() {
                let stamp = log_start_ns + (k as f64 * log.dt_s * 1e9).round() as i64;
                *p = stamp_to_phi
                    .get(&stamp)
                    .map(|&gt| quantize_phi(gt, offset, fy, cy));
            }
        }
        if let Ok(q) = identify(&log, &ip) {
            let (de, ge) = (
                (q.d_embodied - d_true).abs() / d_true,
                (q.g_bias - gb_true).abs() / gb_true,
            );
            dq = dq.max(de);
            gq = gq.max(ge);
            if quantization_records {
                quant.push(Trial {
                    sweep: "quantization".into(),
                    value: offset,
                    d_true,
                    d_est: q.d_embodied,
                    gb_true,
                    gb_est: q.g_bias,
                    landed: None,
                    land_err_m: None,
                    land_vs_line_m: None,
                    launch_speed_ratio: None,
                    plan_ms: q.total_ms,
                    identify_qp_ms: q.qp_ms,
                    plan_qp_ms: 0.0,
                    d_quant_max_rel_err: None,
                    gb_quant_max_rel_err: None,
                    ctrl: Vec::new(),
                    trajectory: Vec::new(),
                    error: None,
                });
            }
        }
    }
    let trial = Trial {
        sweep: spec.sweep.into(),
        value: spec.value,
        d_true,
        d_est: id.d_embodied,
        gb_true,
        gb_est: id.g_bias,
        landed: Some(landed),
        land_err_m,
        land_vs_line_m,
        launch_speed_ratio,
        plan_ms,
        identify_qp_ms: id.qp_ms,
        plan_qp_ms: plan.qp_ms,
        d_quant_max_rel_err: Some(dq),
        gb_quant_max_rel_err: Some(gq),
        ctrl: plan.ctrl,
        trajectory,
        error: None,
    };
    Ok((trial, quant))
}

fn failed(spec: &Spec, e: &anyhow::Error) -> Trial {
    Trial {
        sweep: spec.sweep.into(),
        value: spec.value,
        d_true: spec.world.line_distance_m / spec.world.gain,
        d_est: f64::NAN,
        gb_true: spec.world.gravity_mps2 / spec.world.gain,
        gb_est: f64::NAN,
        landed: Some(false),
        land_err_m: None,
        land_vs_line_m: None,
        launch_speed_ratio: None,
        plan_ms: 0.0,
        identify_qp_ms: 0.0,
        plan_qp_ms: 0.0,
        d_quant_max_rel_err: None,
        gb_quant_max_rel_err: None,
        ctrl: Vec::new(),
        trajectory: Vec::new(),
        error: Some(crate::report::error_chain(e)),
    }
}

/// Everything `results.json` holds.
#[derive(Debug, Serialize)]
struct Results {
    seed: u64,
    quick: bool,
    machine: String,
    world: String,
    trials: Vec<Trial>,
    resolution_slope: Option<f64>,
    headlines: Vec<Headline>,
}

/// Least-squares slope of `log(err)` against `log(res)`.
fn log_slope(points: &[(f64, f64)]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.1 > 0.0)
        .map(|&(x, y)| (x.ln(), y.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// Runs the sweeps, prints the tables, writes `results.json` and the figures.
pub fn reproduce(settings: &Settings) -> Result<Vec<Headline>> {
    std::fs::create_dir_all(&settings.out)?;
    let specs = sweeps(settings.quick, settings.seed);
    let pb = progress(Some(specs.len() as u64), "evr-jump trials", "trials", true);
    let results: Vec<(Trial, Vec<Trial>)> = specs
        .par_iter()
        .enumerate()
        .map(|(i, s)| {
            let nominal = (s.sweep == "gap" && s.value == 3.0) as usize == 1;
            let r = run_trial(s, nominal).unwrap_or_else(|e| (failed(s, &e), Vec::new()));
            pb.inc(1);
            let _ = i;
            r
        })
        .collect();
    pb.finish_and_clear();
    let mut trials = Vec::new();
    for (t, q) in results {
        trials.push(t);
        trials.extend(q);
    }
    let jumps: Vec<&Trial> = trials.iter().filter(|t| t.landed.is_some()).collect();
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    let mut t = Table::new([
        "sweep",
        "value",
        "d true",
        "d est",
        "d err %",
        "g_b true",
        "g_b est",
        "g_b err %",
        "quant band d %",
        "landed",
        "flight err % of d",
        "vs line % of d",
        "launch v / plan",
        "id+plan ms",
    ])
    .left_aligned(1);
    for tr in &jumps {
        let d_m = if tr.sweep == "gap" { tr.value } else { 3.0 };
        t.row([
            tr.sweep.clone(),
            format!("{}", tr.value),
            format!("{:.3}", tr.d_true),
            format!("{:.3}", tr.d_est),
            format!("{:.3}", 100.0 * rel(tr.d_est, tr.d_true)),
            format!("{:.3}", tr.gb_true),
            format!("{:.4}", tr.gb_est),
            format!("{:.4}", 100.0 * rel(tr.gb_est, tr.gb_true)),
            tr.d_quant_max_rel_err
                .map_or("-".into(), |e| format!("{:.3}", 100.0 * e)),
            tr.landed
                .map_or("-".into(), |l| if l { "yes".into() } else { "NO".into() }),
            tr.land_err_m
                .map_or("-".into(), |e| format!("{:.2}", 100.0 * e / d_m)),
            tr.land_vs_line_m
                .map_or("-".into(), |e| format!("{:+.2}", 100.0 * e / d_m)),
            tr.launch_speed_ratio
                .map_or("-".into(), |r| format!("{r:.4}")),
            format!("{:.1}", tr.plan_ms),
        ]);
    }
    println!(
        "evr-jump: Figs. 3.11/3.12 sweeps (dissertation: every jump lands; g_b error ~0.02 %)\n{}",
        t.render()
    );
    for tr in trials.iter().filter(|t| t.error.is_some()) {
        println!(
            "trial {} = {} failed: {}",
            tr.sweep,
            tr.value,
            tr.error.as_deref().unwrap_or("")
        );
    }
    let res_pts: Vec<(f64, f64)> = jumps
        .iter()
        .filter(|t| t.sweep == "resolution")
        .filter_map(|t| Some((t.value, t.d_quant_max_rel_err?)))
        .collect();
    let slope = log_slope(&res_pts);
    let d_at_200: Vec<f64> = jumps
        .iter()
        .filter(|t| t.sweep == "gap" && t.value <= 3.0)
        .map(|t| rel(t.d_est, t.d_true))
        .collect();
    let worst_d = d_at_200.iter().copied().fold(f64::NAN, f64::max);
    let worst_gb = jumps
        .iter()
        .map(|t| rel(t.gb_est, t.gb_true))
        .fold(f64::NAN, f64::max);
    let all_landed = jumps.iter().all(|t| t.landed == Some(true));
    let worst_land = jumps
        .iter()
        .filter_map(|t| Some(t.land_err_m? / if t.sweep == "gap" { t.value } else { 3.0 }))
        .fold(f64::NAN, f64::max);
    let mean_ms = crate::report::mean(jumps.iter().map(|t| t.plan_ms));
    let worst_launch = jumps
        .iter()
        .filter_map(|t| Some((t.launch_speed_ratio? - 1.0).abs()))
        .fold(f64::NAN, f64::max);
    let note = if settings.quick { "quick settings" } else { "" };
    let headlines = vec![
        Headline::new(
            "worst d error, gaps <= 3 m, res 200 (%)",
            Some(100.0 * worst_d),
            None,
            "< 1",
            Some(worst_d < 0.01),
        )
        .note(note),
        Headline::new(
            "worst g_b error (%)",
            Some(100.0 * worst_gb),
            Some(0.02),
            "< 0.02",
            Some(worst_gb < 2e-4),
        )
        .note(note),
        Headline::new(
            "jumps landed (fraction)",
            Some(
                jumps.iter().filter(|t| t.landed == Some(true)).count() as f64
                    / jumps.len().max(1) as f64,
            ),
            Some(1.0),
            "1",
            Some(all_landed),
        )
        .note(note),
        Headline::new(
            "worst flight error (% of d)",
            Some(100.0 * worst_land),
            None,
            "< 5",
            Some(worst_land < 0.05),
        )
        .note(note),
        Headline::new(
            "worst launch speed error against the plan (%)",
            Some(100.0 * worst_launch),
            None,
            "-",
            None,
        )
        .note(note),
        Headline::new(
            "identification + planning (ms, mean)",
            mean_ms,
            None,
            "< 30",
            mean_ms.map(|m| m < 30.0),
        )
        .note(note),
    ];
    if let Some(s) = slope {
        println!("quantization band of d vs resolution: log-log slope {s:.2} (1/resolution is -1)");
    }
    // Figures: Fig. 3.12-like errors per sweep, Fig. 3.11-like control signals over gap.
    let mut fig = Figure::new("evr-jump: estimates vs parameters (Fig. 3.12)", 3);
    for sweep in [
        "gap",
        "time_constant",
        "resolution",
        "period",
        "gravity",
        "gain",
    ] {
        let rows: Vec<&&Trial> = jumps.iter().filter(|t| t.sweep == sweep).collect();
        if rows.is_empty() {
            continue;
        }
        fig = fig.panel(
            Panel::new(sweep, sweep, "relative error (%)")
                .series(Series::line(
                    "d",
                    rows.iter()
                        .map(|t| (t.value, 100.0 * rel(t.d_est, t.d_true)))
                        .collect(),
                ))
                .series(Series::line(
                    "g_b",
                    rows.iter()
                        .map(|t| (t.value, 100.0 * rel(t.gb_est, t.gb_true)))
                        .collect(),
                ))
                .series(Series::dashed(
                    "d quant. band",
                    rows.iter()
                        .filter_map(|t| Some((t.value, 100.0 * t.d_quant_max_rel_err?)))
                        .collect(),
                )),
        );
    }
    fig.write_png(settings.out.join("fig3_12.png"), (1200, 700))
        .context("writing fig3_12.png")?;
    let mut ctrl_panel = Panel::new(
        "jump control signal vs gap (Fig. 3.11)",
        "t (s)",
        "u (embodied)",
    );
    for (i, t) in jumps
        .iter()
        .filter(|t| t.sweep == "gap" && !t.ctrl.is_empty())
        .enumerate()
    {
        let skip = 1000usize.min(t.ctrl.len());
        let pts = t.ctrl[skip..]
            .iter()
            .enumerate()
            .map(|(k, u)| (k as f64 * 1e-3, *u))
            .collect();
        ctrl_panel = ctrl_panel.series(Series::line(format!("d = {} m", t.value), pts).colour(i));
    }
    let mut traj_panel = Panel::new("jump trajectories vs gap (Fig. 3.11)", "x (m)", "z (m)");
    for (i, t) in jumps
        .iter()
        .filter(|t| t.sweep == "gap" && !t.trajectory.is_empty())
        .enumerate()
    {
        traj_panel = traj_panel
            .series(Series::line(format!("d = {} m", t.value), t.trajectory.clone()).colour(i));
    }
    Figure::new("evr-jump", 2)
        .panel(traj_panel)
        .panel(ctrl_panel)
        .write_png(settings.out.join("fig3_11.png"), (1200, 500))
        .context("writing fig3_11.png")?;
    write_json(
        &settings.out.join("results.json"),
        &Results {
            seed: settings.seed,
            quick: settings.quick,
            machine: crate::report::machine_description(),
            world: format!("{:?}", JumpWorldParams::default()),
            trials,
            resolution_slope: slope,
            headlines: headlines.clone(),
        },
    )?;
    Ok(headlines)
}
