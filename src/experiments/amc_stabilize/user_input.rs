//! Stabilizing a real input (a video, a folder of frames, an MCAP image topic): the
//! stabilized video, its metrics against the unstabilized reference, the estimated
//! orientations as a TUM trajectory and a Gyroflow `.gcsv` log.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use amc_stabilize::metrics::{FrameMetrics, SequenceMetrics};
use amc_stabilize::{Mode, OutputSize, Stabilizer, StabilizerParams};
use anyhow::{Context, Result, bail};
use embodied_core::camera::Camera;
use hal::gcsv::GcsvHeader;
use hal::msg::FrameImage;
use hal::video::FrameSource;
use serde::Serialize;

use super::figures::{PlotData, plot_input_metrics};
use super::reference::Reference;
use super::results::{SequenceResult, Stream};
use crate::report::{machine_description, progress, write_json};

/// Settings of [`stabilize_input`].
#[derive(Debug, Clone)]
pub struct InputOptions {
    /// The input (video, folder, .mcap).
    pub input: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Smooth or saccade.
    pub mode: Mode,
    /// Camera intrinsics (camera_info or OpenCV YAML).
    pub intrinsics: Option<PathBuf>,
    /// The assumed horizontal field of view without intrinsics (deg).
    pub default_hfov_deg: f64,
    /// MCAP topic.
    pub topic: Option<String>,
    /// Frame rate of a folder (Hz).
    pub fps: f64,
    /// Output size.
    pub output: OutputSize,
    /// Processing downsampling factor.
    pub downsample: usize,
    /// Write PNG frames instead of a video.
    pub frames: bool,
    /// Stop after this many frames.
    pub max_frames: Option<usize>,
    /// The camera's rolling-shutter readout time, first row to last (s; 0 = global
    /// shutter, Algorithm 1): `StabilizerParams::rolling_shutter_readout_s`.
    pub rolling_shutter_readout_s: f64,
    /// Progress bar.
    pub progress: bool,
}

/// What [`stabilize_input`] measured.
#[derive(Debug, Clone, Serialize)]
pub struct InputReport {
    /// The binary.
    pub binary: &'static str,
    /// The machine.
    pub machine: String,
    /// Input path.
    pub input: String,
    /// Camera used.
    pub camera: String,
    /// Whether the camera was assumed (no --intrinsics).
    pub camera_assumed: bool,
    /// Parameters.
    pub params: StabilizerParams,
    /// Frames.
    pub frames: usize,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Metrics of the unstabilized reference and of the output.
    pub sequences: Vec<SequenceResult>,
    /// Stabilizer speed (fps of push time).
    pub fps_stabilizer: f64,
    /// Files written, by their names in the output folder.
    pub files: Vec<String>,
    /// Why the input ended before its end, when a frame could not be read or had another
    /// size than the first: the outputs then cover the `frames` read before it.
    pub stopped_early: Option<String>,
    /// What the input fell short of although it ended normally: undecodable images of
    /// the MCAP topic that were skipped, or fewer frames than a video's header states.
    pub shortfall: Option<String>,
}

/// File name endings that `-o` (an output folder) is refused with: a user who writes
/// `-o stable.mp4` means a video file and would otherwise get a folder of that name.
const FILE_LIKE_OUTPUT_ENDINGS: [&str; 12] = [
    "mp4", "mkv", "mov", "avi", "webm", "m4v", "mcap", "png", "jpg", "jpeg", "csv", "json",
];

/// `out` must name a folder: an existing directory, or a new path whose name does not end
/// like a video, MCAP, image, CSV or JSON file.
pub fn check_output_folder(out: &Path) -> Result<()> {
    if out.is_dir() {
        return Ok(());
    }
    let ending = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if let Some(e) = ending.filter(|e| FILE_LIKE_OUTPUT_ENDINGS.contains(&e.as_str())) {
        let folder = out.with_extension("");
        bail!(
            "-o/--out names the output folder, and {} looks like a .{e} file: give a folder, \
             e.g. -o {} (the stabilized video is written into it as \
             <input name>_stabilized.mp4, next to metrics.csv, results.json, metrics.png, \
             orientation_tum.txt and the .gcsv log)",
            out.display(),
            folder.display()
        );
    }
    Ok(())
}

/// Stabilizes a real input: writes the stabilized video (or frames), `metrics.csv`,
/// `results.json`, `metrics.png`, `orientation_tum.txt` and `<stem>.gcsv` into the
/// output folder.
///
/// # Errors
/// On input, camera, stabilizer or file errors.
pub fn stabilize_input(opts: &InputOptions) -> Result<InputReport> {
    check_output_folder(&opts.out)?;
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("cannot create {}", opts.out.display()))?;
    let mut source = FrameSource::open(&opts.input, opts.topic.as_deref(), opts.fps)?;
    let fps = source.fps_hz();
    if opts.rolling_shutter_readout_s > 1.0 / fps {
        bail!(
            "--rolling-shutter-ms {} ms is longer than a frame at {fps:.2} fps ({:.2} ms): \
             the readout of a frame ends before the next one starts",
            opts.rolling_shutter_readout_s * 1e3,
            1e3 / fps
        );
    }
    let Some(first) = source.next_frame()? else {
        bail!("{} holds no frames", opts.input.display());
    };
    let (w, h) = first.dimensions();
    let (camera, assumed) = match &opts.intrinsics {
        Some(p) => {
            let cal = hal::calib::read_calibration(p)?;
            let cam = cal.camera()?;
            if (cam.width(), cam.height()) != (w, h) {
                bail!(
                    "the intrinsics are for {} x {} images but the frames are {w} x {h}",
                    cam.width(),
                    cam.height()
                );
            }
            (cam, false)
        }
        None => {
            eprintln!(
                "amc-stabilize: warning: no --intrinsics; assuming a pinhole camera with a {:.0} deg horizontal field of view (if this is off, the rotations are scaled wrongly and the averaged frames blur towards the edges: give --intrinsics, or the lens's real --hfov)",
                opts.default_hfov_deg
            );
            (
                Camera::pinhole_with_hfov(w, h, opts.default_hfov_deg.to_radians())?,
                true,
            )
        }
    };
    let params = StabilizerParams {
        mode: opts.mode,
        output: opts.output,
        downsample: opts.downsample,
        rolling_shutter_readout_s: opts.rolling_shutter_readout_s,
        ..StabilizerParams::default()
    };
    // Metrics, orientations and speed come from a processing-size stabilizer (the
    // dissertation's resolution, comparable with the reference); a second one renders a
    // full-size output when asked for.
    let meas_params = StabilizerParams {
        output: OutputSize::Processing,
        ..params.clone()
    };
    let mut meas = Stabilizer::new(camera, fps, meas_params)?;
    let mut meas_out = meas.output_buffer();
    let mut render = if opts.output == OutputSize::Processing {
        None
    } else {
        Some(Stabilizer::new(camera, fps, params.clone())?)
    };
    let mut render_out = render.as_ref().map(Stabilizer::output_buffer);
    let (ow, oh) = render.as_ref().unwrap_or(&meas).output_size();
    let stem = opts
        .input
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "input".into());
    let ffmpeg = hal::video::Ffmpeg::default();
    let use_frames = opts.frames || !ffmpeg.is_available();
    let video_path = opts.out.join(format!("{stem}_stabilized.mp4"));
    let frames_dir = opts.out.join("frames");
    let mut writer = if use_frames {
        std::fs::create_dir_all(&frames_dir)?;
        None
    } else {
        Some(hal::video::VideoWriter::create_with(
            &video_path,
            ow,
            oh,
            fps,
            hal::video::ColorMode::Rgb,
            &hal::video::Encoding::playable_h264(),
            &ffmpeg,
        )?)
    };
    let mut reference = Reference::new(&camera, &meas)?;
    let out_stream = Stream::of_mode(opts.mode);
    let mut m_none = SequenceMetrics::new(fps)?;
    let mut m_out = SequenceMetrics::new(fps)?;
    let mut csv = format!("mode,{}\n", FrameMetrics::csv_header());
    let mut orientations = Vec::new();
    let mut plot = PlotData::default();
    let total = source
        .frame_count()
        .map(|n| opts.max_frames.map_or(n, |m| n.min(m)));
    let progress = match total {
        Some(n) => progress(Some(n as u64), "stabilize", "frames", opts.progress),
        None => progress(None, "stabilize", "frames", opts.progress),
    };
    let mut time = Duration::ZERO;
    let mut next = Some(first);
    let mut n = 0usize;
    // An input that breaks off (a frame that cannot be decoded, one of another size)
    // ends the run there; everything before it is still written.
    let mut stopped_early = None;
    while let Some(frame) = next.take() {
        if (frame.width(), frame.height()) != (w, h) {
            stopped_early = Some(format!(
                "frame {n} is {} x {}, the first was {w} x {h}",
                frame.width(),
                frame.height()
            ));
            break;
        }
        let t = Instant::now();
        meas.push_into(&frame, &mut meas_out)?;
        time += t.elapsed();
        if let (Some(r), Some(o)) = (render.as_mut(), render_out.as_mut()) {
            r.push_into(&frame, o)?;
        }
        let out = &meas_out;
        let written = render_out.as_ref().unwrap_or(&meas_out);
        reference.apply(&frame)?;
        let a = m_none.push(&reference.image, Some(&reference.valid), None, None)?;
        let b = m_out.push(
            &out.image,
            Some(&out.valid),
            Some(out.orientation_wxyz),
            Some(out.view_wxyz),
        )?;
        let _ = writeln!(csv, "none,{}", a.csv_row());
        let _ = writeln!(csv, "{},{}", out_stream, b.csv_row());
        plot.t.push(n as f64 / fps);
        plot.m[0].push(a);
        plot.m[1].push(b);
        plot.m[2].push(b);
        orientations.push(out.orientation_wxyz);
        match &mut writer {
            Some(wr) => wr.write(&FrameImage::Rgb(written.image.clone()))?,
            None => {
                hal::video::write_png_frame(
                    &frames_dir,
                    n,
                    &FrameImage::Rgb(written.image.clone()),
                )?;
            }
        }
        n += 1;
        progress.inc(1);
        if opts.max_frames.is_some_and(|m| n >= m) {
            break;
        }
        next = match source.next_frame() {
            Ok(frame) => frame,
            Err(e) => {
                stopped_early = Some(format!("frame {n} could not be read: {e:#}"));
                None
            }
        };
    }
    progress.finish_and_clear();
    let stopped_by_limit = opts.max_frames.is_some_and(|m| n >= m);
    let shortfall = if stopped_early.is_none() && !stopped_by_limit {
        source.shortfall(n)
    } else {
        None
    };
    if let Some(wr) = writer {
        wr.finish()?;
    }
    // Names inside the output folder: the folder is renamed into place at the end.
    let name = |p: &Path| p.strip_prefix(&opts.out).unwrap_or(p).display().to_string();
    let mut files = Vec::new();
    files.push(if use_frames {
        name(&frames_dir)
    } else {
        name(&video_path)
    });
    let p = opts.out.join("metrics.csv");
    std::fs::write(&p, &csv)?;
    files.push(name(&p));
    let p = opts.out.join("orientation_tum.txt");
    hal::tum::write_orientations_tum(&p, &orientations, fps)?;
    files.push(name(&p));
    let p = opts.out.join(format!("{stem}.gcsv"));
    let video_name = opts
        .input
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let header = GcsvHeader {
        video_name: &video_name,
        readout_s: Some(opts.rolling_shutter_readout_s),
    };
    hal::gcsv::write_gcsv(&p, &orientations, fps, &header)?;
    files.push(name(&p));
    let p = opts.out.join("metrics.png");
    plot_input_metrics(&plot, out_stream, &opts.input.display().to_string(), &p)?;
    files.push(name(&p));
    let summary = |m: &SequenceMetrics, mode: Stream| SequenceResult::from_metrics(&stem, mode, m);
    let report = InputReport {
        binary: "amc-stabilize",
        machine: machine_description(),
        input: opts.input.display().to_string(),
        camera: format!("{:?}", camera.model()),
        camera_assumed: assumed,
        params,
        frames: n,
        fps,
        sequences: vec![
            summary(&m_none, Stream::Reference),
            summary(&m_out, out_stream),
        ],
        fps_stabilizer: if time > Duration::ZERO {
            n as f64 / time.as_secs_f64()
        } else {
            0.0
        },
        files,
        stopped_early,
        shortfall,
    };
    write_json(&opts.out.join("results.json"), &report)?;
    Ok(report)
}
