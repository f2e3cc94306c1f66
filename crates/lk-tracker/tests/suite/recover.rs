//! Recovering known warps from synthetic pairs (a seeded natural texture warped by the
//! true warp, bilinear), and the statuses that tell the truth: identity in one
//! iteration, insufficient texture, left the image, the pyramid's larger basin, gain and
//! bias, Huber against occlusion, and the tracker's warm start and rebasing.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::image::GrayImage;
use lk_tracker::synth::{self, Problem, add_gaussian_noise, corner_rms_px};
use lk_tracker::{
    Affine, Homography, Loss, PixelSelection, Rect, Rotation, Solver, SolverParams, Status,
    Tracker, TrackerParams, Translation, Warp,
};

const NOISE_SIGMA: f64 = 2.0 / 255.0;

/// Solves `problem` for `truth` from the identity; returns (corner RMS error, status).
fn recover<W: Warp>(problem: &Problem<W>, truth: &W, noise: f64) -> (f64, Status) {
    let mut image = problem.render(truth).unwrap();
    if noise > 0.0 {
        add_gaussian_noise(&mut image, noise, 99).unwrap();
    }
    let mut solver = Solver::new(
        problem.template(),
        problem.rect,
        problem.geometry.clone(),
        problem.params.clone(),
    )
    .unwrap();
    let (w, info) = solver
        .solve(&image, &W::identity(&problem.geometry))
        .unwrap();
    (corner_rms_px(&w, truth, &problem.rect), info.status)
}

fn translation_truth() -> Translation {
    Translation::new(1.3, -0.7).unwrap()
}

fn affine_truth() -> Affine {
    Affine::from_rows([[1.02, 0.01, -1.5], [-0.015, 0.99, 2.2]]).unwrap()
}

fn homography_truth(p: &Problem<Homography>) -> Homography {
    Homography::from_params(&p.geometry, &[1.0, -0.5, 0.3, 1.2, -0.8, 0.4, 0.6, -1.1]).unwrap()
}

fn rotation_truth(p: &Problem<Rotation>) -> Rotation {
    Rotation::from_params(&p.geometry, &[0.004, -0.006, 0.01]).unwrap()
}

fn assert_recovered(name: &str, (err, status): (f64, Status), tol: f64) {
    assert_eq!(status, Status::Converged, "{name}: status");
    assert!(err < tol, "{name}: corner RMS error {err:.4} px >= {tol}");
}

#[test]
fn translation_is_recovered_noise_free_and_noisy() {
    let p = synth::translation_problem(1).unwrap();
    assert_recovered("noise-free", recover(&p, &translation_truth(), 0.0), 0.02);
    assert_recovered("noisy", recover(&p, &translation_truth(), NOISE_SIGMA), 0.1);
}

#[test]
fn affine_is_recovered_noise_free_and_noisy() {
    let p = synth::affine_problem(2).unwrap();
    assert_recovered("noise-free", recover(&p, &affine_truth(), 0.0), 0.02);
    assert_recovered("noisy", recover(&p, &affine_truth(), NOISE_SIGMA), 0.1);
}

#[test]
fn homography_is_recovered_noise_free_and_noisy() {
    let p = synth::homography_problem(3).unwrap();
    let t = homography_truth(&p);
    assert_recovered("noise-free", recover(&p, &t, 0.0), 0.02);
    assert_recovered("noisy", recover(&p, &t, NOISE_SIGMA), 0.1);
}

#[test]
fn rotation_is_recovered_noise_free_and_noisy() {
    let p = synth::rotation_problem(4).unwrap();
    let t = rotation_truth(&p);
    assert_recovered("noise-free", recover(&p, &t, 0.0), 0.02);
    assert_recovered("noisy", recover(&p, &t, NOISE_SIGMA), 0.1);
}

#[test]
fn largest_gradient_selection_recovers_affine() {
    let mut p = synth::affine_problem(5).unwrap();
    p.params.selection = PixelSelection::LargestGradient(2000);
    assert_recovered("largest gradient", recover(&p, &affine_truth(), 0.0), 0.02);
}

fn identity_converges_in_one_iteration<W: Warp>(p: &Problem<W>) {
    let mut s = Solver::new(p.template(), p.rect, p.geometry.clone(), p.params.clone()).unwrap();
    let (w, info) = s.solve(p.template(), &W::identity(&p.geometry)).unwrap();
    assert_eq!(info.status, Status::Converged, "{}", W::NAME);
    assert_eq!(info.iterations, 1, "{}", W::NAME);
    assert_eq!(info.passes, 1, "{}", W::NAME);
    assert!(info.rms < 1e-6 && info.valid_fraction == 1.0, "{info:?}");
    assert!(corner_rms_px(&w, &W::identity(&p.geometry), &p.rect) < 1e-9);
}

#[test]
fn identity_pair_converges_in_one_iteration() {
    identity_converges_in_one_iteration(&synth::translation_problem(1).unwrap());
    identity_converges_in_one_iteration(&synth::affine_problem(1).unwrap());
    identity_converges_in_one_iteration(&synth::homography_problem(1).unwrap());
    identity_converges_in_one_iteration(&synth::rotation_problem(1).unwrap());
}

#[test]
fn flat_template_is_insufficient_texture() {
    let flat = GrayImage::new(64, 64, 0.5).unwrap();
    let rect = Rect::new(10, 10, 40, 40);
    let mut s = Solver::<Affine>::new(&flat, rect, (), SolverParams::default()).unwrap();
    assert!(!s.template_info().textured);
    let (w, info) = s.solve(&flat, &Affine::identity(&())).unwrap();
    assert_eq!(info.status, Status::InsufficientTexture);
    assert_eq!(info.iterations, 0);
    assert_eq!(w.params(), vec![0.0; 6]);
}

#[test]
fn stripes_are_insufficient_texture_for_translation() {
    // Texture along x only: the y translation is not observable (rank-1 Hessian), though
    // the gradients are strong.
    let stripes = GrayImage::from_fn(64, 64, |x, _| 0.5 + 0.4 * (x as f32 * 0.7).sin()).unwrap();
    let s = Solver::<Translation>::new(
        &stripes,
        Rect::new(8, 8, 48, 48),
        (),
        SolverParams::default(),
    )
    .unwrap();
    let ti = s.template_info();
    assert!(ti.gradient_rms > 0.05, "{ti:?}");
    assert!(!ti.textured && ti.hessian_ratio < 1e-6, "{ti:?}");
}

#[test]
fn patch_outside_the_image_is_left_image() {
    let p = synth::affine_problem(1).unwrap();
    let mut s = Solver::new(p.template(), p.rect, (), p.params.clone()).unwrap();
    // Start with the patch entirely beyond the right edge.
    let far = Affine::from_params(&(), &[0.0, 0.0, 0.0, 0.0, 300.0, 0.0]).unwrap();
    let (_, info) = s.solve(p.template(), &far).unwrap();
    assert_eq!(info.status, Status::LeftImage);
    assert_eq!(info.valid_fraction, 0.0);
    assert_eq!(info.dropped, 4000);

    // The true warp moves the patch 70% out of the image: starting at the truth, the
    // solver reports that it left the image.
    let truth = Affine::from_params(&(), &[0.0, 0.0, 0.0, 0.0, 120.0, 0.0]).unwrap();
    let image = p.render(&truth).unwrap();
    let (_, info) = s.solve(&image, &truth).unwrap();
    assert_eq!(info.status, Status::LeftImage);
    assert!(info.valid_fraction < 0.5 && info.dropped > 2000, "{info:?}");
}

#[test]
fn patch_partly_outside_is_still_recovered() {
    // 20% of the patch outside the image: dropped, counted, and the rest aligns.
    let p = synth::affine_problem(6).unwrap();
    let truth = Affine::from_params(&(), &[0.0, 0.0, 0.0, 0.0, 70.0, 0.5]).unwrap();
    let start = Affine::from_params(&(), &[0.0, 0.0, 0.0, 0.0, 69.0, 0.0]).unwrap();
    let image = p.render(&truth).unwrap();
    let mut s = Solver::new(p.template(), p.rect, (), p.params.clone()).unwrap();
    let (w, info) = s.solve(&image, &start).unwrap();
    assert_eq!(info.status, Status::Converged);
    assert!(info.dropped > 0 && info.valid_fraction > 0.75 && info.valid_fraction < 0.85);
    assert!(corner_rms_px(&w, &truth, &p.rect) < 0.02, "{info:?}");
}

#[test]
fn pyramid_recovers_a_shift_the_single_level_cannot() {
    let p = synth::affine_problem(7).unwrap();
    let truth = Affine::from_params(&(), &[0.0, 0.0, 0.0, 0.0, 14.0, -9.0]).unwrap();
    let (err, _) = recover(&p, &truth, 0.0);
    assert!(
        err > 1.0,
        "single level unexpectedly recovered ({err:.3} px)"
    );
    let image = p.render(&truth).unwrap();
    let mut t = Tracker::new(
        p.template(),
        p.rect,
        (),
        TrackerParams {
            solver: p.params.clone(),
            pyramid_levels: 3,
            reset_every: None,
            finest_selection: None,
        },
    )
    .unwrap();
    let (w, info) = t.track(&image).unwrap();
    assert_eq!(info.status, Status::Converged);
    let err = corner_rms_px(&w, &truth, &p.rect);
    assert!(err < 0.02, "pyramid error {err:.4} px");
}

#[test]
fn gain_and_bias_are_estimated() {
    let mut p = synth::homography_problem(8).unwrap();
    p.params.photometric = true;
    let brighten = |img: &GrayImage| {
        let mut out = img.clone();
        for v in out.as_mut_slice() {
            *v = 1.25 * *v - 0.08;
        }
        out
    };
    let mut s = Solver::new(p.template(), p.rect, p.geometry.clone(), p.params.clone()).unwrap();
    let id = Homography::identity(&p.geometry);

    // Exact on an unwarped pair.
    let (_, info) = s.solve(&brighten(p.template()), &id).unwrap();
    assert_eq!(info.status, Status::Converged);
    assert!(
        (info.photometric.gain - 0.25).abs() < 1e-6,
        "{:?}",
        info.photometric
    );
    assert!(
        (info.photometric.bias + 0.08).abs() < 1e-6,
        "{:?}",
        info.photometric
    );

    // On a warped pair, double bilinear interpolation lowers the contrast a little, which
    // the photometric parameters absorb: brightening the image must scale them exactly.
    let truth = homography_truth(&p);
    let image = p.render(&truth).unwrap();
    let (w0, base) = s.solve(&image, &id).unwrap();
    let (w1, info) = s.solve(&brighten(&image), &id).unwrap();
    assert_eq!(info.status, Status::Converged);
    let (g0, b0) = (base.photometric.gain, base.photometric.bias);
    let (g1, b1) = (info.photometric.gain, info.photometric.bias);
    assert!(((1.0 + g1) - 1.25 * (1.0 + g0)).abs() < 1e-3, "{g0} {g1}");
    assert!((b1 - (1.25 * b0 - 0.08)).abs() < 1e-3, "{b0} {b1}");
    assert!(corner_rms_px(&w0, &truth, &p.rect) < 0.02);
    assert!(corner_rms_px(&w1, &truth, &p.rect) < 0.02);
}

#[test]
fn huber_resists_an_occlusion_that_biases_l2() {
    let p = synth::affine_problem(9).unwrap();
    let truth = affine_truth();
    let mut image = p.render(&truth).unwrap();
    // A bright occluder over a tenth of the patch.
    for y in 60..110 {
        for x in 100..120 {
            image[(x, y)] = 1.0;
        }
    }
    let solve = |loss| {
        let params = SolverParams {
            loss,
            ..p.params.clone()
        };
        let mut s = Solver::new(p.template(), p.rect, (), params).unwrap();
        let (w, info) = s.solve(&image, &Affine::identity(&())).unwrap();
        (corner_rms_px(&w, &truth, &p.rect), info.status)
    };
    let (l2, _) = solve(Loss::L2);
    let (huber, status) = solve(Loss::Huber { k: 0.02 });
    assert!(status.is_usable());
    assert!(huber < 0.05, "Huber error {huber:.4} px (L2 {l2:.4} px)");
    assert!(l2 > 5.0 * huber, "L2 {l2:.4} px vs Huber {huber:.4} px");
}

#[test]
fn tracker_warm_starts_and_rebases() {
    let p = synth::translation_problem(10).unwrap();
    let params = TrackerParams {
        solver: p.params.clone(),
        pyramid_levels: 1,
        reset_every: Some(3),
        finest_selection: None,
    };
    let mut t = Tracker::<Translation>::new(p.template(), p.rect, (), params).unwrap();
    // Frames moving 1.5 px per frame: 12 px after 8 frames, beyond a cold start's basin.
    for k in 1..=8 {
        let truth = Translation::new(1.5 * k as f64, 0.6 * k as f64).unwrap();
        let image = p.render(&truth).unwrap();
        let (w, info) = t.track(&image).unwrap();
        assert!(info.status.is_usable(), "frame {k}: {info:?}");
        // image_from_first = image_from_template o template_from_first
        let from_first = w.compose(t.template_from_first()).unwrap();
        let from_first = if t.frames_since_reset() == 0 {
            // Just rebased: the estimate is the identity and template_from_first holds it.
            *t.template_from_first()
        } else {
            from_first
        };
        let err = corner_rms_px(&from_first, &truth, &p.rect);
        assert!(err < 0.1, "frame {k}: error {err:.4} px");
    }
    // Rebased after frames 3 and 6.
    assert_eq!(t.frames_since_reset(), 2);
}

#[test]
fn coarse_levels_with_a_looser_tolerance_reach_the_same_rotation_in_fewer_iterations() {
    let p = synth::rotation_problem(31).unwrap();
    // 2 deg about a tilted axis: about 6 px at this 320 x 180 frame's f = 185 px.
    let truth = Rotation::from_params(&p.geometry, &[0.012, 0.03, 0.008]).unwrap();
    let image = p.render(&truth).unwrap();
    let track = |coarse_tol: Option<f64>| {
        let params = TrackerParams {
            solver: p.params.clone(),
            pyramid_levels: 3,
            reset_every: None,
            finest_selection: None,
        };
        let mut t = Tracker::<Rotation>::new(p.template(), p.rect, p.geometry, params).unwrap();
        if let Some(tol) = coarse_tol {
            t.set_coarse_step_tol_px(tol).unwrap();
        }
        let (w, info) = t.track(&image).unwrap();
        assert!(info.status.is_usable(), "{info:?}");
        // The per-level counts add up to the reported total.
        assert_eq!(t.level_iterations().len(), 3);
        assert_eq!(t.level_iterations().iter().sum::<usize>(), info.iterations);
        assert_eq!(t.level_passes().iter().sum::<usize>(), info.passes);
        let coarse: usize = t.level_iterations()[1..].iter().sum();
        (corner_rms_px(&w, &truth, &p.rect), coarse)
    };
    let (err_tight, it_tight) = track(None);
    let (err_loose, it_loose) = track(Some(0.1));
    eprintln!(
        "coarse levels: tight {it_tight} it, {err_tight:.5} px; loose {it_loose} it, {err_loose:.5} px"
    );
    assert!(err_tight < 0.02, "{err_tight}");
    assert!(err_loose < 0.02, "{err_loose}");
    assert!(
        it_loose < it_tight,
        "{it_loose} vs {it_tight} coarse iterations"
    );
    let mut t = Tracker::<Rotation>::new(
        p.template(),
        p.rect,
        p.geometry,
        TrackerParams {
            solver: p.params.clone(),
            pyramid_levels: 2,
            reset_every: None,
            finest_selection: None,
        },
    )
    .unwrap();
    assert!(t.set_coarse_step_tol_px(0.0).is_err());
    assert!(t.set_coarse_step_tol_px(f64::NAN).is_err());
}
