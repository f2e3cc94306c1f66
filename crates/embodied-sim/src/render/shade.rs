//! Shading: the colour of a span of rays that hit the same plane, by an `f32` bilinear
//! texture fetch (coordinates clamped as [`crate::Plane::shade`], no bounds panics), as
//! grey Rec. 601 luma or linear RGB.

use crate::scene::{Material, Scene};

/// Rec. 601 luma weights.
const LUMA: [f32; 3] = [0.299, 0.587, 0.114];

fn luma(c: [f32; 3]) -> f32 {
    LUMA[0] * c[0] + LUMA[1] * c[1] + LUMA[2] * c[2]
}

#[inline]
fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + t * (b - a)
}

/// Bilinear lookup geometry of a `w x h` texture (as [`crate::Plane::shade`]: texel
/// coordinates clamped to `[0, w - 1] x [0, h - 1]`, the last cell reused on the border).
#[derive(Clone, Copy)]
struct Taps {
    w: usize,
    u_max: f32,
    v_max: f32,
    x0_max: i32,
    y0_max: i32,
    dx: usize,
    dy: usize,
}

impl Taps {
    fn new(w: usize, h: usize) -> Self {
        let to_i32 = |x: usize| i32::try_from(x).unwrap_or(i32::MAX);
        Self {
            w,
            // The cell rounding of `at` needs coordinates below 2^22: textures wider or
            // taller than 4 million texels are sampled up to texel 4 million only.
            u_max: w.saturating_sub(1).min(4_000_000) as f32,
            v_max: h.saturating_sub(1).min(4_000_000) as f32,
            x0_max: to_i32(w.saturating_sub(2)),
            y0_max: to_i32(h.saturating_sub(2)),
            dx: usize::from(w > 1),
            dy: if h > 1 { w } else { 0 },
        }
    }

    /// Whether the texture has at least 2 x 2 texels (the fast path's case).
    fn full(&self) -> bool {
        self.dx == 1 && self.dy == self.w
    }

    /// Index of the top-left texel and the fractions at `(u, v)`.
    ///
    /// The cell is found by rounding `u - 0.5` to the nearest integer with the
    /// `1.5 * 2^23` trick (cheaper than a saturating float-to-int conversion); at a tie
    /// this may pick the neighbouring cell with fraction 0 or 1, which interpolates to the
    /// same value.
    #[inline]
    fn at(&self, u: f32, v: f32) -> (usize, f32, f32) {
        const MAGIC: f32 = 12_582_912.0; // 1.5 * 2^23
        let u = u.max(0.0).min(self.u_max);
        let v = v.max(0.0).min(self.v_max);
        let cell = |x: f32, max: i32| {
            // For |y| < 2^22, y + 1.5 * 2^23 lies in [2^23, 2^24), where floats are the
            // integers: its mantissa is 2^22 + round(y).
            let r = ((x - 0.5 + MAGIC).to_bits() & 0x007f_ffff) as i32 - 0x0040_0000;
            r.min(max).max(0)
        };
        let x0 = cell(u, self.x0_max);
        let y0 = cell(v, self.y0_max);
        (
            y0 as usize * self.w + x0 as usize,
            u - x0 as f32,
            v - y0 as f32,
        )
    }

    /// The four texels at top-left index `i` (any texture size; 0 outside the data).
    #[inline]
    fn quad<T: Copy + Default>(&self, d: &[T], i: usize) -> [T; 4] {
        let at = |j: usize| d.get(j).copied().unwrap_or_default();
        [
            at(i),
            at(i + self.dx),
            at(i + self.dy),
            at(i + self.dy + self.dx),
        ]
    }

    /// The four texels at top-left index `i` of a texture of at least 2 x 2 texels.
    #[inline]
    fn quad_full<T: Copy + Default>(&self, d: &[T], i: usize) -> [T; 4] {
        let w = self.w;
        match i.checked_add(w + 2).and_then(|end| d.get(i..end)) {
            Some(q) if q.len() == w + 2 => [q[0], q[1], q[w], q[w + 1]],
            _ => [T::default(); 4],
        }
    }
}

#[inline]
fn bilerp(q: [f32; 4], fx: f32, fy: f32) -> f32 {
    lerp(lerp(q[0], q[1], fx), lerp(q[2], q[3], fx), fy)
}

/// Colours of a span of rays that all hit plane `k` (or nothing, `k ==` [`NO_HIT`](super::intersect::NO_HIT)), into
/// `out` (per ray: grey luma, or linear RGB when `RGB`).
#[inline]
pub(crate) fn shade_span<const RGB: bool>(
    scene: &Scene,
    k: f32,
    us: &[f32],
    vs: &[f32],
    out: &mut [f32],
) {
    let ch = if RGB { 3 } else { 1 };
    let emit = |out: &mut [f32], c: [f32; 3]| {
        if RGB {
            for o in out.chunks_exact_mut(3) {
                o.copy_from_slice(&c);
            }
        } else {
            out.fill(luma(c));
        }
    };
    let plane = if k >= 0.0 {
        scene.planes().get(k as usize)
    } else {
        None
    };
    let Some(plane) = plane else {
        emit(out, scene.background());
        return;
    };
    let luma_sum = LUMA[0] + LUMA[1] + LUMA[2];
    match plane.material() {
        Material::Flat { rgb } => emit(out, *rgb),
        Material::GrayTexture { image, .. } => {
            let t = Taps::new(image.width(), image.height());
            let d = image.as_slice();
            let rays = us.iter().zip(vs).zip(out.chunks_exact_mut(ch));
            let put = |o: &mut [f32], g: f32| {
                if RGB {
                    o.fill(g);
                } else {
                    o[0] = luma_sum * g;
                }
            };
            if t.full() {
                for ((&u, &v), o) in rays {
                    let (i, fx, fy) = t.at(u, v);
                    put(o, bilerp(t.quad_full(d, i), fx, fy));
                }
            } else {
                for ((&u, &v), o) in rays {
                    let (i, fx, fy) = t.at(u, v);
                    put(o, bilerp(t.quad(d, i), fx, fy));
                }
            }
        }
        Material::RgbTexture { image, .. } => {
            let t = Taps::new(image.width(), image.height());
            let d = image.as_slice();
            for ((&u, &v), o) in us.iter().zip(vs).zip(out.chunks_exact_mut(ch)) {
                let (i, fx, fy) = t.at(u, v);
                let q = if t.full() {
                    t.quad_full(d, i)
                } else {
                    t.quad(d, i)
                };
                let c = [0, 1, 2].map(|c| bilerp(q.map(|p| f32::from(p[c])), fx, fy) / 255.0);
                if RGB {
                    o.copy_from_slice(&c);
                } else {
                    o[0] = luma(c);
                }
            }
        }
    }
}
