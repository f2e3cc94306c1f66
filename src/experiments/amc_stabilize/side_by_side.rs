//! The side-by-side video of a benchmark sequence: input, smooth and saccade outputs with
//! a caption strip.

use std::path::Path;

use anyhow::{Result, bail};
use embodied_core::image::RgbImage;
use hal::msg::FrameImage;

/// What the side-by-side video shows.
pub(super) struct SideBySide {
    pub(super) writer: hal::video::VideoWriter,
    /// The RGB canvas: [`SIDE_BY_SIDE_LABELS`] in a strip of [`CAPTION_PX`] rows, drawn
    /// once, above the three panels.
    frame: FrameImage,
}

/// Rows of the caption strip above the side-by-side panels (even, so that the
/// `yuv420p` video keeps every row).
const CAPTION_PX: usize = 20;

/// The side-by-side video's panels, left to right.
const SIDE_BY_SIDE_LABELS: [&str; 3] = ["input", "smooth (5.11)", "saccade (5.15)"];

impl SideBySide {
    pub(super) fn new(path: &Path, w: usize, h: usize, fps: f64) -> Result<Self> {
        let writer = hal::video::VideoWriter::create_with(
            path,
            3 * w,
            h + CAPTION_PX,
            fps,
            hal::video::ColorMode::Rgb,
            &hal::video::Encoding::playable_h264(),
            &hal::video::Ffmpeg::default(),
        )?;
        let mut canvas = RgbImage::new(3 * w, h + CAPTION_PX, [0; 3])?;
        let strip = crate::plot::caption_strip(
            (u32::try_from(3 * w)?, CAPTION_PX as u32),
            &SIDE_BY_SIDE_LABELS,
        )?;
        for (px, c) in canvas.as_mut_slice().iter_mut().zip(strip.chunks_exact(3)) {
            *px = [c[0], c[1], c[2]];
        }
        Ok(Self {
            writer,
            frame: FrameImage::Rgb(canvas),
        })
    }

    pub(super) fn write(&mut self, parts: [&RgbImage; 3]) -> Result<()> {
        let FrameImage::Rgb(canvas) = &mut self.frame else {
            bail!("internal: the side-by-side canvas is not RGB");
        };
        let (cw, ch) = canvas.dimensions();
        for (k, img) in parts.iter().enumerate() {
            let (w, h) = img.dimensions();
            for y in 0..h.min(ch.saturating_sub(CAPTION_PX)) {
                let src = &img.as_slice()[y * w..(y + 1) * w];
                let row = (y + CAPTION_PX) * cw;
                let Some(dst) = canvas
                    .as_mut_slice()
                    .get_mut(row + k * w..row + (k + 1) * w)
                else {
                    bail!("internal: side-by-side panel {k} is wider than its third of the canvas");
                };
                dst.copy_from_slice(src);
            }
        }
        self.writer.write(&self.frame)?;
        Ok(())
    }
}
