//! Colour to grey levels (Rec. 601 luma).

use super::{GrayImage, Image};

/// Rec. 601 luma of 8-bit RGB, scaled to `[0, 1]`.
#[inline]
pub(super) fn luma601(r: f32, g: f32, b: f32) -> f32 {
    0.299 * r + 0.587 * g + 0.114 * b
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
}
