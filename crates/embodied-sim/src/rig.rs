//! A sensor rig carried along a [`Trajectory`]: a camera and an IMU behind
//! [`hal::Robot`], for procedures that move no actuator (chapter 2's hand-held camera,
//! chapter 5's flapping flyer).
//!
//! The camera and the IMU share the trajectory's body frame (camera convention: x right,
//! y down, z forward). Frame `k` is stamped `k / fps`; with a rolling shutter of line time
//! `l`, row `v` is exposed at `k / fps + v l` (the stamp is the first row's, as hal says).

use std::sync::Arc;

use embodied_core::camera::Camera as CameraCalibration;
use embodied_core::check::non_negative;
use hal::msg::{FrameImage, ImageFrame, Pose};
use hal::traits::{Camera, Clock, Imu, Robot};

use crate::imu::{ImuParams, SimImu};
use crate::render::{RenderParams, Renderer, Shutter};
use crate::scene::Scene;
use crate::trajectory::Trajectory;
use crate::{Error, Result};

/// A shared trajectory.
pub type SharedTrajectory = Arc<dyn Trajectory + Send + Sync>;

/// The pixel type a simulated camera delivers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PixelFormat {
    /// `f32` grey levels in `[0, 1]`.
    #[default]
    Gray,
    /// 8-bit RGB.
    Rgb,
}

/// Camera settings of a simulated robot or rig.
#[derive(Debug, Clone, PartialEq)]
pub struct SimCameraParams {
    /// The camera id of its frames.
    pub camera_id: String,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Rolling-shutter line time (s per row); 0 for a global shutter.
    pub line_time_s: f64,
    /// Grey or RGB frames.
    pub format: PixelFormat,
    /// Renderer settings.
    pub render: RenderParams,
    /// Frames kept for a caller that does not poll (older ones are dropped unrendered).
    pub buffer_frames: usize,
}

impl Default for SimCameraParams {
    /// `cam0`, 30 fps, global shutter, grey, default renderer, a 4-frame buffer.
    fn default() -> Self {
        Self {
            camera_id: "cam0".into(),
            fps: 30.0,
            line_time_s: 0.0,
            format: PixelFormat::Gray,
            render: RenderParams::default(),
            buffer_frames: 4,
        }
    }
}

impl SimCameraParams {
    pub(crate) fn validate(&self) -> Result<i64> {
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(Error::invalid(
                "fps",
                format!("must be positive, got {}", self.fps),
            ));
        }
        non_negative("line_time_s", self.line_time_s)?;
        if self.buffer_frames == 0 {
            return Err(Error::invalid(
                "buffer_frames",
                "must keep at least one frame",
            ));
        }
        Ok((1e9 / self.fps).round().max(1.0) as i64)
    }
}

/// Renders one frame at `stamp_ns` with a pose per row.
pub(crate) fn render_frame(
    renderer: &Renderer,
    scene: &Scene,
    params: &SimCameraParams,
    stamp_ns: i64,
    pose_at: &dyn Fn(f64) -> nalgebra::Isometry3<f64>,
    seed: u64,
) -> Result<ImageFrame> {
    let t0 = stamp_ns as f64 * 1e-9;
    let line = params.line_time_s;
    let row_pose = |v: usize| pose_at(t0 + v as f64 * line);
    let shutter = Shutter::Rolling(&row_pose);
    let image = match params.format {
        PixelFormat::Gray => FrameImage::Gray(renderer.render(scene, shutter, None, seed)?),
        PixelFormat::Rgb => FrameImage::Rgb(renderer.render(scene, shutter, None, seed)?),
    };
    Ok(ImageFrame {
        stamp_ns,
        camera_id: params.camera_id.clone(),
        image,
    })
}

/// A camera and an IMU carried along a trajectory (see the module documentation).
pub struct TrajectoryRig {
    trajectory: SharedTrajectory,
    scene: Arc<Scene>,
    renderer: Renderer,
    camera_params: SimCameraParams,
    frame_period_ns: i64,
    next_frame_k: i64,
    imu: SimImu<SharedTrajectory>,
    now_ns: i64,
    seed: u64,
}

impl std::fmt::Debug for TrajectoryRig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TrajectoryRig")
            .field("now_ns", &self.now_ns)
            .field("camera_params", &self.camera_params)
            .finish_non_exhaustive()
    }
}

impl TrajectoryRig {
    /// A rig with the given camera, scene and IMU on `trajectory`; `seed` drives image
    /// noise and IMU noise. Time starts at 0 ns.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on bad camera, renderer or IMU settings.
    pub fn new(
        trajectory: SharedTrajectory,
        scene: Arc<Scene>,
        calibration: CameraCalibration,
        camera_params: SimCameraParams,
        imu_params: ImuParams,
        seed: u64,
    ) -> Result<Self> {
        let frame_period_ns = camera_params.validate()?;
        let renderer = Renderer::new(calibration, camera_params.render)?;
        let imu = SimImu::new(trajectory.clone(), imu_params, seed ^ 0x0000_1a2b_3c4d_5e6f)?;
        Ok(Self {
            trajectory,
            scene,
            renderer,
            camera_params,
            frame_period_ns,
            next_frame_k: 0,
            imu,
            now_ns: 0,
            seed,
        })
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The trajectory.
    pub fn trajectory(&self) -> &SharedTrajectory {
        &self.trajectory
    }

    /// The IMU (also reachable through [`Robot::imu`]).
    pub fn sim_imu(&mut self) -> &mut SimImu<SharedTrajectory> {
        &mut self.imu
    }
}

impl Clock for TrajectoryRig {
    fn now_ns(&self) -> i64 {
        self.now_ns
    }
}

impl Camera for TrajectoryRig {
    fn camera_id(&self) -> &str {
        &self.camera_params.camera_id
    }

    fn poll_frames(&mut self, out: &mut Vec<ImageFrame>) -> hal::Result<()> {
        let last_k = self.now_ns.div_euclid(self.frame_period_ns);
        let first_k = self
            .next_frame_k
            .max(last_k + 1 - self.camera_params.buffer_frames as i64);
        let traj = self.trajectory.clone();
        let pose_at = move |t: f64| traj.world_from_body(t);
        for k in first_k..=last_k {
            let stamp_ns = k * self.frame_period_ns;
            let seed = self
                .seed
                .wrapping_add(k as u64)
                .wrapping_mul(0x2545_f491_4f6c_dd1d);
            out.push(render_frame(
                &self.renderer,
                &self.scene,
                &self.camera_params,
                stamp_ns,
                &pose_at,
                seed,
            )?);
        }
        self.next_frame_k = self.next_frame_k.max(last_k + 1);
        Ok(())
    }

    fn calibration(&self) -> Option<CameraCalibration> {
        Some(*self.renderer.camera())
    }
}

impl Robot for TrajectoryRig {
    fn step(&mut self, dt_ns: i64) -> hal::Result<i64> {
        if dt_ns <= 0 {
            return Err(Error::invalid("dt_ns", format!("must be > 0, got {dt_ns}")).into());
        }
        self.now_ns = self.now_ns.saturating_add(dt_ns);
        self.imu.set_now_ns(self.now_ns);
        Ok(self.now_ns)
    }

    fn camera(&mut self) -> Option<&mut dyn Camera> {
        Some(self)
    }

    fn imu(&mut self) -> Option<&mut dyn Imu> {
        Some(&mut self.imu)
    }

    fn ground_truth(&self) -> Option<Pose> {
        let pose = self.trajectory.world_from_body(self.now_s());
        Some(Pose {
            stamp_ns: self.now_ns,
            frame_id: "world".into(),
            position: pose.translation.vector,
            orientation: pose.rotation,
        })
    }
}
