//! Real recordings through the same pipeline: a EuRoC / ASL folder (`cam0` + `imu0`,
//! ground truth from `state_groundtruth_estimate0` when present) or an MCAP log (an
//! image topic and an IMU topic, optionally a ground-truth pose topic).
//!
//! The camera is undistorted to a pinhole of the same focal lengths and principal point
//! when its calibration has distortion ([`UndistortMap`](embodied_core::camera::UndistortMap)). IMU samples are rotated into
//! the camera frame with the calibration's `body_from_camera` (EuRoC `T_BS`) when it has
//! one, and are otherwise taken to be in the camera frame already; the lever arm of
//! `T_BS` (the IMU origin in the camera frame) goes to the pipeline's
//! `imu_lever_arm_m`, the time offset is the caller's (`--imu-time-offset-ms`). When
//! every constraint's tracker has failed [`LOST_FRAMES`] frames in a row (the patch left
//! the view), the run ends there with the trajectory so far and says so. The patch is `--patch x,y,w,h`, or the
//! [`most_textured_window`] (lk-tracker) near the image centre.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};
use embodied_core::image::GrayImage;
use hal::calib::{Calibration, read_calibration};
use hal::msg::{ImuSample, Message, Pose};
use indicatif::ProgressBar;
use lk_tracker::Rect;
use lk_tracker::texture_window::most_textured_window;
use nalgebra::{Rotation3, Vector3};
use serde::Serialize;

use super::{AteReport, ConstraintRun, PATCH_SIZE_PX, bar, constraint_name, evaluate_ate};
use crate::report::write_json;
use ttcdist::{Constraint, PipelineParams};

/// Consecutive frames every tracker must fail before the run ends (the patch left the
/// view): a third of a second at 90 fps.
pub const LOST_FRAMES: usize = 30;

/// Where the recording comes from.
#[derive(Debug, Clone)]
pub enum Source {
    /// A EuRoC / ASL folder (the folder holding `mav0`, or `mav0`).
    Euroc(PathBuf),
    /// An MCAP log.
    Mcap {
        /// The file.
        path: PathBuf,
        /// Topic of the camera images.
        image_topic: String,
        /// Topic of the IMU samples.
        imu_topic: String,
        /// Topic of ground-truth camera poses, if any.
        pose_topic: Option<String>,
    },
}

/// Settings of a run on a recording.
#[derive(Debug, Clone)]
pub struct RealConfig {
    /// Constraints to run.
    pub constraints: Vec<Constraint>,
    /// Pipeline settings (the constraint is set per run).
    pub params: PipelineParams,
    /// The tracked window in the first frame; automatic when `None`.
    pub patch: Option<Rect>,
    /// Intrinsics file (ROS camera_info, OpenCV YAML or EuRoC sensor.yaml); for EuRoC the
    /// folder's `cam0/sensor.yaml` is the default.
    pub intrinsics: Option<PathBuf>,
    /// Output folder.
    pub out: Option<PathBuf>,
    /// Progress bar on stderr.
    pub progress: bool,
    /// Stop after this many frames.
    pub max_frames: Option<usize>,
}

/// One constraint's outcome on a recording.
#[derive(Debug, Clone, Serialize)]
pub struct RealRun {
    /// `phi` or `tau`.
    pub constraint: &'static str,
    /// ATE against the ground truth, when there is one.
    pub ate: Option<AteReport>,
    /// ATE (cm), repeated for convenience.
    pub ate_cm: Option<f64>,
    /// Why there is no ATE although there is ground truth (the alignment failed).
    pub ate_error: Option<String>,
    /// Fraction of frames with a position.
    pub coverage: f64,
    /// Frames whose push failed.
    pub failed_frames: usize,
    /// The first error.
    pub first_error: Option<String>,
    /// Pipeline frames per second (one thread).
    pub fps: f64,
    /// The TUM file written, if any (its name in the output folder).
    pub tum: Option<PathBuf>,
    /// The last IMU bias estimate (online bias estimation; components the motion did not
    /// excite are `NotObservable`).
    pub imu_bias: Option<ttcdist::bias::ImuBiasEstimate>,
}

/// Results of a run on a recording.
#[derive(Debug, Clone, Serialize)]
pub struct RealResults {
    /// The binary.
    pub binary: &'static str,
    /// What was read.
    pub source: String,
    /// Frames pushed.
    pub frames: usize,
    /// The tracked window `[x, y, w, h]` in the first frame.
    pub patch: [usize; 4],
    /// Whether the window was chosen automatically.
    pub patch_automatic: bool,
    /// Camera frame rate of the recording (Hz).
    pub camera_fps: f64,
    /// Per constraint.
    pub runs: Vec<RealRun>,
    /// Pipeline parameters (Debug form).
    pub pipeline_params: String,
    /// Why the run ended before the recording did (the patch left the view), if it did.
    pub ended_early: Option<String>,
}

/// Reads an intrinsics file of any supported format.
///
/// # Errors
/// When the file cannot be read or parsed.
pub fn read_intrinsics(path: &Path) -> Result<Calibration> {
    read_calibration(path).with_context(|| format!("reading --intrinsics {}", path.display()))
}

/// Runs the pipeline over a recording and writes `results.json` and the TUM files.
///
/// # Errors
/// When the recording or the intrinsics cannot be read, there are no frames or IMU
/// samples, or an output cannot be written.
pub fn run_real(source: &Source, config: &RealConfig) -> Result<RealResults> {
    match source {
        Source::Euroc(dir) => {
            let data = hal::euroc::Euroc::open(dir).map_err(|e| anyhow!("{e}"))?;
            let cam = data
                .camera("cam0")
                .ok_or_else(|| anyhow!("{} has no cam0", dir.display()))?;
            let calib = match (&config.intrinsics, &cam.calibration) {
                (Some(p), _) => read_intrinsics(p)?,
                (None, Some(c)) => c.clone(),
                (None, None) => anyhow::bail!(
                    "{} has no cam0/sensor.yaml: give --intrinsics FILE",
                    dir.display()
                ),
            };
            let rot = calib.camera_from_body();
            // Ground truth: body poses; the camera sits at body_from_camera.
            let t_bc = calib.body_from_camera.map_or_else(Vector3::zeros, |t| {
                Vector3::new(t[(0, 3)], t[(1, 3)], t[(2, 3)])
            });
            let truth: Vec<(i64, Vector3<f64>)> = data
                .ground_truth
                .iter()
                .map(|p| (p.stamp_ns, p.position + p.orientation * t_bc))
                .collect();
            let frames = cam.frames_gray().map(|f| {
                f.map(|f| (f.stamp_ns, f.image.to_gray()))
                    .map_err(|e| anyhow!("{e}"))
            });
            run_stream(
                &format!("euroc:{}", dir.display()),
                &calib,
                &rot,
                &data.imu,
                frames,
                cam.frames.len(),
                &truth,
                config,
            )
        }
        Source::Mcap {
            path,
            image_topic,
            imu_topic,
            pose_topic,
        } => {
            let intrinsics = config.intrinsics.as_ref().ok_or_else(|| {
                anyhow!("an MCAP log needs --intrinsics FILE (camera_info, OpenCV or EuRoC YAML)")
            })?;
            let calib = read_intrinsics(intrinsics)?;
            let rot = calib.camera_from_body();
            // Pass 1: the IMU samples and ground truth (small); pass 2 streams the images.
            let mut imu = Vec::new();
            let mut truth = Vec::new();
            let mut images = 0usize;
            let mut pass1 = hal::mcap_log::McapReader::open(path).map_err(|e| anyhow!("{e}"))?;
            for record in pass1.by_ref() {
                let record = record.map_err(|e| anyhow!("{e}"))?;
                match record.message {
                    Message::Imu(s) if record.topic == *imu_topic => imu.push(s),
                    Message::Pose(p) if Some(&record.topic) == pose_topic.as_ref() => {
                        truth.push((p.stamp_ns, p.position));
                    }
                    Message::Image(_) if record.topic == *image_topic => images += 1,
                    _ => {}
                }
            }
            let empty = |topic: &str, wanted: &str| {
                anyhow!(
                    "{}",
                    hal::mcap_log::explain_empty_topic(path, topic, wanted)
                )
            };
            if images == 0 {
                return Err(empty(image_topic, hal::ros2::IMAGE_TYPE));
            }
            if imu.is_empty() {
                return Err(empty(imu_topic, hal::ros2::IMU_TYPE));
            }
            if let (Some(topic), true) = (pose_topic, truth.is_empty()) {
                return Err(empty(topic, hal::ros2::POSE_STAMPED_TYPE));
            }
            for topic in [Some(image_topic), Some(imu_topic), pose_topic.as_ref()]
                .into_iter()
                .flatten()
            {
                if let Some(note) = hal::mcap_log::skipped_summary(pass1.warnings(), topic) {
                    eprintln!("ttcdist-trajectory: warning: {note}");
                }
            }
            imu.sort_by_key(|s: &ImuSample| s.stamp_ns);
            truth.sort_by_key(|p: &(i64, Vector3<f64>)| p.0);
            let reader = hal::mcap_log::McapReader::open(path).map_err(|e| anyhow!("{e}"))?;
            let topic = image_topic.clone();
            let frames = reader.filter_map(move |r| match r {
                Ok(rec) => match rec.message {
                    Message::Image(f) if rec.topic == topic => {
                        Some(Ok((f.stamp_ns, f.image.to_gray())))
                    }
                    _ => None,
                },
                Err(e) => Some(Err(anyhow!("{e}"))),
            });
            run_stream(
                &format!("mcap:{}", path.display()),
                &calib,
                &rot,
                &imu,
                frames,
                images,
                &truth,
                config,
            )
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn run_stream(
    name: &str,
    calib: &Calibration,
    camera_from_body: &Rotation3<f64>,
    imu: &[ImuSample],
    mut frames: impl Iterator<Item = Result<(i64, GrayImage)>>,
    frame_count: usize,
    truth: &[(i64, Vector3<f64>)],
    config: &RealConfig,
) -> Result<RealResults> {
    anyhow::ensure!(!config.constraints.is_empty(), "no constraint to run");
    anyhow::ensure!(!imu.is_empty(), "{name}: no IMU samples");
    let (pinhole, undistort) = calib
        .undistorted_pinhole()
        .map_err(|e| anyhow!("intrinsics: {e}"))?;
    let prepare = |img: GrayImage, out: &mut GrayImage| -> Result<()> {
        match &undistort {
            Some(map) => map.apply_into(&img, 0.0, out).map_err(|e| anyhow!("{e}")),
            None => {
                *out = img;
                Ok(())
            }
        }
    };
    let (w, h) = (calib.width, calib.height);
    let mut image = GrayImage::new(w, h, 0.0).map_err(|e| anyhow!("{e}"))?;
    let (t0_ns, first) = frames
        .next()
        .ok_or_else(|| anyhow!("{name}: no frames"))??;
    let first_dims = first.dimensions();
    prepare(first, &mut image)?;
    anyhow::ensure!(
        image.dimensions() == (w, h),
        "{name}: frames are {:?} but the intrinsics say {w}x{h}",
        image.dimensions()
    );
    let (patch, automatic) = match config.patch {
        Some(p) => (p, false),
        None => (
            most_textured_window(&image, PATCH_SIZE_PX, PATCH_SIZE_PX)?,
            true,
        ),
    };
    let rel = |ns: i64| (ns - t0_ns) as f64 * 1e-9;
    let mut params = config.params.clone();
    if let (Some(t), true) = (calib.body_from_camera, params.imu_lever_arm_m == [0.0; 3]) {
        // body_from_camera = [R t]: the body (IMU) origin in the camera frame is -R^T t.
        let r = t.fixed_view::<3, 3>(0, 0).into_owned();
        let lever = -(r.transpose() * Vector3::new(t[(0, 3)], t[(1, 3)], t[(2, 3)]));
        params.imu_lever_arm_m = [lever.x, lever.y, lever.z];
    }
    let mut runs = config
        .constraints
        .iter()
        .map(|&c| ConstraintRun::new(c, pinhole, &image, 0.0, patch, &params))
        .collect::<Result<Vec<_>>>()?;
    let mut ended_early = None;
    let limit = config.max_frames.unwrap_or(usize::MAX).min(frame_count);
    let progress = if config.progress {
        bar(limit as u64, true)
    } else {
        ProgressBar::hidden()
    };
    let mut next_imu = imu.partition_point(|s| s.stamp_ns < t0_ns);
    let mut stamps = vec![t0_ns];
    let mut pushed = 1usize;
    progress.inc(1);
    for item in frames {
        if pushed >= limit {
            break;
        }
        let (stamp_ns, img) = item?;
        if img.dimensions() != first_dims {
            anyhow::bail!(
                "{name}: frame {} (stamp {stamp_ns} ns) is {} x {}, the first was {} x {}: \
                 the camera's resolution changed in the middle of the recording; cut the \
                 recording there (--max-frames {}) or split it",
                stamps.len(),
                img.width(),
                img.height(),
                first_dims.0,
                first_dims.1,
                stamps.len()
            );
        }
        if stamp_ns <= *stamps.last().unwrap_or(&i64::MIN) {
            continue;
        }
        while next_imu < imu.len() && imu[next_imu].stamp_ns <= stamp_ns {
            let s = &imu[next_imu];
            let t = rel(s.stamp_ns);
            if let (Some(g), Some(a)) = (s.gyro_rps(), s.accel_mps2()) {
                let g = camera_from_body * g;
                let a = camera_from_body * a;
                for r in &mut runs {
                    r.push_gyro(t, [g.x, g.y, g.z]);
                    r.push_accel(t, [a.x, a.y, a.z]);
                }
            }
            next_imu += 1;
        }
        prepare(img, &mut image)?;
        for r in &mut runs {
            r.push_frame(rel(stamp_ns), &image);
        }
        stamps.push(stamp_ns);
        pushed += 1;
        progress.inc(1);
        if runs.iter().all(|r| r.consecutive_failures >= LOST_FRAMES) {
            ended_early = Some(format!(
                "the patch was lost for {LOST_FRAMES} frames in a row at t = {:.3} s (frame {}): \
                 it left the view or lost its texture; the trajectory ends there (give a \
                 patch that stays in view with --rect, or cut the recording with --max-frames)",
                rel(stamp_ns),
                pushed - 1
            ));
            break;
        }
    }
    progress.finish_and_clear();
    let camera_fps = if stamps.len() > 1 {
        (stamps.len() - 1) as f64 / rel(*stamps.last().unwrap_or(&t0_ns)).max(1e-9)
    } else {
        0.0
    };
    if let Some(dir) = &config.out {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating the output folder {}", dir.display()))?;
    }
    let truth_t: Vec<f64> = truth.iter().map(|p| rel(p.0)).collect();
    let truth_p: Vec<Vector3<f64>> = truth.iter().map(|p| p.1).collect();
    let mut out_runs = Vec::new();
    for run in &runs {
        let (t, p): (Vec<f64>, Vec<Vector3<f64>>) = run
            .estimates
            .iter()
            .filter_map(|e| e.position.map(|p| (e.t_s, Vector3::from(p))))
            .unzip();
        // With ground truth, an alignment that fails is reported, not taken for "none".
        let (ate, ate_error) = if truth.is_empty() {
            (None, None)
        } else if truth.len() < 3 || t.len() < 3 {
            (
                None,
                Some(format!(
                    "{} estimated and {} ground-truth positions; the alignment needs 3 of each",
                    t.len(),
                    truth.len()
                )),
            )
        } else {
            match evaluate_ate(&t, &p, &truth_t, &truth_p) {
                Ok(a) => (Some(a), None),
                Err(e) => (None, Some(crate::report::error_chain(&e))),
            }
        };
        let tum = match &config.out {
            Some(dir) => {
                let path = dir.join(format!("{}.tum", constraint_name(run.constraint)));
                let poses: Vec<Pose> = run
                    .tum_poses()
                    .into_iter()
                    .map(|mut p| {
                        p.stamp_ns += t0_ns;
                        p
                    })
                    .collect();
                hal::tum::write_tum(&path, &poses).map_err(|e| anyhow!("{e}"))?;
                path.file_name().map(PathBuf::from)
            }
            None => None,
        };
        out_runs.push(RealRun {
            constraint: constraint_name(run.constraint),
            ate_cm: ate.as_ref().map(|a| a.ate_cm),
            ate,
            ate_error,
            coverage: t.len() as f64 / (run.frames.max(2) - 1) as f64,
            failed_frames: run.failed_frames,
            first_error: run.first_error.clone(),
            fps: run.fps(),
            tum,
            imu_bias: run.estimates.iter().rev().find_map(|e| e.imu_bias),
        });
    }
    if let (Some(dir), false) = (&config.out, truth.is_empty()) {
        let poses: Vec<Pose> = truth
            .iter()
            .map(|&(stamp_ns, position)| Pose {
                stamp_ns,
                frame_id: "world".into(),
                position,
                orientation: nalgebra::UnitQuaternion::identity(),
            })
            .collect();
        hal::tum::write_tum(dir.join("groundtruth.tum"), &poses).map_err(|e| anyhow!("{e}"))?;
    }
    let results = RealResults {
        binary: "ttcdist-trajectory",
        source: name.to_string(),
        frames: pushed,
        patch: [patch.x, patch.y, patch.width, patch.height],
        patch_automatic: automatic,
        camera_fps,
        runs: out_runs,
        pipeline_params: format!("{:?}", params),
        ended_early,
    };
    if let Some(dir) = &config.out {
        write_json(&dir.join("results.json"), &results)?;
    }
    Ok(results)
}
