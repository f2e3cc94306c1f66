//! The basin measurement reports plain, plausible numbers and rejects nonsense.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use lk_tracker::Error;
use lk_tracker::basin::{BasinConfig, Perturbation, WarpKind, measure};

#[test]
fn translation_basin_succeeds_near_and_fails_far() {
    let config = BasinConfig {
        magnitudes: vec![1.0, 40.0],
        trials: 10,
        seed: 3,
        ..BasinConfig::default()
    };
    let c = measure(WarpKind::Translation, Perturbation::Shift, &config).unwrap();
    assert_eq!(c.warp, "translation");
    assert_eq!(c.points.len(), 2);
    assert_eq!(c.points[0].success_rate, 1.0, "{c:?}");
    assert!(c.points[0].median_error_px < 0.05, "{c:?}");
    assert!(c.points[1].success_rate < 0.5, "{c:?}");
    assert_eq!(c.reach_95, Some(1.0));
    // Deterministic in the seed.
    assert_eq!(
        c,
        measure(WarpKind::Translation, Perturbation::Shift, &config).unwrap()
    );
}

#[test]
fn inapplicable_perturbations_and_empty_configs_are_errors() {
    let config = BasinConfig {
        magnitudes: vec![1.0],
        trials: 1,
        ..BasinConfig::default()
    };
    assert!(matches!(
        measure(WarpKind::Translation, Perturbation::Scale, &config),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        measure(WarpKind::Affine, Perturbation::Rotation3d, &config),
        Err(Error::InvalidParameter { .. })
    ));
    let empty = BasinConfig::default();
    assert!(matches!(
        measure(WarpKind::Affine, Perturbation::Shift, &empty),
        Err(Error::InvalidParameter { .. })
    ));
}
