//! Rendering a frame through a rotation (5.13): `I^stab_{j,i}(p_j) = I_i(R^stab_{i,j} p_j)`.
//!
//! The output view and the source frames' (virtual) cameras are pinhole cameras, so the
//! map from an output pixel to a source pixel is the homography
//! `p_src ~ K_src R_src_from_out K_out^-1 p_out` (5.3, 5.4) and a frame is warped by one
//! 3x3 matrix, [`PixelMap`]. A distorted source frame is sampled once: the homography
//! gives its pinhole virtual camera's pixel, whose ray the lens projects to the distorted
//! pixel ([`crate::lens::SourceLens`], [`distorted_source_position`]).
//!
//! Sampling is bilinear with pixel centres on integer coordinates (`embodied_core::image`
//! convention); a source position outside `[0, w - 1] x [0, h - 1]` does not cover the
//! output pixel. Warped samples are rounded to bytes, so that sums of warped frames are
//! exact integers and the recursive average (5.15) equals the direct one (5.14) bit for
//! bit.

use embodied_core::camera::{Pinhole, UndistortMap};
use embodied_core::image::{Image, RgbImage};
use nalgebra::{Matrix3, Rotation3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::kernel::{self, pack_px};
use crate::lens::SourceLens;
use crate::{Error, Result};

/// Output images with at least this many pixels are rendered with rows in parallel (on
/// the current rayon pool) when parallelism is requested.
pub const PARALLEL_MIN_PIXELS: usize = 65_536;

/// `K_src R_src_from_out K_out^-1`: the homography from output pixels to source pixels for
/// a pure rotation between two pinhole cameras.
pub fn source_from_output_matrix(
    source: &Pinhole,
    source_from_output: &Rotation3<f64>,
    output: &Pinhole,
) -> Matrix3<f64> {
    source.k_matrix() * source_from_output.matrix() * output.k_inv_matrix()
}

/// A homography from output pixels to source pixels, in `f32` for the pixel loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelMap {
    pub(crate) m: [f32; 9],
}

impl PixelMap {
    /// The map of the matrix `m` (row-major `p_src ~ m p_out`).
    pub fn new(m: &Matrix3<f64>) -> Self {
        let mut a = [0.0f32; 9];
        for r in 0..3 {
            for c in 0..3 {
                a[3 * r + c] = m[(r, c)] as f32;
            }
        }
        Self { m: a }
    }

    /// The identity map.
    pub fn identity() -> Self {
        Self::new(&Matrix3::identity())
    }

    /// The source position of output pixel `(x, y)` (NaN behind the camera), in the same
    /// floating-point operation order as the warping loops.
    #[inline(always)]
    pub fn apply(&self, x: f32, y: f32) -> (f32, f32) {
        let m = &self.m;
        let hz = m[6] * x + (m[7] * y + m[8]);
        if hz <= 0.0 {
            return (f32::NAN, f32::NAN);
        }
        let iz = 1.0 / hz;
        (
            (m[0] * x + (m[1] * y + m[2])) * iz,
            (m[3] * x + (m[4] * y + m[5])) * iz,
        )
    }
}

/// Lane layout of a packed pixel: red in bits 0–15, green in 16–31, blue in 32–47, each
/// lane holding one byte value (so products with 8-bit weights never carry into the next
/// lane).
const LANE_MASK: u64 = 0x0000_00FF_00FF_00FF;
const LANE_HALF: u64 = 0x0000_0080_0080_0080;

/// Packs an RGB pixel into 16-bit lanes.
#[inline(always)]
pub fn pack(p: [u8; 3]) -> u64 {
    u64::from(p[0]) | (u64::from(p[1]) << 16) | (u64::from(p[2]) << 32)
}

/// Unpacks lanes (each `<= 255`) into an RGB pixel.
#[inline(always)]
pub fn unpack(l: u64) -> [u8; 3] {
    [
        (l & 0xFF) as u8,
        ((l >> 16) & 0xFF) as u8,
        ((l >> 32) & 0xFF) as u8,
    ]
}

/// A frame that can be sampled by the warps: an [`RgbImage`] or a [`PackedFrame`] (the
/// same values, faster).
pub trait WarpSource: Sync {
    /// `(width, height)`.
    fn size(&self) -> (usize, usize);
    /// The pixel at row-major index `i` (`i < width * height`) packed as
    /// `R | G << 8 | B << 16 | 1 << 24`.
    fn px(&self, i: usize) -> u32;
    /// For each `k < idx.len()`, the four bilinear taps of `i = idx[k]`:
    /// `taps[0][k] = px(i)`, `taps[1][k] = px(i + 1)`, `taps[2][k] = px(i + w)`,
    /// `taps[3][k] = px(i + w + 1)`; every `i` is at most
    /// `(height - 2) * width + width - 2` (all taps in the image).
    #[inline(always)]
    fn gather(&self, idx: &[u32], taps: &mut [[u32; kernel::CHUNK]; 4]) {
        let w = self.size().0;
        let [a, b, c, d] = taps;
        for (k, &i) in idx.iter().enumerate().take(kernel::CHUNK) {
            let i = i as usize;
            (a[k], b[k]) = (self.px(i), self.px(i + 1));
            (c[k], d[k]) = (self.px(i + w), self.px(i + w + 1));
        }
    }
    /// Hints the cache to fetch pixel `i` (clamped to the image); a no-op by default.
    #[inline(always)]
    fn prefetch(&self, _i: usize) {}
    /// The row-major packed pixels (`width * height` of [`WarpSource::px`]) when the
    /// source stores them so; the kernel then gathers taps with vector permutes.
    #[inline(always)]
    fn packed_rows(&self) -> Option<&[u32]> {
        None
    }
}

impl WarpSource for RgbImage {
    fn size(&self) -> (usize, usize) {
        self.dimensions()
    }
    #[inline(always)]
    fn px(&self, i: usize) -> u32 {
        pack_px(self.as_slice()[i])
    }
}

impl<T: WarpSource + ?Sized> WarpSource for &T {
    fn size(&self) -> (usize, usize) {
        (**self).size()
    }
    #[inline(always)]
    fn px(&self, i: usize) -> u32 {
        (**self).px(i)
    }
    #[inline(always)]
    fn gather(&self, idx: &[u32], taps: &mut [[u32; kernel::CHUNK]; 4]) {
        (**self).gather(idx, taps);
    }
    #[inline(always)]
    fn prefetch(&self, i: usize) {
        (**self).prefetch(i);
    }
    #[inline(always)]
    fn packed_rows(&self) -> Option<&[u32]> {
        (**self).packed_rows()
    }
}

/// The packed pixel `i` of `src` in the 16-bit lanes of [`pack`].
#[inline(always)]
fn tap<S: WarpSource + ?Sized>(src: &S, i: usize) -> u64 {
    let [r, g, b, _] = src.px(i).to_le_bytes();
    pack([r, g, b])
}

/// An RGB frame with each pixel packed into a `u32` (`R | G << 8 | B << 16 | 1 << 24`),
/// the layout of the SWAR warp kernel: bilinear interpolation of the three channels is
/// 12 `u32` multiplies, and the constant fourth byte counts the covering frames.
#[derive(Clone, Debug, PartialEq)]
pub struct PackedFrame {
    width: usize,
    height: usize,
    data: Vec<u32>,
}

impl PackedFrame {
    /// The packed copy of `img`.
    pub fn from_rgb(img: &RgbImage) -> Self {
        Self {
            width: img.width(),
            height: img.height(),
            data: img.as_slice().iter().map(|&p| pack_px(p)).collect(),
        }
    }

    /// Repacks `img` into this frame (reallocating only when the size grows); rows in
    /// parallel on the current rayon pool for images of at least [`PARALLEL_MIN_PIXELS`]
    /// pixels when `parallel`.
    pub fn pack_from(&mut self, img: &RgbImage, parallel: Parallelism) {
        let (w, h) = img.dimensions();
        if self.data.len() != w * h {
            self.data.clear();
            self.data.resize(w * h, 0);
        }
        self.width = w;
        self.height = h;
        let rows = 64 * w.max(1);
        let pack_rows = |(o, i): (&mut [u32], &[[u8; 3]])| {
            for (o, &p) in o.iter_mut().zip(i) {
                *o = pack_px(p);
            }
        };
        if use_parallel(parallel, w * h) {
            self.data
                .par_chunks_mut(rows)
                .zip(img.as_slice().par_chunks(rows))
                .for_each(pack_rows);
        } else {
            self.data
                .chunks_mut(rows)
                .zip(img.as_slice().chunks(rows))
                .for_each(pack_rows);
        }
    }

    /// `(width, height)`.
    pub fn dimensions(&self) -> (usize, usize) {
        (self.width, self.height)
    }
}

impl WarpSource for PackedFrame {
    fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }
    #[inline(always)]
    fn px(&self, i: usize) -> u32 {
        self.data[i]
    }
    #[inline(always)]
    fn gather(&self, idx: &[u32], taps: &mut [[u32; kernel::CHUNK]; 4]) {
        // Indices are clamped to the last valid top-left tap: every load is in bounds.
        let d = &self.data[..(self.width * self.height).min(self.data.len())];
        let [a, b, c, e] = taps;
        embodied_core::gather::bilinear_taps_scalar(d, self.width, idx, [a, b, c, e]);
    }
    #[inline(always)]
    fn prefetch(&self, i: usize) {
        #[cfg(target_arch = "x86_64")]
        if let Some(p) = self.data.get(i.min(self.data.len().saturating_sub(1))) {
            safe_arch::prefetch_t0(p);
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = i;
    }
    #[inline(always)]
    fn packed_rows(&self) -> Option<&[u32]> {
        self.data.get(..self.width * self.height)
    }
}

/// Bilinear sample of the three channels at `(u, v)` in packed lanes, each rounded to a
/// byte (weights quantized to 1/256, rounding after each direction); `None` outside
/// `[0, w - 1] x [0, h - 1]` (and for NaN).
#[inline(always)]
pub fn sample_packed<S: WarpSource + ?Sized>(src: &S, u: f32, v: f32) -> Option<u64> {
    let (w, h) = src.size();
    if !(u >= 0.0 && v >= 0.0 && u <= (w - 1) as f32 && v <= (h - 1) as f32) {
        return None;
    }
    // u, v are in range: i32 conversions are exact (and cheaper than to u64).
    let x0 = (u as i32 as usize).min(w.saturating_sub(2));
    let y0 = (v as i32 as usize).min(h.saturating_sub(2));
    let fx = ((u - x0 as f32) * 256.0 + 0.5) as i32 as u64;
    let fy = ((v - y0 as f32) * 256.0 + 0.5) as i32 as u64;
    let dx = usize::from(w > 1);
    let dy = if h > 1 { w } else { 0 };
    let i = y0 * w + x0;
    let (p00, p10, p01, p11) = (
        tap(src, i),
        tap(src, i + dx),
        tap(src, i + dy),
        tap(src, i + dy + dx),
    );
    let top = ((p00 * (256 - fx) + p10 * fx + LANE_HALF) >> 8) & LANE_MASK;
    let bottom = ((p01 * (256 - fx) + p11 * fx + LANE_HALF) >> 8) & LANE_MASK;
    Some(((top * (256 - fy) + bottom * fy + LANE_HALF) >> 8) & LANE_MASK)
}

/// [`sample_packed`] as an RGB pixel.
#[inline(always)]
pub fn sample_rgb_u8<S: WarpSource + ?Sized>(src: &S, u: f32, v: f32) -> Option<[u8; 3]> {
    sample_packed(src, u, v).map(unpack)
}

/// Replaces `img` by a `width x height` image when its size differs (contents unspecified).
pub(crate) fn ensure_size<T: Copy>(img: &mut Image<T>, width: usize, height: usize, fill: T) {
    if img.dimensions() != (width, height) {
        if let Ok(new) = Image::new(width, height, fill) {
            *img = new;
        }
    }
}

/// Whether to use rayon for an output of `pixels` pixels.
/// Whether a renderer may split its rows over the current rayon pool.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(from = "bool", into = "bool")]
pub enum Parallelism {
    /// Rows in parallel for outputs of at least [`PARALLEL_MIN_PIXELS`] pixels (smaller
    /// ones gain nothing from the threads' start-up).
    #[default]
    Rows,
    /// On the calling thread only (for timing one core, or inside an outer parallel loop).
    Serial,
}

/// Results files write [`Parallelism`] as the flag it replaced: `true` for `Rows`.
impl From<Parallelism> for bool {
    fn from(p: Parallelism) -> bool {
        p == Parallelism::Rows
    }
}

impl From<bool> for Parallelism {
    fn from(parallel: bool) -> Self {
        if parallel {
            Parallelism::Rows
        } else {
            Parallelism::Serial
        }
    }
}

pub(crate) fn use_parallel(parallel: Parallelism, pixels: usize) -> bool {
    parallel == Parallelism::Rows
        && pixels >= PARALLEL_MIN_PIXELS
        && rayon::current_num_threads() > 1
}

/// Warps `src` through `map` into `out` (5.13): `out(p) = src(map(p))`, black where the
/// source does not cover the pixel; `valid(p)` is 1 where it does, else 0. `out` and `valid`
/// must have the same size. Returns the number of covered pixels.
///
/// # Errors
/// [`Error::FrameSize`] when `valid` is not the size of `out`.
pub fn warp_rgb_into<S: WarpSource + ?Sized>(
    src: &S,
    map: &PixelMap,
    out: &mut RgbImage,
    valid: &mut Image<u8>,
    parallel: Parallelism,
) -> Result<usize> {
    Error::check_size("valid mask", out.dimensions(), valid.dimensions())?;
    let w = out.width();
    let row = |y: usize, o: &mut [[u8; 3]], m: &mut [u8]| -> usize {
        kernel::direct_rows(
            std::slice::from_ref(&src),
            &kernel::Homography,
            std::slice::from_ref(map),
            (y, w),
            o,
            m,
        )
    };
    let n = if use_parallel(parallel, out.len()) {
        out.as_mut_slice()
            .par_chunks_mut(w)
            .zip(valid.as_mut_slice().par_chunks_mut(w))
            .enumerate()
            .map(|(y, (o, m))| row(y, o, m))
            .sum()
    } else {
        out.as_mut_slice()
            .chunks_mut(w)
            .zip(valid.as_mut_slice().chunks_mut(w))
            .enumerate()
            .map(|(y, (o, m))| row(y, o, m))
            .sum()
    };
    Ok(n)
}

/// The source position, in a DISTORTED frame, of output pixel `(x, y)` rendered through
/// `map` (output pixels to pixels of `lens`'s pinhole virtual camera) and `lens`: the
/// virtual camera's ray of `map(x, y)` projected through the lens; `None` where the lens
/// does not see the ray. The exact position that the single-pass warps
/// [`crate::averaging::direct_into_distorted`] and
/// [`crate::averaging::RecursiveAverage::push_distorted`] compute (before their coverage
/// test against the source size): bit for bit where they evaluate the lens exactly (a
/// strongly distorted lens at a low resolution, the edge of the lens's field), else
/// within `1e-3` px (their cubics between lens knots).
pub fn distorted_source_position(
    map: &PixelMap,
    lens: &SourceLens,
    x: f32,
    y: f32,
) -> Option<(f32, f32)> {
    let (rx, ry, rz) = kernel::ray_at(&lens.ray_matrix(&map.m), x, y);
    lens.project(rx, ry, rz)
}

/// Resamples an RGB image through an [`UndistortMap`] (e.g. a fisheye frame into its
/// pinhole virtual camera), black where the map has no source pixel or the source pixel is
/// outside the image. Allocates nothing.
///
/// # Errors
/// [`Error::FrameSize`] when `src` or `out` do not have the map's sizes.
pub fn remap_rgb_into(
    src: &RgbImage,
    map: &UndistortMap,
    out: &mut RgbImage,
    parallel: Parallelism,
) -> Result<()> {
    Error::check_size(
        "source of the undistortion",
        map.source_dimensions(),
        src.dimensions(),
    )?;
    Error::check_size(
        "target of the undistortion",
        (map.width(), map.height()),
        out.dimensions(),
    )?;
    let w = out.width();
    let entries = map.map();
    let row = |o: &mut [[u8; 3]], e: &[[f32; 2]]| {
        for (op, &[u, v]) in o.iter_mut().zip(e) {
            *op = sample_rgb_u8(src, u, v).unwrap_or([0; 3]);
        }
    };
    if use_parallel(parallel, out.len()) {
        out.as_mut_slice()
            .par_chunks_mut(w)
            .zip(entries.par_chunks(w))
            .for_each(|(o, e)| row(o, e));
    } else {
        out.as_mut_slice()
            .chunks_mut(w)
            .zip(entries.chunks(w))
            .for_each(|(o, e)| row(o, e));
    }
    Ok(())
}

/// Area (box) downsampling of an RGB frame by an integer `factor` into `out` (resized if
/// needed), each channel `round_half_up(block sum / factor^2)`: the same values as
/// `embodied_core::image::Image::<[u8; 3]>::downsample_box_into`, with output rows in
/// parallel on the current rayon pool for inputs of at least [`PARALLEL_MIN_PIXELS`]
/// pixels when `parallel`. Factors other than 2, 3, 4 and 8 use the `embodied_core`
/// version.
///
/// # Errors
/// [`Error::Core`] when `factor` is 0 or larger than the image.
pub fn downsample_box_rgb_into(
    src: &RgbImage,
    factor: usize,
    out: &mut RgbImage,
    parallel: Parallelism,
) -> Result<()> {
    let (w, h) = src.dimensions();
    if !matches!(factor, 2 | 3 | 4 | 8) || w < factor || h < factor {
        return Ok(src.downsample_box_into(factor, out)?);
    }
    let (w1, h1) = (w / factor, h / factor);
    ensure_size(out, w1, h1, [0; 3]);
    let data = src.as_slice();
    let simd = kernel::Simd::detect();
    let rows = |(yo, o): (usize, &mut [[u8; 3]])| {
        kernel::dispatch(
            #[inline(always)]
            || match factor {
                2 => box_row::<2>(data, w, yo, 0, o),
                3 => box_row::<3>(data, w, yo, 0, o),
                4 => box_row_4(simd, data, w, yo, o),
                _ => box_row::<8>(data, w, yo, 0, o),
            },
        )
    };
    if use_parallel(parallel, w * h) {
        out.as_mut_slice()
            .par_chunks_mut(w1)
            .enumerate()
            .for_each(rows);
    } else {
        out.as_mut_slice().chunks_mut(w1).enumerate().for_each(rows);
    }
    Ok(())
}

/// [`box_row`] for `F = 4`, the default downsampling, in groups of 8 output pixels: with
/// AVX2, [`box_groups_4_avx2`]; otherwise loops of fixed lengths (so they vectorize
/// without bounds checks): the 4 input rows' 96 bytes summed into 16-bit column sums, the
/// 4 sums 3 apart of each channel added (`sum_k col[i + 3k]`, the channel of `i` over 4
/// neighbouring pixels) and rounded to means, and the means at `i = 12 x + c` kept. The
/// pixels after the groups take [`box_row`]. Same sums, so the same rounded means.
#[inline(always)]
fn box_row_4(simd: kernel::Simd, data: &[[u8; 3]], w: usize, yo: usize, out: &mut [[u8; 3]]) {
    const G: usize = 8;
    #[cfg(target_arch = "x86_64")]
    if let Some(v3) = simd.0 {
        let done = box_groups_4_avx2(v3, data, w, yo, out) * G;
        box_row::<4>(data, w, yo, done, &mut out[done..]);
        return;
    }
    let _ = simd;
    let bytes = data[yo * 4 * w..(yo * 4 + 4) * w].as_flattened();
    let stride = 3 * w;
    let groups = out.len() / G;
    for (g, o) in out[..groups * G].chunks_exact_mut(G).enumerate() {
        let row = |dy: usize| -> Option<&[u8; 12 * G]> {
            let s = dy * stride + g * 12 * G;
            bytes.get(s..s + 12 * G)?.try_into().ok()
        };
        let (Some(r0), Some(r1), Some(r2), Some(r3)) = (row(0), row(1), row(2), row(3)) else {
            return;
        };
        // 9 zero columns past the end, so that `col[i + 9]` stays in the array.
        let mut col = [0u16; 12 * G + 16];
        for i in 0..12 * G {
            col[i] = u16::from(r0[i]) + u16::from(r1[i]) + u16::from(r2[i]) + u16::from(r3[i]);
        }
        // The means of all 96 positions (4 spare bytes for the 4-byte reads below); a
        // mean of 16 bytes is at most 255.
        let mut mean = [0u8; 12 * G + 4];
        for i in 0..12 * G {
            mean[i] = ((col[i] + col[i + 3] + col[i + 6] + col[i + 9] + 8) >> 4) as u8;
        }
        // Pixel `x` is the 3 bytes at `12 x`: copied as 4-byte words whose fourth byte the
        // next pixel overwrites (one spare byte at the end).
        let mut px = [0u8; 3 * G + 1];
        for x in 0..G {
            let mut b = [0u8; 4];
            b.copy_from_slice(&mean[12 * x..12 * x + 4]);
            px[3 * x..3 * x + 4].copy_from_slice(&b);
        }
        o.as_flattened_mut().copy_from_slice(&px[..3 * G]);
    }
    box_row::<4>(data, w, yo, groups * G, &mut out[groups * G..]);
}

/// The 4 x 4 box means of output row `yo` in groups of 8 pixels with AVX2; returns the
/// number of groups written (the caller finishes the row from `8 x` that). Output pixel
/// `x`'s 4 input pixels in input row `dy` are the 12 bytes at `12 x` of that row's
/// group: a 16-byte load (4 bytes past them, so a group whose last load would leave the
/// image is left to the caller), shuffled within its 128-bit lane to
/// `r0 r1 r2 r3 g0 g1 g2 g3 b0 b1 b2 b3` and summed in pairs into 16 bits
/// (`vpmaddubsw` by ones, max 510); the 4 rows added (max 2040), the pairs added into 32
/// bits (`vpmaddwd` by ones: the channel sums `S` of the 16 pixels, max 4080), rounded as
/// `(S + 8) >> 4` and packed to bytes. Vector `j` holds pixels `j` (low lane) and
/// `j + 4` (high lane), so that the packs leave pixels 0..3 and 4..7 in order in the two
/// lanes. Same sums and rounding as [`box_row`], so the same bytes.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn box_groups_4_avx2(
    simd: pulp::x86::V3,
    data: &[[u8; 3]],
    w: usize,
    yo: usize,
    out: &mut [[u8; 3]],
) -> usize {
    use core::arch::x86_64::{__m128i, __m256i};
    use pulp::bytemuck::cast;
    const G: usize = 8;
    // 8 pixels' 96 bytes and the 4 bytes the last 16-byte load reads past them.
    const WINDOW: usize = 12 * G + 4;
    let (avx, avx2) = (simd.avx, simd.avx2);
    // Every row from the group's first on: loads may run into the next input row (those
    // bytes are shuffled away) but not past the image.
    let Some(bytes) = data.get(yo * 4 * w..) else {
        return 0;
    };
    let bytes = bytes.as_flattened();
    let stride = 3 * w;
    let channels: [i8; 16] = [0, 3, 6, 9, 1, 4, 7, 10, 2, 5, 8, 11, -1, -1, -1, -1];
    let channels: __m256i = cast([channels, channels]);
    // Bytes `R G B 0` of 4 pixels per lane to 12 bytes, then the two lanes' 12 bytes
    // joined into 24 (32-bit lanes 0, 1, 2 and 4, 5, 6).
    let compact: [i8; 16] = [0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1];
    let compact: __m256i = cast([compact, compact]);
    let join: __m256i = cast([0u32, 1, 2, 4, 5, 6, 7, 7]);
    let ones8 = avx._mm256_set1_epi8(1);
    let ones16 = avx._mm256_set1_epi16(1);
    let eight = avx._mm256_set1_epi16(8);
    let flat = out.as_flattened_mut();
    let groups = flat.len() / (3 * G);
    for g in 0..groups {
        let s = g * 12 * G;
        let mut acc = [avx._mm256_setzero_si256(); 4];
        for dy in 0..4 {
            let start = dy * stride + s;
            let Some(row) = bytes.get(start..start + WINDOW) else {
                return g;
            };
            let Ok(row) = <&[u8; WINDOW]>::try_from(row) else {
                return g;
            };
            let load = |x: usize| -> __m128i {
                let mut b = [0u8; 16];
                b.copy_from_slice(&row[12 * x..12 * x + 16]);
                cast(b)
            };
            for (j, a) in acc.iter_mut().enumerate() {
                let v = avx2
                    ._mm256_inserti128_si256::<1>(avx._mm256_castsi128_si256(load(j)), load(j + 4));
                let v = avx2._mm256_shuffle_epi8(v, channels);
                *a = avx2._mm256_add_epi16(*a, avx2._mm256_maddubs_epi16(v, ones8));
            }
        }
        let sum = acc.map(|a| avx2._mm256_madd_epi16(a, ones16));
        let mean = |a: __m256i, b: __m256i| {
            avx2._mm256_srli_epi16::<4>(avx2._mm256_add_epi16(avx2._mm256_packs_epi32(a, b), eight))
        };
        let bytes8 = avx2._mm256_packus_epi16(mean(sum[0], sum[1]), mean(sum[2], sum[3]));
        let px = avx2._mm256_permutevar8x32_epi32(avx2._mm256_shuffle_epi8(bytes8, compact), join);
        let px: [u8; 32] = cast(px);
        // 32-byte store where the row has room (the last 8 bytes are the next group's, written
        // after), else the 24 bytes.
        let d = 3 * G * g;
        if let Some(o) = flat.get_mut(d..d + 32) {
            o.copy_from_slice(&px);
        } else if let Some(o) = flat.get_mut(d..d + 3 * G) {
            o.copy_from_slice(&px[..3 * G]);
        }
    }
    groups
}

/// Output pixels per block of [`box_row`] (its column sums stay on the stack).
const BOX_BLOCK: usize = 64;

/// Output pixels `first..first + out.len()` of row `yo` of the `F x F` box downsampling
/// (`F <= 8`) of a `w`-wide RGB image, in
/// blocks of [`BOX_BLOCK`] output pixels: the `F` input rows summed byte-wise into 16-bit
/// column sums (a vectorized pass), then `F` columns per output channel. Same sums, so
/// the same rounded means, as a per-pixel loop.
#[inline(always)]
fn box_row<const F: usize>(
    data: &[[u8; 3]],
    w: usize,
    yo: usize,
    first: usize,
    out: &mut [[u8; 3]],
) {
    let n = (F * F) as u32;
    let bytes = data[yo * F * w..(yo * F + F) * w].as_flattened();
    let mut col = [0u16; BOX_BLOCK * 8 * 3];
    for (bo, ob) in out.chunks_mut(BOX_BLOCK).enumerate() {
        let x0 = (first + bo * BOX_BLOCK) * F;
        let nin = (ob.len() * F * 3).min(col.len());
        let col = &mut col[..nin];
        col.fill(0);
        for dy in 0..F {
            let start = (dy * w + x0) * 3;
            let Some(row) = bytes.get(start..start + nin) else {
                return;
            };
            for (c, &b) in col.iter_mut().zip(row) {
                *c += u16::from(b);
            }
        }
        for (o, px) in ob.iter_mut().zip(col.chunks_exact(3 * F)) {
            let mut s = [0u32; 3];
            for p in px.chunks_exact(3) {
                s[0] += u32::from(p[0]);
                s[1] += u32::from(p[1]);
                s[2] += u32::from(p[2]);
            }
            // A mean of bytes is at most 255.
            *o = s.map(|v| ((v + n / 2) / n) as u8);
        }
    }
}
