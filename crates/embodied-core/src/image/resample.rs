//! Resampling to coarser images: the Gaussian-pyramid reduction and box downsampling.

use super::{GrayImage, Image, RgbImage};
use crate::{Error, Result};

impl Image<f32> {
    /// One Gaussian-pyramid reduction: blur with the separable 5-tap binomial kernel
    /// `[1 4 6 4 1] / 16` (border replicated) and keep the even rows and columns.
    ///
    /// The result is `(width + 1) / 2 x (height + 1) / 2`, and its pixel `(x1, y1)` is
    /// centred on pixel `(2 x1, 2 y1)` of the input: over `l` levels, a level-`l`
    /// coordinate relates to level 0 by `x0 = 2^l x_l`, `y0 = 2^l y_l` (with pixel centres
    /// on integers; the same convention as OpenCV's `pyrDown`, which differs only in its
    /// reflect-101 border).
    pub fn pyr_down(&self) -> GrayImage {
        let (w2, h2) = (self.width.div_ceil(2), self.height.div_ceil(2));
        let mut out = Image {
            width: w2,
            height: h2,
            data: vec![0.0; w2 * h2],
        };
        let mut scratch = vec![0.0; self.width];
        self.pyr_down_into(&mut out, &mut scratch);
        out
    }

    /// [`pyr_down`](Self::pyr_down) into `out` (resized if it is not
    /// `(width + 1) / 2 x (height + 1) / 2`), using `scratch` for one blurred row (grown to
    /// `width` if shorter). Allocates nothing once both have the right size.
    ///
    /// Runs inside a `pulp` dispatch (AVX2 when the CPU has it; the same values on every
    /// instruction set).
    pub fn pyr_down_into(&self, out: &mut GrayImage, scratch: &mut Vec<f32>) {
        let (w, h) = (self.width, self.height);
        let (w2, h2) = (w.div_ceil(2), h.div_ceil(2));
        out.ensure_shape(w2, h2);
        if scratch.len() < w {
            scratch.resize(w, 0.0);
        }
        pulp::Arch::new().dispatch(PyrDownOp {
            img: self,
            out,
            scratch: &mut scratch[..w],
        });
    }

    /// The body of [`pyr_down_into`](Self::pyr_down_into) (`out` has its size, `s` is
    /// `width` long).
    #[inline(always)]
    fn pyr_down_body(&self, out: &mut GrayImage, s: &mut [f32]) {
        let (w, h) = (self.width, self.height);
        let (w2, h2) = (out.width, out.height);
        for yo in 0..h2 {
            let yc = 2 * yo;
            let r_m2 = self.row_in(yc.saturating_sub(2));
            let r_m1 = self.row_in(yc.saturating_sub(1));
            let r_0 = self.row_in(yc);
            let r_p1 = self.row_in((yc + 1).min(h - 1));
            let r_p2 = self.row_in((yc + 2).min(h - 1));
            // Vertical pass over the full row (weights sum to 16).
            for (x, sx) in s.iter_mut().enumerate() {
                *sx = (r_m2[x] + r_p2[x]) + 4.0 * (r_m1[x] + r_p1[x]) + 6.0 * r_0[x];
            }
            // Horizontal pass at even columns (weights sum to 16): interior without clamps.
            let out_row = &mut out.data[yo * w2..(yo + 1) * w2];
            let mut covered = 0;
            if let Some(interior) = out_row.get_mut(1..) {
                for (o, win) in interior.iter_mut().zip(s.windows(5).step_by(2)) {
                    *o = ((win[0] + win[4]) + 4.0 * (win[1] + win[3]) + 6.0 * win[2])
                        * (1.0 / 256.0);
                    covered += 1;
                }
            }
            let tap = |i: isize| s[i.clamp(0, w as isize - 1) as usize];
            for xo in std::iter::once(0).chain(1 + covered..w2) {
                let c = 2 * xo as isize;
                out_row[xo] =
                    ((tap(c - 2) + tap(c + 2)) + 4.0 * (tap(c - 1) + tap(c + 1)) + 6.0 * tap(c))
                        * (1.0 / 256.0);
            }
        }
    }

    /// Area (box) downsampling by an integer `factor`: each output pixel is the mean of a
    /// `factor x factor` block. The output is `width / factor x height / factor` (rows and
    /// columns that do not fill a whole block are dropped), and output pixel `x1` is
    /// centred on input coordinate `x0 = factor * x1 + (factor - 1) / 2` (same for `y`).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] if `factor` is 0 or larger than the width or height.
    pub fn downsample_box(&self, factor: usize) -> Result<GrayImage> {
        let (w1, h1) = box_output_size(self.width, self.height, factor)?;
        let mut out = Image {
            width: w1,
            height: h1,
            data: vec![0.0; w1 * h1],
        };
        self.downsample_box_into(factor, &mut out)?;
        Ok(out)
    }

    /// [`downsample_box`](Self::downsample_box) into `out` (resized if needed). Allocates
    /// nothing when `out` already has the output size.
    ///
    /// # Errors
    /// As [`downsample_box`](Self::downsample_box); `out` is untouched on error.
    pub fn downsample_box_into(&self, factor: usize, out: &mut GrayImage) -> Result<()> {
        let (w1, h1) = box_output_size(self.width, self.height, factor)?;
        out.ensure_shape(w1, h1);
        // Common factors get a copy with the block width known at compile time (the
        // block sums unroll); results are identical.
        match factor {
            2 => box_gray_rows::<2>(self, &mut out.data, w1),
            3 => box_gray_rows::<3>(self, &mut out.data, w1),
            4 => box_gray_rows::<4>(self, &mut out.data, w1),
            8 => box_gray_rows::<8>(self, &mut out.data, w1),
            _ => box_gray_rows_dyn(self, &mut out.data, w1, factor),
        }
        Ok(())
    }
}

fn box_gray_rows<const F: usize>(src: &GrayImage, out: &mut [f32], w1: usize) {
    let scale = 1.0 / (F * F) as f32;
    for (yo, out_row) in out.chunks_exact_mut(w1).enumerate() {
        out_row.fill(0.0);
        for dy in 0..F {
            let row = &src.row_in(yo * F + dy)[..w1 * F];
            for (o, block) in out_row.iter_mut().zip(row.chunks_exact(F)) {
                let mut s = 0.0;
                for &v in block.iter().take(F) {
                    s += v;
                }
                *o += s;
            }
        }
        for o in out_row.iter_mut() {
            *o *= scale;
        }
    }
}

fn box_gray_rows_dyn(src: &GrayImage, out: &mut [f32], w1: usize, factor: usize) {
    let scale = 1.0 / (factor * factor) as f32;
    for (yo, out_row) in out.chunks_exact_mut(w1).enumerate() {
        out_row.fill(0.0);
        for dy in 0..factor {
            let row = &src.row_in(yo * factor + dy)[..w1 * factor];
            for (o, block) in out_row.iter_mut().zip(row.chunks_exact(factor)) {
                let mut s = 0.0;
                for &v in block {
                    s += v;
                }
                *o += s;
            }
        }
        for o in out_row.iter_mut() {
            *o *= scale;
        }
    }
}

fn box_output_size(width: usize, height: usize, factor: usize) -> Result<(usize, usize)> {
    if factor == 0 {
        return Err(Error::invalid("factor", "must be at least 1"));
    }
    if factor > width || factor > height {
        return Err(Error::invalid(
            "factor",
            format!("{factor} is larger than the {width} x {height} image"),
        ));
    }
    Ok((width / factor, height / factor))
}

/// [`Image::pyr_down_into`] as a `pulp` operation.
struct PyrDownOp<'a> {
    img: &'a GrayImage,
    out: &'a mut GrayImage,
    scratch: &'a mut [f32],
}

impl pulp::WithSimd for PyrDownOp<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.img.pyr_down_body(self.out, self.scratch);
    }
}

impl Image<[u8; 3]> {
    /// Area (box) downsampling by an integer `factor`, per channel, rounded to the nearest
    /// byte. Same size and coordinate relation as [`Image::<f32>::downsample_box`]:
    /// `x0 = factor * x1 + (factor - 1) / 2`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] if `factor` is 0 or larger than the width or height.
    pub fn downsample_box(&self, factor: usize) -> Result<RgbImage> {
        let (w1, h1) = box_output_size(self.width, self.height, factor)?;
        let mut out = Image {
            width: w1,
            height: h1,
            data: vec![[0; 3]; w1 * h1],
        };
        self.downsample_box_into(factor, &mut out)?;
        Ok(out)
    }

    /// [`downsample_box`](Self::downsample_box) into `out` (resized if needed). Allocates
    /// nothing when `out` already has the output size.
    ///
    /// # Errors
    /// As [`downsample_box`](Self::downsample_box); `out` is untouched on error.
    pub fn downsample_box_into(&self, factor: usize, out: &mut RgbImage) -> Result<()> {
        let (w1, h1) = box_output_size(self.width, self.height, factor)?;
        out.ensure_shape(w1, h1);
        match factor {
            2 => box_rgb_rows::<2>(self, &mut out.data, w1),
            3 => box_rgb_rows::<3>(self, &mut out.data, w1),
            4 => box_rgb_rows::<4>(self, &mut out.data, w1),
            8 => box_rgb_rows::<8>(self, &mut out.data, w1),
            _ => box_rgb_rows_dyn(self, &mut out.data, w1, factor),
        }
        Ok(())
    }
}

/// Block sums of `F x F` RGB blocks in `u32` (at most 64 * 255 for F <= 8).
fn box_rgb_rows<const F: usize>(src: &RgbImage, out: &mut [[u8; 3]], w1: usize) {
    let n = (F * F) as u32;
    for (yo, out_row) in out.chunks_exact_mut(w1).enumerate() {
        for (xo, o) in out_row.iter_mut().enumerate() {
            let mut sum = [0u32; 3];
            for dy in 0..F {
                let row = src.row_in(yo * F + dy);
                for p in row[xo * F..].iter().take(F) {
                    sum[0] += u32::from(p[0]);
                    sum[1] += u32::from(p[1]);
                    sum[2] += u32::from(p[2]);
                }
            }
            // Round half up; a mean of bytes is at most 255, so the cast is exact.
            *o = sum.map(|s| ((s + n / 2) / n).min(255) as u8);
        }
    }
}

/// Block sums in `u64` for any factor (no overflow for any image that fits in memory).
fn box_rgb_rows_dyn(src: &RgbImage, out: &mut [[u8; 3]], w1: usize, factor: usize) {
    let n = (factor * factor) as u64;
    for (yo, out_row) in out.chunks_exact_mut(w1).enumerate() {
        for (xo, o) in out_row.iter_mut().enumerate() {
            let mut sum = [0u64; 3];
            for dy in 0..factor {
                let row = src.row_in(yo * factor + dy);
                for p in &row[xo * factor..(xo + 1) * factor] {
                    for c in 0..3 {
                        sum[c] += u64::from(p[c]);
                    }
                }
            }
            *o = sum.map(|s| ((s + n / 2) / n).min(255) as u8);
        }
    }
}
