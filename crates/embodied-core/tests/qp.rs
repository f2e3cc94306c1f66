//! QPs against problems with known solutions, KKT residuals on random problems, and the
//! infeasible/unbounded error paths.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::Error;
use embodied_core::qp::{Qp, QpParams, QpSolution, QpStatus};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn solve(qp: &Qp) -> QpSolution {
    let sol = qp.solve(&QpParams::default()).unwrap();
    assert_eq!(sol.status, QpStatus::Solved);
    sol
}

/// min 1/2 |x - c|^2 written as P = I, q = -c.
fn projection_qp(c: &[f64]) -> Qp {
    let mut qp = Qp::new(c.len()).unwrap();
    for i in 0..c.len() {
        qp.add_quadratic(i, i, 1.0).unwrap();
    }
    let q: Vec<f64> = c.iter().map(|v| -v).collect();
    qp.set_linear(&q).unwrap();
    qp
}

#[test]
fn unconstrained_qp_solves_the_linear_system() {
    // P symmetric positive definite; the minimizer is -P^{-1} q (nalgebra, independently).
    let p = [4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0];
    let q = [1.0, -2.0, 0.5];
    let mut qp = Qp::new(3).unwrap();
    qp.add_quadratic_dense(&p).unwrap();
    qp.set_linear(&q).unwrap();
    let sol = solve(&qp);
    let pm = DMatrix::from_row_slice(3, 3, &p);
    let expected = -pm.clone().lu().solve(&DVector::from_row_slice(&q)).unwrap();
    for i in 0..3 {
        assert!(
            (sol.x[i] - expected[i]).abs() < 1e-7,
            "{:?} vs {expected}",
            sol.x
        );
    }
    let expected_obj = 0.5 * (expected.transpose() * &pm * &expected)[0]
        + DVector::from_row_slice(&q).dot(&expected);
    assert!((sol.objective - expected_obj).abs() < 1e-8);
}

#[test]
fn projection_onto_the_nonnegative_orthant_clips() {
    let c = [1.0, -2.0, 0.5, -0.1];
    let mut qp = projection_qp(&c);
    qp.set_all_nonnegative();
    let sol = solve(&qp);
    for (x, c) in sol.x.iter().zip(c) {
        assert!((x - c.max(0.0)).abs() < 1e-6, "{x} vs {}", c.max(0.0));
    }
    // Multipliers of active bounds equal the gradient there: mu_i = x_i - c_i = -c_i.
    for (mu, c) in sol.nonnegativity_duals.iter().zip(c) {
        let expected = if c < 0.0 { -c } else { 0.0 };
        assert!((mu - expected).abs() < 1e-6, "{mu} vs {expected}");
    }
}

#[test]
fn projection_onto_a_hyperplane_matches_the_formula() {
    // x* = c - (a.c - b) / |a|^2 a
    let c = [1.0, 2.0, 3.0];
    let a = [1.0, -1.0, 2.0];
    let b = 0.5;
    let mut qp = projection_qp(&c);
    qp.add_equality_dense(&a, b).unwrap();
    let sol = solve(&qp);
    let ac: f64 = a.iter().zip(&c).map(|(a, c)| a * c).sum();
    let aa: f64 = a.iter().map(|a| a * a).sum();
    for i in 0..3 {
        let expected = c[i] - (ac - b) / aa * a[i];
        assert!((sol.x[i] - expected).abs() < 1e-7);
    }
    // The equality multiplier is nu = (a.c - b)/|a|^2.
    assert!((sol.equality_duals[0] - (ac - b) / aa).abs() < 1e-6);
}

#[test]
fn halfspace_constraint_is_active_only_when_violated() {
    // Projection onto {x : x0 + x1 <= 1}.
    let inside = projection_qp(&[0.2, 0.3]);
    let mut inside = inside;
    inside.add_inequality(&[(0, 1.0), (1, 1.0)], 1.0).unwrap();
    let sol = solve(&inside);
    assert!((sol.x[0] - 0.2).abs() < 1e-6 && (sol.x[1] - 0.3).abs() < 1e-6);
    assert!(sol.inequality_duals[0].abs() < 1e-6);

    let mut outside = projection_qp(&[2.0, 1.0]);
    outside.add_inequality(&[(0, 1.0), (1, 1.0)], 1.0).unwrap();
    let sol = solve(&outside);
    assert!((sol.x[0] - 1.0).abs() < 1e-6 && (sol.x[1] - 0.0).abs() < 1e-6);
    assert!((sol.inequality_duals[0] - 1.0).abs() < 1e-6);
}

/// Stationarity, feasibility, dual feasibility and complementarity on random problems.
#[test]
fn kkt_residuals_vanish_on_random_problems() {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    for trial in 0..20 {
        let n = rng.random_range(2..8);
        let n_eq = rng.random_range(0..n.min(3));
        let n_in = rng.random_range(0..4);
        // P = M'M + 0.1 I (positive definite), q random.
        let m = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
        let p = m.transpose() * &m + DMatrix::identity(n, n) * 0.1;
        let q: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
        let mut qp = Qp::new(n).unwrap();
        qp.add_quadratic_dense(p.as_slice()).unwrap(); // symmetric, so layout is irrelevant
        qp.set_linear(&q).unwrap();
        // A feasible point x0 >= 0 so that the constraints are consistent.
        let x0: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..1.0)).collect();
        let mut eq = Vec::new();
        for _ in 0..n_eq {
            let a: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let b: f64 = a.iter().zip(&x0).map(|(a, x)| a * x).sum();
            qp.add_equality_dense(&a, b).unwrap();
            eq.push((a, b));
        }
        let mut ineq = Vec::new();
        for _ in 0..n_in {
            let a: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let b: f64 =
                a.iter().zip(&x0).map(|(a, x)| a * x).sum::<f64>() + rng.random_range(0.0..0.5);
            qp.add_inequality_dense(&a, b).unwrap();
            ineq.push((a, b));
        }
        let nonneg: Vec<bool> = (0..n).map(|_| rng.random_bool(0.5)).collect();
        for (i, &nn) in nonneg.iter().enumerate() {
            if nn {
                qp.set_nonnegative(i).unwrap();
            }
        }
        let sol = solve(&qp);
        let x = DVector::from_row_slice(&sol.x);
        // Stationarity: P x + q + A_eq' nu + A_in' lambda - mu = 0.
        let mut grad = &p * &x + DVector::from_row_slice(&q);
        for ((a, _), nu) in eq.iter().zip(&sol.equality_duals) {
            grad += DVector::from_row_slice(a) * *nu;
        }
        for ((a, _), lambda) in ineq.iter().zip(&sol.inequality_duals) {
            grad += DVector::from_row_slice(a) * *lambda;
        }
        grad -= DVector::from_row_slice(&sol.nonnegativity_duals);
        assert!(
            grad.amax() < 1e-6,
            "trial {trial}: stationarity {}",
            grad.amax()
        );
        for (a, b) in &eq {
            let ax: f64 = a.iter().zip(&sol.x).map(|(a, x)| a * x).sum();
            assert!((ax - b).abs() < 1e-6, "trial {trial}: equality");
        }
        for ((a, b), lambda) in ineq.iter().zip(&sol.inequality_duals) {
            let slack = b - a.iter().zip(&sol.x).map(|(a, x)| a * x).sum::<f64>();
            assert!(
                slack > -1e-6 && *lambda > -1e-8,
                "trial {trial}: feasibility"
            );
            assert!(
                (slack * lambda).abs() < 1e-6,
                "trial {trial}: complementarity"
            );
        }
        for ((&is_nonneg, &mu), &xi) in nonneg.iter().zip(&sol.nonnegativity_duals).zip(&sol.x) {
            if is_nonneg {
                assert!(xi > -1e-7 && mu > -1e-8, "trial {trial}: bound");
                assert!(
                    (xi * mu).abs() < 1e-6,
                    "trial {trial}: bound complementarity"
                );
            } else {
                assert_eq!(mu, 0.0);
            }
        }
    }
}

#[test]
fn infeasible_constraints_are_an_error() {
    let mut qp = projection_qp(&[1.0, 1.0]);
    qp.set_all_nonnegative();
    qp.add_equality(&[(0, 1.0), (1, 1.0)], -1.0).unwrap();
    match qp.solve(&QpParams::default()) {
        Err(Error::QpInfeasible { kind, .. }) => assert!(kind.starts_with("primal")),
        other => panic!("expected QpInfeasible, got {other:?}"),
    }
}

#[test]
fn unbounded_objective_is_an_error() {
    let mut qp = Qp::new(2).unwrap();
    qp.set_linear(&[-1.0, 0.0]).unwrap();
    qp.set_nonnegative(1).unwrap();
    match qp.solve(&QpParams::default()) {
        Err(Error::QpInfeasible { kind, .. }) => assert!(kind.starts_with("dual")),
        other => panic!("expected dual infeasibility, got {other:?}"),
    }
}

#[test]
fn iteration_limit_is_reported_as_unsolved() {
    let mut qp = projection_qp(&[3.0, -1.0, 2.0]);
    qp.set_all_nonnegative();
    qp.add_inequality(&[(0, 1.0), (1, 1.0), (2, 1.0)], 1.0)
        .unwrap();
    let params = QpParams {
        max_iterations: 1,
        accept_almost_solved: false,
        ..QpParams::default()
    };
    assert!(matches!(qp.solve(&params), Err(Error::QpUnsolved { .. })));
}

#[test]
fn bad_input_is_an_error() {
    assert!(Qp::new(0).is_err());
    let mut qp = Qp::new(2).unwrap();
    assert!(matches!(
        qp.add_quadratic(2, 0, 1.0),
        Err(Error::InvalidArgument { .. })
    ));
    assert!(matches!(
        qp.add_quadratic(0, 0, f64::NAN),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        qp.set_linear(&[1.0]),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        qp.add_equality(&[(5, 1.0)], 0.0),
        Err(Error::InvalidArgument { .. })
    ));
    assert!(matches!(
        qp.add_inequality(&[(0, 1.0)], f64::INFINITY),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        qp.add_quadratic_dense(&[1.0, 2.0, 0.0, 1.0]),
        Err(Error::InvalidArgument { name: "P", .. })
    ));
    let bad = QpParams {
        tolerance: 0.0,
        ..QpParams::default()
    };
    assert!(matches!(qp.solve(&bad), Err(Error::InvalidArgument { .. })));
}

/// Euclidean projection of `v = (t, u)` onto the Lorentz cone `t >= |u|` (the closed form
/// of Boyd & Vandenberghe, Exercise 8.3): `v` itself inside, 0 inside the polar cone,
/// otherwise `(|u| + t)/2 * (1, u/|u|)`.
fn lorentz_projection(v: &[f64]) -> Vec<f64> {
    let t = v[0];
    let norm_u = v[1..].iter().map(|x| x * x).sum::<f64>().sqrt();
    if norm_u <= t {
        return v.to_vec();
    }
    if norm_u <= -t {
        return vec![0.0; v.len()];
    }
    let a = 0.5 * (norm_u + t);
    std::iter::once(a)
        .chain(v[1..].iter().map(|x| a * x / norm_u))
        .collect()
}

#[test]
fn projection_onto_a_second_order_cone_matches_the_closed_form() {
    for v in [
        [1.0, 3.0, -2.0],
        [5.0, 1.0, 1.0],
        [-4.0, 1.0, 0.5],
        [0.3, -0.2, 2.0],
    ] {
        // min |x - v|^2  s.t.  x in SOC, written as b - A x = x (A = -I, b = 0).
        let mut qp = projection_qp(&v);
        let rows: Vec<Vec<(usize, f64)>> = (0..3).map(|i| vec![(i, -1.0)]).collect();
        let rows: Vec<&[(usize, f64)]> = rows.iter().map(Vec::as_slice).collect();
        qp.add_second_order_cone(&rows, &[0.0; 3]).unwrap();
        let sol = solve(&qp);
        let want = lorentz_projection(&v);
        for (got, want) in sol.x.iter().zip(&want) {
            assert!(
                (got - want).abs() < 1e-5,
                "v {v:?}: got {:?}, want {want:?}",
                sol.x
            );
        }
        // Stationarity (P = I, A = -I): (x - v) - z = 0 with z in the cone.
        let z = &sol.cone_duals[0];
        for i in 0..3 {
            assert!(((sol.x[i] - v[i]) - z[i]).abs() < 1e-5, "z {z:?}");
        }
        assert!(z[0] + 1e-7 >= (z[1] * z[1] + z[2] * z[2]).sqrt(), "z {z:?}");
    }
}

#[test]
fn second_order_cone_input_is_checked() {
    let mut qp = Qp::new(2).unwrap();
    assert!(matches!(
        qp.add_second_order_cone(&[&[(0, 1.0)]], &[0.0]),
        Err(Error::InvalidArgument { .. })
    ));
    assert!(matches!(
        qp.add_second_order_cone(&[&[(0, 1.0)], &[(1, 1.0)]], &[0.0]),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        qp.add_second_order_cone(&[&[(0, 1.0)], &[(3, 1.0)]], &[0.0, 0.0]),
        Err(Error::InvalidArgument { .. })
    ));
}
