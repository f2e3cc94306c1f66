//! The line search without small-step halvings (`SolverParams::small_step =
//! SmallStepPolicy::Stop`): a rejected step of at most `stall_step_px` ends the solve as converged
//! instead of being halved. At an image's noise floor (noise and blur, as in a shaking
//! camera's frames) that saves the passes the halvings cost and leaves the estimate where
//! it was; steps above `stall_step_px` are still halved. The same for the plain step
//! after a rejected extrapolation (`SolverParams::rejected_extrapolation = RejectedExtrapolation::Stop`).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::image::GrayImage;
use lk_tracker::synth::{self, Problem};
use lk_tracker::{
    Info, RejectedExtrapolation, Rotation, SmallStepPolicy, Solver, SolverParams, Status, Warp,
};

/// Solves `image` from the identity with the problem's parameters as `set` changes
/// them, at a tolerance far below the noise floor (so the solve ends in the line search,
/// not the tolerance).
fn solve(
    p: &Problem<Rotation>,
    image: &GrayImage,
    set: impl FnOnce(&mut SolverParams),
) -> (Rotation, Info) {
    let mut params = SolverParams {
        step_tol_px: 1e-6,
        max_iterations: 100,
        ..p.params.clone()
    };
    set(&mut params);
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
    let halvings = |halve_small_steps| {
        move |s: &mut SolverParams| {
            s.small_step = if halve_small_steps {
                SmallStepPolicy::Halve
            } else {
                SmallStepPolicy::Stop
            };
            s.stall_step_px = stall_step_px;
        }
    };
    let with = solve(p, &image, halvings(true));
    let without = solve(p, &image, halvings(false));
    (truth, with, without)
}

/// The checks of a solve that stops at the noise floor (`stopped`) against the one that
/// goes on (`full`) on the same view: converged, in no more passes, at the same estimate
/// (within `max_apart` px) and within 0.05 px of the truth.
fn assert_stops_at_the_noise_floor(
    p: &Problem<Rotation>,
    truth: &Rotation,
    (w_full, info_full): &(Rotation, Info),
    (w_stop, info_stop): &(Rotation, Info),
    max_apart: f64,
) {
    let apart = synth::corner_rms_px(w_full, w_stop, &p.rect);
    let err = synth::corner_rms_px(w_stop, truth, &p.rect);
    eprintln!(
        "going on: {} passes ({} halvings, {:?}); stopping: {} passes ({:?}); estimates \
         {apart:.1e} px apart, {err:.4} px from the truth",
        info_full.passes, info_full.halvings, info_full.status, info_stop.passes, info_stop.status,
    );
    assert_eq!(info_stop.status, Status::Converged);
    assert!(info_stop.passes <= info_full.passes);
    // Both at the noise floor: what the further trials add is below the noise's effect.
    assert!(apart < max_apart, "estimates {apart} px apart");
    assert!(err < 0.05, "{err} px from the truth");
}

/// Two solves that must be the same, pass for pass.
fn assert_same_solve((w_a, info_a): &(Rotation, Info), (w_b, info_b): &(Rotation, Info)) {
    assert_eq!(info_a.passes, info_b.passes);
    assert_eq!(info_a.halvings, info_b.halvings);
    assert_eq!(info_a.status, info_b.status);
    assert_eq!(w_a.params(), w_b.params());
}

#[test]
fn small_rejected_steps_end_the_solve_without_halvings() {
    let p = synth::rotation_problem(31).unwrap();
    let mut halved = 0;
    for seed in 0..4 {
        let (truth, with, without) = solve_both(&p, seed, 1.0);
        halved += with.1.halvings;
        assert_eq!(without.1.halvings, 0);
        assert_stops_at_the_noise_floor(&p, &truth, &with, &without, 0.01);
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
        let (_, with, without) = solve_both(&p, seed, 0.0);
        halved += with.1.halvings;
        assert_same_solve(&with, &without);
    }
    assert!(
        halved > 0,
        "no solve halved a step: the test does not test anything"
    );
}

/// Solves `image` with Anderson acceleration, no small-step halvings, and with or
/// without the plain step after a rejected extrapolation.
fn solve_accelerated(
    p: &Problem<Rotation>,
    image: &GrayImage,
    retry_rejected_extrapolation: bool,
    stall_step_px: f64,
) -> (Rotation, Info) {
    solve(p, image, |s| {
        s.accelerate = true;
        s.small_step = SmallStepPolicy::Stop;
        s.rejected_extrapolation = if retry_rejected_extrapolation {
            RejectedExtrapolation::TryPlainStep
        } else {
            RejectedExtrapolation::Stop
        };
        s.stall_step_px = stall_step_px;
    })
}

#[test]
fn a_rejected_extrapolation_of_a_small_step_ends_the_solve() {
    let p = synth::rotation_problem(31).unwrap();
    let mut shortened = 0;
    for seed in 0..6 {
        let (truth, image) = noisy_view(&p, seed);
        let retry = solve_accelerated(&p, &image, true, 1.0);
        let stop = solve_accelerated(&p, &image, false, 1.0);
        shortened += usize::from(stop.1.passes < retry.1.passes);
        assert_stops_at_the_noise_floor(&p, &truth, &retry, &stop, 0.02);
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
        let retry = solve_accelerated(&p, &image, true, 0.0);
        let stop = solve_accelerated(&p, &image, false, 0.0);
        assert_same_solve(&retry, &stop);
    }
}
