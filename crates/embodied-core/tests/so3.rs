//! Property and known-value tests of `embodied_core::so3`, on seeded ChaCha random
//! rotations. Truths come from outside the module: nalgebra's axis-angle and quaternion
//! constructors, power series of the matrix exponential and of the Jacobians, and
//! central finite differences.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::{FRAC_PI_2, PI};

use embodied_core::Error;
use embodied_core::so3::{self, f32 as so3f};
use nalgebra::{Matrix3, Quaternion, Rotation3, Unit, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const EPS: f64 = f64::EPSILON;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn unit_vector(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let n = v.norm();
        if n > 0.1 && n <= 1.0 {
            return v / n;
        }
    }
}

/// Uniform random unit quaternion (Shoemake, Graphics Gems III), built with nalgebra.
fn random_quat(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let (t2, t3) = (2.0 * PI * u2, 2.0 * PI * u3);
    UnitQuaternion::new_normalize(Quaternion::new(
        b * t3.cos(),
        a * t2.sin(),
        a * t2.cos(),
        b * t3.sin(),
    ))
}

/// log-uniform in [lo, hi].
fn log_uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    (rng.random_range(lo.ln()..hi.ln())).exp()
}

/// Rotation angles that cover the interior, the neighbourhood of 0 and that of pi:
/// deltas 1e-9 .. 1e-3 from each end.
fn test_angles(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    let mut out = Vec::new();
    for _ in 0..n {
        out.push(rng.random_range(1e-3..PI - 1e-3));
        out.push(log_uniform(rng, 1e-9, 1e-3));
        out.push(PI - log_uniform(rng, 1e-9, 1e-3));
    }
    out
}

/// exp(A) by scaling and squaring a 30-term Taylor series: an independent truth.
fn expm(a: &Matrix3<f64>) -> Matrix3<f64> {
    let norm = a.norm();
    let mut s = 0;
    while norm / f64::from(1u32 << s) > 0.25 {
        s += 1;
    }
    let b = a / f64::from(1u32 << s);
    let mut term = Matrix3::identity();
    let mut sum = Matrix3::identity();
    for k in 1..30 {
        term = term * b / f64::from(k);
        sum += term;
    }
    for _ in 0..s {
        sum = sum * sum;
    }
    sum
}

/// J_l(phi) = sum_n hat(phi)^n / (n + 1)!, by its power series.
fn left_jacobian_series(phi: &Vector3<f64>) -> Matrix3<f64> {
    let k = so3::hat(phi);
    let mut term = Matrix3::identity();
    let mut sum = Matrix3::identity();
    for n in 1..60 {
        term = term * k / f64::from(n + 1);
        sum += term;
    }
    sum
}

fn max_abs(m: &Matrix3<f64>) -> f64 {
    m.iter().fold(0.0, |acc: f64, x| acc.max(x.abs()))
}

#[test]
fn hat_is_the_cross_product_and_vee_inverts_it() {
    let mut r = rng(1);
    for _ in 0..200 {
        let a = unit_vector(&mut r) * r.random_range(0.0..10.0);
        let b = unit_vector(&mut r) * r.random_range(0.0..10.0);
        let scale = a.norm() * b.norm() + 1.0;
        assert!((so3::hat(&a) * b - a.cross(&b)).norm() <= 8.0 * EPS * scale);
        assert!((so3::hat(&a) + so3::hat(&a).transpose()).norm() == 0.0);
        assert!((so3::vee(&so3::hat(&a)) - a).norm() <= 4.0 * EPS * a.norm());
    }
}

#[test]
fn exp_of_quarter_turn_about_z_maps_x_to_y() {
    let r = so3::exp(&Vector3::new(0.0, 0.0, FRAC_PI_2));
    assert!((r * Vector3::x() - Vector3::y()).norm() < 4.0 * EPS);
    assert!((r * Vector3::y() + Vector3::x()).norm() < 4.0 * EPS);
}

#[test]
fn exp_matches_the_matrix_exponential_series() {
    let mut r = rng(2);
    for angle in test_angles(&mut r, 100) {
        let phi = unit_vector(&mut r) * angle;
        let truth = expm(&so3::hat(&phi));
        let got = *so3::exp(&phi).matrix();
        // Both are O(1) matrices; scaling and squaring loses a few eps per squaring.
        assert!(
            max_abs(&(got - truth)) <= 64.0 * EPS,
            "angle {angle}: {}",
            max_abs(&(got - truth))
        );
        let q = so3::exp_quat(&phi).to_rotation_matrix();
        assert!(max_abs(&(q.matrix() - truth)) <= 64.0 * EPS);
        // Orthonormal to rounding.
        assert!(max_abs(&(got.transpose() * got - Matrix3::identity())) <= 16.0 * EPS);
    }
    assert_eq!(*so3::exp(&Vector3::zeros()).matrix(), Matrix3::identity());
}

#[test]
fn log_recovers_axis_angle_near_zero_and_near_pi() {
    let mut r = rng(3);
    for angle in test_angles(&mut r, 200) {
        let axis = unit_vector(&mut r);
        // nalgebra builds the matrix through its quaternion: accurate at any angle.
        let rot = Rotation3::from_axis_angle(&Unit::new_unchecked(axis), angle);
        let phi = so3::log(&rot);
        // The matrix is exact to ~eps; |d log| <= ~1 per unit of matrix error here.
        let err = (phi - axis * angle).norm();
        assert!(err <= 32.0 * EPS * PI, "angle {angle}: error {err:e}");
        assert!(phi.norm() <= PI);
    }
}

#[test]
fn log_of_half_turns_has_norm_pi_and_exp_inverts_it() {
    let mut r = rng(4);
    let mut axes = vec![Vector3::x(), Vector3::y(), Vector3::z(), -Vector3::z()];
    for _ in 0..50 {
        axes.push(unit_vector(&mut r));
    }
    for axis in axes {
        let rot = Rotation3::from_axis_angle(&Unit::new_unchecked(axis), PI);
        let phi = so3::log(&rot);
        assert!((phi.norm() - PI).abs() <= 16.0 * EPS * PI);
        // Either sign of the axis is a logarithm at pi.
        assert!((phi.normalize().dot(&axis).abs() - 1.0).abs() <= 16.0 * EPS);
        assert!(max_abs(&(so3::exp(&phi).matrix() - rot.matrix())) <= 16.0 * EPS);
    }
}

#[test]
fn exp_of_log_is_identity_on_random_rotations() {
    let mut r = rng(5);
    let mut rotations: Vec<Rotation3<f64>> = (0..500)
        .map(|_| random_quat(&mut r).to_rotation_matrix())
        .collect();
    for angle in test_angles(&mut r, 100) {
        let axis = Unit::new_unchecked(unit_vector(&mut r));
        rotations.push(Rotation3::from_axis_angle(&axis, angle));
    }
    for rot in rotations {
        let phi = so3::log(&rot);
        assert!(phi.norm() <= PI);
        let back = so3::exp(&phi);
        assert!(
            max_abs(&(back.matrix() - rot.matrix())) <= 32.0 * EPS,
            "{}",
            max_abs(&(back.matrix() - rot.matrix()))
        );
    }
}

#[test]
fn log_of_exp_is_identity_below_pi() {
    let mut r = rng(6);
    for angle in test_angles(&mut r, 300) {
        let phi = unit_vector(&mut r) * angle;
        let back = so3::log(&so3::exp(&phi));
        let err = (back - phi).norm();
        assert!(err <= 32.0 * EPS * PI, "angle {angle}: error {err:e}");
        let back_q = so3::log_quat(&so3::exp_quat(&phi));
        assert!((back_q - phi).norm() <= 32.0 * EPS * PI);
    }
}

/// Central finite difference of f: R^3 -> R^3 at 0, column by column.
fn central_difference(f: impl Fn(&Vector3<f64>) -> Vector3<f64>, h: f64) -> Matrix3<f64> {
    let mut j = Matrix3::zeros();
    for c in 0..3 {
        let mut d = Vector3::zeros();
        d[c] = h;
        j.set_column(c, &((f(&d) - f(&-d)) / (2.0 * h)));
    }
    j
}

fn jacobian_test_points(r: &mut ChaCha8Rng) -> Vec<Vector3<f64>> {
    let mut norms = vec![0.0, 1e-7, 1e-4, 0.05, 0.0999, 0.1001, 0.3];
    for _ in 0..30 {
        norms.push(r.random_range(0.0..2.5));
    }
    norms.into_iter().map(|n| unit_vector(r) * n).collect()
}

#[test]
fn jacobians_match_central_finite_differences() {
    let mut r = rng(7);
    // Truncation O(h^2) ~ 1e-12 and rounding O(eps / h) ~ 1e-10 for entries of size ~1.
    let (h, tol) = (1e-6, 1e-8);
    for phi in jacobian_test_points(&mut r) {
        let exp_phi = so3::exp(&phi);
        let exp_phi_inv = exp_phi.inverse();
        let fd_left = central_difference(|d| so3::log(&(so3::exp(&(phi + d)) * exp_phi_inv)), h);
        let fd_right = central_difference(|d| so3::log(&(exp_phi_inv * so3::exp(&(phi + d)))), h);
        let fd_left_inv = central_difference(|d| so3::log(&(so3::exp(d) * exp_phi)) - phi, h);
        let fd_right_inv = central_difference(|d| so3::log(&(exp_phi * so3::exp(d))) - phi, h);
        let cases = [
            ("left", so3::left_jacobian(&phi), fd_left),
            ("right", so3::right_jacobian(&phi), fd_right),
            ("left inverse", so3::left_jacobian_inv(&phi), fd_left_inv),
            ("right inverse", so3::right_jacobian_inv(&phi), fd_right_inv),
        ];
        for (name, analytic, fd) in cases {
            let err = max_abs(&(analytic - fd));
            assert!(
                err <= tol,
                "{name} Jacobian at |phi| = {}: {err:e}",
                phi.norm()
            );
        }
    }
}

#[test]
fn jacobians_match_their_power_series_to_rounding() {
    let mut r = rng(8);
    let mut norms = vec![
        0.0, 1e-12, 1e-8, 9.9e-5, 1.01e-4, 1e-3, 0.0999, 0.1, 0.1001, 1.0, 2.0, 3.0,
    ];
    for _ in 0..50 {
        norms.push(log_uniform(&mut r, 1e-9, 3.1));
    }
    for n in norms {
        let phi = unit_vector(&mut r) * n;
        let series = left_jacobian_series(&phi);
        let err = max_abs(&(so3::left_jacobian(&phi) - series));
        assert!(err <= 16.0 * EPS, "J_l at {n}: {err:e}");
        let err = max_abs(&(so3::right_jacobian(&phi) - series.transpose()));
        assert!(err <= 16.0 * EPS, "J_r at {n}: {err:e}");
        // J_l^-1 has entries up to ~ |phi|^2 / 12 + 1; its product with the series is I.
        let scale = 1.0 + n * n;
        let err = max_abs(&(so3::left_jacobian_inv(&phi) * series - Matrix3::identity()));
        assert!(err <= 64.0 * EPS * scale, "J_l^-1 at {n}: {err:e}");
        let err =
            max_abs(&(so3::right_jacobian_inv(&phi) * series.transpose() - Matrix3::identity()));
        assert!(err <= 64.0 * EPS * scale, "J_r^-1 at {n}: {err:e}");
    }
}

fn rx_ry_rz(a: f64, b: f64, c: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::x_axis(), a)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), b)
        * Rotation3::from_axis_angle(&Vector3::z_axis(), c)
}

fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

#[test]
fn euler_xyz_is_the_intrinsic_product_and_round_trips() {
    let mut r = rng(9);
    for _ in 0..500 {
        let a = r.random_range(-PI + 1e-6..PI - 1e-6);
        let b = r.random_range(-FRAC_PI_2 + 1e-3..FRAC_PI_2 - 1e-3);
        let c = r.random_range(-PI + 1e-6..PI - 1e-6);
        let rot = so3::from_euler_xyz(a, b, c);
        assert!(max_abs(&(rot.matrix() - rx_ry_rz(a, b, c).matrix())) <= 16.0 * EPS);
        let [a2, b2, c2] = so3::to_euler_xyz(&rot);
        // Angle error grows like eps / cos(b) <= eps * 1e3.
        let tol = 16.0 * EPS / b.cos();
        assert!((a2 - a).abs() <= tol && (b2 - b).abs() <= tol && (c2 - c).abs() <= tol);
    }
    // Any rotation: the angles reproduce it.
    for _ in 0..500 {
        let rot = random_quat(&mut r).to_rotation_matrix();
        let [a, b, c] = so3::to_euler_xyz(&rot);
        assert!(b.abs() <= FRAC_PI_2 && a.abs() <= PI && c.abs() <= PI);
        assert!(max_abs(&(so3::from_euler_xyz(a, b, c).matrix() - rot.matrix())) <= 32.0 * EPS);
    }
}

#[test]
fn euler_xyz_at_gimbal_lock_puts_the_rotation_in_c() {
    let mut r = rng(10);
    for _ in 0..100 {
        let a = r.random_range(-PI..PI);
        let c = r.random_range(-PI..PI);
        for (b, expected_c) in [(FRAC_PI_2, wrap(a + c)), (-FRAC_PI_2, wrap(c - a))] {
            let rot = rx_ry_rz(a, b, c);
            let [a2, b2, c2] = so3::to_euler_xyz(&rot);
            assert_eq!(a2, 0.0);
            assert!((b2 - b).abs() <= 16.0 * EPS, "b {b2}");
            let dc = wrap(c2 - expected_c).abs();
            assert!(dc <= 64.0 * EPS, "c {c2} vs {expected_c}");
            assert!(
                max_abs(&(so3::from_euler_xyz(a2, b2, c2).matrix() - rot.matrix())) <= 64.0 * EPS
            );
        }
        // Near (not at) the lock the decomposition still reproduces the rotation.
        for b in [FRAC_PI_2 - 1e-10, -FRAC_PI_2 + 1e-10, FRAC_PI_2 - 1e-13] {
            let rot = rx_ry_rz(a, b, c);
            let [a2, b2, c2] = so3::to_euler_xyz(&rot);
            assert!(
                max_abs(&(so3::from_euler_xyz(a2, b2, c2).matrix() - rot.matrix())) <= 64.0 * EPS
            );
        }
    }
}

#[test]
fn quaternion_arrays_have_the_documented_orders() {
    let s = std::f64::consts::FRAC_1_SQRT_2;
    // A quarter turn about z: (w, x, y, z) = (cos 45, 0, 0, sin 45); maps x to y.
    let q = so3::quat_from_xyzw([0.0, 0.0, s, s]).unwrap();
    assert!((q * Vector3::x() - Vector3::y()).norm() <= 4.0 * EPS);
    let q = so3::quat_from_wxyz([s, 0.0, 0.0, s]).unwrap();
    assert!((q * Vector3::x() - Vector3::y()).norm() <= 4.0 * EPS);
    // Half turn about x in wxyz order: w = 0, x = 1; it maps y to -y.
    let q = so3::quat_from_wxyz([0.0, 1.0, 0.0, 0.0]).unwrap();
    assert!((q * Vector3::y() + Vector3::y()).norm() <= 4.0 * EPS);
    let q = so3::quat_from_wxyz([0.1, 0.2, 0.3, 0.4]).unwrap();
    let n = (0.01f64 + 0.04 + 0.09 + 0.16).sqrt();
    let expected = [0.1 / n, 0.2 / n, 0.3 / n, 0.4 / n];
    for (got, want) in so3::quat_to_wxyz(&q).iter().zip(expected) {
        assert!((got - want).abs() <= 4.0 * EPS);
    }
    let [x, y, z, w] = so3::quat_to_xyzw(&q);
    for (got, want) in [w, x, y, z].iter().zip(expected) {
        assert!((got - want).abs() <= 4.0 * EPS);
    }
}

#[test]
fn quaternion_arrays_round_trip_and_normalize() {
    let mut r = rng(11);
    for _ in 0..300 {
        let q = random_quat(&mut r);
        let scale = log_uniform(&mut r, 1e-3, 1e3);
        let [w, x, y, z] = so3::quat_to_wxyz(&q);
        let from_wxyz = so3::quat_from_wxyz([w * scale, x * scale, y * scale, z * scale]).unwrap();
        let from_xyzw = so3::quat_from_xyzw([x * scale, y * scale, z * scale, w * scale]).unwrap();
        assert!((from_wxyz.coords - q.coords).norm() <= 8.0 * EPS);
        assert!((from_xyzw.coords - q.coords).norm() <= 8.0 * EPS);
        let back = so3::quat_from_xyzw(so3::quat_to_xyzw(&q)).unwrap();
        assert!((back.coords - q.coords).norm() <= 4.0 * EPS);
        let [x, y, z, w] = so3::quat_to_xyzw(&q);
        let huge = so3::quat_from_xyzw([x * 1e300, y * 1e300, z * 1e300, w * 1e300]).unwrap();
        assert!((huge.coords - q.coords).norm() <= 8.0 * EPS);
        let tiny = so3::quat_from_xyzw([x * 1e-310, y * 1e-310, z * 1e-310, w * 1e-310]).unwrap();
        // Subnormal inputs (1e-310 is 2e13 times the smallest subnormal) keep ~44 bits.
        assert!((tiny.coords - q.coords).norm() <= 1e-10);
    }
}

#[test]
fn quaternion_from_bad_arrays_is_an_error() {
    assert!(matches!(
        so3::quat_from_wxyz([0.0; 4]),
        Err(Error::InvalidArgument { name: "q", .. })
    ));
    assert!(matches!(
        so3::quat_from_xyzw([0.0, 0.0, f64::NAN, 1.0]),
        Err(Error::NonFinite {
            what: "quaternion",
            index: 2
        })
    ));
    assert!(matches!(
        so3::quat_from_wxyz([f64::INFINITY, 0.0, 0.0, 0.0]),
        Err(Error::NonFinite { index: 0, .. })
    ));
}

#[test]
fn rotation_to_quat_inverts_nalgebra_on_every_branch() {
    let mut r = rng(12);
    let mut quats: Vec<UnitQuaternion<f64>> = (0..500).map(|_| random_quat(&mut r)).collect();
    // One dominant component each: identity, half turns about x, y, z.
    for axis in [Vector3::x_axis(), Vector3::y_axis(), Vector3::z_axis()] {
        quats.push(UnitQuaternion::from_axis_angle(&axis, PI - 1e-9));
        quats.push(UnitQuaternion::from_axis_angle(&axis, PI));
    }
    quats.push(UnitQuaternion::identity());
    for q in quats {
        let got = so3::rotation_to_quat(&q.to_rotation_matrix());
        assert!(got.w >= 0.0);
        // q and -q are the same rotation.
        let err = (got.coords - q.coords)
            .norm()
            .min((got.coords + q.coords).norm());
        assert!(err <= 16.0 * EPS, "{err:e}");
        let back = so3::quat_to_rotation(&got);
        assert!(max_abs(&(back.matrix() - q.to_rotation_matrix().matrix())) <= 16.0 * EPS);
    }
}

#[test]
fn f32_mirrors_agree_with_f64() {
    let mut r = rng(13);
    // f32 eps ~ 1.2e-7; values are O(1) to O(pi).
    let tol = 2e-6;
    let mut angles = vec![0.0, 1e-8, 1e-5, 9e-3, 1.1e-2];
    for _ in 0..300 {
        angles.push(r.random_range(0.0..PI - 1e-2));
    }
    for angle in angles {
        let phi = unit_vector(&mut r) * angle;
        let phi32 = so3f::vec3_to_glam(&phi);
        // Compare against the f64 truth evaluated at the f32-rounded input.
        let phi_r = so3f::vec3_from_glam(phi32);
        let q64 = so3::exp_quat(&phi_r);
        let q32 = so3f::exp(phi32);
        let q32_64 = so3f::quat_from_glam(q32).unwrap();
        assert!((q32_64.coords - q64.coords).norm() <= tol, "exp at {angle}");
        let m32 = so3f::rotation_from_glam(&so3f::exp_mat(phi32)).unwrap();
        assert!(max_abs(&(m32.matrix() - so3::exp(&phi_r).matrix())) <= tol);
        let to_glam = so3f::rotation_to_glam(&so3::exp(&phi_r));
        let back = so3f::vec3_from_glam(so3f::log_mat(&to_glam));
        assert!((back - phi_r).norm() <= tol, "log_mat at {angle}");
        let back = so3f::vec3_from_glam(so3f::log(so3f::quat_to_glam(&q64)));
        assert!((back - phi_r).norm() <= tol, "log at {angle}");
        let h = so3f::hat(phi32);
        let h64 = so3::hat(&phi_r);
        for i in 0..3 {
            for j in 0..3 {
                assert_eq!(f64::from(h.col(j)[i]), h64[(i, j)]);
            }
        }
        assert_eq!(so3f::vee(&h), phi32);
    }
}

#[test]
fn f32_conversions_reject_non_finite_input() {
    let bad = glam::Mat3::from_cols_array(&[1.0, 0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, 0.0, 1.0]);
    assert!(matches!(
        so3f::rotation_from_glam(&bad),
        Err(Error::NonFinite { index: 4, .. })
    ));
    assert!(so3f::quat_from_glam(glam::Quat::from_xyzw(0.0, 0.0, 0.0, 0.0)).is_err());
}
