//! Anderson acceleration of the Gauss–Newton steps (`SolverParams::accelerate`): on an
//! image whose gradients differ from the template's (the image blurred, as motion blur
//! does to a shaking camera's frames) the plain inverse-compositional steps are too short
//! and converge linearly. The accelerated solve must reach the same fixed point, in fewer
//! passes, and no accepted step may raise the loss.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::image::GrayImage;
use lk_tracker::synth::{self, Problem};
use lk_tracker::{Affine, Info, Rotation, Solver, SolverParams, Status, StepRecord, Warp};

/// Solves `image` from `start` with `accelerate` on or off (tolerance 1e-3 px); returns
/// the estimate, the solve's info and its accepted steps.
fn solve<W: Warp>(
    p: &Problem<W>,
    image: &GrayImage,
    start: &W,
    accelerate: bool,
) -> (W, Info, Vec<StepRecord>) {
    let params = SolverParams {
        accelerate,
        step_tol_px: 1e-3,
        max_iterations: 100,
        ..p.params.clone()
    };
    let mut s = Solver::new(p.template(), p.rect, p.geometry.clone(), params).unwrap();
    let (w, info) = s.solve(image, start).unwrap();
    (w, info, s.step_history().to_vec())
}

/// Checks one blurred problem: both solves converge, to the same estimate (within a few
/// tolerances) and to the truth (within the blur's bias); the accelerated one in at most
/// 3/4 of the plain one's Gauss–Newton iterations and in fewer passes (the passes also
/// count line-search trials: an extrapolated step the loss rejects costs one); the loss
/// never rises.
fn check<W: Warp>(p: &Problem<W>, truth: &W, blur_sigma: f64) {
    let sharp = p.render(truth).unwrap();
    let image = synth::gaussian_blur(&sharp, blur_sigma).unwrap();
    let start = W::identity(&p.geometry);
    let (plain, info_plain, _) = solve(p, &image, &start, false);
    let (fast, info_fast, steps) = solve(p, &image, &start, true);
    eprintln!(
        "{}: blur {blur_sigma}: plain {} passes ({} iterations), accelerated {} passes ({} \
         iterations); estimates {:.2e} px apart, {:.3} px from the truth",
        W::NAME,
        info_plain.passes,
        info_plain.iterations,
        info_fast.passes,
        info_fast.iterations,
        synth::corner_rms_px(&plain, &fast, &p.rect),
        synth::corner_rms_px(&fast, truth, &p.rect),
    );
    assert_eq!(info_plain.status, Status::Converged);
    assert_eq!(info_fast.status, Status::Converged);
    // Stopped within the tolerance of the same fixed point: a few tolerances apart
    // (each stops when its next step is below 1e-3 px; linear convergence leaves up to
    // rho / (1 - rho) steps behind).
    let apart = synth::corner_rms_px(&plain, &fast, &p.rect);
    assert!(apart < 0.02, "estimates {apart} px apart");
    let err = synth::corner_rms_px(&fast, truth, &p.rect);
    assert!(err < 0.1, "{err} px from the truth");
    assert!(
        4 * info_fast.iterations <= 3 * info_plain.iterations,
        "accelerated {} iterations, plain {}",
        info_fast.iterations,
        info_plain.iterations
    );
    assert!(
        info_fast.passes < info_plain.passes,
        "accelerated {} passes, plain {}",
        info_fast.passes,
        info_plain.passes
    );
    // The line search's test, on the pixels valid before and after each step.
    for st in &steps {
        assert!(
            st.common_loss_after <= st.common_loss_before,
            "an accepted step raised the loss: {st:?}"
        );
    }
}

#[test]
fn accelerated_rotation_solve_reaches_the_same_estimate_in_fewer_passes() {
    let p = synth::rotation_problem(21).unwrap();
    let truth = Rotation::from_params(&p.geometry, &[0.012, -0.018, 0.01]).unwrap();
    check(&p, &truth, 1.5);
}

#[test]
fn accelerated_affine_solve_reaches_the_same_estimate_in_fewer_passes() {
    let p = synth::affine_problem(22).unwrap();
    let truth = Affine::from_rows([[1.02, 0.01, 1.6], [-0.015, 0.99, -0.9]]).unwrap();
    check(&p, &truth, 1.5);
}

#[test]
fn acceleration_changes_nothing_when_the_first_step_is_exact() {
    // Unblurred, small motion: Gauss–Newton converges in a step or two and there is
    // nothing to extrapolate; the two solves agree.
    let p = synth::rotation_problem(23).unwrap();
    let truth = Rotation::from_params(&p.geometry, &[0.002, -0.001, 0.0015]).unwrap();
    let image = p.render(&truth).unwrap();
    let start = Rotation::identity(&p.geometry);
    let (plain, info_plain, _) = solve(&p, &image, &start, false);
    let (fast, info_fast, _) = solve(&p, &image, &start, true);
    assert_eq!(info_fast.status, Status::Converged);
    assert!(info_fast.passes <= info_plain.passes + 1);
    assert!(synth::corner_rms_px(&plain, &fast, &p.rect) < 5e-3);
    assert!(synth::corner_rms_px(&fast, &truth, &p.rect) < 0.02);
}
