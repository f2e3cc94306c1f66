//! The monotone line search along one Gauss–Newton step: the extrapolated step (if any),
//! the full step, then halvings, until the loss over the pixels valid before and after
//! does not increase, so the sequence of losses never rises.

use embodied_core::image::GrayImage;

use super::params::{RejectedExtrapolation, SmallStepPolicy};
use super::pass::dispatch_pass;
use super::{Info, Solver, Status, StepRecord};
use crate::linalg::MAX_COLS;
use crate::warp::Warp;

/// The estimate a solve iterates on: the warp and the image-side photometric
/// normalization `alpha I + beta ~ T`.
pub(super) struct Iterate<W> {
    pub(super) warp: W,
    pub(super) alpha: f64,
    pub(super) beta: f64,
}

/// One Gauss–Newton step to search along.
pub(super) struct GaussNewtonStep {
    /// The step `H^-1 sum SD^T r` (warp, then gain and bias).
    pub(super) delta: [f64; MAX_COLS],
    /// Its size (pixels, largest corner displacement).
    pub(super) step_px: f64,
    /// Whether its photometric part is below `photometric_tol` (or not estimated).
    pub(super) photometric_small: bool,
    /// The Anderson-extrapolated increment, tried first when present.
    pub(super) extrapolated: Option<[f64; MAX_COLS]>,
}

/// How a line search ended.
pub(super) enum LineSearch {
    /// A trial was accepted, `applied` the increment taken; the solve goes on.
    Accepted { applied: [f64; MAX_COLS] },
    /// The solve ends with this status (converged at the loss tolerance or the noise
    /// floor, or diverged).
    Ended(Status),
}

impl<W: Warp> Solver<W> {
    /// Searches along `step` from `it`: on acceptance `it` and `self.cur` hold the new
    /// estimate and its pass; `info` counts the passes and halvings.
    pub(super) fn line_search(
        &mut self,
        image: &GrayImage,
        step: &GaussNewtonStep,
        it: &mut Iterate<W>,
        info: &mut Info,
    ) -> LineSearch {
        let GaussNewtonStep {
            delta,
            step_px,
            photometric_small,
            extrapolated,
        } = step;
        let (step_px, photometric_small) = (*step_px, *photometric_small);
        let n_warp = self.tpl.n_warp;
        let n_cols = self.tpl.n_cols;
        let nf = self.tpl.len() as f64;
        let robust = self.robust();
        let first_trial = if extrapolated.is_some() { -1 } else { 0 };
        let mut s = 1.0f64;
        let mut scaled = [0.0f64; MAX_COLS];
        // Whether the loss rejected the extrapolated step (trial -1).
        let mut extrapolation_rejected = false;
        for trial in first_trial..=self.params.max_halvings as i64 {
            if trial == 0
                && extrapolation_rejected
                && self.params.rejected_extrapolation == RejectedExtrapolation::Stop
                && step_px <= self.params.stall_step_px
            {
                return LineSearch::Ended(Status::Converged);
            }
            if trial > 0 {
                if self.params.small_step == SmallStepPolicy::Stop
                    && step_px <= self.params.stall_step_px
                {
                    break;
                }
                s *= 0.5;
                if s * step_px < self.params.step_tol_px && photometric_small {
                    // A step below the tolerance would be "converged" anyway.
                    break;
                }
                info.halvings += 1;
            }
            match (trial, extrapolated) {
                (-1, Some(x)) => scaled = *x,
                _ => {
                    for (o, d) in scaled.iter_mut().zip(delta).take(n_cols) {
                        *o = s * d;
                    }
                }
            }
            let mut cand = it.warp.clone();
            if cand.compose_inverse_increment(&scaled[..n_warp]).is_err() {
                continue;
            }
            let (ca, cb) = if self.params.photometric {
                let d = 1.0 + scaled[n_warp];
                if d.is_nan() || d <= 0.1 {
                    continue;
                }
                (it.alpha / d, (it.beta - scaled[n_warp + 1]) / d)
            } else {
                (it.alpha, it.beta)
            };
            dispatch_pass(
                &self.tpl,
                &cand,
                self.pixel_model(ca, cb),
                robust,
                image,
                &mut self.cand,
            );
            info.passes += 1;
            let Some((before, after)) = self.common_losses(
                &it.warp,
                self.pixel_model(it.alpha, it.beta),
                &cand,
                self.pixel_model(ca, cb),
                image,
            ) else {
                continue;
            };
            if after <= before {
                std::mem::swap(&mut self.cur, &mut self.cand);
                *it = Iterate {
                    warp: cand,
                    alpha: ca,
                    beta: cb,
                };
                self.history.push(self.cur.mean_loss());
                if self.steps.len() < self.steps.capacity() {
                    self.steps.push(StepRecord {
                        common_loss_before: before,
                        common_loss_after: after,
                        loss: self.cur.mean_loss(),
                        valid_fraction: self.cur.n_valid as f64 / nf,
                        step_scale: s,
                        step_px: s * step_px,
                    });
                }
                let rel = (before - after) / before.max(f64::MIN_POSITIVE);
                if rel < self.params.loss_rel_tol {
                    return LineSearch::Ended(Status::Converged);
                }
                return LineSearch::Accepted { applied: scaled };
            }
            extrapolation_rejected = trial == -1;
        }
        LineSearch::Ended(if step_px <= self.params.stall_step_px {
            Status::Converged
        } else {
            Status::Diverged
        })
    }
}
