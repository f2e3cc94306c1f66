//! The fourteen `render_*` variants before [`Renderer::render_into`], as thin wrappers.
// compat: remove after the restructure merge

use embodied_core::image::{GrayImage, RgbImage};
use nalgebra::Isometry3;

use super::{Region, Renderer, Shutter};
use crate::Result;
use crate::scene::Scene;

type RowPose<'a> = &'a dyn Fn(usize) -> Isometry3<f64>;
type SamplePose<'a> = &'a dyn Fn(usize, usize) -> Isometry3<f64>;

#[allow(missing_docs, clippy::missing_errors_doc)]
impl Renderer {
    // compat: remove after the restructure merge
    #[doc(hidden)]
    pub fn render_gray(
        &self,
        scene: &Scene,
        pose: &Isometry3<f64>,
        seed: u64,
    ) -> Result<GrayImage> {
        self.render(scene, Shutter::Global(pose), None, seed)
    }

    // compat: remove after the restructure merge
    #[doc(hidden)]
    pub fn render_gray_into(
        &self,
        scene: &Scene,
        pose: &Isometry3<f64>,
        seed: u64,
        out: &mut GrayImage,
    ) -> Result<()> {
        self.render_into(scene, Shutter::Global(pose), None, seed, out)
    }

    // compat: remove after the restructure merge
    #[doc(hidden)]
    pub fn render_gray_rolling(
        &self,
        scene: &Scene,
        pose_at_row: RowPose<'_>,
        seed: u64,
    ) -> Result<GrayImage> {
        self.render(scene, Shutter::Rolling(pose_at_row), None, seed)
    }

    // compat: remove after the restructure merge
    #[doc(hidden)]
    pub fn render_gray_rolling_into(
        &self,
        scene: &Scene,
        pose_at_row: RowPose<'_>,
        seed: u64,
        out: &mut GrayImage,
    ) -> Result<()> {
        self.render_into(scene, Shutter::Rolling(pose_at_row), None, seed, out)
    }

    // compat: remove after the restructure merge
    #[doc(hidden)]
    pub fn render_gray_region(
        &self,
        scene: &Scene,
        pose_at_row: RowPose<'_>,
        region: Region,
        seed: u64,
    ) -> Result<GrayImage> {
        self.render(scene, Shutter::Rolling(pose_at_row), Some(region), seed)
    }

    // compat: remove after the restructure merge
    #[doc(hidden)]
    pub fn render_gray_region_into(
        &self,
        scene: &Scene,
        pose_at_row: RowPose<'_>,
        region: Region,
        seed: u64,
        out: &mut GrayImage,
    ) -> Result<()> {
        self.render_into(
            scene,
            Shutter::Rolling(pose_at_row),
            Some(region),
            seed,
            out,
        )
    }

    // compat: remove after the restructure merge
    #[doc(hidden)]
    pub fn render_rgb(&self, scene: &Scene, pose: &Isometry3<f64>, seed: u64) -> Result<RgbImage> {
        self.render(scene, Shutter::Global(pose), None, seed)
    }

    // compat: remove after the restructure merge
    #[doc(hidden)]
    pub fn render_rgb_into(
        &self,
        scene: &Scene,
        pose: &Isometry3<f64>,
        seed: u64,
        out: &mut RgbImage,
    ) -> Result<()> {
        self.render_into(scene, Shutter::Global(pose), None, seed, out)
    }

    // compat: remove after the restructure merge
    #[doc(hidden)]
    pub fn render_rgb_rolling(
        &self,
        scene: &Scene,
        pose_at_row: RowPose<'_>,
        seed: u64,
    ) -> Result<RgbImage> {
        self.render(scene, Shutter::Rolling(pose_at_row), None, seed)
    }

    // compat: remove after the restructure merge
    #[doc(hidden)]
    pub fn render_rgb_rolling_into(
        &self,
        scene: &Scene,
        pose_at_row: RowPose<'_>,
        seed: u64,
        out: &mut RgbImage,
    ) -> Result<()> {
        self.render_into(scene, Shutter::Rolling(pose_at_row), None, seed, out)
    }

    // compat: remove after the restructure merge
    #[doc(hidden)]
    pub fn render_rgb_region(
        &self,
        scene: &Scene,
        pose_at_row: RowPose<'_>,
        region: Region,
        seed: u64,
    ) -> Result<RgbImage> {
        self.render(scene, Shutter::Rolling(pose_at_row), Some(region), seed)
    }

    // compat: remove after the restructure merge
    #[doc(hidden)]
    pub fn render_rgb_region_into(
        &self,
        scene: &Scene,
        pose_at_row: RowPose<'_>,
        region: Region,
        seed: u64,
        out: &mut RgbImage,
    ) -> Result<()> {
        self.render_into(
            scene,
            Shutter::Rolling(pose_at_row),
            Some(region),
            seed,
            out,
        )
    }

    // compat: remove after the restructure merge
    #[doc(hidden)]
    pub fn render_rgb_exposure(
        &self,
        scene: &Scene,
        pose_at: SamplePose<'_>,
        samples: usize,
        seed: u64,
    ) -> Result<RgbImage> {
        self.render(scene, Shutter::Exposure { pose_at, samples }, None, seed)
    }

    // compat: remove after the restructure merge
    #[doc(hidden)]
    pub fn render_rgb_exposure_region_into(
        &self,
        scene: &Scene,
        pose_at: SamplePose<'_>,
        samples: usize,
        region: Region,
        seed: u64,
        out: &mut RgbImage,
    ) -> Result<()> {
        let shutter = Shutter::Exposure { pose_at, samples };
        self.render_into(scene, shutter, Some(region), seed, out)
    }
}
