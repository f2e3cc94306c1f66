//! ffmpeg's vidstab against our stabilizer on one benchmark sequence, measured with the
//! same metrics on the same frames.

use amc_stabilize::metrics::SequenceMetrics;
use amc_stabilize::{Mode, StabilizedFrame, Stabilizer};
use anyhow::{Context, Result, bail};
use embodied_core::image::{Image, RgbImage};
use embodied_sim::worlds::flight::{BenchmarkConfig, FlightSequence, SequenceSpec};

use hal::msg::FrameImage;

use super::benchmark::{BenchmarkOptions, params_for, stabilizer_readout_s};
use super::reference::Reference;
use super::results::{SequenceResult, Stream, VidstabComparison};
use crate::report::progress;

/// Runs `cmd`, failing with its stderr.
fn run_cmd(cmd: &mut std::process::Command) -> Result<()> {
    let out = cmd
        .output()
        .with_context(|| format!("cannot run {cmd:?} (is ffmpeg installed?)"))?;
    if !out.status.success() {
        bail!(
            "{cmd:?} failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(())
}

/// `cmd` as a shell line, for `results.json`.
fn cmd_string(cmd: &std::process::Command) -> String {
    std::iter::once(cmd.get_program().to_string_lossy().into_owned())
        .chain(cmd.get_args().map(|a| a.to_string_lossy().into_owned()))
        .collect::<Vec<_>>()
        .join(" ")
}

/// ffmpeg's vidstab on one benchmark sequence against ours, measured identically.
///
/// The sequence is rendered and written through the same unstabilized reference (4x
/// downsampled, undistorted, cropped: the frames "none" is measured on), losslessly
/// (FFV1), vidstab is run on that video (two passes: `vidstabdetect`, then
/// `vidstabtransform` with `smoothing`, `crop=black`, `zoom=0`, `optzoom=0` so its output
/// keeps the frame size and marks uncovered pixels black), the result is read back and
/// measured with the same metrics; pixels that are black in vidstab's output count as
/// invalid (vidstab reports no mask). A second transform with `tripod=1` (a fixed view,
/// vidstab's analogue of the saccade mode) is measured too.
///
/// # Errors
/// Without ffmpeg/vidstab, or on file errors.
pub fn compare_vidstab(
    spec: &SequenceSpec,
    config: &BenchmarkConfig,
    opts: &BenchmarkOptions,
    downsample: usize,
) -> Result<VidstabComparison> {
    let dir = opts.out.join("vidstab");
    std::fs::create_dir_all(&dir)?;
    let seq = FlightSequence::new(spec, config, opts.seed)?;
    let cam = *seq.camera();
    let fps = seq.fps();
    let mut ss = [
        Stabilizer::new(
            cam,
            fps,
            params_for(Mode::Smooth, downsample, stabilizer_readout_s(opts, config)),
        )?,
        Stabilizer::new(
            cam,
            fps,
            params_for(
                Mode::Saccade,
                downsample,
                stabilizer_readout_s(opts, config),
            ),
        )?,
    ];
    let mut reference = Reference::new(&cam, &ss[0])?;
    let (w, h) = reference.image.dimensions();
    let input = dir.join(format!("{}_input.mkv", spec.name));
    let ffmpeg = hal::video::Ffmpeg::default();
    let mut writer = hal::video::VideoWriter::create(
        &input,
        w,
        h,
        fps,
        hal::video::ColorMode::Rgb,
        Some("ffv1"),
        &ffmpeg,
    )?;
    let mut metrics: Vec<SequenceMetrics> = (0..4)
        .map(|_| SequenceMetrics::new(fps))
        .collect::<Result<_, _>>()?;
    let mut outs: Vec<StabilizedFrame> = ss.iter().map(Stabilizer::output_buffer).collect();
    let progress = progress(
        Some(seq.num_frames() as u64),
        "vidstab",
        "frames",
        opts.progress,
    );
    let mut snapshot: Option<[RgbImage; 3]> = None;
    let snap_at = seq.num_frames() / 2;
    for i in 0..seq.num_frames() {
        let f = seq.render(i)?;
        reference.apply(&f.image)?;
        writer.write(&FrameImage::Rgb(reference.image.clone()))?;
        metrics[0].push(&reference.image, Some(&reference.valid), None, None)?;
        for (k, s) in ss.iter_mut().enumerate() {
            s.push_into(&f.image, &mut outs[k])?;
            metrics[k + 1].push(&outs[k].image, Some(&outs[k].valid), None, None)?;
        }
        if i == snap_at {
            snapshot = Some([
                reference.image.clone(),
                outs[0].image.clone(),
                outs[1].image.clone(),
            ]);
        }
        progress.inc(1);
    }
    writer.finish()?;
    progress.finish_and_clear();
    let trf = dir.join("transforms.trf");
    let output = dir.join(format!("{}_vidstab.mkv", spec.name));
    let mut detect = std::process::Command::new(&ffmpeg.ffmpeg);
    detect
        .args(["-v", "error", "-y", "-i"])
        .arg(&input)
        .arg("-vf")
        .arg(format!(
            "format=yuv444p,vidstabdetect=shakiness=10:accuracy=15:result={}",
            trf.display()
        ))
        .args(["-f", "null", "-"]);
    let mut transform = std::process::Command::new(&ffmpeg.ffmpeg);
    transform
        .args(["-v", "error", "-y", "-i"])
        .arg(&input)
        .arg("-vf")
        .arg(format!(
            "format=yuv444p,vidstabtransform=input={}:smoothing={}:crop=black:zoom=0:optzoom=0:interpol=bicubic",
            trf.display(),
            opts.vidstab_smoothing
        ))
        .args(["-c:v", "ffv1"])
        .arg(&output);
    let output_tripod = dir.join(format!("{}_vidstab_tripod.mkv", spec.name));
    let mut tripod = std::process::Command::new(&ffmpeg.ffmpeg);
    tripod
        .args(["-v", "error", "-y", "-i"])
        .arg(&input)
        .arg("-vf")
        .arg(format!(
            "format=yuv444p,vidstabtransform=input={}:tripod=1:crop=black:zoom=0:optzoom=0:interpol=bicubic",
            trf.display()
        ))
        .args(["-c:v", "ffv1"])
        .arg(&output_tripod);
    let commands = vec![
        cmd_string(&detect),
        cmd_string(&transform),
        cmd_string(&tripod),
    ];
    run_cmd(&mut detect)?;
    run_cmd(&mut transform)?;
    run_cmd(&mut tripod)?;
    metrics.push(SequenceMetrics::new(fps)?);
    let mut mask = Image::new(w, h, 1u8)?;
    let mut vid_mid: Option<RgbImage> = None;
    for (k, path) in [(3usize, &output), (4, &output_tripod)] {
        let reader = hal::video::VideoReader::open(path, hal::video::ColorMode::Rgb, &ffmpeg)?;
        for (i, frame) in reader.enumerate() {
            let frame = frame?;
            let FrameImage::Rgb(img) = frame.image else {
                bail!("vidstab output is not RGB");
            };
            for (m, p) in mask.as_mut_slice().iter_mut().zip(img.as_slice()) {
                // Black (up to YUV rounding) is vidstab's fill.
                *m = u8::from(p.iter().any(|&c| c > 3));
            }
            metrics[k].push(&img, Some(&mask), None, None)?;
            if i == snap_at && k == 3 {
                vid_mid = Some(img);
            }
        }
    }
    if let (Some([a, b, c]), Some(d)) = (snapshot, vid_mid) {
        let mut canvas = RgbImage::new(2 * w, 2 * h, [255; 3])?;
        for (k, img) in [&a, &b, &c, &d].iter().enumerate() {
            let (ox, oy) = ((k % 2) * w, (k / 2) * h);
            for y in 0..h {
                for x in 0..w {
                    canvas[(ox + x, oy + y)] = img[(x, y)];
                }
            }
        }
        embodied_core::image::save_rgb(
            dir.join(format!("{}_none_stab_sacc_vidstab.png", spec.name)),
            &canvas,
        )?;
    }
    let names = [
        Stream::Reference,
        Stream::Smooth,
        Stream::Saccade,
        Stream::Vidstab,
        Stream::VidstabTripod,
    ];
    let rows = metrics
        .iter()
        .zip(names)
        .map(|(m, mode)| SequenceResult {
            // vidstab's outputs have no estimated orientation to report.
            w_rms_dps: None,
            w_view_rms_dps: None,
            ..SequenceResult::from_metrics(spec.name, mode, m)
        })
        .collect();
    Ok(VidstabComparison {
        sequence: spec.name.to_string(),
        commands,
        rows,
        note: "vidstab runs on the unstabilized reference frames (4x downsampled, undistorted, cropped; lossless FFV1), so all four rows have the same size and field of view; vidstab's black (uncovered, all channels <= 3) pixels count as invalid; vidstab works in YUV 4:4:4 (format=yuv444p), its output is converted back to RGB".into(),
    })
}
