//! One RGB frame stream over every kind of input a user hands a command-line tool: a video
//! file (through `ffmpeg`), a folder of PNG/JPEG frames, or an image topic of an MCAP
//! recording.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use embodied_core::image::RgbImage;

use super::{ColorMode, Ffmpeg, FrameFolder, VideoReader};
use crate::mcap_log::{McapReader, explain_empty_topic, skipped_summary, topic_stats};
use crate::msg::Message;
use crate::ros2::IMAGE_TYPE;
use crate::{Error, Result};

/// Where the frames come from.
enum Input {
    Video(Box<VideoReader>),
    Folder {
        folder: FrameFolder,
        next: usize,
    },
    Mcap {
        reader: Box<McapReader<BufReader<File>>>,
        topic: String,
        count: usize,
    },
}

/// A EuRoC / ASL dataset's `cam0` (from the folder holding `mav0`, or `mav0`): its image
/// folder and the frame rate of its stamps; `None` for any other folder.
fn euroc_cam0(input: &Path) -> Option<(std::path::PathBuf, Option<f64>)> {
    let is_euroc = input.join("mav0").is_dir()
        || (input.file_name().is_some_and(|n| n == "mav0") && input.join("cam0").is_dir());
    if !is_euroc {
        return None;
    }
    let data = crate::euroc::Euroc::open(input).ok()?;
    let cam = data.cameras.iter().find(|c| c.name == "cam0")?;
    let folder = cam.frames.first()?.1.parent()?.to_path_buf();
    let rate = match (cam.frames.first(), cam.frames.last()) {
        (Some(a), Some(b)) if b.0 > a.0 => {
            Some((cam.frames.len() - 1) as f64 / ((b.0 - a.0) as f64 * 1e-9))
        }
        _ => None,
    };
    Some((folder, rate))
}

/// RGB frames, one after another, from a video file, a frame folder or an MCAP image
/// topic, with the input's frame rate.
pub struct FrameSource {
    input: Input,
    fps_hz: f64,
}

impl std::fmt::Debug for FrameSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let kind = match &self.input {
            Input::Video(_) => "video",
            Input::Folder { .. } => "folder",
            Input::Mcap { .. } => "mcap",
        };
        f.debug_struct("FrameSource")
            .field("kind", &kind)
            .field("fps_hz", &self.fps_hz)
            .finish_non_exhaustive()
    }
}

impl FrameSource {
    /// Opens `input`: a folder, an `.mcap` file (its `topic`, or its first topic whose
    /// type ends in `Image`), or any video `ffmpeg` reads. The frame rate is the video's,
    /// the MCAP topic's from its stamps, and `fps_hz` for folders (and for a topic with
    /// fewer than two stamps).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when `input` does not exist, a folder holds no frames, or
    /// the recording has no such (or no image) topic; the errors of [`FrameFolder::open`],
    /// [`topic_stats`] and [`VideoReader::open`] otherwise.
    pub fn open(input: &Path, topic: Option<&str>, fps_hz: f64) -> Result<Self> {
        if !input.exists() {
            return Err(Error::invalid(
                "input",
                format!(
                    "{} does not exist: give a video file, a folder of PNG/JPEG frames or an \
                     .mcap file",
                    input.display()
                ),
            ));
        }
        if input.is_dir() {
            // A EuRoC dataset: its cam0 frames at the rate of their stamps.
            let (dir, fps_hz) = match euroc_cam0(input) {
                Some((dir, rate)) => (dir, rate.unwrap_or(fps_hz)),
                None => (input.to_path_buf(), fps_hz),
            };
            // An empty folder is refused by `FrameFolder::open`.
            let folder = FrameFolder::open(&dir, fps_hz)?;
            return Ok(Self {
                input: Input::Folder { folder, next: 0 },
                fps_hz,
            });
        }
        let is_mcap = input
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
        if is_mcap {
            let (stats, _) = topic_stats(input)?;
            let stat = match topic {
                Some(t) => match stats.iter().find(|s| s.name == t) {
                    Some(s) if s.type_name == IMAGE_TYPE => s,
                    _ => return Err(explain_empty_topic(input, t, IMAGE_TYPE)),
                },
                None => stats
                    .iter()
                    .find(|s| s.type_name.ends_with("Image"))
                    .ok_or_else(|| {
                        Error::invalid(
                            "topic",
                            format!("{} has no image topic; pass --topic", input.display()),
                        )
                    })?,
            };
            let rate = stat.rate_hz().unwrap_or(fps_hz);
            let reader = McapReader::open(input)?;
            return Ok(Self {
                input: Input::Mcap {
                    reader: Box::new(reader),
                    topic: stat.name.clone(),
                    count: usize::try_from(stat.count).unwrap_or(usize::MAX),
                },
                fps_hz: rate,
            });
        }
        let reader = VideoReader::open(input, ColorMode::Rgb, &Ffmpeg::default())?;
        let fps_hz = reader.fps_hz();
        Ok(Self {
            input: Input::Video(Box::new(reader)),
            fps_hz,
        })
    }

    /// The input's frame rate (Hz), as [`FrameSource::open`] chose it.
    pub fn fps_hz(&self) -> f64 {
        self.fps_hz
    }

    /// How many frames the input holds, for a progress bar: a folder's files, an MCAP
    /// topic's messages, the count a video file states (`None` when it states none).
    pub fn frame_count(&self) -> Option<usize> {
        match &self.input {
            Input::Video(r) => r.frame_count(),
            Input::Folder { folder, .. } => Some(folder.len()),
            Input::Mcap { count, .. } => Some(*count),
        }
    }

    /// What the stream skipped or fell short of, to report after it ended: images of the
    /// MCAP topic skipped as undecodable (the count and the first reason), or a video
    /// whose header states more frames than were read (`read` frames).
    pub fn shortfall(&self, read: usize) -> Option<String> {
        match &self.input {
            Input::Video(r) => r
                .frame_count()
                .filter(|&n| n > read)
                .map(|n| format!("the video's header states {n} frames, it held {read}")),
            Input::Folder { .. } => None,
            Input::Mcap { reader, topic, .. } => skipped_summary(reader.warnings(), topic),
        }
    }

    /// The next frame as RGB (grey frames quantized to 8 bits), `None` at the end.
    ///
    /// # Errors
    /// When a frame cannot be read or decoded.
    pub fn next_frame(&mut self) -> Result<Option<RgbImage>> {
        match &mut self.input {
            Input::Video(r) => Ok(r.next_frame()?.map(|f| f.image.into_rgb())),
            Input::Folder { folder, next } => {
                if *next >= folder.len() {
                    return Ok(None);
                }
                let frame = folder.load(*next, ColorMode::Rgb)?;
                *next += 1;
                Ok(Some(frame.image.into_rgb()))
            }
            Input::Mcap { reader, topic, .. } => {
                for rec in reader.by_ref() {
                    let rec = rec?;
                    if &rec.topic != topic {
                        continue;
                    }
                    if let Message::Image(frame) = rec.message {
                        return Ok(Some(frame.image.into_rgb()));
                    }
                }
                Ok(None)
            }
        }
    }
}
