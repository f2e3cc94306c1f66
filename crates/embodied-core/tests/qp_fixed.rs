//! `FixedQp`, the program rewritten in place: each rewrite is solved to the closed-form
//! answer of the new data (a stale update would answer the old one), duals satisfy
//! stationarity, and bad input is an error.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::Error;
use embodied_core::qp::{FixedQp, QpParams, QpStatus};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Euclidean projection of `v = (t, u)` onto the Lorentz cone `t >= |u|` (Boyd &
/// Vandenberghe, Exercise 8.3).
fn lorentz_projection(v: &[f64; 3]) -> [f64; 3] {
    let norm_u = (v[1] * v[1] + v[2] * v[2]).sqrt();
    if norm_u <= v[0] {
        return *v;
    }
    if norm_u <= -v[0] {
        return [0.0; 3];
    }
    let a = 0.5 * (norm_u + v[0]);
    [a, a * v[1] / norm_u, a * v[2] / norm_u]
}

#[test]
fn rewritten_cone_projections_match_the_closed_form() {
    // min 1/2 |x - v|^2  s.t.  x in SOC  (b = 0, A = -I), one program, new v each time.
    let mut qp = FixedQp::new(3, 0, &[3], &QpParams::default()).unwrap();
    for i in 0..3 {
        qp.set_quadratic(i, i, 1.0).unwrap();
        let mut row = [0.0; 3];
        row[i] = -1.0;
        qp.set_cone_row(0, i, &row, 0.0).unwrap();
    }
    // Inside, in the polar cone, and two beyond the boundary, in an order that changes
    // which constraint is active from one rewrite to the next.
    for v in [
        [2.0, -1.0, 1.5],
        [-3.0, 0.5, 1.0],
        [0.5, 2.0, 1.0],
        [1.0, 0.2, -0.3],
    ] {
        qp.set_linear(&[-v[0], -v[1], -v[2]]).unwrap();
        let sol = qp.solve().unwrap();
        assert_eq!(sol.status, QpStatus::Solved);
        let want = lorentz_projection(&v);
        let error = (0..3).fold(0.0_f64, |m, i| m.max((sol.x[i] - want[i]).abs()));
        assert!(error < 1e-5, "v {v:?}: got {:?}, want {want:?}", sol.x);
        // Stationarity (P = I, A = -I): (x - v) - z = 0.
        let z = sol.cone_dual(0).unwrap();
        for i in 0..3 {
            assert!(((sol.x[i] - v[i]) - z[i]).abs() < 1e-5, "z {z:?}");
        }
    }
}

#[test]
fn rewritten_halfspaces_match_the_projection_formula() {
    // min 1/2 |x - c|^2  s.t.  a . x <= b: x = c - max(0, a.c - b) / |a|^2 a.
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let n = 4;
    let mut qp = FixedQp::new(n, 1, &[], &QpParams::default()).unwrap();
    for i in 0..n {
        qp.set_quadratic(i, i, 1.0).unwrap();
    }
    for trial in 0..6 {
        let c: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
        let a: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let b: f64 = rng.random_range(-1.0..1.0);
        let q: Vec<f64> = c.iter().map(|v| -v).collect();
        qp.set_linear(&q).unwrap();
        qp.set_inequality(0, &a, b).unwrap();
        let sol = qp.solve().unwrap();
        let ac: f64 = a.iter().zip(&c).map(|(a, c)| a * c).sum();
        let aa: f64 = a.iter().map(|a| a * a).sum();
        let lambda = (ac - b).max(0.0) / aa;
        for i in 0..n {
            let want = c[i] - lambda * a[i];
            assert!(
                (sol.x[i] - want).abs() < 1e-5,
                "trial {trial}: x {:?}, want component {i} = {want}",
                sol.x
            );
        }
        let dual = sol.inequality_dual(0).unwrap();
        assert!(
            (dual - lambda).abs() < 1e-5,
            "trial {trial}: dual {dual}, want {lambda}"
        );
    }
}

#[test]
fn stationarity_holds_on_rewritten_random_programs() {
    // P x + q + A_in' lambda + sum_k A_k' z_k = 0 with the duals the solution reports.
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let n = 6;
    let cones = [3, 3, 4];
    let mut qp = FixedQp::new(n, 2, &cones, &QpParams::default()).unwrap();
    for trial in 0..5 {
        // P = M'M + I (positive definite), random dense.
        let m: Vec<f64> = (0..n * n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut p = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                p[i * n + j] = (0..n).map(|k| m[k * n + i] * m[k * n + j]).sum::<f64>()
                    + if i == j { 1.0 } else { 0.0 };
            }
        }
        for i in 0..n {
            for j in i..n {
                qp.set_quadratic(i, j, p[i * n + j]).unwrap();
            }
        }
        let q: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
        qp.set_linear(&q).unwrap();
        let mut rows = Vec::new();
        for k in 0..2 {
            let a: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            qp.set_inequality(k, &a, 0.5).unwrap();
            rows.push((k, None, a));
        }
        for (k, &d) in cones.iter().enumerate() {
            for coord in 0..d {
                let a: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
                // The axis' right-hand side is large enough that x = 0 is interior.
                let b = if coord == 0 { 2.0 * d as f64 } else { 0.0 };
                qp.set_cone_row(k, coord, &a, b).unwrap();
                rows.push((k, Some(coord), a));
            }
        }
        let sol = qp.solve().unwrap();
        let mut residual: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| p[i * n + j] * sol.x[j]).sum::<f64>() + q[i])
            .collect();
        for (k, coord, a) in &rows {
            let z = match coord {
                None => sol.inequality_dual(*k),
                Some(coord) => sol.cone_dual(*k).map(|z| z[*coord]),
            }
            .unwrap();
            for i in 0..n {
                residual[i] += a[i] * z;
            }
        }
        let worst = residual.iter().fold(0.0_f64, |m, r| m.max(r.abs()));
        assert!(worst < 1e-6, "trial {trial}: stationarity residual {worst}");
    }
}

#[test]
fn fixed_qp_input_is_checked() {
    use Error::{DimensionMismatch as Dim, InvalidArgument as Invalid, NonFinite};
    let p = QpParams::default();
    let bad = QpParams {
        tolerance: 2.0,
        ..QpParams::default()
    };
    let mut qp = FixedQp::new(2, 1, &[3], &p).unwrap();
    let checks = [
        (
            "no variables",
            matches!(FixedQp::new(0, 0, &[], &p), Err(Invalid { .. })),
        ),
        (
            "1-d cone",
            matches!(FixedQp::new(2, 0, &[1], &p), Err(Invalid { .. })),
        ),
        (
            "tolerance 2",
            matches!(FixedQp::new(2, 0, &[], &bad), Err(Invalid { .. })),
        ),
        (
            "P index",
            matches!(qp.set_quadratic(2, 0, 1.0), Err(Invalid { .. })),
        ),
        (
            "P NaN",
            matches!(qp.set_quadratic(0, 0, f64::NAN), Err(NonFinite { .. })),
        ),
        ("q length", matches!(qp.set_linear(&[1.0]), Err(Dim { .. }))),
        (
            "row index",
            matches!(qp.set_inequality(1, &[1.0, 0.0], 0.0), Err(Invalid { .. })),
        ),
        (
            "row length",
            matches!(qp.set_inequality(0, &[1.0], 0.0), Err(Dim { .. })),
        ),
        (
            "cone coordinate",
            matches!(qp.set_cone_row(0, 3, &[1.0, 0.0], 0.0), Err(Invalid { .. })),
        ),
        (
            "cone index",
            matches!(qp.set_cone_row(1, 0, &[1.0, 0.0], 0.0), Err(Invalid { .. })),
        ),
        (
            "rhs inf",
            matches!(
                qp.set_cone_row(0, 0, &[1.0, 0.0], f64::INFINITY),
                Err(NonFinite { .. })
            ),
        ),
    ];
    for (what, ok) in checks {
        assert!(ok, "{what}: not the expected error");
    }
}

#[test]
fn infeasible_rewrite_is_an_error_and_a_later_feasible_one_solves() {
    // x0 <= -1 and -x0 <= -1 (x0 >= 1): infeasible; then relax to x0 <= 1.
    let mut qp = FixedQp::new(1, 2, &[], &QpParams::default()).unwrap();
    qp.set_quadratic(0, 0, 1.0).unwrap();
    qp.set_inequality(0, &[1.0], 1.0).unwrap();
    qp.set_inequality(1, &[-1.0], 1.0).unwrap();
    assert!(qp.solve().unwrap().x[0].abs() < 1e-6);
    qp.set_inequality(0, &[1.0], -1.0).unwrap();
    qp.set_inequality(1, &[-1.0], -1.0).unwrap();
    assert!(matches!(qp.solve(), Err(Error::QpInfeasible { .. })));
    qp.set_linear(&[-3.0]).unwrap();
    qp.set_inequality(0, &[1.0], 1.0).unwrap();
    qp.set_inequality(1, &[-1.0], 1.0).unwrap();
    let x = qp.solve().unwrap().x[0];
    assert!(
        (x - 1.0).abs() < 1e-5,
        "x {x}, want 1 (the clipped minimizer of (x-3)^2)"
    );
}
