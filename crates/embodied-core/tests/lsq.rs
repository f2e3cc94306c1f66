//! Least squares against problems with known solutions, and its rank/conditioning checks.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::Error;
use embodied_core::lsq::{self, LeastSquares, LsqMethod, LsqParams};
use faer::Mat;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const METHODS: [LsqMethod; 2] = [LsqMethod::Qr, LsqMethod::NormalCholesky];

fn params(method: LsqMethod) -> LsqParams {
    LsqParams {
        method,
        ..LsqParams::default()
    }
}

/// A seeded random m x n system (rows pushed into a `LeastSquares`), its rows and rhs.
fn random_system(m: usize, n: usize, seed: u64) -> (LeastSquares, Vec<Vec<f64>>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut ls = LeastSquares::new(n).unwrap();
    let mut rows = Vec::new();
    let mut b = Vec::new();
    for _ in 0..m {
        let row: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
        let rhs = rng.random_range(-1.0..1.0);
        ls.push_row(&row, rhs).unwrap();
        rows.push(row);
        b.push(rhs);
    }
    (ls, rows, b)
}

#[test]
fn exact_system_recovers_true_parameters() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let x_true = [1.5, -2.0, 0.25, 10.0];
    let mut ls = LeastSquares::new(4).unwrap();
    for _ in 0..200 {
        let row: Vec<f64> = (0..4).map(|_| rng.random_range(-1.0..1.0)).collect();
        let rhs: f64 = row.iter().zip(&x_true).map(|(a, x)| a * x).sum();
        ls.push_row(&row, rhs).unwrap();
    }
    for method in METHODS {
        let sol = ls.solve(&params(method)).unwrap();
        for (x, t) in sol.x.iter().zip(&x_true) {
            assert!((x - t).abs() < 1e-10 * 10.0, "{method:?}: {x} vs {t}");
        }
        assert!(
            sol.residual_rms < 1e-10,
            "{method:?}: rms {}",
            sol.residual_rms
        );
    }
}

#[test]
fn line_fit_matches_closed_form_regression() {
    // Simple linear regression y = a + b t has the textbook closed form.
    let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.2).collect();
    let y: Vec<f64> = t
        .iter()
        .enumerate()
        .map(|(i, &t)| 3.0 - 0.5 * t + if i % 2 == 0 { 0.1 } else { -0.07 })
        .collect();
    let n = t.len() as f64;
    let (st, sy) = (t.iter().sum::<f64>(), y.iter().sum::<f64>());
    let stt: f64 = t.iter().map(|t| t * t).sum();
    let sty: f64 = t.iter().zip(&y).map(|(t, y)| t * y).sum();
    let b = (n * sty - st * sy) / (n * stt - st * st);
    let a = (sy - b * st) / n;
    let rms = (t
        .iter()
        .zip(&y)
        .map(|(t, y)| (a + b * t - y).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let mut ls = LeastSquares::new(2).unwrap();
    for (&t, &y) in t.iter().zip(&y) {
        ls.push_row(&[1.0, t], y).unwrap();
    }
    for method in METHODS {
        let sol = ls.solve(&params(method)).unwrap();
        assert!((sol.x[0] - a).abs() < 1e-11, "{method:?}");
        assert!((sol.x[1] - b).abs() < 1e-12, "{method:?}");
        assert!((sol.residual_rms - rms).abs() < 1e-12, "{method:?}");
    }
}

#[test]
fn singular_values_of_a_scaled_orthogonal_design_are_the_scales() {
    // Columns are orthogonal (disjoint supports) with norms 4, 2 and 0.5.
    let a = Mat::from_fn(6, 3, |i, j| match (i / 2, j) {
        (0, 0) => 4.0 / 2f64.sqrt(),
        (1, 1) => 2.0 / 2f64.sqrt(),
        (2, 2) => 0.5 / 2f64.sqrt(),
        _ => 0.0,
    });
    let b = [1.0; 6];
    for method in METHODS {
        let sol = lsq::solve(a.as_ref(), &b, &params(method)).unwrap();
        let expected = [4.0, 2.0, 0.5];
        for (s, e) in sol.singular_values.iter().zip(expected) {
            assert!((s - e).abs() < 1e-12, "{method:?}: {s} vs {e}");
        }
        assert!((sol.condition - 8.0).abs() < 1e-10, "{method:?}");
    }
}

#[test]
fn duplicated_column_is_rank_deficient() {
    let mut ls = LeastSquares::new(3).unwrap();
    for i in 0..20 {
        let t = i as f64;
        ls.push_row(&[1.0, t, 2.0 * t], t.sin()).unwrap();
    }
    for method in METHODS {
        match ls.solve(&params(method)) {
            Err(Error::RankDeficient { rank, cols, .. }) => {
                assert_eq!((rank, cols), (2, 3), "{method:?}");
            }
            other => panic!("{method:?}: expected RankDeficient, got {other:?}"),
        }
    }
}

#[test]
fn zero_matrix_and_too_few_rows_are_rank_deficient() {
    let mut zeros = LeastSquares::new(2).unwrap();
    for _ in 0..5 {
        zeros.push_row(&[0.0, 0.0], 1.0).unwrap();
    }
    assert!(matches!(
        zeros.solve(&LsqParams::default()),
        Err(Error::RankDeficient {
            rank: 0,
            cols: 2,
            ..
        })
    ));
    let mut short = LeastSquares::new(3).unwrap();
    short.push_row(&[1.0, 0.0, 0.0], 1.0).unwrap();
    short.push_row(&[0.0, 1.0, 0.0], 1.0).unwrap();
    assert!(matches!(
        short.solve(&LsqParams::default()),
        Err(Error::RankDeficient {
            rank: 2,
            cols: 3,
            ..
        })
    ));
    let empty = LeastSquares::new(1).unwrap();
    assert!(matches!(
        empty.solve(&LsqParams::default()),
        Err(Error::RankDeficient {
            rank: 0,
            cols: 1,
            ..
        })
    ));
}

#[test]
fn nearly_dependent_columns_trip_the_condition_limit() {
    let mut ls = LeastSquares::new(2).unwrap();
    for i in 0..30 {
        let t = i as f64 / 30.0;
        // Second column differs from the first by 1e-7 * a non-constant function.
        ls.push_row(&[1.0 + t, 1.0 + t + 1e-7 * t * t], t).unwrap();
    }
    let strict = LsqParams {
        max_condition: 1e6,
        ..LsqParams::default()
    };
    match ls.solve(&strict) {
        Err(Error::IllConditioned {
            condition,
            max_condition,
        }) => {
            assert!(condition > 1e6 && condition < 1e10, "condition {condition}");
            assert_eq!(max_condition, 1e6);
        }
        other => panic!("expected IllConditioned, got {other:?}"),
    }
    let lax = LsqParams {
        max_condition: f64::INFINITY,
        ..LsqParams::default()
    };
    let sol = ls.solve(&lax).unwrap();
    assert!(sol.condition > 1e6);
}

#[test]
fn bad_input_is_an_error_and_leaves_the_system_unchanged() {
    let mut ls = LeastSquares::new(2).unwrap();
    ls.push_row(&[1.0, 2.0], 3.0).unwrap();
    assert!(matches!(
        ls.push_row(&[1.0], 3.0),
        Err(Error::DimensionMismatch {
            expected: 2,
            got: 1,
            ..
        })
    ));
    assert!(matches!(
        ls.push_row(&[1.0, f64::NAN], 3.0),
        Err(Error::NonFinite { index: 1, .. })
    ));
    assert!(matches!(
        ls.push_row(&[1.0, 1.0], f64::INFINITY),
        Err(Error::NonFinite { .. })
    ));
    assert_eq!(ls.rows(), 1);
    assert!(matches!(
        LeastSquares::new(0),
        Err(Error::InvalidArgument { .. })
    ));
    let a = Mat::from_fn(3, 1, |i, _| if i == 2 { f64::NAN } else { 1.0 });
    assert!(matches!(
        lsq::solve(a.as_ref(), &[1.0, 2.0, 3.0], &LsqParams::default()),
        Err(Error::NonFinite { index: 2, .. })
    ));
    assert!(matches!(
        lsq::solve(a.as_ref(), &[1.0], &LsqParams::default()),
        Err(Error::DimensionMismatch { .. })
    ));
    let bad = LsqParams {
        max_condition: 0.5,
        ..LsqParams::default()
    };
    assert!(matches!(
        ls.solve(&bad),
        Err(Error::InvalidArgument {
            name: "max_condition",
            ..
        })
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The least-squares residual is orthogonal to every column (the normal equations hold),
    /// and both methods agree, on random well-posed systems.
    #[test]
    fn residual_is_orthogonal_to_the_columns(seed in any::<u64>(), m in 8usize..60, n in 1usize..6) {
        let (ls, rows, b) = random_system(m, n, seed);
        let qr = ls.solve(&params(LsqMethod::Qr));
        prop_assume!(qr.is_ok());
        let qr = qr.unwrap();
        let chol = ls.solve(&params(LsqMethod::NormalCholesky)).unwrap();
        let r: Vec<f64> = rows.iter().zip(&b)
            .map(|(row, b)| row.iter().zip(&qr.x).map(|(a, x)| a * x).sum::<f64>() - b)
            .collect();
        for j in 0..n {
            let dot: f64 = rows.iter().zip(&r).map(|(row, r)| row[j] * r).sum();
            prop_assert!(dot.abs() < 1e-10 * m as f64, "column {j}: A'r = {dot}");
        }
        let scale = qr.condition * qr.condition * 1e-13;
        for (a, b) in qr.x.iter().zip(&chol.x) {
            prop_assert!((a - b).abs() < scale.max(1e-11) * (1.0 + a.abs()), "{a} vs {b}");
        }
    }
}
