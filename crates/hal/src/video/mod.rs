//! Video I/O: folders of PNG/JPEG frames natively, video files through the `ffmpeg`
//! program (raw frames over pipes) when it is installed.
//!
//! Frames of a folder or a video carry no time of their own: frame `i` is stamped
//! `round(i * 1e9 / fps_hz)` ns, with the rate given by the caller (folders) or the file
//! (videos).

mod ffmpeg;
mod source;

use std::path::{Path, PathBuf};

use embodied_core::image::{GrayImage, Image, load_gray, load_rgb, save_gray, save_rgb};

pub use ffmpeg::{Encoding, Ffmpeg, VideoReader, VideoWriter};
pub use source::FrameSource;

use crate::msg::{FrameImage, ImageFrame};
use crate::{Error, Result};

/// Which pixels to deliver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColorMode {
    /// Grey levels in `[0, 1]` ([`FrameImage::Gray`]).
    #[default]
    Gray,
    /// 8-bit RGB ([`FrameImage::Rgb`]).
    Rgb,
}

/// The stamp of frame `index` at `fps_hz`.
pub(crate) fn frame_stamp_ns(index: usize, fps_hz: f64) -> i64 {
    (index as f64 * 1e9 / fps_hz).round() as i64
}

pub(crate) fn check_fps(fps_hz: f64) -> Result<()> {
    if fps_hz.is_finite() && fps_hz > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            "fps_hz",
            format!("frame rate must be positive and finite, got {fps_hz}"),
        ))
    }
}

/// Orders file names so that `frame2` comes before `frame10` (digit runs compare by
/// value).
fn natural_key(name: &str) -> Vec<(u8, u128, String)> {
    let mut key = Vec::new();
    let mut chars = name.chars().peekable();
    while let Some(&c) = chars.peek() {
        let mut run = String::new();
        let digits = c.is_ascii_digit();
        while let Some(&c) = chars.peek() {
            if c.is_ascii_digit() != digits {
                break;
            }
            run.push(c);
            chars.next();
        }
        if digits {
            key.push((0, run.parse().unwrap_or(u128::MAX), run));
        } else {
            key.push((1, 0, run));
        }
    }
    key
}

/// A folder of PNG or JPEG frames, in natural file-name order.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameFolder {
    paths: Vec<PathBuf>,
    fps_hz: f64,
    camera_id: String,
}

impl FrameFolder {
    /// Lists the `.png`, `.jpg` and `.jpeg` files of `dir` (any case), at `fps_hz`. The
    /// frames' `camera_id` is the folder's name.
    ///
    /// # Errors
    /// [`Error::Io`] when the folder cannot be read, [`Error::InvalidArgument`] for a
    /// bad rate or a folder without frames.
    pub fn open(dir: impl AsRef<Path>, fps_hz: f64) -> Result<Self> {
        let dir = dir.as_ref();
        check_fps(fps_hz)?;
        let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
        let mut paths: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.is_file()
                    && p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                        matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg")
                    })
            })
            .collect();
        if paths.is_empty() {
            return Err(Error::invalid(
                "dir",
                format!("{} holds no .png, .jpg or .jpeg files", dir.display()),
            ));
        }
        paths.sort_by_cached_key(|p| {
            natural_key(
                &p.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default(),
            )
        });
        let camera_id = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "camera".to_string());
        Ok(Self {
            paths,
            fps_hz,
            camera_id,
        })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.paths.len()
    }

    /// Whether there are no frames (never, after [`FrameFolder::open`]).
    pub fn is_empty(&self) -> bool {
        self.paths.is_empty()
    }

    /// The frame files, in order.
    pub fn paths(&self) -> &[PathBuf] {
        &self.paths
    }

    /// Loads frame `index`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] past the end, [`Error::Image`] naming a file that
    /// cannot be decoded.
    pub fn load(&self, index: usize, color: ColorMode) -> Result<ImageFrame> {
        let path = self.paths.get(index).ok_or_else(|| {
            Error::invalid("index", format!("frame {index} of {}", self.paths.len()))
        })?;
        let image = match color {
            ColorMode::Gray => FrameImage::Gray(load_gray(path)?),
            ColorMode::Rgb => FrameImage::Rgb(load_rgb(path)?),
        };
        Ok(ImageFrame {
            stamp_ns: frame_stamp_ns(index, self.fps_hz),
            camera_id: self.camera_id.clone(),
            image,
        })
    }

    /// Every frame, loaded one at a time.
    pub fn frames(&self, color: ColorMode) -> impl Iterator<Item = Result<ImageFrame>> + '_ {
        (0..self.paths.len()).map(move |i| self.load(i, color))
    }
}

/// Writes `image` as `dir/frame_{index:06}.png` (grey as 8 bits) and returns the path;
/// a folder of these reads back with [`FrameFolder`].
///
/// # Errors
/// [`Error::Image`] when the file cannot be written.
pub fn write_png_frame(dir: impl AsRef<Path>, index: usize, image: &FrameImage) -> Result<PathBuf> {
    let path = dir.as_ref().join(format!("frame_{index:06}.png"));
    match image {
        FrameImage::Gray(img) => save_gray(&path, img)?,
        FrameImage::Rgb(img) => save_rgb(&path, img)?,
    }
    Ok(path)
}

/// Converts an `Image<f32>` to 8 bits the way every writer here does (`round(255 v)`
/// after clamping), for comparisons against decoded 8-bit frames.
pub fn quantize_gray(img: &GrayImage) -> GrayImage {
    let data = img
        .as_slice()
        .iter()
        .map(|&v| (v.clamp(0.0, 1.0) * 255.0).round() / 255.0)
        .collect();
    Image::from_vec(img.width(), img.height(), data).unwrap_or_else(|_| img.clone())
}
