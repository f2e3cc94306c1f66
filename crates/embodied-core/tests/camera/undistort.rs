//! Undistortion maps: identities, rotations, fisheye-to-pinhole rays, invalid rays, resampling.

use super::*;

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

/// Every sampled pixel of the `320 x 240` target maps to a source pixel whose ray is the
/// target pixel's ray (rotated by `target_from_source`), for no rotation and for `rotation`.
fn assert_map_sends_each_ray_to_the_same_ray(
    source: &Camera,
    target: &Camera,
    rotation: Vector3<f64>,
) {
    let rotations = [None, Some(so3::exp(&rotation))];
    for target_from_source in rotations {
        let map = UndistortMap::new(source, target, target_from_source.as_ref()).unwrap();
        // The target's field of view is inside the source's range: every target pixel has a
        // source.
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
                // f32 map entries (~6e-5 px at 800 px) over fx >= 286 px: ~2e-7 rad.
                let angle = seen.cross(&want).norm().atan2(seen.dot(&want));
                assert!(angle <= 1e-6, "({x}, {y}): {angle:e} rad");
            }
        }
    }
}

#[test]
fn fisheye_to_pinhole_map_sends_each_ray_to_the_same_ray() {
    // 100 degrees is well inside the circular fisheye's range.
    let target = Camera::pinhole_with_hfov(320, 240, 100f64.to_radians()).unwrap();
    assert_map_sends_each_ray_to_the_same_ray(
        &circular_camera(),
        &target,
        Vector3::new(0.05, -0.1, 0.2),
    );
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
    assert_non_finite_points_are_errors(&cam);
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
    // 60 degrees is inside the source's validity radius.
    let target = Camera::pinhole_with_hfov(320, 240, 60f64.to_radians()).unwrap();
    assert_map_sends_each_ray_to_the_same_ray(
        &radtan_camera(),
        &target,
        Vector3::new(0.02, -0.03, 0.1),
    );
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
