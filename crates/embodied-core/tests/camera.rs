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

#[test]
fn non_finite_inputs_are_errors() {
    for cam in [pinhole_camera(), wide_fisheye_camera()] {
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

#[test]
fn undistort_map_between_equal_pinholes_is_the_identity() {
    let cam = pinhole_camera();
    let map = UndistortMap::new(&cam, &cam, None).unwrap();
    assert_eq!((map.width(), map.height()), (640, 480));
    assert_eq!(map.map().len(), 640 * 480);
    assert_eq!(map.valid_count(), 640 * 480);
    // f32 at 640 px has a spacing of 6e-5 px.
    for y in 0..480 {
        for x in 0..640 {
            let [u, v] = map.get(x, y).unwrap();
            assert!((u - x as f32).abs() <= 1e-4 && (v - y as f32).abs() <= 1e-4);
        }
    }
    let same = UndistortMap::new(&cam, &cam, Some(&Rotation3::identity())).unwrap();
    assert_eq!(same, map);
    assert_eq!(map.get(640, 0), None);
    assert_eq!(map.get(0, 480), None);
}

#[test]
fn undistort_map_with_a_rotation_about_y_shifts_the_centre_by_fx_tan() {
    // target_from_source = Ry(0.1): the target's optical axis is the source ray
    // Ry(-0.1) z = (-sin 0.1, 0, cos 0.1), at u = cx - fx tan 0.1.
    let cam = Camera::new(641, 481, Pinhole::new(500.0, 500.0, 320.0, 240.0).unwrap()).unwrap();
    let r = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.1);
    let map = UndistortMap::new(&cam, &cam, Some(&r)).unwrap();
    let [u, v] = map.get(320, 240).unwrap();
    assert!((f64::from(u) - (320.0 - 500.0 * 0.1f64.tan())).abs() <= 1e-4);
    assert!((f64::from(v) - 240.0).abs() <= 1e-4);
}

#[test]
fn fisheye_to_pinhole_map_sends_each_ray_to_the_same_ray() {
    let source = circular_camera();
    let target = Camera::pinhole_with_hfov(320, 240, 100f64.to_radians()).unwrap();
    let rotations = [None, Some(so3::exp(&Vector3::new(0.05, -0.1, 0.2)))];
    for target_from_source in rotations {
        let map = UndistortMap::new(&source, &target, target_from_source.as_ref()).unwrap();
        // 100 degrees is well inside the circular fisheye's range: every target pixel has a source.
        assert_eq!(map.valid_count(), 320 * 240);
        let source_from_target = target_from_source.map_or(Rotation3::identity(), |r| r.inverse());
        for y in (0..240).step_by(7) {
            for x in (0..320).step_by(5) {
                let [u, v] = map.get(x, y).unwrap();
                let s = Vector2::new(f64::from(u), f64::from(v));
                assert!(source.contains(&s));
                let seen = source.unproject(&s).unwrap();
                let want = source_from_target
                    * target.unproject(&Vector2::new(x as f64, y as f64)).unwrap();
                // f32 map entries (~6e-5 px at 800 px) over fx ~ 286 px: ~2e-7 rad.
                let angle = seen.cross(&want).norm().atan2(seen.dot(&want));
                assert!(angle <= 1e-6, "({x}, {y}): {angle:e} rad");
            }
        }
    }
}

#[test]
fn undistort_map_marks_rays_outside_the_source_model_as_nan() {
    // The source model ends at 1/sqrt(3) rad (33 degrees); a 120-degree target sees past it.
    let kb = KannalaBrandt::new(200.0, 200.0, 99.5, 99.5, [-1.0, 0.0, 0.0, 0.0]).unwrap();
    let source = Camera::new(200, 200, kb).unwrap();
    let target = Camera::pinhole_with_hfov(101, 101, 120f64.to_radians()).unwrap();
    let map = UndistortMap::new(&source, &target, None).unwrap();
    assert!(map.get(50, 50).is_some());
    assert!(map.get(0, 50).is_none());
    assert!(map.map()[50].iter().all(|c| c.is_nan())); // pixel (50, 0)
    let valid = map.valid_count();
    assert!(valid > 0 && valid < 101 * 101);
    // Exactly the pixels whose target ray is inside theta_max are valid.
    let theta_max = 1.0 / 3f64.sqrt();
    for y in 0..101 {
        for x in 0..101 {
            let ray = target.unproject(&Vector2::new(x as f64, y as f64)).unwrap();
            let theta = ray.z.acos();
            if theta < theta_max - 1e-9 {
                assert!(map.get(x, y).is_some(), "({x}, {y}) at {theta} rad");
            } else if theta > theta_max + 1e-9 {
                assert!(map.get(x, y).is_none(), "({x}, {y}) at {theta} rad");
            }
        }
    }
}

#[test]
fn undistort_map_apply_resamples_a_ramp_and_checks_sizes() {
    use embodied_core::image::Image;
    // Bilinear sampling is exact on a ramp, so the output is the ramp at the source pixel.
    let cam = Camera::new(641, 481, Pinhole::new(500.0, 500.0, 320.0, 240.0).unwrap()).unwrap();
    let ramp = |u: f64, v: f64| (0.001 * u + 0.0005 * v + 0.1) as f32;
    let source = Image::from_fn(641, 481, |x, y| ramp(x as f64, y as f64)).unwrap();
    // Identity: the image itself.
    let same = UndistortMap::new(&cam, &cam, None)
        .unwrap()
        .apply(&source, -1.0)
        .unwrap();
    for (a, b) in same.as_slice().iter().zip(source.as_slice()) {
        assert!((a - b).abs() <= 1e-6);
    }
    // Rotated by Ry(0.1): the centre reads the source at u = cx - fx tan 0.1 (see above);
    // the left columns look past the source's left edge and get the fill value.
    let r = Rotation3::from_axis_angle(&Vector3::y_axis(), 0.1);
    let map = UndistortMap::new(&cam, &cam, Some(&r)).unwrap();
    assert_eq!(map.source_dimensions(), (641, 481));
    let out = map.apply(&source, -1.0).unwrap();
    let centre = out.get(320, 240).unwrap();
    assert!((centre - ramp(320.0 - 500.0 * 0.1f64.tan(), 240.0)).abs() <= 1e-5);
    assert_eq!(out.get(0, 240), Some(-1.0));
    // Sizes are checked.
    let small = Image::new(10, 10, 0.0f32).unwrap();
    assert!(matches!(
        map.apply(&small, 0.0),
        Err(Error::DimensionMismatch { .. })
    ));
    let mut wrong_out = Image::new(5, 5, 0.0f32).unwrap();
    assert!(matches!(
        map.apply_into(&source, 0.0, &mut wrong_out),
        Err(Error::DimensionMismatch { .. })
    ));
}

/// `apply_into` (cached taps) gives exactly `Image::sample_bilinear` at every entry
/// (clamped within the rounding slack), the fill where that is `None`, on a fisheye-to-
/// pinhole map with invalid corners, twice (the cache built, then reused), and on a
/// one-pixel-high source.
#[test]
fn undistort_map_apply_equals_bilinear_sampling_at_the_entries() {
    use embodied_core::image::Image;
    let kb = KannalaBrandt::new(100.0, 100.0, 79.5, 44.5, [0.05, -0.02, 0.005, -0.001]).unwrap();
    let source = Camera::new(160, 90, kb).unwrap();
    let target = Camera::pinhole_with_hfov(150, 84, 85f64.to_radians()).unwrap();
    let map = UndistortMap::new(&source, &target, None).unwrap();
    let mut state = 12345u64;
    let img = Image::from_fn(160, 90, |_, _| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 40) as f32 / (1u64 << 24) as f32
    })
    .unwrap();
    let want = |u: f32, v: f32| {
        let c = |c: f32, max: f32| {
            if (-1e-3..=max + 1e-3).contains(&c) {
                c.clamp(0.0, max)
            } else {
                c
            }
        };
        img.sample_bilinear(c(u, 159.0), c(v, 89.0)).unwrap_or(-1.0)
    };
    let mut out = Image::new(150, 84, 0.0f32).unwrap();
    for _ in 0..2 {
        map.apply_into(&img, -1.0, &mut out).unwrap();
        let mut filled = 0;
        for (o, &[u, v]) in out.as_slice().iter().zip(map.map()) {
            assert_eq!(o.to_bits(), want(u, v).to_bits(), "entry ({u}, {v})");
            filled += usize::from(*o == -1.0);
        }
        assert!(filled > 0 && filled < 150 * 84 / 2, "{filled} filled");
    }
    // A 1-pixel-high source: the cell is the row itself (no row below).
    let line = Camera::new(20, 1, Pinhole::new(10.0, 10.0, 9.5, 0.0).unwrap()).unwrap();
    let map = UndistortMap::new(&line, &line, None).unwrap();
    let img = Image::from_fn(20, 1, |x, _| x as f32).unwrap();
    let out = map.apply(&img, -1.0).unwrap();
    for (o, &[u, v]) in out.as_slice().iter().zip(map.map()) {
        assert_eq!(
            Some(*o),
            img.sample_bilinear(u.clamp(0.0, 19.0), v.clamp(0.0, 0.0))
        );
    }
}

#[test]
fn radtan_validity_radius_is_where_the_model_folds() {
    // Radial only: d(r radial)/dr = 1 - 1.2 r^2 vanishes at 1/sqrt(1.2).
    let m = RadTan::new(400.0, 400.0, 0.0, 0.0, [-0.4, 0.0, 0.0, 0.0, 0.0]).unwrap();
    assert!(
        (m.r_max() - 1.0 / 1.2f64.sqrt()).abs() <= 1e-12,
        "{}",
        m.r_max()
    );
    assert!((m.theta_max_rad() - m.r_max().atan()).abs() <= 1e-15);
    // k2 and k3 enter as 5 k2 r^4 and 7 k3 r^6: k3 = -1/7 folds at r = 1.
    let m = RadTan::new(1.0, 1.0, 0.0, 0.0, [0.0, 0.0, 0.0, 0.0, -1.0 / 7.0]).unwrap();
    assert!((m.r_max() - 1.0).abs() <= 1e-12, "{}", m.r_max());
    // Tangential only: the margin 1 - 6 sqrt(p1^2 + p2^2) r ends at 1 / (6 * 0.05).
    let m = RadTan::new(1.0, 1.0, 0.0, 0.0, [0.0, 0.0, 0.03, 0.04, 0.0]).unwrap();
    assert!((m.r_max() - 1.0 / 0.3).abs() <= 1e-12, "{}", m.r_max());
    // No fold: all zero, or radial terms that only grow.
    for d in [[0.0; 5], [0.1, 0.01, 0.0, 0.0, 0.001]] {
        let m = RadTan::new(1.0, 1.0, 0.0, 0.0, d).unwrap();
        assert_eq!(m.r_max(), f64::INFINITY);
        assert_eq!(m.theta_max_rad(), FRAC_PI_2);
    }
    // The folding camera: points just inside project, just outside do not.
    let m = folding_radtan();
    assert!(
        m.r_max() < 1.0 / 1.2f64.sqrt() && m.r_max() > 0.85,
        "{}",
        m.r_max()
    );
    let inside = Vector3::new(0.999 * m.r_max(), 0.0, 1.0);
    assert!(m.project(&inside).is_ok());
    assert!(m.project_jacobian(&inside).is_ok());
    for beyond in [
        Vector3::new(1.001 * m.r_max(), 0.0, 1.0),
        Vector3::new(0.0, -3.0 * m.r_max(), 2.0),
        Vector3::new(1.0, 0.0, 1e-300),
    ] {
        assert!(matches!(
            m.project(&beyond),
            Err(Error::NotProjectable { .. })
        ));
        assert!(matches!(
            m.project_jacobian(&beyond),
            Err(Error::NotProjectable { .. })
        ));
    }
    // Pixels beyond the image of the validity disk are refused: the distorted radius
    // along +x is at most 0.609 (244 px); 0.7 (280 px) and 2.0 are out.
    for rd in [0.7, 2.0, 100.0] {
        let px = Vector2::new(319.5 + 400.0 * rd, 239.5);
        assert!(matches!(
            m.unproject(&px),
            Err(Error::NotUnprojectable { .. })
        ));
    }
}

#[test]
fn radtan_with_zero_coefficients_is_the_pinhole() {
    let pin = Pinhole::new(500.0, 480.0, 322.7, 236.1).unwrap();
    let rt = RadTan::new(500.0, 480.0, 322.7, 236.1, [0.0; 5]).unwrap();
    for i in 0..30 {
        let t = f64::from(i);
        let p = point_at(t / 30.0 * 1.3, t * 2.399, 10f64.powf((t * 0.37).sin()));
        let (a, ja) = pin.project_jacobian(&p).unwrap();
        let (b, jb) = rt.project_jacobian(&p).unwrap();
        assert!((a - b).norm() <= 1e-12 * a.norm(), "{p:?}");
        assert!((ja - jb).norm() <= 1e-12 * ja.norm(), "{p:?}");
        assert!((rt.unproject(&a).unwrap() - pin.unproject(&a).unwrap()).norm() <= 1e-15);
    }
    // A distorted model is never a pinhole, even with zero coefficients.
    let cam = Camera::new(640, 480, rt).unwrap();
    assert_eq!(cam.model().pinhole_k(), None);
    assert!(cam.model().as_pinhole().is_none());
    assert_eq!(cam.model().k_matrix(), pin.k_matrix());
    assert_eq!(rt.k_matrix(), pin.k_matrix());
    let hfov = cam.horizontal_fov_rad().unwrap();
    let want = Camera::new(640, 480, pin)
        .unwrap()
        .horizontal_fov_rad()
        .unwrap();
    assert!((hfov - want).abs() <= 1e-14);
}

#[test]
fn radtan_projects_by_hand_computed_values() {
    // (0.6, -0.4, 2): x = 0.3, y = -0.2, r^2 = 0.13; k1 = 0.1, p1 = 0.01:
    // radial = 1.013, xd = 0.3039 + 2 (0.01)(0.3)(-0.2) = 0.3027,
    // yd = -0.2026 + 0.01 (0.13 + 0.08) = -0.2005;
    // u = 400 xd + 100 = 221.08, v = 410 yd + 50 = -32.205.
    let m = RadTan::new(400.0, 410.0, 100.0, 50.0, [0.1, 0.0, 0.01, 0.0, 0.0]).unwrap();
    let px = m.project(&Vector3::new(0.6, -0.4, 2.0)).unwrap();
    assert!(
        (px - Vector2::new(221.08, -32.205)).norm() <= 1e-12,
        "{px:?}"
    );

    // All five coefficients, against the formula evaluated here.
    let d = [-0.21, 0.05, 0.0031, -0.0017, 0.012];
    let m = RadTan::new(610.0, 605.0, 330.0, 250.0, d).unwrap();
    assert_eq!(m.coefficients(), d);
    assert_eq!(m.radial_coefficients(), [-0.21, 0.05, 0.012]);
    assert_eq!(m.tangential_coefficients(), [0.0031, -0.0017]);
    let [k1, k2, p1, p2, k3] = d;
    for p in [
        Vector3::new(0.3, -0.45, 1.2),
        Vector3::new(-2.0, 1.0, 5.0),
        Vector3::new(0.0, 0.0, 3.0),
    ] {
        let (x, y) = (p.x / p.z, p.y / p.z);
        let r2 = x * x + y * y;
        let radial = 1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        let want = Vector2::new(610.0 * xd + 330.0, 605.0 * yd + 250.0);
        assert!((m.project(&p).unwrap() - want).norm() <= 1e-11, "{p:?}");
        // And back to the bearing.
        let ray = m.unproject(&want).unwrap();
        assert!((ray - p / p.norm()).norm() <= 1e-14, "{p:?}");
    }
    // The principal point sees the optical axis.
    assert_eq!(
        m.unproject(&Vector2::new(330.0, 250.0)).unwrap(),
        Vector3::z()
    );
}

#[test]
fn radtan_errors_on_points_behind_non_finite_input_and_bad_arguments() {
    let cam = radtan_camera();
    for p in [
        Vector3::new(0.1, 0.2, 0.0),
        Vector3::new(0.1, 0.2, -1.0),
        Vector3::new(0.0, 0.0, -1.0),
        Vector3::zeros(),
    ] {
        assert!(matches!(cam.project(&p), Err(Error::NotProjectable { .. })));
        assert!(matches!(
            cam.project_jacobian(&p),
            Err(Error::NotProjectable { .. })
        ));
    }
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
    for (i, px) in [
        Vector2::new(f64::NAN, 10.0),
        Vector2::new(10.0, f64::NEG_INFINITY),
    ]
    .iter()
    .enumerate()
    {
        assert!(matches!(
            cam.unproject(px),
            Err(Error::NonFinite { what: "pixel", index }) if index == i
        ));
    }
    let invalid = |r: Result<RadTan, Error>, want: &str| match r {
        Err(Error::InvalidArgument { name, .. }) => assert_eq!(name, want),
        other => panic!("expected InvalidArgument({want}), got {other:?}"),
    };
    invalid(RadTan::new(0.0, 1.0, 0.0, 0.0, [0.0; 5]), "fx");
    invalid(RadTan::new(1.0, -1.0, 0.0, 0.0, [0.0; 5]), "fy");
    invalid(RadTan::new(1.0, 1.0, f64::NAN, 0.0, [0.0; 5]), "cx");
    invalid(RadTan::new(1.0, 1.0, 0.0, f64::INFINITY, [0.0; 5]), "cy");
    match RadTan::new(1.0, 1.0, 0.0, 0.0, [0.0, 0.0, f64::NAN, 0.0, 0.0]) {
        Err(e @ Error::InvalidArgument { name: "d", .. }) => {
            assert!(e.to_string().contains("p1"), "{e}");
        }
        other => panic!("expected InvalidArgument(d), got {other:?}"),
    }
}

#[test]
fn radtan_to_pinhole_map_sends_each_ray_to_the_same_ray() {
    let source = radtan_camera();
    let target = Camera::pinhole_with_hfov(320, 240, 60f64.to_radians()).unwrap();
    let rotations = [None, Some(so3::exp(&Vector3::new(0.02, -0.03, 0.1)))];
    for target_from_source in rotations {
        let map = UndistortMap::new(&source, &target, target_from_source.as_ref()).unwrap();
        // 60 degrees is inside the source's validity radius: every target pixel has a source.
        assert_eq!(map.valid_count(), 320 * 240);
        let source_from_target = target_from_source.map_or(Rotation3::identity(), |r| r.inverse());
        for y in (0..240).step_by(7) {
            for x in (0..320).step_by(5) {
                let [u, v] = map.get(x, y).unwrap();
                let s = Vector2::new(f64::from(u), f64::from(v));
                assert!(source.contains(&s), "({x}, {y}) -> {s:?}");
                let seen = source.unproject(&s).unwrap();
                let want = source_from_target
                    * target.unproject(&Vector2::new(x as f64, y as f64)).unwrap();
                // f32 map entries (~6e-5 px at 640 px) over fx ~ 500 px: ~1e-7 rad.
                let angle = seen.cross(&want).norm().atan2(seen.dot(&want));
                assert!(angle <= 1e-6, "({x}, {y}): {angle:e} rad");
            }
        }
    }
    // A target wider than the folding source's validity radius gets NaN beyond it.
    let source = folding_radtan_camera();
    let target = Camera::pinhole_with_hfov(101, 101, 120f64.to_radians()).unwrap();
    let map = UndistortMap::new(&source, &target, None).unwrap();
    assert!(map.get(50, 50).is_some());
    assert!(map.get(0, 0).is_none());
}

/// A box-downsampled image's pixel `x1` covers full-resolution pixels whose mean is `x0`,
/// with `x1 = (x0 - (f - 1) / 2) / f`: the downsampled model must project every ray there.
#[test]
fn box_downsampled_model_projects_where_the_box_filter_puts_the_pixel() {
    let models = [
        CameraModel::Pinhole(Pinhole::new(600.0, 610.0, 639.5, 359.5).unwrap()),
        CameraModel::KannalaBrandt(
            KannalaBrandt::new(285.7, 285.9, 421.3, 402.8, [0.02, -0.005, -0.008, 0.0]).unwrap(),
        ),
    ];
    for model in &models {
        for f in [1usize, 2, 4] {
            let small = model.box_downsampled(f).unwrap();
            for ray in [
                Vector3::new(0.0, 0.0, 1.0),
                Vector3::new(0.3, -0.2, 1.0),
                Vector3::new(-0.5, 0.4, 0.8),
            ] {
                let full = model.project(&ray).unwrap();
                let expect = (full - Vector2::repeat((f as f64 - 1.0) / 2.0)) / f as f64;
                let got = small.project(&ray).unwrap();
                assert!((got - expect).norm() < 1e-9, "f {f}: {got} vs {expect}");
            }
        }
    }
    assert!(models[0].box_downsampled(0).is_err());
}
