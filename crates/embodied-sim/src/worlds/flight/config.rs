//! The benchmark's camera and rendering settings ([`BenchmarkConfig`]).

use embodied_core::camera::{Camera, KannalaBrandt};
use embodied_core::check::require;

use crate::Result;

use super::*;

/// Rendering settings shared by every sequence.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BenchmarkConfig {
    /// Image width (pixels); the lens scales with it.
    pub width: usize,
    /// Image height (pixels).
    pub height: usize,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Length of each sequence (s).
    pub duration_s: f64,
    /// Rays per pixel along each axis.
    pub supersample: usize,
    /// Additive Gaussian noise per channel (`[0, 1]` scale).
    pub noise_sigma: f32,
    /// Mean number of corrupted rows per frame.
    pub corrupted_rows_per_frame: f64,
    /// Rolling-shutter readout time, first to last row (s); 0 for a global shutter.
    pub readout_s: f64,
    /// Texture coarseness: every texel is this many times the default size (1 = full
    /// detail; larger builds scenes faster, for tests).
    pub texel_scale: f64,
    /// Exposure time of every row (s; motion blur), at most the frame period; 0 renders
    /// instantaneous rows (a rolling shutter without blur). Row
    /// `v` integrates over `[t_v - exposure/2, t_v + exposure/2]`, `t_v` its rolling-shutter
    /// time, so the ground truth (the middle row's pose at its `t_v`) is the exposure's
    /// centre.
    pub exposure_s: f64,
    /// Temporal samples per row across the exposure (>= 1; used when `exposure_s > 0`):
    /// sample `k` of row `v` at `t_v + exposure ((k + phi_v) / samples - 1/2)`, with the
    /// per-row phase `phi_v = frac(v / golden ratio)` (stratified: neighbouring rows,
    /// averaged by a box downsampling, sample different instants); one sample is the
    /// centre. The render costs `samples` times as much.
    pub exposure_samples: usize,
}

impl Default for BenchmarkConfig {
    fn default() -> Self {
        Self::full()
    }
}

impl BenchmarkConfig {
    /// The dissertation's camera and sequence length: 1280 x 720 at 60 fps for 20 s.
    /// Ours, as the dissertation gives no figure: 1 ray per pixel (the stabilizer works
    /// at 4x downsampling, whose box filter anti-aliases), noise 1.5/255, 0.3 corrupted
    /// rows per frame on average (the wireless link's dropouts), an 8 ms rolling-shutter
    /// readout and an 8 ms exposure ([`DEFAULT_EXPOSURE_S`]) in
    /// [`DEFAULT_EXPOSURE_SAMPLES`] temporal samples.
    pub fn full() -> Self {
        Self {
            width: 1280,
            height: 720,
            fps: 60.0,
            duration_s: 20.0,
            supersample: 1,
            noise_sigma: 1.5 / 255.0,
            corrupted_rows_per_frame: 0.3,
            readout_s: 0.008,
            texel_scale: 1.0,
            exposure_s: DEFAULT_EXPOSURE_S,
            exposure_samples: DEFAULT_EXPOSURE_SAMPLES,
        }
    }

    /// [`BenchmarkConfig::full`] with instantaneous exposures (no motion blur).
    pub fn full_without_blur() -> Self {
        Self {
            exposure_s: 0.0,
            ..Self::full()
        }
    }

    /// Quick settings for tests and smoke runs: 640 x 360 (the same lens, scaled), 2 s.
    pub fn quick() -> Self {
        Self {
            width: 640,
            height: 360,
            duration_s: 2.0,
            ..Self::full()
        }
    }

    /// Frames per sequence.
    pub fn num_frames(&self) -> usize {
        (self.duration_s * self.fps).round().max(0.0) as usize
    }

    /// The benchmark's fisheye: Kannala–Brandt with `fx = fy = 560 * width / 1280`,
    /// principal point at the image centre, `k = [-0.01, 0, 0, 0]`: about 133 deg
    /// horizontal and 153 deg diagonal field of view at 16:9.
    ///
    /// # Errors
    /// [`crate::Error::Core`] on a zero size.
    pub fn camera(&self) -> Result<Camera> {
        let f = 560.0 * self.width as f64 / 1280.0;
        let cx = 0.5 * self.width as f64 - 0.5;
        let cy = 0.5 * self.height as f64 - 0.5;
        let model = KannalaBrandt::new(f, f, cx, cy, [-0.01, 0.0, 0.0, 0.0])?;
        Ok(Camera::new(self.width, self.height, model)?)
    }

    pub(super) fn validate(&self) -> Result<()> {
        require(self.width >= 8 && self.height >= 8, "width/height", || {
            format!(
                "need at least 8 x 8 pixels, got {} x {}",
                self.width, self.height
            )
        })?;
        require(
            self.texel_scale.is_finite() && self.texel_scale >= 1.0,
            "texel_scale",
            || format!("must be >= 1, got {}", self.texel_scale),
        )?;
        require(self.fps.is_finite() && self.fps > 0.0, "fps", || {
            format!("must be positive, got {}", self.fps)
        })?;
        require(
            self.duration_s.is_finite() && self.duration_s > 0.0,
            "duration_s",
            || format!("must be positive, got {}", self.duration_s),
        )?;
        require(
            self.readout_s.is_finite() && self.readout_s >= 0.0 && self.readout_s < 1.0 / self.fps,
            "readout_s",
            || {
                format!(
                    "must lie in [0, 1/fps) = [0, {:.4}) s, got {}",
                    1.0 / self.fps,
                    self.readout_s
                )
            },
        )?;
        require(
            self.exposure_s.is_finite()
                && self.exposure_s >= 0.0
                && self.exposure_s <= 1.0 / self.fps,
            "exposure_s",
            || {
                format!(
                    "must lie in [0, 1/fps] = [0, {:.4}] s, got {}",
                    1.0 / self.fps,
                    self.exposure_s
                )
            },
        )?;
        require(
            (1..=64).contains(&self.exposure_samples),
            "exposure_samples",
            || format!("must lie in 1..=64, got {}", self.exposure_samples),
        )?;
        require(
            self.corrupted_rows_per_frame.is_finite()
                && self.corrupted_rows_per_frame >= 0.0
                && self.corrupted_rows_per_frame <= self.height as f64,
            "corrupted_rows_per_frame",
            || {
                format!(
                    "must lie in [0, height], got {}",
                    self.corrupted_rows_per_frame
                )
            },
        )?;
        Ok(())
    }

    /// Time between the readouts of consecutive rows (s).
    pub fn line_time_s(&self) -> f64 {
        self.readout_s / self.height as f64
    }
}
