//! Tables beside the dissertation's, the headlines, and Fig. 4.4.

use std::path::Path;

use anyhow::{Context, Result};
use serde_json::json;

use super::TrialRecord;
use super::specs::{
    self, ASSEMBLIES, AUTOMATE_IDS, T41_AXES, T41_CMA_DEG, T41_CMA_SUCCESS, T41_DEG, T41_MM,
    T41_SUCCESS, T42_SUCCESS, T44_CHAMFERED, T44_LOCKS, T44_SHARP, TrialSpec,
};
use crate::experiments::Headline;
use crate::plot::{Figure, Panel, Series};
use crate::report::Table;

/// Success rate (%) and mean time of the successes (s) of `rows`; `None` when empty.
fn rate(rows: &[&TrialRecord]) -> (Option<f64>, Option<f64>) {
    if rows.is_empty() {
        return (None, None);
    }
    let ok: Vec<f64> = rows
        .iter()
        .filter(|t| t.success)
        .map(|t| t.time_s)
        .collect();
    let r = 100.0 * ok.len() as f64 / rows.len() as f64;
    let time = (!ok.is_empty()).then(|| ok.iter().sum::<f64>() / ok.len() as f64);
    (Some(r), time)
}

fn cell(ours: Option<f64>, diss: Option<f64>) -> String {
    let o = ours.map_or("-".to_string(), |v| format!("{v:.0}"));
    match diss {
        Some(d) => format!("{o} ({d:.0})"),
        None => o,
    }
}

fn lock_names() -> [&'static str; 4] {
    specs::LOCKS.map(|l| l.name())
}

/// Table 4.1 rows (text and JSON) for `controller`.
fn table_41(trials: &[TrialRecord], controller: &str, out: &mut String) -> serde_json::Value {
    let cma = controller == "cma-es";
    let columns: Vec<(&str, f64)> = if cma {
        ["rx", "rz"]
            .iter()
            .flat_map(|a| T41_CMA_DEG.iter().map(move |v| (*a, *v)))
            .collect()
    } else {
        T41_AXES
            .iter()
            .flat_map(|a| {
                let vals = if a.starts_with('r') { T41_DEG } else { T41_MM };
                vals.into_iter().map(move |v| (*a, v))
            })
            .collect()
    };
    let mut headers = vec!["lock".to_string()];
    headers.extend(columns.iter().map(|(a, v)| format!("{a} {v:+}")));
    let mut table = Table::new(headers).left_aligned(1);
    let mut json_rows = Vec::new();
    let mut any = false;
    for (li, lock) in lock_names().iter().enumerate() {
        let mut row = vec![format!("L{} {lock}", li + 1)];
        let mut cells = Vec::new();
        let mut lock_any = false;
        for (ci, (axis, v)) in columns.iter().enumerate() {
            let rows: Vec<&TrialRecord> = trials
                .iter()
                .filter(|t| {
                    t.table == "4.1"
                        && t.controller == controller
                        && t.lock == *lock
                        && t.axis == Some(*axis)
                        && t.offset == Some(*v)
                })
                .collect();
            lock_any |= !rows.is_empty();
            let (r, time) = rate(&rows);
            let diss = if cma {
                Some(T41_CMA_SUCCESS[li][ci])
            } else if controller == "esc" {
                Some(T41_SUCCESS[li][ci])
            } else {
                None
            };
            row.push(cell(r, diss));
            cells.push(
                json!({"axis": axis, "offset": v, "trials": rows.len(), "success_pct": r,
                "mean_time_s": time, "dissertation_success_pct": diss}),
            );
        }
        if lock_any {
            any = true;
            table.row(row);
            json_rows.push(json!({"lock": lock, "cells": cells}));
        }
    }
    if any {
        out.push_str(&format!(
            "\nTable 4.1, {controller}: success % per start perturbation (dissertation's in brackets)\n"
        ));
        out.push_str(&table.render());
    }
    json!(json_rows)
}

/// Table 4.2's marginal bins of one coordinate: `(lo, hi)`.
const T42_BINS_MM: [(f64, f64); 4] = [(-2.5, -1.9), (-1.9, 0.0), (0.0, 1.9), (1.9, 2.5)];
const T42_BINS_DEG: [(f64, f64); 4] = [(-10.0, -5.0), (-5.0, 0.0), (0.0, 5.0), (5.0, 10.0)];

/// A coordinate of Table 4.2's marginals: name, index in the pose, bins.
type Coordinate = (&'static str, usize, [(f64, f64); 4]);

fn table_42(trials: &[TrialRecord], controller: &str, out: &mut String) -> serde_json::Value {
    let coords: [Coordinate; 5] = [
        ("x", 0, T42_BINS_MM),
        ("z", 2, T42_BINS_MM),
        ("rx", 3, T42_BINS_DEG),
        ("ry", 4, T42_BINS_DEG),
        ("rz", 5, T42_BINS_DEG),
    ];
    let mut headers = vec!["lock".to_string(), "all".to_string()];
    for (name, _, bins) in &coords {
        for (lo, hi) in bins {
            headers.push(format!("{name} ({lo},{hi})"));
        }
    }
    let mut table = Table::new(headers).left_aligned(1);
    let mut json_rows = Vec::new();
    for (li, lock) in lock_names().iter().enumerate() {
        let rows: Vec<&TrialRecord> = trials
            .iter()
            .filter(|t| t.table == "4.2" && t.controller == controller && t.lock == *lock)
            .collect();
        if rows.is_empty() {
            continue;
        }
        let (r, time) = rate(&rows);
        let diss = (controller == "esc").then_some(T42_SUCCESS[li]);
        let mut row = vec![format!("L{} {lock}", li + 1), cell(r, diss)];
        let mut marginals = Vec::new();
        for (name, i, bins) in &coords {
            for (lo, hi) in bins {
                // The start after clearing keeps x, z and the angles of the draw.
                let in_bin: Vec<&TrialRecord> = rows
                    .iter()
                    .copied()
                    .filter(|t| t.start[*i] >= *lo && t.start[*i] < *hi)
                    .collect();
                let (br, bt) = rate(&in_bin);
                row.push(format!(
                    "{}/{}",
                    br.map_or("-".into(), |v| format!("{v:.0}")),
                    in_bin.len()
                ));
                marginals.push(json!({"coordinate": name, "lo": lo, "hi": hi,
                    "trials": in_bin.len(), "success_pct": br, "mean_time_s": bt}));
            }
        }
        table.row(row);
        json_rows.push(json!({"lock": lock, "trials": rows.len(), "success_pct": r,
            "mean_time_s": time, "dissertation_success_pct": diss, "marginals": marginals}));
    }
    if !json_rows.is_empty() {
        out.push_str(&format!(
            "\nTable 4.2, {controller}: success % overall (dissertation's) and per bin (success %/trials)\n"
        ));
        out.push_str(&table.render());
    }
    json!(json_rows)
}

fn table_44(trials: &[TrialRecord], out: &mut String) -> serde_json::Value {
    let mut table = Table::new([
        "object",
        "ours %",
        "dissertation %",
        "trials",
        "mean time s",
    ])
    .left_aligned(1);
    let mut rows_json = Vec::new();
    let mut objects: Vec<(String, &str, Option<bool>, f64)> = lock_names()
        .iter()
        .enumerate()
        .map(|(i, l)| (format!("L{} {l}", i + 1), *l, None, T44_LOCKS[i]))
        .collect();
    for (i, shape) in ASSEMBLIES.iter().enumerate() {
        for chamfered in [true, false] {
            let f = embodied_sim::worlds::insertion::Fixture::Assembly {
                shape: *shape,
                chamfered,
            };
            let d = if chamfered {
                T44_CHAMFERED[i]
            } else {
                T44_SHARP[i]
            };
            objects.push((
                format!("{} ({})", f.name(), AUTOMATE_IDS[i]),
                f.name(),
                Some(chamfered),
                d,
            ));
        }
    }
    for (label, name, chamfered, diss) in objects {
        let rows: Vec<&TrialRecord> = trials
            .iter()
            .filter(|t| t.table == "4.4" && t.lock == name)
            .collect();
        if rows.is_empty() {
            continue;
        }
        let (r, time) = rate(&rows);
        table.row([
            label.clone(),
            r.map_or("-".into(), |v| format!("{v:.0}")),
            format!("{diss:.0}"),
            rows.len().to_string(),
            time.map_or("-".into(), |v| format!("{v:.0}")),
        ]);
        rows_json.push(
            json!({"object": name, "chamfered": chamfered, "trials": rows.len(),
            "success_pct": r, "mean_time_s": time, "dissertation_success_pct": diss}),
        );
    }
    if !rows_json.is_empty() {
        out.push_str("\nTable 4.4: vision-initialized success\n");
        out.push_str(&table.render());
    }
    json!(rows_json)
}

/// The tables as JSON and text, and the headlines.
pub fn summarise(
    trials: &[TrialRecord],
    quick: bool,
) -> (serde_json::Value, String, Vec<Headline>) {
    let mut text = String::new();
    let t41: Vec<_> = ["esc", "esc+backoff", "cma-es"]
        .iter()
        .map(|c| (c, table_41(trials, c, &mut text)))
        .collect();
    let t42: Vec<_> = ["esc", "esc+backoff", "cma-es"]
        .iter()
        .map(|c| (c, table_42(trials, c, &mut text)))
        .collect();
    let t44 = table_44(trials, &mut text);
    let sel = |f: &dyn Fn(&TrialRecord) -> bool| -> Vec<&TrialRecord> {
        trials.iter().filter(|t| f(t)).collect()
    };
    let (esc41, time41) = rate(&sel(&|t| t.table == "4.1" && t.controller == "esc"));
    let (esc42, time42) = rate(&sel(&|t| t.table == "4.2" && t.controller == "esc"));
    let (ch44, _) = rate(&sel(&|t| t.table == "4.4" && t.chamfered == Some(true)));
    let (nc44, _) = rate(&sel(&|t| t.table == "4.4" && t.chamfered == Some(false)));
    let (locks44, _) = rate(&sel(&|t| t.table == "4.4" && t.chamfered.is_none()));
    let (cma, _) = rate(&sel(&|t| t.controller == "cma-es"));
    let l123 = |t: &TrialRecord| t.lock != "disc-detainer" && t.table != "4.4";
    let (bo, _) = rate(&sel(&|t| t.controller == "esc+backoff" && l123(t)));
    let (plain, _) = rate(&sel(&|t| t.controller == "esc" && l123(t)));
    let claimed = trials
        .iter()
        .filter(|t| t.controller_succeeded && !t.ground_truth_inserted)
        .count();
    let ge = |v: Option<f64>, goal: f64| v.map(|v| v >= goal);
    let note = if quick {
        "quick settings (short trials): not the experiment's figures"
    } else {
        ""
    };
    let headlines = vec![
        Headline::new(
            "Table 4.1 success, ESC (%)",
            esc41,
            Some(83.8),
            ">= 84",
            ge(esc41, 84.0),
        )
        .note(note),
        Headline::new(
            "Table 4.1 mean insertion time, ESC (s)",
            time41,
            Some(147.0),
            "",
            None,
        )
        .note(note),
        Headline::new(
            "Table 4.2 success, ESC (%)",
            esc42,
            Some(71.0),
            ">= 71",
            ge(esc42, 71.0),
        )
        .note(note),
        Headline::new(
            "Table 4.2 mean insertion time, ESC (s)",
            time42,
            Some(262.0),
            "",
            None,
        )
        .note(note),
        Headline::new(
            "Table 4.4 chamfered assemblies (%)",
            ch44,
            Some(98.0),
            ">= 98",
            ge(ch44, 98.0),
        )
        .note(note),
        Headline::new(
            "Table 4.4 unchamfered assemblies (%)",
            nc44,
            Some(50.0),
            ">= 50",
            ge(nc44, 50.0),
        )
        .note(note),
        Headline::new("Table 4.4 locks (%)", locks44, Some(75.0), "", None).note(note),
        Headline::new(
            "CMA-ES success, Tables 4.1+4.2 (%)",
            cma,
            Some(42.0),
            "clearly below ESC",
            match (cma, esc41) {
                (Some(c), Some(e)) => Some(c + 10.0 <= e),
                _ => None,
            },
        )
        .note(note),
        Headline::new(
            "esc+backoff on L1-L3 (%)",
            bo,
            None,
            "> plain ESC on the same starts",
            match (bo, plain) {
                (Some(b), Some(p)) => Some(b > p),
                _ => None,
            },
        )
        .note(format!(
            "plain ESC on the same starts: {}",
            plain.map_or("-".into(), |p| format!("{p:.1} %"))
        )),
        Headline::new(
            "controller successes the ground truth denies",
            Some(claimed as f64),
            None,
            "0",
            Some(claimed == 0),
        ),
    ];
    let tables = json!({
        "4.1": t41.iter().map(|(c, v)| json!({"controller": c, "locks": v})).collect::<Vec<_>>(),
        "4.2": t42.iter().map(|(c, v)| json!({"controller": c, "locks": v})).collect::<Vec<_>>(),
        "4.4": t44,
    });
    (tables, text, headlines)
}

/// Fig. 4.4: the loss and the six estimated parameters over one trial.
pub fn plot_trace(path: &Path, spec: &TrialSpec, trace: &[es_insert::TraceRow]) -> Result<()> {
    let pts = |f: &dyn Fn(&es_insert::TraceRow) -> f64| -> Vec<(f64, f64)> {
        trace.iter().map(|r| (r.t_s, f(r))).collect()
    };
    let loss = Panel::new("loss L (4.3)", "t (s)", "L (mm)")
        .series(Series::line("L", pts(&|r| 1e3 * r.loss)));
    let names = ["X", "Y", "Z"];
    let mut trans = Panel::new("tip position (estimate)", "t (s)", "mm");
    for (i, n) in names.iter().enumerate() {
        trans = trans.series(Series::line(*n, pts(&|r| 1e3 * r.estimate[i])).colour(i));
    }
    let mut rot = Panel::new("tip orientation (estimate)", "t (s)", "deg");
    for (i, n) in ["alpha", "beta", "gamma"].iter().enumerate() {
        rot = rot.series(Series::line(*n, pts(&|r| r.estimate[3 + i].to_degrees())).colour(i));
    }
    let strain = Panel::new("strain (4.1)", "t (s)", "px")
        .series(Series::line("L_strain", pts(&|r| r.strain_px)));
    Figure::new(
        format!(
            "es-insert: {} table {}, start {:?} (Fig. 4.4)",
            spec.fixture.name(),
            spec.table,
            spec.start.map(|v| (v * 10.0).round() / 10.0)
        ),
        2,
    )
    .panel(loss)
    .panel(strain)
    .panel(trans)
    .panel(rot)
    .write_png(path, (1200, 800))
    .context("writing fig4_4.png")
}
