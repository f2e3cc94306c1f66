//! The line search never lets the loss increase: property tests over random starts, with
//! and without pixels leaving the image, L2 and Huber.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::OnceLock;

use embodied_core::image::GrayImage;
use lk_tracker::synth::{self, Problem};
use lk_tracker::{Affine, Homography, Loss, Rotation, Solver, Status, Warp};
use proptest::prelude::*;

struct Fixture<W: Warp> {
    problem: Problem<W>,
    image: GrayImage,
}

fn affine() -> &'static Fixture<Affine> {
    static F: OnceLock<Fixture<Affine>> = OnceLock::new();
    F.get_or_init(|| {
        let problem = synth::affine_problem(11).unwrap();
        let truth = Affine::from_rows([[1.03, 0.02, 2.0], [-0.01, 0.98, -1.0]]).unwrap();
        let image = problem.render(&truth).unwrap();
        Fixture { problem, image }
    })
}

fn rotation() -> &'static Fixture<Rotation> {
    static F: OnceLock<Fixture<Rotation>> = OnceLock::new();
    F.get_or_init(|| {
        let problem = synth::rotation_problem(12).unwrap();
        let truth = Rotation::from_params(&problem.geometry, &[0.01, -0.02, 0.015]).unwrap();
        let image = problem.render(&truth).unwrap();
        Fixture { problem, image }
    })
}

fn homography() -> &'static Fixture<Homography> {
    static F: OnceLock<Fixture<Homography>> = OnceLock::new();
    F.get_or_init(|| {
        let problem = synth::homography_problem(13).unwrap();
        let truth = Homography::from_params(
            &problem.geometry,
            &[2.0, 1.0, -1.0, 2.5, 0.5, -2.0, -1.5, 0.0],
        )
        .unwrap();
        let image = problem.render(&truth).unwrap();
        Fixture { problem, image }
    })
}

/// Runs a solve from `start` and checks every recorded step.
fn check_monotone<W: Warp>(f: &Fixture<W>, start: &W, loss: Loss) -> Result<(), TestCaseError> {
    let p = &f.problem;
    let params = lk_tracker::SolverParams {
        loss,
        ..p.params.clone()
    };
    let mut s = Solver::new(p.template(), p.rect, p.geometry.clone(), params).unwrap();
    let (_, info) = s.solve(&f.image, start).unwrap();
    for st in s.step_history() {
        prop_assert!(
            st.common_loss_after <= st.common_loss_before,
            "step increased the loss: {st:?}"
        );
    }
    // Without pixels entering or leaving, the whole recorded sequence is monotone.
    if s.step_history().iter().all(|st| st.valid_fraction == 1.0) && info.dropped == 0 {
        for w in s.loss_history().windows(2) {
            prop_assert!(
                w[1] <= w[0],
                "loss history increased: {:?}",
                s.loss_history()
            );
        }
    }
    prop_assert_eq!(s.loss_history().len(), s.step_history().len() + 1);
    prop_assert!(info.loss <= info.initial_loss || info.dropped > 0 || s.step_history().is_empty());
    prop_assert!(info.status != Status::InsufficientTexture);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn affine_loss_never_increases(shift in prop::array::uniform2(-8.0f64..8.0),
                                   lin in prop::array::uniform4(-0.08f64..0.08),
                                   huber in any::<bool>()) {
        let start = Affine::from_params(&(), &[lin[0], lin[1], lin[2], lin[3], shift[0], shift[1]]).unwrap();
        let loss = if huber { Loss::Huber { k: 0.03 } } else { Loss::L2 };
        check_monotone(affine(), &start, loss)?;
    }

}

proptest! {
    // Full-frame problems: fewer cases, each a few hundred thousand pixel evaluations.
    #![proptest_config(ProptestConfig::with_cases(10))]

    #[test]
    fn rotation_loss_never_increases(w in prop::array::uniform3(-0.06f64..0.06)) {
        // Full frame: pixels leave and enter the image at every step.
        let f = rotation();
        let start = Rotation::from_params(&f.problem.geometry, &w).unwrap();
        check_monotone(f, &start, Loss::L2)?;
    }

    #[test]
    fn homography_loss_never_increases(d in prop::array::uniform8(-6.0f64..6.0)) {
        let f = homography();
        let start = Homography::from_params(&f.problem.geometry, &d).unwrap();
        check_monotone(f, &start, Loss::L2)?;
    }
}
