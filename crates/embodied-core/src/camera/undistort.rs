//! [`UndistortMap`]: the per-pixel resampling table from one camera into another.

use nalgebra::{Rotation3, Vector2};

use super::Camera;
use crate::error::check_len;
use crate::image::Image;
use crate::{Error, Result};

/// Distance (pixels) outside the source border that [`UndistortMap::apply`] treats as
/// rounding.
const BORDER_SLACK_PX: f32 = 1e-3;

/// A per-pixel lookup table for resampling a source image into a target camera, like
/// OpenCV's `initUndistortRectifyMap`: entry `y * width + x` holds the source pixel
/// `[u, v]` (f32) seen by target pixel `(x, y)`, or `[NaN, NaN]` where the target ray has
/// no source pixel (not unprojectable in the target, or not projectable in the source).
/// Source pixels outside the source image are kept; the sampler decides about borders.
#[derive(Debug, Clone)]
pub struct UndistortMap {
    width: usize,
    height: usize,
    source_width: usize,
    source_height: usize,
    map: Vec<[f32; 2]>,
    /// The `u` and the `v` of every entry, as two planes (vectorized lookups).
    planes: (Vec<f32>, Vec<f32>),
    /// The bilinear taps of every entry in the source image, built by the first
    /// [`UndistortMap::apply_into`] (the map is fixed, so each frame only interpolates).
    taps: std::sync::OnceLock<SourceTaps>,
}

/// Equal when the tables are (the tap cache is a function of them).
impl PartialEq for UndistortMap {
    fn eq(&self, other: &Self) -> bool {
        (
            self.width,
            self.height,
            self.source_width,
            self.source_height,
        ) == (
            other.width,
            other.height,
            other.source_width,
            other.source_height,
        ) && self.map == other.map
    }
}

/// [`UndistortMap`]'s tap cache, one entry per target pixel in planes (so that
/// [`crate::gather::bilinear_taps`] and the interpolation run 8 lanes wide): the top-left
/// source pixel `idx = ys * w + xs`, the bilinear fractions `fx`, `fy` as
/// [`Image::sample_bilinear`] computes them (same cell choice on the last row and column,
/// same operation order, so the same values bit for bit), and `ok` all ones where the
/// entry samples the source (0 where it samples nothing: `idx`, `xs`, `ys` are then 0).
#[derive(Debug, Clone, Default)]
struct SourceTaps {
    idx: Vec<u32>,
    xs: Vec<u32>,
    ys: Vec<u32>,
    ok: Vec<u32>,
    fx: Vec<f32>,
    fy: Vec<f32>,
}

/// The interpolation of [`UndistortMap::apply_into`] for a source at least 2 x 2
/// pixels: taps gathered per block of [`UNDISTORT_BLOCK`] outputs, then
/// `lerp(lerp(p00, p10, fx), lerp(p01, p11, fx), fy)` (the order of
/// [`Image::sample_bilinear`]) or `fill`, in a `pulp` dispatch so that it vectorizes.
struct UndistortOp<'a> {
    taps: &'a SourceTaps,
    /// The source's grey levels as bits.
    source: &'a [u32],
    source_width: usize,
    fill: f32,
    out: &'a mut [f32],
}

/// Outputs per block of [`UndistortOp`] (its tap arrays stay on the stack).
const UNDISTORT_BLOCK: usize = 64;

impl pulp::WithSimd for UndistortOp<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let Self {
            taps,
            source,
            source_width: w,
            fill,
            out,
        } = self;
        #[cfg(target_arch = "x86_64")]
        let v3 = pulp::x86::V3::try_new();
        let mut t = [[0u32; UNDISTORT_BLOCK]; 4];
        let lerp = |a: f32, b: f32, t: f32| a + t * (b - a);
        for (b, o) in out.chunks_mut(UNDISTORT_BLOCK).enumerate() {
            let r = b * UNDISTORT_BLOCK..b * UNDISTORT_BLOCK + o.len();
            let (Some(idx), Some(xs), Some(ys), Some(ok), Some(fx), Some(fy)) = (
                taps.idx.get(r.clone()),
                taps.xs.get(r.clone()),
                taps.ys.get(r.clone()),
                taps.ok.get(r.clone()),
                taps.fx.get(r.clone()),
                taps.fy.get(r),
            ) else {
                return;
            };
            let n = o.len();
            let [t00, t10, t01, t11] = &mut t;
            let dst = [&mut t00[..n], &mut t10[..n], &mut t01[..n], &mut t11[..n]];
            #[cfg(target_arch = "x86_64")]
            match v3 {
                Some(v3) => crate::gather::bilinear_taps(
                    v3,
                    source,
                    w,
                    crate::gather::TapIndices { idx, xs, ys, ok },
                    dst,
                ),
                None => crate::gather::bilinear_taps_scalar(source, w, idx, dst),
            }
            #[cfg(not(target_arch = "x86_64"))]
            {
                let _ = (xs, ys);
                crate::gather::bilinear_taps_scalar(source, w, idx, dst);
            }
            let [t00, t10, t01, t11] = &t;
            let p = t00.iter().zip(t10).zip(t01.iter().zip(t11));
            let w = fx.iter().zip(fy).zip(ok);
            for (o, (((&p00, &p10), (&p01, &p11)), ((&fx, &fy), &ok))) in o.iter_mut().zip(p.zip(w))
            {
                let f = f32::from_bits;
                let top = lerp(f(p00), f(p10), fx);
                let bottom = lerp(f(p01), f(p11), fx);
                let v = lerp(top, bottom, fy);
                *o = if ok != 0 { v } else { fill };
            }
        }
    }
}

impl UndistortMap {
    /// The map from `target` pixels to `source` pixels.
    ///
    /// For each target pixel: unproject it in `target` to a ray, rotate it into the source
    /// frame by `target_from_source^T` (identity when `None`; `target_from_source` takes
    /// source-frame directions to target-frame directions, OpenCV's rectification `R`),
    /// and project it with `source`. Any model is allowed on either side; the usual target
    /// is a pinhole ([`Camera::pinhole_with_hfov`]).
    ///
    /// # Errors
    /// [`Error::NonFinite`] when the rotation has a non-finite entry;
    /// [`Error::InvalidArgument`] when the target has more pixels than memory can index.
    pub fn new(
        source: &Camera,
        target: &Camera,
        target_from_source: Option<&Rotation3<f64>>,
    ) -> Result<Self> {
        let source_from_target = match target_from_source {
            Some(r) => {
                if let Some(index) = r.matrix().iter().position(|c| !c.is_finite()) {
                    return Err(Error::NonFinite {
                        what: "target_from_source",
                        index,
                    });
                }
                Some(r.inverse())
            }
            None => None,
        };
        let (width, height) = (target.width(), target.height());
        let n = width
            .checked_mul(height)
            .ok_or_else(|| Error::invalid("target", "image size overflows usize"))?;
        let mut map = Vec::with_capacity(n);
        for y in 0..height {
            for x in 0..width {
                let px = Vector2::new(x as f64, y as f64);
                let source_px = target.unproject(&px).and_then(|ray| {
                    let ray = match &source_from_target {
                        Some(r) => r * ray,
                        None => ray,
                    };
                    source.project(&ray)
                });
                map.push(match source_px {
                    Ok(s) => [s.x as f32, s.y as f32],
                    Err(_) => [f32::NAN, f32::NAN],
                });
            }
        }
        let planes = map.iter().map(|&[u, v]| (u, v)).unzip();
        Ok(Self {
            width,
            height,
            source_width: source.width(),
            source_height: source.height(),
            map,
            planes,
            taps: std::sync::OnceLock::new(),
        })
    }

    /// Target image width (pixels).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Target image height (pixels).
    pub fn height(&self) -> usize {
        self.height
    }

    /// The size `(width, height)` of the source camera the map reads from.
    pub fn source_dimensions(&self) -> (usize, usize) {
        (self.source_width, self.source_height)
    }

    /// The entries, row-major (`y * width + x`).
    pub fn map(&self) -> &[[f32; 2]] {
        &self.map
    }

    /// The entries as two row-major planes, `(all u, all v)`: the same values as
    /// [`UndistortMap::map`] in the layout of vectorized lookups (eight neighbouring
    /// entries of one coordinate in one vector).
    pub fn planes(&self) -> (&[f32], &[f32]) {
        (&self.planes.0, &self.planes.1)
    }

    /// The source pixel of target pixel `(x, y)`, or `None` outside the target or where
    /// the ray has no source pixel.
    pub fn get(&self, x: usize, y: usize) -> Option<[f32; 2]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        self.map
            .get(y * self.width + x)
            .copied()
            .filter(|[u, v]| u.is_finite() && v.is_finite())
    }

    /// The number of entries that have a source pixel (not NaN).
    pub fn valid_count(&self) -> usize {
        self.map
            .iter()
            .filter(|[u, v]| u.is_finite() && v.is_finite())
            .count()
    }

    /// Resamples a source image into the target camera: pixel `(x, y)` of the result is the
    /// bilinear sample ([`Image::sample_bilinear`]) of `source` at the map entry, or `fill`
    /// where the entry is NaN or falls outside `[0, w - 1] x [0, h - 1]` of the source
    /// (entries within 1e-3 px outside that border are f32 rounding and are clamped onto it).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] when `source` is not the size of the source camera the
    /// map was built for.
    pub fn apply(&self, source: &Image<f32>, fill: f32) -> Result<Image<f32>> {
        let mut out = Image::new(self.width, self.height, fill)?;
        self.apply_into(source, fill, &mut out)?;
        Ok(out)
    }

    /// [`UndistortMap::apply`] into a caller-provided `width x height` image; allocates
    /// nothing.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] when `source` is not the size of the map's source
    /// camera or `out` is not the size of its target.
    pub fn apply_into(&self, source: &Image<f32>, fill: f32, out: &mut Image<f32>) -> Result<()> {
        check_len("source image width", self.source_width, source.width())?;
        check_len("source image height", self.source_height, source.height())?;
        check_len("output image width", self.width, out.width())?;
        check_len("output image height", self.height, out.height())?;
        let (sw, sh) = (self.source_width, self.source_height);
        let taps = self.taps.get_or_init(|| self.source_taps());
        let d = source.as_slice();
        if sw >= 2 && sh >= 2 {
            pulp::Arch::new().dispatch(UndistortOp {
                taps,
                source: pulp::bytemuck::cast_slice(d),
                source_width: sw,
                fill,
                out: out.as_mut_slice(),
            });
            return Ok(());
        }
        // A 1-pixel-wide or -high source: as `Image::sample_bilinear` (a degenerate tap
        // step of 0 along the missing axis).
        let (dx, dy) = (usize::from(sw > 1), if sh > 1 { sw } else { 0 });
        let Some(max) = d.len().checked_sub(dx + dy + 1) else {
            out.as_mut_slice().fill(fill);
            return Ok(());
        };
        let lerp = |a: f32, b: f32, t: f32| a + t * (b - a);
        let entries = taps
            .idx
            .iter()
            .zip(&taps.ok)
            .zip(taps.fx.iter().zip(&taps.fy));
        for (o, ((&i00, &ok), (&fx, &fy))) in out.as_mut_slice().iter_mut().zip(entries) {
            *o = if ok == 0 {
                fill
            } else {
                let i = (i00 as usize).min(max);
                let s = &d[i..=i + dx + dy];
                let top = lerp(s[0], s[dx], fx);
                let bottom = lerp(s[dy], s[dy + dx], fx);
                lerp(top, bottom, fy)
            };
        }
        Ok(())
    }

    /// The tap cache: for each entry, the cell and fractions of
    /// [`Image::sample_bilinear`] at the entry, entries up to `BORDER_SLACK_PX` outside
    /// the border clamped onto it (they are f32 rounding: an identity map's last column
    /// is 639.00006, not 639); `u32::MAX` where the entry is NaN or outside the source.
    fn source_taps(&self) -> SourceTaps {
        let (sw, sh) = (self.source_width, self.source_height);
        let (max_u, max_v) = (sw.saturating_sub(1) as f32, sh.saturating_sub(1) as f32);
        let clamp = |c: f32, max: f32| {
            if (-BORDER_SLACK_PX..=max + BORDER_SLACK_PX).contains(&c) {
                c.clamp(0.0, max)
            } else {
                c
            }
        };
        let mut t = SourceTaps::default();
        for &[u, v] in &self.map {
            let (x, y) = (clamp(u, max_u), clamp(v, max_v));
            let x0 = (x as usize).min(sw.saturating_sub(2));
            let y0 = (y as usize).min(sh.saturating_sub(2));
            // Written so that NaN fails the test.
            let inside = x >= 0.0 && x <= max_u && y >= 0.0 && y <= max_v;
            let entry = match (inside, u32::try_from(y0 * sw + x0)) {
                (true, Ok(i00)) if i00 != u32::MAX => {
                    Some((i00, x0, y0, x - x0 as f32, y - y0 as f32))
                }
                _ => None,
            };
            let (i00, x0, y0, fx, fy, ok) = match entry {
                // `x0 <= i00` and `y0 <= i00` when the sample is valid, so both fit u32.
                Some((i00, x0, y0, fx, fy)) => (i00, x0 as u32, y0 as u32, fx, fy, u32::MAX),
                None => (0, 0, 0, 0.0, 0.0, 0),
            };
            t.idx.push(i00);
            t.xs.push(x0);
            t.ys.push(y0);
            t.ok.push(ok);
            t.fx.push(fx);
            t.fy.push(fy);
        }
        t
    }
}
