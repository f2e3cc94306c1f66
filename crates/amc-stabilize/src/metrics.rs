//! The image and stabilization quality metrics of section 5.4.2.
//!
//! Intensities are in `[0, 1]` (bytes / 255). Gradients are 3x3 Sobel scaled by 1/8
//! (`embodied_core::image::Image::sobel`, intensity per pixel: exact on linear ramps).
//! Pixels on the image border, and pixels whose 3x3 neighbourhood holds an invalid pixel,
//! are excluded from the gradient-based metrics.
//!
//! | metric | definition | function |
//! | --- | --- | --- |
//! | `ΔI_j` RMS | RMS over valid pixels and the 3 channels of `I_j - I_{j-1}` | [`rms_difference`] |
//! | NF RMS (5.16) | `n(p) = -I_t ∇I / ‖∇I‖²`, RMS of `‖n‖ = |I_t| / ‖∇I‖` (px) over pixels with `‖∇I‖ >= 15/255`; grey levels, `∇I` the mean of both frames' Sobel gradients | [`normal_flow_rms`] |
//! | sharpness | RMS over valid pixels of `sqrt(gx² + gy²)` taken over the 3 channels: `sqrt(mean_{p,c} gx² + gy²)` | [`sharpness`] |
//! | valid pixels | fraction of pixels covered by every averaged frame | [`valid_fraction`] |
//! | ω RMS | per frame `|log(R_{j-1}^T R_j)| fps` (deg/s), RMS over the sequence | [`angular_velocity_rms_dps`] |
//!
//! Ambiguity: the dissertation does not say whether its Sobel gradients were scaled; with
//! OpenCV's unscaled kernel (8x larger) the 15/255 threshold would discard fewer pixels
//! and the normal flow would be 8x smaller. We use the scaled gradient, so normal flow is
//! in true pixels per frame.

use embodied_core::image::{GrayImage, Image, RgbImage};
use embodied_core::so3;
use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// Pixels with a gradient magnitude below this (intensity per pixel) are discarded from
/// the normal flow (5.4.2: 15/255).
pub const NORMAL_FLOW_MIN_GRADIENT: f32 = 15.0 / 255.0;

fn check_mask(what: &'static str, size: (usize, usize), mask: Option<&Image<u8>>) -> Result<()> {
    if let Some(m) = mask {
        Error::check_size(what, size, m.dimensions())?;
    }
    Ok(())
}

fn no_pixels(what: &'static str) -> Error {
    Error::invalid(
        what,
        "no valid pixels to measure; check the valid mask (all zero?) and the image size (at least 3 x 3 for gradients)",
    )
}

/// Whether the 3x3 neighbourhood of interior pixel `(x, y)` is valid in `mask`.
#[inline]
fn neighbourhood_valid(mask: Option<&Image<u8>>, x: usize, y: usize) -> bool {
    match mask {
        None => true,
        Some(m) => {
            let w = m.width();
            let d = m.as_slice();
            (y - 1..=y + 1).all(|yy| (x - 1..=x + 1).all(|xx| d[yy * w + xx] != 0))
        }
    }
}

/// RMS difference of two images over the pixels where `valid` is nonzero (all pixels when
/// `None`) and the three channels, in intensity units `[0, 1]` (5.4.2).
///
/// # Errors
/// [`Error::FrameSize`] on different sizes; [`Error::InvalidParameter`] when no pixel is
/// valid.
pub fn rms_difference(a: &RgbImage, b: &RgbImage, valid: Option<&Image<u8>>) -> Result<f64> {
    Error::check_size("second image", a.dimensions(), b.dimensions())?;
    check_mask("valid mask", a.dimensions(), valid)?;
    let mut sum = 0.0f64;
    let mut n = 0usize;
    for (i, (pa, pb)) in a.as_slice().iter().zip(b.as_slice()).enumerate() {
        if valid.is_some_and(|m| m.as_slice()[i] == 0) {
            continue;
        }
        for c in 0..3 {
            let d = f64::from(pa[c]) - f64::from(pb[c]);
            sum += d * d;
        }
        n += 3;
    }
    if n == 0 {
        return Err(no_pixels("valid"));
    }
    Ok((sum / n as f64).sqrt() / 255.0)
}

/// Reusable buffers of the gradient metrics.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    g0: Option<(GrayImage, GrayImage)>,
    g1: Option<(GrayImage, GrayImage)>,
    gray0: Option<GrayImage>,
    gray1: Option<GrayImage>,
    chan: Option<GrayImage>,
}

fn sobel_slot<'a>(
    img: &GrayImage,
    slot: &'a mut Option<(GrayImage, GrayImage)>,
) -> &'a (GrayImage, GrayImage) {
    match slot {
        Some((gx, gy)) => img.sobel_into(gx, gy),
        None => *slot = Some(img.sobel()),
    }
    slot.get_or_insert_with(|| img.sobel())
}

/// RMS normal-flow magnitude (5.16, pixels per frame) between two grey images: over
/// interior pixels whose 3x3 neighbourhood is valid in `valid` and whose mean gradient is
/// at least [`NORMAL_FLOW_MIN_GRADIENT`], `‖n‖ = |I_1 - I_0| / ‖(∇I_0 + ∇I_1) / 2‖`.
///
/// # Errors
/// [`Error::FrameSize`] on different sizes; [`Error::InvalidParameter`] when no pixel
/// qualifies (no valid pixels, or no gradient above the threshold).
pub fn normal_flow_rms_gray(
    prev: &GrayImage,
    cur: &GrayImage,
    valid: Option<&Image<u8>>,
    scratch: &mut Scratch,
) -> Result<f64> {
    Error::check_size("current image", prev.dimensions(), cur.dimensions())?;
    check_mask("valid mask", prev.dimensions(), valid)?;
    let (w, h) = prev.dimensions();
    if w < 3 || h < 3 {
        return Err(no_pixels("prev"));
    }
    let (gx0, gy0) = sobel_slot(prev, &mut scratch.g0);
    let (gx1, gy1) = sobel_slot(cur, &mut scratch.g1);
    let thr2 = NORMAL_FLOW_MIN_GRADIENT * NORMAL_FLOW_MIN_GRADIENT;
    let (p, c) = (prev.as_slice(), cur.as_slice());
    let (gx0, gy0, gx1, gy1) = (
        gx0.as_slice(),
        gy0.as_slice(),
        gx1.as_slice(),
        gy1.as_slice(),
    );
    let mut sum = 0.0f64;
    let mut n = 0usize;
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            if !neighbourhood_valid(valid, x, y) {
                continue;
            }
            let i = y * w + x;
            let gx = 0.5 * (gx0[i] + gx1[i]);
            let gy = 0.5 * (gy0[i] + gy1[i]);
            let g2 = gx * gx + gy * gy;
            if g2 < thr2 {
                continue;
            }
            let it = c[i] - p[i];
            sum += f64::from(it * it / g2);
            n += 1;
        }
    }
    if n == 0 {
        return Err(no_pixels("prev/cur"));
    }
    Ok((sum / n as f64).sqrt())
}

/// [`normal_flow_rms_gray`] of two RGB images (Rec. 601 grey levels).
///
/// # Errors
/// As [`normal_flow_rms_gray`].
pub fn normal_flow_rms(
    prev: &RgbImage,
    cur: &RgbImage,
    valid: Option<&Image<u8>>,
    scratch: &mut Scratch,
) -> Result<f64> {
    let mut g0 = scratch.gray0.take().unwrap_or_else(|| prev.to_gray());
    let mut g1 = scratch.gray1.take().unwrap_or_else(|| cur.to_gray());
    prev.to_gray_into(&mut g0);
    cur.to_gray_into(&mut g1);
    let r = normal_flow_rms_gray(&g0, &g1, valid, scratch);
    scratch.gray0 = Some(g0);
    scratch.gray1 = Some(g1);
    r
}

/// Sharpness (5.4.2): `sqrt(mean over interior valid pixels p and channels c of
/// gx(p, c)² + gy(p, c)²)`, Sobel gradients of each channel in intensity per pixel.
///
/// # Errors
/// [`Error::FrameSize`] on a mask of another size; [`Error::InvalidParameter`] when no
/// interior pixel has a fully valid neighbourhood.
pub fn sharpness(img: &RgbImage, valid: Option<&Image<u8>>, scratch: &mut Scratch) -> Result<f64> {
    check_mask("valid mask", img.dimensions(), valid)?;
    let (w, h) = img.dimensions();
    if w < 3 || h < 3 {
        return Err(no_pixels("img"));
    }
    let mut sum = 0.0f64;
    let mut n = 0usize;
    let mut chan = scratch
        .chan
        .take()
        .unwrap_or_else(|| img.map(|p| f32::from(p[0])));
    for c in 0..3 {
        for (o, p) in chan.as_mut_slice().iter_mut().zip(img.as_slice()) {
            *o = f32::from(p[c]) * (1.0 / 255.0);
        }
        let (gx, gy) = sobel_slot(&chan, &mut scratch.g0);
        let (gx, gy) = (gx.as_slice(), gy.as_slice());
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                if !neighbourhood_valid(valid, x, y) {
                    continue;
                }
                let i = y * w + x;
                sum += f64::from(gx[i] * gx[i] + gy[i] * gy[i]);
                n += 1;
            }
        }
    }
    scratch.chan = Some(chan);
    if n == 0 {
        return Err(no_pixels("valid"));
    }
    Ok((sum / n as f64).sqrt())
}

/// Fraction of nonzero pixels of a mask.
pub fn valid_fraction(valid: &Image<u8>) -> f64 {
    let n = valid.as_slice().iter().filter(|&&v| v != 0).count();
    n as f64 / valid.len() as f64
}

fn rotation_of(q: [f64; 4], index: usize) -> Result<nalgebra::Rotation3<f64>> {
    let q = so3::quat_from_wxyz(q).map_err(|e| {
        Error::invalid(
            "orientations_wxyz",
            format!("quaternion {index} is not usable: {e}"),
        )
    })?;
    Ok(so3::quat_to_rotation(&q))
}

/// Angular speed between two orientations `[w, x, y, z]` one frame apart:
/// `|log(R_0^T R_1)| fps` in degrees per second.
///
/// # Errors
/// [`Error::InvalidParameter`] on a non-positive `fps` or a zero/non-finite quaternion.
pub fn angular_velocity_dps(q0: [f64; 4], q1: [f64; 4], fps: f64) -> Result<f64> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(Error::invalid(
            "fps",
            format!("must be positive, got {fps}"),
        ));
    }
    let (r0, r1) = (rotation_of(q0, 0)?, rotation_of(q1, 1)?);
    Ok(so3::log(&(r0.inverse() * r1)).norm().to_degrees() * fps)
}

/// Per-frame angular speeds (deg/s) of a sequence of orientations: element `j - 1` is the
/// speed between frames `j - 1` and `j`.
///
/// # Errors
/// As [`angular_velocity_dps`].
pub fn angular_velocities_dps(orientations_wxyz: &[[f64; 4]], fps: f64) -> Result<Vec<f64>> {
    orientations_wxyz
        .windows(2)
        .map(|w| angular_velocity_dps(w[0], w[1], fps))
        .collect()
}

/// RMS over the sequence of the per-frame angular speed (deg/s) (Tables 5.1, 5.2:
/// `ω RMS`, `ω^view RMS`).
///
/// # Errors
/// [`Error::InvalidParameter`] with fewer than 2 orientations; as [`angular_velocity_dps`].
pub fn angular_velocity_rms_dps(orientations_wxyz: &[[f64; 4]], fps: f64) -> Result<f64> {
    if orientations_wxyz.len() < 2 {
        return Err(Error::invalid(
            "orientations_wxyz",
            format!(
                "at least 2 orientations for a velocity, got {}",
                orientations_wxyz.len()
            ),
        ));
    }
    let v = angular_velocities_dps(orientations_wxyz, fps)?;
    Ok((v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt())
}

/// The metrics of one frame (one CSV row). `None` where undefined (the first frame has no
/// predecessor; no pixel qualified).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FrameMetrics {
    /// Frame index.
    pub index: usize,
    /// RMS difference from the previous frame over pixels valid in both ([0, 1]).
    pub rms_difference: Option<f64>,
    /// RMS normal flow from the previous frame (px).
    pub normal_flow_rms_px: Option<f64>,
    /// Sharpness (intensity per pixel).
    pub sharpness: Option<f64>,
    /// Fraction of valid pixels (1 without a mask).
    pub valid_fraction: f64,
    /// Angular speed of the estimated orientation since the previous frame (deg/s).
    pub angular_velocity_dps: Option<f64>,
    /// Angular speed of the view since the previous frame (deg/s).
    pub view_angular_velocity_dps: Option<f64>,
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.6}")).unwrap_or_default()
}

impl FrameMetrics {
    /// The CSV header matching [`FrameMetrics::csv_row`].
    pub fn csv_header() -> &'static str {
        "index,rms_difference,normal_flow_rms_px,sharpness,valid_fraction,angular_velocity_dps,view_angular_velocity_dps"
    }

    /// One CSV row (empty fields where undefined).
    pub fn csv_row(&self) -> String {
        format!(
            "{},{},{},{},{:.6},{},{}",
            self.index,
            opt(self.rms_difference),
            opt(self.normal_flow_rms_px),
            opt(self.sharpness),
            self.valid_fraction,
            opt(self.angular_velocity_dps),
            opt(self.view_angular_velocity_dps)
        )
    }
}

/// Sequence averages (the entries of Tables 5.1, 5.2).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MetricsSummary {
    /// Frames measured.
    pub frames: usize,
    /// Mean over frames of the RMS difference.
    pub rms_difference: Option<f64>,
    /// Mean over frames of the RMS normal flow (px).
    pub normal_flow_rms_px: Option<f64>,
    /// Mean sharpness.
    pub sharpness: Option<f64>,
    /// Mean valid fraction.
    pub valid_fraction: Option<f64>,
    /// RMS angular speed of the orientation (deg/s).
    pub angular_velocity_rms_dps: Option<f64>,
    /// RMS angular speed of the view (deg/s).
    pub view_angular_velocity_rms_dps: Option<f64>,
}

#[derive(Clone, Copy, Debug, Default)]
struct Acc {
    sum: f64,
    n: usize,
}

impl Acc {
    fn add(&mut self, v: Option<f64>) {
        if let Some(v) = v {
            self.sum += v;
            self.n += 1;
        }
    }
    fn mean(&self) -> Option<f64> {
        (self.n > 0).then(|| self.sum / self.n as f64)
    }
}

/// Per-frame metrics of a stream of frames (stabilized or not), keeping the previous
/// frame; reuses its buffers.
#[derive(Clone, Debug)]
pub struct SequenceMetrics {
    fps: f64,
    index: usize,
    prev_rgb: Option<RgbImage>,
    prev_valid: Option<Image<u8>>,
    prev_gray: Option<GrayImage>,
    cur_gray: Option<GrayImage>,
    both_valid: Option<Image<u8>>,
    prev_orientation: Option<[f64; 4]>,
    prev_view: Option<[f64; 4]>,
    scratch: Scratch,
    acc: [Acc; 4],
    w2: Acc,
    wv2: Acc,
}

impl SequenceMetrics {
    /// Metrics of a stream at `fps` frames per second.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] on a non-positive `fps`.
    pub fn new(fps: f64) -> Result<Self> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(Error::invalid(
                "fps",
                format!("must be positive, got {fps}"),
            ));
        }
        Ok(Self {
            fps,
            index: 0,
            prev_rgb: None,
            prev_valid: None,
            prev_gray: None,
            cur_gray: None,
            both_valid: None,
            prev_orientation: None,
            prev_view: None,
            scratch: Scratch::default(),
            acc: [Acc::default(); 4],
            w2: Acc::default(),
            wv2: Acc::default(),
        })
    }

    /// Measures the next frame: `valid` its mask (`None` = all valid), `orientation_wxyz`
    /// and `view_wxyz` its estimated orientation and view (either may be `None`).
    ///
    /// # Errors
    /// [`Error::FrameSize`] when the frame's size changes or the mask does not match;
    /// [`Error::InvalidParameter`] on an unusable quaternion.
    pub fn push(
        &mut self,
        image: &RgbImage,
        valid: Option<&Image<u8>>,
        orientation_wxyz: Option<[f64; 4]>,
        view_wxyz: Option<[f64; 4]>,
    ) -> Result<FrameMetrics> {
        check_mask("valid mask", image.dimensions(), valid)?;
        if let Some(p) = &self.prev_rgb {
            Error::check_size("frame", p.dimensions(), image.dimensions())?;
        }
        let mut m = FrameMetrics {
            index: self.index,
            valid_fraction: valid.map_or(1.0, valid_fraction),
            sharpness: sharpness(image, valid, &mut self.scratch).ok(),
            ..FrameMetrics::default()
        };
        let mut cur_gray = self.cur_gray.take().unwrap_or_else(|| image.to_gray());
        image.to_gray_into(&mut cur_gray);
        if let (Some(prev), Some(prev_gray)) = (&self.prev_rgb, &self.prev_gray) {
            let mask = match (valid, &self.prev_valid) {
                (None, None) => None,
                (a, b) => {
                    let both = self.both_valid.get_or_insert_with(|| image.map(|_| 1u8));
                    for (i, o) in both.as_mut_slice().iter_mut().enumerate() {
                        let va = a.is_none_or(|m| m.as_slice()[i] != 0);
                        let vb = b.as_ref().is_none_or(|m| m.as_slice()[i] != 0);
                        *o = u8::from(va && vb);
                    }
                    Some(&*both)
                }
            };
            m.rms_difference = rms_difference(prev, image, mask).ok();
            m.normal_flow_rms_px =
                normal_flow_rms_gray(prev_gray, &cur_gray, mask, &mut self.scratch).ok();
        }
        if let (Some(q0), Some(q1)) = (self.prev_orientation, orientation_wxyz) {
            m.angular_velocity_dps = Some(angular_velocity_dps(q0, q1, self.fps)?);
        }
        if let (Some(q0), Some(q1)) = (self.prev_view, view_wxyz) {
            m.view_angular_velocity_dps = Some(angular_velocity_dps(q0, q1, self.fps)?);
        }
        // Keep this frame as the next one's predecessor (reusing the buffers).
        match &mut self.prev_rgb {
            Some(p) => p.as_mut_slice().copy_from_slice(image.as_slice()),
            None => self.prev_rgb = Some(image.clone()),
        }
        self.prev_valid = match (valid, self.prev_valid.take()) {
            (Some(v), Some(mut p)) => {
                p.as_mut_slice().copy_from_slice(v.as_slice());
                Some(p)
            }
            (Some(v), None) => Some(v.clone()),
            (None, _) => None,
        };
        self.cur_gray = self.prev_gray.take();
        self.prev_gray = Some(cur_gray);
        self.prev_orientation = orientation_wxyz;
        self.prev_view = view_wxyz;
        self.acc[0].add(m.rms_difference);
        self.acc[1].add(m.normal_flow_rms_px);
        self.acc[2].add(m.sharpness);
        self.acc[3].add(Some(m.valid_fraction));
        self.w2.add(m.angular_velocity_dps.map(|w| w * w));
        self.wv2.add(m.view_angular_velocity_dps.map(|w| w * w));
        self.index += 1;
        Ok(m)
    }

    /// The sequence averages so far.
    pub fn summary(&self) -> MetricsSummary {
        MetricsSummary {
            frames: self.index,
            rms_difference: self.acc[0].mean(),
            normal_flow_rms_px: self.acc[1].mean(),
            sharpness: self.acc[2].mean(),
            valid_fraction: self.acc[3].mean(),
            angular_velocity_rms_dps: self.w2.mean().map(f64::sqrt),
            view_angular_velocity_rms_dps: self.wv2.mean().map(f64::sqrt),
        }
    }
}
