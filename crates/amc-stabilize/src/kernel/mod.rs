//! The pixel kernel shared by the warp (5.13), the direct average (5.14) and the recursive
//! average (5.15).
//!
//! A pixel is packed into a `u32` as `R | G << 8 | B << 16 | 1 << 24` ([`pack_px`]). For
//! the arithmetic it is split into two words of two 16-bit lanes, `rb = R | B << 16` and
//! `ga = G | 1 << 16` (`(p >> 8) & 0x00FF_00FF`), so a bilinear sample of all three
//! channels is 12 `u32` multiplies in SWAR form, and the constant 1 in the fourth lane
//! interpolates to exactly 1: masked by coverage, it is the count of covering frames.
//! Weights are quantized to 1/256 and each direction is rounded to a byte, as
//! [`crate::warp::sample_packed`] does up to the rounding of weight ties.
//!
//! The output is swept in bands of [`KNOT`] rows, each in segments of [`BAND_SEGMENT`]
//! pixels (the sums of a band's segment stay in L1); per segment each source frame is
//! swept over the band's rows in chunks of [`CHUNK`] pixels: (1) the positions (the
//! homography by exact division; for a distorted source, the ray projected through the
//! lens at knots and cubics between, [`Projected`]), weights, tap indices and coverage
//! masks in a branch-free loop, and a prefetch of the source rows [`AHEAD_ROWS`] below;
//! (2) the taps gathered, the two of a source row as one 8-byte load; (3) the
//! interpolation and masked accumulation. The row functions run inside a `pulp` dispatch,
//! so the loops are compiled for AVX-512 or AVX2/FMA when the CPU has them (safe code).
//!
//! For a distorted source whose lens is interpolated, the exact projections are taken at
//! the band's four knot rows ([`Band`], [`Coords::prepare_band`]) and the band's rows take
//! their knots from the cubic across those rows ([`knots`]). The direct ([`direct_rows`])
//! and the recursive ([`warp_rows_packed`]) averages sweep the same bands, so they sample
//! the same positions and agree bit for bit.

use embodied_core::camera::lens32::{Lens32, Project32};
use embodied_core::gather::TapIndices;

use crate::lens::SourceLens;
use crate::warp::{PixelMap, WarpSource};

mod knots;

use knots::{BAND_KNOTS, Band, KNOTS, WEIGHTS, cubic_weights};
pub(crate) use knots::{BAND_SEGMENT, KNOT};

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

/// Per-chunk scratch of [`accumulate`] (reused across chunks: no zeroing per call).
pub(crate) struct Scratch {
    pos: Positions,
    /// The four taps of each sample: top-left, top-right, bottom-left, bottom-right.
    taps: [[u32; CHUNK]; 4],
    /// The lens knots of the current band ([`Coords::prepare_band`]; inactive for a
    /// pinhole source, a lens evaluated exactly, or a single warp outside the sweep).
    band: Band,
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
            band: Band::new(),
        }
    }
}

/// How the kernel turns an output pixel into a source position: the homography alone
/// ([`Homography`], pinhole sources) or the homography's ray projected through the lens
/// ([`Projected`], distorted sources sampled once). Selected once per call, so the
/// pinhole loop carries no per-sample work for the distorted case.
pub(crate) trait Coords: Sync {
    /// Sets up `scratch`'s [`Band`] for `map` at the band of rows `y0 ..< y0 + KNOT`
    /// (`y0` a multiple of [`KNOT`]) and the segment of [`BAND_SEGMENT`] output pixels from
    /// `x0`.
    fn prepare_band(&self, _map: &PixelMap, _y0: usize, _x0: usize, _scratch: &mut Scratch) {}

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
    source: &'a SourceLens,
    lens: &'a L,
    /// Whether the lens is evaluated at knots only ([`KNOT`]) and interpolated between
    /// them ([`Projected::new`] checks the interpolation's accuracy).
    interpolate: bool,
}

/// Largest interpolation error (px) [`Projected::new`] accepts at its check points; above
/// it the lens is evaluated at every pixel.
pub(crate) const MAX_INTERPOLATION_ERROR_PX: f32 = 1e-3;

/// Whether the kernel may interpolate the lens of `source` between knots for warps through
/// `maps` into an output of `out_size`: at the midpoints of the intervals at the ends and
/// the middle of the first, middle and last rows (where the field is widest) the cubic is
/// within [`MAX_INTERPOLATION_ERROR_PX`] of the exact projection for every map. False
/// for a strongly distorted lens at a low resolution: the kernel then evaluates the lens
/// at every pixel. Decided once per call of the warps (a few hundred projections).
pub(crate) fn interpolates(
    source: &SourceLens,
    maps: &[PixelMap],
    out_size: (usize, usize),
) -> bool {
    match &source.lens {
        Lens32::KannalaBrandt(l) => Projected::new(source, l, false).interpolates(maps, out_size),
        Lens32::RadTan(l) => Projected::new(source, l, false).interpolates(maps, out_size),
    }
}

impl<'a, L: Project32> Projected<'a, L> {
    /// The coordinates of `lens`, the concrete model of `source.lens`; interpolated
    /// between knots when `interpolate` ([`interpolates`]).
    pub(crate) fn new(source: &'a SourceLens, lens: &'a L, interpolate: bool) -> Self {
        Self {
            source,
            lens,
            interpolate,
        }
    }

    fn interpolates(&self, maps: &[PixelMap], (w, h): (usize, usize)) -> bool {
        w >= 2 * KNOT && maps.iter().all(|map| self.interpolation_ok(map, w, h))
    }

    fn interpolation_ok(&self, map: &PixelMap, w: usize, h: usize) -> bool {
        let m = self.source.ray_matrix(&map.m);
        let last = (w - 1) / KNOT - 1;
        let at = |x: f32, y: f32| {
            let (rx, ry, rz) = ray_at(&m, x, y);
            self.lens.project(rx, ry, rz)
        };
        // The cubic's error at the middle of the interval from `p` along `d` (one knot
        // spacing), `None` where the lens does not see a knot (the kernel evaluates
        // exactly there).
        let cubic_error = |(x, y): (f32, f32), (dx, dy): (f32, f32)| -> Option<f32> {
            let kn = [-1.0f32, 0.0, 1.0, 2.0].map(|j| at(x + j * dx, y + j * dy));
            let (u, v, seen) = at(x + 0.5 * dx, y + 0.5 * dy);
            if !(seen && kn.iter().all(|k| k.2 && k.0.is_finite() && k.1.is_finite())) {
                return None;
            }
            let wt = cubic_weights(0.5);
            let ui: f32 = (0..4).map(|j| wt[j] * kn[j].0).sum();
            let vi: f32 = (0..4).map(|j| wt[j] * kn[j].1).sum();
            Some((ui - u).abs().max((vi - v).abs()))
        };
        let k = KNOT as f32;
        for y in [0, h / 2, h.saturating_sub(1)] {
            for i in [0, last / 2, last] {
                let x0 = (i * KNOT) as f32;
                // Along the row, and across the rows of its band (the banded sweep,
                // [`direct_rows`], interpolates the knots of a row between the band's
                // knot rows): to leading order the errors add.
                let along = cubic_error((x0, y as f32), (k, 0.0));
                let across = cubic_error((x0, (y / KNOT * KNOT) as f32), (0.0, k));
                let err = along.unwrap_or(0.0) + across.unwrap_or(0.0);
                // NaN (a degenerate cubic) refuses too.
                if err.is_nan() || err > MAX_INTERPOLATION_ERROR_PX {
                    return false;
                }
            }
        }
        true
    }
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

impl<L: Project32> Projected<'_, L> {
    /// The source position `(u, v)` of each output pixel `(x0 + k, y)`, `k < len <=
    /// CHUNK`, through ray matrix `m` ([`SourceLens::ray_matrix`]), and whether the lens
    /// sees its ray: `sink(k, u, v, seen)`. Interpolated between knots when
    /// `self.interpolate` (then also called for the pixels of the last interval past
    /// `len`, which the caller does not read), exact otherwise.
    ///
    /// With `band` (holding this chunk's knots, [`Band::column_of`]) the knots of row `y`
    /// come from the cubic through the band's four knot rows; a knot that one of those
    /// rows does not see is projected exactly at `y`.
    #[inline(always)]
    pub(crate) fn for_each_position(
        &self,
        m: &[f32; 9],
        band: Option<&Band>,
        y: usize,
        x0: usize,
        len: usize,
        mut sink: impl FnMut(usize, f32, f32, bool),
    ) {
        let yf = y as f32;
        let (c0, c1, c2) = (m[1] * yf + m[2], m[4] * yf + m[5], m[7] * yf + m[8]);
        let x0 = x0 as i32;
        let len = len.min(CHUNK);
        let exact = |k: usize| {
            let xf = (x0 + k as i32) as f32;
            let (rx, ry, rz) = (m[0] * xf + c0, m[3] * xf + c1, m[6] * xf + c2);
            self.lens.project(rx, ry, rz)
        };
        if !self.interpolate {
            for k in 0..len {
                let (u, v, seen) = exact(k);
                sink(k, u, v, seen);
            }
            return;
        }
        // The knots `x0 + (j - 1) KNOT` of this row: exact projections (an 8-lane loop) or
        // from the band's knot rows ...
        let mut ku = [0.0f32; KNOTS];
        let mut kv = [0.0f32; KNOTS];
        let mut kok = [false; KNOTS];
        let knot = |j: usize| {
            let xf = (x0 + (j as i32 - 1) * KNOT as i32) as f32;
            let (rx, ry, rz) = (m[0] * xf + c0, m[3] * xf + c1, m[6] * xf + c2);
            let (u, v, seen) = self.lens.project(rx, ry, rz);
            (u, v, seen && u.is_finite() && v.is_finite())
        };
        match band.and_then(|b| Some((b, b.column_of(y, x0 as usize)?))) {
            Some((b, c)) => {
                let t = y - b.y0;
                let [a, cw, d] = [WEIGHTS[0][t], WEIGHTS[2][t], WEIGHTS[3][t]];
                let col =
                    |r: &[f32; BAND_KNOTS]| -> [f32; KNOTS] { core::array::from_fn(|j| r[c + j]) };
                let (u0, u1, u2, u3) = (col(&b.u[0]), col(&b.u[1]), col(&b.u[2]), col(&b.u[3]));
                let (v0, v1, v2, v3) = (col(&b.v[0]), col(&b.v[1]), col(&b.v[2]), col(&b.v[3]));
                let mut all = true;
                for j in 0..KNOTS {
                    // Relative to the band's first row, as along a row.
                    ku[j] =
                        u1[j] + (a * (u0[j] - u1[j]) + cw * (u2[j] - u1[j]) + d * (u3[j] - u1[j]));
                    kv[j] =
                        v1[j] + (a * (v0[j] - v1[j]) + cw * (v2[j] - v1[j]) + d * (v3[j] - v1[j]));
                    let seen =
                        b.seen[0][c + j] & b.seen[1][c + j] & b.seen[2][c + j] & b.seen[3][c + j];
                    kok[j] = seen;
                    all &= seen;
                }
                if !all {
                    for j in 0..KNOTS {
                        if !kok[j] {
                            (ku[j], kv[j], kok[j]) = knot(j);
                        }
                    }
                }
            }
            None => {
                // Written out (not through `knot`) so that it stays an 8-lane loop.
                for j in 0..KNOTS {
                    let xf = (x0 + (j as i32 - 1) * KNOT as i32) as f32;
                    let (rx, ry, rz) = (m[0] * xf + c0, m[3] * xf + c1, m[6] * xf + c2);
                    let (u, v, seen) = self.lens.project(rx, ry, rz);
                    ku[j] = u;
                    kv[j] = v;
                    kok[j] = seen && u.is_finite() && v.is_finite();
                }
            }
        }
        // ... and the cubic through the four knots around each interval. Where the lens
        // does not see one of them (the edge of its field) the interval is exact: the
        // field is a convex cone, so a row crosses its edge once, and between two seen
        // knots every pixel is seen.
        for i in 0..len.div_ceil(KNOT) {
            if !(kok[i] && kok[i + 1] && kok[i + 2] && kok[i + 3]) {
                for k in i * KNOT..((i + 1) * KNOT).min(len) {
                    let (u, v, seen) = exact(k);
                    sink(k, u, v, seen);
                }
                continue;
            }
            // Relative to the interval's first knot (the weights sum to 1), so the
            // rounding is that of the few-pixel differences, not of the coordinates.
            let (u1, v1) = (ku[i + 1], kv[i + 1]);
            let (du0, du2, du3) = (ku[i] - u1, ku[i + 2] - u1, ku[i + 3] - u1);
            let (dv0, dv2, dv3) = (kv[i] - v1, kv[i + 2] - v1, kv[i + 3] - v1);
            #[allow(clippy::needless_range_loop)] // `t` indexes three tables and the sink
            for t in 0..KNOT {
                let [a, c, d] = [WEIGHTS[0][t], WEIGHTS[2][t], WEIGHTS[3][t]];
                let u = u1 + (a * du0 + c * du2 + d * du3);
                let v = v1 + (a * dv0 + c * dv2 + d * dv3);
                sink(i * KNOT + t, u, v, true);
            }
        }
    }
}

impl<L: Project32> Projected<'_, L> {
    /// The band's knots ([`Band`]) for `map`: exact projections at its four knot rows.
    #[inline(always)]
    fn fill_band(&self, map: &PixelMap, y0: usize, x0: usize, band: &mut Band) {
        let m = self.source.ray_matrix(&map.m);
        for r in 0..4 {
            let yf = (y0 as i32 + (r as i32 - 1) * KNOT as i32) as f32;
            let (c0, c1, c2) = (m[1] * yf + m[2], m[4] * yf + m[5], m[7] * yf + m[8]);
            for c in 0..BAND_KNOTS {
                let xf = (x0 as i32 + (c as i32 - 1) * KNOT as i32) as f32;
                let (rx, ry, rz) = (m[0] * xf + c0, m[3] * xf + c1, m[6] * xf + c2);
                let (u, v, seen) = self.lens.project(rx, ry, rz);
                band.u[r][c] = u;
                band.v[r][c] = v;
                band.seen[r][c] = seen && u.is_finite() && v.is_finite();
            }
        }
        band.active = true;
        band.y0 = y0;
        band.x0 = x0;
    }
}

impl<L: Project32> Coords for Projected<'_, L> {
    #[inline(always)]
    fn prepare_band(&self, map: &PixelMap, y0: usize, x0: usize, scratch: &mut Scratch) {
        if self.interpolate {
            self.fill_band(map, y0, x0, &mut scratch.band);
        }
    }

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
        let Scratch { pos, band, .. } = scratch;
        self.for_each_position(&m, Some(band), y, x0, len, |k, u, v, seen| {
            // NaN (no ray, a degenerate one) fails every comparison.
            let inside = seen && u >= 0.0 && v >= 0.0 && u <= wm1 && v <= hm1;
            taps(u, v, inside, w, wm2, hm2, k, pos);
        });
    }
}

/// The AVX2 token when this CPU has AVX2 (`pulp`'s safe runtime detection): the taps of
/// a [`WarpSource::packed_rows`] source are then gathered by
/// `embodied_core::gather::bilinear_taps`.
#[derive(Clone, Copy)]
pub(crate) struct Simd(
    #[cfg(target_arch = "x86_64")] pub(crate) Option<pulp::x86::V3>,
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
        ..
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
            let [a, b, c, e] = &mut *taps;
            embodied_core::gather::bilinear_taps(
                v3,
                data,
                w,
                TapIndices {
                    idx: &idx[..len],
                    xs: &xs[..len],
                    ys: &ys[..len],
                    ok: &ok[..len],
                },
                [a, b, c, e],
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
        .min(BAND_SEGMENT);
    // The means packed as `R | G << 8 | B << 16` in a vectorized pass, then stored as
    // bytes (the 3-byte stores do not vectorize).
    let mut packed = [0u32; BAND_SEGMENT];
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
/// by all `sources.len()` frames). Swept in bands of [`KNOT`] rows (aligned to multiples
/// of [`KNOT`] in the whole output, so a task's first and last bands may be partial),
/// each in segments of [`BAND_SEGMENT`] pixels: per segment and source the band's lens
/// knots are prepared once ([`Coords::prepare_band`]; nothing for a pinhole source) and
/// the band's rows accumulated, then the means written. The sums and scratch are set up
/// once per call.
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
    let rows = out.len().min(valid.len()) / w;
    dispatch(
        #[inline(always)]
        || {
            let mut rb = [[0u32; BAND_SEGMENT]; KNOT];
            let mut ga = [[0u32; BAND_SEGMENT]; KNOT];
            let mut scratch = Scratch::new();
            let simd = Simd::detect();
            let mut nvalid = 0;
            let end = y0 + rows;
            let mut y = y0;
            while y < end {
                let band_y0 = y / KNOT * KNOT;
                let n = (band_y0 + KNOT).min(end) - y;
                for sx0 in (0..w).step_by(BAND_SEGMENT) {
                    let len = (w - sx0).min(BAND_SEGMENT);
                    for r in 0..n {
                        rb[r][..len].fill(0);
                        ga[r][..len].fill(0);
                    }
                    for (s, map) in sources.iter().zip(maps) {
                        coords.prepare_band(map, band_y0, sx0, &mut scratch);
                        for r in 0..n {
                            for (ci, (rb, ga)) in rb[r][..len]
                                .chunks_mut(CHUNK)
                                .zip(ga[r][..len].chunks_mut(CHUNK))
                                .enumerate()
                            {
                                accumulate(
                                    simd,
                                    s,
                                    coords,
                                    map,
                                    y + r,
                                    sx0 + ci * CHUNK,
                                    rb,
                                    ga,
                                    &mut scratch,
                                );
                            }
                        }
                    }
                    for r in 0..n {
                        let at = (y + r - y0) * w + sx0;
                        nvalid += write_means(
                            &rb[r][..len],
                            &ga[r][..len],
                            total,
                            &mut out[at..at + len],
                            &mut valid[at..at + len],
                        );
                    }
                }
                y += n;
            }
            nvalid
        },
    )
}

/// Output rows `y0, y0 + 1, ...` of a single warp (5.13) into packed words `R | G << 8 |
/// B << 16 | covered << 24` (0 where not covered), `out` holding whole rows of width `w`;
/// returns the number of covered pixels. Swept in the bands of [`direct_rows`], so the
/// recursive average (5.15) samples exactly where the direct average (5.14) does.
pub(crate) fn warp_rows_packed<S: WarpSource + ?Sized, C: Coords + ?Sized>(
    src: &S,
    coords: &C,
    map: &PixelMap,
    (y0, w): (usize, usize),
    out: &mut [u32],
) -> usize {
    if w == 0 {
        return 0;
    }
    let rows = out.len() / w;
    dispatch(
        #[inline(always)]
        || {
            let mut rb = [0u32; CHUNK];
            let mut ga = [0u32; CHUNK];
            let mut scratch = Scratch::new();
            let simd = Simd::detect();
            let mut n = 0;
            let end = y0 + rows;
            let mut y = y0;
            while y < end {
                // A band of rows, by segments, as `direct_rows` sweeps them.
                let band_y0 = y / KNOT * KNOT;
                let m = (band_y0 + KNOT).min(end) - y;
                for sx0 in (0..w).step_by(BAND_SEGMENT) {
                    let seg = (w - sx0).min(BAND_SEGMENT);
                    coords.prepare_band(map, band_y0, sx0, &mut scratch);
                    for r in 0..m {
                        let at = (y + r - y0) * w + sx0;
                        for (ci, oc) in out[at..at + seg].chunks_mut(CHUNK).enumerate() {
                            let len = oc.len();
                            rb[..len].fill(0);
                            ga[..len].fill(0);
                            accumulate(
                                simd,
                                src,
                                coords,
                                map,
                                y + r,
                                sx0 + ci * CHUNK,
                                &mut rb[..len],
                                &mut ga[..len],
                                &mut scratch,
                            );
                            for (o, (&rb, &ga)) in oc.iter_mut().zip(rb.iter().zip(&ga)) {
                                *o = rb | (ga << 8);
                                n += (ga >> 16) as usize;
                            }
                        }
                    }
                }
                y += m;
            }
            n
        },
    )
}

#[cfg(test)]
mod tests;
