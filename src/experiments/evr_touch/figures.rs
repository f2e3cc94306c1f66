//! Figs. 3.3 and 3.4 (the traced trials: measurement and approach) and Figs. 3.5 and 3.9
//! (widths with min/max over trials, vs start and vs target width).

use std::path::Path;

use anyhow::Result;
use evr_core::TraceRow;

use super::{Cell, GAINS};
use crate::plot::{Figure, Panel, Series};

/// A panel of an embodied estimate over time beside its truth.
fn estimate_panel(
    title: String,
    y: &str,
    estimate: Vec<(f64, f64)>,
    truth_label: &str,
    truth: Vec<(f64, f64)>,
) -> Panel {
    Panel::new(title, "t (s)", y)
        .series(Series::line("embodied estimate", estimate))
        .series(Series::dashed(truth_label, truth))
}

/// Writes the figures of `cells` into `dir`.
pub(super) fn plots(dir: &Path, cells: &[Cell]) -> Result<()> {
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
            rows33[1].push(estimate_panel(
                format!("distance, b = {b}"),
                "distance",
                pts(&meas, &|r| r.z_over_b),
                "truth (m)",
                in_meas(&truth_d),
            ));
            rows33[2].push(estimate_panel(
                format!("velocity, b = {b}"),
                "velocity",
                pts(&meas, &|r| r.vz_over_b),
                "truth (m/s)",
                in_meas(&truth_v),
            ));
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
            rows34[0].push(estimate_panel(
                format!("distance, b = {b}"),
                "distance",
                pts(&appr, &|r| r.z_over_b),
                "truth (m)",
                in_appr(&truth_d),
            ));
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
