//! Tactile strain (4.1): each tactile frame, resized to 320 x 240, is registered to the
//! first by homography Lucas-Kanade in the 4-corner parameterization (warm-started from the
//! previous frame's estimate); the patch is the frame with 10 % margins, and
//!
//! ```text
//! L_strain(t) = sqrt( sum_{i=1..4} |p_i(t) - p_i(t0)|^2 )      (4.1)
//! ```
//!
//! is the norm of the patch corners' displacements (px), reported as 0 below the 3 px
//! dead band. A frame whose registration fails (the solve diverged, left the image, or the
//! template has no texture) is [`StrainReading::Unregistered`], never a number: the
//! controller holds rather than act on it.

use embodied_core::image::GrayImage;
use lk_tracker::{
    Homography, HomographyGeometry, PixelSelection, Rect, SolverParams, Status, Tracker,
    TrackerParams,
};

use crate::{Error, Result};

/// Parameters of the strain measurement (with the dissertation's as `Default`).
#[derive(Debug, Clone, PartialEq)]
pub struct StrainParams {
    /// Width frames are resized to (px). Default 320.
    pub width_px: usize,
    /// Height frames are resized to (px). Default 240.
    pub height_px: usize,
    /// Margin of the tracked patch on every side, as a fraction of the frame. Default 0.1.
    pub margin_fraction: f64,
    /// Strains below this are reported as 0 (px). Default 3.
    pub dead_band_px: f64,
    /// The homography tracker. Default: 2 pyramid levels, 4,000 pixels per level spread by
    /// the R2 sequence, gain and bias estimated (the gel darkens under pressure), 0.01 px
    /// step tolerance, 30 iterations.
    pub tracker: TrackerParams,
}

impl Default for StrainParams {
    fn default() -> Self {
        Self {
            width_px: 320,
            height_px: 240,
            margin_fraction: 0.1,
            dead_band_px: 3.0,
            tracker: TrackerParams {
                solver: SolverParams {
                    selection: PixelSelection::Subsample(4000),
                    photometric: true,
                    max_iterations: 30,
                    step_tol_px: 0.01,
                    ..SolverParams::default()
                },
                pyramid_levels: 2,
                reset_every: None,
                finest_selection: None,
            },
        }
    }
}

/// One frame's strain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StrainReading {
    /// The frame registered.
    Registered {
        /// `L_strain` after the dead band (px): 0 below it.
        strain_px: f64,
        /// The corner-displacement norm before the dead band (px).
        corner_norm_px: f64,
        /// Gauss-Newton iterations of the registration (all pyramid levels).
        iterations: usize,
    },
    /// The frame did not register; the tracker's status says why.
    Unregistered {
        /// The tracker's status (`diverged`, `left_image`, `insufficient_texture`).
        status: Status,
    },
}

impl StrainReading {
    /// The strain after the dead band, or `None` when the frame did not register.
    pub fn strain_px(&self) -> Option<f64> {
        match *self {
            StrainReading::Registered { strain_px, .. } => Some(strain_px),
            StrainReading::Unregistered { .. } => None,
        }
    }
}

/// The strain estimator: the first frame is the reference (see the module docs).
#[derive(Debug, Clone)]
pub struct TactileStrain {
    params: StrainParams,
    rect: Rect,
    geometry: HomographyGeometry,
    tracker: Option<Tracker<Homography>>,
    resized: GrayImage,
}

impl TactileStrain {
    /// An estimator waiting for its first frame.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a frame size under 16 px, a margin outside `[0, 0.5)`
    /// or a negative dead band; [`Error::Tracker`] on invalid tracker parameters.
    pub fn new(params: StrainParams) -> Result<Self> {
        if params.width_px < 16 || params.height_px < 16 {
            return Err(Error::invalid(
                "width_px",
                format!(
                    "frames must be at least 16 x 16 px, got {} x {}",
                    params.width_px, params.height_px
                ),
            ));
        }
        embodied_core::check::non_negative("dead_band_px", params.dead_band_px)?;
        let rect = Rect::with_margins(params.width_px, params.height_px, params.margin_fraction)?;
        let geometry = HomographyGeometry::from_rect(&rect)?;
        let resized = GrayImage::new(params.width_px, params.height_px, 0.0)?;
        Ok(Self {
            params,
            rect,
            geometry,
            tracker: None,
            resized,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &StrainParams {
        &self.params
    }

    /// The tracked patch (in the resized frame).
    pub fn rect(&self) -> Rect {
        self.rect
    }

    /// Forgets the reference: the next frame becomes the first.
    pub fn reset(&mut self) {
        self.tracker = None;
    }

    /// The current homography estimate (image_from_first), once a reference exists.
    pub fn homography(&self) -> Option<&Homography> {
        self.tracker.as_ref().map(|t| t.estimate())
    }

    /// The strain of `frame` (any size; resized bilinearly to the working size). The first
    /// frame after [`TactileStrain::new`] or [`TactileStrain::reset`] is the reference and
    /// reads 0.
    ///
    /// # Errors
    /// [`Error::Tracker`] when the tracker refuses the frame (a template without texture is
    /// a status, not an error).
    pub fn update(&mut self, frame: &GrayImage) -> Result<StrainReading> {
        let image = if frame.dimensions() == (self.params.width_px, self.params.height_px) {
            frame
        } else {
            resize_bilinear_into(frame, &mut self.resized);
            &self.resized
        };
        let Some(tracker) = self.tracker.as_mut() else {
            let tracker = Tracker::new(
                image,
                self.rect,
                self.geometry.clone(),
                self.params.tracker.clone(),
            )?;
            self.tracker = Some(tracker);
            return Ok(StrainReading::Registered {
                strain_px: 0.0,
                corner_norm_px: 0.0,
                iterations: 0,
            });
        };
        let (warp, info) = tracker.track(image)?;
        if !info.status.is_usable() {
            return Ok(StrainReading::Unregistered {
                status: info.status,
            });
        }
        let norm = warp.corner_displacement_norm();
        if !norm.is_finite() {
            return Ok(StrainReading::Unregistered {
                status: Status::Diverged,
            });
        }
        Ok(StrainReading::Registered {
            strain_px: dead_band(norm, self.params.dead_band_px),
            corner_norm_px: norm,
            iterations: info.iterations,
        })
    }
}

/// `value`, or 0 below `band` (4.1's dead band).
pub fn dead_band(value: f64, band: f64) -> f64 {
    if value < band { 0.0 } else { value }
}

/// Bilinear resize of `src` to the size of `out` (pixel centres aligned).
fn resize_bilinear_into(src: &GrayImage, out: &mut GrayImage) {
    let (sw, sh) = src.dimensions();
    let (ow, oh) = out.dimensions();
    let fx = sw as f32 / ow as f32;
    let fy = sh as f32 / oh as f32;
    for (y, row) in out.rows_mut().enumerate() {
        let sy = ((y as f32 + 0.5) * fy - 0.5).clamp(0.0, (sh - 1) as f32);
        for (x, v) in row.iter_mut().enumerate() {
            let sx = ((x as f32 + 0.5) * fx - 0.5).clamp(0.0, (sw - 1) as f32);
            *v = src.sample_bilinear(sx, sy).unwrap_or(0.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dead_band_zeroes_below_three_px_only() {
        assert_eq!(dead_band(2.999, 3.0), 0.0);
        assert_eq!(dead_band(3.0, 3.0), 3.0);
        assert_eq!(dead_band(7.5, 3.0), 7.5);
    }

    #[test]
    fn bad_parameters_are_errors() {
        let p = StrainParams {
            width_px: 8,
            ..StrainParams::default()
        };
        assert!(matches!(
            TactileStrain::new(p),
            Err(Error::InvalidArgument {
                name: "width_px",
                ..
            })
        ));
        let p = StrainParams {
            dead_band_px: -1.0,
            ..StrainParams::default()
        };
        assert!(matches!(
            TactileStrain::new(p),
            Err(Error::InvalidArgument {
                name: "dead_band_px",
                ..
            })
        ));
    }
}
