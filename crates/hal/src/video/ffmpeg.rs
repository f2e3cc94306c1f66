//! Video files through the `ffmpeg` and `ffprobe` programs: raw frames over pipes, read
//! ([`VideoReader`]) and written ([`VideoWriter`]).

use std::io::{BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

use embodied_core::image::{GrayImage, RgbImage};

use super::{ColorMode, check_fps, frame_stamp_ns};
use crate::msg::{FrameImage, ImageFrame};
use crate::{Error, Result};

/// Where the `ffmpeg` and `ffprobe` programs are.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ffmpeg {
    /// The `ffmpeg` program (a name looked up on PATH, or a path).
    pub ffmpeg: PathBuf,
    /// The `ffprobe` program.
    pub ffprobe: PathBuf,
}

impl Default for Ffmpeg {
    fn default() -> Self {
        Self {
            ffmpeg: PathBuf::from("ffmpeg"),
            ffprobe: PathBuf::from("ffprobe"),
        }
    }
}

const FFMPEG_HINT: &str = "install FFmpeg (Debian/Ubuntu: `apt-get install ffmpeg`; macOS: `brew install ffmpeg`), or convert the video to a folder of PNG frames (`ffmpeg -i VIDEO frames/%06d.png` on a machine that has it) and read that folder instead (`hal::video::FrameFolder`; the command-line tools take the folder as their input)";

impl Ffmpeg {
    /// Whether `ffmpeg -version` runs.
    pub fn is_available(&self) -> bool {
        Command::new(&self.ffmpeg)
            .arg("-version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    }

    fn spawn(&self, program: &Path, cmd: &mut Command) -> Result<Child> {
        cmd.spawn().map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                Error::ProgramMissing {
                    program: program.display().to_string(),
                    hint: FFMPEG_HINT,
                }
            } else {
                Error::ProgramFailed {
                    program: program.display().to_string(),
                    reason: format!("could not start: {e}"),
                }
            }
        })
    }

    /// Width, height and frame rate of the first video stream of `path`.
    ///
    /// # Errors
    /// [`Error::ProgramMissing`] without ffprobe, [`Error::ProgramFailed`] when it
    /// cannot read the file or finds no video stream.
    pub fn probe(&self, path: &Path) -> Result<(usize, usize, f64)> {
        self.probe_stream(path)
            .map(|p| (p.width, p.height, p.fps_hz))
    }

    /// [`Ffmpeg::probe`], and the frame count the container states.
    fn probe_stream(&self, path: &Path) -> Result<Probed> {
        let mut cmd = Command::new(&self.ffprobe);
        cmd.args(["-v", "error", "-select_streams", "v:0", "-show_entries"])
            .arg("stream=width,height,r_frame_rate,nb_frames,duration:format=duration")
            .args(["-of", "default=noprint_wrappers=1"])
            .arg(path)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let child = self.spawn(&self.ffprobe, &mut cmd)?;
        let out = child.wait_with_output().map_err(|e| Error::ProgramFailed {
            program: self.ffprobe.display().to_string(),
            reason: e.to_string(),
        })?;
        let failed = |reason: String| Error::ProgramFailed {
            program: self.ffprobe.display().to_string(),
            reason,
        };
        if !out.status.success() {
            return Err(failed(format!(
                "{} on {}: {}",
                out.status,
                path.display(),
                String::from_utf8_lossy(&out.stderr).trim()
            )));
        }
        let text = String::from_utf8_lossy(&out.stdout);
        let get = |key: &str| {
            text.lines()
                .find_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
                .map(str::trim)
        };
        let dim = |key: &str| {
            get(key)
                .and_then(|v| v.parse::<usize>().ok())
                .filter(|&v| v > 0)
        };
        let (Some(w), Some(h)) = (dim("width"), dim("height")) else {
            return Err(failed(format!("no video stream in {}", path.display())));
        };
        let fps = get("r_frame_rate")
            .and_then(|r| {
                let (n, d) = r.split_once('/').unwrap_or((r, "1"));
                let (n, d) = (n.parse::<f64>().ok()?, d.parse::<f64>().ok()?);
                (d > 0.0 && n > 0.0).then_some(n / d)
            })
            .ok_or_else(|| failed(format!("no frame rate for {}", path.display())))?;
        // The stream's own count (MP4, MOV), else its or the file's duration times the
        // rate (Matroska states no count); "N/A" where the container has neither.
        let first_number = |key: &str| {
            text.lines()
                .filter_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
                .find_map(|v| {
                    v.trim()
                        .parse::<f64>()
                        .ok()
                        .filter(|v| v.is_finite() && *v > 0.0)
                })
        };
        let frame_count = first_number("nb_frames")
            .or_else(|| first_number("duration").map(|d| (d * fps).round()))
            .map(|n| n as usize);
        Ok(Probed {
            width: w,
            height: h,
            fps_hz: fps,
            frame_count,
        })
    }
}

/// What [`Ffmpeg::probe_stream`] read of a file's first video stream.
struct Probed {
    width: usize,
    height: usize,
    fps_hz: f64,
    frame_count: Option<usize>,
}

/// Reads a video file frame by frame through `ffmpeg` (decoded to raw grey or RGB bytes
/// on a pipe). An iterator of frames; a partial last frame or an ffmpeg failure is an
/// error.
pub struct VideoReader {
    child: Child,
    stdout: BufReader<ChildStdout>,
    program: String,
    width: usize,
    height: usize,
    fps_hz: f64,
    color: ColorMode,
    index: usize,
    camera_id: String,
    buf: Vec<u8>,
    done: bool,
    frame_count: Option<usize>,
}

impl VideoReader {
    /// Starts decoding `path`.
    ///
    /// # Errors
    /// [`Error::ProgramMissing`] naming `ffprobe` or `ffmpeg` when not installed,
    /// [`Error::ProgramFailed`] when the file is not a video they can read.
    pub fn open(path: impl AsRef<Path>, color: ColorMode, ffmpeg: &Ffmpeg) -> Result<Self> {
        let path = path.as_ref();
        let Probed {
            width,
            height,
            fps_hz,
            frame_count,
        } = ffmpeg.probe_stream(path)?;
        let pix_fmt = match color {
            ColorMode::Gray => "gray",
            ColorMode::Rgb => "rgb24",
        };
        let mut cmd = Command::new(&ffmpeg.ffmpeg);
        cmd.args(["-v", "error", "-nostdin", "-i"])
            .arg(path)
            .args(["-f", "rawvideo", "-pix_fmt", pix_fmt, "-"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let mut child = ffmpeg.spawn(&ffmpeg.ffmpeg, &mut cmd)?;
        let program = ffmpeg.ffmpeg.display().to_string();
        let Some(stdout) = child.stdout.take() else {
            let _ = child.kill();
            return Err(Error::ProgramFailed {
                program,
                reason: "no output pipe".to_string(),
            });
        };
        let channels = if color == ColorMode::Gray { 1 } else { 3 };
        let camera_id = path
            .file_stem()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "video".to_string());
        Ok(Self {
            child,
            stdout: BufReader::new(stdout),
            program,
            width,
            height,
            fps_hz,
            color,
            index: 0,
            camera_id,
            buf: vec![0; width * height * channels],
            done: false,
            frame_count,
        })
    }

    /// The number of frames the file states (its stream's frame count, else its duration
    /// times the rate), for progress bars; `None` when it states neither. A hint: the
    /// frames decoded can differ (a damaged or variable-rate file).
    pub fn frame_count(&self) -> Option<usize> {
        self.frame_count
    }

    /// Frame width (pixels).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Frame height (pixels).
    pub fn height(&self) -> usize {
        self.height
    }

    /// Frame rate the file declares (Hz), used for the stamps.
    pub fn fps_hz(&self) -> f64 {
        self.fps_hz
    }

    fn stderr_text(&mut self) -> String {
        let mut text = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            let _ = e.read_to_string(&mut text);
        }
        text.trim().to_string()
    }

    /// The next frame, or `None` at the end of the video.
    ///
    /// # Errors
    /// [`Error::ProgramFailed`] when ffmpeg fails or the stream ends mid-frame.
    pub fn next_frame(&mut self) -> Result<Option<ImageFrame>> {
        if self.done {
            return Ok(None);
        }
        let mut filled = 0;
        while filled < self.buf.len() {
            match self.stdout.read(&mut self.buf[filled..]) {
                Ok(0) => break,
                Ok(n) => filled += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    self.done = true;
                    return Err(Error::ProgramFailed {
                        program: self.program.clone(),
                        reason: format!("reading its output: {e}"),
                    });
                }
            }
        }
        if filled < self.buf.len() {
            self.done = true;
            let status = self.child.wait();
            let stderr = self.stderr_text();
            let ok = status.as_ref().is_ok_and(|s| s.success());
            if filled == 0 && ok {
                return Ok(None);
            }
            return Err(Error::ProgramFailed {
                program: self.program.clone(),
                reason: format!(
                    "after {} frames ({} of {} bytes of the next; exit {:?}): {stderr}",
                    self.index,
                    filled,
                    self.buf.len(),
                    status.map(|s| s.code())
                ),
            });
        }
        let (w, h) = (self.width, self.height);
        let image = match self.color {
            ColorMode::Gray => FrameImage::Gray(GrayImage::from_vec(
                w,
                h,
                self.buf.iter().map(|&v| f32::from(v) / 255.0).collect(),
            )?),
            ColorMode::Rgb => FrameImage::Rgb(RgbImage::from_vec(
                w,
                h,
                self.buf
                    .chunks_exact(3)
                    .map(|p| [p[0], p[1], p[2]])
                    .collect(),
            )?),
        };
        let frame = ImageFrame {
            stamp_ns: frame_stamp_ns(self.index, self.fps_hz),
            camera_id: self.camera_id.clone(),
            image,
        };
        self.index += 1;
        Ok(Some(frame))
    }
}

impl Iterator for VideoReader {
    type Item = Result<ImageFrame>;

    fn next(&mut self) -> Option<Self::Item> {
        self.next_frame().transpose()
    }
}

impl Drop for VideoReader {
    fn drop(&mut self) {
        if !self.done {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// How a [`VideoWriter`] encodes: the codec and the pixel format of the file.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Encoding {
    /// ffmpeg's `-c:v` (e.g. `ffv1` for lossless, `libx264`); `None`: the container's
    /// default codec.
    pub codec: Option<String>,
    /// ffmpeg's output `-pix_fmt`; `None`: ffmpeg's choice for the codec, which for RGB
    /// frames into `libx264` is 4:4:4 (High 4:4:4 profile), a file that browsers, phones
    /// and most desktop players cannot play.
    pub pixel_format: Option<String>,
    /// Drop the last column or row of frames with an odd width or height (4:2:0 chroma
    /// needs even sizes); the frames given to [`VideoWriter::write`] keep their size.
    pub even_size: bool,
}

impl Encoding {
    /// H.264 in 4:2:0 (`libx264`, `yuv420p`), the file every player plays; odd sizes lose
    /// their last column or row.
    pub fn playable_h264() -> Self {
        Self {
            codec: Some("libx264".into()),
            pixel_format: Some("yuv420p".into()),
            even_size: true,
        }
    }
}

/// Encodes frames into a video file through `ffmpeg` (raw frames on its input pipe).
pub struct VideoWriter {
    child: Child,
    stdin: Option<ChildStdin>,
    program: String,
    width: usize,
    height: usize,
    color: ColorMode,
    buf: Vec<u8>,
}

impl VideoWriter {
    /// Starts encoding `width x height` frames at `fps_hz` into `path` (overwritten). The
    /// container comes from the extension; `codec` (e.g. `ffv1` for lossless, `libx264`)
    /// overrides ffmpeg's default for it. Grey frames are written as 8 bits.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a zero size or bad rate, [`Error::ProgramMissing`]
    /// without ffmpeg.
    pub fn create(
        path: impl AsRef<Path>,
        width: usize,
        height: usize,
        fps_hz: f64,
        color: ColorMode,
        codec: Option<&str>,
        ffmpeg: &Ffmpeg,
    ) -> Result<Self> {
        let encoding = Encoding {
            codec: codec.map(str::to_owned),
            ..Encoding::default()
        };
        Self::create_with(path, width, height, fps_hz, color, &encoding, ffmpeg)
    }

    /// [`VideoWriter::create`] with the codec and pixel format of `encoding` (for a video
    /// people will watch: [`Encoding::playable_h264`]).
    ///
    /// # Errors
    /// As [`VideoWriter::create`].
    pub fn create_with(
        path: impl AsRef<Path>,
        width: usize,
        height: usize,
        fps_hz: f64,
        color: ColorMode,
        encoding: &Encoding,
        ffmpeg: &Ffmpeg,
    ) -> Result<Self> {
        check_fps(fps_hz)?;
        if width == 0 || height == 0 {
            return Err(Error::invalid(
                "width/height",
                "frames need at least one pixel",
            ));
        }
        let pix_fmt = match color {
            ColorMode::Gray => "gray",
            ColorMode::Rgb => "rgb24",
        };
        let mut cmd = Command::new(&ffmpeg.ffmpeg);
        cmd.args([
            "-v", "error", "-y", "-f", "rawvideo", "-pix_fmt", pix_fmt, "-s",
        ])
        .arg(format!("{width}x{height}"))
        .arg("-r")
        .arg(format!("{fps_hz}"))
        .args(["-i", "-"]);
        if encoding.even_size && (width % 2 == 1 || height % 2 == 1) {
            if width < 2 || height < 2 {
                return Err(Error::invalid(
                    "width/height",
                    format!(
                        "{width} x {height} has no even-sized crop for 4:2:0 video; write PNG frames instead"
                    ),
                ));
            }
            cmd.args(["-vf", &format!("crop={}:{}:0:0", width & !1, height & !1)]);
        }
        if let Some(codec) = &encoding.codec {
            cmd.args(["-c:v", codec]);
        }
        if let Some(pixel_format) = &encoding.pixel_format {
            cmd.args(["-pix_fmt", pixel_format]);
        }
        cmd.arg(path.as_ref())
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        let mut child = ffmpeg.spawn(&ffmpeg.ffmpeg, &mut cmd)?;
        let stdin = child.stdin.take();
        Ok(Self {
            child,
            stdin,
            program: ffmpeg.ffmpeg.display().to_string(),
            width,
            height,
            color,
            buf: Vec::new(),
        })
    }

    fn failed(&mut self, what: String) -> Error {
        self.stdin = None;
        let status = self.child.wait();
        let mut stderr = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            let _ = e.read_to_string(&mut stderr);
        }
        Error::ProgramFailed {
            program: self.program.clone(),
            reason: format!(
                "{what} (exit {:?}): {}",
                status.map(|s| s.code()),
                stderr.trim()
            ),
        }
    }

    /// Appends one frame. A grey frame given to an RGB writer is expanded, an RGB frame
    /// given to a grey writer converted.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a frame of another size, [`Error::ProgramFailed`]
    /// when ffmpeg stopped.
    pub fn write(&mut self, image: &FrameImage) -> Result<()> {
        if (image.width(), image.height()) != (self.width, self.height) {
            return Err(Error::invalid(
                "image",
                format!(
                    "frame is {} x {}, the video {} x {}",
                    image.width(),
                    image.height(),
                    self.width,
                    self.height
                ),
            ));
        }
        self.buf.clear();
        let to_u8 = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
        match (self.color, image) {
            (ColorMode::Gray, FrameImage::Gray(g)) => {
                self.buf.extend(g.as_slice().iter().map(|&v| to_u8(v)));
            }
            (ColorMode::Gray, FrameImage::Rgb(c)) => {
                self.buf
                    .extend(c.to_gray().as_slice().iter().map(|&v| to_u8(v)));
            }
            (ColorMode::Rgb, FrameImage::Rgb(c)) => {
                self.buf.extend_from_slice(c.as_slice().as_flattened());
            }
            (ColorMode::Rgb, FrameImage::Gray(g)) => {
                self.buf
                    .extend(g.as_slice().iter().flat_map(|&v| [to_u8(v); 3]));
            }
        }
        let result = match self.stdin.as_mut() {
            Some(stdin) => stdin.write_all(&self.buf),
            None => Err(std::io::Error::other("input pipe closed")),
        };
        result.map_err(|e| self.failed(format!("writing a frame: {e}")))
    }

    /// Closes the input and waits for ffmpeg to finish the file.
    ///
    /// # Errors
    /// [`Error::ProgramFailed`] when ffmpeg exits with an error.
    pub fn finish(mut self) -> Result<()> {
        self.stdin = None;
        let status = self.child.wait();
        if status.as_ref().is_ok_and(|s| s.success()) {
            return Ok(());
        }
        Err(self.failed("finishing the file".to_string()))
    }
}

impl Drop for VideoWriter {
    fn drop(&mut self) {
        self.stdin = None;
        let _ = self.child.wait();
    }
}
