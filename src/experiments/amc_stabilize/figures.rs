//! The plots: Fig. 5.4 of a benchmark sequence, and the metrics of a real input.

use std::path::Path;

use amc_stabilize::metrics::FrameMetrics;
use anyhow::Result;
use nalgebra::Vector3;

use super::results::Stream;
use crate::plot::{Figure, Panel, Series};

/// Per-frame series kept for the Fig. 5.4 plot.
#[derive(Debug, Default, Clone)]
pub(super) struct PlotData {
    pub(super) t: Vec<f64>,
    pub(super) m: [Vec<FrameMetrics>; 3],
    pub(super) w_true: Vec<f64>,
    pub(super) err_deg: Vec<f64>,
    pub(super) est_rotvec_deg: Vec<Vector3<f64>>,
    pub(super) view_rotvec_deg: Vec<Vector3<f64>>,
    pub(super) sacc_view_rotvec_deg: Vec<Vector3<f64>>,
    pub(super) true_rotvec_deg: Vec<Vector3<f64>>,
}

/// One line of a plot: the finite values of `v` over `t`.
fn series(name: &str, t: &[f64], v: impl Iterator<Item = Option<f64>>) -> Series {
    Series::line(
        name,
        t.iter()
            .zip(v)
            .filter_map(|(&t, v)| v.filter(|v| v.is_finite()).map(|v| (t, v)))
            .collect(),
    )
}

/// Frames plotted at most: plotters draws thick polylines with many steep segments (the
/// saccade spikes) with stray strokes, so long sequences are plotted over their start.
const PLOT_MAX_FRAMES: usize = 360;

/// Writes the Fig. 5.4 plot of one sequence (its first [`PLOT_MAX_FRAMES`] frames).
pub(super) fn plot_fig54(full: &PlotData, name: &str, path: &Path) -> Result<()> {
    let n = full.t.len().min(PLOT_MAX_FRAMES);
    let cut = |v: &[Vector3<f64>]| v[..n.min(v.len())].to_vec();
    let pd = &PlotData {
        t: full.t[..n].to_vec(),
        m: [0, 1, 2].map(|k| full.m[k][..n.min(full.m[k].len())].to_vec()),
        w_true: full.w_true[..n.min(full.w_true.len())].to_vec(),
        err_deg: full.err_deg[..n.min(full.err_deg.len())].to_vec(),
        est_rotvec_deg: cut(&full.est_rotvec_deg),
        view_rotvec_deg: cut(&full.view_rotvec_deg),
        sacc_view_rotvec_deg: cut(&full.sacc_view_rotvec_deg),
        true_rotvec_deg: cut(&full.true_rotvec_deg),
    };
    let span = if n < full.t.len() {
        format!(", first {n} frames")
    } else {
        String::new()
    };
    let t = &pd.t;
    let per_mode = |f: fn(&FrameMetrics) -> Option<f64>, title: &str, y: &str| {
        let mut p = Panel::new(title, "t (s)", y);
        for (k, mode) in Stream::BENCHMARK.into_iter().enumerate() {
            p = p.series(series(mode.name(), t, pd.m[k].iter().map(f)).colour(k));
        }
        p
    };
    let w = Panel::new("angular velocity", "t (s)", "deg/s")
        .series(series("truth", t, pd.w_true.iter().map(|&v| Some(v))).colour(0))
        .series(
            series(
                "estimate",
                t,
                pd.m[1].iter().map(|m| m.angular_velocity_dps),
            )
            .colour(3),
        )
        .series(
            series(
                "view stab",
                t,
                pd.m[1].iter().map(|m| m.view_angular_velocity_dps),
            )
            .colour(1),
        )
        .series(
            series(
                "view sacc",
                t,
                pd.m[2].iter().map(|m| m.view_angular_velocity_dps),
            )
            .colour(2),
        );
    let axis = 0;
    let o = Panel::new("orientation (rotation vector x)", "t (s)", "deg")
        .series(series("truth", t, pd.true_rotvec_deg.iter().map(|v| Some(v[axis]))).colour(0))
        .series(
            series(
                "estimate",
                t,
                pd.est_rotvec_deg.iter().map(|v| Some(v[axis])),
            )
            .colour(3),
        )
        .series(
            series(
                "view stab",
                t,
                pd.view_rotvec_deg.iter().map(|v| Some(v[axis])),
            )
            .colour(1),
        )
        .series(
            series(
                "view sacc",
                t,
                pd.sacc_view_rotvec_deg.iter().map(|v| Some(v[axis])),
            )
            .colour(2),
        );
    let e = Panel::new("orientation error", "t (s)", "deg").series(
        series(
            "|log(R_est^T R_true)|",
            t,
            pd.err_deg.iter().map(|&v| Some(v)),
        )
        .colour(3),
    );
    Figure::new(format!("Per-frame metrics, {name}{span} (cf. Fig. 5.4)"), 2)
        .panel(per_mode(|m| m.normal_flow_rms_px, "normal flow RMS", "px"))
        .panel(per_mode(|m| m.rms_difference, "RMS change dI", "[0, 1]"))
        .panel(per_mode(|m| m.sharpness, "sharpness", "RMS gradient"))
        .panel(
            per_mode(|m| Some(100.0 * m.valid_fraction), "valid pixels", "%").y_limits(0.0, 100.0),
        )
        .panel(w)
        .panel(o)
        .panel(e)
        .write_png(path, (1400, 1500))
}

/// Writes the metrics plot of a real input (`metrics.png`): the reference `none` against
/// the output stream `out`, and the estimated and view angular velocities.
pub(super) fn plot_input_metrics(
    plot: &PlotData,
    out: Stream,
    title: &str,
    path: &Path,
) -> Result<()> {
    let t = &plot.t;
    let per = |f: fn(&FrameMetrics) -> Option<f64>, title: &str, y: &str| {
        Panel::new(title, "t (s)", y)
            .series(series(Stream::Reference.name(), t, plot.m[0].iter().map(f)).colour(0))
            .series(series(out.name(), t, plot.m[1].iter().map(f)).colour(1))
    };
    Figure::new(format!("amc-stabilize: {title}"), 2)
        .panel(per(|m| m.normal_flow_rms_px, "normal flow RMS", "px"))
        .panel(per(|m| m.rms_difference, "RMS change dI", "[0, 1]"))
        .panel(per(|m| m.sharpness, "sharpness", "RMS gradient"))
        .panel(per(|m| Some(100.0 * m.valid_fraction), "valid pixels", "%").y_limits(0.0, 100.0))
        .panel(
            Panel::new("angular velocity", "t (s)", "deg/s")
                .series(
                    series(
                        "estimate",
                        t,
                        plot.m[1].iter().map(|m| m.angular_velocity_dps),
                    )
                    .colour(3),
                )
                .series(
                    series(
                        "view",
                        t,
                        plot.m[1].iter().map(|m| m.view_angular_velocity_dps),
                    )
                    .colour(1),
                ),
        )
        .write_png(path, (1400, 1100))
}
