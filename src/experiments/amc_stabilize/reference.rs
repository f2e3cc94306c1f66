//! The unstabilized reference stream `none`: the input downsampled, undistorted and
//! cropped exactly as the stabilizer's output, with identity stabilizing rotations and no
//! averaging, so that the metrics differ only by the stabilization.

use amc_stabilize::warp::{PixelMap, remap_rgb_into, source_from_output_matrix, warp_rgb_into};
use amc_stabilize::{Parallelism, Stabilizer};
use anyhow::Result;
use embodied_core::camera::{Camera, UndistortMap};
use embodied_core::image::{Image, RgbImage};
use nalgebra::Rotation3;

/// How `none` is measured, for `results.json`.
pub(super) const BASELINE_NOTE: &str = "none = input box-downsampled by the stabilizer's factor, undistorted to its pinhole virtual camera and cropped by its margins (the stabilizer's output with identity stabilizing rotations and no averaging): same size and field of view as stab/sacc";

/// The unstabilized reference stream: downsample, undistort, crop (see the module docs).
pub struct Reference {
    downsample: usize,
    small: RgbImage,
    undistort: Option<UndistortMap>,
    undistorted: RgbImage,
    crop: PixelMap,
    /// The reference frame (output size).
    pub image: RgbImage,
    /// Its valid mask.
    pub valid: Image<u8>,
}

impl Reference {
    /// The reference of `stab` (processing-size output) for frames of `camera`.
    ///
    /// # Errors
    /// On camera models the undistortion cannot handle.
    pub fn new(camera: &Camera, stab: &Stabilizer) -> Result<Self> {
        let ds = stab.params().downsample;
        let (pw, ph) = stab.processing_size();
        let small_model = camera.model().box_downsampled(ds)?;
        let proc = *stab.processing_camera();
        let undistort = if camera.model().as_pinhole().is_none() {
            Some(UndistortMap::new(
                &Camera::new(pw, ph, small_model)?,
                &Camera::new(pw, ph, proc)?,
                None,
            )?)
        } else {
            None
        };
        let (ow, oh) = stab.output_size();
        let crop = PixelMap::new(&source_from_output_matrix(
            &proc,
            &Rotation3::identity(),
            stab.output_camera(),
        ));
        Ok(Self {
            downsample: ds,
            small: RgbImage::new(pw, ph, [0; 3])?,
            undistort,
            undistorted: RgbImage::new(pw, ph, [0; 3])?,
            crop,
            image: RgbImage::new(ow, oh, [0; 3])?,
            valid: Image::new(ow, oh, 0u8)?,
        })
    }

    /// Computes the reference of `frame` into [`Reference::image`].
    ///
    /// # Errors
    /// On a frame of the wrong size.
    pub fn apply(&mut self, frame: &RgbImage) -> Result<()> {
        frame.downsample_box_into(self.downsample, &mut self.small)?;
        let src = match &self.undistort {
            Some(map) => {
                remap_rgb_into(&self.small, map, &mut self.undistorted, Parallelism::Serial)?;
                &self.undistorted
            }
            None => &self.small,
        };
        warp_rgb_into(
            src,
            &self.crop,
            &mut self.image,
            &mut self.valid,
            Parallelism::Serial,
        )?;
        Ok(())
    }

    /// The last frame at processing resolution, distorted (box-downsampled only).
    pub fn downsampled(&self) -> &RgbImage {
        &self.small
    }

    /// The last frame at processing resolution, undistorted, before the crop.
    pub fn uncropped(&self) -> &RgbImage {
        if self.undistort.is_some() {
            &self.undistorted
        } else {
            &self.small
        }
    }
}
