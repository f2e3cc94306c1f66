//! Trajectory alignment and absolute trajectory error, the way `evo_ape --align` computes
//! them.
//!
//! The dissertation evaluates trajectories by the ATE (2.10) after a rigid alignment. This
//! module gives the two pieces:
//!
//! - [`associate`]: pair the stamps of two trajectories, each estimate stamp with the
//!   nearest reference stamp within `max_diff_s` (evo's `associate_trajectories`, default
//!   0.01 s), one to one, in time order;
//! - [`umeyama`]: the least-squares similarity or rigid transform between paired points
//!   (Umeyama 1991, "Least-squares estimation of transformation parameters between two
//!   point patterns"), with the reflection fix;
//! - [`ate`]: align (rigid SE(3) by default, i.e. no scale, as `evo_ape tum --align`) and
//!   return the RMS, mean, median and maximum of the translation errors.

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::{Error, Result};

/// A similarity transform `x -> scale * R x + t` (scale 1 for a rigid one).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    /// Rotation `R` (reference_from_estimate).
    pub rotation: Rotation3<f64>,
    /// Translation `t` (reference frame, units of the points).
    pub translation: Vector3<f64>,
    /// Scale (1 when the scale was not estimated).
    pub scale: f64,
}

impl Similarity {
    /// Applies the transform to a point.
    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.scale * (self.rotation * p) + self.translation
    }
}

/// Least-squares transform mapping `estimate[i]` onto `reference[i]` (Umeyama 1991):
/// minimizes `sum |reference_i - (s R estimate_i + t)|^2` over rotations `R` (det +1),
/// translations `t` and, when `with_scale`, the scale `s > 0`.
///
/// Errors: [`Error::DimensionMismatch`] for slices of different lengths,
/// [`Error::TooFewSamples`] below 3 pairs, [`Error::NonFinite`], and
/// [`Error::RankDeficient`] when the estimate points are (numerically) collinear, so the
/// rotation is not determined.
pub fn umeyama(
    estimate: &[Vector3<f64>],
    reference: &[Vector3<f64>],
    with_scale: bool,
) -> Result<Similarity> {
    if estimate.len() != reference.len() {
        return Err(Error::DimensionMismatch {
            what: "reference points",
            expected: estimate.len(),
            got: reference.len(),
        });
    }
    let n = estimate.len();
    if n < 3 {
        return Err(Error::TooFewSamples {
            what: "Umeyama alignment",
            needed: 3,
            got: n,
        });
    }
    for (what, pts) in [
        ("estimate points", estimate),
        ("reference points", reference),
    ] {
        if let Some(index) = pts.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(Error::NonFinite { what, index });
        }
    }
    let nf = n as f64;
    let mean_e = estimate.iter().sum::<Vector3<f64>>() / nf;
    let mean_r = reference.iter().sum::<Vector3<f64>>() / nf;
    let mut cov = Matrix3::zeros();
    let mut var_e = 0.0;
    for (e, r) in estimate.iter().zip(reference) {
        let de = e - mean_e;
        cov += (r - mean_r) * de.transpose();
        var_e += de.norm_squared();
    }
    cov /= nf;
    var_e /= nf;
    let svd = cov.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(Error::invalid(
            "points",
            "SVD of the cross-covariance failed",
        ));
    };
    let sv = svd.singular_values;
    // Rank of the cross-covariance: two non-zero singular values fix the rotation.
    let mut sorted = [sv[0], sv[1], sv[2]];
    sorted.sort_by(|a, b| b.total_cmp(a));
    let tolerance = 1e-10;
    if sorted[0] <= 0.0 || sorted[1] <= tolerance * sorted[0] {
        return Err(Error::RankDeficient {
            rank: usize::from(sorted[0] > 0.0),
            cols: 3,
            ratio: if sorted[0] > 0.0 {
                sorted[1] / sorted[0]
            } else {
                0.0
            },
            tolerance,
        });
    }
    let mut s = Matrix3::identity();
    if (u.determinant() * v_t.determinant()) < 0.0 {
        // Reflection: flip the axis of the smallest singular value.
        let k = (0..3).min_by(|&a, &b| sv[a].total_cmp(&sv[b])).unwrap_or(2);
        s[(k, k)] = -1.0;
    }
    let r = u * s * v_t;
    let scale = if with_scale {
        let trace: f64 = (0..3).map(|i| sv[i] * s[(i, i)]).sum();
        trace / var_e
    } else {
        1.0
    };
    let rotation = Rotation3::from_matrix_unchecked(r);
    let translation = mean_r - scale * (rotation * mean_e);
    Ok(Similarity {
        rotation,
        translation,
        scale,
    })
}

/// Index pairs `(estimate, reference)` whose stamps differ by at most `max_diff_s`,
/// matching each estimate stamp with its nearest reference stamp, one to one and in time
/// order (as evo does). Both stamp lists must be sorted increasing.
///
/// Errors: [`Error::NonMonotonicStamps`] when a list is not strictly increasing,
/// [`Error::InvalidArgument`] for a negative or non-finite `max_diff_s`.
pub fn associate(
    estimate_t_s: &[f64],
    reference_t_s: &[f64],
    max_diff_s: f64,
) -> Result<Vec<(usize, usize)>> {
    if max_diff_s.is_nan() || max_diff_s.is_infinite() || max_diff_s < 0.0 {
        return Err(Error::invalid(
            "max_diff_s",
            format!("must be finite and >= 0, got {max_diff_s}"),
        ));
    }
    for stamps in [estimate_t_s, reference_t_s] {
        if let Some(index) = stamps.iter().position(|t| !t.is_finite()) {
            return Err(Error::NonFinite {
                what: "stamps",
                index,
            });
        }
        if let Some(i) = stamps.windows(2).position(|w| w[1] <= w[0]) {
            return Err(Error::NonMonotonicStamps {
                index: i + 1,
                t_s: stamps[i + 1],
            });
        }
    }
    let mut pairs = Vec::new();
    let mut j = 0usize;
    for (i, &t) in estimate_t_s.iter().enumerate() {
        // Advance j to the nearest reference stamp at or after the last matched one.
        while j + 1 < reference_t_s.len()
            && (reference_t_s[j + 1] - t).abs() <= (reference_t_s[j] - t).abs()
        {
            j += 1;
        }
        let Some(&r) = reference_t_s.get(j) else {
            break;
        };
        if (r - t).abs() <= max_diff_s {
            pairs.push((i, j));
            j += 1;
            if j >= reference_t_s.len() {
                break;
            }
        }
    }
    Ok(pairs)
}

/// How [`ate`] aligns the estimate before measuring.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Alignment {
    /// Rigid SE(3) (`evo_ape --align`): rotation and translation, no scale.
    #[default]
    Rigid,
    /// Similarity Sim(3) (`evo_ape --align --correct_scale`).
    Similarity,
    /// No alignment.
    None,
}

/// Absolute trajectory error statistics (units of the positions).
#[derive(Debug, Clone, PartialEq)]
pub struct AteStats {
    /// Root-mean-square of the translation errors (what (2.10) and evo's `rmse` report).
    pub rmse: f64,
    /// Mean error.
    pub mean: f64,
    /// Median error.
    pub median: f64,
    /// Largest error.
    pub max: f64,
    /// Number of associated pairs.
    pub pairs: usize,
    /// The alignment applied to the estimate (identity for [`Alignment::None`]).
    pub alignment: Similarity,
}

/// ATE (2.10) of estimated positions against reference positions already paired
/// (`estimate[i]` with `reference[i]`): align as asked, then statistics of
/// `|reference_i - align(estimate_i)|`.
///
/// Errors: as [`umeyama`] (at least 3 pairs for an alignment, 1 without).
pub fn ate(
    estimate: &[Vector3<f64>],
    reference: &[Vector3<f64>],
    alignment: Alignment,
) -> Result<AteStats> {
    let transform = match alignment {
        Alignment::Rigid => umeyama(estimate, reference, false)?,
        Alignment::Similarity => umeyama(estimate, reference, true)?,
        Alignment::None => {
            if estimate.len() != reference.len() {
                return Err(Error::DimensionMismatch {
                    what: "reference points",
                    expected: estimate.len(),
                    got: reference.len(),
                });
            }
            if estimate.is_empty() {
                return Err(Error::TooFewSamples {
                    what: "ATE",
                    needed: 1,
                    got: 0,
                });
            }
            Similarity {
                rotation: Rotation3::identity(),
                translation: Vector3::zeros(),
                scale: 1.0,
            }
        }
    };
    let mut errors: Vec<f64> = estimate
        .iter()
        .zip(reference)
        .map(|(e, r)| (r - transform.apply(e)).norm())
        .collect();
    if let Some(index) = errors.iter().position(|e| !e.is_finite()) {
        return Err(Error::NonFinite {
            what: "positions",
            index,
        });
    }
    let n = errors.len() as f64;
    let rmse = (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    let mean = errors.iter().sum::<f64>() / n;
    let max = errors.iter().copied().fold(0.0, f64::max);
    errors.sort_by(f64::total_cmp);
    let k = errors.len();
    let median = if k % 2 == 1 {
        errors[k / 2]
    } else {
        0.5 * (errors[k / 2 - 1] + errors[k / 2])
    };
    Ok(AteStats {
        rmse,
        mean,
        median,
        max,
        pairs: k,
        alignment: transform,
    })
}

/// The ATE (2.10) of a stamped estimate against a stamped reference: both rigid and
/// similarity statistics, and the per-pair errors and aligned points for plots.
#[derive(Debug, Clone, PartialEq)]
pub struct StampedAte {
    /// Statistics after the rigid SE(3) alignment (the dissertation's ATE).
    pub rigid: AteStats,
    /// Statistics after a similarity Sim(3) alignment: what remains once the scale error
    /// is removed.
    pub similarity: AteStats,
    /// Per associated pair: the estimate's stamp (s) and its error after the rigid
    /// alignment.
    pub errors: Vec<(f64, f64)>,
    /// Per associated pair: the estimate after the rigid alignment (reference frame).
    pub aligned: Vec<Vector3<f64>>,
    /// Per associated pair: the reference position.
    pub reference: Vec<Vector3<f64>>,
}

/// ATE (2.10) of estimated positions stamped `estimate_t_s` against reference positions
/// stamped `reference_t_s`, the way `evo_ape tum --align` computes it: [`associate`]
/// within `max_diff_s`, then [`ate`] after the rigid and the similarity alignment.
///
/// Errors: [`Error::DimensionMismatch`] when a stamp list and its positions differ in
/// length; otherwise as [`associate`] and [`ate`] (fewer than 3 associated pairs is
/// [`Error::TooFewSamples`]).
pub fn evaluate_ate(
    estimate_t_s: &[f64],
    estimate: &[Vector3<f64>],
    reference_t_s: &[f64],
    reference: &[Vector3<f64>],
    max_diff_s: f64,
) -> Result<StampedAte> {
    for (what, stamps, points) in [
        ("estimate positions", estimate_t_s, estimate),
        ("reference positions", reference_t_s, reference),
    ] {
        if stamps.len() != points.len() {
            return Err(Error::DimensionMismatch {
                what,
                expected: stamps.len(),
                got: points.len(),
            });
        }
    }
    let pairs = associate(estimate_t_s, reference_t_s, max_diff_s)?;
    let e: Vec<Vector3<f64>> = pairs.iter().map(|&(i, _)| estimate[i]).collect();
    let r: Vec<Vector3<f64>> = pairs.iter().map(|&(_, j)| reference[j]).collect();
    let rigid = ate(&e, &r, Alignment::Rigid)?;
    let similarity = ate(&e, &r, Alignment::Similarity)?;
    let aligned: Vec<Vector3<f64>> = e.iter().map(|p| rigid.alignment.apply(p)).collect();
    let errors = pairs
        .iter()
        .zip(aligned.iter().zip(&r))
        .map(|(&(i, _), (a, b))| (estimate_t_s[i], (a - b).norm()))
        .collect();
    Ok(StampedAte {
        rigid,
        similarity,
        errors,
        aligned,
        reference: r,
    })
}
