//! Tests of `embodied_core::camera`: round trips over the image (seeded proptest),
//! Jacobians against central finite differences, values worked out by hand from the
//! model equations, error cases, and undistortion maps.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::{FRAC_PI_2, FRAC_PI_3, FRAC_PI_4, PI};

use embodied_core::Error;
use embodied_core::camera::{
    Camera, CameraModel, KannalaBrandt, Pinhole, RadTan, UndistortMap, focal_for_hfov,
};
use embodied_core::so3;
use nalgebra::{Matrix2x3, Matrix3, Rotation3, Vector2, Vector3};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

fn config() -> Config {
    Config {
        cases: 512,
        rng_seed: RngSeed::Fixed(0x5eed_ca3e),
        failure_persistence: None,
        ..Config::default()
    }
}

/// 640 x 480 pinhole, non-square pixels, principal point off centre.
fn pinhole_camera() -> Camera {
    Camera::new(640, 480, Pinhole::new(500.0, 480.0, 322.7, 236.1).unwrap()).unwrap()
}

/// Equidistant fisheye (k = 0) wide enough that the image corners see behind the image
/// plane: corner radius ~ 401 px / 150 px = 2.67 rad (153 degrees).
fn wide_fisheye_camera() -> Camera {
    Camera::new(
        640,
        480,
        KannalaBrandt::new(150.0, 151.0, 319.5, 239.5, [0.0; 4]).unwrap(),
    )
    .unwrap()
}

/// An 848 x 800 fisheye with an image circle: the model stops being monotonic near
/// theta = 1.6 rad (theta_d ~ 1.41, ~404 px), so the corners (~583 px) and the ends of the
/// principal row (~424 px) lie outside it.
fn circular_fisheye() -> KannalaBrandt {
    KannalaBrandt::new(285.7, 285.9, 421.3, 402.8, [0.02, -0.005, -0.008, 0.0]).unwrap()
}

fn circular_camera() -> Camera {
    Camera::new(848, 800, circular_fisheye()).unwrap()
}

/// A typical 5-coefficient OpenCV calibration (barrel, small tangential terms); the
/// negative k3 folds the model far outside the image (r_max = 1.61, 58 degrees off axis;
/// the image corners are ~46 degrees), so the whole image is valid.
fn radtan_model() -> RadTan {
    RadTan::new(
        500.0,
        498.0,
        321.3,
        238.7,
        [-0.28, 0.09, 0.0012, -0.0007, -0.015],
    )
    .unwrap()
}

fn radtan_camera() -> Camera {
    Camera::new(640, 480, radtan_model()).unwrap()
}

/// Strong barrel distortion that folds inside the image: k1 = -0.4 alone folds at
/// r = 1/sqrt(1.2) = 0.913 (distorted radius 0.609, 244 px), and the tangential terms
/// pull r_max a little further in; the image corners (500 px out) are beyond it.
fn folding_radtan() -> RadTan {
    RadTan::new(400.0, 400.0, 319.5, 239.5, [-0.4, 0.0, 0.002, -0.001, 0.0]).unwrap()
}

fn folding_radtan_camera() -> Camera {
    Camera::new(640, 480, folding_radtan()).unwrap()
}

/// A lower bound (to sampling) of the distorted normalized radius of the image of the
/// validity disk: the smallest `|distort|` on its boundary circle, less 0.1 %.
fn radtan_inner_radius(m: &RadTan) -> f64 {
    if m.r_max().is_infinite() {
        return f64::INFINITY;
    }
    let r = m.r_max() * (1.0 - 1e-9);
    (0..3600)
        .map(|i| {
            let phi = f64::from(i) * 2.0 * PI / 3600.0;
            let px = m
                .project(&Vector3::new(r * phi.cos(), r * phi.sin(), 1.0))
                .unwrap();
            ((px.x - m.cx()) / m.fx()).hypot((px.y - m.cy()) / m.fy())
        })
        .fold(f64::INFINITY, f64::min)
        * 0.999
}

/// The normalized distorted radius of a pixel, from the model's linear part.
fn normalized_radius(cam: &Camera, px: &Vector2<f64>) -> f64 {
    let k = cam.model().k_matrix();
    ((px.x - k[(0, 2)]) / k[(0, 0)]).hypot((px.y - k[(1, 2)]) / k[(1, 1)])
}

/// project(unproject(px)) = px for a pixel of `cam`; a fisheye may refuse pixels outside
/// its image circle, and only those.
fn check_pixel_round_trip(cam: &Camera, px: Vector2<f64>) -> Result<(), TestCaseError> {
    match cam.unproject(&px) {
        Ok(ray) => {
            prop_assert!((ray.norm() - 1.0).abs() <= 4.0 * f64::EPSILON);
            let back = cam.project(&ray).unwrap();
            // Pixels are O(1e3); Newton converges to rounding.
            prop_assert!((back - px).norm() <= 1e-9, "{px:?} -> {back:?}");
        }
        Err(e) => match cam.model() {
            CameraModel::KannalaBrandt(kb) => {
                prop_assert!(matches!(e, Error::NotUnprojectable { .. }), "{e}");
                prop_assert!(normalized_radius(cam, &px) >= kb.theta_d_max());
            }
            CameraModel::RadTan(m) => {
                prop_assert!(matches!(e, Error::NotUnprojectable { .. }), "{e}");
                prop_assert!(normalized_radius(cam, &px) >= radtan_inner_radius(m));
            }
            CameraModel::Pinhole(_) => prop_assert!(false, "pinhole refused {px:?}: {e}"),
        },
    }
    Ok(())
}

/// A camera-frame point at angle `theta` from the optical axis, azimuth `azimuth`,
/// distance `dist`.
fn point_at(theta: f64, azimuth: f64, dist: f64) -> Vector3<f64> {
    Vector3::new(
        theta.sin() * azimuth.cos(),
        theta.sin() * azimuth.sin(),
        theta.cos(),
    ) * dist
}

fn check_point_round_trip(cam: &Camera, point: Vector3<f64>) -> Result<(), TestCaseError> {
    let px = cam.project(&point).unwrap();
    let ray = cam.unproject(&px).unwrap();
    let err = (ray - point / point.norm()).norm();
    prop_assert!(err <= 1e-12, "{point:?}: {err:e}");
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn pinhole_project_of_unproject_is_identity(u in -0.5f64..639.5, v in -0.5f64..479.5) {
        check_pixel_round_trip(&pinhole_camera(), Vector2::new(u, v))?;
    }

    #[test]
    fn wide_fisheye_project_of_unproject_is_identity(u in -0.5f64..639.5, v in -0.5f64..479.5) {
        check_pixel_round_trip(&wide_fisheye_camera(), Vector2::new(u, v))?;
    }

    #[test]
    fn circular_fisheye_project_of_unproject_is_identity(u in -0.5f64..847.5, v in -0.5f64..799.5) {
        check_pixel_round_trip(&circular_camera(), Vector2::new(u, v))?;
    }

    #[test]
    fn pinhole_unproject_of_project_is_the_bearing(
        theta in 0.0f64..1.4, azimuth in -PI..PI, log_dist in -3.0f64..3.0,
    ) {
        check_point_round_trip(&pinhole_camera(), point_at(theta, azimuth, 10f64.powf(log_dist)))?;
    }

    #[test]
    fn fisheye_unproject_of_project_is_the_bearing(
        unit in 0.0f64..1.0, azimuth in -PI..PI, log_dist in -3.0f64..3.0,
    ) {
        for cam in [wide_fisheye_camera(), circular_camera()] {
            let CameraModel::KannalaBrandt(kb) = cam.model() else { unreachable!() };
            let theta = unit * (kb.theta_max_rad() - 1e-6);
            check_point_round_trip(&cam, point_at(theta, azimuth, 10f64.powf(log_dist)))?;
        }
    }

    #[test]
    fn radtan_project_of_unproject_is_identity(u in -0.5f64..639.5, v in -0.5f64..479.5) {
        // The typical camera is valid over its whole image: never refused.
        let cam = radtan_camera();
        prop_assert!(cam.unproject(&Vector2::new(u, v)).is_ok());
        check_pixel_round_trip(&cam, Vector2::new(u, v))?;
        // The folding one refuses (only) pixels outside the image of its validity disk.
        check_pixel_round_trip(&folding_radtan_camera(), Vector2::new(u, v))?;
    }

    #[test]
    fn radtan_pixels_inside_the_validity_image_round_trip(
        unit in 0.0f64..1.0, azimuth in -PI..PI,
    ) {
        // Pixels sampled over the whole image of the folding camera's validity disk
        // (not only the image rectangle) are never refused.
        let m = folding_radtan();
        let cam = Camera::new(640, 480, m).unwrap();
        let rd = unit.sqrt() * radtan_inner_radius(&m);
        let px = Vector2::new(
            m.fx() * rd * azimuth.cos() + m.cx(),
            m.fy() * rd * azimuth.sin() + m.cy(),
        );
        prop_assert!(cam.unproject(&px).is_ok(), "{px:?} refused");
        check_pixel_round_trip(&cam, px)?;
    }

    #[test]
    fn radtan_unproject_of_project_is_the_bearing(
        unit in 0.0f64..1.0, azimuth in -PI..PI, log_dist in -3.0f64..3.0,
    ) {
        for cam in [radtan_camera(), folding_radtan_camera()] {
            let CameraModel::RadTan(m) = cam.model() else { unreachable!() };
            // Up to 98 % of the validity radius (the inverse loses digits as the
            // Jacobian degenerates at r_max).
            let theta = (unit * 0.98 * m.r_max()).atan();
            check_point_round_trip(&cam, point_at(theta, azimuth, 10f64.powf(log_dist)))?;
        }
    }
}

/// Central differences of the projection, column by column.
fn fd_jacobian(cam: &Camera, p: &Vector3<f64>) -> Matrix2x3<f64> {
    let h = 1e-6 * p.norm();
    let mut j = Matrix2x3::zeros();
    for c in 0..3 {
        let mut d = Vector3::zeros();
        d[c] = h;
        let diff = cam.project(&(p + d)).unwrap() - cam.project(&(p - d)).unwrap();
        j.set_column(c, &(diff / (2.0 * h)));
    }
    j
}

#[test]
fn projection_jacobians_match_central_finite_differences() {
    let mut points = Vec::new();
    // A deterministic spread of directions and distances, plus near-axis points on both
    // sides of the small-r branch (r/z = 1e-9 and 1e-7).
    for i in 0..40 {
        let t = f64::from(i);
        let dist = 10f64.powf((t * 0.37).sin() * 2.0);
        points.push((t / 40.0, t * 2.399, dist)); // (fraction of the max angle, azimuth, dist)
    }
    let cams = [
        pinhole_camera(),
        wide_fisheye_camera(),
        circular_camera(),
        radtan_camera(),
        folding_radtan_camera(),
    ];
    for cam in &cams {
        let theta_limit = match cam.model() {
            CameraModel::Pinhole(_) => 1.3,
            CameraModel::KannalaBrandt(kb) => kb.theta_max_rad() - 1e-3,
            CameraModel::RadTan(m) => (0.95 * m.r_max()).atan().min(1.3),
        };
        let mut cases: Vec<Vector3<f64>> = points
            .iter()
            .map(|&(f, az, d)| point_at(f * theta_limit, az, d))
            .collect();
        cases.push(Vector3::new(1e-9, -2e-9, 1.0));
        cases.push(Vector3::new(1e-7, 0.5e-7, 2.0));
        cases.push(Vector3::new(0.0, 0.0, 3.0));
        for p in cases {
            let (px, j) = cam.project_jacobian(&p).unwrap();
            assert_eq!(px, cam.project(&p).unwrap());
            let fd = fd_jacobian(cam, &p);
            let scale = j.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            // FD error: truncation ~ h^2 |f'''| and rounding ~ eps |f| / h, relative 1e-7.
            let err = (j - fd).iter().fold(0.0f64, |a, x| a.max(x.abs()));
            assert!(err <= 1e-6 * scale, "{p:?}: J = {j}, FD = {fd}");
        }
    }
}

#[test]
fn pinhole_projects_by_hand_computed_values() {
    let cam = pinhole_camera();
    // (1, -2, 4): u = 500 / 4 + 322.7, v = -480 * 2 / 4 + 236.1.
    let px = cam.project(&Vector3::new(1.0, -2.0, 4.0)).unwrap();
    assert!((px - Vector2::new(447.7, -3.9)).norm() <= 1e-12);
    let ray = cam.unproject(&Vector2::new(322.7, 236.1)).unwrap();
    assert_eq!(ray, Vector3::z());
    // One focal length right of the principal point: 45 degrees.
    let ray = cam.unproject(&Vector2::new(822.7, 236.1)).unwrap();
    assert!((ray - Vector3::new(FRAC_PI_4.sin(), 0.0, FRAC_PI_4.cos())).norm() <= 1e-15);
    // K maps points to homogeneous pixels; K^-1 inverts it.
    let Some(pin) = cam.model().as_pinhole() else {
        panic!("pinhole expected")
    };
    let p = Vector3::new(0.3, 0.7, 2.0);
    let h = pin.k_matrix() * p;
    assert!((Vector2::new(h.x / h.z, h.y / h.z) - cam.project(&p).unwrap()).norm() <= 1e-12);
    let id = pin.k_matrix() * pin.k_inv_matrix();
    assert!((id - Matrix3::identity()).norm() <= 1e-15);
    assert_eq!(cam.model().pinhole_k(), Some(pin.k_matrix()));
    assert_eq!(wide_fisheye_camera().model().pinhole_k(), None);
}

#[test]
fn equidistant_fisheye_puts_60_degrees_at_fx_pi_over_3() {
    let kb = KannalaBrandt::new(300.0, 300.0, 320.0, 240.0, [0.0; 4]).unwrap();
    // Along +x at 60 degrees off axis: radius fx * pi / 3.
    let px = kb.project(&point_at(FRAC_PI_3, 0.0, 2.5)).unwrap();
    assert!((px - Vector2::new(320.0 + 300.0 * FRAC_PI_3, 240.0)).norm() <= 1e-12);
    // Same angle at azimuth 45 degrees (y down): split evenly between u and v.
    let px = kb.project(&point_at(FRAC_PI_3, FRAC_PI_4, 1.0)).unwrap();
    let d = 300.0 * FRAC_PI_3 * FRAC_PI_4.cos();
    assert!((px - Vector2::new(320.0 + d, 240.0 + d)).norm() <= 1e-12);
    // 120 degrees off axis (behind the image plane) along -y: radius fx * 2 pi / 3.
    let px = kb
        .project(&point_at(2.0 * FRAC_PI_3, -FRAC_PI_2, 1.0))
        .unwrap();
    assert!((px - Vector2::new(320.0, 240.0 - 300.0 * 2.0 * FRAC_PI_3)).norm() <= 1e-12);
    // And back: a pixel at radius fx pi / 2 sees a ray perpendicular to the axis.
    let ray = kb
        .unproject(&Vector2::new(320.0 + 300.0 * FRAC_PI_2, 240.0))
        .unwrap();
    assert!((ray - Vector3::x()).norm() <= 1e-15);
    assert_eq!(kb.theta_max_rad(), PI);
}

#[test]
fn fisheye_distortion_polynomial_by_hand() {
    // theta = 0.5, k = [0.1, 0.2, 0.3, 0.4]:
    // theta_d = 0.5 (1 + 0.1/4 + 0.2/16 + 0.3/64 + 0.4/256) = 0.5 * 1.04375 = 0.521875.
    let kb = KannalaBrandt::new(400.0, 410.0, 100.0, 50.0, [0.1, 0.2, 0.3, 0.4]).unwrap();
    let theta_d: f64 = 0.5 * (1.0 + 0.025 + 0.0125 + 0.004_687_5 + 0.001_562_5);
    assert!((theta_d - 0.521_875).abs() <= 1e-15);
    let px = kb.project(&point_at(0.5, 0.0, 1.0)).unwrap();
    assert!((px - Vector2::new(100.0 + 400.0 * 0.521_875, 50.0)).norm() <= 1e-12);
    let px = kb.project(&point_at(0.5, FRAC_PI_2, 1.0)).unwrap();
    assert!((px - Vector2::new(100.0, 50.0 + 410.0 * 0.521_875)).norm() <= 1e-12);
}

#[test]
fn fisheye_monotonic_range_ends_where_the_derivative_vanishes() {
    // k1 = -1: theta_d = theta - theta^3, d/dtheta = 1 - 3 theta^2 = 0 at 1/sqrt(3),
    // where theta_d = (1/sqrt(3)) (2/3).
    let kb = KannalaBrandt::new(200.0, 200.0, 100.0, 100.0, [-1.0, 0.0, 0.0, 0.0]).unwrap();
    let theta_max = 1.0 / 3f64.sqrt();
    assert!((kb.theta_max_rad() - theta_max).abs() <= 1e-12);
    assert!((kb.theta_d_max() - theta_max * 2.0 / 3.0).abs() <= 1e-12);
    assert!(kb.project(&point_at(0.55, 0.3, 1.0)).is_ok());
    assert!(matches!(
        kb.project(&point_at(0.6, 0.3, 1.0)),
        Err(Error::NotProjectable { .. })
    ));
    // Pixels beyond theta_d_max (here 0.3849 * 200 = 77 px from the centre) are refused.
    assert!(kb.unproject(&Vector2::new(100.0 + 76.0, 100.0)).is_ok());
    assert!(matches!(
        kb.unproject(&Vector2::new(100.0 + 78.0, 100.0)),
        Err(Error::NotUnprojectable { .. })
    ));
}

#[test]
fn points_behind_or_at_the_camera_are_errors() {
    let cam = pinhole_camera();
    for p in [
        Vector3::new(0.1, 0.2, 0.0),
        Vector3::new(0.1, 0.2, -1.0),
        Vector3::zeros(),
    ] {
        assert!(matches!(cam.project(&p), Err(Error::NotProjectable { .. })));
        assert!(cam.project_jacobian(&p).is_err());
    }
    let fish = wide_fisheye_camera();
    // theta_max = pi for k = 0: straight behind and the centre are not projectable,
    // but 170 degrees off axis is.
    for p in [Vector3::new(0.0, 0.0, -1.0), Vector3::zeros()] {
        assert!(matches!(
            fish.project(&p),
            Err(Error::NotProjectable { .. })
        ));
    }
    assert!(
        fish.project(&point_at(170f64.to_radians(), 1.0, 1.0))
            .is_ok()
    );
    let circular = circular_camera();
    let CameraModel::KannalaBrandt(kb) = circular.model() else {
        unreachable!()
    };
    let beyond = point_at(kb.theta_max_rad() + 1e-3, 0.0, 1.0);
    assert!(matches!(
        circular.project(&beyond),
        Err(Error::NotProjectable { .. })
    ));
}

/// `project` and `project_jacobian` refuse a point with a NaN or infinite coordinate,
/// naming the coordinate.
fn assert_non_finite_points_are_errors(cam: &Camera) {
    for (i, p) in [
        Vector3::new(f64::NAN, 0.0, 1.0),
        Vector3::new(0.0, f64::INFINITY, 1.0),
        Vector3::new(0.0, 0.0, f64::NEG_INFINITY),
    ]
    .iter()
    .enumerate()
    {
        assert!(matches!(
            cam.project(p),
            Err(Error::NonFinite { what: "point", index }) if index == i
        ));
        assert!(matches!(
            cam.project_jacobian(p),
            Err(Error::NonFinite { .. })
        ));
    }
}

#[test]
fn non_finite_inputs_are_errors() {
    for cam in [pinhole_camera(), wide_fisheye_camera()] {
        assert_non_finite_points_are_errors(&cam);
        assert!(matches!(
            cam.unproject(&Vector2::new(10.0, f64::NAN)),
            Err(Error::NonFinite {
                what: "pixel",
                index: 1
            })
        ));
    }
}

#[test]
fn constructors_validate_their_arguments() {
    let invalid = |r: Result<_, Error>, want: &str| match r {
        Err(Error::InvalidArgument { name, .. }) => assert_eq!(name, want),
        other => panic!("expected InvalidArgument({want}), got {other:?}"),
    };
    invalid(Pinhole::new(0.0, 1.0, 0.0, 0.0).map(|_| ()), "fx");
    invalid(Pinhole::new(-5.0, 1.0, 0.0, 0.0).map(|_| ()), "fx");
    invalid(Pinhole::new(1.0, f64::NAN, 0.0, 0.0).map(|_| ()), "fy");
    invalid(Pinhole::new(1.0, 1.0, f64::INFINITY, 0.0).map(|_| ()), "cx");
    invalid(Pinhole::new(1.0, 1.0, 0.0, f64::NAN).map(|_| ()), "cy");
    invalid(
        KannalaBrandt::new(1.0, 1.0, 0.0, 0.0, [0.0, f64::NAN, 0.0, 0.0]).map(|_| ()),
        "k",
    );
    invalid(
        KannalaBrandt::new(f64::INFINITY, 1.0, 0.0, 0.0, [0.0; 4]).map(|_| ()),
        "fx",
    );
    let pin = Pinhole::new(1.0, 1.0, 0.0, 0.0).unwrap();
    invalid(Camera::new(0, 10, pin).map(|_| ()), "width");
    invalid(Camera::new(10, 0, pin).map(|_| ()), "height");
    invalid(focal_for_hfov(640, PI).map(|_| ()), "hfov_rad");
    invalid(focal_for_hfov(640, 0.0).map(|_| ()), "hfov_rad");
    invalid(focal_for_hfov(640, f64::NAN).map(|_| ()), "hfov_rad");
    invalid(focal_for_hfov(0, 1.0).map(|_| ()), "width_px");
}

#[test]
fn hfov_helpers_agree_with_the_geometry() {
    // 90 degrees over 640 px: half width 320 px at tan(45) = 1.
    assert!((focal_for_hfov(640, FRAC_PI_2).unwrap() - 320.0).abs() <= 1e-12);
    let cam = Camera::pinhole_with_hfov(640, 480, 1.2).unwrap();
    let pin = cam.model().as_pinhole().unwrap();
    assert_eq!((pin.cx(), pin.cy()), (319.5, 239.5));
    assert_eq!(pin.fx(), pin.fy());
    assert!((cam.horizontal_fov_rad().unwrap() - 1.2).abs() <= 1e-12);
    // Equidistant, centred: each edge is (w/2)/fx rad off axis, so hfov = w / fx.
    let kb = KannalaBrandt::new(300.0, 300.0, 319.5, 239.5, [0.0; 4]).unwrap();
    let fish = Camera::new(640, 480, kb).unwrap();
    assert!((fish.horizontal_fov_rad().unwrap() - 640.0 / 300.0).abs() <= 1e-12);
    // The circular fisheye's principal row ends outside its image circle.
    assert!(matches!(
        circular_camera().horizontal_fov_rad(),
        Err(Error::NotUnprojectable { .. })
    ));
    // The wide equidistant one sees 640 / 150 rad > pi along its rows: no pinhole keeps that.
    let wide_fov = wide_fisheye_camera().horizontal_fov_rad().unwrap();
    assert!((wide_fov - 640.0 / 150.0).abs() <= 1e-12, "{wide_fov}");
    assert!(Camera::pinhole_with_hfov(640, 480, wide_fov).is_err());
    assert!(cam.contains(&Vector2::new(-0.5, -0.5)));
    assert!(cam.contains(&Vector2::new(639.49, 479.49)));
    assert!(!cam.contains(&Vector2::new(639.5, 10.0)));
    assert!(!cam.contains(&Vector2::new(10.0, -0.51)));
}

mod undistort;
