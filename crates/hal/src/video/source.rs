//! One RGB frame stream over every kind of input a user hands a command-line tool: a video
//! file (through `ffmpeg`), a folder of PNG/JPEG frames, or an image topic of an MCAP
//! recording.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use embodied_core::image::RgbImage;

use super::{ColorMode, Ffmpeg, FrameFolder, VideoReader};
use crate::mcap_log::{McapReader, topic_stats};
use crate::msg::Message;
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
            // An empty folder is refused by `FrameFolder::open`.
            let folder = FrameFolder::open(input, fps_hz)?;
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
                Some(t) => stats.iter().find(|s| s.name == t).ok_or_else(|| {
                    Error::invalid("topic", format!("{} has no topic `{t}`", input.display()))
                })?,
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
