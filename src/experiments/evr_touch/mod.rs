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
//!
//! | module | what |
//! | --- | --- |
//! | [`recorder`] | the simulated robot with its ground truth recorded, the motion settings |
//! | [`trials`] | one touch, a trial (a touch on each side), a cell of the tables |
//! | [`figures`] | Figs. 3.3-3.5 and 3.9 |

use anyhow::{Context, Result};
use embodied_sim::worlds::evr::{EvrParams, Look};
use rayon::prelude::*;
use serde::Serialize;

use super::{Headline, Settings};
use crate::report::{Table, mean, progress, write_json};

pub mod figures;
pub mod recorder;
pub mod trials;

pub use recorder::{Recorder, motion_for};
pub use trials::{
    Cell, TouchRun, Trial, oscillation_hits, robot_template, target_px, touch_once, trial,
};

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
    figures::plots(&settings.out, &out_cells)?;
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

/// Runs the experiment with 5 trials per cell (1 with `--quick`).
///
/// # Errors
/// When a trial fails or the output cannot be written.
pub fn reproduce(settings: &Settings) -> Result<Vec<Headline>> {
    run(settings, if settings.quick { 1 } else { 5 })
}
