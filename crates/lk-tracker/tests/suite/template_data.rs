//! The per-template precomputation against an independent one: the RMS gradient from
//! `embodied_core`'s own gradient images, and the Gauss–Newton Hessian (through the
//! Cramér–Rao corner prediction `sigma sqrt(mean_c trace(J_c H^-1 J_c^T))`) summed here in
//! f64 from those gradients and the warp's Jacobian, for both gradient kinds, on the full
//! frame (every border) and on an interior rectangle.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::image::GrayImage;
use lk_tracker::synth;
use lk_tracker::{GradientKind, Rect, Rotation, Solver, SolverParams, Warp};
use nalgebra::{Matrix3, Vector3};

fn reference(
    img: &GrayImage,
    rect: Rect,
    kind: GradientKind,
    warp: &Rotation,
    sigma: f64,
) -> (f64, f64) {
    reference_rows(img, rect, 1, kind, warp, sigma)
}

/// [`reference`] over every `step`-th row of `rect` from its first.
fn reference_rows(
    img: &GrayImage,
    rect: Rect,
    step: usize,
    kind: GradientKind,
    warp: &Rotation,
    sigma: f64,
) -> (f64, f64) {
    let (gx, gy) = match kind {
        GradientKind::CentralDifferences => img.central_differences(),
        GradientKind::Sobel => img.sobel(),
    };
    let (mut g2, mut h, mut n) = (0.0, Matrix3::<f64>::zeros(), 0usize);
    for y in (rect.y..rect.y + rect.height).step_by(step) {
        for x in rect.x..rect.x + rect.width {
            let (a, b) = (
                f64::from(gx.get(x, y).unwrap()),
                f64::from(gy.get(x, y).unwrap()),
            );
            g2 += a * a + b * b;
            n += 1;
            let j = warp.d_warp_d_params_at_identity(x as f64, y as f64);
            let sd = Vector3::from_fn(|k, _| a * j[(0, k)] + b * j[(1, k)]);
            h += sd * sd.transpose();
        }
    }
    let hinv = h.try_inverse().unwrap();
    let mut tr = 0.0;
    for c in rect.corners() {
        let j = warp.d_warp_d_params_at_identity(c[0], c[1]);
        for row in 0..2 {
            let v = Vector3::from_fn(|k, _| j[(row, k)]);
            tr += (v.transpose() * hinv * v)[(0, 0)];
        }
    }
    ((g2 / n as f64).sqrt(), sigma * (tr / 4.0).sqrt())
}

#[test]
fn template_gradients_and_hessian_match_an_independent_computation() {
    let p = synth::rotation_problem(37).unwrap();
    let img = p.template();
    let id = Rotation::identity(&p.geometry);
    let sigma = 0.01;
    for kind in [GradientKind::CentralDifferences, GradientKind::Sobel] {
        for rect in [Rect::full(img), Rect::new(37, 11, 201, 97)] {
            let params = SolverParams {
                gradient: kind,
                ..SolverParams::default()
            };
            let s = Solver::<Rotation>::new(img, rect, p.geometry, params).unwrap();
            let info = s.template_info();
            let (g_rms, corner) = reference(img, rect, kind, &id, sigma);
            let predicted = s.predicted_corner_rms_px(sigma).unwrap();
            assert_eq!(info.num_pixels, rect.area());
            let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
            assert!(
                rel(info.gradient_rms, g_rms) < 1e-5,
                "{kind:?} {rect:?}: gradient RMS {} vs {g_rms}",
                info.gradient_rms
            );
            assert!(
                rel(predicted, corner) < 1e-4,
                "{kind:?} {rect:?}: predicted corner RMS {predicted} vs {corner}"
            );
        }
    }
}

/// `PixelSelection::Rows(step)`: every `step`-th row of the rectangle, whole rows; the
/// template's pixel count, gradient RMS and Hessian are those of exactly those rows.
#[test]
fn a_row_selection_takes_every_step_th_row() {
    use lk_tracker::PixelSelection;
    let p = synth::rotation_problem(37).unwrap();
    let img = p.template();
    let id = Rotation::identity(&p.geometry);
    let sigma = 0.01;
    let rect = Rect::new(37, 11, 201, 97);
    for step in [2, 3] {
        let params = SolverParams {
            selection: PixelSelection::Rows(step),
            ..SolverParams::default()
        };
        let s = Solver::<Rotation>::new(img, rect, p.geometry, params).unwrap();
        let info = s.template_info();
        assert_eq!(info.num_pixels, rect.height.div_ceil(step) * rect.width);
        let kind = SolverParams::default().gradient;
        let (g_rms, corner) = reference_rows(img, rect, step, kind, &id, sigma);
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        assert!(rel(info.gradient_rms, g_rms) < 1e-5, "step {step}");
        let predicted = s.predicted_corner_rms_px(sigma).unwrap();
        assert!(
            rel(predicted, corner) < 1e-4,
            "step {step}: {predicted} vs {corner}"
        );
        // Fewer rows, less information: the predicted corner error grows.
        let (_, all) = reference(img, rect, kind, &id, sigma);
        assert!(corner > 1.2 * all, "step {step}: {corner} vs {all}");
    }
}
