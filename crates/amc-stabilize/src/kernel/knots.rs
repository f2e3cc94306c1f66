//! The interpolated lens of the distorted-source kernel: exact projections at knots every
//! [`KNOT`] pixels along rows and in bands of [`KNOT`] rows, cubic Lagrange weights between.

use super::CHUNK;

/// Knot spacing (output pixels) of the interpolated lens: the exact projection at every
/// `KNOT`-th pixel of a row, cubic Lagrange interpolation through the four nearest knots
/// in between. The error of the cubic grows as `KNOT^4` times the fourth derivative of
/// the pixel map along the row; for the benchmark's fisheye it is 2e-4 px at the
/// processing resolution (focal 140 px) and 1e-6 px at 720p, against 2e-3 px of the
/// kernel's 1/256 weight quantization.
pub(crate) const KNOT: usize = 8;
/// Knots per chunk: one before, `CHUNK / KNOT + 1` covering it, one after (the cubic of
/// interval `i` uses knots `i - 1 ..= i + 2`), padded to two 8-lane vectors.
pub(super) const KNOTS: usize = 16;
const _: () = assert!(CHUNK % KNOT == 0 && CHUNK / KNOT + 3 <= KNOTS);
/// Output pixels per segment of a band ([`Band`]): the sums of a band's [`KNOT`] rows
/// over one segment stay in L1 (16 KB).
pub(crate) const BAND_SEGMENT: usize = 256;
/// Knot columns of a band: those of its last chunk's window end at
/// `BAND_SEGMENT / KNOT + KNOTS - CHUNK / KNOT`.
pub(super) const BAND_KNOTS: usize = BAND_SEGMENT / KNOT + KNOTS - CHUNK / KNOT;
const _: () = assert!(BAND_SEGMENT % CHUNK == 0 && BAND_KNOTS % 8 == 0);

/// The lens knots of one source map around one band of [`KNOT`] output rows and one
/// segment of [`BAND_SEGMENT`] pixels: the exact projections at rows `y0 + (r - 1) KNOT`,
/// `r < 4`, and columns `x0 + (c - 1) KNOT`, `c < BAND_KNOTS`. A row of the band takes
/// its knots from the cubic through these four rows (the same Lagrange weights as along
/// a row), so the lens is evaluated at 4 rows per 8 instead of at every row, in one long
/// independent loop instead of two vectors per chunk.
pub(crate) struct Band {
    pub(super) active: bool,
    pub(super) y0: usize,
    pub(super) x0: usize,
    pub(super) u: [[f32; BAND_KNOTS]; 4],
    pub(super) v: [[f32; BAND_KNOTS]; 4],
    pub(super) seen: [[bool; BAND_KNOTS]; 4],
}

impl Band {
    /// An inactive band (no knots yet).
    #[inline(always)]
    pub(super) fn new() -> Self {
        Self {
            active: false,
            y0: 0,
            x0: 0,
            u: [[0.0; BAND_KNOTS]; 4],
            v: [[0.0; BAND_KNOTS]; 4],
            seen: [[false; BAND_KNOTS]; 4],
        }
    }

    /// The first knot column of the chunk of output pixels `(x0 .., y)` when this band
    /// holds its knots.
    #[inline(always)]
    pub(super) fn column_of(&self, y: usize, x0: usize) -> Option<usize> {
        let dx = x0.checked_sub(self.x0)?;
        let inside = self.active
            && y >= self.y0
            && y < self.y0 + KNOT
            && dx % KNOT == 0
            && dx / KNOT + KNOTS <= BAND_KNOTS;
        inside.then_some(dx / KNOT)
    }
}
/// Cubic Lagrange weights of the knots at `-1, 0, 1, 2` (in knot spacings) for the
/// position `t` in `[0, 1)`.
#[inline(always)]
pub(super) fn cubic_weights(t: f32) -> [f32; 4] {
    [
        -t * (t - 1.0) * (t - 2.0) / 6.0,
        (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0,
        -(t + 1.0) * t * (t - 2.0) / 2.0,
        (t + 1.0) * t * (t - 1.0) / 6.0,
    ]
}

/// [`cubic_weights`] at the pixels `t = k / KNOT` of an interval, by weight then pixel.
const fn weight_table() -> [[f32; KNOT]; 4] {
    let mut w = [[0.0; KNOT]; 4];
    let mut k = 0;
    while k < KNOT {
        let t = k as f32 / KNOT as f32;
        w[0][k] = -t * (t - 1.0) * (t - 2.0) / 6.0;
        w[1][k] = (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0;
        w[2][k] = -(t + 1.0) * t * (t - 2.0) / 2.0;
        w[3][k] = (t + 1.0) * t * (t - 1.0) / 6.0;
        k += 1;
    }
    w
}
pub(super) const WEIGHTS: [[f32; KNOT]; 4] = weight_table();
