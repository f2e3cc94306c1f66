//! Profiling loop (temporary).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]
use lk_tracker::*;
fn main() {
    let which = std::env::args().nth(1).unwrap_or("affine".into());
    let n: usize = std::env::args().nth(2).and_then(|v| v.parse().ok()).unwrap_or(2000);
    match which.as_str() {
        "affine" => {
            let p = synth::affine_problem(21).unwrap();
            let truth = Affine::from_rows([[1.01, 0.015, 1.2], [-0.01, 0.995, -0.8]]).unwrap();
            let start = truth.compose(&Affine::from_params(&(), &[0.0, 0.0, 0.0, 0.0, 0.4, -0.3]).unwrap()).unwrap();
            let img = p.render(&truth).unwrap();
            let mut s = Solver::new(p.template(), p.rect, (), p.params.clone()).unwrap();
            let t0 = std::time::Instant::now();
            let mut passes = 0;
            for _ in 0..n { passes += s.solve(&img, &start).unwrap().1.passes; }
            let dt = t0.elapsed().as_secs_f64();
            println!("{:.1} us/solve, {:.2} passes/solve, {:.2} ns/px-pass", dt / n as f64 * 1e6, passes as f64 / n as f64, dt / (passes as f64 * 4000.0) * 1e9);
        }
        _ => {
            let p = synth::homography_problem(22).unwrap();
            let g = &p.geometry;
            let truth = Homography::from_params(g, &[1.5, -1.0, 0.5, 2.0, -1.0, 0.8, 0.7, -1.5]).unwrap();
            let mut q = truth.params(); for (k, v) in q.iter_mut().enumerate() { *v += if k % 3 == 0 { 0.5 } else { -0.3 }; }
            let start = Homography::from_params(g, &q).unwrap();
            let img = p.render(&truth).unwrap();
            let mut s = Solver::new(p.template(), p.rect, g.clone(), p.params.clone()).unwrap();
            let t0 = std::time::Instant::now();
            let mut passes = 0;
            for _ in 0..n { passes += s.solve(&img, &start).unwrap().1.passes; }
            let dt = t0.elapsed().as_secs_f64();
            println!("{:.1} us/solve, {:.2} passes/solve, {:.2} ns/px-pass", dt / n as f64 * 1e6, passes as f64 / n as f64, dt / (passes as f64 * 49152.0) * 1e9);
        }
    }
}
