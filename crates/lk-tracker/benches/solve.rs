//! Criterion benchmarks of one warm-started solve per warp, at the sizes: affine
//! on a 100x100 patch subsampled to 4000 px, homography on a 320x240 frame with 10%
//! margins, rotation on the full 320x180 frame, translation on a 31x31 patch; the start is
//! about 0.5 px (corner displacement) from the truth. Also the per-template
//! precomputation (what a template reset costs).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use embodied_core::image::GrayImage;
use lk_tracker::synth::{self, Problem, corner_rms_px};
use lk_tracker::{
    Affine, Homography, RollingGeometry, RollingRotation, Rotation, RowTime, Solver, Translation,
    Warp,
};

/// Shift of the warm start from the truth (pixels).
const START_OFFSET_PX: f64 = 0.5;

fn bench_problem<W: Warp>(c: &mut Criterion, name: &str, p: &Problem<W>, truth: &W, start: &W) {
    let image: GrayImage = p.render(truth).unwrap();
    let mut solver =
        Solver::new(p.template(), p.rect, p.geometry.clone(), p.params.clone()).unwrap();
    let (w, info) = solver.solve(&image, start).unwrap();
    eprintln!(
        "{name}: {} px, start error {:.3} px, final error {:.4} px, {:?}, {} iterations, {} passes",
        solver.template_info().num_pixels,
        corner_rms_px(start, truth, &p.rect),
        corner_rms_px(&w, truth, &p.rect),
        info.status,
        info.iterations,
        info.passes
    );

    c.bench_function(&format!("solve/{name}"), |b| {
        b.iter(|| black_box(solver.solve(black_box(&image), black_box(start)).unwrap()))
    });
    c.bench_function(&format!("template/{name}"), |b| {
        b.iter(|| {
            solver
                .set_template(black_box(p.template()), p.rect)
                .unwrap()
        })
    });
}

fn affine(c: &mut Criterion) {
    let p = synth::affine_problem(21).unwrap();
    let truth = Affine::from_rows([[1.01, 0.015, 1.2], [-0.01, 0.995, -0.8]]).unwrap();
    let start = truth
        .compose(&Affine::from_params(&(), &[0.0, 0.0, 0.0, 0.0, 0.4, -0.3]).unwrap())
        .unwrap();
    bench_problem(c, "affine_100x100_4000px", &p, &truth, &start);
}

fn homography(c: &mut Criterion) {
    let p = synth::homography_problem(22).unwrap();
    let g = &p.geometry;
    let truth = Homography::from_params(g, &[1.5, -1.0, 0.5, 2.0, -1.0, 0.8, 0.7, -1.5]).unwrap();
    let d = START_OFFSET_PX;
    let mut q = truth.params();
    for (k, v) in q.iter_mut().enumerate() {
        *v += if k % 3 == 0 { d } else { -0.6 * d };
    }
    let start = Homography::from_params(g, &q).unwrap();
    bench_problem(c, "homography_320x240_margins10", &p, &truth, &start);
}

fn rotation(c: &mut Criterion) {
    let p = synth::rotation_problem(23).unwrap();
    let cam = p.geometry;
    let truth = Rotation::from_params(&cam, &[0.01, -0.015, 0.02]).unwrap();
    // 0.5 px at the principal point: an in-plane-axis rotation of 0.5 / f rad.
    let e = START_OFFSET_PX / cam.fx();
    let start = truth
        .compose(&Rotation::from_params(&cam, &[0.6 * e, 0.8 * e, 0.0]).unwrap())
        .unwrap();
    bench_problem(c, "rotation_320x180_full", &p, &truth, &start);
}

/// The rolling-shutter rotation warp on the rotation problem (rows read top to bottom);
/// the truth has no readout velocity (so the scene renders through its inverse), the
/// start 0.5 px and 0.002 rad per readout off.
fn rolling_rotation(c: &mut Criterion) {
    let r = synth::rotation_problem(23).unwrap();
    let geometry = RollingGeometry {
        camera: r.geometry,
        row_time: RowTime::rows(180).unwrap(),
    };
    let p = Problem {
        scene: r.scene.clone(),
        rect: r.rect,
        geometry: geometry.clone(),
        params: r.params.clone(),
        image_size: r.image_size,
    };
    let truth =
        RollingRotation::from_params(&geometry, &[0.01, -0.015, 0.02, 0.0, 0.0, 0.0]).unwrap();
    let e = START_OFFSET_PX / r.geometry.fx();
    let start = RollingRotation::from_params(
        &geometry,
        &[0.01 + 0.6 * e, -0.015 + 0.8 * e, 0.02, 0.002, -0.001, 0.0],
    )
    .unwrap();
    bench_problem(c, "rolling_rotation_320x180_full", &p, &truth, &start);
}

fn translation(c: &mut Criterion) {
    let p = synth::translation_problem(24).unwrap();
    let truth = Translation::new(2.3, -1.6).unwrap();
    let start = Translation::new(2.3 + 0.3, -1.6 - 0.4).unwrap();
    bench_problem(c, "translation_31x31", &p, &truth, &start);
}

criterion_group!(
    benches,
    affine,
    homography,
    rotation,
    rolling_rotation,
    translation
);
criterion_main!(benches);
