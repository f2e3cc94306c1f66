//! Image gradients: Sobel and central differences, border replicated.

use super::{GrayImage, Image};

impl Image<f32> {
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
}
