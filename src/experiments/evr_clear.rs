//! `evr-clear`: uncalibrated clearing (chapter 3, Fig. 3.6, (3.21)) in simulation — the
//! opening half of Table 3.2 (openings of 12.5, 25, 37.5 cm at 150 cm, b = 0.5, 1, 2)
//! and a decision sweep of openings from 0.7x to 1.5x the body's width: whether the
//! robot predicts a fit, passes without collision when it does, and stops when it
//! does not.
//!
//! For each `b` the robot first measures its width by touching a target on its left and
//! on its right ([`super::evr_touch::trial`]); the clearing robot's camera mount has its
//! optical centre on the pan axis by default (`turning_radius_m = 0`), so the touched
//! width is the full 25.4 cm body. With the dissertation's 3.15 cm radius the embodied
//! width would be the *observable* 19.1 cm and openings between 19.1 and 25.4 cm would be
//! predicted to fit and then collide (`--turning-radius-cm 3.15` shows it). The opening's
//! centre is offset laterally by up to 3 cm (seeded), which the approach corrects.

use std::sync::Arc;

use anyhow::{Context, Result};
use embodied_sim::worlds::evr::{EvrParams, EvrRobot, Look, opening_scene};
use evr_core::TraceRow;
use evr_core::clear::{self, ClearParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use super::evr_touch::recorder::{Recorder, configured, motion_for};
use super::evr_touch::{GAINS, robot_template, trial};
use super::{Headline, Settings};
use crate::plot::{Figure, Panel, Series};
use crate::report::{Table, mean, progress, write_json};

/// Openings of Table 3.2 (cm).
pub const OPENINGS_CM: [f64; 3] = [12.5, 25.0, 37.5];
/// Table 3.2: opening width error (%) by opening, rows b = 0.5, 1, 2.
pub const TABLE_3_2_OPENING: [[f64; 3]; 3] = [
    [8.22, 2.21, 3.16],
    [7.03, 2.91, 2.20],
    [16.99, 14.96, 17.52],
];
/// The decision sweep: openings as multiples of the body's width.
pub const SWEEP: [f64; 9] = [0.7, 0.8, 0.9, 0.95, 1.05, 1.1, 1.2, 1.3, 1.5];
/// Start distance from the opening (cm).
pub const START_CM: f64 = 150.0;

/// One clearing attempt.
#[derive(Debug, Clone, Serialize)]
pub struct Attempt {
    /// Seed.
    pub seed: u64,
    /// Opening (cm).
    pub opening_cm: f64,
    /// Gain.
    pub b: f64,
    /// Estimated opening (embodied) and truth.
    pub opening_embodied: f64,
    /// Truth (embodied).
    pub opening_true_embodied: f64,
    /// Opening width error (%).
    pub opening_err_pct: f64,
    /// The body width it compared with (embodied).
    pub body_embodied: f64,
    /// The decision (3.21).
    pub predicted_fit: bool,
    /// Whether the body touched a side (simulator).
    pub collided: bool,
    /// Whether the body ended fully past the opening without collision (simulator).
    pub passed: bool,
    /// Whether the body's true width fits the opening.
    pub truly_fits: bool,
    /// The trace (kept for plotted attempts).
    #[serde(skip)]
    pub trace: Vec<TraceRow>,
    /// Ground truth `(t, distance, lateral)` (kept for plotted attempts).
    #[serde(skip)]
    pub truth: Vec<(f64, f64, f64)>,
}

/// Attempts to clear an `opening_cm` opening with a body `body_embodied` wide, on a
/// robot configured as `template` (its gain and look are replaced).
///
/// # Errors
/// When the simulation or the procedure fails.
pub fn attempt(
    opening_cm: f64,
    b: f64,
    body_embodied: f64,
    template: &EvrParams,
    seed: u64,
    keep_trace: bool,
) -> Result<Attempt> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let lateral_m = rng.random_range(-0.03..0.03);
    let (params, plane_m) = configured(template, b, Look::Forward, START_CM / 100.0);
    let body_true_m = 2.0 * params.half_extents_m.y;
    let half_len = params.half_extents_m.x;
    let scene = opening_scene(
        &params,
        opening_cm / 100.0,
        START_CM / 100.0,
        lateral_m,
        seed,
    )?;
    let mut robot = EvrRobot::new(Arc::new(scene), params, seed ^ 0x7f4a)?;
    let cp = ClearParams {
        motion: motion_for(Look::Forward),
        pass_beyond: 2.0 * body_embodied,
        ..ClearParams::default()
    };
    let mut rec = Recorder::new(&mut robot, plane_m, lateral_m);
    let out = clear::run(&mut rec, &cp, body_embodied)
        .with_context(|| format!("clearing {opening_cm} cm at b = {b}"))?;
    let truth = std::mem::take(&mut rec.truth);
    let collided = robot
        .touch_events()
        .iter()
        .any(|e| e.solid == "left" || e.solid == "right");
    let rear_m = robot.base().world_from_body().translation.vector.x - half_len;
    let passed = !collided && rear_m > plane_m + 0.02;
    let truth_e = opening_cm / 100.0 / b;
    Ok(Attempt {
        seed,
        opening_cm,
        b,
        opening_embodied: out.measurement.d_over_b,
        opening_true_embodied: truth_e,
        opening_err_pct: 100.0 * (out.measurement.d_over_b - truth_e).abs() / truth_e,
        body_embodied,
        predicted_fit: out.fits,
        collided,
        passed,
        truly_fits: opening_cm / 100.0 > body_true_m,
        trace: if keep_trace { out.trace } else { Vec::new() },
        truth: if keep_trace { truth } else { Vec::new() },
    })
}

/// A cell of Table 3.2's opening half.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    /// Opening (cm).
    pub opening_cm: f64,
    /// Gain.
    pub b: f64,
    /// Mean absolute opening width error (%).
    pub opening_err_pct: f64,
    /// The dissertation's (%).
    pub dissertation_opening_err_pct: f64,
    /// Every trial.
    pub trials: Vec<Attempt>,
}

/// A decision of the sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Decision {
    /// Opening (cm).
    pub opening_cm: f64,
    /// Opening / true body width.
    pub ratio: f64,
    /// Gain.
    pub b: f64,
    /// Predicted fit (3.21).
    pub predicted_fit: bool,
    /// Touched a side.
    pub collided: bool,
    /// Ended past the opening without collision.
    pub passed: bool,
    /// Whether the decision was right (fit iff the body truly fits).
    pub correct: bool,
}

/// The body width measured by touching, per gain.
#[derive(Debug, Clone, Serialize)]
pub struct Body {
    /// Gain.
    pub b: f64,
    /// Measured (embodied).
    pub body_embodied: f64,
    /// Truth (embodied): the width the touches can observe.
    pub body_true_embodied: f64,
    /// Error (%).
    pub body_err_pct: f64,
}

#[derive(Debug, Clone, Serialize)]
struct Results {
    experiment: &'static str,
    seed: u64,
    quick: bool,
    trials_per_cell: usize,
    turning_radius_m: f64,
    start_cm: f64,
    decision_margin: f64,
    body: Vec<Body>,
    cells: Vec<Cell>,
    decisions: Vec<Decision>,
    headlines: Vec<Headline>,
}

/// Runs the experiment with `trials` per Table 3.2 cell and a mount of
/// `turning_radius_m`.
///
/// # Errors
/// When an attempt fails or the output cannot be written.
pub fn run(settings: &Settings, trials: usize, turning_radius_m: f64) -> Result<Vec<Headline>> {
    std::fs::create_dir_all(&settings.out)
        .with_context(|| format!("creating {}", settings.out.display()))?;
    let gains: Vec<f64> = if settings.quick {
        vec![1.0]
    } else {
        GAINS.to_vec()
    };
    let openings: Vec<f64> = if settings.quick {
        vec![37.5]
    } else {
        OPENINGS_CM.to_vec()
    };
    let sweep: Vec<f64> = if settings.quick {
        vec![0.8]
    } else {
        SWEEP.to_vec()
    };
    let template = EvrParams {
        turning_radius_m,
        ..robot_template(settings.quick)
    };
    let bar = progress(
        Some((gains.len() * (1 + openings.len() * trials + sweep.len())) as u64),
        "evr_clear",
        "runs",
        true,
    );
    // 1. Body widths by touching (150 cm from a 15 cm target).
    let bodies: Vec<Result<Body>> = gains
        .par_iter()
        .map(|&b| {
            let seed = settings
                .seed
                .wrapping_mul(7_919)
                .wrapping_add((b * 1000.0) as u64);
            let t = trial(150.0, 15.0, b, &template, seed, false)?;
            bar.inc(1);
            let w = t
                .body_embodied
                .context("a body-width touch made no contact")?;
            Ok(Body {
                b,
                body_embodied: w,
                body_true_embodied: t.body_true_embodied,
                body_err_pct: 100.0 * (w - t.body_true_embodied).abs() / t.body_true_embodied,
            })
        })
        .collect();
    let bodies: Vec<Body> = bodies.into_iter().collect::<Result<_>>()?;
    let body_of = |b: f64| {
        bodies
            .iter()
            .find(|x| x.b == b)
            .map_or(f64::NAN, |x| x.body_embodied)
    };
    // 2. Table 3.2 cells and the sweep, all in parallel.
    let body_true_cm = 2.0 * EvrParams::default().half_extents_m.y * 100.0;
    let mut jobs: Vec<(bool, f64, f64, usize)> = Vec::new();
    for &b in &gains {
        for &o in &openings {
            for t in 0..trials {
                jobs.push((true, o, b, t));
            }
        }
        for &r in &sweep {
            jobs.push((false, r * body_true_cm, b, 0));
        }
    }
    let done: Vec<Result<(bool, Attempt)>> = jobs
        .par_iter()
        .enumerate()
        .map(|(i, &(cell, o, b, t))| {
            let seed = settings.seed.wrapping_mul(104_729).wrapping_add(i as u64);
            let keep = cell && t == 0 && o == 37.5;
            let a = attempt(o, b, body_of(b), &template, seed, keep)?;
            bar.inc(1);
            Ok((cell, a))
        })
        .collect();
    bar.finish_and_clear();
    let mut cells: Vec<Cell> = Vec::new();
    let mut decisions = Vec::new();
    for r in done {
        let (is_cell, a) = r?;
        if is_cell {
            if let Some(c) = cells
                .iter_mut()
                .find(|c| c.opening_cm == a.opening_cm && c.b == a.b)
            {
                c.trials.push(a);
            } else {
                let bi = GAINS.iter().position(|&g| g == a.b).unwrap_or(1);
                let oi = OPENINGS_CM
                    .iter()
                    .position(|&g| g == a.opening_cm)
                    .unwrap_or(0);
                cells.push(Cell {
                    opening_cm: a.opening_cm,
                    b: a.b,
                    opening_err_pct: f64::NAN,
                    dissertation_opening_err_pct: TABLE_3_2_OPENING[bi][oi],
                    trials: vec![a],
                });
            }
        } else {
            decisions.push(Decision {
                opening_cm: a.opening_cm,
                ratio: a.opening_cm / body_true_cm,
                b: a.b,
                predicted_fit: a.predicted_fit,
                collided: a.collided,
                passed: a.passed,
                correct: a.predicted_fit == a.truly_fits,
            });
        }
    }
    for c in &mut cells {
        c.opening_err_pct = mean(c.trials.iter().map(|t| t.opening_err_pct)).unwrap_or(f64::NAN);
    }
    // Tables.
    let mut t = Table::new(["b", "body (embodied)", "truth", "err %"]);
    for x in &bodies {
        t.row([
            format!("{}", x.b),
            format!("{:.4}", x.body_embodied),
            format!("{:.4}", x.body_true_embodied),
            format!("{:.2}", x.body_err_pct),
        ]);
    }
    println!("Body width by touching\n{}", t.render());
    let mut t = Table::new(["opening cm", "b", "opening err %", "dissertation %"]);
    for c in &cells {
        t.row([
            format!("{}", c.opening_cm),
            format!("{}", c.b),
            format!("{:.2}", c.opening_err_pct),
            format!("{:.2}", c.dissertation_opening_err_pct),
        ]);
    }
    println!("Table 3.2 (opening half)\n{}", t.render());
    let yn = |v: bool| if v { "yes" } else { "no" }.to_string();
    let mut t = Table::new([
        "opening cm",
        "x body",
        "b",
        "predicted fit",
        "collided",
        "passed",
        "correct",
    ]);
    for d in &decisions {
        t.row([
            format!("{:.1}", d.opening_cm),
            format!("{:.2}", d.ratio),
            format!("{}", d.b),
            yn(d.predicted_fit),
            yn(d.collided),
            yn(d.passed),
            yn(d.correct),
        ]);
    }
    println!("Decision sweep (3.21)\n{}", t.render());
    plots(settings, &cells, &decisions)?;
    let note = if settings.quick {
        "quick settings (b = 1, one opening, one sweep point, 384x216 camera)"
    } else {
        ""
    };
    let decisions_far: Vec<&Decision> = decisions
        .iter()
        .filter(|d| (d.ratio - 1.0).abs() >= 0.05)
        .collect();
    let correct_far = decisions_far.iter().all(|d| d.correct);
    let no_collision = decisions
        .iter()
        .filter(|d| d.predicted_fit)
        .all(|d| !d.collided)
        && cells
            .iter()
            .flat_map(|c| &c.trials)
            .filter(|a| a.predicted_fit)
            .all(|a| !a.collided);
    let ours = mean(cells.iter().map(|c| c.opening_err_pct));
    let diss = if settings.quick {
        None
    } else {
        mean(TABLE_3_2_OPENING.iter().flatten().copied())
    };
    let worst = cells.iter().map(|c| c.opening_err_pct).fold(0.0, f64::max);
    let headlines = vec![
        Headline::new(
            "Table 3.2 mean opening width error (%)",
            ours,
            diss,
            "<= 3 per cell",
            Some(worst <= 3.0),
        )
        .note(note),
        Headline::new(
            "clearing decisions correct (openings >= 5% from body width, %)",
            Some(
                100.0 * decisions_far.iter().filter(|d| d.correct).count() as f64
                    / decisions_far.len().max(1) as f64,
            ),
            None,
            "100",
            Some(correct_far),
        )
        .note(note),
        Headline::new(
            "collisions when predicting a fit",
            Some(
                decisions
                    .iter()
                    .filter(|d| d.predicted_fit && d.collided)
                    .count() as f64
                    + cells
                        .iter()
                        .flat_map(|c| &c.trials)
                        .filter(|a| a.predicted_fit && a.collided)
                        .count() as f64,
            ),
            None,
            "0",
            Some(no_collision),
        )
        .note(note),
    ];
    write_json(
        &settings.out.join("results.json"),
        &Results {
            experiment: "evr-clear",
            seed: settings.seed,
            quick: settings.quick,
            trials_per_cell: trials,
            turning_radius_m,
            start_cm: START_CM,
            decision_margin: ClearParams::default().margin,
            body: bodies,
            cells,
            decisions,
            headlines: headlines.clone(),
        },
    )?;
    Ok(headlines)
}

fn plots(settings: &Settings, cells: &[Cell], decisions: &[Decision]) -> Result<()> {
    let dir = &settings.out;
    // Fig. 3.7: approach traces at the 37.5 cm opening.
    let mut fig = Figure::new("Approaching the opening (Fig. 3.7), b = 0.5, 1, 2", 3);
    let mut rows: Vec<Vec<Panel>> = vec![Vec::new(); 3];
    for c in cells.iter().filter(|c| c.opening_cm == 37.5) {
        let Some(a) = c.trials.iter().find(|a| !a.trace.is_empty()) else {
            continue;
        };
        let b = c.b;
        let appr: Vec<&TraceRow> = a.trace.iter().filter(|r| r.phase >= 1).collect();
        let t0 = appr.first().map_or(0.0, |r| r.t_s);
        rows[0].push(
            Panel::new(format!("distance to opening, b = {b}"), "t (s)", "distance")
                .series(Series::line(
                    "embodied estimate",
                    appr.iter().map(|r| (r.t_s, r.z_over_b)).collect(),
                ))
                .series(Series::dashed(
                    "truth (m)",
                    a.truth
                        .iter()
                        .filter(|p| p.0 >= t0)
                        .map(|&(t, d, _)| (t, d))
                        .collect(),
                )),
        );
        rows[1].push(
            Panel::new(format!("lateral offset, b = {b}"), "t (s)", "x")
                .series(Series::line(
                    "embodied estimate",
                    appr.iter().map(|r| (r.t_s, r.x_over_b)).collect(),
                ))
                .series(Series::dashed(
                    "truth (m)",
                    a.truth
                        .iter()
                        .filter(|p| p.0 >= t0)
                        .map(|&(t, _, x)| (t, x))
                        .collect(),
                )),
        );
        rows[2].push(
            Panel::new(format!("control u, b = {b}"), "t (s)", "u (embodied)")
                .series(Series::line(
                    "forward",
                    appr.iter().map(|r| (r.t_s, r.u_forward)).collect(),
                ))
                .series(Series::line(
                    "lateral",
                    appr.iter().map(|r| (r.t_s, r.u_lateral)).collect(),
                )),
        );
    }
    for row in rows {
        for p in row {
            fig = fig.panel(p);
        }
    }
    fig.write_png(dir.join("fig3_7_opening_approach.png"), (1500, 900))?;
    // Fig. 3.8: measured opening vs true.
    let mut p = Panel::new("opening width (Fig. 3.8)", "opening (cm)", "embodied width");
    for (i, &b) in GAINS.iter().enumerate() {
        let cs: Vec<&Cell> = cells.iter().filter(|c| c.b == b).collect();
        if cs.is_empty() {
            continue;
        }
        let all: Vec<(f64, f64)> = cs
            .iter()
            .flat_map(|c| c.trials.iter().map(|a| (c.opening_cm, a.opening_embodied)))
            .collect();
        p = p
            .series(Series::points(format!("b = {b} trials"), all).colour(i))
            .series(
                Series::dashed(
                    format!("b = {b} truth"),
                    cs.iter()
                        .map(|c| (c.opening_cm, c.opening_cm / 100.0 / b))
                        .collect(),
                )
                .colour(i),
            );
    }
    let mut q = Panel::new(
        "decisions (3.21)",
        "opening / body width",
        "1 = predicted fit, 0.5 = passed",
    );
    for (i, &b) in GAINS.iter().enumerate() {
        let ds: Vec<&Decision> = decisions.iter().filter(|d| d.b == b).collect();
        if ds.is_empty() {
            continue;
        }
        q = q
            .series(
                Series::points(
                    format!("b = {b} predicted fit"),
                    ds.iter()
                        .map(|d| (d.ratio, if d.predicted_fit { 1.0 } else { 0.0 }))
                        .collect(),
                )
                .colour(i),
            )
            .series(
                Series::points(
                    format!("b = {b} passed"),
                    ds.iter()
                        .map(|d| (d.ratio, if d.passed { 0.5 } else { -0.5 }))
                        .collect(),
                )
                .colour(i),
            );
    }
    Figure::new("Clearing: measured openings and decisions", 2)
        .panel(p)
        .panel(q)
        .write_png(dir.join("fig3_8_openings.png"), (1400, 600))?;
    Ok(())
}

/// Runs the experiment: 5 trials per cell (1 with `--quick`), nodal camera mount.
///
/// # Errors
/// When an attempt fails or the output cannot be written.
pub fn reproduce(settings: &Settings) -> Result<Vec<Headline>> {
    run(settings, if settings.quick { 1 } else { 5 }, 0.0)
}
