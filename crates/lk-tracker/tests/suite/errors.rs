//! Bad input is an `Err` with the variant that says what was wrong, never a panic.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::image::GrayImage;
use lk_tracker::synth;
use lk_tracker::{
    Affine, Error, Homography, HomographyGeometry, Loss, PixelSelection, Rect, Rotation, Solver,
    SolverParams, Tracker, TrackerParams, Translation, Warp,
};

fn texture() -> GrayImage {
    synth::affine_problem(1).unwrap().template().clone()
}

fn solver_err(rect: Rect, params: SolverParams) -> Error {
    Solver::<Affine>::new(&texture(), rect, (), params).unwrap_err()
}

#[test]
fn empty_rectangle() {
    let e = solver_err(Rect::new(10, 10, 0, 5), SolverParams::default());
    assert!(
        matches!(
            e,
            Error::EmptyRect {
                width: 0,
                height: 5
            }
        ),
        "{e}"
    );
}

#[test]
fn rectangle_outside_the_template() {
    let e = solver_err(Rect::new(150, 10, 60, 20), SolverParams::default());
    assert!(
        matches!(e, Error::RectOutsideTemplate { x: 150, .. }),
        "{e}"
    );
    let e = solver_err(Rect::new(usize::MAX, 0, 2, 2), SolverParams::default());
    assert!(matches!(e, Error::RectOutsideTemplate { .. }), "{e}");
}

#[test]
fn wrong_parameter_count() {
    assert!(matches!(
        Affine::from_params(&(), &[0.0; 5]),
        Err(Error::ParamCount {
            expected: 6,
            got: 5,
            ..
        })
    ));
    let g = HomographyGeometry::from_rect(&Rect::new(0, 0, 10, 10)).unwrap();
    assert!(matches!(
        Homography::from_params(&g, &[0.0; 6]),
        Err(Error::ParamCount { expected: 8, .. })
    ));
    let cam = synth::rotation_camera().unwrap();
    assert!(matches!(
        Rotation::from_params(&cam, &[0.0; 2]),
        Err(Error::ParamCount { expected: 3, .. })
    ));
    assert!(matches!(
        Translation::identity(&()).compose_inverse_increment(&[]),
        Err(Error::ParamCount { .. })
    ));
}

#[test]
fn too_few_pixels_and_zero_selection() {
    let p = SolverParams {
        selection: PixelSelection::Subsample(4),
        ..SolverParams::default()
    };
    let e = solver_err(Rect::new(10, 10, 50, 50), p);
    assert!(
        matches!(e, Error::TooFewPixels { needed: 6, got: 4 }),
        "{e}"
    );
    let p = SolverParams {
        selection: PixelSelection::LargestGradient(0),
        ..SolverParams::default()
    };
    assert!(matches!(
        solver_err(Rect::new(10, 10, 50, 50), p),
        Error::InvalidParameter { .. }
    ));
    let p = SolverParams {
        selection: PixelSelection::Rows(0),
        ..SolverParams::default()
    };
    assert!(matches!(
        solver_err(Rect::new(10, 10, 50, 50), p),
        Error::InvalidParameter { .. }
    ));
}

#[test]
fn invalid_solver_parameters() {
    for p in [
        SolverParams {
            loss: Loss::Huber { k: 0.0 },
            ..SolverParams::default()
        },
        SolverParams {
            step_tol_px: f64::NAN,
            ..SolverParams::default()
        },
        SolverParams {
            min_valid_fraction: 1.5,
            ..SolverParams::default()
        },
    ] {
        let e = solver_err(Rect::new(10, 10, 50, 50), p);
        assert!(matches!(e, Error::InvalidParameter { .. }), "{e}");
    }
}

#[test]
fn image_too_small() {
    let mut s = Solver::<Affine>::new(
        &texture(),
        Rect::new(10, 10, 50, 50),
        (),
        SolverParams::default(),
    )
    .unwrap();
    let tiny = GrayImage::new(1, 40, 0.5).unwrap();
    assert!(matches!(
        s.solve(&tiny, &Affine::identity(&())),
        Err(Error::ImageTooSmall { width: 1, .. })
    ));
}

#[test]
fn non_finite_template_and_image() {
    let mut t = texture();
    t[(30, 30)] = f32::NAN;
    let e = Solver::<Affine>::new(&t, Rect::new(10, 10, 50, 50), (), SolverParams::default())
        .unwrap_err();
    assert!(
        matches!(
            e,
            Error::NonFinite {
                what: "template image",
                ..
            }
        ),
        "{e}"
    );

    let mut s = Solver::<Affine>::new(
        &texture(),
        Rect::new(10, 10, 50, 50),
        (),
        SolverParams::default(),
    )
    .unwrap();
    let mut img = texture();
    img[(20, 20)] = f32::INFINITY;
    let e = s.solve(&img, &Affine::identity(&())).unwrap_err();
    assert!(
        matches!(e, Error::NonFinite { what: "image", index } if index == 20 * 200 + 20),
        "{e}"
    );
    assert!(matches!(
        Affine::from_params(&(), &[0.0, 0.0, 0.0, 0.0, f64::NAN, 0.0]),
        Err(Error::NonFinite { .. })
    ));
}

#[test]
fn geometry_mismatch() {
    let p = synth::homography_problem(1).unwrap();
    let mut s = Solver::new(p.template(), p.rect, p.geometry.clone(), p.params.clone()).unwrap();
    let other = HomographyGeometry::from_rect(&Rect::new(0, 0, 100, 100)).unwrap();
    assert!(matches!(
        s.solve(p.template(), &Homography::identity(&other)),
        Err(Error::GeometryMismatch { .. })
    ));
}

#[test]
fn tracker_parameters() {
    let t = texture();
    let rect = Rect::new(50, 50, 100, 100);
    let mk = |levels, reset| {
        Tracker::<Affine>::new(
            &t,
            rect,
            (),
            TrackerParams {
                solver: SolverParams::default(),
                pyramid_levels: levels,
                reset_every: reset,
                finest_selection: None,
            },
        )
    };
    assert!(matches!(
        mk(0, None),
        Err(Error::InvalidParameter {
            name: "pyramid_levels",
            ..
        })
    ));
    assert!(matches!(
        mk(6, None),
        Err(Error::InvalidParameter {
            name: "pyramid_levels",
            ..
        })
    ));
    assert!(matches!(
        mk(1, Some(0)),
        Err(Error::InvalidParameter {
            name: "reset_every",
            ..
        })
    ));
    assert!(mk(4, Some(5)).is_ok());
}

#[test]
fn margins_and_centring() {
    assert_eq!(
        Rect::with_margins(320, 240, 0.1).unwrap(),
        Rect::new(32, 24, 256, 192)
    );
    assert!(matches!(
        Rect::with_margins(320, 240, 0.5),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        Rect::centred(20, 20, 30, 10),
        Err(Error::RectOutsideTemplate { .. })
    ));
}
