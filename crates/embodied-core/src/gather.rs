//! The four taps of bilinear samples from a row-major grid of 32-bit cells, eight samples
//! at a time: the gather under every warped-image loop of the workspace (the
//! inverse-compositional pass of `lk-tracker`, the frame average of `amc-stabilize`, the
//! interpolation of [`crate::camera::UndistortMap::apply_into`]).
//!
//! Under a warp close to the identity (small rotations, near-unit scale) eight
//! consecutive samples of an output row fall into one or two adjacent rows of the source
//! and into a few neighbouring columns. [`bilinear_taps`] then loads three rows of 16
//! cells and picks the taps by lane permutes (`vpermd`), instead of 32 scalar loads and
//! stores; other groups, and the tail, take the scalar loads. The taps are the same values
//! either way, so callers get identical results on every CPU.
//!
//! The cells are 32-bit words: `f32` grey levels seen as bits (`bytemuck::cast_slice`)
//! or packed pixels. Everything is safe code: the AVX2 path takes `pulp`'s runtime-detected
//! [`pulp::x86::V3`] token.

/// Indices of `len` bilinear samples into a row-major grid of width `w`: tap column
/// `xs[k]`, tap row `ys[k]`, `idx[k] = ys[k] * w + xs[k]` (the top-left tap), and `ok[k]`
/// all ones where the sample matters (0 elsewhere: such lanes get arbitrary in-grid
/// taps and do not stop a group from taking the fast path).
#[derive(Clone, Copy, Debug)]
pub struct TapIndices<'a> {
    /// Top-left tap, `ys * w + xs`.
    pub idx: &'a [u32],
    /// Tap columns.
    pub xs: &'a [u32],
    /// Tap rows.
    pub ys: &'a [u32],
    /// `u32::MAX` where the sample matters, 0 where its taps may be arbitrary.
    pub ok: &'a [u32],
}

impl TapIndices<'_> {
    /// The number of samples (the shortest of the four slices).
    #[inline(always)]
    pub fn len(&self) -> usize {
        self.idx
            .len()
            .min(self.xs.len())
            .min(self.ys.len())
            .min(self.ok.len())
    }

    /// Whether there are no samples.
    #[inline(always)]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The samples both the indices (`n`) and all four tap arrays have room for.
#[inline(always)]
fn common_len(n: usize, taps: &[&mut [u32]; 4]) -> usize {
    taps.iter().fold(n, |m, t| m.min(t.len()))
}

/// The four taps `(x, y)`, `(x + 1, y)`, `(x, y + 1)`, `(x + 1, y + 1)` of each sample of
/// `at` from the `w`-wide grid `d`, written to `taps[0..4][k]`, by scalar loads. Indices
/// are clamped into `d` (every load is valid; a caller that keeps `idx <= d.len() - w - 2`
/// gets exactly its taps). Nothing is written when `d` is shorter than `w + 2`.
#[inline(always)]
pub fn bilinear_taps_scalar(d: &[u32], w: usize, idx: &[u32], taps: [&mut [u32]; 4]) {
    let n = common_len(idx.len(), &taps);
    let [a, b, c, e] = taps;
    let Some(max) = d.len().checked_sub(w + 2) else {
        return;
    };
    for k in 0..n {
        let i = (idx[k] as usize).min(max);
        let t = &d[i..i + w + 2];
        (a[k], b[k], c[k], e[k]) = (t[0], t[1], t[w], t[w + 1]);
    }
}

/// [`bilinear_taps_scalar`] with the AVX2 fast path (module docs): a group of eight
/// samples whose taps lie in one or two adjacent rows and span at most 15 columns is
/// served by three 16-cell row loads and lane permutes. The values written are the same
/// as the scalar path's.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub fn bilinear_taps(
    simd: pulp::x86::V3,
    d: &[u32],
    w: usize,
    at: TapIndices<'_>,
    taps: [&mut [u32]; 4],
) {
    use core::arch::x86_64::__m256i;
    use pulp::bytemuck::cast;
    let (avx, avx2) = (simd.avx, simd.avx2);
    let len = common_len(at.len(), &taps);
    let [ta, tb, tc, td] = taps;
    let TapIndices { idx, xs, ys, ok } = at;
    let rows = if w >= 16 { d.len() / w } else { 0 };
    let load16 = |r: usize| -> Option<(__m256i, __m256i)> {
        let s = d.get(r..r + 16)?;
        let (lo, hi) = s.split_first_chunk::<8>()?;
        let hi = hi.first_chunk::<8>()?;
        Some((cast(*lo), cast(*hi)))
    };
    // Lane `j` of the 16 cells `(lo, hi)` at offsets `o` (0..16): `vpermd` uses the low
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
    let mut k = 0;
    while k + 8 <= len {
        // Eight consecutive cells of one row (a warp close to a translation): four
        // unaligned 8-cell loads.
        let i0 = idx[k] as usize;
        let consecutive = (0..8).fold(0, |acc, j| {
            acc | (idx[k + j] ^ idx[k].wrapping_add(j as u32))
        }) == 0;
        if consecutive {
            if let (Some(top), Some(bottom)) = (d.get(i0..i0 + 9), d.get(i0 + w..i0 + w + 9)) {
                ta[k..k + 8].copy_from_slice(&top[..8]);
                tb[k..k + 8].copy_from_slice(&top[1..]);
                tc[k..k + 8].copy_from_slice(&bottom[..8]);
                td[k..k + 8].copy_from_slice(&bottom[1..]);
                k += 8;
                continue;
            }
        }
        let fast = rows >= 2 && {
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
            let lower = avx2._mm256_cmpgt_epi32(dy, zero);
            let two_rows = avx2._mm256_movemask_epi8(lower) != 0;
            let rows_needed = if two_rows { 3 } else { 2 };
            if avx2._mm256_movemask_epi8(fits) == -1 && (y0 as usize) + rows_needed <= rows {
                match (load16(r0), load16(r0 + w)) {
                    (Some(row0), Some(row1)) => {
                        let o1 = avx2._mm256_add_epi32(o, one);
                        let (mut a, mut b) = (pick(row0, o), pick(row0, o1));
                        let (mut c, mut e) = (pick(row1, o), pick(row1, o1));
                        let mut loaded = true;
                        if two_rows {
                            if let Some(row2) = load16(r0 + 2 * w) {
                                let (c2, e2) = (pick(row2, o), pick(row2, o1));
                                a = avx2._mm256_blendv_epi8(a, c, lower);
                                b = avx2._mm256_blendv_epi8(b, e, lower);
                                c = avx2._mm256_blendv_epi8(c, c2, lower);
                                e = avx2._mm256_blendv_epi8(e, e2, lower);
                            } else {
                                loaded = false;
                            }
                        }
                        if loaded {
                            for (t, v) in
                                [(&mut *ta, a), (&mut *tb, b), (&mut *tc, c), (&mut *td, e)]
                            {
                                let v: [u32; 8] = cast(v);
                                t[k..k + 8].copy_from_slice(&v);
                            }
                        }
                        loaded
                    }
                    _ => false,
                }
            } else {
                false
            }
        };
        if !fast {
            bilinear_taps_scalar(
                d,
                w,
                &idx[k..k + 8],
                [
                    &mut ta[k..k + 8],
                    &mut tb[k..k + 8],
                    &mut tc[k..k + 8],
                    &mut td[k..k + 8],
                ],
            );
        }
        k += 8;
    }
    if k < len {
        bilinear_taps_scalar(
            d,
            w,
            &idx[k..len],
            [
                &mut ta[k..len],
                &mut tb[k..len],
                &mut tc[k..len],
                &mut td[k..len],
            ],
        );
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// A `w x h` grid whose cell values are their own indices (so a wrong tap is seen).
    fn grid(w: usize, h: usize) -> Vec<u32> {
        (0..(w * h) as u32)
            .map(|i| i.wrapping_mul(2_654_435_761))
            .collect()
    }

    /// Samples along a rotated, scaled row: positions `(x0 + k c s, y0 + k sn s)`.
    fn indices(
        w: usize,
        h: usize,
        x0: f64,
        y0: f64,
        angle: f64,
        scale: f64,
        n: usize,
    ) -> [Vec<u32>; 4] {
        let (mut idx, mut xs, mut ys, mut ok) = (vec![], vec![], vec![], vec![]);
        for k in 0..n {
            let u = x0 + k as f64 * angle.cos() * scale;
            let v = y0 + k as f64 * angle.sin() * scale;
            let x = (u.floor().max(0.0) as usize).min(w - 2);
            let y = (v.floor().max(0.0) as usize).min(h - 2);
            idx.push((y * w + x) as u32);
            xs.push(x as u32);
            ys.push(y as u32);
            // Every fifth sample does not matter.
            ok.push(if k % 5 == 3 { 0 } else { u32::MAX });
        }
        [idx, xs, ys, ok]
    }

    #[test]
    fn scalar_taps_are_the_four_neighbours() {
        let (w, h) = (20, 10);
        let d = grid(w, h);
        let idx = [0u32, 5 * 20 + 7, (h as u32 - 2) * 20 + 18];
        let mut t = [[0u32; 3]; 4];
        let [a, b, c, e] = &mut t;
        bilinear_taps_scalar(&d, w, &idx, [a, b, c, e]);
        for (k, &i) in idx.iter().enumerate() {
            let i = i as usize;
            assert_eq!(
                [t[0][k], t[1][k], t[2][k], t[3][k]],
                [d[i], d[i + 1], d[i + w], d[i + w + 1]]
            );
        }
    }

    /// The fast path must write what the scalar loads write, wherever the sample
    /// matters, for groups that take it (small angles), groups that do not (steep
    /// angles, large scales, the grid's last rows and columns) and a ragged tail.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn fast_path_equals_the_scalar_loads() {
        let Some(simd) = pulp::x86::V3::try_new() else {
            return;
        };
        let (w, h) = (96, 40);
        let d = grid(w, h);
        let mut checked = 0;
        for &(x0, y0) in &[
            (0.0, 0.0),
            (3.3, 7.8),
            (60.2, 37.5),
            (80.9, 1.2),
            (40.0, 38.9),
        ] {
            for &angle in &[0.0f64, 0.05, -0.1, 0.14, 0.3, 1.0, 3.0] {
                for &scale in &[1.0, 0.9, 1.7, 2.5] {
                    let n = 61;
                    let [idx, xs, ys, ok] = indices(w, h, x0, y0, angle, scale, n);
                    let mut fast = [vec![0u32; n], vec![0u32; n], vec![0u32; n], vec![0u32; n]];
                    let mut slow = fast.clone();
                    let at = TapIndices {
                        idx: &idx,
                        xs: &xs,
                        ys: &ys,
                        ok: &ok,
                    };
                    let [a, b, c, e] = &mut fast;
                    bilinear_taps(simd, &d, w, at, [a, b, c, e]);
                    let [a, b, c, e] = &mut slow;
                    bilinear_taps_scalar(&d, w, &idx, [a, b, c, e]);
                    for k in (0..n).filter(|&k| ok[k] != 0) {
                        for t in 0..4 {
                            assert_eq!(
                                fast[t][k], slow[t][k],
                                "tap {t} of sample {k} at ({x0}, {y0}), angle {angle}, scale {scale}"
                            );
                        }
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 5000);
    }
}
