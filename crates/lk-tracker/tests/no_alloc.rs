//! Solves and tracking steps allocate nothing once the solver exists (the scratch is
//! allocated per template): a counting global allocator checks it.
//!
//! `unsafe` is allowed in this test file only, for the `GlobalAlloc` impl that forwards to
//! the system allocator (the standard way to count allocations).
#![allow(unsafe_code)]
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use lk_tracker::synth::{self, Problem};
use lk_tracker::{Loss, Solver, Tracker, TrackerParams, Warp};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards every call to `System` unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_during(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    f();
    ALLOCATIONS.load(Ordering::Relaxed) - before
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
