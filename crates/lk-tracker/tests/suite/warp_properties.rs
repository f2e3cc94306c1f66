//! One generic property suite run for every warp (Sophus's `LieGroupTests` style):
//! evaluation against the 3x3 matrix, composition and inversion against matrix products
//! and inverses, the inverse-compositional update against `W o W(delta)^-1` in matrices,
//! the analytic Jacobian at identity against finite differences, parameter round trips,
//! pyramid scaling, and the f32 hot-loop map against the f64 one.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::camera::Pinhole;
use embodied_core::so3;
use lk_tracker::{
    Affine, Error, Homography, HomographyGeometry, Rect, Rotation, Translation, Warp,
};
use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;

/// Test points spread over a 320 x 240 frame.
const POINTS: [(f64, f64); 5] = [
    (0.0, 0.0),
    (319.0, 0.0),
    (160.0, 120.0),
    (17.5, 203.25),
    (290.0, 239.0),
];

fn dehomog(m: &Matrix3<f64>, x: f64, y: f64) -> (f64, f64) {
    let p = m * Vector3::new(x, y, 1.0);
    (p.x / p.z, p.y / p.z)
}

fn close(a: (f64, f64), b: (f64, f64), tol: f64) -> bool {
    (a.0 - b.0).abs() <= tol && (a.1 - b.1).abs() <= tol
}

/// The suite. `a`, `b` are warps with the same geometry, `delta` a small increment.
fn check_warp<W: Warp>(a: &W, b: &W, delta: &[f64]) {
    let g = a.geometry();
    let tol = 1e-7;
    let ma = a.to_matrix().expect("all four warps have a matrix");
    let mb = b.to_matrix().unwrap();

    // Identity.
    let id = W::identity(g);
    assert!(
        id.params().iter().all(|p| p.abs() < 1e-12),
        "identity params"
    );
    for &(x, y) in &POINTS {
        assert!(
            close(id.apply_f64(x, y), (x, y), 1e-9),
            "identity moves ({x}, {y})"
        );
    }

    // apply_f64 == the matrix; apply (f32) close to it.
    for &(x, y) in &POINTS {
        let e = dehomog(&ma, x, y);
        assert!(
            close(a.apply_f64(x, y), e, tol),
            "apply_f64 vs matrix at ({x}, {y})"
        );
        let (u, v) = a.apply(x as f32, y as f32);
        assert!(
            close((f64::from(u), f64::from(v)), e, 2e-3),
            "f32 apply {u}, {v} vs {e:?}"
        );
    }

    // Corners of a rectangle, mapped.
    let r = Rect::new(10, 20, 100, 50);
    for (m, c) in a.warp_corners(&r).iter().zip(r.corners()) {
        assert!(
            close((m[0], m[1]), dehomog(&ma, c[0], c[1]), tol),
            "warp_corners"
        );
    }

    // Parameter round trip.
    let p = a.params();
    assert_eq!(p.len(), W::NUM_PARAMS);
    let a2 = W::from_params(g, &p).unwrap();
    for (u, v) in a2.params().iter().zip(&p) {
        assert!(
            (u - v).abs() < 1e-8 * (1.0 + v.abs()),
            "round trip {u} vs {v}"
        );
    }

    // Composition: (a o b)(x) = a(b(x)) = (Ma Mb) x.
    let ab = a.compose(b).unwrap();
    let mab = ma * mb;
    for &(x, y) in &POINTS {
        let (bx, by) = b.apply_f64(x, y);
        assert!(
            close(ab.apply_f64(x, y), a.apply_f64(bx, by), 1e-6),
            "compose"
        );
        assert!(
            close(ab.apply_f64(x, y), dehomog(&mab, x, y), 1e-6),
            "compose vs matrix"
        );
    }

    // Inverse: a o a^-1 = identity, and a^-1 ~ Ma^-1.
    let ai = a.inverse().unwrap();
    let mai = ma.try_inverse().unwrap();
    let aai = a.compose(&ai).unwrap();
    for &(x, y) in &POINTS {
        assert!(close(aai.apply_f64(x, y), (x, y), 1e-6), "a o a^-1");
        assert!(
            close(ai.apply_f64(x, y), dehomog(&mai, x, y), 1e-6),
            "inverse vs matrix"
        );
    }

    // Inverse-compositional update: W <- W o W(delta)^-1.
    let inc = W::from_params(g, delta).unwrap();
    let expected = ma * inc.to_matrix().unwrap().try_inverse().unwrap();
    let mut c = a.clone();
    c.compose_inverse_increment(delta).unwrap();
    for &(x, y) in &POINTS {
        assert!(
            close(c.apply_f64(x, y), dehomog(&expected, x, y), 1e-6),
            "IC update"
        );
    }

    // Jacobian at identity vs central finite differences of from_params.
    let h = 1e-5;
    for &(x, y) in &POINTS {
        let j = a.d_warp_d_params_at_identity(x, y);
        for k in 0..W::NUM_PARAMS {
            let mut pp = vec![0.0; W::NUM_PARAMS];
            pp[k] = h;
            let (xp, yp) = W::from_params(g, &pp).unwrap().apply_f64(x, y);
            pp[k] = -h;
            let (xm, ym) = W::from_params(g, &pp).unwrap().apply_f64(x, y);
            let fd = ((xp - xm) / (2.0 * h), (yp - ym) / (2.0 * h));
            let scale = 1.0 + fd.0.abs().max(fd.1.abs());
            assert!(
                close((j[(0, k)], j[(1, k)]), fd, 1e-5 * scale),
                "dW/dp[{k}] at ({x}, {y}): analytic ({}, {}) vs fd {fd:?}",
                j[(0, k)],
                j[(1, k)]
            );
        }
        for k in W::NUM_PARAMS..lk_tracker::MAX_WARP_PARAMS {
            assert_eq!(
                (j[(0, k)], j[(1, k)]),
                (0.0, 0.0),
                "unused Jacobian column {k}"
            );
        }
    }

    // Scaling to a pyramid level: scaled(f)(f x) = f a(x), and back.
    for f in [0.5, 0.25, 2.0] {
        let s = a.scaled(f).unwrap();
        for &(x, y) in &POINTS {
            let (u, v) = a.apply_f64(x, y);
            assert!(
                close(s.apply_f64(f * x, f * y), (f * u, f * v), 1e-6),
                "scaled({f})"
            );
        }
        let back = s.scaled(1.0 / f).unwrap();
        for (u, v) in back.params().iter().zip(&p) {
            assert!((u - v).abs() < 1e-8 * (1.0 + v.abs()), "scale round trip");
        }
    }
    assert!(matches!(a.scaled(0.0), Err(Error::InvalidParameter { .. })));

    // Wrong parameter counts and NaN are errors, not panics.
    let long = vec![0.0; W::NUM_PARAMS + 1];
    assert!(matches!(
        W::from_params(g, &long),
        Err(Error::ParamCount { .. })
    ));
    assert!(matches!(
        a.clone().compose_inverse_increment(&long),
        Err(Error::ParamCount { .. })
    ));
    let mut nan = vec![0.0; W::NUM_PARAMS];
    nan[0] = f64::NAN;
    assert!(matches!(
        W::from_params(g, &nan),
        Err(Error::NonFinite { .. })
    ));
}

fn rect() -> Rect {
    Rect::new(32, 24, 256, 192)
}

fn camera() -> Pinhole {
    Pinhole::new(250.0, 240.0, 159.5, 119.5).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn translation_suite(a in prop::array::uniform2(-20.0f64..20.0),
                         b in prop::array::uniform2(-20.0f64..20.0),
                         d in prop::array::uniform2(-1.0f64..1.0)) {
        let wa = Translation::from_params(&(), &a).unwrap();
        let wb = Translation::from_params(&(), &b).unwrap();
        check_warp(&wa, &wb, &d);
    }

    #[test]
    fn affine_suite(a in prop::array::uniform6(-0.2f64..0.2), ta in prop::array::uniform2(-20.0f64..20.0),
                    b in prop::array::uniform6(-0.2f64..0.2),
                    d in prop::array::uniform6(-0.01f64..0.01)) {
        let mut pa = a.to_vec();
        pa[4] = ta[0];
        pa[5] = ta[1];
        let wa = Affine::from_params(&(), &pa).unwrap();
        let wb = Affine::from_params(&(), &b).unwrap();
        check_warp(&wa, &wb, &d);
    }

    #[test]
    fn homography_suite(a in prop::array::uniform8(-12.0f64..12.0),
                        b in prop::array::uniform8(-12.0f64..12.0),
                        d in prop::array::uniform8(-1.0f64..1.0)) {
        let g = HomographyGeometry::from_rect(&rect()).unwrap();
        let wa = Homography::from_params(&g, &a).unwrap();
        let wb = Homography::from_params(&g, &b).unwrap();
        // Its parameters are the corner displacements.
        for (c, (w, p)) in g.corners().iter().zip(wa.warped_corners().iter().zip(a.chunks(2))) {
            prop_assert!((w[0] - c[0] - p[0]).abs() < 1e-8 && (w[1] - c[1] - p[1]).abs() < 1e-8);
        }
        check_warp(&wa, &wb, &d);
    }

    #[test]
    fn rotation_suite(a in prop::array::uniform3(-0.3f64..0.3),
                      b in prop::array::uniform3(-0.3f64..0.3),
                      d in prop::array::uniform3(-0.01f64..0.01)) {
        let cam = camera();
        let wa = Rotation::from_params(&cam, &a).unwrap();
        let wb = Rotation::from_params(&cam, &b).unwrap();
        // K R K^-1, and the update is R exp(d)^T on the rotation itself.
        let r = so3::exp(&Vector3::from_column_slice(&a));
        let m = cam.k_matrix() * r.matrix() * cam.k_inv_matrix();
        prop_assert!((wa.to_matrix().unwrap() - m).norm() < 1e-9 * m.norm());
        let mut c = wa.clone();
        c.compose_inverse_increment(&d).unwrap();
        let expected = r * so3::exp(&Vector3::from_column_slice(&d)).inverse();
        prop_assert!((c.rotation().matrix() - expected.matrix()).norm() < 1e-12);
        check_warp(&wa, &wb, &d);
    }
}

#[test]
fn rotations_with_different_intrinsics_do_not_compose() {
    let a = Rotation::identity(&camera());
    let b = Rotation::identity(&Pinhole::new(100.0, 100.0, 50.0, 50.0).unwrap());
    assert!(matches!(a.compose(&b), Err(Error::GeometryMismatch { .. })));
}

#[test]
fn degenerate_homography_corners_are_an_error() {
    let collinear = [[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [0.0, 10.0]];
    assert!(matches!(
        HomographyGeometry::new(collinear),
        Err(Error::DegenerateWarp { .. })
    ));
    let g = HomographyGeometry::from_rect(&rect()).unwrap();
    // Collapsing the quadrilateral: every corner onto the first.
    let c = g.corners();
    let collapse: Vec<f64> = c
        .iter()
        .flat_map(|p| [c[0][0] - p[0], c[0][1] - p[1]])
        .collect();
    assert!(Homography::from_params(&g, &collapse).is_err());
    assert!(matches!(
        HomographyGeometry::from_rect(&Rect::new(0, 0, 0, 5)),
        Err(Error::EmptyRect { .. })
    ));
}

#[test]
fn singular_affine_has_no_inverse() {
    let a = Affine::from_rows([[1.0, 2.0, 0.0], [2.0, 4.0, 0.0]]).unwrap();
    assert!(matches!(a.inverse(), Err(Error::DegenerateWarp { .. })));
}

#[test]
fn strain_is_the_norm_of_the_corner_displacements() {
    // (4.1): L_strain = sqrt(sum |p_i - p_i(t0)|^2).
    let g = HomographyGeometry::from_rect(&rect()).unwrap();
    let p = [3.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let h = Homography::from_params(&g, &p).unwrap();
    assert!((h.corner_displacement_norm() - 5.0).abs() < 1e-9);
}
