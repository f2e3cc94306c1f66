//! The inverse-compositional Gauss–Newton solver with a monotone line search.
//!
//! See the crate documentation for the equations and the loss definition.

mod anderson;
mod info;
mod line_search;
mod params;
mod pass;

pub use info::{Info, Status, StepRecord, TemplateInfo};
pub use params::{Loss, Photometric, RejectedExtrapolation, SmallStepPolicy, SolverParams};

use anderson::anderson_step;
use line_search::{GaussNewtonStep, Iterate, LineSearch};
use pass::{Eval, PixelModel, dispatch_pass, rho_at};

use embodied_core::image::GrayImage;

use crate::linalg::{Cholesky, MAX_COLS, Sym};
use crate::template::{Rect, TemplateData};
use crate::warp::Warp;
use crate::{Error, Result};

/// `h -= sum SD^T SD` over the pixels `invalid` (in their order), `C` columns.
fn downdate<const C: usize>(tpl: &TemplateData, invalid: &[u32], h: &mut Sym) {
    for &i in invalid {
        let sd = tpl.sd_row_c::<C>(i as usize);
        for a in 0..C {
            for b in 0..C {
                h[a * MAX_COLS + b] -= f64::from(sd[a]) * f64::from(sd[b]);
            }
        }
    }
}

/// Inverse-compositional Lucas–Kanade for one template and warp type `W`.
///
/// Build once per template ([`Solver::new`], [`Solver::set_template`]): the template
/// pixels, steepest-descent images and Gauss–Newton Hessian are precomputed. Then
/// [`Solver::solve`] aligns any number of images; a solve allocates nothing.
#[derive(Clone, Debug)]
pub struct Solver<W: Warp> {
    params: SolverParams,
    geometry: W::Geometry,
    tpl: TemplateData,
    cur: Eval,
    cand: Eval,
    history: Vec<f64>,
    steps: Vec<StepRecord>,
}

impl<W: Warp> Solver<W> {
    /// Precomputes the template `template` restricted to `rect`, for warps with `geometry`.
    ///
    /// # Errors
    /// [`Error::EmptyRect`], [`Error::RectOutsideTemplate`], [`Error::NonFinite`] (template
    /// pixels), [`Error::TooFewPixels`], [`Error::InvalidParameter`] (solver parameters).
    pub fn new(
        template: &GrayImage,
        rect: Rect,
        geometry: W::Geometry,
        params: SolverParams,
    ) -> Result<Self> {
        params.check()?;
        let mut s = Self {
            history: Vec::with_capacity(params.max_iterations + 1),
            steps: Vec::with_capacity(params.max_iterations),
            params,
            geometry,
            tpl: TemplateData::default(),
            cur: Eval::with_capacity(0),
            cand: Eval::with_capacity(0),
        };
        s.set_template(template, rect)?;
        Ok(s)
    }

    /// Replaces the template (and rectangle), reusing the buffers.
    ///
    /// # Errors
    /// As [`Solver::new`].
    pub fn set_template(&mut self, template: &GrayImage, rect: Rect) -> Result<()> {
        let id = W::identity(&self.geometry);
        self.tpl.build(
            template,
            rect,
            &id,
            self.params.selection,
            self.params.gradient,
            self.params.photometric,
        )?;
        let n = self.tpl.len();
        for e in [&mut self.cur, &mut self.cand] {
            e.invalid.clear();
            e.invalid.reserve(n);
        }
        Ok(())
    }

    /// The solver parameters.
    pub fn params(&self) -> &SolverParams {
        &self.params
    }

    /// Changes the stopping tolerance [`SolverParams::step_tol_px`] (the template data
    /// does not depend on it).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `tol_px` is finite and positive.
    pub fn set_step_tol_px(&mut self, tol_px: f64) -> Result<()> {
        if !(tol_px.is_finite() && tol_px > 0.0) {
            return Err(Error::invalid(
                "step_tol_px",
                format!("must be finite and positive, got {tol_px}"),
            ));
        }
        self.params.step_tol_px = tol_px;
        Ok(())
    }

    /// The warp geometry (corners, intrinsics) of this template.
    pub fn geometry(&self) -> &W::Geometry {
        &self.geometry
    }

    /// The template rectangle.
    pub fn rect(&self) -> Rect {
        self.tpl.rect.unwrap_or(Rect::new(0, 0, 0, 0))
    }

    /// The template's size and conditioning.
    pub fn template_info(&self) -> TemplateInfo {
        TemplateInfo {
            num_pixels: self.tpl.len(),
            hessian_ratio: self.tpl.hessian_ratio,
            gradient_rms: self.tpl.gradient_rms,
            template_std: self.tpl.template_std,
            textured: self.textured(),
        }
    }

    /// The corner error (RMS over the four rectangle corners, pixels) that white image
    /// noise of standard deviation `noise_sigma` causes to first order: the Cramér–Rao
    /// bound `sqrt(sigma^2 mean_c trace(J_c H^-1 J_c^T))` of the linearized problem, `J_c`
    /// the warp Jacobian at corner `c`. `None` when the Hessian is singular.
    pub fn predicted_corner_rms_px(&self, noise_sigma: f64) -> Option<f64> {
        let chol = self.tpl.chol.as_ref()?;
        let mut sum = 0.0;
        for j in &self.tpl.corner_jacobians {
            for row in 0..2 {
                let mut b = [0.0; MAX_COLS];
                for (k, bk) in b.iter_mut().enumerate().take(self.tpl.n_warp) {
                    *bk = j[(row, k)];
                }
                let x = chol.solve(&b);
                sum += b.iter().zip(&x).map(|(a, c)| a * c).sum::<f64>();
            }
        }
        Some(noise_sigma * (sum / 4.0).sqrt())
    }

    fn textured(&self) -> bool {
        self.tpl.chol.is_some()
            && self.tpl.hessian_ratio >= self.params.min_hessian_ratio
            && self.tpl.gradient_rms >= self.params.min_gradient_rms
    }

    /// The mean loss over the valid pixels at the start and after each accepted step of
    /// the last solve. Non-increasing while no pixel leaves or enters the image; in
    /// general the guarantee is per step, over the pixels valid on both sides of it
    /// ([`Solver::step_history`]).
    pub fn loss_history(&self) -> &[f64] {
        &self.history
    }

    /// The accepted steps of the last solve.
    pub fn step_history(&self) -> &[StepRecord] {
        &self.steps
    }

    /// Aligns `image` to the template, starting from `initial` (gain and bias from 0).
    ///
    /// # Errors
    /// See [`Solver::solve_with_photometric`].
    pub fn solve(&mut self, image: &GrayImage, initial: &W) -> Result<(W, Info)> {
        self.solve_with_photometric(image, initial, Photometric::default())
    }

    /// Aligns `image` to the template from `initial` and (when the solver estimates them)
    /// the initial gain and bias. Returns the estimate and what happened; a failure to
    /// align is a [`Status`], not an error.
    ///
    /// # Errors
    /// [`Error::ImageTooSmall`] below 2 x 2 pixels, [`Error::GeometryMismatch`] when
    /// `initial`'s geometry is not the solver's, [`Error::NonFinite`] when the image holds
    /// NaN/infinity where the template samples it, [`Error::InvalidParameter`] on an
    /// invalid photometric start.
    pub fn solve_with_photometric(
        &mut self,
        image: &GrayImage,
        initial: &W,
        photometric: Photometric,
    ) -> Result<(W, Info)> {
        if image.width() < 2 || image.height() < 2 {
            return Err(Error::ImageTooSmall {
                what: "image",
                width: image.width(),
                height: image.height(),
                min_width: 2,
                min_height: 2,
            });
        }
        if image.len() > i32::MAX as usize {
            return Err(Error::invalid(
                "image",
                format!(
                    "{} x {} px exceeds 2^31 pixels",
                    image.width(),
                    image.height()
                ),
            ));
        }
        if initial.geometry() != &self.geometry {
            return Err(Error::GeometryMismatch {
                warp: W::NAME,
                reason: "the initial warp's geometry is not the solver's".into(),
            });
        }
        let (alpha, beta) = if self.params.photometric {
            photometric.to_normalization()?
        } else {
            (1.0, 0.0)
        };
        self.history.clear();
        self.steps.clear();
        let n = self.tpl.len();
        let mut info = Info {
            status: Status::InsufficientTexture,
            iterations: 0,
            passes: 0,
            halvings: 0,
            rms: f64::NAN,
            valid_fraction: f64::NAN,
            dropped: 0,
            loss: f64::NAN,
            initial_loss: f64::NAN,
            last_step_px: 0.0,
            photometric: Photometric::from_normalization(alpha, beta),
            num_pixels: n,
            hessian_ratio: self.tpl.hessian_ratio,
        };
        if !self.textured() {
            return Ok((initial.clone(), info));
        }
        let nf = n as f64;
        let mut it = Iterate {
            warp: initial.clone(),
            alpha,
            beta,
        };
        dispatch_pass(
            &self.tpl,
            &it.warp,
            self.pixel_model(alpha, beta),
            self.robust(),
            image,
            &mut self.cur,
        );
        info.passes = 1;
        if !self.cur.sum_rho.is_finite() {
            let index = image
                .as_slice()
                .iter()
                .position(|v| !v.is_finite())
                .unwrap_or(0);
            return Err(Error::NonFinite {
                what: "image",
                index,
            });
        }
        info.initial_loss = self.cur.mean_loss();
        self.history.push(self.cur.mean_loss());
        let n_warp = self.tpl.n_warp;
        let n_cols = self.tpl.n_cols;
        // Anderson memory: the last accepted step's Gauss–Newton step and the increment
        // applied for it.
        let mut memory: Option<([f64; MAX_COLS], [f64; MAX_COLS])> = None;
        let status = loop {
            if (self.cur.n_valid as f64) < self.params.min_valid_fraction * nf
                || self.cur.n_valid < n_cols
            {
                break Status::LeftImage;
            }
            if info.iterations >= self.params.max_iterations {
                break Status::MaxIterations;
            }
            info.iterations += 1;
            let Some(delta) = self.step(&self.cur) else {
                break if self.cur.invalid.is_empty() {
                    Status::InsufficientTexture
                } else {
                    Status::LeftImage
                };
            };
            let step_px = self.tpl.step_px(&delta);
            info.last_step_px = step_px;
            if !step_px.is_finite() {
                break Status::Diverged;
            }
            let photometric_small = !self.params.photometric || {
                let (dg, db) = (delta[n_warp], delta[n_warp + 1]);
                let (lo, hi) = self.tpl.t_range;
                (dg * lo + db).abs().max((dg * hi + db).abs()) < self.params.photometric_tol
            };
            if step_px < self.params.step_tol_px && photometric_small {
                break Status::Converged;
            }
            // The extrapolated step first (with `accelerate`, from the second step on).
            let extrapolated = match (self.params.accelerate, &memory) {
                (true, Some((f_prev, dx_prev))) => {
                    anderson_step(&self.tpl.hessian, n_cols, &delta, f_prev, dx_prev)
                }
                _ => None,
            };
            let step = GaussNewtonStep {
                delta,
                step_px,
                photometric_small,
                extrapolated,
            };
            match self.line_search(image, &step, &mut it, &mut info) {
                LineSearch::Accepted { applied } => memory = Some((delta, applied)),
                LineSearch::Ended(status) => break status,
            }
        };
        let Iterate { warp, alpha, beta } = it;
        let e = &self.cur;
        info.status = status;
        info.loss = e.mean_loss();
        info.rms = if e.n_valid > 0 {
            (e.sum_r2 / e.n_valid as f64).sqrt()
        } else {
            f64::NAN
        };
        info.valid_fraction = e.n_valid as f64 / nf;
        info.dropped = e.invalid.len();
        info.photometric = Photometric::from_normalization(alpha, beta);
        Ok((warp, info))
    }

    /// The mean losses of `self.cur` (at `warp`) and `self.cand` (at `cand`) over the
    /// pixels valid in both: the valid sums minus the pixels valid in only one of them
    /// (re-evaluated from the two sorted invalid lists; usually none). `None` when a sum
    /// is not finite or no pixel is common.
    fn common_losses(
        &self,
        warp: &W,
        model: PixelModel,
        cand: &W,
        cand_model: PixelModel,
        image: &GrayImage,
    ) -> Option<(f64, f64)> {
        let (cur, nxt) = (&self.cur, &self.cand);
        let (mut before, mut after) = (cur.sum_rho, nxt.sum_rho);
        let mut common = nxt.n_valid;
        if cur.invalid != nxt.invalid {
            let (a, b) = (&cur.invalid, &nxt.invalid);
            let (mut i, mut j) = (0, 0);
            while i < a.len() || j < b.len() {
                match (a.get(i), b.get(j)) {
                    (Some(x), Some(y)) if x == y => {
                        i += 1;
                        j += 1;
                    }
                    (Some(&x), y) if y.is_none_or(|&y| x < y) => {
                        // Invalid before, valid after: not common, remove from `after`.
                        after -= rho_at(&self.tpl, cand, cand_model, image, x as usize)?;
                        common -= 1;
                        i += 1;
                    }
                    (_, Some(&y)) => {
                        // Valid before, invalid after: remove from `before`.
                        before -= rho_at(&self.tpl, warp, model, image, y as usize)?;
                        j += 1;
                    }
                    _ => break,
                }
            }
        }
        if common == 0 || !(before.is_finite() && after.is_finite()) {
            return None;
        }
        let c = common as f64;
        Some((before.max(0.0) / c, after.max(0.0) / c))
    }

    /// Whether the loss is robust (its weighted Hessian is accumulated in each pass).
    fn robust(&self) -> bool {
        matches!(self.params.loss, Loss::Huber { .. })
    }

    /// The photometric normalization `alpha I + beta` and the loss of one pass.
    fn pixel_model(&self, alpha: f64, beta: f64) -> PixelModel {
        PixelModel {
            alpha: alpha as f32,
            beta: beta as f32,
            huber_k: match self.params.loss {
                Loss::L2 => f32::INFINITY,
                Loss::Huber { k } => k as f32,
            },
        }
    }

    /// The Gauss–Newton step `H^-1 sum SD^T r` for the sums of `e`, with `H` the template
    /// Hessian restricted to the valid pixels (L2) or the weighted Hessian (Huber).
    fn step(&self, e: &Eval) -> Option<[f64; MAX_COLS]> {
        let n_cols = self.tpl.n_cols;
        let robust = matches!(self.params.loss, Loss::Huber { .. });
        if !robust && e.invalid.is_empty() {
            return self.tpl.chol.as_ref().map(|c| c.solve(&e.g));
        }
        let h: Sym = if robust {
            e.h
        } else {
            let mut h = self.tpl.hessian;
            macro_rules! go {
                ($($c:literal),*) => {
                    match n_cols {
                        $($c => downdate::<$c>(&self.tpl, &e.invalid, &mut h),)*
                        _ => return None,
                    }
                };
            }
            go!(2, 3, 4, 5, 6, 8, 10);
            h
        };
        Cholesky::factor(&h, n_cols).map(|c| c.solve(&e.g))
    }
}
