//! One constraint's pipeline over a stream of samples and frames, timed, and the ATE of
//! its positions against a reference.

use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use embodied_core::camera::Pinhole;
use embodied_core::image::GrayImage;
use embodied_core::so3::quat_from_wxyz;
use hal::msg::Pose;
use lk_tracker::Rect;
use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;
use ttcdist::Pipeline;

use super::{Constraint, EstimateMode, MAX_TIME_DIFF_S, PipelineParams, constraint_name};

/// One estimated pose of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatePoint {
    /// Frame time (s).
    pub t_s: f64,
    /// Camera position in the pipeline's fixed frame (m), when it has one.
    pub position: Option<[f64; 3]>,
    /// `fixed_from_camera` orientation, `[w, x, y, z]`.
    pub fixed_from_camera_wxyz: [f64; 4],
    /// Filtered depth of the patch centre (m), when there is one.
    pub depth: Option<f64>,
    /// What the estimate is based on.
    pub mode: EstimateMode,
    /// Whether the tracker's result was usable.
    pub track_usable: bool,
    /// The latest window solutions' depth at the window start, per axis (diagnostics).
    pub axis_z0: [Option<f64>; 3],
    /// The IMU bias estimate (online bias estimation only).
    pub imu_bias: Option<ttcdist::bias::ImuBiasEstimate>,
}

/// One constraint's pipeline over a stream: its outputs and the time spent in it.
pub struct ConstraintRun {
    /// The constraint.
    pub constraint: Constraint,
    pipeline: Pipeline,
    /// Time spent inside `push_*` calls (tracking and estimation), one thread, wall clock.
    pub busy: Duration,
    /// Thread CPU time of the push loops, when the platform reports it (synthetic runs;
    /// includes the loop over the buffered events).
    pub cpu: Option<Duration>,
    /// Frames pushed (the first, given to [`Pipeline::new`], included).
    pub frames: usize,
    /// One entry per pushed frame after the first.
    pub estimates: Vec<EstimatePoint>,
    /// Frames whose `push_frame` returned an error.
    pub failed_frames: usize,
    /// The first error of a `push_*` call, if any.
    pub first_error: Option<String>,
    /// Frames in a row whose `push_frame` failed, up to the latest.
    pub consecutive_failures: usize,
}

impl std::fmt::Debug for ConstraintRun {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ConstraintRun")
            .field("constraint", &constraint_name(self.constraint))
            .field("frames", &self.frames)
            .field("failed_frames", &self.failed_frames)
            .finish_non_exhaustive()
    }
}

impl ConstraintRun {
    /// Starts a pipeline on `first_frame` at `t_s` tracking `patch`.
    ///
    /// # Errors
    /// When [`Pipeline::new`] rejects the inputs.
    pub fn new(
        constraint: Constraint,
        camera: Pinhole,
        first_frame: &GrayImage,
        t_s: f64,
        patch: Rect,
        params: &PipelineParams,
    ) -> Result<Self> {
        let params = PipelineParams {
            constraint,
            ..params.clone()
        };
        let start = Instant::now();
        let pipeline = Pipeline::new(camera, first_frame, t_s, patch, params)
            .with_context(|| format!("starting the {} pipeline", constraint_name(constraint)))?;
        Ok(Self {
            constraint,
            pipeline,
            busy: start.elapsed(),
            cpu: Some(Duration::ZERO),
            frames: 1,
            estimates: Vec::new(),
            failed_frames: 0,
            first_error: None,
            consecutive_failures: 0,
        })
    }

    fn note_error(&mut self, e: &ttcdist::Error) {
        if self.first_error.is_none() {
            self.first_error = Some(e.to_string());
        }
    }

    /// Pushes a gyro sample (rad/s, camera frame).
    pub fn push_gyro(&mut self, t_s: f64, gyro_rps: [f64; 3]) {
        let start = Instant::now();
        let r = self.pipeline.push_gyro(t_s, gyro_rps);
        self.busy += start.elapsed();
        if let Err(e) = r {
            self.note_error(&e);
        }
    }

    /// Pushes an accelerometer sample (specific force, m/s^2, camera frame).
    pub fn push_accel(&mut self, t_s: f64, accel_mps2: [f64; 3]) {
        let start = Instant::now();
        let r = self.pipeline.push_accel(t_s, accel_mps2);
        self.busy += start.elapsed();
        if let Err(e) = r {
            self.note_error(&e);
        }
    }

    /// Pushes a frame and records the estimate.
    pub fn push_frame(&mut self, t_s: f64, image: &GrayImage) {
        let start = Instant::now();
        let r = self.pipeline.push_frame(t_s, image);
        self.busy += start.elapsed();
        self.frames += 1;
        self.consecutive_failures = if r.is_ok() {
            0
        } else {
            self.consecutive_failures + 1
        };
        match r {
            Ok(est) => self.estimates.push(EstimatePoint {
                t_s: est.t_s,
                position: est.camera_position,
                fixed_from_camera_wxyz: est.fixed_from_camera_wxyz,
                depth: est.depth,
                mode: est.mode,
                track_usable: est.track.is_usable(),
                axis_z0: est.solutions.map(|s| s.map(|s| s.z0)),
                imu_bias: est.imu_bias,
            }),
            Err(e) => {
                self.failed_frames += 1;
                self.note_error(&e);
            }
        }
    }

    /// Frames per second of the pipeline alone.
    pub fn fps(&self) -> f64 {
        self.frames as f64 / self.busy.as_secs_f64().max(1e-12)
    }

    /// The estimated poses that have a position, as TUM poses (`frame_id` `fixed`).
    pub fn tum_poses(&self) -> Vec<Pose> {
        self.estimates
            .iter()
            .filter_map(|e| {
                let p = e.position?;
                let q = quat_from_wxyz(e.fixed_from_camera_wxyz)
                    .unwrap_or_else(|_| UnitQuaternion::identity());
                Some(Pose {
                    stamp_ns: (e.t_s * 1e9).round() as i64,
                    frame_id: "fixed".into(),
                    position: Vector3::from(p),
                    orientation: q,
                })
            })
            .collect()
    }
}

/// The ATE of an estimate against a reference trajectory.
#[derive(Debug, Clone, Serialize)]
pub struct AteReport {
    /// ATE (2.10) after rigid SE(3) alignment (cm).
    pub ate_cm: f64,
    /// ATE after a similarity Sim(3) alignment (cm): what remains once the scale error is
    /// removed.
    pub ate_sim3_cm: f64,
    /// Scale of the Sim(3) alignment (1 = metric scale right).
    pub sim3_scale: f64,
    /// Associated pose pairs.
    pub pairs: usize,
    /// Per pair: time (s) and the error after rigid alignment (m).
    #[serde(skip)]
    pub errors_m: Vec<(f64, f64)>,
    /// Per pair: the aligned estimate (reference frame, m).
    #[serde(skip)]
    pub aligned: Vec<Vector3<f64>>,
    /// Per pair: the reference position (m).
    #[serde(skip)]
    pub reference: Vec<Vector3<f64>>,
}

/// ATE (2.10) of estimated positions at `est_t_s` against reference positions at
/// `ref_t_s` ([`embodied_core::align::evaluate_ate`] within [`MAX_TIME_DIFF_S`]), in
/// centimetres for the tables.
///
/// # Errors
/// When fewer than 3 pairs associate, or the stamps are not increasing.
pub fn evaluate_ate(
    est_t_s: &[f64],
    est: &[Vector3<f64>],
    ref_t_s: &[f64],
    reference: &[Vector3<f64>],
) -> Result<AteReport> {
    let a = embodied_core::align::evaluate_ate(est_t_s, est, ref_t_s, reference, MAX_TIME_DIFF_S)?;
    Ok(AteReport {
        ate_cm: 100.0 * a.rigid.rmse,
        ate_sim3_cm: 100.0 * a.similarity.rmse,
        sim3_scale: a.similarity.alignment.scale,
        pairs: a.rigid.pairs,
        errors_m: a.errors,
        aligned: a.aligned,
        reference: a.reference,
    })
}
