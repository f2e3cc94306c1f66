//! One pass over the template pixels: warp, bilinear sample, residual `r(x) = alpha
//! I(W(x; p)) + beta - T(x)`, loss `rho(r)` and `SD^T r` in a single loop (B&M eq. 35-36).

use embodied_core::gather;
use embodied_core::image::GrayImage;
use pulp::bytemuck::{cast_slice, cast_slice_mut};

use crate::linalg::{MAX_COLS, Sym};
use crate::template::{SD_BLOCK, TemplateData};
use crate::warp::Warp;

/// The sums of one pass over the template pixels.
#[derive(Clone, Debug)]
pub(super) struct Eval {
    /// `sum rho(r)` over the valid pixels.
    pub(super) sum_rho: f64,
    /// `sum r^2` over the valid pixels.
    pub(super) sum_r2: f64,
    pub(super) n_valid: usize,
    /// Indices (increasing) of the template pixels that warp outside the image.
    pub(super) invalid: Vec<u32>,
    /// `sum SD^T r` (weighted for Huber) over the valid pixels.
    pub(super) g: [f64; MAX_COLS],
    /// Huber only: `sum w SD^T SD` over the valid pixels.
    pub(super) h: Sym,
}

impl Eval {
    pub(super) fn with_capacity(n: usize) -> Self {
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
    pub(super) fn mean_loss(&self) -> f64 {
        if self.n_valid > 0 {
            self.sum_rho / self.n_valid as f64
        } else {
            f64::INFINITY
        }
    }
}

/// Photometric normalization and loss of one evaluation.
#[derive(Clone, Copy, Debug)]
pub(super) struct PixelModel {
    pub(super) alpha: f32,
    pub(super) beta: f32,
    /// Huber threshold, or infinity for L2.
    pub(super) huber_k: f32,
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
pub(super) fn rho_at<W: Warp>(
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
pub(super) fn dispatch_pass<W: Warp>(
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
