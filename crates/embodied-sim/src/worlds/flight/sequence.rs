//! A renderable sequence: scene, calibrated flight, fisheye camera with rolling shutter
//! and exposure, frames rendered one at a time from the seed.

use embodied_core::camera::Camera;
use embodied_core::image::RgbImage;
use nalgebra::{Isometry3, UnitQuaternion};

use crate::render::{RenderParams, Renderer, Shutter};
use crate::scene::Scene;
use crate::trajectory::Trajectory;
use crate::{Error, Result};

use super::*;

/// The time of exposure sample `k` of `samples` of row `v` relative to the row's
/// rolling-shutter time (s): `exposure ((k + phi_v) / samples - 1/2)`, `phi_v =
/// frac(v / golden ratio)` (1/2 for a single sample); see
/// [`BenchmarkConfig::exposure_samples`].
pub fn exposure_offset(exposure_s: f64, samples: usize, v: usize, k: usize) -> f64 {
    let phase = if samples <= 1 {
        0.5
    } else {
        (v as f64 * 0.618_033_988_749_894_9).fract()
    };
    exposure_s * ((k as f64 + phase) / samples.max(1) as f64 - 0.5)
}

/// One rendered frame with its ground truth.
#[derive(Debug, Clone)]
pub struct FlightFrame {
    /// Frame index from 0.
    pub index: usize,
    /// Start of the frame's readout (first row), `index / fps` (s).
    pub t_s: f64,
    /// The image.
    pub image: RgbImage,
    /// The camera's pose at the middle row (`world_from_camera`).
    pub world_from_camera: Isometry3<f64>,
    /// `R_0i`: rotation from this frame's camera frame to frame 0's (middle rows).
    pub orientation_0i: UnitQuaternion<f64>,
}

/// A renderable sequence: scene, calibrated flight, camera and renderer.
#[derive(Debug, Clone)]
pub struct FlightSequence {
    spec: SequenceSpec,
    config: BenchmarkConfig,
    seed: u64,
    scene: Scene,
    trajectory: FlightTrajectory,
    pub(super) renderer: Renderer,
    world_from_cam0: UnitQuaternion<f64>,
}

impl FlightSequence {
    /// Builds the scene, flight and renderer of `spec` (the textures are generated
    /// here, the costly part).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on bad settings (a size under 8 pixels, a rate or
    /// duration not positive, a readout longer than a frame, corrupted rows outside
    /// `[0, height]`).
    pub fn new(spec: &SequenceSpec, config: &BenchmarkConfig, seed: u64) -> Result<Self> {
        config.validate()?;
        // The mocap room is one room for all ten of its sequences.
        let scene_seed = match spec.scene {
            SceneKind::MocapRoom => seed,
            _ => seed ^ name_hash(spec.name),
        };
        let scene = build_scene(spec.scene, scene_seed, config.texel_scale)?;
        let trajectory = flight_trajectory(spec, seed)?;
        let renderer = Renderer::new(
            config.camera()?,
            RenderParams {
                supersample: config.supersample,
                noise_sigma: config.noise_sigma,
                corrupted_row_probability: config.corrupted_rows_per_frame / config.height as f64,
            },
        )?;
        let mut s = Self {
            spec: *spec,
            config: *config,
            seed,
            scene,
            trajectory,
            renderer,
            world_from_cam0: UnitQuaternion::identity(),
        };
        s.world_from_cam0 = s.world_from_camera(0).rotation;
        Ok(s)
    }

    /// The same sequence flown without translation ([`FlightTrajectory::rotation_only`]).
    pub fn rotation_only(mut self) -> Self {
        self.trajectory = self.trajectory.rotation_only();
        self.world_from_cam0 = self.world_from_camera(0).rotation;
        self
    }

    /// The sequence's description.
    pub fn spec(&self) -> &SequenceSpec {
        &self.spec
    }

    /// The rendering settings.
    pub fn config(&self) -> &BenchmarkConfig {
        &self.config
    }

    /// The camera (full-resolution intrinsics).
    pub fn camera(&self) -> &Camera {
        self.renderer.camera()
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The flight.
    pub fn trajectory(&self) -> &FlightTrajectory {
        &self.trajectory
    }

    /// Frames in the sequence.
    pub fn num_frames(&self) -> usize {
        self.config.num_frames()
    }

    /// Frame rate (Hz).
    pub fn fps(&self) -> f64 {
        self.config.fps
    }

    /// Start of frame `index`'s readout (s).
    pub fn frame_time_s(&self, index: usize) -> f64 {
        index as f64 / self.config.fps
    }

    /// The time at which frame `index`'s middle row is exposed (its ground-truth time).
    pub fn middle_row_time_s(&self, index: usize) -> f64 {
        self.frame_time_s(index)
            + 0.5 * (self.config.height as f64 - 1.0) * self.config.line_time_s()
    }

    /// The camera's pose at frame `index`'s middle row.
    pub fn world_from_camera(&self, index: usize) -> Isometry3<f64> {
        self.trajectory
            .world_from_body(self.middle_row_time_s(index))
    }

    /// Ground truth `R_0i` of frame `index` (see [`FlightFrame::orientation_0i`]).
    pub fn orientation_0i(&self, index: usize) -> UnitQuaternion<f64> {
        self.world_from_cam0.inverse() * self.world_from_camera(index).rotation
    }

    /// The frame-based angular-velocity RMS of the ground truth over this sequence's
    /// frames (deg/s), as [`frame_angular_velocity_rms_dps`].
    pub fn true_angular_velocity_rms_dps(&self) -> f64 {
        frame_angular_velocity_rms_dps(
            &self.trajectory,
            self.config.fps,
            self.config.duration_s,
            self.middle_row_time_s(0),
        )
    }

    /// The speed RMS over this sequence (m/s).
    pub fn speed_rms_mps(&self) -> f64 {
        speed_rms_mps(&self.trajectory, self.config.fps, self.config.duration_s)
    }

    /// Renders frame `index` (a pure function of the index and the seed).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for an index past the end.
    pub fn render(&self, index: usize) -> Result<FlightFrame> {
        if index >= self.num_frames() {
            return Err(Error::invalid(
                "index",
                format!("frame {index} is past the last ({})", self.num_frames()),
            ));
        }
        let t0 = self.frame_time_s(index);
        let lt = self.config.line_time_s();
        let traj = &self.trajectory;
        let pose_at_row = |v: usize| traj.world_from_body(t0 + v as f64 * lt);
        let frame_seed = mix(mix(self.seed ^ name_hash(self.spec.name)) ^ index as u64);
        let (exposure, samples) = (self.config.exposure_s, self.config.exposure_samples);
        let image = if exposure > 0.0 {
            let pose_at = |v: usize, k: usize| {
                traj.world_from_body(t0 + v as f64 * lt + exposure_offset(exposure, samples, v, k))
            };
            let shutter = Shutter::Exposure {
                pose_at: &pose_at,
                samples,
            };
            self.renderer
                .render(&self.scene, shutter, None, frame_seed)?
        } else {
            let shutter = Shutter::Rolling(&pose_at_row);
            self.renderer
                .render(&self.scene, shutter, None, frame_seed)?
        };
        Ok(FlightFrame {
            index,
            t_s: t0,
            image,
            world_from_camera: self.world_from_camera(index),
            orientation_0i: self.orientation_0i(index),
        })
    }

    /// The frames in order, rendered one at a time.
    pub fn frames(&self) -> impl Iterator<Item = Result<FlightFrame>> + '_ {
        (0..self.num_frames()).map(|i| self.render(i))
    }
}
