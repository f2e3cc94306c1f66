//! The inverse-compositional Gauss–Newton solver with a monotone line search.
//!
//! See the crate documentation for the equations and the loss definition.

use embodied_core::gather;
use embodied_core::image::GrayImage;
use pulp::bytemuck::{cast_slice, cast_slice_mut};

use crate::linalg::{Cholesky, MAX_COLS, Sym};
use crate::template::{GradientKind, PixelSelection, Rect, SD_BLOCK, TemplateData};
use crate::warp::Warp;
use crate::{Error, Result};

/// The per-pixel loss `rho(r)` of a residual `r` (intensity units of the template).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Loss {
    /// `rho(r) = r^2 / 2`: Gauss–Newton with the constant, precomputed Hessian.
    L2,
    /// Huber: `r^2 / 2` for `|r| <= k`, `k |r| - k^2 / 2` beyond, minimized by iteratively
    /// reweighted least squares (weights `min(1, k / |r|)`). The weights change every
    /// iteration, so the weighted Hessian `sum w SD^T SD` is re-accumulated in each pass:
    /// `n (N+1)(N+2)/2` extra multiply-adds per pass (27 per pixel for the affine warp, 45
    /// for the homography), and a Cholesky per iteration.
    Huber {
        /// Threshold `k` (intensity units, e.g. 0.05 for 13/255).
        k: f64,
    },
}

/// Photometric parameters of `I(W(x)) ~ (1 + gain) T(x) + bias` (intensities in [0, 1]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Photometric {
    /// Relative gain (0 = unchanged contrast).
    pub gain: f64,
    /// Additive bias (intensity units).
    pub bias: f64,
}

impl Photometric {
    /// `(alpha, beta)` of the image-side normalization `alpha I + beta ~ T`.
    fn to_normalization(self) -> Result<(f64, f64)> {
        let g1 = 1.0 + self.gain;
        if !(g1 > 0.0 && g1.is_finite() && self.bias.is_finite()) {
            return Err(Error::invalid(
                "photometric",
                format!(
                    "1 + gain must be positive and bias finite, got gain {}, bias {}",
                    self.gain, self.bias
                ),
            ));
        }
        Ok((1.0 / g1, -self.bias / g1))
    }

    fn from_normalization(alpha: f64, beta: f64) -> Self {
        Self {
            gain: 1.0 / alpha - 1.0,
            bias: -beta / alpha,
        }
    }
}

/// Parameters of [`Solver`]; `Default` gives the values the benchmarks and tests use.
#[derive(Clone, Debug, PartialEq)]
pub struct SolverParams {
    /// Which template pixels to use.
    pub selection: PixelSelection,
    /// How template gradients are computed.
    pub gradient: GradientKind,
    /// Per-pixel loss.
    pub loss: Loss,
    /// Estimate gain and bias (two extra unknowns with steepest-descent columns `T` and
    /// `1`).
    pub photometric: bool,
    /// Maximum number of Gauss–Newton steps.
    pub max_iterations: usize,
    /// Extrapolate the Gauss–Newton steps by Anderson acceleration with memory 1 (type
    /// II, inner products in the template Hessian's metric, the extrapolation capped at
    /// 10 times the plain step; `docs/lk-tracker.md`). When the image's gradients differ
    /// from the template's (motion blur, parallax, rolling shutter) the
    /// inverse-compositional steps are systematically too short or turned, and the
    /// iteration converges linearly; the extrapolated step jumps to the limit of that
    /// linear sequence. Same fixed point, fewer passes: the line search tests every
    /// step, and the plain step is tried when the extrapolated one raises the loss.
    pub accelerate: bool,
    /// Stop when the next step moves no rectangle corner by more than this (pixels).
    pub step_tol_px: f64,
    /// With `photometric`, the step must also change no template intensity (over the
    /// template's range) by more than this (intensity units) to count as converged.
    pub photometric_tol: f64,
    /// Stop when an accepted step decreases the loss by less than this fraction.
    pub loss_rel_tol: f64,
    /// Line search: at most this many step halvings before giving up (fewer when the
    /// halved step falls below `step_tol_px`).
    pub max_halvings: usize,
    /// When the line search gives up on a step of at most this size (pixels) the estimate
    /// is at the minimum to that resolution: [`Status::Converged`]; above it,
    /// [`Status::Diverged`].
    pub stall_step_px: f64,
    /// Whether the line search halves a rejected step of at most `stall_step_px` (default
    /// true). False ends such a solve at once, as [`Status::Converged`] (what the halvings
    /// end in when none is accepted): on blurred, rolling-shutter or parallax-laden
    /// images the loss rejects small steps at the estimate's noise floor, and halving
    /// them rarely helps (8 % of the halvings on the shaking flights of chapter 5 were
    /// accepted, and each costs a pass over the template). Larger steps are still halved,
    /// which is what keeps a solve from diverging.
    pub halve_small_steps: bool,
    /// Whether a rejected extrapolated step ([`SolverParams::accelerate`]) is followed by
    /// the plain Gauss–Newton step when that is at most `stall_step_px` (default true).
    /// False ends such a solve at once, as [`Status::Converged`], where it is: at the
    /// noise floor the loss rejects the extrapolation of a small step because the steps no
    /// longer converge, and the plain step after it is itself usually rejected or
    /// negligible (on the shaking flights of chapter 5 this saves 0.53 of 4.28 passes per
    /// finest-level solve with the orientation errors unchanged). A larger plain step is
    /// always tried.
    pub retry_rejected_extrapolation: bool,
    /// [`Status::LeftImage`] when fewer than this fraction of the template pixels warp
    /// inside the image.
    pub min_valid_fraction: f64,
    /// [`Status::InsufficientTexture`] when `lambda_min / lambda_max` of the Jacobi-scaled
    /// Hessian is below this.
    pub min_hessian_ratio: f64,
    /// [`Status::InsufficientTexture`] when the RMS template gradient (intensity per pixel)
    /// is below this.
    pub min_gradient_rms: f64,
}

impl Default for SolverParams {
    fn default() -> Self {
        Self {
            selection: PixelSelection::All,
            gradient: GradientKind::CentralDifferences,
            loss: Loss::L2,
            photometric: false,
            max_iterations: 50,
            accelerate: false,
            step_tol_px: 2e-3,
            photometric_tol: 1e-4,
            loss_rel_tol: 1e-9,
            max_halvings: 5,
            stall_step_px: 1.0,
            halve_small_steps: true,
            retry_rejected_extrapolation: true,
            min_valid_fraction: 0.5,
            min_hessian_ratio: 1e-6,
            min_gradient_rms: 1e-3,
        }
    }
}

impl SolverParams {
    fn check(&self) -> Result<()> {
        let pos = |name: &'static str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(
                    name,
                    format!("must be finite and >= 0, got {v}"),
                ))
            }
        };
        pos("step_tol_px", self.step_tol_px)?;
        pos("loss_rel_tol", self.loss_rel_tol)?;
        pos("photometric_tol", self.photometric_tol)?;
        pos("stall_step_px", self.stall_step_px)?;
        pos("min_hessian_ratio", self.min_hessian_ratio)?;
        pos("min_gradient_rms", self.min_gradient_rms)?;
        if !(0.0..=1.0).contains(&self.min_valid_fraction) {
            return Err(Error::invalid(
                "min_valid_fraction",
                format!("must be in [0, 1], got {}", self.min_valid_fraction),
            ));
        }
        if let Loss::Huber { k } = self.loss {
            if !(k.is_finite() && k > 0.0) {
                return Err(Error::invalid(
                    "loss",
                    format!("Huber threshold must be positive, got {k}"),
                ));
            }
        }
        if self.max_halvings > 60 {
            return Err(Error::invalid("max_halvings", "at most 60"));
        }
        Ok(())
    }
}

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Status {
    /// The step or the loss change fell below its tolerance, or no step length decreases
    /// the loss along a Gauss–Newton step of at most `stall_step_px`.
    Converged,
    /// `max_iterations` steps were taken without meeting a tolerance.
    MaxIterations,
    /// The line search found no decrease along a step larger than `stall_step_px`: the
    /// linearization is invalid here (too far from the solution).
    Diverged,
    /// The template's Hessian is ill-conditioned or its gradients too weak; nothing was
    /// estimated.
    InsufficientTexture,
    /// Too few template pixels warp inside the image.
    LeftImage,
}

impl Status {
    /// `true` for [`Status::Converged`] and [`Status::MaxIterations`]: the estimate is a
    /// decrease of the loss from the start and may be used.
    pub fn is_usable(self) -> bool {
        matches!(self, Self::Converged | Self::MaxIterations)
    }

    /// Lowercase snake-case name (`"converged"`, `"left_image"`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Converged => "converged",
            Self::MaxIterations => "max_iterations",
            Self::Diverged => "diverged",
            Self::InsufficientTexture => "insufficient_texture",
            Self::LeftImage => "left_image",
        }
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What a solve did and how well the result fits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Info {
    /// How it ended.
    pub status: Status,
    /// Gauss–Newton steps computed (the last one, below tolerance, is not applied).
    pub iterations: usize,
    /// Passes over the template pixels (image evaluations), line-search trials included.
    pub passes: usize,
    /// Total line-search halvings.
    pub halvings: usize,
    /// RMS residual over the valid pixels at the returned estimate (template intensity
    /// units, after the photometric correction).
    pub rms: f64,
    /// Fraction of the template pixels that warp inside the image at the returned estimate.
    pub valid_fraction: f64,
    /// Number of template pixels that warp outside the image at the returned estimate.
    pub dropped: usize,
    /// The mean loss `rho(r)` over the valid pixels at the returned estimate.
    pub loss: f64,
    /// The mean loss over the valid pixels at the initial estimate.
    pub initial_loss: f64,
    /// Size (pixels, largest corner displacement) of the last Gauss–Newton step computed.
    pub last_step_px: f64,
    /// Gain and bias at the returned estimate (zero unless estimated).
    pub photometric: Photometric,
    /// Number of template pixels.
    pub num_pixels: usize,
    /// `lambda_min / lambda_max` of the Jacobi-scaled template Hessian.
    pub hessian_ratio: f64,
}

/// The template's conditioning, as judged once per template.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TemplateInfo {
    /// Number of selected template pixels.
    pub num_pixels: usize,
    /// `lambda_min / lambda_max` of the Jacobi-scaled Hessian.
    pub hessian_ratio: f64,
    /// RMS gradient magnitude (intensity per pixel).
    pub gradient_rms: f64,
    /// Standard deviation of the template intensities.
    pub template_std: f64,
    /// Whether both tests pass (otherwise solves return [`Status::InsufficientTexture`]).
    pub textured: bool,
}

/// The sums of one pass over the template pixels.
#[derive(Clone, Debug)]
struct Eval {
    /// `sum rho(r)` over the valid pixels.
    sum_rho: f64,
    /// `sum r^2` over the valid pixels.
    sum_r2: f64,
    n_valid: usize,
    /// Indices (increasing) of the template pixels that warp outside the image.
    invalid: Vec<u32>,
    /// `sum SD^T r` (weighted for Huber) over the valid pixels.
    g: [f64; MAX_COLS],
    /// Huber only: `sum w SD^T SD` over the valid pixels.
    h: Sym,
}

impl Eval {
    fn with_capacity(n: usize) -> Self {
        Self {
            sum_rho: 0.0,
            sum_r2: 0.0,
            n_valid: 0,
            invalid: Vec::with_capacity(n),
            g: [0.0; MAX_COLS],
            h: [0.0; MAX_COLS * MAX_COLS],
        }
    }

    /// Mean loss over the valid pixels.
    fn mean_loss(&self) -> f64 {
        if self.n_valid > 0 {
            self.sum_rho / self.n_valid as f64
        } else {
            f64::INFINITY
        }
    }
}

/// Photometric normalization and loss of one evaluation.
#[derive(Clone, Copy, Debug)]
struct PixelModel {
    alpha: f32,
    beta: f32,
    /// Huber threshold, or infinity for L2.
    huber_k: f32,
}

impl PixelModel {
    #[inline(always)]
    fn rho(&self, r: f32) -> f32 {
        let ar = r.abs();
        if ar <= self.huber_k {
            0.5 * r * r
        } else {
            self.huber_k * (ar - 0.5 * self.huber_k)
        }
    }
}

/// Tolerance (pixels) of the image-border test.
const BORDER_EPS_PX: f32 = 1e-3;

/// Bilinear sample of `data` (`w` columns) at `(u, v)`, `None` outside
/// `[0, xmax] x [0, ymax]` (pixel centres on integers, as `embodied_core::image`).
#[inline(always)]
fn sample(data: &[f32], w: usize, lim: (f32, f32, usize, usize), u: f32, v: f32) -> Option<f32> {
    let (xmax, ymax, xlim, ylim) = lim;
    // A tolerance of BORDER_EPS_PX for f32 rounding of warps that map the border onto
    // itself (the identity of `K R K^-1`); the interpolation then extrapolates by at most
    // that much.
    if !(u >= -BORDER_EPS_PX
        && u <= xmax + BORDER_EPS_PX
        && v >= -BORDER_EPS_PX
        && v <= ymax + BORDER_EPS_PX)
    {
        return None;
    }
    let x0 = (u as usize).min(xlim);
    let y0 = (v as usize).min(ylim);
    let fx = u - x0 as f32;
    let fy = v - y0 as f32;
    let i = y0 * w + x0;
    data.get(i..i + w + 2).map(|s| {
        let top = s[0] + fx * (s[1] - s[0]);
        let bottom = s[w] + fx * (s[w + 1] - s[w]);
        top + fy * (bottom - top)
    })
}

fn limits(img: &GrayImage) -> (f32, f32, usize, usize) {
    (
        (img.width() - 1) as f32,
        (img.height() - 1) as f32,
        img.width() - 2,
        img.height() - 2,
    )
}

/// `rho(r)` of template pixel `i` under `warp`, `None` if it warps outside the image.
fn rho_at<W: Warp>(
    tpl: &TemplateData,
    warp: &W,
    model: PixelModel,
    img: &GrayImage,
    i: usize,
) -> Option<f64> {
    let (x, y, t) = (*tpl.xs.get(i)?, *tpl.ys.get(i)?, *tpl.t.get(i)?);
    let (u, v) = warp.apply(x, y);
    let val = sample(img.as_slice(), img.width(), limits(img), u, v)?;
    Some(f64::from(model.rho(model.alpha * val + model.beta - t)))
}

/// `sum_k a[k] b[k]` over a block, in 8 f32 lanes (vectorizable; the order of the sum is
/// fixed, so results are reproducible).
#[inline(always)]
fn dot_block(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    for (ca, cb) in a.chunks_exact(8).zip(b.chunks_exact(8)) {
        for l in 0..8 {
            acc[l] += ca[l] * cb[l];
        }
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))
}

/// `sum_k a[k] b[k] w[k]` over a block.
#[inline(always)]
fn dot3_block(a: &[f32], b: &[f32], w: &[f32; SD_BLOCK]) -> f32 {
    let mut acc = [0.0f32; 8];
    for ((ca, cb), cw) in a
        .chunks_exact(8)
        .zip(b.chunks_exact(8))
        .zip(w.chunks_exact(8))
    {
        for l in 0..8 {
            acc[l] += ca[l] * cb[l] * cw[l];
        }
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))
}

/// `1.5 * 2^23`: adding it to `f` in `[-2^22, 2^22)` leaves `round(f)` in the low mantissa
/// bits (ulp 1), a branch-free, vectorizable float-to-int for the per-pixel loop.
const MAGIC: f32 = 12_582_912.0;

/// Bit pattern of [`MAGIC`].
const MAGIC_BITS: i32 = 0x4B40_0000;

/// `min` as one `minss` (`b` when either is NaN), unlike `f32::min`.
#[inline(always)]
fn fmin(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}

/// `max` as one `maxss` (`b` when either is NaN).
#[inline(always)]
fn fmax(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// `round_half_even(f)` for `f` in `[-2^22, 2^22)`.
#[inline(always)]
fn round_i32(f: f32) -> i32 {
    (f + MAGIC).to_bits() as i32 - MAGIC_BITS
}

/// One pass: warp every template pixel, sample the image bilinearly, accumulate the loss,
/// `SD^T r` and (Huber) the weighted Hessian; record the pixels outside the image.
///
/// Per block of [`SD_BLOCK`] pixels, in loops the compiler vectorizes where it can:
/// (1) warp, inside-mask, clamped cell index and fractions; (2) the four-tap gather
/// (`embodied_core::gather`: row permutes under AVX2, scalar loads otherwise); (3)
/// interpolation and masked residuals; then `SD^T r` as `C` dot products with the
/// block's steepest-descent columns.
///
/// The loops run inside a `pulp` dispatch: compiled for AVX-512 or AVX2/FMA when the CPU has them
/// (safe code, runtime detection; baseline x86-64 otherwise). The sums use fixed 8-lane
/// accumulators, so the result does not depend on the instruction set.
#[inline(never)]
fn pass<W: Warp, const C: usize, const ROBUST: bool>(
    tpl: &TemplateData,
    warp: &W,
    model: PixelModel,
    img: &GrayImage,
    out: &mut Eval,
) {
    pulp::Arch::new().dispatch(PassOp::<W, C, ROBUST> {
        tpl,
        warp,
        model,
        img,
        out,
    });
}

/// [`pass_impl`] as a `pulp` operation (monomorphized and inlined per instruction set).
struct PassOp<'a, W, const C: usize, const ROBUST: bool> {
    tpl: &'a TemplateData,
    warp: &'a W,
    model: PixelModel,
    img: &'a GrayImage,
    out: &'a mut Eval,
}

impl<W: Warp, const C: usize, const ROBUST: bool> pulp::WithSimd for PassOp<'_, W, C, ROBUST> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        pass_impl::<W, C, ROBUST>(self.tpl, self.warp, self.model, self.img, self.out);
    }
}

/// The body of [`pass`].
#[inline(always)]
fn pass_impl<W: Warp, const C: usize, const ROBUST: bool>(
    tpl: &TemplateData,
    warp: &W,
    model: PixelModel,
    img: &GrayImage,
    out: &mut Eval,
) {
    let w = img.width();
    let data = img.as_slice();
    let (xmax, ymax, xlim, ylim) = limits(img);
    let (xlim_f, ylim_f) = (xlim as f32, ylim as f32);
    let (x_hi, y_hi) = (xmax + BORDER_EPS_PX, ymax + BORDER_EPS_PX);
    let wi = w as i32;
    let (alpha, beta, huber_k) = (model.alpha, model.beta, model.huber_k);
    let mut g = [0.0f64; C];
    let mut h = [[0.0f64; C]; C];
    let (mut sum_rho, mut sum_r2) = (0.0f64, 0.0f64);
    let mut n_valid = 0usize;
    out.invalid.clear();
    let mut idx = [0u32; SD_BLOCK];
    let mut cols = [0u32; SD_BLOCK];
    let mut rows = [0u32; SD_BLOCK];
    let mut ok = [0u32; SD_BLOCK];
    #[cfg(target_arch = "x86_64")]
    let simd = pulp::x86::V3::try_new();
    #[cfg(not(target_arch = "x86_64"))]
    let simd: Option<()> = None;
    let data_bits: &[u32] = cast_slice(data);
    let mut fxs = [0.0f32; SD_BLOCK];
    let mut fys = [0.0f32; SD_BLOCK];
    let mut mask = [0.0f32; SD_BLOCK];
    let mut taps = [[0.0f32; SD_BLOCK]; 4];
    let mut r_buf = [0.0f32; SD_BLOCK];
    let mut w_buf = [0.0f32; SD_BLOCK];
    let mut wr_buf = [0.0f32; SD_BLOCK];
    let n = tpl.n;
    let blocks = tpl
        .xs
        .chunks_exact(SD_BLOCK)
        .zip(tpl.ys.chunks_exact(SD_BLOCK))
        .zip(tpl.t.chunks_exact(SD_BLOCK))
        .zip(tpl.sd.chunks_exact(SD_BLOCK * C));
    for (b, (((xs, ys), ts), sd)) in blocks.enumerate() {
        let (Ok(xs), Ok(ys), Ok(ts)) = (
            <&[f32; SD_BLOCK]>::try_from(xs),
            <&[f32; SD_BLOCK]>::try_from(ys),
            <&[f32; SD_BLOCK]>::try_from(ts),
        ) else {
            continue;
        };
        // (1) Warp; the mask uses the unclamped position, the taps the clamped one.
        for k in 0..SD_BLOCK {
            let (u, v) = warp.apply(xs[k], ys[k]);
            let inside = (u >= -BORDER_EPS_PX) & (u <= x_hi) & (v >= -BORDER_EPS_PX) & (v <= y_hi);
            mask[k] = if inside { 1.0 } else { 0.0 };
            // Clamped into the image (NaN -> 0): the taps are always in bounds.
            let uc = fmin(fmax(u, 0.0), xmax);
            let vc = fmin(fmax(v, 0.0), ymax);
            // round(u - 1/2) is floor(u) or, at integers, floor(u) - 1 with fraction 1;
            // capping at the last cell keeps x0 + 1 inside.
            let x0 = round_i32(fmin(uc - 0.5, xlim_f));
            let y0 = round_i32(fmin(vc - 0.5, ylim_f));
            fxs[k] = uc - x0 as f32;
            fys[k] = vc - y0 as f32;
            // Non-negative: the clamped position is at least 0 (round(-0.5) = 0).
            idx[k] = (y0 * wi + x0) as u32;
            cols[k] = x0 as u32;
            rows[k] = y0 as u32;
            ok[k] = if inside { u32::MAX } else { 0 };
        }
        // (2) Gather: `embodied_core::gather` serves groups of 8 pixels whose taps lie in
        // one or two image rows (any warp near the identity) from three row loads and
        // lane permutes under AVX2, the rest by scalar loads. The taps are the same
        // values either way; the positions are clamped, so every tap is in the image.
        {
            let [t0, t1, t2, t3] = &mut taps;
            let taps_bits: [&mut [u32]; 4] = [
                cast_slice_mut(t0),
                cast_slice_mut(t1),
                cast_slice_mut(t2),
                cast_slice_mut(t3),
            ];
            match simd {
                #[cfg(target_arch = "x86_64")]
                Some(v3) => gather::bilinear_taps(
                    v3,
                    data_bits,
                    w,
                    gather::TapIndices {
                        idx: &idx,
                        xs: &cols,
                        ys: &rows,
                        ok: &ok,
                    },
                    taps_bits,
                ),
                _ => gather::bilinear_taps_scalar(data_bits, w, &idx, taps_bits),
            }
        }
        // (3) Interpolate, residual, masked; count the valid pixels in lanes.
        let mut r2_lanes = [0.0f32; 8];
        let mut count_lanes = [0.0f32; 8];
        for j in 0..SD_BLOCK / 8 {
            for l in 0..8 {
                let k = 8 * j + l;
                let top = taps[0][k] + fxs[k] * (taps[1][k] - taps[0][k]);
                let bottom = taps[2][k] + fxs[k] * (taps[3][k] - taps[2][k]);
                let val = top + fys[k] * (bottom - top);
                let r = alpha * val + beta - ts[k];
                let r = if mask[k] > 0.5 { r } else { 0.0 };
                r_buf[k] = r;
                r2_lanes[l] += r * r;
                count_lanes[l] += mask[k];
            }
        }
        let base = b * SD_BLOCK;
        let len = SD_BLOCK.min(n.saturating_sub(base));
        let valid_b = count_lanes.iter().sum::<f32>() as usize;
        if valid_b < len {
            // Invalid pixels are few and clustered (image borders): skip whole groups of 8.
            for (j, m8) in mask[..len].chunks(8).enumerate() {
                if m8.iter().fold(true, |a, &m| a & (m > 0.5)) {
                    continue;
                }
                for (k, &m) in m8.iter().enumerate() {
                    if m <= 0.5 {
                        out.invalid.push((base + 8 * j + k) as u32);
                    }
                }
            }
        }
        n_valid += valid_b;
        sum_r2 += f64::from(r2_lanes.iter().sum::<f32>());
        if ROBUST {
            let mut rho_lanes = [0.0f32; 8];
            for (k, lane) in (0..SD_BLOCK).zip((0..8).cycle()) {
                let r = r_buf[k];
                let ar = r.abs();
                let small = ar <= huber_k;
                let wgt = if small {
                    1.0
                } else {
                    huber_k / ar.max(f32::MIN_POSITIVE)
                };
                let rho = if small {
                    0.5 * r * r
                } else {
                    huber_k * (ar - 0.5 * huber_k)
                };
                w_buf[k] = wgt * mask[k];
                wr_buf[k] = wgt * r;
                rho_lanes[lane] += rho * mask[k];
            }
            sum_rho += f64::from(rho_lanes.iter().sum::<f32>());
            for (c, gc) in g.iter_mut().enumerate() {
                *gc += f64::from(dot_block(&sd[c * SD_BLOCK..(c + 1) * SD_BLOCK], &wr_buf));
            }
            for a in 0..C {
                let ca = &sd[a * SD_BLOCK..(a + 1) * SD_BLOCK];
                for bb in 0..=a {
                    let cb = &sd[bb * SD_BLOCK..(bb + 1) * SD_BLOCK];
                    h[a][bb] += f64::from(dot3_block(ca, cb, &w_buf));
                }
            }
        } else {
            for (c, gc) in g.iter_mut().enumerate() {
                *gc += f64::from(dot_block(&sd[c * SD_BLOCK..(c + 1) * SD_BLOCK], &r_buf));
            }
        }
    }
    if !ROBUST {
        sum_rho = 0.5 * sum_r2;
    }
    out.sum_rho = sum_rho;
    out.sum_r2 = sum_r2;
    out.n_valid = n_valid;
    out.g = [0.0; MAX_COLS];
    out.g[..C].copy_from_slice(&g);
    if ROBUST {
        for a in 0..C {
            for b in 0..C {
                out.h[a * MAX_COLS + b] = h[a.max(b)][a.min(b)];
            }
        }
    }
}

/// Runs [`pass`] with the column count as a compile-time constant.
fn dispatch_pass<W: Warp>(
    tpl: &TemplateData,
    warp: &W,
    model: PixelModel,
    robust: bool,
    img: &GrayImage,
    out: &mut Eval,
) {
    macro_rules! go {
        ($($c:literal),*) => {
            match (tpl.n_cols, robust) {
                $(
                    ($c, false) => pass::<W, $c, false>(tpl, warp, model, img, out),
                    ($c, true) => pass::<W, $c, true>(tpl, warp, model, img, out),
                )*
                _ => {
                    out.n_valid = 0;
                    out.sum_rho = f64::NAN;
                }
            }
        };
    }
    go!(2, 3, 4, 5, 6, 8, 10);
}

/// `h -= sum SD^T SD` over the pixels `invalid` (in their order), `C` columns.
/// `a^T H b` over the leading `n x n` block of `h`.
fn h_dot(h: &Sym, n: usize, a: &[f64; MAX_COLS], b: &[f64; MAX_COLS]) -> f64 {
    let mut s = 0.0;
    for i in 0..n {
        let mut r = 0.0;
        for j in 0..n {
            r += h[i * MAX_COLS + j] * b[j];
        }
        s += a[i] * r;
    }
    s
}

/// Largest extrapolation [`anderson_step`] takes, in the `H` norm relative to the
/// Gauss–Newton step: a sequence contracting by `rho` per step is summed by `1 / (1 -
/// rho)`, so 10 covers `rho <= 0.9` (the shaking flights' finest pyramid level shows
/// rates of 0.75–0.9 in some directions; a cap of 4 left 8 % more passes). Slower
/// sequences are left to the plain steps.
const MAX_EXTRAPOLATION: f64 = 10.0;

/// The Anderson-accelerated increment (memory 1, type II) of the fixed-point iteration
/// `x <- x + f(x)`, `f` the Gauss–Newton step: with the previous step `f_prev` and the
/// increment `dx_prev` applied after it, `df = f - f_prev`,
/// `gamma = <df, f> / <df, df>` and the increment `f - gamma (dx_prev + df)`, inner
/// products in the template Hessian's metric (invariant to the parameters' units), when
/// the steps contract (`|f| < |f_prev|`). On a
/// linearly converging sequence (`f = rho f_prev` after the full step `dx_prev = f_prev`)
/// this is `f / (1 - rho)`: the rest of the geometric series at once (Aitken's
/// extrapolation). `None` when the steps grow,
/// the differences are degenerate or the increment would exceed [`MAX_EXTRAPOLATION`]
/// times the plain step.
fn anderson_step(
    h: &Sym,
    n: usize,
    f: &[f64; MAX_COLS],
    f_prev: &[f64; MAX_COLS],
    dx_prev: &[f64; MAX_COLS],
) -> Option<[f64; MAX_COLS]> {
    let mut df = [0.0; MAX_COLS];
    for i in 0..n {
        df[i] = f[i] - f_prev[i];
    }
    let dfdf = h_dot(h, n, &df, &df);
    let ff = h_dot(h, n, f, f);
    // Only a contracting sequence has a limit to jump to: steps that grow (far from the
    // minimum, where the linearization is poor) are left to the plain steps.
    if !(dfdf > 1e-12 * ff && dfdf.is_finite() && ff < h_dot(h, n, f_prev, f_prev)) {
        return None;
    }
    let gamma = h_dot(h, n, &df, f) / dfdf;
    let mut out = [0.0; MAX_COLS];
    for i in 0..n {
        out[i] = f[i] - gamma * (dx_prev[i] + df[i]);
    }
    let oo = h_dot(h, n, &out, &out);
    (oo.is_finite() && oo <= MAX_EXTRAPOLATION * MAX_EXTRAPOLATION * ff).then_some(out)
}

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

/// One accepted step of a solve, for inspection ([`Solver::step_history`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepRecord {
    /// Mean loss, over the pixels valid both before and after the step, before it.
    pub common_loss_before: f64,
    /// The same after it: never larger than `common_loss_before`.
    pub common_loss_after: f64,
    /// Mean loss over the pixels valid after the step.
    pub loss: f64,
    /// Fraction of the template pixels valid after the step.
    pub valid_fraction: f64,
    /// Fraction of the Gauss–Newton step taken (1, 1/2, 1/4, ...).
    pub step_scale: f64,
    /// Size of the step taken (pixels, largest corner displacement).
    pub step_px: f64,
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
        let (mut alpha, mut beta) = if self.params.photometric {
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
        let (robust, huber_k) = match self.params.loss {
            Loss::L2 => (false, f32::INFINITY),
            Loss::Huber { k } => (true, k as f32),
        };
        let model_of = |alpha: f64, beta: f64| PixelModel {
            alpha: alpha as f32,
            beta: beta as f32,
            huber_k,
        };
        let nf = n as f64;

        let mut warp = initial.clone();
        dispatch_pass(
            &self.tpl,
            &warp,
            model_of(alpha, beta),
            robust,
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
        let status = 'outer: loop {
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
            // The extrapolated step first (with `accelerate`, from the second step on),
            // then backtracking: full step, then halves, until the loss over the pixels
            // valid before and after does not increase.
            let extrapolated = match (self.params.accelerate, &memory) {
                (true, Some((f_prev, dx_prev))) => {
                    anderson_step(&self.tpl.hessian, n_cols, &delta, f_prev, dx_prev)
                }
                _ => None,
            };
            let first_trial = if extrapolated.is_some() { -1 } else { 0 };
            let mut s = 1.0f64;
            let mut scaled = [0.0f64; MAX_COLS];
            // Whether the loss rejected the extrapolated step (trial -1).
            let mut extrapolation_rejected = false;
            for trial in first_trial..=self.params.max_halvings as i64 {
                if trial == 0
                    && extrapolation_rejected
                    && !self.params.retry_rejected_extrapolation
                    && step_px <= self.params.stall_step_px
                {
                    break 'outer Status::Converged;
                }
                if trial > 0 {
                    if !self.params.halve_small_steps && step_px <= self.params.stall_step_px {
                        break;
                    }
                    s *= 0.5;
                    if s * step_px < self.params.step_tol_px && photometric_small {
                        // A step below the tolerance would be "converged" anyway.
                        break;
                    }
                    info.halvings += 1;
                }
                match (trial, &extrapolated) {
                    (-1, Some(x)) => scaled = *x,
                    _ => {
                        for (o, d) in scaled.iter_mut().zip(&delta).take(n_cols) {
                            *o = s * d;
                        }
                    }
                }
                let mut cand = warp.clone();
                if cand.compose_inverse_increment(&scaled[..n_warp]).is_err() {
                    continue;
                }
                let (ca, cb) = if self.params.photometric {
                    let d = 1.0 + scaled[n_warp];
                    if d.is_nan() || d <= 0.1 {
                        continue;
                    }
                    (alpha / d, (beta - scaled[n_warp + 1]) / d)
                } else {
                    (alpha, beta)
                };
                dispatch_pass(
                    &self.tpl,
                    &cand,
                    model_of(ca, cb),
                    robust,
                    image,
                    &mut self.cand,
                );
                info.passes += 1;
                let Some((before, after)) = self.common_losses(
                    &warp,
                    model_of(alpha, beta),
                    &cand,
                    model_of(ca, cb),
                    image,
                ) else {
                    continue;
                };
                if after <= before {
                    std::mem::swap(&mut self.cur, &mut self.cand);
                    memory = Some((delta, scaled));
                    warp = cand;
                    alpha = ca;
                    beta = cb;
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
                        break 'outer Status::Converged;
                    }
                    continue 'outer;
                }
                extrapolation_rejected = trial == -1;
            }
            break if step_px <= self.params.stall_step_px {
                Status::Converged
            } else {
                Status::Diverged
            };
        };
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// A metric with different scales per parameter (the extrapolation must not depend
    /// on it for a sequence along one direction).
    fn metric() -> Sym {
        let mut h = [0.0; MAX_COLS * MAX_COLS];
        for (i, d) in [4.0, 1.0, 0.25].into_iter().enumerate() {
            h[i * MAX_COLS + i] = d;
        }
        h[1] = 0.3;
        h[MAX_COLS] = 0.3;
        h
    }

    fn vec3(v: [f64; 3]) -> [f64; MAX_COLS] {
        let mut out = [0.0; MAX_COLS];
        out[..3].copy_from_slice(&v);
        out
    }

    #[test]
    fn anderson_step_sums_a_geometric_sequence() {
        // Steps f_prev, then rho f_prev after the full step f_prev: the limit is
        // f / (1 - rho) further on.
        let h = metric();
        let f_prev = vec3([0.3, -0.2, 0.5]);
        for rho in [0.2, 0.5, 0.85, -0.4] {
            let f = f_prev.map(|x| rho * x);
            let out = anderson_step(&h, 3, &f, &f_prev, &f_prev).unwrap();
            for i in 0..3 {
                let want = f[i] / (1.0 - rho);
                assert!((out[i] - want).abs() < 1e-12, "rho {rho}: {out:?}");
            }
        }
    }

    #[test]
    fn anderson_step_declines_growing_or_runaway_sequences() {
        let h = metric();
        let f_prev = vec3([0.3, -0.2, 0.5]);
        // Growing steps: no limit to jump to.
        let grow = f_prev.map(|x| 1.2 * x);
        assert!(anderson_step(&h, 3, &grow, &f_prev, &f_prev).is_none());
        // rho = 0.95 would extrapolate 20x: beyond the cap.
        let slow = f_prev.map(|x| 0.95 * x);
        assert!(anderson_step(&h, 3, &slow, &f_prev, &f_prev).is_none());
        // Equal steps: no difference to learn from.
        assert!(anderson_step(&h, 3, &f_prev, &f_prev, &f_prev).is_none());
    }
}
