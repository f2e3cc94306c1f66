//! `evr-touch`: uncalibrated touching (chapter 3, Fig. 3.2) in simulation — Table 3.1
//! (target and body width errors vs the start distance and the gain `b`) and the
//! target-width half of Table 3.2, with plots like Figs. 3.3-3.5 and 3.9.
//!
//! Each trial touches a flat red target twice, once with the camera panned left and once
//! panned right (the base moving sideways), so the body's width is `w/b = w_l/b + w_r/b`
//! (the observable 19.1 cm of the 25.4 cm body: the pan mount's 3.15 cm turning radius
//! is on the camera's side of each touch). Errors are in percent of the truth in embodied
//! units (`metres / b`): the target error is the mean over both touches, the body error
//! is that of the sum. Trials differ in the image noise and a random lateral offset of
//! the target (up to 2 cm).

use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result};
use embodied_sim::evr_world::{EvrParams, EvrRobot, Look, touch_scene};
use evr_core::touch::{self, Contact, TouchParams};
use evr_core::{AxisMap, MotionParams, TraceRow};
use hal::traits::{Actuator, Camera, Clock, Robot, TactileSensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use super::{Headline, Settings};
use crate::plot::{Figure, Panel, Series};
use crate::report::{Table, mean, progress, write_json};

/// Table 3.1 of the dissertation: target width error (%) by start (cm) for b = 0.5, 1, 2
/// (`None`: not run, the oscillation would hit the target).
pub const TABLE_3_1_TARGET: [[Option<f64>; 6]; 3] = [
    [
        Some(1.00),
        Some(0.61),
        Some(1.37),
        Some(4.62),
        Some(7.42),
        Some(20.80),
    ],
    [
        None,
        Some(0.66),
        Some(1.17),
        Some(3.05),
        Some(5.91),
        Some(3.61),
    ],
    [None, None, None, Some(14.87), Some(7.00), Some(6.53)],
];
/// Table 3.1: body width error (%).
pub const TABLE_3_1_BODY: [[Option<f64>; 6]; 3] = [
    [
        Some(4.51),
        Some(6.08),
        Some(5.33),
        Some(2.33),
        Some(7.19),
        Some(21.28),
    ],
    [
        None,
        Some(6.00),
        Some(6.90),
        Some(3.16),
        Some(11.52),
        Some(6.08),
    ],
    [None, None, None, Some(12.30), Some(2.01), Some(3.66)],
];
/// Table 3.2 (target half): target width error (%) by target width 3.75, 7.5, 15 cm.
pub const TABLE_3_2_TARGET: [[f64; 3]; 3] = [
    [13.00, 11.45, 5.45],
    [5.25, 6.91, 1.10],
    [14.79, 36.85, 13.15],
];
/// Table 3.2: body width error (%).
pub const TABLE_3_2_BODY: [[f64; 3]; 3] = [
    [19.88, 4.74, 4.14],
    [21.39, 8.98, 5.69],
    [12.57, 20.66, 10.07],
];
/// Start distances of Table 3.1 (cm).
pub const STARTS_CM: [f64; 6] = [50.0, 75.0, 100.0, 150.0, 225.0, 350.0];
/// Target widths of Table 3.2 (cm).
pub const TARGETS_CM: [f64; 3] = [3.75, 7.5, 15.0];
/// Gains `b`.
pub const GAINS: [f64; 3] = [0.5, 1.0, 2.0];

/// A robot wrapper that records the ground truth (camera-to-target distance along the
/// view and lateral offset) at every step, for plots; the procedure cannot see it.
pub struct Recorder<'a> {
    /// The simulated robot.
    pub inner: &'a mut EvrRobot,
    /// Target plane's position along the view (world, m) and the view direction.
    pub plane_m: f64,
    /// The target's (or opening's) centre to the right of the camera's start (m).
    pub lateral_m: f64,
    /// `(t_s, distance_m, lateral_m)`: the target relative to the camera, as the
    /// procedure estimates it (in metres).
    pub truth: Vec<(f64, f64, f64)>,
    /// The camera's rightward position at the start (m, set by [`Recorder::new`]).
    right0_m: f64,
}

impl<'a> Recorder<'a> {
    /// A recorder around `inner`, whose target plane lies `plane_m` along the view and
    /// `lateral_m` to the right of the camera's start.
    pub fn new(inner: &'a mut EvrRobot, plane_m: f64, lateral_m: f64) -> Self {
        let p = inner.base().world_from_camera().translation.vector;
        let d = inner.params().look.direction();
        let right0_m = p.x * d[1] - p.y * d[0];
        Self {
            inner,
            plane_m,
            lateral_m,
            truth: Vec::new(),
            right0_m,
        }
    }
}

impl Recorder<'_> {
    fn record(&mut self) {
        let p = self.inner.base().world_from_camera().translation.vector;
        let d = self.inner.params().look.direction();
        let along = p.x * d[0] + p.y * d[1];
        let right = p.x * d[1] - p.y * d[0];
        self.truth.push((
            self.inner.now_s(),
            self.plane_m - along,
            self.lateral_m - (right - self.right0_m),
        ));
    }
}

impl Clock for Recorder<'_> {
    fn now_ns(&self) -> i64 {
        self.inner.now_ns()
    }
}

impl Robot for Recorder<'_> {
    fn step(&mut self, dt_ns: i64) -> hal::Result<i64> {
        let t = self.inner.step(dt_ns)?;
        self.record();
        Ok(t)
    }
    fn camera(&mut self) -> Option<&mut dyn Camera> {
        Some(self.inner)
    }
    fn actuator(&mut self) -> Option<&mut dyn Actuator> {
        Some(self.inner)
    }
    fn tactile(&mut self) -> Option<&mut dyn TactileSensor> {
        Some(self.inner)
    }
}

/// Motion settings for a camera looking `look` on the simulated base.
pub fn motion_for(look: Look) -> MotionParams {
    let [(f, fs), (l, ls)] = look.axes();
    MotionParams {
        forward: AxisMap::new(f, fs),
        lateral: Some(AxisMap::new(l, ls)),
        ..MotionParams::default()
    }
}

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
    let params = EvrParams {
        gain_b: b,
        look,
        ..template.clone()
    };
    let scene = touch_scene(
        &params,
        target_cm / 100.0,
        start_cm / 100.0,
        lateral_m,
        seed,
    )?;
    let extent_true_m = params.camera_to_body_m(look);
    let cam0 = params.camera_start_world();
    let d = look.direction();
    let plane_m = cam0.x * d[0] + cam0.y * d[1] + start_cm / 100.0;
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

fn target_px(start_cm: f64, target_cm: f64, width_px: usize) -> f64 {
    let f = 0.5 * width_px as f64 / (60f64.to_radians()).tan();
    f * target_cm / start_cm
}

#[derive(Debug, Clone, Serialize)]
struct Results {
    experiment: &'static str,
    seed: u64,
    quick: bool,
    trials_per_cell: usize,
    platform: PlatformDescription,
    cells: Vec<Cell>,
    headlines: Vec<Headline>,
}

#[derive(Debug, Clone, Serialize)]
struct PlatformDescription {
    camera: String,
    roi_rows: usize,
    subpixels: usize,
    noise_sigma: f32,
    leak_time_constant_s: f64,
    body_width_cm: f64,
    observable_width_cm: f64,
    oscillation: &'static str,
    window_s: f64,
    approach_speed_embodied: f64,
}

/// A planned cell: `(table, start_cm, target_cm, b, dissertation target, body)`.
type Planned = (String, f64, f64, f64, Option<f64>, Option<f64>);

/// The cells to run.
fn plan(quick: bool) -> Vec<Planned> {
    let cb = EvrParams::default().camera_to_body_m(Look::Left);
    let mut cells = Vec::new();
    for (bi, &b) in GAINS.iter().enumerate() {
        for (si, &s) in STARTS_CM.iter().enumerate() {
            if oscillation_hits(s, b, cb) {
                continue;
            }
            cells.push((
                "3.1".to_string(),
                s,
                15.0,
                b,
                TABLE_3_1_TARGET[bi][si],
                TABLE_3_1_BODY[bi][si],
            ));
        }
        for (ti, &t) in TARGETS_CM.iter().enumerate().take(2) {
            cells.push((
                "3.2".to_string(),
                150.0,
                t,
                b,
                Some(TABLE_3_2_TARGET[bi][ti]),
                Some(TABLE_3_2_BODY[bi][ti]),
            ));
        }
    }
    if quick {
        cells.retain(|c| c.0 == "3.1" && c.3 == 1.0 && c.1 == 75.0);
    }
    cells
}

/// Runs the experiment with `trials` per cell (5 in the dissertation).
///
/// # Errors
/// When a trial fails or the output cannot be written.
pub fn run(settings: &Settings, trials: usize) -> Result<Vec<Headline>> {
    std::fs::create_dir_all(&settings.out)
        .with_context(|| format!("creating {}", settings.out.display()))?;
    let cells = plan(settings.quick);
    let jobs: Vec<(usize, usize)> = (0..cells.len())
        .flat_map(|c| (0..trials).map(move |t| (c, t)))
        .collect();
    let bar = progress(Some(jobs.len() as u64), "evr_touch", "trials", true);
    let template = robot_template(settings.quick);
    let results: Vec<Result<((usize, usize), Trial)>> = jobs
        .par_iter()
        .map(|&(c, t)| {
            let (_, s, tg, b, _, _) = &cells[c];
            let seed = settings
                .seed
                .wrapping_mul(1_000_003)
                .wrapping_add((c * 101 + t) as u64);
            let keep = t == 0 && (settings.quick || (*s == 150.0 && *tg == 15.0));
            let r = trial(*s, *tg, *b, &template, seed, keep).map(|tr| ((c, t), tr));
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let mut per_cell: Vec<Vec<Trial>> = vec![Vec::new(); cells.len()];
    for r in results {
        let ((c, _), tr) = r?;
        per_cell[c].push(tr);
    }
    let mut out_cells = Vec::new();
    for (c, trials_c) in per_cell.into_iter().enumerate() {
        let (table, s, tg, b, dt, db) = cells[c].clone();
        out_cells.push(Cell {
            table,
            start_cm: s,
            target_cm: tg,
            b,
            target_err_pct: mean(trials_c.iter().map(|t| t.target_err_pct)).unwrap_or(f64::NAN),
            body_err_pct: mean(trials_c.iter().filter_map(|t| t.body_err_pct)),
            target_px_at_start: target_px(s, tg, template.image_size.0),
            dissertation_target_err_pct: dt,
            dissertation_body_err_pct: db,
            trials: trials_c,
        });
    }
    // Table 3.2's 15 cm column is Table 3.1's 150 cm column.
    let print = table_text(&out_cells);
    println!("{print}");
    plots(&settings.out, &out_cells)?;
    let headlines = headlines(&out_cells, settings.quick);
    let results = Results {
        experiment: "evr-touch",
        seed: settings.seed,
        quick: settings.quick,
        trials_per_cell: trials,
        platform: PlatformDescription {
            camera: format!(
                "pinhole {}x{}, 120 deg horizontal FOV, 30 fps, RGB",
                template.image_size.0, template.image_size.1
            ),
            roi_rows: template.roi_rows,
            subpixels: template.subpixels,
            noise_sigma: template.noise_sigma,
            leak_time_constant_s: 10.0,
            body_width_cm: 25.4,
            observable_width_cm: 100.0 * 2.0 * EvrParams::default().camera_to_body_m(Look::Left),
            oscillation: "A cos(2 pi t / 3 s) toward the target for 10 s, A = 0.25 w^2 (25 cm at b = 1)",
            window_s: 3.0,
            approach_speed_embodied: 0.3,
        },
        cells: out_cells,
        headlines: headlines.clone(),
    };
    write_json(&settings.out.join("results.json"), &results)?;
    Ok(headlines)
}

fn fmt(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.2}"))
}

fn table_text(cells: &[Cell]) -> String {
    let mut t = Table::new([
        "table",
        "start cm",
        "target cm",
        "b",
        "px",
        "target err %",
        "diss.",
        "body err %",
        "diss.",
    ])
    .left_aligned(1);
    for c in cells {
        t.row([
            c.table.clone(),
            format!("{:.0}", c.start_cm),
            format!("{}", c.target_cm),
            format!("{}", c.b),
            format!("{:.0}", c.target_px_at_start),
            format!("{:.2}", c.target_err_pct),
            fmt(c.dissertation_target_err_pct),
            fmt(c.body_err_pct),
            fmt(c.dissertation_body_err_pct),
        ]);
    }
    t.render()
}

fn headlines(cells: &[Cell], quick: bool) -> Vec<Headline> {
    let t31: Vec<&Cell> = cells.iter().filter(|c| c.table == "3.1").collect();
    let ours_t = mean(t31.iter().map(|c| c.target_err_pct));
    let diss_t = mean(t31.iter().filter_map(|c| c.dissertation_target_err_pct));
    let per_cell_ok = t31.iter().all(|c| {
        c.dissertation_target_err_pct
            .is_none_or(|d| c.target_err_pct <= d.max(0.0) + 1e-9)
    });
    let ours_b = mean(t31.iter().filter_map(|c| c.body_err_pct));
    let diss_b = mean(t31.iter().filter_map(|c| c.dissertation_body_err_pct));
    let body_ok = cells
        .iter()
        .filter(|c| c.target_px_at_start > 20.0)
        .all(|c| c.body_err_pct.is_some_and(|e| e <= 3.0));
    let note = if quick {
        "quick settings (one cell, 1 trial, 384x216 camera)"
    } else {
        ""
    };
    let t32: Vec<&Cell> = cells
        .iter()
        .filter(|c| c.table == "3.2" || (c.start_cm == 150.0 && c.target_cm == 15.0))
        .collect();
    vec![
        Headline::new(
            "Table 3.1 mean target width error (%)",
            ours_t,
            diss_t,
            "<= dissertation per cell",
            Some(per_cell_ok),
        )
        .note(note),
        Headline::new(
            "Table 3.1 mean body width error (%)",
            ours_b,
            diss_b,
            "<= 3 where target > 20 px",
            Some(body_ok),
        )
        .note(note),
        Headline::new(
            "Table 3.2 mean target width error (%), 3.75-15 cm at 150 cm",
            mean(t32.iter().map(|c| c.target_err_pct)),
            if quick {
                None
            } else {
                Some((13.00 + 11.45 + 5.45 + 5.25 + 6.91 + 1.10 + 14.79 + 36.85 + 13.15) / 9.0)
            },
            "",
            None,
        )
        .note(note),
    ]
}

fn plots(dir: &Path, cells: &[Cell]) -> Result<()> {
    // Figs. 3.3 and 3.4: the traced trials (150 cm, 15 cm target; the quick cell with
    // --quick), left touch.
    let traced: Vec<&Cell> = cells
        .iter()
        .filter(|c| {
            c.trials
                .first()
                .and_then(|t| t.touches.first())
                .is_some_and(|r| !r.trace.is_empty())
        })
        .collect();
    if !traced.is_empty() {
        let mut fig33 = Figure::new("Measurement of touch target (Fig. 3.3), b = 0.5, 1, 2", 3);
        let mut fig34 = Figure::new("Approaching touch target (Fig. 3.4), b = 0.5, 1, 2", 3);
        let mut rows33: Vec<Vec<Panel>> = vec![Vec::new(); 5];
        let mut rows34: Vec<Vec<Panel>> = vec![Vec::new(); 3];
        for c in &traced {
            let Some(run) = c.trials.first().and_then(|t| t.touches.first()) else {
                continue;
            };
            let b = c.b;
            let meas: Vec<&TraceRow> = run.trace.iter().filter(|r| r.phase == 0).collect();
            let appr: Vec<&TraceRow> = run.trace.iter().filter(|r| r.phase >= 1).collect();
            let pts = |rows: &[&TraceRow], f: &dyn Fn(&TraceRow) -> f64| -> Vec<(f64, f64)> {
                rows.iter().map(|r| (r.t_s, f(r))).collect()
            };
            let truth_d: Vec<(f64, f64)> = run.truth.iter().map(|&(t, d, _)| (t, d)).collect();
            let truth_v: Vec<(f64, f64)> = run
                .truth
                .windows(2)
                .map(|w| (w[1].0, (w[1].1 - w[0].1) / (w[1].0 - w[0].0)))
                .collect();
            let t_end_meas = meas.last().map_or(10.0, |r| r.t_s);
            let in_meas = |v: &[(f64, f64)]| {
                v.iter()
                    .copied()
                    .filter(|p| p.0 <= t_end_meas)
                    .collect::<Vec<_>>()
            };
            let in_appr = |v: &[(f64, f64)]| {
                v.iter()
                    .copied()
                    .filter(|p| p.0 > t_end_meas)
                    .collect::<Vec<_>>()
            };
            rows33[0].push(
                Panel::new(format!("target width, b = {b}"), "t (s)", "width")
                    .series(Series::line(
                        "embodied estimate",
                        pts(&meas, &|r| r.d_over_b),
                    ))
                    .series(Series::dashed(
                        "truth (m)",
                        meas.iter().map(|r| (r.t_s, c.target_cm / 100.0)).collect(),
                    )),
            );
            rows33[1].push(
                Panel::new(format!("distance, b = {b}"), "t (s)", "distance")
                    .series(Series::line(
                        "embodied estimate",
                        pts(&meas, &|r| r.z_over_b),
                    ))
                    .series(Series::dashed("truth (m)", in_meas(&truth_d))),
            );
            rows33[2].push(
                Panel::new(format!("velocity, b = {b}"), "t (s)", "velocity")
                    .series(Series::line(
                        "embodied estimate",
                        pts(&meas, &|r| r.vz_over_b),
                    ))
                    .series(Series::dashed("truth (m/s)", in_meas(&truth_v))),
            );
            rows33[3].push(
                Panel::new(format!("control u, b = {b}"), "t (s)", "u (embodied)").series(
                    Series::line("u toward target", pts(&meas, &|r| r.u_forward)),
                ),
            );
            rows33[4].push(
                Panel::new(format!("Phi_W, b = {b}"), "t (s)", "Phi_W").series(Series::points(
                    "1 / width (normalized)",
                    pts(&meas, &|r| r.phi),
                )),
            );
            rows34[0].push(
                Panel::new(format!("distance, b = {b}"), "t (s)", "distance")
                    .series(Series::line(
                        "embodied estimate",
                        pts(&appr, &|r| r.z_over_b),
                    ))
                    .series(Series::dashed("truth (m)", in_appr(&truth_d))),
            );
            rows34[1].push(
                Panel::new(format!("lateral offset, b = {b}"), "t (s)", "x")
                    .series(Series::line(
                        "embodied estimate",
                        pts(&appr, &|r| r.x_over_b),
                    ))
                    .series(Series::dashed(
                        "truth (m)",
                        run.truth
                            .iter()
                            .filter(|p| p.0 > t_end_meas)
                            .map(|&(t, _, x)| (t, x))
                            .collect(),
                    )),
            );
            rows34[2].push(
                Panel::new(format!("control u, b = {b}"), "t (s)", "u (embodied)")
                    .series(Series::line(
                        "u toward target",
                        pts(&appr, &|r| r.u_forward),
                    ))
                    .series(Series::line("u lateral", pts(&appr, &|r| r.u_lateral))),
            );
        }
        for row in rows33 {
            for p in row {
                fig33 = fig33.panel(p);
            }
        }
        for row in rows34 {
            for p in row {
                fig34 = fig34.panel(p);
            }
        }
        fig33.write_png(dir.join("fig3_3_measurement.png"), (1500, 1500))?;
        fig34.write_png(dir.join("fig3_4_approach.png"), (1500, 900))?;
    }
    // Figs. 3.5 and 3.9: widths with min/max over trials, vs start and vs target width.
    let widths = |cs: &[&Cell], x: &dyn Fn(&Cell) -> f64, body: bool| -> Vec<Series> {
        let mut out = Vec::new();
        for (i, &b) in GAINS.iter().enumerate() {
            let mut mean_pts = Vec::new();
            let mut lo = Vec::new();
            let mut hi = Vec::new();
            let mut truth = Vec::new();
            for c in cs.iter().filter(|c| c.b == b) {
                let vals: Vec<f64> = if body {
                    c.trials.iter().filter_map(|t| t.body_embodied).collect()
                } else {
                    c.trials
                        .iter()
                        .flat_map(|t| t.touches.iter().map(|r| r.target_embodied))
                        .collect()
                };
                if vals.is_empty() {
                    continue;
                }
                let m = vals.iter().sum::<f64>() / vals.len() as f64;
                mean_pts.push((x(c), m));
                lo.push((x(c), vals.iter().copied().fold(f64::INFINITY, f64::min)));
                hi.push((x(c), vals.iter().copied().fold(f64::NEG_INFINITY, f64::max)));
                let t = if body {
                    c.trials.first().map_or(f64::NAN, |t| t.body_true_embodied)
                } else {
                    c.target_cm / 100.0 / b
                };
                truth.push((x(c), t));
            }
            out.push(Series::line(format!("b = {b} mean"), mean_pts).colour(i));
            out.push(Series::points(format!("b = {b} min/max"), [lo, hi].concat()).colour(i));
            out.push(Series::dashed(format!("b = {b} truth"), truth).colour(i));
        }
        out
    };
    let t31: Vec<&Cell> = cells.iter().filter(|c| c.table == "3.1").collect();
    let t32: Vec<&Cell> = cells.iter().filter(|c| c.start_cm == 150.0).collect();
    let mut fig35 = Figure::new(
        "Target and body width in embodied units vs start (Fig. 3.5)",
        2,
    );
    let mut p1 = Panel::new(
        "target width (15 cm)",
        "start distance (cm)",
        "embodied width",
    );
    for s in widths(&t31, &|c| c.start_cm, false) {
        p1 = p1.series(s);
    }
    let mut p2 = Panel::new(
        "body width (19.1 cm observable)",
        "start distance (cm)",
        "embodied width",
    );
    for s in widths(&t31, &|c| c.start_cm, true) {
        p2 = p2.series(s);
    }
    fig35 = fig35.panel(p1).panel(p2);
    fig35.write_png(dir.join("fig3_5_widths_vs_start.png"), (1400, 600))?;
    let mut fig39 = Figure::new(
        "Target and body width vs target width at 150 cm (Fig. 3.9)",
        2,
    );
    let mut p1 = Panel::new("target width", "target width (cm)", "embodied width");
    for s in widths(&t32, &|c| c.target_cm, false) {
        p1 = p1.series(s);
    }
    let mut p2 = Panel::new("body width", "target width (cm)", "embodied width");
    for s in widths(&t32, &|c| c.target_cm, true) {
        p2 = p2.series(s);
    }
    fig39 = fig39.panel(p1).panel(p2);
    fig39.write_png(dir.join("fig3_9_widths_vs_target.png"), (1400, 600))?;
    Ok(())
}

/// Runs the experiment with 5 trials per cell (1 with `--quick`).
///
/// # Errors
/// When a trial fails or the output cannot be written.
pub fn reproduce(settings: &Settings) -> Result<Vec<Headline>> {
    run(settings, if settings.quick { 1 } else { 5 })
}
