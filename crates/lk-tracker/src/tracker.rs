//! [`Tracker`]: a template kept over a sequence of images, warm-started from the previous
//! estimate, with optional coarse-to-fine pyramid and periodic template resets.

use embodied_core::image::GrayImage;

use crate::solver::{Info, Photometric, Solver, SolverParams};
use crate::template::Rect;
use crate::warp::Warp;
use crate::{Error, Result};

/// Parameters of [`Tracker`].
#[derive(Clone, Debug, PartialEq)]
pub struct TrackerParams {
    /// The solver's parameters (used at every pyramid level; `Subsample(n)` and
    /// `LargestGradient(n)` select at most `n` pixels per level).
    pub solver: SolverParams,
    /// Number of pyramid levels, 1 = no pyramid. Level `l` halves the resolution `l` times
    /// (`x0 = 2^l x_l`); each image is aligned at the coarsest level first, and each
    /// level's estimate initializes the next finer one.
    pub pyramid_levels: usize,
    /// Replace the template by the tracked image every this many frames (chapter 5:
    /// `N_track = 5`), when the solve was usable. `None`: only on request.
    pub reset_every: Option<usize>,
    /// The pixel selection of level 0 (the finest) when it differs from
    /// `solver.selection`, e.g. [`crate::PixelSelection::Rows`]`(2)`: the finest level only
    /// refines what the coarse levels found, and costs as much as all coarser ones
    /// together. `None` (default): `solver.selection` at every level.
    pub finest_selection: Option<crate::PixelSelection>,
}

impl Default for TrackerParams {
    fn default() -> Self {
        Self {
            solver: SolverParams::default(),
            pyramid_levels: 1,
            reset_every: None,
            finest_selection: None,
        }
    }
}

/// Smallest rectangle side (pixels) accepted at a pyramid level.
pub const MIN_LEVEL_SIDE: usize = 4;

/// Levels `1..n_levels` of the Gaussian pyramid of `base` into `levels` (each
/// [`GrayImage::pyr_down_into`] of the one before: the levels of
/// `embodied_core::image::GaussianPyramid`, without copying level 0). Allocates nothing
/// once the sizes are the same as last time.
fn build_coarse_levels(
    base: &GrayImage,
    n_levels: usize,
    levels: &mut Vec<GrayImage>,
    scratch: &mut Vec<f32>,
) -> Result<()> {
    let n = n_levels.saturating_sub(1);
    levels.truncate(n);
    while levels.len() < n {
        levels.push(GrayImage::new(1, 1, 0.0)?);
    }
    for l in 0..n {
        let (done, rest) = levels.split_at_mut(l);
        let prev = done.last().unwrap_or(base);
        if let Some(out) = rest.first_mut() {
            prev.pyr_down_into(out, scratch);
        }
    }
    Ok(())
}

/// A template tracked over images.
///
/// [`Tracker::track`] returns the warp **image_from_template** of the current template;
/// after automatic or requested rebasing ([`Tracker::rebase`]), the map from the first
/// template is `estimate.compose(tracker.template_from_first())`.
///
/// Warm start: each solve starts from the last *usable* estimate (and gain/bias); a solve
/// that fails ([`Status::is_usable`](crate::Status::is_usable) false) leaves the estimate unchanged.
#[derive(Clone, Debug)]
pub struct Tracker<W: Warp> {
    params: TrackerParams,
    geometry: W::Geometry,
    rect: Rect,
    /// One solver per level, level 0 first.
    levels: Vec<Solver<W>>,
    /// Pyramid levels `1..pyramid_levels` of the template (level 0 is the template
    /// itself, used in place).
    template_levels: Vec<GrayImage>,
    /// Pyramid levels `1..pyramid_levels` of the image being tracked.
    image_levels: Vec<GrayImage>,
    /// One blurred row for the pyramid reduction.
    pyr_scratch: Vec<f32>,
    estimate: W,
    photometric: Photometric,
    template_from_first: W,
    frames_since_reset: usize,
    /// Gauss–Newton iterations of the last [`Tracker::track`] per level (level 0 first).
    level_iterations: Vec<usize>,
    /// Passes over the template pixels of the last [`Tracker::track`] per level.
    level_passes: Vec<usize>,
    /// Stopping tolerance of the coarse levels, when set apart from level 0's.
    coarse_step_tol_px: Option<f64>,
}

impl<W: Warp> Tracker<W> {
    /// A tracker of `rect` in `template`, for warps with `geometry` (level 0).
    ///
    /// # Errors
    /// As [`Solver::new`], and [`Error::InvalidParameter`] when `pyramid_levels` is 0 or
    /// so large that the rectangle shrinks below 4 x 4 pixels at the coarsest level, or
    /// `reset_every` is `Some(0)`.
    pub fn new(
        template: &GrayImage,
        rect: Rect,
        geometry: W::Geometry,
        params: TrackerParams,
    ) -> Result<Self> {
        if params.pyramid_levels == 0 {
            return Err(Error::invalid(
                "pyramid_levels",
                "at least 1 (1 means no pyramid)",
            ));
        }
        if params.reset_every == Some(0) {
            return Err(Error::invalid("reset_every", "at least 1 frame"));
        }
        let id = W::identity(&geometry);
        let mut t = Self {
            levels: Vec::with_capacity(params.pyramid_levels),
            template_levels: Vec::new(),
            image_levels: Vec::new(),
            pyr_scratch: Vec::new(),
            estimate: id.clone(),
            photometric: Photometric::default(),
            template_from_first: id,
            frames_since_reset: 0,
            level_iterations: vec![0; params.pyramid_levels],
            level_passes: vec![0; params.pyramid_levels],
            coarse_step_tol_px: None,
            geometry,
            rect,
            params,
        };
        t.build_levels(template, rect, false)?;
        Ok(t)
    }

    /// Builds the template's coarse levels and the per-level solvers. With
    /// `levels_ready`, `self.template_levels` already holds the coarse levels of
    /// `template` (a rebase onto the image just tracked).
    fn build_levels(&mut self, template: &GrayImage, rect: Rect, levels_ready: bool) -> Result<()> {
        rect.check_inside(template.width(), template.height())?;
        let n_levels = self.params.pyramid_levels;
        if !levels_ready {
            build_coarse_levels(
                template,
                n_levels,
                &mut self.template_levels,
                &mut self.pyr_scratch,
            )?;
        }
        let reuse = self.levels.len() == n_levels;
        if !reuse {
            self.levels.clear();
        }
        let id0 = W::identity(&self.geometry);
        for l in 0..n_levels {
            let img = match l.checked_sub(1).and_then(|c| self.template_levels.get(c)) {
                Some(img) => img,
                None => template,
            };
            let r = rect.at_level(l, img.width(), img.height());
            if r.width < MIN_LEVEL_SIDE || r.height < MIN_LEVEL_SIDE {
                return Err(Error::invalid(
                    "pyramid_levels",
                    format!(
                        "{n_levels} levels shrink the {}x{} rectangle to {}x{} at level {l}; use fewer levels",
                        rect.width, rect.height, r.width, r.height
                    ),
                ));
            }
            if reuse {
                self.levels[l].set_template(img, r)?;
            } else {
                let geom = id0.scaled(0.5f64.powi(l as i32))?.geometry().clone();
                let mut params = self.params.solver.clone();
                if let (0, Some(sel)) = (l, self.params.finest_selection) {
                    params.selection = sel;
                }
                let mut solver = Solver::new(img, r, geom, params)?;
                if let (true, Some(tol)) = (l > 0, self.coarse_step_tol_px) {
                    solver.set_step_tol_px(tol)?;
                }
                self.levels.push(solver);
            }
        }
        self.rect = rect;
        Ok(())
    }

    /// Aligns `image` to the template, warm-started from the previous estimate, and
    /// returns the warp image_from_template with the level-0 solve's [`Info`]
    /// (`iterations` and `passes` summed over the levels).
    ///
    /// # Errors
    /// As [`Solver::solve`]; pyramid construction errors.
    pub fn track(&mut self, image: &GrayImage) -> Result<(W, Info)> {
        let n_levels = self.levels.len();
        let mut est = self.estimate.clone();
        let mut photo = self.photometric;
        let (mut iterations, mut passes) = (0usize, 0usize);
        self.level_iterations.iter_mut().for_each(|n| *n = 0);
        self.level_passes.iter_mut().for_each(|n| *n = 0);
        build_coarse_levels(
            image,
            n_levels,
            &mut self.image_levels,
            &mut self.pyr_scratch,
        )?;
        for l in (1..n_levels).rev() {
            let Some(img) = self.image_levels.get(l - 1) else {
                continue;
            };
            if img.width() < 2 || img.height() < 2 {
                continue;
            }
            let f = 0.5f64.powi(l as i32);
            let w_l = est.scaled(f)?;
            let solver = &mut self.levels[l];
            let (w, info) = solver.solve_with_photometric(img, &w_l, photo)?;
            iterations += info.iterations;
            passes += info.passes;
            if let Some(n) = self.level_iterations.get_mut(l) {
                *n = info.iterations;
            }
            if let Some(n) = self.level_passes.get_mut(l) {
                *n = info.passes;
            }
            if info.status.is_usable() {
                est = w.scaled(1.0 / f)?;
                photo = info.photometric;
            }
        }
        let Some(solver) = self.levels.first_mut() else {
            return Err(Error::invalid("pyramid_levels", "no levels"));
        };
        let (w, mut info) = solver.solve_with_photometric(image, &est, photo)?;
        if let Some(n) = self.level_iterations.first_mut() {
            *n = info.iterations;
        }
        if let Some(n) = self.level_passes.first_mut() {
            *n = info.passes;
        }
        info.iterations += iterations;
        info.passes += passes;
        if info.status.is_usable() {
            self.estimate = w.clone();
            self.photometric = info.photometric;
        }
        self.frames_since_reset += 1;
        if let Some(n) = self.params.reset_every {
            if self.frames_since_reset >= n && info.status.is_usable() {
                // The image's coarse levels were just built: they become the template's.
                std::mem::swap(&mut self.template_levels, &mut self.image_levels);
                self.rebase_with(image, true)?;
            }
        }
        Ok((w, info))
    }

    /// Makes `image` (the image just tracked) the new template, with the same rectangle:
    /// `template_from_first <- estimate o template_from_first`, estimate <- identity.
    ///
    /// # Errors
    /// As [`Solver::set_template`]; on error the tracker is unchanged except that the
    /// template may be partially rebuilt (call [`Tracker::reset`] to recover).
    pub fn rebase(&mut self, image: &GrayImage) -> Result<()> {
        self.rebase_with(image, false)
    }

    /// [`Tracker::rebase`]; `levels_ready`: `self.template_levels` already holds the
    /// coarse levels of `image`.
    fn rebase_with(&mut self, image: &GrayImage, levels_ready: bool) -> Result<()> {
        let next = self.estimate.compose(&self.template_from_first)?;
        self.build_levels(image, self.rect, levels_ready)?;
        self.template_from_first = next;
        self.estimate = W::identity(&self.geometry);
        self.frames_since_reset = 0;
        Ok(())
    }

    /// Starts over with a new template and rectangle: estimate and `template_from_first`
    /// become the identity, gain and bias zero.
    ///
    /// # Errors
    /// As [`Tracker::new`].
    pub fn reset(&mut self, template: &GrayImage, rect: Rect) -> Result<()> {
        self.build_levels(template, rect, false)?;
        self.estimate = W::identity(&self.geometry);
        self.template_from_first = W::identity(&self.geometry);
        self.photometric = Photometric::default();
        self.frames_since_reset = 0;
        Ok(())
    }

    /// The current estimate (image_from_template), the next solve's starting point.
    pub fn estimate(&self) -> &W {
        &self.estimate
    }

    /// Replaces the estimate (e.g. with a prediction from a gyroscope).
    ///
    /// # Errors
    /// [`Error::GeometryMismatch`] when `w`'s geometry is not the tracker's.
    pub fn set_estimate(&mut self, w: W) -> Result<()> {
        if w.geometry() != &self.geometry {
            return Err(Error::GeometryMismatch {
                warp: W::NAME,
                reason: "the estimate's geometry is not the tracker's".into(),
            });
        }
        self.estimate = w;
        Ok(())
    }

    /// Gain and bias of the current estimate.
    pub fn photometric(&self) -> Photometric {
        self.photometric
    }

    /// The map from the first template to the current one (identity until a rebase).
    pub fn template_from_first(&self) -> &W {
        &self.template_from_first
    }

    /// Frames tracked since the last (re)setting of the template.
    pub fn frames_since_reset(&self) -> usize {
        self.frames_since_reset
    }

    /// The template rectangle (level 0).
    pub fn rect(&self) -> Rect {
        self.rect
    }

    /// The solver of pyramid level `level` (0 = full resolution).
    pub fn solver(&self, level: usize) -> Option<&Solver<W>> {
        self.levels.get(level)
    }

    /// The tracker's parameters.
    pub fn params(&self) -> &TrackerParams {
        &self.params
    }

    /// Gauss–Newton iterations of the last [`Tracker::track`] at each pyramid level
    /// (level 0, the full resolution, first; zeros before the first solve).
    pub fn level_iterations(&self) -> &[usize] {
        &self.level_iterations
    }

    /// Passes over the template pixels (image evaluations, line-search trials included) of
    /// the last [`Tracker::track`] at each pyramid level (level 0 first).
    pub fn level_passes(&self) -> &[usize] {
        &self.level_passes
    }

    /// Sets the stopping tolerance of the coarse levels (`1..pyramid_levels`) to `tol_px`
    /// pixels **of that level** (level 0 keeps `params.solver.step_tol_px`). A coarse level
    /// only initializes the next finer one, which refines its estimate, so it need not
    /// converge to the fine level's tolerance; by default every level uses the solver's.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `tol_px` is finite and positive.
    pub fn set_coarse_step_tol_px(&mut self, tol_px: f64) -> Result<()> {
        for s in self.levels.iter_mut().skip(1) {
            s.set_step_tol_px(tol_px)?;
        }
        self.coarse_step_tol_px = Some(tol_px);
        Ok(())
    }
}
