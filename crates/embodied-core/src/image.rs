//! Images for computation: [`Image<T>`], PNG I/O, bilinear sampling, gradients, Gaussian
//! pyramids and box downsampling.
//!
//! # Conventions
//!
//! - Storage is row-major: pixel `(x, y)` (column `x`, row `y`) is at index `y * width + x`.
//! - **Pixel centres lie on integer coordinates** (OpenCV's convention): the centre of the
//!   top-left pixel is `(0.0, 0.0)` and of the bottom-right one `(width - 1, height - 1)`.
//!   Sub-pixel positions between centres are interpolated; positions outside
//!   `[0, width - 1] x [0, height - 1]` are reported as invalid, never extrapolated.
//! - [`GrayImage`] holds `f32` intensities in `[0, 1]` (the compute type; DESIGN.md: f32 for
//!   pixels), [`RgbImage`] holds 8-bit colour as loaded from and saved to files.
//! - Every image has at least one row and one column; constructors check it.
//! - Functions ending in `_into` write into caller-provided images and allocate nothing
//!   once the outputs have the right size (an output of another size is resized first,
//!   which allocates only when it must grow).
//!
//! The `image` crate is used for file I/O only (DESIGN.md); all computation is here.

use std::ops::{Index, IndexMut};
use std::path::Path;

use crate::{Error, Result};

/// A `width x height` raster of pixels of type `T`, stored row-major.
///
/// Invariant: `width >= 1`, `height >= 1` and `data.len() == width * height`.
#[derive(Clone, Debug, PartialEq)]
pub struct Image<T> {
    width: usize,
    height: usize,
    data: Vec<T>,
}

/// A grey-level image with `f32` intensities in `[0, 1]` (0 black, 1 white).
pub type GrayImage = Image<f32>;

/// An 8-bit RGB image, channels in the order `[r, g, b]`.
pub type RgbImage = Image<[u8; 3]>;

/// Checks `width, height >= 1` and returns `width * height` without overflow.
fn checked_len(width: usize, height: usize) -> Result<usize> {
    if width == 0 || height == 0 {
        return Err(Error::invalid(
            "width/height",
            format!("an image needs at least one row and one column, got {width} x {height}"),
        ));
    }
    width.checked_mul(height).ok_or_else(|| {
        Error::invalid(
            "width/height",
            format!("{width} x {height} pixels overflow usize"),
        )
    })
}

impl<T: Copy> Image<T> {
    /// A `width x height` image with every pixel set to `fill`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] if `width` or `height` is zero or their product overflows.
    pub fn new(width: usize, height: usize, fill: T) -> Result<Self> {
        let len = checked_len(width, height)?;
        Ok(Self {
            width,
            height,
            data: vec![fill; len],
        })
    }

    /// A `width x height` image whose pixel `(x, y)` is `f(x, y)`, filled row by row.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] if `width` or `height` is zero or their product overflows.
    pub fn from_fn(
        width: usize,
        height: usize,
        mut f: impl FnMut(usize, usize) -> T,
    ) -> Result<Self> {
        let len = checked_len(width, height)?;
        let mut data = Vec::with_capacity(len);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// The pixel at column `x`, row `y`, or `None` outside the image.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> Option<T> {
        if x < self.width && y < self.height {
            self.data.get(y * self.width + x).copied()
        } else {
            None
        }
    }

    /// A new image with `f` applied to every pixel.
    pub fn map<U>(&self, f: impl FnMut(T) -> U) -> Image<U> {
        Image {
            width: self.width,
            height: self.height,
            data: self.data.iter().copied().map(f).collect(),
        }
    }

    /// Sets every pixel to `value`.
    pub fn fill(&mut self, value: T) {
        self.data.fill(value);
    }
}

impl<T> Image<T> {
    /// Wraps row-major `data` of `width * height` pixels.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] if `width` or `height` is zero (or their product
    /// overflows); [`Error::DimensionMismatch`] if `data.len() != width * height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<T>) -> Result<Self> {
        let len = checked_len(width, height)?;
        if data.len() != len {
            return Err(Error::DimensionMismatch {
                what: "image data length (width * height)",
                expected: len,
                got: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Number of columns (pixels per row), at least 1.
    #[inline]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Number of rows, at least 1.
    #[inline]
    pub fn height(&self) -> usize {
        self.height
    }

    /// `(width, height)`.
    #[inline]
    pub fn dimensions(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Number of pixels, `width * height`.
    #[inline]
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// Always `false`: an image has at least one pixel. Present for API symmetry with
    /// [`Image::len`].
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// All pixels, row-major.
    #[inline]
    pub fn as_slice(&self) -> &[T] {
        &self.data
    }

    /// All pixels, row-major, mutable.
    #[inline]
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// The pixel buffer, row-major.
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }

    /// Row `y` (`width` pixels), or `None` if `y >= height`.
    #[inline]
    pub fn row(&self, y: usize) -> Option<&[T]> {
        if y < self.height {
            self.data.get(y * self.width..(y + 1) * self.width)
        } else {
            None
        }
    }

    /// Row `y` mutable, or `None` if `y >= height`.
    #[inline]
    pub fn row_mut(&mut self, y: usize) -> Option<&mut [T]> {
        if y < self.height {
            self.data.get_mut(y * self.width..(y + 1) * self.width)
        } else {
            None
        }
    }

    /// The rows from top to bottom, each `width` pixels long.
    pub fn rows(&self) -> std::slice::ChunksExact<'_, T> {
        self.data.chunks_exact(self.width)
    }

    /// The rows from top to bottom, mutable.
    pub fn rows_mut(&mut self) -> std::slice::ChunksExactMut<'_, T> {
        self.data.chunks_exact_mut(self.width)
    }

    /// Row `y`, for internal use with `y < height` guaranteed by the caller's loop.
    #[inline]
    fn row_in(&self, y: usize) -> &[T] {
        let w = self.width;
        &self.data[y * w..(y + 1) * w]
    }
}

impl<T: Copy + Default> Image<T> {
    /// Makes this an output buffer of `width x height` (both >= 1, from an existing image),
    /// keeping the allocation when it is large enough. Contents are unspecified afterwards.
    fn ensure_shape(&mut self, width: usize, height: usize) {
        if self.width != width || self.height != height {
            self.width = width;
            self.height = height;
            self.data.resize(width * height, T::default());
        }
    }
}

/// `img[(x, y)]`: the pixel at column `x`, row `y`.
///
/// # Panics
/// If `x >= width` or `y >= height`, like slice indexing. Use [`Image::get`] for a checked
/// access.
impl<T> Index<(usize, usize)> for Image<T> {
    type Output = T;

    #[inline]
    fn index(&self, (x, y): (usize, usize)) -> &T {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside {} x {} image",
            self.width,
            self.height
        );
        &self.data[y * self.width + x]
    }
}

/// `img[(x, y)] = v`: the pixel at column `x`, row `y`.
///
/// # Panics
/// If `x >= width` or `y >= height`, like slice indexing.
impl<T> IndexMut<(usize, usize)> for Image<T> {
    #[inline]
    fn index_mut(&mut self, (x, y): (usize, usize)) -> &mut T {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside {} x {} image",
            self.width,
            self.height
        );
        &mut self.data[y * self.width + x]
    }
}

// ---------------------------------------------------------------------------------------
// Bilinear sampling
// ---------------------------------------------------------------------------------------

/// The four taps of a bilinear interpolation: top-left index, offsets to the right and
/// down neighbours (0 on a 1-pixel-wide/high image), and the fractional parts.
#[derive(Clone, Copy)]
struct Taps {
    i00: usize,
    dx: usize,
    dy: usize,
    fx: f32,
    fy: f32,
}

#[inline]
fn bilinear_taps(width: usize, height: usize, x: f32, y: f32) -> Option<Taps> {
    let x_max = (width - 1) as f32;
    let y_max = (height - 1) as f32;
    // Written so that NaN fails the test.
    if !(x >= 0.0 && x <= x_max && y >= 0.0 && y <= y_max) {
        return None;
    }
    // On the last column/row use the cell to its left/above with fraction 1, so that the
    // border itself is valid without reading outside the image.
    let x0 = (x as usize).min(width.saturating_sub(2));
    let y0 = (y as usize).min(height.saturating_sub(2));
    Some(Taps {
        i00: y0 * width + x0,
        dx: usize::from(width > 1),
        dy: if height > 1 { width } else { 0 },
        fx: x - x0 as f32,
        fy: y - y0 as f32,
    })
}

#[inline]
fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + t * (b - a)
}

impl Image<f32> {
    /// Bilinear interpolation at the sub-pixel position `(x, y)` (pixel centres on integer
    /// coordinates).
    ///
    /// Returns `None` unless `0 <= x <= width - 1` and `0 <= y <= height - 1` (the border
    /// itself is valid; NaN is invalid). Exact (up to f32 rounding) on intensities of the
    /// form `a x + b y + c`. Allocates nothing.
    #[inline]
    pub fn sample_bilinear(&self, x: f32, y: f32) -> Option<f32> {
        let t = bilinear_taps(self.width, self.height, x, y)?;
        let d = &self.data;
        let top = lerp(d[t.i00], d[t.i00 + t.dx], t.fx);
        let bottom = lerp(d[t.i00 + t.dy], d[t.i00 + t.dy + t.dx], t.fx);
        Some(lerp(top, bottom, t.fy))
    }

    /// [`sample_bilinear`](Self::sample_bilinear) as `(value, valid)` for branch-light
    /// inner loops (e.g. a Lucas–Kanade residual with a validity mask): `(v, true)` inside
    /// the image, `(0.0, false)` outside.
    #[inline]
    pub fn sample_bilinear_masked(&self, x: f32, y: f32) -> (f32, bool) {
        match self.sample_bilinear(x, y) {
            Some(v) => (v, true),
            None => (0.0, false),
        }
    }

    /// Sobel gradients `(gx, gy)` in intensity per pixel, border replicated.
    ///
    /// The 3x3 Sobel kernels are scaled by 1/8, so on a linear ramp `a x + b y + c` the
    /// result is exactly `(a, b)` away from the border (within one pixel of the border the
    /// replicated edge bends the ramp and the estimate is smaller).
    pub fn sobel(&self) -> (GrayImage, GrayImage) {
        let mut gx = self.same_shape_zeros();
        let mut gy = self.same_shape_zeros();
        self.sobel_into(&mut gx, &mut gy);
        (gx, gy)
    }

    /// [`sobel`](Self::sobel) into caller-provided `gx`, `gy` (resized to this image's size
    /// if they differ). Allocates nothing when the sizes already match.
    pub fn sobel_into(&self, gx: &mut GrayImage, gy: &mut GrayImage) {
        let (w, h) = (self.width, self.height);
        gx.ensure_shape(w, h);
        gy.ensure_shape(w, h);
        for y in 0..h {
            let rm = self.row_in(y.saturating_sub(1));
            let r0 = self.row_in(y);
            let rp = self.row_in((y + 1).min(h - 1));
            let gxr = &mut gx.data[y * w..(y + 1) * w];
            let gyr = &mut gy.data[y * w..(y + 1) * w];
            for x in 0..w {
                let xm = x.saturating_sub(1);
                let xp = (x + 1).min(w - 1);
                let dxm = rm[xp] - rm[xm];
                let dx0 = r0[xp] - r0[xm];
                let dxp = rp[xp] - rp[xm];
                gxr[x] = (dxm + 2.0 * dx0 + dxp) * 0.125;
                let sp = rp[xm] + 2.0 * rp[x] + rp[xp];
                let sm = rm[xm] + 2.0 * rm[x] + rm[xp];
                gyr[x] = (sp - sm) * 0.125;
            }
        }
    }

    /// Central-difference gradients `(gx, gy)` in intensity per pixel:
    /// `gx(x, y) = (I(x+1, y) - I(x-1, y)) / 2`, border replicated (so on the first column
    /// `gx = (I(1, y) - I(0, y)) / 2`, and 0 on a one-column image). Exact on linear ramps
    /// away from the border; error `O(h^2)` (`f''' / 6`) on smooth images.
    pub fn central_differences(&self) -> (GrayImage, GrayImage) {
        let mut gx = self.same_shape_zeros();
        let mut gy = self.same_shape_zeros();
        self.central_differences_into(&mut gx, &mut gy);
        (gx, gy)
    }

    /// [`central_differences`](Self::central_differences) into caller-provided `gx`, `gy`
    /// (resized if they differ). Allocates nothing when the sizes already match.
    pub fn central_differences_into(&self, gx: &mut GrayImage, gy: &mut GrayImage) {
        let (w, h) = (self.width, self.height);
        gx.ensure_shape(w, h);
        gy.ensure_shape(w, h);
        for y in 0..h {
            let rm = self.row_in(y.saturating_sub(1));
            let r0 = self.row_in(y);
            let rp = self.row_in((y + 1).min(h - 1));
            let gxr = &mut gx.data[y * w..(y + 1) * w];
            let gyr = &mut gy.data[y * w..(y + 1) * w];
            for x in 0..w {
                let xm = x.saturating_sub(1);
                let xp = (x + 1).min(w - 1);
                gxr[x] = 0.5 * (r0[xp] - r0[xm]);
                gyr[x] = 0.5 * (rp[x] - rm[x]);
            }
        }
    }

    fn same_shape_zeros(&self) -> GrayImage {
        Image {
            width: self.width,
            height: self.height,
            data: vec![0.0; self.data.len()],
        }
    }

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

/// Rec. 601 luma of 8-bit RGB, scaled to `[0, 1]`.
#[inline]
fn luma601(r: f32, g: f32, b: f32) -> f32 {
    0.299 * r + 0.587 * g + 0.114 * b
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

/// The loop of [`Image::to_gray_into`] as a `pulp` operation.
struct GrayOp<'a> {
    src: &'a [[u8; 3]],
    out: &'a mut [f32],
}

impl pulp::WithSimd for GrayOp<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        for (o, &[r, g, b]) in self.out.iter_mut().zip(self.src) {
            *o = (luma601(f32::from(r), f32::from(g), f32::from(b)) * (1.0 / 255.0)).min(1.0);
        }
    }
}

impl Image<[u8; 3]> {
    /// Grey levels in `[0, 1]` with the Rec. 601 weights
    /// `Y = (0.299 R + 0.587 G + 0.114 B) / 255`.
    pub fn to_gray(&self) -> GrayImage {
        self.map(|[r, g, b]| {
            (luma601(f32::from(r), f32::from(g), f32::from(b)) * (1.0 / 255.0)).min(1.0)
        })
    }

    /// [`to_gray`](Self::to_gray) into `out` (resized if needed). Allocates nothing when
    /// the sizes match.
    ///
    /// The loop runs inside a `pulp` dispatch: compiled for AVX2 when the CPU has it
    /// (safe code, runtime detection), which vectorizes the 3-byte deinterleave; the
    /// arithmetic, and so every value, is the same on every instruction set.
    pub fn to_gray_into(&self, out: &mut GrayImage) {
        out.ensure_shape(self.width, self.height);
        pulp::Arch::new().dispatch(GrayOp {
            src: &self.data,
            out: &mut out.data,
        });
    }

    /// Bilinear interpolation of each channel at `(x, y)`, as `[r, g, b]` in the 0–255
    /// scale of the stored bytes (not rounded). Same domain as
    /// [`Image::<f32>::sample_bilinear`]: `None` outside `[0, width-1] x [0, height-1]`.
    #[inline]
    pub fn sample_bilinear(&self, x: f32, y: f32) -> Option<[f32; 3]> {
        let t = bilinear_taps(self.width, self.height, x, y)?;
        let d = &self.data;
        let (p00, p10) = (d[t.i00], d[t.i00 + t.dx]);
        let (p01, p11) = (d[t.i00 + t.dy], d[t.i00 + t.dy + t.dx]);
        let mut out = [0.0f32; 3];
        for (c, o) in out.iter_mut().enumerate() {
            let top = lerp(f32::from(p00[c]), f32::from(p10[c]), t.fx);
            let bottom = lerp(f32::from(p01[c]), f32::from(p11[c]), t.fx);
            *o = lerp(top, bottom, t.fy);
        }
        Some(out)
    }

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

// ---------------------------------------------------------------------------------------
// Gaussian pyramid
// ---------------------------------------------------------------------------------------

/// A Gaussian pyramid: level 0 is a copy of the input, level `l + 1` is
/// [`pyr_down`](Image::<f32>::pyr_down) of level `l`, so a level-`l` pixel coordinate
/// relates to level 0 by `x0 = 2^l x_l`, `y0 = 2^l y_l`.
///
/// [`rebuild`](Self::rebuild) refills the same buffers for a new frame of the same size
/// without allocating. Levels below 1 x 1 are not possible: a 1 x 1 level stays 1 x 1.
#[derive(Clone, Debug)]
pub struct GaussianPyramid {
    levels: Vec<GrayImage>,
    scratch: Vec<f32>,
}

impl GaussianPyramid {
    /// Builds `levels` levels (including level 0, the input itself).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] if `levels` is 0.
    pub fn new(img: &GrayImage, levels: usize) -> Result<Self> {
        if levels == 0 {
            return Err(Error::invalid(
                "levels",
                "a pyramid needs at least one level (level 0 is the input)",
            ));
        }
        let mut scratch = vec![0.0; img.width];
        let mut all = Vec::with_capacity(levels);
        all.push(img.clone());
        for l in 1..levels {
            let prev = &all[l - 1];
            let (w2, h2) = (prev.width.div_ceil(2), prev.height.div_ceil(2));
            let mut next = Image {
                width: w2,
                height: h2,
                data: vec![0.0; w2 * h2],
            };
            prev.pyr_down_into(&mut next, &mut scratch);
            all.push(next);
        }
        Ok(Self {
            levels: all,
            scratch,
        })
    }

    /// Rebuilds every level from `img`, reusing the buffers. Allocates nothing when `img`
    /// has the size of the image the pyramid was last built from.
    pub fn rebuild(&mut self, img: &GrayImage) {
        let Some((first, rest)) = self.levels.split_first_mut() else {
            return;
        };
        first.ensure_shape(img.width, img.height);
        first.data.copy_from_slice(&img.data);
        let mut prev: &GrayImage = first;
        for level in rest {
            prev.pyr_down_into(level, &mut self.scratch);
            prev = level;
        }
    }

    /// Number of levels, including level 0.
    pub fn num_levels(&self) -> usize {
        self.levels.len()
    }

    /// Level `l` (0 is the full-resolution input), or `None` if `l >= num_levels()`.
    pub fn level(&self, l: usize) -> Option<&GrayImage> {
        self.levels.get(l)
    }

    /// All levels, finest (level 0) first.
    pub fn levels(&self) -> &[GrayImage] {
        &self.levels
    }
}

// ---------------------------------------------------------------------------------------
// File I/O
// ---------------------------------------------------------------------------------------

fn io_err(path: &Path, source: ::image::ImageError) -> Error {
    Error::ImageIo {
        path: path.to_path_buf(),
        source,
    }
}

fn open_dynamic(path: &Path) -> Result<::image::DynamicImage> {
    let reader = ::image::ImageReader::open(path)
        .map_err(|e| io_err(path, ::image::ImageError::IoError(e)))?
        .with_guessed_format()
        .map_err(|e| io_err(path, ::image::ImageError::IoError(e)))?;
    reader.decode().map_err(|e| io_err(path, e))
}

fn dims_u32(path: &Path, width: usize, height: usize) -> Result<(u32, u32)> {
    match (u32::try_from(width), u32::try_from(height)) {
        (Ok(w), Ok(h)) => Ok((w, h)),
        _ => Err(io_err(
            path,
            ::image::ImageError::Parameter(::image::error::ParameterError::from_kind(
                ::image::error::ParameterErrorKind::DimensionMismatch,
            )),
        )),
    }
}

fn from_decoded<T>(path: &Path, width: u32, height: u32, data: Vec<T>) -> Result<Image<T>> {
    Image::from_vec(width as usize, height as usize, data).map_err(|_| {
        io_err(
            path,
            ::image::ImageError::Parameter(::image::error::ParameterError::from_kind(
                ::image::error::ParameterErrorKind::DimensionMismatch,
            )),
        )
    })
}

/// Loads an image file (format from its content; PNG is the one format compiled in) as
/// grey levels in `[0, 1]`.
///
/// Grey files load directly at full precision (a 16-bit PNG keeps all 16 bits, as
/// `v / 65535`); colour files are converted with the Rec. 601 weights of
/// [`Image::<[u8; 3]>::to_gray`] (at the file's precision). Alpha is ignored.
///
/// # Errors
/// [`Error::ImageIo`] with the path if the file cannot be opened or decoded.
pub fn load_gray(path: impl AsRef<Path>) -> Result<GrayImage> {
    let path = path.as_ref();
    let dynimg = open_dynamic(path)?;
    let (w, h) = (dynimg.width(), dynimg.height());
    let data = if dynimg.color().has_color() {
        dynimg
            .to_rgb32f()
            .into_raw()
            .chunks_exact(3)
            .map(|p| luma601(p[0], p[1], p[2]).clamp(0.0, 1.0))
            .collect()
    } else {
        dynimg.to_luma32f().into_raw()
    };
    from_decoded(path, w, h, data)
}

/// Saves grey levels as an 8-bit grey file (format from the extension; `.png`), each
/// value clamped to `[0, 1]` and rounded to `round(255 v)`. NaN is written as 0.
///
/// # Errors
/// [`Error::ImageIo`] with the path if the file cannot be encoded or written.
pub fn save_gray(path: impl AsRef<Path>, img: &GrayImage) -> Result<()> {
    let path = path.as_ref();
    let (w, h) = dims_u32(path, img.width, img.height)?;
    // `as u8` saturates and maps NaN to 0.
    let bytes: Vec<u8> = img
        .data
        .iter()
        .map(|&v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect();
    ::image::save_buffer(path, &bytes, w, h, ::image::ExtendedColorType::L8)
        .map_err(|e| io_err(path, e))
}

/// Loads an image file (format from its content) as 8-bit RGB. Grey files are expanded to
/// three equal channels, 16-bit files are reduced to 8 bits, alpha is ignored.
///
/// # Errors
/// [`Error::ImageIo`] with the path if the file cannot be opened or decoded.
pub fn load_rgb(path: impl AsRef<Path>) -> Result<RgbImage> {
    let path = path.as_ref();
    let dynimg = open_dynamic(path)?;
    let (w, h) = (dynimg.width(), dynimg.height());
    let data = dynimg
        .to_rgb8()
        .into_raw()
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    from_decoded(path, w, h, data)
}

/// Saves an 8-bit RGB file (format from the extension; `.png`).
///
/// # Errors
/// [`Error::ImageIo`] with the path if the file cannot be encoded or written.
pub fn save_rgb(path: impl AsRef<Path>, img: &RgbImage) -> Result<()> {
    let path = path.as_ref();
    let (w, h) = dims_u32(path, img.width, img.height)?;
    ::image::save_buffer(
        path,
        img.data.as_flattened(),
        w,
        h,
        ::image::ExtendedColorType::Rgb8,
    )
    .map_err(|e| io_err(path, e))
}
