//! Bilinear sampling with pixel centres on integer coordinates, reporting the border.

use super::Image;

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
}

impl Image<[u8; 3]> {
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
}
