//! The line search without small-step halvings (`SolverParams::halve_small_steps =
//! false`): a rejected step of at most `stall_step_px` ends the solve as converged
//! instead of being halved. At an image's noise floor (noise and blur, as in a shaking
//! camera's frames) that saves the passes the halvings cost and leaves the estimate where
//! it was; steps above `stall_step_px` are still halved. The same for the plain step
//! after a rejected extrapolation (`SolverParams::retry_rejected_extrapolation = false`).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::image::GrayImage;
use lk_tracker::synth::{self, Problem};
use lk_tracker::{Info, Rotation, Solver, SolverParams, Status, Warp};

/// Solves `image` from the identity with the given line-search settings and a tolerance
/// far below the noise floor (so the solve ends in the line search, not the tolerance).
fn solve(
    p: &Problem<Rotation>,
    image: &GrayImage,
    halve_small_steps: bool,
    stall_step_px: f64,
) -> (Rotation, Info) {
    let params = SolverParams {
        halve_small_steps,
        stall_step_px,
        step_tol_px: 1e-6,
        max_iterations: 100,
        ..p.params.clone()
    };
    let mut s = Solver::new(p.template(), p.rect, p.geometry, params).unwrap();
    let start = Rotation::identity(&p.geometry);
    s.solve(image, &start).unwrap()
}

/// A noisy, blurred view of the rotation problem's scene.
fn noisy_view(p: &Problem<Rotation>, seed: u64) -> (Rotation, GrayImage) {
    let truth = Rotation::from_params(&p.geometry, &[0.011, -0.016, 0.012]).unwrap();
    let mut image = synth::gaussian_blur(&p.render(&truth).unwrap(), 0.8).unwrap();
    synth::add_gaussian_noise(&mut image, 0.03, seed).unwrap();
    (truth, image)
}

/// One noisy view (`seed`) solved with and without small-step halvings at
/// `stall_step_px`: the truth, then `(estimate, info)` with and without.
fn solve_both(
    p: &Problem<Rotation>,
    seed: u64,
    stall_step_px: f64,
) -> (Rotation, (Rotation, Info), (Rotation, Info)) {
    let (truth, image) = noisy_view(p, seed);
    let with = solve(p, &image, true, stall_step_px);
    let without = solve(p, &image, false, stall_step_px);
    (truth, with, without)
}

#[test]
fn small_rejected_steps_end_the_solve_without_halvings() {
    let p = synth::rotation_problem(31).unwrap();
    let mut halved = 0;
    for seed in 0..4 {
        let (truth, (w_halve, info_halve), (w_skip, info_skip)) = solve_both(&p, seed, 1.0);
        eprintln!(
            "seed {seed}: with halvings {} passes ({} halvings, {:?}), without {} passes \
             ({:?}); estimates {:.1e} px apart, {:.4} px from the truth",
            info_halve.passes,
            info_halve.halvings,
            info_halve.status,
            info_skip.passes,
            info_skip.status,
            synth::corner_rms_px(&w_halve, &w_skip, &p.rect),
            synth::corner_rms_px(&w_skip, &truth, &p.rect),
        );
        halved += info_halve.halvings;
        assert_eq!(info_skip.status, Status::Converged);
        assert_eq!(info_skip.halvings, 0);
        assert!(info_skip.passes <= info_halve.passes);
        // Both at the noise floor: what the halvings add is below the noise's effect.
        let apart = synth::corner_rms_px(&w_halve, &w_skip, &p.rect);
        assert!(apart < 0.01, "estimates {apart} px apart");
        let err = synth::corner_rms_px(&w_skip, &truth, &p.rect);
        assert!(err < 0.05, "{err} px from the truth");
    }
    // The set-up must reach the noise floor: the halving solves did halve.
    assert!(
        halved > 0,
        "no solve halved a step: the test does not test anything"
    );
}

#[test]
fn steps_above_the_stall_size_are_still_halved() {
    // With `stall_step_px` 0 no step counts as small: the option must change nothing.
    let p = synth::rotation_problem(31).unwrap();
    let mut halved = 0;
    for seed in 0..4 {
        let (_, (w_halve, info_halve), (w_skip, info_skip)) = solve_both(&p, seed, 0.0);
        halved += info_halve.halvings;
        assert_eq!(info_skip.halvings, info_halve.halvings);
        assert_eq!(info_skip.passes, info_halve.passes);
        assert_eq!(info_skip.status, info_halve.status);
        assert_eq!(w_skip.params(), w_halve.params());
    }
    assert!(
        halved > 0,
        "no solve halved a step: the test does not test anything"
    );
}

/// Solves `image` from the identity with Anderson acceleration, no small-step halvings,
/// and with or without the plain step after a rejected extrapolation.
fn solve_accelerated(
    p: &Problem<Rotation>,
    image: &GrayImage,
    retry_rejected_extrapolation: bool,
    stall_step_px: f64,
) -> (Rotation, Info) {
    let params = SolverParams {
        accelerate: true,
        halve_small_steps: false,
        retry_rejected_extrapolation,
        stall_step_px,
        step_tol_px: 1e-6,
        max_iterations: 100,
        ..p.params.clone()
    };
    let mut s = Solver::new(p.template(), p.rect, p.geometry, params).unwrap();
    let start = Rotation::identity(&p.geometry);
    s.solve(image, &start).unwrap()
}

#[test]
fn a_rejected_extrapolation_of_a_small_step_ends_the_solve() {
    let p = synth::rotation_problem(31).unwrap();
    let mut shortened = 0;
    for seed in 0..6 {
        let (truth, image) = noisy_view(&p, seed);
        let (w_retry, info_retry) = solve_accelerated(&p, &image, true, 1.0);
        let (w_stop, info_stop) = solve_accelerated(&p, &image, false, 1.0);
        eprintln!(
            "seed {seed}: retrying {} passes ({:?}), stopping {} passes ({:?}); estimates \
             {:.1e} px apart, {:.4} px from the truth",
            info_retry.passes,
            info_retry.status,
            info_stop.passes,
            info_stop.status,
            synth::corner_rms_px(&w_retry, &w_stop, &p.rect),
            synth::corner_rms_px(&w_stop, &truth, &p.rect),
        );
        assert_eq!(info_stop.status, Status::Converged);
        assert!(info_stop.passes <= info_retry.passes);
        shortened += usize::from(info_stop.passes < info_retry.passes);
        // Both at the noise floor: what the retried steps add is below the noise's effect.
        let apart = synth::corner_rms_px(&w_retry, &w_stop, &p.rect);
        assert!(apart < 0.02, "estimates {apart} px apart");
        let err = synth::corner_rms_px(&w_stop, &truth, &p.rect);
        assert!(err < 0.05, "{err} px from the truth");
    }
    // The set-up must reach the noise floor: some extrapolation was rejected.
    assert!(
        shortened > 0,
        "no solve was shortened: the test does not test anything"
    );
}

#[test]
fn larger_steps_are_tried_after_a_rejected_extrapolation() {
    // With `stall_step_px` 0 no step counts as small: the option must change nothing
    // (the test above shows that on these views it does change solves at 1 px).
    let p = synth::rotation_problem(31).unwrap();
    for seed in 0..6 {
        let (_, image) = noisy_view(&p, seed);
        let (w_retry, info_retry) = solve_accelerated(&p, &image, true, 0.0);
        let (w_stop, info_stop) = solve_accelerated(&p, &image, false, 0.0);
        assert_eq!(info_stop.passes, info_retry.passes);
        assert_eq!(info_stop.halvings, info_retry.halvings);
        assert_eq!(info_stop.status, info_retry.status);
        assert_eq!(w_stop.params(), w_retry.params());
    }
}
