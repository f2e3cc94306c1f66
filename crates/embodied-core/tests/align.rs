//! Umeyama alignment, stamp association and ATE against constructed truths.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::Error;
use embodied_core::align::{Alignment, associate, ate, evaluate_ate, umeyama};
use embodied_core::so3;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_points(rng: &mut ChaCha8Rng, n: usize) -> Vec<Vector3<f64>> {
    (0..n)
        .map(|_| {
            Vector3::new(
                rng.random_range(-5.0..5.0),
                rng.random_range(-5.0..5.0),
                rng.random_range(-1.0..1.0),
            )
        })
        .collect()
}

#[test]
fn umeyama_recovers_a_known_rigid_and_similarity_transform() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for trial in 0..50 {
        let est = random_points(&mut rng, 20);
        let phi = Vector3::new(
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
        );
        let r = so3::exp(&phi);
        let t = Vector3::new(rng.random_range(-10.0..10.0), 1.0, -2.0);
        let s = rng.random_range(0.2..5.0);
        let rigid_ref: Vec<_> = est.iter().map(|p| r * p + t).collect();
        let sim_ref: Vec<_> = est.iter().map(|p| s * (r * p) + t).collect();
        let a = umeyama(&est, &rigid_ref, false).unwrap();
        assert!(
            (a.rotation.matrix() - r.matrix()).amax() < 1e-9,
            "trial {trial}"
        );
        assert!((a.translation - t).amax() < 1e-8, "trial {trial}");
        assert_eq!(a.scale, 1.0);
        let b = umeyama(&est, &sim_ref, true).unwrap();
        assert!(
            (b.scale - s).abs() < 1e-9 * s,
            "trial {trial}: {} vs {s}",
            b.scale
        );
        assert!(
            (b.rotation.matrix() - r.matrix()).amax() < 1e-9,
            "trial {trial}"
        );
        assert!((b.translation - t).amax() < 1e-8, "trial {trial}");
    }
}

#[test]
fn umeyama_returns_a_proper_rotation_for_a_mirrored_point_set() {
    // A mirror image of the estimate cannot be reached by a rotation; the answer must still
    // have determinant +1 (the reflection fix), and be the best rotation (error below the
    // unaligned one).
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let est = random_points(&mut rng, 30);
    let mirrored: Vec<_> = est.iter().map(|p| Vector3::new(-p.x, p.y, p.z)).collect();
    let a = umeyama(&est, &mirrored, false).unwrap();
    assert!((a.rotation.matrix().determinant() - 1.0).abs() < 1e-12);
    let aligned = ate(&est, &mirrored, Alignment::Rigid).unwrap();
    let raw = ate(&est, &mirrored, Alignment::None).unwrap();
    assert!(aligned.rmse <= raw.rmse + 1e-12);
}

#[test]
fn ate_measures_known_offsets_after_alignment() {
    // Reference = rigid transform of the estimate + offsets of length 0.1 along +-z
    // (alternating sign, so their mean is zero and alignment cannot absorb them for a
    // symmetric planar estimate): every error is exactly 0.1 after alignment.
    let est: Vec<_> = (0..40)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / 40.0;
            Vector3::new(3.0 * a.cos(), 3.0 * a.sin(), 0.0)
        })
        .collect();
    let r = so3::exp(&Vector3::new(0.3, -0.2, 1.0));
    let t = Vector3::new(1.0, 2.0, 3.0);
    let offset = |i: usize| Vector3::new(0.0, 0.0, if i % 2 == 0 { 0.1 } else { -0.1 });
    let reference: Vec<_> = est
        .iter()
        .enumerate()
        .map(|(i, p)| r * (p + offset(i)) + t)
        .collect();
    let stats = ate(&est, &reference, Alignment::Rigid).unwrap();
    assert!((stats.rmse - 0.1).abs() < 1e-9, "rmse {}", stats.rmse);
    assert!((stats.max - 0.1).abs() < 1e-9 && (stats.median - 0.1).abs() < 1e-9);
    assert_eq!(stats.pairs, 40);
    // Without alignment the error is the rigid displacement, much larger.
    assert!(ate(&est, &reference, Alignment::None).unwrap().rmse > 1.0);
}

#[test]
fn degenerate_and_bad_input_are_errors() {
    let line: Vec<_> = (0..10)
        .map(|i| Vector3::new(i as f64, 2.0 * i as f64, 0.0))
        .collect();
    assert!(matches!(
        umeyama(&line, &line, false),
        Err(Error::RankDeficient { .. })
    ));
    let two = [Vector3::zeros(), Vector3::x()];
    assert!(matches!(
        umeyama(&two, &two, false),
        Err(Error::TooFewSamples { .. })
    ));
    let three = [Vector3::zeros(), Vector3::x(), Vector3::y()];
    assert!(matches!(
        umeyama(&three, &two, false),
        Err(Error::DimensionMismatch { .. })
    ));
    let nan = [
        Vector3::zeros(),
        Vector3::x(),
        Vector3::new(f64::NAN, 0.0, 0.0),
    ];
    assert!(matches!(
        umeyama(&nan, &three, false),
        Err(Error::NonFinite { index: 2, .. })
    ));
}

#[test]
fn association_pairs_nearest_stamps_within_the_tolerance_one_to_one() {
    // Estimate at 30 Hz, reference at 100 Hz with a 2 ms offset: each estimate stamp pairs
    // with the nearest reference stamp.
    let est: Vec<f64> = (0..30).map(|i| i as f64 / 30.0).collect();
    let reference: Vec<f64> = (0..100).map(|i| i as f64 / 100.0 + 0.002).collect();
    let pairs = associate(&est, &reference, 0.01).unwrap();
    assert_eq!(pairs.len(), 30);
    for &(i, j) in &pairs {
        let best = reference
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 - est[i]).abs().total_cmp(&(b.1 - est[i]).abs()))
            .unwrap()
            .0;
        assert_eq!(j, best, "estimate {i}");
    }
    // A gap in the reference: estimates inside it are dropped.
    let gappy: Vec<f64> = reference
        .iter()
        .copied()
        .filter(|t| !(0.3..0.6).contains(t))
        .collect();
    let pairs = associate(&est, &gappy, 0.01).unwrap();
    assert!(pairs.iter().all(|&(i, _)| !(0.31..0.59).contains(&est[i])));
    assert!(pairs.len() < 30 && pairs.len() > 15);
    // One to one: a denser estimate than reference never reuses a reference stamp.
    let dense: Vec<f64> = (0..200).map(|i| i as f64 / 200.0).collect();
    let pairs = associate(&dense, &reference, 0.01).unwrap();
    let mut used: Vec<usize> = pairs.iter().map(|p| p.1).collect();
    used.dedup();
    assert_eq!(used.len(), pairs.len());
    assert!(matches!(
        associate(&[0.0, 0.0], &reference, 0.01),
        Err(Error::NonMonotonicStamps { index: 1, .. })
    ));
    assert!(matches!(
        associate(&est, &reference, -1.0),
        Err(Error::InvalidArgument { .. })
    ));
}

#[test]
fn stamped_ate_matches_a_hand_computed_case_after_a_rigid_motion() {
    // Reference: corners of a 2 m square. Estimate: the same corners with +-d along z in
    // a checker pattern (zero mean, no rotational component: the cross-covariance is
    // diag(4, 4, 0), so the optimal alignment is the identity), then moved by an
    // arbitrary rigid motion. By hand, every error is d after alignment: ATE = d.
    let d = 0.03;
    let reference = [
        Vector3::new(1.0, 1.0, 0.0),
        Vector3::new(-1.0, 1.0, 0.0),
        Vector3::new(-1.0, -1.0, 0.0),
        Vector3::new(1.0, -1.0, 0.0),
    ];
    let sign = [1.0, -1.0, 1.0, -1.0];
    let motion =
        nalgebra::Isometry3::new(Vector3::new(3.0, -2.0, 0.5), Vector3::new(0.3, -0.2, 1.1));
    let est: Vec<Vector3<f64>> = reference
        .iter()
        .zip(sign)
        .map(|(p, s)| motion * (p + Vector3::new(0.0, 0.0, s * d)))
        .collect();
    // Estimate stamps 4 ms late: still associated within evo's 10 ms.
    let ref_t = [0.0, 0.1, 0.2, 0.3];
    let est_t = ref_t.map(|t| t + 0.004);
    let r = evaluate_ate(&est_t, &est, &ref_t, &reference, 0.01).unwrap();
    assert_eq!(r.rigid.pairs, 4);
    assert!((r.rigid.rmse - d).abs() < 1e-9, "{}", r.rigid.rmse);
    for (&(t, e), t_est) in r.errors.iter().zip(est_t) {
        assert!((e - d).abs() < 1e-9);
        assert_eq!(t, t_est);
    }
    for (a, p) in r.aligned.iter().zip(&reference) {
        assert!((a - p).norm() <= d + 1e-9);
    }
    // 20 ms late: nothing associates, an error rather than a number.
    let late = ref_t.map(|t| t + 0.02);
    assert!(matches!(
        evaluate_ate(&late, &est, &ref_t, &reference, 0.01),
        Err(Error::TooFewSamples { .. })
    ));
}

#[test]
fn stamped_ate_similarity_removes_a_known_scale_error() {
    // An estimate at half the scale of the reference, rotated and moved: the rigid ATE is
    // large, the similarity ATE vanishes and its scale is 2.
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let reference = random_points(&mut rng, 30);
    let motion =
        nalgebra::Isometry3::new(Vector3::new(-1.0, 4.0, 2.0), Vector3::new(-0.4, 0.7, 0.2));
    let est: Vec<Vector3<f64>> = reference.iter().map(|p| motion * (0.5 * p)).collect();
    let t: Vec<f64> = (0..30).map(|i| f64::from(i) * 0.05).collect();
    let r = evaluate_ate(&t, &est, &t, &reference, 0.01).unwrap();
    assert!(r.similarity.rmse < 1e-9, "{}", r.similarity.rmse);
    assert!((r.similarity.alignment.scale - 2.0).abs() < 1e-9);
    assert!(r.rigid.rmse > 0.5, "{}", r.rigid.rmse);
    // A stamp list longer than its positions is a dimension error, not a panic.
    assert!(matches!(
        evaluate_ate(&t, &est[..29], &t, &reference, 0.01),
        Err(Error::DimensionMismatch { .. })
    ));
}
