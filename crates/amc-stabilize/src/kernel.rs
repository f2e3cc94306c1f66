//! The pixel kernel shared by the warp (5.13), the direct average (5.14) and the recursive
//! average (5.15).
//!
//! A pixel is packed into a `u32` as `R | G << 8 | B << 16 | 1 << 24` ([`pack_px`]). For
//! the arithmetic it is split into two words of two 16-bit lanes, `rb = R | B << 16` and
//! `ga = G | 1 << 16` (`(p >> 8) & 0x00FF_00FF`), so a bilinear sample of all three
//! channels is 12 `u32` multiplies in SWAR form, and the constant 1 in the fourth lane
//! interpolates to exactly 1: masked by coverage, it is the count of covering frames.
//! Weights are quantized to 1/256 and each direction is rounded to a byte, bit for bit as
//! the previous scalar u64-SWAR kernel (the bench's `AMC_STAGE_PROFILE` mode compares
//! them) and as [`crate::warp::sample_packed`] up to the rounding of weight ties.
//!
//! Per output row segment of [`SEGMENT`] pixels, each source frame is swept over the
//! segment in chunks of [`CHUNK`] pixels: (1) the homography positions (exact division;
//! for a distorted source, the ray projected through the lens in closed form,
//! [`Projected`]),
//! weights, tap indices and coverage masks in a branch-free loop (vectorized), and a
//! prefetch of the source rows [`AHEAD_ROWS`] below; (2) the taps gathered, the two of a
//! source row as one 8-byte load (scalar loads, the only non-vectorized step); (3) the
//! interpolation and masked accumulation (vectorized). The row
//! functions run inside a `pulp` dispatch, so the loops are compiled for AVX2/FMA when
//! the CPU has them (safe code; the binary still runs on any x86-64).

use embodied_core::camera::lens32::Project32;

use crate::lens::SourceLens;
use crate::warp::{PixelMap, WarpSource};

/// Output pixels per chunk.
pub(crate) const CHUNK: usize = 64;
/// Rows below the current taps that [`accumulate`] prefetches ahead of use.
const AHEAD_ROWS: usize = 3;
/// Whether [`accumulate`] prefetches rows ahead.
const PREFETCH: bool = true;
/// The two byte lanes of a SWAR word.
const LANES: u32 = 0x00FF_00FF;
/// Half of 256 in both lanes (rounding).
const HALF: u32 = 0x0080_0080;

/// Packs an RGB pixel as `R | G << 8 | B << 16 | 1 << 24`.
#[inline(always)]
pub(crate) fn pack_px(p: [u8; 3]) -> u32 {
    u32::from_le_bytes([p[0], p[1], p[2], 1])
}

/// Round to nearest (ties to even) of `x` in `[0, 2^22)`, by adding `2^23` (the mantissa
/// then holds the integer); `x` in `[-0.5, 0)` gives 0 or `u32::MAX` (-1 as `i32`).
#[inline(always)]
fn magic_round(x: f32) -> u32 {
    (x + 8_388_608.0).to_bits().wrapping_sub(0x4B00_0000)
}

#[inline(always)]
fn lerp2(a: u32, b: u32, wa: u32, wb: u32) -> u32 {
    // Each 16-bit lane: a, b <= 255 and wa + wb = 256, so the sum is <= 65408: no carry
    // between lanes, and the high lane's product stays below 2^32.
    ((a * wa + b * wb + HALF) >> 8) & LANES
}

/// Output pixels per row segment: the sums of a segment stay in L1, and each source frame
/// is swept over the whole segment in turn (long sequential streams for the hardware
/// prefetcher instead of short interleaved ones).
pub(crate) const SEGMENT: usize = 1024;

/// Sums of warped samples over one row segment: `rb = sum R | sum B << 16`,
/// `ga = sum G | count << 16` (16-bit lanes: at most 256 frames).
pub(crate) struct Sums {
    pub(crate) rb: [u32; SEGMENT],
    pub(crate) ga: [u32; SEGMENT],
}

impl Sums {
    #[inline(always)]
    pub(crate) fn new() -> Self {
        Self {
            rb: [0; SEGMENT],
            ga: [0; SEGMENT],
        }
    }
}

/// Per-chunk scratch of [`accumulate`] (reused across chunks: no zeroing per call).
pub(crate) struct Scratch {
    pos: Positions,
    /// The four taps of each sample: top-left, top-right, bottom-left, bottom-right.
    taps: [[u32; CHUNK]; 4],
}

/// The source taps of each sample of a chunk ([`Coords::positions`]): the top-left tap
/// index, its column and row (0 where not covered), the 1/256 weights and the coverage
/// mask.
struct Positions {
    idx: [u32; CHUNK],
    wx: [u32; CHUNK],
    wy: [u32; CHUNK],
    ok: [u32; CHUNK],
    xs: [u32; CHUNK],
    ys: [u32; CHUNK],
}

impl Scratch {
    #[inline(always)]
    pub(crate) fn new() -> Self {
        Self {
            pos: Positions {
                idx: [0; CHUNK],
                wx: [0; CHUNK],
                wy: [0; CHUNK],
                ok: [0; CHUNK],
                xs: [0; CHUNK],
                ys: [0; CHUNK],
            },
            taps: [[0; CHUNK]; 4],
        }
    }
}

/// How the kernel turns an output pixel into a source position: the homography alone
/// ([`Homography`], pinhole sources) or the homography's ray projected through the lens
/// ([`Projected`], distorted sources sampled once). Selected once per call, so the
/// pinhole loop carries no per-sample work for the distorted case.
pub(crate) trait Coords: Sync {
    /// Fills `idx`, `wx`, `wy`, `ok` of `scratch` for output pixels `(x0 + k, y)`,
    /// `k < len <= CHUNK`, of a `w x h` source (`w, h >= 2`).
    #[allow(clippy::too_many_arguments)]
    fn positions(
        &self,
        simd: Simd,
        map: &PixelMap,
        y: usize,
        x0: usize,
        len: usize,
        size: (usize, usize),
        scratch: &mut Scratch,
    );
}

/// Pinhole sources: the homography gives the source position (5.13).
pub(crate) struct Homography;

/// Distorted sources: the homography gives a position `q` in the pinhole virtual camera,
/// whose ray the lens projects to the source position ([`crate::lens`]); `lens` is the
/// concrete model of `source.lens`.
pub(crate) struct Projected<'a, L> {
    pub(crate) source: &'a SourceLens,
    pub(crate) lens: &'a L,
}

/// The ray `m (x, y, 1)` of output pixel `(x, y)` through ray matrix `m`
/// ([`SourceLens::ray_matrix`]), in the operation order of the kernel's loop (row terms
/// first), so the scalar [`crate::warp::distorted_source_position`] is bit-identical.
#[inline(always)]
pub(crate) fn ray_at(m: &[f32; 9], x: f32, y: f32) -> (f32, f32, f32) {
    let (c0, c1, c2) = (m[1] * y + m[2], m[4] * y + m[5], m[7] * y + m[8]);
    (m[0] * x + c0, m[3] * x + c1, m[6] * x + c2)
}

/// Integer tap and 1/256 weights of a source position (shared tail of both [`Coords`]),
/// in fixed point: `U = round(256 u)` (exact scaling, then round to nearest even), the
/// tap `U >> 8` clamped to `w - 2` and the weight `U - 256 * tap` (256 at the last
/// column). This is `round(256 (u - floor u))` exactly (`u - floor u` and the scaling are
/// exact in `f32`), so the same bilinear value as rounding the fraction.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn taps(u: f32, v: f32, inside: bool, w: usize, wm2: i32, hm2: i32, k: usize, out: &mut Positions) {
    let (u, v) = if inside { (u, v) } else { (0.0, 0.0) };
    // In range, 256 u <= 256 (w - 1) < 2^22: `magic_round` is exact round-to-nearest.
    let (uu, vv) = (magic_round(u * 256.0) as i32, magic_round(v * 256.0) as i32);
    let xi = (uu >> 8).min(wm2);
    let yi = (vv >> 8).min(hm2);
    out.wx[k] = (uu - (xi << 8)) as u32;
    out.wy[k] = (vv - (yi << 8)) as u32;
    out.idx[k] = (yi as u32) * (w as u32) + xi as u32;
    out.xs[k] = xi as u32;
    out.ys[k] = yi as u32;
    out.ok[k] = if inside { u32::MAX } else { 0 };
}

impl Coords for Homography {
    #[inline(always)]
    fn positions(
        &self,
        _simd: Simd,
        map: &PixelMap,
        y: usize,
        x0: usize,
        len: usize,
        (w, h): (usize, usize),
        scratch: &mut Scratch,
    ) {
        let (wm1, hm1) = ((w - 1) as f32, (h - 1) as f32);
        let (wm2, hm2) = ((w - 2) as i32, (h - 2) as i32);
        let m = &map.m;
        let yf = y as f32;
        let (c0, c1, c2) = (m[1] * yf + m[2], m[4] * yf + m[5], m[7] * yf + m[8]);
        // `i32` to `f32` is one instruction per 8 lanes (`usize` to `f32` is emulated).
        let x0 = x0 as i32;
        for k in 0..len.min(CHUNK) {
            let xf = (x0 + k as i32) as f32;
            let hz = m[6] * xf + c2;
            let iz = 1.0 / hz;
            let u = (m[0] * xf + c0) * iz;
            let v = (m[3] * xf + c1) * iz;
            let inside = hz > 0.0 && u >= 0.0 && v >= 0.0 && u <= wm1 && v <= hm1;
            taps(u, v, inside, w, wm2, hm2, k, &mut scratch.pos);
        }
    }
}

impl<L: Project32> Coords for Projected<'_, L> {
    #[inline(always)]
    fn positions(
        &self,
        _simd: Simd,
        map: &PixelMap,
        y: usize,
        x0: usize,
        len: usize,
        (w, h): (usize, usize),
        scratch: &mut Scratch,
    ) {
        let (wm1, hm1) = ((w - 1) as f32, (h - 1) as f32);
        let (wm2, hm2) = ((w - 2) as i32, (h - 2) as i32);
        let m = self.source.ray_matrix(&map.m);
        let yf = y as f32;
        let (c0, c1, c2) = (m[1] * yf + m[2], m[4] * yf + m[5], m[7] * yf + m[8]);
        let x0 = x0 as i32;
        for k in 0..len.min(CHUNK) {
            let xf = (x0 + k as i32) as f32;
            let (rx, ry, rz) = (m[0] * xf + c0, m[3] * xf + c1, m[6] * xf + c2);
            let (u, v, seen) = self.lens.project(rx, ry, rz);
            // NaN (no ray, a degenerate one) fails every comparison.
            let inside = seen && u >= 0.0 && v >= 0.0 && u <= wm1 && v <= hm1;
            taps(u, v, inside, w, wm2, hm2, k, &mut scratch.pos);
        }
    }
}

/// The AVX2 token when this CPU has AVX2 (`pulp`'s safe runtime detection): the taps of
/// a [`WarpSource::packed_rows`] source are then gathered by [`gather_rows`].
#[derive(Clone, Copy)]
pub(crate) struct Simd(
    #[cfg(target_arch = "x86_64")] Option<pulp::x86::V3>,
    #[cfg(not(target_arch = "x86_64"))] Option<()>,
);

impl Simd {
    /// Detects AVX2 (cached by the standard library after the first call).
    #[inline(always)]
    pub(crate) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        return Self(pulp::x86::V3::try_new());
        #[cfg(not(target_arch = "x86_64"))]
        Self(None)
    }
}

/// The four taps of each sample, as [`WarpSource::gather`], from row-major packed pixels
/// `d` of width `w`, eight samples at a time: when the eight taps lie in one or two
/// adjacent rows and span at most 15 columns, three rows of 16 pixels are loaded and the
/// taps picked by lane permutes (`vpermd`), instead of 32 scalar loads and stores.
/// Other groups, and the tail, take the scalar loads. `xs`, `ys` are the tap columns and
/// rows, `idx = ys * w + xs`; uncovered samples (`ok` 0) get arbitrary in-image taps.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn gather_rows(
    simd: pulp::x86::V3,
    d: &[u32],
    w: usize,
    (idx, xs, ys, ok): (&[u32], &[u32], &[u32], &[u32]),
    taps: &mut [[u32; CHUNK]; 4],
) {
    use core::arch::x86_64::__m256i;
    use pulp::bytemuck::cast;
    let (avx, avx2) = (simd.avx, simd.avx2);
    let len = idx
        .len()
        .min(xs.len())
        .min(ys.len())
        .min(ok.len())
        .min(CHUNK);
    let rows = if w >= 16 { d.len() / w } else { 0 };
    let load16 = |r: usize| -> Option<(__m256i, __m256i)> {
        let s = d.get(r..r + 16)?;
        let (lo, hi) = s.split_first_chunk::<8>()?;
        let hi = hi.first_chunk::<8>()?;
        Some((cast(*lo), cast(*hi)))
    };
    // Lane `j` of the 16 pixels `(lo, hi)` at offsets `o` (0..16): `vpermd` uses the low
    // three bits, the blend picks the half.
    let seven = avx._mm256_set1_epi32(7);
    let pick = |(lo, hi): (__m256i, __m256i), o: __m256i| {
        avx2._mm256_blendv_epi8(
            avx2._mm256_permutevar8x32_epi32(lo, o),
            avx2._mm256_permutevar8x32_epi32(hi, o),
            avx2._mm256_cmpgt_epi32(o, seven),
        )
    };
    let one = avx._mm256_set1_epi32(1);
    let fourteen = avx._mm256_set1_epi32(14);
    let zero = avx._mm256_setzero_si256();
    let [ta, tb, tc, td] = &mut *taps;
    // Groups that do not fit one or two rows: gathered by scalar loads afterwards.
    let mut fallback = [0usize; CHUNK / 8];
    let mut n_fallback = 0;
    let mut k = 0;
    while k + 8 <= len && rows >= 2 {
        let lanes = |a: &[u32]| -> [u32; 8] { core::array::from_fn(|j| a[k + j]) };
        let (x, y, m) = (lanes(xs), lanes(ys), lanes(ok));
        // Base column and row guessed from the ends of the group (monotonic for
        // near-identity maps), then every lane checked.
        let xb = x[0].min(x[7]).min((w - 16) as u32);
        let y0 = y[0].min(y[7]);
        let r0 = y0 as usize * w + xb as usize;
        let (xv, yv, mv): (__m256i, __m256i, __m256i) = (cast(x), cast(y), cast(m));
        let o = avx2._mm256_and_si256(
            avx2._mm256_sub_epi32(xv, avx._mm256_set1_epi32(xb as i32)),
            mv,
        );
        let dy = avx2._mm256_and_si256(
            avx2._mm256_sub_epi32(yv, avx._mm256_set1_epi32(y0 as i32)),
            mv,
        );
        // Unsigned o <= 14 and dy <= 1 in every lane (negative differences are huge).
        let fits = avx2._mm256_and_si256(
            avx2._mm256_cmpeq_epi32(avx2._mm256_max_epu32(o, fourteen), fourteen),
            avx2._mm256_cmpeq_epi32(avx2._mm256_max_epu32(dy, one), one),
        );
        let two_rows = avx2._mm256_movemask_epi8(avx2._mm256_cmpgt_epi32(dy, zero)) != 0;
        let rows_needed = if two_rows { 3 } else { 2 };
        let loaded = if avx2._mm256_movemask_epi8(fits) == -1 && (y0 as usize) + rows_needed <= rows
        {
            match (load16(r0), load16(r0 + w)) {
                (Some(row0), Some(row1)) => {
                    let o1 = avx2._mm256_add_epi32(o, one);
                    let (mut a, mut b) = (pick(row0, o), pick(row0, o1));
                    let (mut c, mut e) = (pick(row1, o), pick(row1, o1));
                    let mut ok2 = true;
                    if two_rows {
                        if let Some(row2) = load16(r0 + 2 * w) {
                            let lower = avx2._mm256_cmpgt_epi32(dy, zero);
                            let (c2, e2) = (pick(row2, o), pick(row2, o1));
                            a = avx2._mm256_blendv_epi8(a, c, lower);
                            b = avx2._mm256_blendv_epi8(b, e, lower);
                            c = avx2._mm256_blendv_epi8(c, c2, lower);
                            e = avx2._mm256_blendv_epi8(e, e2, lower);
                        } else {
                            ok2 = false;
                        }
                    }
                    if ok2 {
                        for (t, v) in [(&mut *ta, a), (&mut *tb, b), (&mut *tc, c), (&mut *td, e)] {
                            let v: [u32; 8] = cast(v);
                            t[k..k + 8].copy_from_slice(&v);
                        }
                    }
                    ok2
                }
                _ => false,
            }
        } else {
            false
        };
        if !loaded {
            fallback[n_fallback] = k;
            n_fallback += 1;
        }
        k += 8;
    }
    for &k in &fallback[..n_fallback] {
        gather_scalar(d, w, &idx[k..k + 8], k, taps);
    }
    if k < len {
        gather_scalar(d, w, &idx[k..len], k, taps);
    }
}

/// Scalar tap loads for samples `k0 + j` at `idx[j]` (clamped into `d`).
#[inline(always)]
fn gather_scalar(d: &[u32], w: usize, idx: &[u32], k0: usize, taps: &mut [[u32; CHUNK]; 4]) {
    let [a, b, c, e] = taps;
    let Some(max) = d.len().checked_sub(w + 2) else {
        return;
    };
    for (j, &i) in idx.iter().enumerate() {
        let k = k0 + j;
        if k >= CHUNK {
            break;
        }
        let i = (i as usize).min(max);
        let t = &d[i..i + w + 2];
        (a[k], b[k], c[k], e[k]) = (t[0], t[1], t[w], t[w + 1]);
    }
}

/// Adds the bilinear samples of `src` at the source positions of output pixels
/// `(x0 + k, y)`, `k < len`, given by `coords` and `map`, to `sums` (the coverage count
/// in the high lane of `ga`). A position covers the pixel when it lies in
/// `[0, w - 1] x [0, h - 1]` in front of the camera. Sources smaller than 2 x 2 cover
/// nothing.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn accumulate<S: WarpSource + ?Sized, C: Coords + ?Sized>(
    simd: Simd,
    src: &S,
    coords: &C,
    map: &PixelMap,
    y: usize,
    x0: usize,
    rb_sums: &mut [u32],
    ga_sums: &mut [u32],
    scratch: &mut Scratch,
) {
    let len = rb_sums.len().min(ga_sums.len());
    let (w, h) = src.size();
    if w < 2 || h < 2 {
        return;
    }
    let len = len.min(CHUNK);
    coords.positions(simd, map, y, x0, len, (w, h), scratch);
    let Scratch {
        pos:
            Positions {
                idx,
                wx,
                wy,
                ok,
                xs,
                ys,
            },
        taps,
    } = scratch;
    if ok[..len].iter().all(|&o| o == 0) {
        return;
    }
    // Prefetch the source rows a few rows below (one per cache line): the next output
    // rows read them, and a row segment of a few cache lines is too short a stream for
    // the hardware prefetcher (at 720p the gathers stalled on cache misses without this).
    if PREFETCH {
        for k in (0..len).step_by(16) {
            src.prefetch(idx[k] as usize + AHEAD_ROWS * w);
        }
    }
    // Gather (indices are clamped in range, so every load is valid; uncovered samples
    // are masked afterwards).
    match (simd.0, src.packed_rows()) {
        #[cfg(target_arch = "x86_64")]
        (Some(v3), Some(data)) => {
            gather_rows(
                v3,
                data,
                w,
                (&idx[..len], &xs[..len], &ys[..len], &ok[..len]),
                taps,
            );
        }
        _ => src.gather(&idx[..len], taps),
    }
    let [ta, tb, tc, td] = &*taps;
    for k in 0..len {
        // A scalar weight multiplies both lanes of a word.
        let (fx, fy) = (wx[k], wy[k]);
        let (gx, gy) = (256 - fx, 256 - fy);
        let (a, b, c, d) = (ta[k], tb[k], tc[k], td[k]);
        let top = lerp2(a & LANES, b & LANES, gx, fx);
        let bottom = lerp2(c & LANES, d & LANES, gx, fx);
        let rb = lerp2(top, bottom, gy, fy);
        let top = lerp2((a >> 8) & LANES, (b >> 8) & LANES, gx, fx);
        let bottom = lerp2((c >> 8) & LANES, (d >> 8) & LANES, gx, fx);
        let ga = lerp2(top, bottom, gy, fy);
        rb_sums[k] += rb & ok[k];
        ga_sums[k] += ga & ok[k];
    }
}

/// `round(sum / n)` (half up) of 16-bit lane sums of `n <= 256` bytes, exactly, in `f32`:
/// `floor((s + floor(n / 2) + 0.5) / n)`; the quotient is at most 255, so the `f32`
/// error (< 1e-4) stays far below the `0.5 / n` distance to the next integer. 0 for
/// `n = 0`. (Conversions go through `i32`, one instruction per 8 lanes; the values are
/// below 2^24.)
#[inline(always)]
fn div_round(s: u32, n: u32, inv: f32) -> u32 {
    ((((s + n / 2) as i32) as f32 + 0.5) * inv) as i32 as u32
}

/// Writes the means of the sums `rb`, `ga` to `out` and `valid` (1 where `total` frames
/// covered the pixel); returns the number of valid pixels.
#[inline(always)]
pub(crate) fn write_means(
    rb: &[u32],
    ga: &[u32],
    total: u32,
    out: &mut [[u8; 3]],
    valid: &mut [u8],
) -> usize {
    let len = rb
        .len()
        .min(ga.len())
        .min(out.len())
        .min(valid.len())
        .min(SEGMENT);
    // The means packed as `R | G << 8 | B << 16` in a vectorized pass, then stored as
    // bytes (the 3-byte stores do not vectorize).
    let mut packed = [0u32; SEGMENT];
    let mut nvalid = 0u32;
    for k in 0..len {
        let (rb, ga) = (rb[k], ga[k]);
        let n = ga >> 16;
        let inv = if n == 0 { 0.0 } else { 1.0 / (n as i32) as f32 };
        packed[k] = div_round(rb & 0xFFFF, n, inv)
            | div_round(ga & 0xFFFF, n, inv) << 8
            | div_round(rb >> 16, n, inv) << 16;
        let ok = u32::from(n == total);
        valid[k] = ok as u8;
        nvalid += ok;
    }
    for (o, &p) in out.iter_mut().zip(&packed[..len]) {
        let [r, g, b, _] = p.to_le_bytes();
        *o = [r, g, b];
    }
    nvalid as usize
}

/// Runs `f` compiled for the best instruction set of this CPU (AVX2/FMA or AVX-512 when
/// available, through `pulp`'s safe dispatch; baseline x86-64 otherwise).
#[inline(always)]
pub(crate) fn dispatch<R>(f: impl FnOnce() -> R) -> R {
    pulp::Arch::new().dispatch(f)
}

/// Output rows `y0, y0 + 1, ...` of the direct average (5.14): `out`, `valid` hold whole
/// rows of width `w` (`out.len() / w` rows); returns the number of valid pixels (covered
/// by all `sources.len()` frames). The sums and scratch are set up once per call, not
/// per row.
pub(crate) fn direct_rows<S: WarpSource, C: Coords + ?Sized>(
    sources: &[S],
    coords: &C,
    maps: &[PixelMap],
    (y0, w): (usize, usize),
    out: &mut [[u8; 3]],
    valid: &mut [u8],
) -> usize {
    let total = sources.len() as u32;
    if w == 0 {
        return 0;
    }
    dispatch(
        #[inline(always)]
        || {
            let mut sums = Sums::new();
            let mut scratch = Scratch::new();
            let simd = Simd::detect();
            let mut nvalid = 0;
            for (r, (out, valid)) in out.chunks_mut(w).zip(valid.chunks_mut(w)).enumerate() {
                let y = y0 + r;
                for (si, (os, ms)) in out
                    .chunks_mut(SEGMENT)
                    .zip(valid.chunks_mut(SEGMENT))
                    .enumerate()
                {
                    let len = os.len();
                    let (rb, ga) = (&mut sums.rb[..len], &mut sums.ga[..len]);
                    rb.fill(0);
                    ga.fill(0);
                    for (s, map) in sources.iter().zip(maps) {
                        for (ci, (rb, ga)) in
                            rb.chunks_mut(CHUNK).zip(ga.chunks_mut(CHUNK)).enumerate()
                        {
                            accumulate(
                                simd,
                                s,
                                coords,
                                map,
                                y,
                                si * SEGMENT + ci * CHUNK,
                                rb,
                                ga,
                                &mut scratch,
                            );
                        }
                    }
                    nvalid += write_means(rb, ga, total, os, ms);
                }
            }
            nvalid
        },
    )
}

/// One output row of a single warp (5.13) into packed words `R | G << 8 | B << 16 |
/// covered << 24` (0 where not covered); returns the number of covered pixels.
pub(crate) fn warp_row_packed<S: WarpSource + ?Sized, C: Coords + ?Sized>(
    src: &S,
    coords: &C,
    map: &PixelMap,
    y: usize,
    out: &mut [u32],
) -> usize {
    dispatch(
        #[inline(always)]
        || {
            let mut rb = [0u32; CHUNK];
            let mut ga = [0u32; CHUNK];
            let mut scratch = Scratch::new();
            let simd = Simd::detect();
            let mut n = 0;
            for (ci, oc) in out.chunks_mut(CHUNK).enumerate() {
                let len = oc.len();
                rb[..len].fill(0);
                ga[..len].fill(0);
                accumulate(
                    simd,
                    src,
                    coords,
                    map,
                    y,
                    ci * CHUNK,
                    &mut rb[..len],
                    &mut ga[..len],
                    &mut scratch,
                );
                for (o, (&rb, &ga)) in oc.iter_mut().zip(rb.iter().zip(&ga)) {
                    *o = rb | (ga << 8);
                    n += (ga >> 16) as usize;
                }
            }
            n
        },
    )
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use embodied_core::camera::Pinhole;
    use embodied_core::image::{Image, RgbImage};
    use nalgebra::{Rotation3, Vector3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use crate::averaging::direct_into;
    use crate::warp::{
        PackedFrame, PixelMap, downsample_box_rgb_into, sample_rgb_u8, source_from_output_matrix,
        warp_rgb_into,
    };

    fn random_image(w: usize, h: usize, rng: &mut ChaCha8Rng) -> RgbImage {
        let mut img = RgbImage::new(w, h, [0; 3]).unwrap();
        for p in img.as_mut_slice() {
            *p = [rng.random(), rng.random(), rng.random()];
        }
        img
    }

    /// Rotations of up to ~6° (parts of the output uncovered) and one behind the camera.
    fn random_maps(n: usize, rng: &mut ChaCha8Rng) -> Vec<PixelMap> {
        let cam = Pinhole::new(80.0, 80.0, 49.5, 29.5).unwrap();
        let out = Pinhole::new(80.0, 80.0, 39.5, 23.5).unwrap();
        (0..n)
            .map(|_| {
                let w = Vector3::new(
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.1..0.1),
                );
                PixelMap::new(&source_from_output_matrix(
                    &cam,
                    &Rotation3::from_scaled_axis(w),
                    &out,
                ))
            })
            .chain(std::iter::once(PixelMap::new(&source_from_output_matrix(
                &cam,
                &Rotation3::from_scaled_axis(Vector3::new(0.0, 3.0, 0.0)),
                &out,
            ))))
            .collect()
    }

    /// The SWAR kernel against the scalar bilinear sampler `sample_rgb_u8` (its own
    /// floor and weight rounding): coverage identical, values within one grey level
    /// (weight rounding ties), nearly all equal.
    #[test]
    fn kernel_warp_matches_the_scalar_bilinear_sampler() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let src = random_image(100, 60, &mut rng);
        let packed = PackedFrame::from_rgb(&src);
        let (mut equal, mut total) = (0usize, 0usize);
        for map in random_maps(6, &mut rng) {
            let mut out = RgbImage::new(80, 48, [0; 3]).unwrap();
            let mut valid = Image::new(80, 48, 0u8).unwrap();
            let n = warp_rgb_into(&packed, &map, &mut out, &mut valid, false).unwrap();
            let mut covered = 0;
            for y in 0..48 {
                for x in 0..80 {
                    let (u, v) = map.apply(x as f32, y as f32);
                    let want = sample_rgb_u8(&src, u, v);
                    let got = out.as_slice()[y * 80 + x];
                    assert_eq!(
                        valid.as_slice()[y * 80 + x] == 1,
                        want.is_some(),
                        "({x}, {y})"
                    );
                    let want = want.unwrap_or([0; 3]);
                    covered += usize::from(valid.as_slice()[y * 80 + x] == 1);
                    for c in 0..3 {
                        assert!(
                            (i32::from(got[c]) - i32::from(want[c])).abs() <= 1,
                            "({x}, {y}) channel {c}: {} vs {}",
                            got[c],
                            want[c]
                        );
                    }
                    equal += usize::from(got == want);
                    total += 1;
                }
            }
            assert_eq!(n, covered);
        }
        assert!(equal * 100 >= total * 99, "{equal} of {total} equal");
    }

    /// The direct average of the kernel against the mean of the scalar samples; the
    /// validity mask is coverage by every frame.
    #[test]
    fn kernel_average_matches_the_mean_of_scalar_samples() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let frames: Vec<RgbImage> = (0..6).map(|_| random_image(100, 60, &mut rng)).collect();
        // Six partly covering rotations (without the map behind the camera).
        let maps = &random_maps(6, &mut rng)[..6];
        let packed: Vec<PackedFrame> = frames.iter().map(PackedFrame::from_rgb).collect();
        let mut out = RgbImage::new(80, 48, [0; 3]).unwrap();
        let mut valid = Image::new(80, 48, 0u8).unwrap();
        let n = direct_into(&packed, maps, &mut out, &mut valid, false).unwrap();
        let mut nvalid = 0;
        for y in 0..48 {
            for x in 0..80 {
                let samples: Vec<[u8; 3]> = frames
                    .iter()
                    .zip(maps)
                    .filter_map(|(f, m)| {
                        let (u, v) = m.apply(x as f32, y as f32);
                        sample_rgb_u8(f, u, v)
                    })
                    .collect();
                let ok = samples.len() == frames.len();
                assert_eq!(valid.as_slice()[y * 80 + x] == 1, ok);
                nvalid += usize::from(ok);
                let got = out.as_slice()[y * 80 + x];
                for c in 0..3 {
                    let want = if samples.is_empty() {
                        0.0
                    } else {
                        samples.iter().map(|s| f64::from(s[c])).sum::<f64>() / samples.len() as f64
                    };
                    assert!(
                        (f64::from(got[c]) - want).abs() <= 1.5,
                        "({x}, {y}): {got:?}"
                    );
                }
            }
        }
        assert_eq!(n, nvalid);
        assert!(nvalid > 0 && nvalid < 80 * 48);
    }

    /// The vector tap gather of packed frames (permutes within one or two rows, scalar
    /// fallback for wider spans) gives exactly the taps of the per-pixel path (an
    /// `RgbImage` source, which has no packed rows): same outputs bit for bit, for
    /// rolls up to ~45 degrees (groups over two or more rows), a 2.5x minification
    /// (spans over 15 columns) and partial coverage.
    #[test]
    fn vector_gather_equals_the_per_pixel_gather() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let src = random_image(100, 60, &mut rng);
        let packed = PackedFrame::from_rgb(&src);
        let cam = Pinhole::new(80.0, 80.0, 49.5, 29.5).unwrap();
        let mut maps = random_maps(6, &mut rng);
        for (roll, f_out) in [
            (0.02, 80.0),
            (0.3, 80.0),
            (0.8, 80.0),
            (0.05, 32.0),
            (0.0, 120.0),
        ] {
            let out = Pinhole::new(f_out, f_out, 39.5, 23.5).unwrap();
            maps.push(PixelMap::new(&source_from_output_matrix(
                &cam,
                &Rotation3::from_scaled_axis(Vector3::new(0.01, -0.02, roll)),
                &out,
            )));
        }
        // Every map but the one behind the camera covers part of the output.
        let mut covered = 0;
        for map in &maps {
            let mut a = RgbImage::new(80, 48, [0; 3]).unwrap();
            let mut b = RgbImage::new(80, 48, [0; 3]).unwrap();
            let mut va = Image::new(80, 48, 0u8).unwrap();
            let mut vb = Image::new(80, 48, 0u8).unwrap();
            let na = warp_rgb_into(&packed, map, &mut a, &mut va, false).unwrap();
            let nb = warp_rgb_into(&src, map, &mut b, &mut vb, false).unwrap();
            assert_eq!(na, nb);
            covered += usize::from(na > 0);
            assert_eq!(va.as_slice(), vb.as_slice());
            assert_eq!(a.as_slice(), b.as_slice());
        }
        assert_eq!(covered, maps.len() - 1);
    }

    /// The parallel box downsampling gives the values of `embodied_core`'s.
    #[test]
    fn box_downsampling_matches_embodied_core() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let img = random_image(301, 263, &mut rng);
        for factor in [1, 2, 3, 4, 5, 8] {
            let mut want = RgbImage::new(1, 1, [0; 3]).unwrap();
            img.downsample_box_into(factor, &mut want).unwrap();
            for parallel in [false, true] {
                let mut got = RgbImage::new(1, 1, [0; 3]).unwrap();
                downsample_box_rgb_into(&img, factor, &mut got, parallel).unwrap();
                assert_eq!(got, want, "factor {factor}");
            }
        }
        let mut out = RgbImage::new(1, 1, [0; 3]).unwrap();
        assert!(downsample_box_rgb_into(&img, 0, &mut out, false).is_err());
        assert!(downsample_box_rgb_into(&img, 400, &mut out, false).is_err());
    }

    /// The 16-bit lane sums hold at most `MAX_FRAMES` frames: larger windows are errors.
    #[test]
    fn recursive_window_capacity_is_bounded_by_the_lane_width() {
        use crate::averaging::{MAX_FRAMES, RecursiveAverage};
        assert!(RecursiveAverage::new(8, 8, MAX_FRAMES).is_ok());
        assert!(RecursiveAverage::new(8, 8, MAX_FRAMES + 1).is_err());
        assert!(RecursiveAverage::new(8, 8, 0).is_err());
        assert!(RecursiveAverage::new(0, 8, 4).is_err());
    }
}
