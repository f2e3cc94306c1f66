//! The figure of a sequence, like Fig. 2.1.

use std::path::Path;

use anyhow::Result;
use nalgebra::Vector3;

use super::results::RunSummary;
use crate::plot::{Figure, Panel, Series};

/// A figure like Fig. 2.1: top view of the ground truth and the aligned estimates, and
/// the l2 error of each constraint over time.
pub fn plot_sequence(
    path: &Path,
    name: &str,
    truth: &[Vector3<f64>],
    runs: &[RunSummary],
) -> Result<()> {
    // The ground truth over the span the estimates cover (the first run's pairs).
    let shown: Vec<(f64, f64)> = runs.iter().find_map(|r| r.ate.as_ref()).map_or_else(
        || truth.iter().map(|p| (p.x, p.y)).collect(),
        |a| a.reference.iter().map(|p| (p.x, p.y)).collect(),
    );
    let mut top = Panel::new(
        "top view (world x-y; estimates aligned in SE(3))",
        "x (m)",
        "y (m)",
    )
    .equal_aspect()
    .series(Series::line("ground truth", shown).colour(7));
    let mut err = Panel::new("instantaneous error", "t (s)", "l2 error (cm)");
    for (k, run) in runs.iter().enumerate() {
        let Some(a) = &run.ate else { continue };
        let label = format!("{}-constraint (ATE {:.2} cm)", run.constraint, a.ate_cm);
        top = top.series(
            Series::line(
                label.clone(),
                a.aligned.iter().map(|p| (p.x, p.y)).collect(),
            )
            .colour(k),
        );
        err = err.series(
            Series::line(
                label,
                a.errors_m.iter().map(|&(t, e)| (t, 100.0 * e)).collect(),
            )
            .colour(k),
        );
    }
    let mut depth = Panel::new("depth of the patch centre", "t (s)", "depth (m)");
    if let Some(d) = runs.iter().find_map(|r| r.depth.as_ref()) {
        depth = depth.series(
            Series::line("truth", d.series.iter().map(|&(t, _, z)| (t, z)).collect()).colour(7),
        );
    }
    for (k, run) in runs.iter().enumerate() {
        if let Some(d) = &run.depth {
            depth = depth.series(
                Series::line(
                    format!("{}-constraint", run.constraint),
                    d.series.iter().map(|&(t, e, _)| (t, e)).collect(),
                )
                .colour(k),
            );
        }
    }
    Figure::new(format!("{name}: trajectory and error (cf. Fig. 2.1)"), 1)
        .panel(top)
        .panel(err)
        .panel(depth)
        .write_png(path, (900, 1500))
}
