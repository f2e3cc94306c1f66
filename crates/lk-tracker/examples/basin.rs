//! Measures the basin of convergence of every warp, with and without a 3-level pyramid,
//! and prints the largest magnitude recovered 95% of the time (`lk-bench --basin` calls
//! the same `lk_tracker::basin::measure`).
//!
//! `cargo run --release -p lk-tracker --example basin [trials]`
#![allow(clippy::unwrap_used, clippy::expect_used)]

use lk_tracker::basin::{BasinConfig, WarpKind, measure};

fn main() {
    let trials: usize = std::env::args()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(40);
    for kind in [
        WarpKind::Translation,
        WarpKind::Affine,
        WarpKind::Homography,
        WarpKind::Rotation,
    ] {
        for &pert in kind.perturbations() {
            for levels in [1, 3] {
                let config = BasinConfig {
                    magnitudes: pert.default_magnitudes(),
                    trials,
                    seed: 1,
                    pyramid_levels: levels,
                    ..BasinConfig::default()
                };
                let curve = measure(kind, pert, &config).unwrap();
                let rates: Vec<String> = curve
                    .points
                    .iter()
                    .map(|p| format!("{:.3}:{:.0}%", p.magnitude, 100.0 * p.success_rate))
                    .collect();
                println!(
                    "{:11} {:18} levels {levels}: reach_95 = {:>8} {}  [{}]",
                    curve.warp,
                    pert.name(),
                    curve
                        .reach_95
                        .map_or("none".to_string(), |r| format!("{r:.3}")),
                    curve.unit,
                    rates.join(" ")
                );
            }
        }
    }
}
