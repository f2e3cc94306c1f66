//! Solves and tracking steps allocate nothing once the solver exists (the scratch is
//! allocated per template): the `allocation-counter` crate's counting allocator checks it.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use lk_tracker::synth::{self, Problem};
use lk_tracker::{Loss, Solver, Tracker, TrackerParams, Warp};

fn allocations_during(f: impl FnOnce()) -> u64 {
    allocation_counter::measure(f).count_total
}

fn check<W: Warp>(p: &Problem<W>, truth: &W, start: &W) {
    let image = p.render(truth).unwrap();
    for loss in [Loss::L2, Loss::Huber { k: 0.05 }] {
        let params = lk_tracker::SolverParams {
            loss,
            ..p.params.clone()
        };
        let mut s = Solver::new(p.template(), p.rect, p.geometry.clone(), params).unwrap();
        let n = allocations_during(|| {
            for _ in 0..3 {
                let (_, info) = s.solve(&image, start).unwrap();
                assert!(info.status.is_usable(), "{info:?}");
            }
        });
        assert_eq!(n, 0, "{} solves allocated {n} times", W::NAME);
    }
    // The pyramid tracker: the first frame sizes the image pyramid, then nothing.
    let mut t = Tracker::new(
        p.template(),
        p.rect,
        p.geometry.clone(),
        TrackerParams {
            solver: p.params.clone(),
            pyramid_levels: 2,
            reset_every: None,
            finest_selection: None,
        },
    )
    .unwrap();
    t.set_estimate(start.clone()).unwrap();
    t.track(&image).unwrap();
    let n = allocations_during(|| {
        t.track(&image).unwrap();
        t.track(&image).unwrap();
    });
    assert_eq!(n, 0, "{} tracking allocated {n} times", W::NAME);
}

#[test]
fn solves_and_tracking_allocate_nothing() {
    let p = synth::affine_problem(31).unwrap();
    let truth = lk_tracker::Affine::from_rows([[1.01, 0.0, 1.0], [0.0, 0.99, -0.5]]).unwrap();
    check(&p, &truth, &lk_tracker::Affine::identity(&()));

    let p = synth::homography_problem(32).unwrap();
    let truth = lk_tracker::Homography::from_params(&p.geometry, &[1.0; 8]).unwrap();
    check(&p, &truth, &lk_tracker::Homography::identity(&p.geometry));

    let p = synth::rotation_problem(33).unwrap();
    let truth = lk_tracker::Rotation::from_params(&p.geometry, &[0.01, 0.0, -0.01]).unwrap();
    check(&p, &truth, &lk_tracker::Rotation::identity(&p.geometry));

    let p = synth::translation_problem(34).unwrap();
    let truth = lk_tracker::Translation::new(1.0, 0.5).unwrap();
    check(&p, &truth, &lk_tracker::Translation::identity(&()));
}

/// Template resets inside [`Tracker::track`] (every frame here, three pyramid levels)
/// allocate nothing either once the first reset has sized the buffers.
#[test]
fn template_resets_allocate_nothing() {
    let p = synth::rotation_problem(35).unwrap();
    let frames: Vec<_> = (0..4)
        .map(|k| {
            let a = 0.002 * k as f64;
            let truth = lk_tracker::Rotation::from_params(&p.geometry, &[a, -a, 0.5 * a]).unwrap();
            p.render(&truth).unwrap()
        })
        .collect();
    let mut t = Tracker::<lk_tracker::Rotation>::new(
        p.template(),
        p.rect,
        p.geometry,
        TrackerParams {
            solver: p.params.clone(),
            pyramid_levels: 3,
            reset_every: Some(1),
            finest_selection: None,
        },
    )
    .unwrap();
    t.track(&frames[0]).unwrap();
    t.track(&frames[1]).unwrap();
    let n = allocations_during(|| {
        for f in &frames[2..] {
            let (_, info) = t.track(f).unwrap();
            assert!(info.status.is_usable(), "{info:?}");
        }
    });
    assert_eq!(t.frames_since_reset(), 0, "the tracker reset its template");
    assert_eq!(n, 0, "tracking with template resets allocated {n} times");
}

/// The counter itself sees allocations, so the zero above is not vacuous.
#[test]
fn counter_sees_an_allocation() {
    let n = allocations_during(|| {
        let v = std::hint::black_box(vec![1u8; 64]);
        drop(v);
    });
    assert!(n >= 1, "the counting allocator saw {n} allocations");
}
