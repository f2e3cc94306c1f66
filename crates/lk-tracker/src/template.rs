//! Template rectangles, pixel selection, gradients, and the per-template precomputation of
//! inverse-compositional Lucas–Kanade: steepest-descent images and the Gauss–Newton
//! Hessian (Baker & Matthews 2004, steps 3–6 of their Fig. 4).

use embodied_core::image::GrayImage;

use crate::linalg::{Cholesky, MAX_COLS, Sym, scaled_eigen_ratio};
use crate::warp::{MAX_WARP_PARAMS, Warp, WarpJacobian};
use crate::{Error, Result};

/// An axis-aligned rectangle of template pixels: columns `x .. x + width - 1`, rows
/// `y .. y + height - 1` (pixel centres on integers).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rect {
    /// Left column (px).
    pub x: usize,
    /// Top row (px).
    pub y: usize,
    /// Width (px).
    pub width: usize,
    /// Height (px).
    pub height: usize,
}

impl Rect {
    /// The rectangle with top-left pixel `(x, y)` and size `width x height`.
    pub fn new(x: usize, y: usize, width: usize, height: usize) -> Self {
        Self {
            x,
            y,
            width,
            height,
        }
    }

    /// The whole `image`.
    pub fn full(image: &GrayImage) -> Self {
        Self::new(0, 0, image.width(), image.height())
    }

    /// A `image_width x image_height` frame without margins of `fraction` of its size on
    /// every side (chapter 4: the frame with 10% margins is `with_margins(320, 240, 0.1)`,
    /// i.e. x = 32, y = 24, 256 x 192).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `0 <= fraction < 0.5`; [`Error::EmptyRect`] if
    /// nothing is left.
    pub fn with_margins(image_width: usize, image_height: usize, fraction: f64) -> Result<Self> {
        if !(0.0..0.5).contains(&fraction) {
            return Err(Error::invalid(
                "fraction",
                format!("margins must be in [0, 0.5) of the frame, got {fraction}"),
            ));
        }
        let mx = (image_width as f64 * fraction).round() as usize;
        let my = (image_height as f64 * fraction).round() as usize;
        let width = image_width.saturating_sub(2 * mx);
        let height = image_height.saturating_sub(2 * my);
        if width == 0 || height == 0 {
            return Err(Error::EmptyRect { width, height });
        }
        Ok(Self::new(mx, my, width, height))
    }

    /// A `width x height` rectangle centred in a `image_width x image_height` image.
    ///
    /// # Errors
    /// [`Error::EmptyRect`] on a zero size, [`Error::RectOutsideTemplate`] if it does not
    /// fit.
    pub fn centred(
        image_width: usize,
        image_height: usize,
        width: usize,
        height: usize,
    ) -> Result<Self> {
        let r = Self::new(
            image_width.saturating_sub(width) / 2,
            image_height.saturating_sub(height) / 2,
            width,
            height,
        );
        r.check_inside(image_width, image_height)?;
        Ok(r)
    }

    /// Number of pixels, `width * height`.
    pub fn area(&self) -> usize {
        self.width * self.height
    }

    /// The corner points `(x, y), (x + w, y), (x + w, y + h), (x, y + h)` (pixels), the
    /// order of the homography's parameters and of `lk-track`'s `corners`.
    pub fn corners(&self) -> [[f64; 2]; 4] {
        let (x0, y0) = (self.x as f64, self.y as f64);
        let (x1, y1) = (x0 + self.width as f64, y0 + self.height as f64);
        [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
    }

    /// `Ok` if the rectangle is non-empty and inside a `width x height` image.
    ///
    /// # Errors
    /// [`Error::EmptyRect`], [`Error::RectOutsideTemplate`].
    pub fn check_inside(&self, width: usize, height: usize) -> Result<()> {
        if self.width == 0 || self.height == 0 {
            return Err(Error::EmptyRect {
                width: self.width,
                height: self.height,
            });
        }
        let fits_x = self.x.checked_add(self.width).is_some_and(|e| e <= width);
        let fits_y = self.y.checked_add(self.height).is_some_and(|e| e <= height);
        if fits_x && fits_y {
            Ok(())
        } else {
            Err(Error::RectOutsideTemplate {
                x: self.x,
                y: self.y,
                width: self.width,
                height: self.height,
                image_width: width,
                image_height: height,
            })
        }
    }

    /// The pixels of this level-0 rectangle at pyramid level `level` (`x0 = 2^l x_l`): the
    /// integer level-`l` pixels whose level-0 positions lie within the rectangle's pixel
    /// centres, clipped to a `width x height` level image. May be empty.
    pub fn at_level(&self, level: usize, width: usize, height: usize) -> Self {
        let s = 1usize << level.min(30);
        let x0 = self.x.div_ceil(s);
        let y0 = self.y.div_ceil(s);
        let x1 = ((self.x + self.width).saturating_sub(1) / s).min(width.saturating_sub(1));
        let y1 = ((self.y + self.height).saturating_sub(1) / s).min(height.saturating_sub(1));
        Self::new(
            x0,
            y0,
            (x1 + 1).saturating_sub(x0),
            (y1 + 1).saturating_sub(y0),
        )
    }
}

/// Which template pixels the solver uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelSelection {
    /// Every pixel of the rectangle.
    All,
    /// `n` distinct pixels spread evenly over the rectangle by the R2 low-discrepancy
    /// sequence (all pixels when `n >= area`), in raster order. Chapter 2 tracks a 100x100
    /// patch subsampled to 4000 px. (A raster stride such as every 2.5th pixel repeats the
    /// same columns in every row; that lattice aliases with the pixel grid and leaves a
    /// 0.02 px interpolation bias that an unaligned set averages out.)
    Subsample(usize),
    /// The `n` pixels of largest gradient magnitude (all when `n >= area`), kept in raster
    /// order.
    LargestGradient(usize),
    /// Every `step`-th row of the rectangle from its first, all columns (`Rows(1)` is
    /// `All`). The pixels stay on the pixel lattice and in runs of whole rows, so the
    /// solver's gathers keep their row locality (unlike a scattered subsample) and no
    /// aliasing bias arises (the rows' sub-pixel positions under a warp are those of
    /// `All`); `1 / step` of the cost per pass. `amc-stabilize` uses `Rows(2)` at the
    /// finest pyramid level ([`crate::TrackerParams::finest_selection`]).
    Rows(usize),
}

/// How template gradients are computed (border replicated).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GradientKind {
    /// `(I(x+1) - I(x-1)) / 2`: the derivative that bilinear interpolation of the image
    /// implies on average; unbiased on linear ramps, no smoothing.
    CentralDifferences,
    /// The 3x3 Sobel kernels scaled by 1/8: central differences smoothed by `[1 2 1]/4`
    /// across, less sensitive to noise, slightly underestimating fine texture.
    Sobel,
}

/// Pixels per block of the steepest-descent layout (and of the solver's partial sums).
pub(crate) const SD_BLOCK: usize = 128;

/// Intensity at `(x, y)` with the coordinates clamped into the image.
#[inline]
fn px(img: &GrayImage, x: isize, y: isize) -> f32 {
    let xc = x.clamp(0, img.width() as isize - 1) as usize;
    let yc = y.clamp(0, img.height() as isize - 1) as usize;
    img.get(xc, yc).unwrap_or(0.0)
}

/// Gradient `(gx, gy)` of `img` at pixel `(x, y)` (intensity per pixel).
pub(crate) fn gradient_at(img: &GrayImage, x: usize, y: usize, kind: GradientKind) -> (f32, f32) {
    let (x, y) = (x as isize, y as isize);
    match kind {
        GradientKind::CentralDifferences => (
            0.5 * (px(img, x + 1, y) - px(img, x - 1, y)),
            0.5 * (px(img, x, y + 1) - px(img, x, y - 1)),
        ),
        GradientKind::Sobel => {
            let d = |dy: isize| px(img, x + 1, y + dy) - px(img, x - 1, y + dy);
            let e = |dx: isize| px(img, x + dx, y + 1) - px(img, x + dx, y - 1);
            (
                0.125 * (d(-1) + 2.0 * d(0) + d(1)),
                0.125 * (e(-1) + 2.0 * e(0) + e(1)),
            )
        }
    }
}

/// Sums of step 2 of [`TemplateData::build`].
struct Sums {
    /// Lower triangle of `sum SD^T SD`.
    hessian: Sym,
    sum_g2: f64,
    sum_t: f64,
    sum_t2: f64,
}

/// The precomputed data of one template (one pyramid level): selected pixels, their
/// intensities, steepest-descent images, Hessian and its factor. Buffers are reused by
/// [`TemplateData::build`].
#[derive(Clone, Debug)]
pub(crate) struct TemplateData {
    /// Number of columns of the steepest-descent images (warp params + 2 photometric).
    pub n_cols: usize,
    /// Number of warp parameters.
    pub n_warp: usize,
    pub rect: Option<Rect>,
    /// Number of selected pixels.
    pub n: usize,
    /// Template pixel columns `x`, padded with NaN to a multiple of [`SD_BLOCK`].
    pub xs: Vec<f32>,
    /// Template pixel rows `y`, padded with NaN.
    pub ys: Vec<f32>,
    /// Template intensities, padded with 0.
    pub t: Vec<f32>,
    /// Steepest-descent images in blocks of [`SD_BLOCK`] pixels, each block column-major:
    /// column `c` of pixel `i` is `sd[(i / SD_BLOCK * n_cols + c) * SD_BLOCK + i % SD_BLOCK]`
    /// (the last block zero-padded), so a block's `SD^T r` is `n_cols` contiguous dot
    /// products.
    pub sd: Vec<f32>,
    /// `H = sum SD^T SD` (f64), leading `n_cols` block.
    pub hessian: Sym,
    /// Cholesky factor of `hessian` when positive definite.
    pub chol: Option<Cholesky>,
    /// `lambda_min / lambda_max` of the Jacobi-scaled Hessian.
    pub hessian_ratio: f64,
    /// RMS gradient magnitude over the selected pixels (intensity per pixel).
    pub gradient_rms: f64,
    /// Standard deviation of the selected template intensities.
    pub template_std: f64,
    /// `(min, max)` of the selected template intensities.
    pub t_range: (f64, f64),
    /// `dW/dp` at the four rectangle corners, for step sizes in pixels.
    pub corner_jacobians: [WarpJacobian; 4],
    /// Scratch for selection: `(|grad|^2, raster index)`.
    scratch: Vec<(f32, u32)>,
    /// Scratch for selection: pixels already taken.
    taken: Vec<bool>,
    /// Scratch of the fill: runs of consecutive pixels (first index, row, column, length).
    runs: Vec<(usize, usize, usize, usize)>,
    /// Scratch of the fill: one run's intensities and gradients.
    run_t: Vec<f32>,
    run_gx: Vec<f32>,
    run_gy: Vec<f32>,
}

impl Default for TemplateData {
    fn default() -> Self {
        Self {
            n_cols: 0,
            n_warp: 0,
            n: 0,
            rect: None,
            xs: Vec::new(),
            ys: Vec::new(),
            t: Vec::new(),
            sd: Vec::new(),
            hessian: [0.0; MAX_COLS * MAX_COLS],
            chol: None,
            hessian_ratio: 0.0,
            gradient_rms: 0.0,
            template_std: 0.0,
            t_range: (0.0, 0.0),
            corner_jacobians: [WarpJacobian::zeros(); 4],
            scratch: Vec::new(),
            taken: Vec::new(),
            runs: Vec::new(),
            run_t: Vec::new(),
            run_gx: Vec::new(),
            run_gy: Vec::new(),
        }
    }
}

impl TemplateData {
    /// (Re)builds the template data of `template` inside `rect` for warp `warp_id` (whose
    /// geometry defines the Jacobian; its current parameters are ignored).
    pub(crate) fn build<W: Warp>(
        &mut self,
        template: &GrayImage,
        rect: Rect,
        warp_id: &W,
        selection: PixelSelection,
        gradient: GradientKind,
        photometric: bool,
    ) -> Result<()> {
        rect.check_inside(template.width(), template.height())?;
        // A branch-free scan first (vectorizes); the position only when something is wrong.
        let all_finite = template
            .as_slice()
            .chunks(1024)
            .all(|c| c.iter().fold(true, |a, v| a & v.is_finite()));
        if !all_finite {
            let index = template
                .as_slice()
                .iter()
                .position(|v| !v.is_finite())
                .unwrap_or(0);
            return Err(Error::NonFinite {
                what: "template image",
                index,
            });
        }
        let n_warp = W::NUM_PARAMS;
        let n_cols = n_warp + if photometric { 2 } else { 0 };
        debug_assert!(n_warp <= MAX_WARP_PARAMS);
        self.n_warp = n_warp;
        self.n_cols = n_cols;
        self.rect = Some(rect);
        self.chol = None;

        // 1. Pixel selection (raster indices within the rectangle).
        let area = rect.area();
        if area > u32::MAX as usize {
            return Err(Error::invalid("rect", "more than 2^32 pixels"));
        }
        self.scratch.clear();
        let mut all = false;
        match selection {
            PixelSelection::All | PixelSelection::Rows(1) => all = true,
            PixelSelection::Subsample(n) | PixelSelection::LargestGradient(n) if n == 0 => {
                return Err(Error::invalid("selection", "select at least one pixel"));
            }
            PixelSelection::Rows(0) => {
                return Err(Error::invalid(
                    "selection",
                    "Rows(step) needs a step of at least 1 (1 = every row)",
                ));
            }
            PixelSelection::Rows(step) => {
                for y in (0..rect.height).step_by(step) {
                    let row = y * rect.width;
                    self.scratch
                        .extend((row..row + rect.width).map(|i| (0.0, i as u32)));
                }
            }
            PixelSelection::Subsample(n) if n >= area => all = true,
            PixelSelection::Subsample(n) => {
                // The R2 low-discrepancy sequence (Roberts 2018, alpha = 1/g, 1/g^2 with
                // g the plastic number), skipping pixels already taken: evenly spread
                // like a grid, but not aligned with the pixel lattice (a raster stride
                // aliases with it and biases the estimate).
                const G: f64 = 1.324_717_957_244_746;
                let (a1, a2) = (1.0 / G, 1.0 / (G * G));
                let mut taken = std::mem::take(&mut self.taken);
                taken.clear();
                taken.resize(area, false);
                let mut k = 0u64;
                while self.scratch.len() < n && k < 64 * area as u64 {
                    let u = (0.5 + k as f64 * a1).fract();
                    let v = (0.5 + k as f64 * a2).fract();
                    k += 1;
                    let x = ((u * rect.width as f64) as usize).min(rect.width - 1);
                    let y = ((v * rect.height as f64) as usize).min(rect.height - 1);
                    let i = y * rect.width + x;
                    if let Some(t) = taken.get_mut(i) {
                        if !*t {
                            *t = true;
                            self.scratch.push((0.0, i as u32));
                        }
                    }
                }
                self.taken = taken;
                self.scratch.sort_unstable_by_key(|e| e.1);
            }
            PixelSelection::LargestGradient(n) => {
                for i in 0..area {
                    let (x, y) = (rect.x + i % rect.width, rect.y + i / rect.width);
                    let (gx, gy) = gradient_at(template, x, y, gradient);
                    self.scratch.push((gx * gx + gy * gy, i as u32));
                }
                let n = n.min(area);
                if n < area {
                    self.scratch
                        .select_nth_unstable_by(n - 1, |a, b| b.0.total_cmp(&a.0));
                    self.scratch.truncate(n);
                }
                self.scratch.sort_unstable_by_key(|e| e.1);
            }
        }
        let n = if all { area } else { self.scratch.len() };
        if n < n_cols {
            return Err(Error::TooFewPixels {
                needed: n_cols,
                got: n,
            });
        }

        // 2. Intensities, gradients, steepest-descent images, Hessian.
        // Every entry of the first `n` pixels is written by the fill; only the padding of
        // the last block is set here (no clearing of the whole buffers).
        let n_blocks = n.div_ceil(SD_BLOCK);
        let padded = n_blocks * SD_BLOCK;
        for (v, pad) in [
            (&mut self.xs, f32::NAN),
            (&mut self.ys, f32::NAN),
            (&mut self.t, 0.0),
        ] {
            v.resize(padded, pad);
            v[n..].fill(pad);
        }
        self.sd.resize(n_blocks * n_cols * SD_BLOCK, 0.0);
        if let Some(last) = self.sd.chunks_exact_mut(n_cols * SD_BLOCK).last() {
            let used = n - (n_blocks - 1) * SD_BLOCK;
            for col in last.chunks_exact_mut(SD_BLOCK) {
                col[used..].fill(0.0);
            }
        }
        let sums = {
            macro_rules! go {
                ($($c:literal),*) => {
                    match n_cols {
                        $($c => self.fill::<W, $c>(template, rect, warp_id, gradient, photometric, all),)*
                        _ => return Err(Error::invalid("warp", "unsupported number of columns")),
                    }
                };
            }
            go!(2, 3, 4, 5, 6, 8, 10)
        };
        let Sums {
            mut hessian,
            sum_g2,
            sum_t,
            sum_t2,
        } = sums;
        for a in 0..n_cols {
            for b in 0..a {
                hessian[b * MAX_COLS + a] = hessian[a * MAX_COLS + b];
            }
        }
        let nf = n as f64;
        self.hessian = hessian;
        self.gradient_rms = (sum_g2 / nf).sqrt();
        let mean = sum_t / nf;
        self.template_std = (sum_t2 / nf - mean * mean).max(0.0).sqrt();
        self.n = n;
        // Finite values (checked above): plain compares give the same extremes as
        // `f32::min`/`max`, and vectorize.
        let (mut lo8, mut hi8) = ([f32::INFINITY; 8], [f32::NEG_INFINITY; 8]);
        let chunks = self.t[..n].chunks_exact(8);
        for &v in chunks.remainder() {
            lo8[0] = if v < lo8[0] { v } else { lo8[0] };
            hi8[0] = if v > hi8[0] { v } else { hi8[0] };
        }
        for c in chunks {
            for l in 0..8 {
                lo8[l] = if c[l] < lo8[l] { c[l] } else { lo8[l] };
                hi8[l] = if c[l] > hi8[l] { c[l] } else { hi8[l] };
            }
        }
        let lo = lo8.iter().fold(f32::INFINITY, |a, &v| a.min(v));
        let hi = hi8.iter().fold(f32::NEG_INFINITY, |a, &v| a.max(v));
        self.t_range = (f64::from(lo), f64::from(hi));
        self.hessian_ratio = scaled_eigen_ratio(&hessian, n_cols);
        self.chol = Cholesky::factor(&hessian, n_cols);
        let corners = rect.corners();
        for (cj, c) in self.corner_jacobians.iter_mut().zip(corners) {
            *cj = warp_id.d_warp_d_params_at_identity(c[0], c[1]);
        }
        Ok(())
    }

    /// Step 2 of [`TemplateData::build`] for `C` steepest-descent columns: intensities,
    /// gradients, steepest-descent rows `grad T dW/dp` (and `T`, `1` with `photometric`)
    /// of the selected pixels (all of the rectangle when `all`, else `self.scratch`,
    /// raster order), and the lower triangle of `H = sum SD^T SD` (f64).
    ///
    /// The pixels are processed in runs of consecutive columns of one row (a whole
    /// rectangle row with `all`): per run, the intensities and gradients (interior pixels
    /// index the image rows directly, with the arithmetic of [`gradient_at`]), then the
    /// steepest-descent values straight into the block layout. The sums are taken from
    /// the finished blocks, in f64 lanes. Runs inside a `pulp` dispatch (AVX-512 or AVX2/FMA when
    /// available).
    fn fill<W: Warp, const C: usize>(
        &mut self,
        template: &GrayImage,
        rect: Rect,
        warp_id: &W,
        gradient: GradientKind,
        photometric: bool,
        all: bool,
    ) -> Sums {
        pulp::Arch::new().dispatch(FillOp::<W, C> {
            tpl: self,
            template,
            rect,
            warp_id,
            gradient,
            photometric,
            all,
        })
    }

    /// Steepest-descent row of pixel `i` (first `C` entries).
    #[inline(always)]
    pub(crate) fn sd_row_c<const C: usize>(&self, i: usize) -> [f32; C] {
        let mut row = [0.0; C];
        let (b, k) = (i / SD_BLOCK, i % SD_BLOCK);
        if let Some(block) = self.sd.get(b * C * SD_BLOCK..(b + 1) * C * SD_BLOCK) {
            for (c, r) in row.iter_mut().enumerate() {
                *r = block[c * SD_BLOCK + k];
            }
        }
        row
    }

    /// Number of selected pixels.
    pub(crate) fn len(&self) -> usize {
        self.n
    }

    /// Largest displacement (pixels) of the four rectangle corners under the linearized
    /// warp increment `delta` (its first `n_warp` entries).
    pub(crate) fn step_px(&self, delta: &[f64; MAX_COLS]) -> f64 {
        let mut max2 = 0.0f64;
        for j in &self.corner_jacobians {
            let (mut dx, mut dy) = (0.0, 0.0);
            for (k, d) in delta.iter().enumerate().take(self.n_warp) {
                dx += j[(0, k)] * d;
                dy += j[(1, k)] * d;
            }
            max2 = max2.max(dx * dx + dy * dy);
        }
        max2.sqrt()
    }
}

/// [`TemplateData::fill`] as a `pulp` operation.
struct FillOp<'a, W, const C: usize> {
    tpl: &'a mut TemplateData,
    template: &'a GrayImage,
    rect: Rect,
    warp_id: &'a W,
    gradient: GradientKind,
    photometric: bool,
    all: bool,
}

impl<W: Warp, const C: usize> pulp::WithSimd for FillOp<'_, W, C> {
    type Output = Sums;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Sums {
        fill_impl(self)
    }
}

/// Intensities and gradients of the `len` pixels `(x0 .. x0 + len, y)` of `img` into
/// `t`, `gx`, `gy` (resized to `len`): interior pixels from the three image rows, the
/// others through [`gradient_at`] (replicated border); the same values either way.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn run_values(
    img: &GrayImage,
    x0: usize,
    y: usize,
    len: usize,
    kind: GradientKind,
    t: &mut Vec<f32>,
    gx: &mut Vec<f32>,
    gy: &mut Vec<f32>,
) {
    let (w, h) = (img.width(), img.height());
    t.clear();
    gx.clear();
    gy.clear();
    t.resize(len, 0.0);
    gx.resize(len, 0.0);
    gy.resize(len, 0.0);
    let data = img.as_slice();
    // Interior columns of this run: x in [lo, hi), 1 <= x, x + 1 < w, and 1 <= y < h - 1.
    let (lo, hi) = if y >= 1 && y + 1 < h {
        (x0.max(1), (x0 + len).min(w.saturating_sub(1)))
    } else {
        (x0, x0)
    };
    let hi = hi.max(lo);
    if hi > lo {
        let (a, b) = (lo - x0, hi - x0);
        let n = hi - lo;
        // Rows y - 1, y, y + 1 from column lo - 1 to hi (inclusive).
        let row = |yy: usize| data.get(yy * w + lo - 1..yy * w + hi + 1);
        if let (Some(rm), Some(r0), Some(rp)) = (row(y - 1), row(y), row(y + 1)) {
            let (to, gxo, gyo) = (&mut t[a..b], &mut gx[a..b], &mut gy[a..b]);
            match kind {
                GradientKind::CentralDifferences => {
                    for k in 0..n {
                        to[k] = r0[k + 1];
                        gxo[k] = 0.5 * (r0[k + 2] - r0[k]);
                        gyo[k] = 0.5 * (rp[k + 1] - rm[k + 1]);
                    }
                }
                GradientKind::Sobel => {
                    for k in 0..n {
                        let d = |r: &[f32]| r[k + 2] - r[k];
                        let e = |c: usize| rp[k + c] - rm[k + c];
                        to[k] = r0[k + 1];
                        gxo[k] = 0.125 * (d(rm) + 2.0 * d(r0) + d(rp));
                        gyo[k] = 0.125 * (e(0) + 2.0 * e(1) + e(2));
                    }
                }
            }
        }
    }
    for k in (0..len).filter(|&k| !(lo..hi).contains(&(x0 + k))) {
        let x = x0 + k;
        let (g0, g1) = gradient_at(img, x, y, kind);
        t[k] = img.get(x, y).unwrap_or(0.0);
        gx[k] = g0;
        gy[k] = g1;
    }
}

/// The body of [`TemplateData::fill`].
#[inline(always)]
fn fill_impl<W: Warp, const C: usize>(op: FillOp<'_, W, C>) -> Sums {
    let FillOp {
        tpl,
        template,
        rect,
        warp_id,
        gradient,
        photometric,
        all,
    } = op;
    let n_warp = W::NUM_PARAMS.min(C);
    let photometric = photometric && n_warp + 2 <= C;
    // Runs (first pixel index, rectangle row, rectangle column, length).
    let mut runs = std::mem::take(&mut tpl.runs);
    runs.clear();
    if all {
        runs.extend((0..rect.height).map(|ry| (ry * rect.width, ry, 0, rect.width)));
    } else {
        // Raster index -> (column, row) without a division per pixel: the indices
        // increase, so track the start of the current rectangle row.
        let (mut row_start, mut ry) = (0usize, 0usize);
        for (pix, &(_, i)) in tpl.scratch.iter().enumerate() {
            let i = i as usize;
            if i < row_start || i - row_start >= rect.width {
                ry = i / rect.width.max(1);
                row_start = ry * rect.width;
            }
            let rx = i - row_start;
            match runs.last_mut() {
                Some(r) if r.1 == ry && r.2 + r.3 == rx && r.0 + r.3 == pix => r.3 += 1,
                _ => runs.push((pix, ry, rx, 1)),
            }
        }
    }
    let (mut tb, mut gxb, mut gyb) = (
        std::mem::take(&mut tpl.run_t),
        std::mem::take(&mut tpl.run_gx),
        std::mem::take(&mut tpl.run_gy),
    );
    let mut g2_lanes = [0.0f64; 4];
    let mut sd_tmp = [[0.0f32; SD_BLOCK]; C];
    for &(pix0, ry, rx, len) in &runs {
        let (x0, y) = (rect.x + rx, rect.y + ry);
        run_values(template, x0, y, len, gradient, &mut tb, &mut gxb, &mut gyb);
        let yf = y as f64;
        let mut k = 0;
        while k < len {
            let pix = pix0 + k;
            let (b, kb) = (pix / SD_BLOCK, pix % SD_BLOCK);
            let seg = (SD_BLOCK - kb).min(len - k);
            let (Some(block), Some(xo), Some(yo), Some(to), Some(ts), Some(gxs), Some(gys)) = (
                tpl.sd.get_mut(b * C * SD_BLOCK..(b + 1) * C * SD_BLOCK),
                tpl.xs.get_mut(pix..pix + seg),
                tpl.ys.get_mut(pix..pix + seg),
                tpl.t.get_mut(pix..pix + seg),
                tb.get(k..k + seg),
                gxb.get(k..k + seg),
                gyb.get(k..k + seg),
            ) else {
                break;
            };
            // Columns as i32 (exact; the image is below 2^31 pixels): cheap to convert.
            let xstart = (x0 + k) as i32;
            for s in 0..seg {
                xo[s] = (xstart + s as i32) as f32;
                yo[s] = y as f32;
                to[s] = ts[s];
            }
            // The warp Jacobian once per pixel, all columns (a column-major scratch block).
            let seg = seg.min(SD_BLOCK).min(gxs.len()).min(gys.len());
            for s in 0..seg {
                let x = f64::from(xstart + s as i32);
                let j = warp_id.d_warp_d_params_at_identity(x, yf);
                let (gx, gy) = (f64::from(gxs[s]), f64::from(gys[s]));
                for (c, col) in sd_tmp.iter_mut().enumerate().take(n_warp) {
                    col[s] = (gx * j[(0, c)] + gy * j[(1, c)]) as f32;
                }
            }
            for (c, col) in block.chunks_exact_mut(SD_BLOCK).enumerate() {
                let Some(col) = col.get_mut(kb..kb + seg) else {
                    continue;
                };
                if c < n_warp {
                    col.copy_from_slice(&sd_tmp[c][..seg]);
                } else if photometric && c == n_warp {
                    col.copy_from_slice(ts);
                } else if photometric && c == n_warp + 1 {
                    col.fill(1.0);
                }
            }
            let (gx4, gy4) = (gxs.chunks_exact(4), gys.chunks_exact(4));
            for (&a, &b) in gx4.remainder().iter().zip(gy4.remainder()) {
                g2_lanes[0] += f64::from(a * a + b * b);
            }
            for (a, b) in gx4.zip(gy4) {
                for l in 0..4 {
                    g2_lanes[l] += f64::from(a[l] * a[l] + b[l] * b[l]);
                }
            }
            k += seg;
        }
    }
    tpl.runs = runs;
    tpl.run_t = tb;
    tpl.run_gx = gxb;
    tpl.run_gy = gyb;
    // Sums over the blocks (padding is zero in `sd` and `t`).
    let mut hl = [[[0.0f64; 4]; C]; C];
    let (mut t_lanes, mut t2_lanes) = ([0.0f64; 4], [0.0f64; 4]);
    for (block, ts) in tpl
        .sd
        .chunks_exact(C * SD_BLOCK)
        .zip(tpl.t.chunks_exact(SD_BLOCK))
    {
        for a in 0..C {
            let ca = &block[a * SD_BLOCK..(a + 1) * SD_BLOCK];
            for b in 0..=a {
                let cb = &block[b * SD_BLOCK..(b + 1) * SD_BLOCK];
                let acc = &mut hl[a][b];
                for (qa, qb) in ca.chunks_exact(4).zip(cb.chunks_exact(4)) {
                    for l in 0..4 {
                        acc[l] += f64::from(qa[l]) * f64::from(qb[l]);
                    }
                }
            }
        }
        for q in ts.chunks_exact(4) {
            for l in 0..4 {
                let v = f64::from(q[l]);
                t_lanes[l] += v;
                t2_lanes[l] += v * v;
            }
        }
    }
    let lanes = |a: [f64; 4]| (a[0] + a[2]) + (a[1] + a[3]);
    let mut hessian = [0.0f64; MAX_COLS * MAX_COLS];
    for a in 0..C {
        for b in 0..=a {
            hessian[a * MAX_COLS + b] = lanes(hl[a][b]);
        }
    }
    Sums {
        hessian,
        sum_g2: lanes(g2_lanes),
        sum_t: lanes(t_lanes),
        sum_t2: lanes(t2_lanes),
    }
}
