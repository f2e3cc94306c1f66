//! Image gradients: Sobel and central differences, border replicated.

use super::{GrayImage, Image};

/// The three rows `(y - 1, y, y + 1)` and columns `(x - 1, x, x + 1)` around a pixel,
/// border replicated.
struct Neighbourhood<'a> {
    rm: &'a [f32],
    r0: &'a [f32],
    rp: &'a [f32],
    xm: usize,
    x: usize,
    xp: usize,
}

impl Image<f32> {
    /// Sobel gradients `(gx, gy)` in intensity per pixel, border replicated.
    ///
    /// The 3x3 Sobel kernels are scaled by 1/8, so on a linear ramp `a x + b y + c` the
    /// result is exactly `(a, b)` away from the border (within one pixel of the border the
    /// replicated edge bends the ramp and the estimate is smaller).
    pub fn sobel(&self) -> (GrayImage, GrayImage) {
        self.gradients_with(Self::sobel_into)
    }

    /// [`sobel`](Self::sobel) into caller-provided `gx`, `gy` (resized to this image's size
    /// if they differ). Allocates nothing when the sizes already match.
    pub fn sobel_into(&self, gx: &mut GrayImage, gy: &mut GrayImage) {
        self.stencil_into(gx, gy, |n| {
            let Neighbourhood {
                rm,
                r0,
                rp,
                xm,
                x,
                xp,
            } = n;
            let dxm = rm[xp] - rm[xm];
            let dx0 = r0[xp] - r0[xm];
            let dxp = rp[xp] - rp[xm];
            let sp = rp[xm] + 2.0 * rp[x] + rp[xp];
            let sm = rm[xm] + 2.0 * rm[x] + rm[xp];
            ((dxm + 2.0 * dx0 + dxp) * 0.125, (sp - sm) * 0.125)
        });
    }

    /// Central-difference gradients `(gx, gy)` in intensity per pixel:
    /// `gx(x, y) = (I(x+1, y) - I(x-1, y)) / 2`, border replicated (so on the first column
    /// `gx = (I(1, y) - I(0, y)) / 2`, and 0 on a one-column image). Exact on linear ramps
    /// away from the border; error `O(h^2)` (`f''' / 6`) on smooth images.
    pub fn central_differences(&self) -> (GrayImage, GrayImage) {
        self.gradients_with(Self::central_differences_into)
    }

    /// [`central_differences`](Self::central_differences) into caller-provided `gx`, `gy`
    /// (resized if they differ). Allocates nothing when the sizes already match.
    pub fn central_differences_into(&self, gx: &mut GrayImage, gy: &mut GrayImage) {
        self.stencil_into(gx, gy, |n| {
            (
                0.5 * (n.r0[n.xp] - n.r0[n.xm]),
                0.5 * (n.rp[n.x] - n.rm[n.x]),
            )
        });
    }

    /// Fresh `(gx, gy)` images filled by `into`.
    fn gradients_with(
        &self,
        into: fn(&Self, &mut GrayImage, &mut GrayImage),
    ) -> (GrayImage, GrayImage) {
        let mut gx = self.same_shape_zeros();
        let mut gy = self.same_shape_zeros();
        into(self, &mut gx, &mut gy);
        (gx, gy)
    }

    /// `(gx, gy)[x, y] = stencil(3x3 neighbourhood of (x, y))`, border replicated.
    fn stencil_into(
        &self,
        gx: &mut GrayImage,
        gy: &mut GrayImage,
        stencil: impl Fn(Neighbourhood<'_>) -> (f32, f32),
    ) {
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
                (gxr[x], gyr[x]) = stencil(Neighbourhood {
                    rm,
                    r0,
                    rp,
                    xm,
                    x,
                    xp,
                });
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
}
