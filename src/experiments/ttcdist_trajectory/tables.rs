//! The table of a synthetic run beside Table 2.1, and its headline rows.

use super::results::SyntheticResults;
use super::{
    DISSERTATION_FPS, DISSERTATION_MEAN_ATE_PHI_CM, DISSERTATION_MEAN_ATE_TAU_CM, GOAL_ATE_PHI_CM,
    GOAL_ATE_TAU_CM, GOAL_FPS,
};
use crate::experiments::Headline;
use crate::report::Table;

/// `"1.3 -> 1.4"` (before -> after the run), or `"unknown"`.
fn fmt_load(load: &[Option<f64>; 2]) -> String {
    match load {
        [Some(a), Some(b)] => format!("{a:.1} -> {b:.1}"),
        _ => "unknown".to_string(),
    }
}
/// The table of a synthetic run, ours beside Table 2.1.
pub fn table(results: &SyntheticResults) -> String {
    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
    let mut t = Table::new([
        "seq",
        "duration (s)",
        "length (m)",
        "Phi ATE (cm)",
        "diss. Phi",
        "tau ATE (cm)",
        "diss. tau",
        "Phi Sim3 / scale",
        "tau Sim3 / scale",
    ]);
    for s in &results.sequences {
        let sim = |name: &str| {
            s.runs
                .iter()
                .find(|r| r.constraint == name)
                .and_then(|r| r.ate.as_ref())
                .map_or("-".to_string(), |a| {
                    format!("{:.2} / {:.3}", a.ate_sim3_cm, a.sim3_scale)
                })
        };
        t.row([
            s.name.clone(),
            format!("{:.2}", s.duration_s),
            format!("{:.2}", s.length_m),
            f(s.ate_phi_cm),
            f(s.dissertation_ate_phi_cm),
            f(s.ate_tau_cm),
            f(s.dissertation_ate_tau_cm),
            sim("phi"),
            sim("tau"),
        ]);
    }
    let n_phi = results
        .sequences
        .iter()
        .filter(|s| s.ate_phi_cm.is_some())
        .count();
    let n_tau = results
        .sequences
        .iter()
        .filter(|s| s.ate_tau_cm.is_some())
        .count();
    t.row([
        format!("mean ({n_phi}/{n_tau} of {})", results.sequences.len()),
        String::new(),
        String::new(),
        f(results.mean_ate_phi_cm),
        format!("{DISSERTATION_MEAN_ATE_PHI_CM:.2}"),
        f(results.mean_ate_tau_cm),
        format!("{DISSERTATION_MEAN_ATE_TAU_CM:.2}"),
    ]);
    let mut text = t.render();
    text.push_str(&format!(
        "\nspeed (pipeline incl. tracking, one thread, {} build): {:.0} frames/s = {:.1}x real time \
         (dissertation: {DISSERTATION_FPS:.0} frames/s = 6.5x; goal >= {GOAL_FPS:.0})\n",
        results.profile, results.fps, results.x_real_time
    ));
    if let Some(c) = results.fps_cpu {
        text.push_str(&format!(
            "  by thread CPU time: {c:.0} frames/s = {:.1}x real time (1-min load average {} on {})\n",
            c / 90.0,
            fmt_load(&results.load_average),
            results.machine
        ));
    }
    text.push_str("\ndepth of the patch centre vs truth (median ratio, RMS relative error), frames observed / dead-reckoned / waiting, unusable tracks:\n");
    for s in &results.sequences {
        for r in &s.runs {
            let (ratio, rel) = r.depth.as_ref().map_or((f64::NAN, f64::NAN), |d| {
                (d.median_ratio, d.rms_relative_error)
            });
            text.push_str(&format!(
                "  {} {}: ratio {ratio:.3}, rel. error {:.1} %, modes {:?}, unusable tracks {}\n",
                s.name,
                r.constraint,
                100.0 * rel,
                r.modes,
                r.unusable_tracks
            ));
        }
    }
    let deg = |v: Option<f64>| v.map_or("n/o".to_string(), |v| format!("{:.3}", v.to_degrees()));
    let mps2 = |v: Option<f64>| v.map_or("n/o".to_string(), |v| format!("{v:.3}"));
    for s in &results.sequences {
        for r in &s.runs {
            if let Some(b) = &r.imu_bias {
                text.push_str(&format!(
                    "  {} {} biases: gyro (deg/s) est [{}, {}, {}] true [{:.3}, {:.3}, {:.3}]; accel (m/s^2) est [{}, {}, {}] true [{:.3}, {:.3}, {:.3}]; max rel. error gyro {}, accel {}\n",
                    s.name,
                    r.constraint,
                    deg(b.gyro_rps[0]),
                    deg(b.gyro_rps[1]),
                    deg(b.gyro_rps[2]),
                    b.true_gyro_rps[0].to_degrees(),
                    b.true_gyro_rps[1].to_degrees(),
                    b.true_gyro_rps[2].to_degrees(),
                    mps2(b.accel_mps2[0]),
                    mps2(b.accel_mps2[1]),
                    mps2(b.accel_mps2[2]),
                    b.true_accel_mps2[0],
                    b.true_accel_mps2[1],
                    b.true_accel_mps2[2],
                    b.gyro_max_rel_error.map_or("-".into(), |v| format!("{:.0} %", 100.0 * v)),
                    b.accel_max_rel_error.map_or("-".into(), |v| format!("{:.0} %", 100.0 * v)),
                ));
            }
        }
    }
    for s in &results.sequences {
        for r in &s.runs {
            if r.failed_frames > 0 {
                text.push_str(&format!(
                    "{} {}: coverage {:.0} %, {} failed frames{}\n",
                    s.name,
                    r.constraint,
                    100.0 * r.coverage,
                    r.failed_frames,
                    r.first_error
                        .as_ref()
                        .map_or(String::new(), |e| format!(", first error: {e}"))
                ));
            }
        }
    }
    text
}

/// The headline rows of a synthetic run.
pub fn headlines(results: &SyntheticResults) -> Vec<Headline> {
    let note = if results.quick {
        "quick settings (2 sequences of 4 s)"
    } else {
        "10 synthetic sequences shaped like Table 2.1"
    };
    let met =
        |v: Option<f64>, missing: &[String], goal: f64| v.map(|v| v <= goal && missing.is_empty());
    let note_for = |missing: &[String]| {
        if missing.is_empty() {
            note.to_string()
        } else {
            format!(
                "{note}; the pipeline failed on {} (not in the mean)",
                missing.join(", ")
            )
        }
    };
    vec![
        Headline::new(
            "mean ATE, Phi-constraint (cm)",
            results.mean_ate_phi_cm,
            Some(DISSERTATION_MEAN_ATE_PHI_CM),
            format!("<= {GOAL_ATE_PHI_CM}"),
            met(
                results.mean_ate_phi_cm,
                &results.missing_phi,
                GOAL_ATE_PHI_CM,
            ),
        )
        .note(note_for(&results.missing_phi)),
        Headline::new(
            "mean ATE, tau-constraint (cm)",
            results.mean_ate_tau_cm,
            Some(DISSERTATION_MEAN_ATE_TAU_CM),
            format!("<= {GOAL_ATE_TAU_CM}"),
            met(
                results.mean_ate_tau_cm,
                &results.missing_tau,
                GOAL_ATE_TAU_CM,
            ),
        )
        .note(note_for(&results.missing_tau)),
        Headline::new(
            "pipeline speed (frames/s, one thread)",
            Some(results.fps),
            Some(DISSERTATION_FPS),
            format!(">= {GOAL_FPS}"),
            Some(results.fps >= GOAL_FPS),
        )
        .note(format!(
            "{} build, wall clock; {} by thread CPU time; load {}",
            results.profile,
            results
                .fps_cpu
                .map_or("unavailable".to_string(), |c| format!("{c:.0} frames/s")),
            fmt_load(&results.load_average),
        )),
    ]
}
