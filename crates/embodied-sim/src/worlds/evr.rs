//! Chapter 3's touching and clearing worlds: a flat-coloured target (a thin box) or an
//! opening between two coloured panels, in front of a textured wall over a textured
//! floor, and [`EvrRobot`]: the [`OmniBase`] in acceleration mode (leaky integrator,
//! unknown gain `b`) with a camera on its pan-tilt mount, behind [`hal::Robot`].
//!
//! Geometry (world z up): the base starts at the origin, body x forward (world x), y
//! left. The camera's pan axis is the body's vertical centre line; its optical centre
//! lies `turning_radius_m` from the axis along the viewing direction (the dissertation's
//! pan-tilt mount: the 25.4 cm wide body shows an *observable* width of 19.1 cm for a
//! 3.15 cm radius), 20 cm above the floor. A touching target stands with its face
//! `distance_m` from the optical centre, across the viewing direction, centred at the
//! camera's height.
//!
//! The camera is a 1536x864 pinhole with a 120 degree horizontal field of view at 30 fps
//! delivering RGB frames. To keep a 135-run sweep affordable it reads out a region of
//! interest: `roi_rows` rows centred on the principal row (like a sensor's ROI readout;
//! 0 = the full frame). The frame's width and the calibration are the full camera's, so
//! column coordinates are unchanged; vision that measures horizontal extents (as the
//! colour-threshold widths of 3.4.2 do) works unchanged on a strip or a full frame. Each
//! pixel averages `subpixels` rays across its width (anti-aliased vertical edges), plus
//! seeded Gaussian noise, quantized to 8 bits.

use std::sync::Arc;

use embodied_core::camera::Camera as Calibration;
use embodied_core::image::RgbImage;
use embodied_core::texture::natural_texture;
use hal::msg::{Control, FrameImage, ImageFrame, Pose, TactileFrame};
use hal::traits::{Actuator, Camera, Clock, Robot, TactileSensor};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::rig::SimCameraParams;
use crate::robot::{CommandMode, OmniBase, OmniBaseParams, PanTilt, TouchEvent};
use crate::scene::{Plane, Scene};
use crate::{Error, Result};

/// Colour of touch targets (linear RGB).
pub const TARGET_RGB: [f32; 3] = [0.85, 0.12, 0.1];
/// Colour of the opening's sides (linear RGB).
pub const PANEL_RGB: [f32; 3] = [0.1, 0.25, 0.85];

/// Which way the camera looks (the pan angle).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Look {
    /// Along body +x (pan 0).
    Forward,
    /// Along body +y (pan +90 degrees).
    Left,
    /// Along body -y (pan -90 degrees).
    Right,
}

impl Look {
    /// Pan angle (rad).
    pub fn pan_rad(self) -> f64 {
        match self {
            Self::Forward => 0.0,
            Self::Left => std::f64::consts::FRAC_PI_2,
            Self::Right => -std::f64::consts::FRAC_PI_2,
        }
    }

    /// Unit viewing direction in the body frame (x, y).
    pub fn direction(self) -> [f64; 2] {
        match self {
            Self::Forward => [1.0, 0.0],
            Self::Left => [0.0, 1.0],
            Self::Right => [0.0, -1.0],
        }
    }

    /// The actuators moving the base along the camera's optical axis (+z, toward the
    /// scene) and along its x axis (right): `(name, sign)` each.
    pub fn axes(self) -> [(&'static str, f64); 2] {
        match self {
            Self::Forward => [("ax", 1.0), ("ay", -1.0)],
            Self::Left => [("ay", 1.0), ("ax", 1.0)],
            Self::Right => [("ay", -1.0), ("ax", -1.0)],
        }
    }
}

/// Settings of an [`EvrRobot`] and its world.
#[derive(Debug, Clone, PartialEq)]
pub struct EvrParams {
    /// The unknown input gain `b` (m/s^2 per embodied unit).
    pub gain_b: f64,
    /// Leaky-integrator time constant of the acceleration emulation (s).
    pub leak_time_constant_s: f64,
    /// Half the body's length, width, height (m): 32 x 25.4 x 20 cm.
    pub half_extents_m: Vector3<f64>,
    /// Distance of the optical centre from the pan axis (m).
    pub turning_radius_m: f64,
    /// Camera height above the floor (m).
    pub camera_height_m: f64,
    /// Image size (px).
    pub image_size: (usize, usize),
    /// Horizontal field of view (rad).
    pub hfov_rad: f64,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Rows read out around the principal row (0 = full frame).
    pub roi_rows: usize,
    /// Rays per pixel across its width.
    pub subpixels: usize,
    /// Image noise (grey levels, `[0, 1]` scale).
    pub noise_sigma: f32,
    /// Start position offset of the base (m, world x, y).
    pub start_xy_m: [f64; 2],
    /// Which way the camera looks.
    pub look: Look,
}

impl Default for EvrParams {
    /// The dissertation's platform (3.4.1): `b = 1`, 10 s leak, 25.4 cm wide body,
    /// 3.15 cm turning radius, 1536x864, 120 degrees, 30 fps. Ours (rendering choices the
    /// dissertation does not make): a 4-row ROI, 8 rays per pixel, noise 0.01, looking
    /// left.
    fn default() -> Self {
        Self {
            gain_b: 1.0,
            leak_time_constant_s: 10.0,
            half_extents_m: Vector3::new(0.16, 0.127, 0.1),
            turning_radius_m: 0.0315,
            camera_height_m: 0.2,
            image_size: (1536, 864),
            hfov_rad: 120f64.to_radians(),
            fps: 30.0,
            roi_rows: 4,
            subpixels: 8,
            noise_sigma: 0.01,
            start_xy_m: [0.0, 0.0],
            look: Look::Left,
        }
    }
}

impl EvrParams {
    /// The camera calibration (full frame).
    ///
    /// # Errors
    /// On an invalid size or field of view.
    pub fn calibration(&self) -> Result<Calibration> {
        Ok(Calibration::pinhole_with_hfov(
            self.image_size.0,
            self.image_size.1,
            self.hfov_rad,
        )?)
    }

    /// The observable extent from the optical centre to the body's side in the viewing
    /// direction (m): half the width (or length) minus the turning radius.
    pub fn camera_to_body_m(&self, look: Look) -> f64 {
        match look {
            Look::Forward => self.half_extents_m.x - self.turning_radius_m,
            Look::Left | Look::Right => self.half_extents_m.y - self.turning_radius_m,
        }
    }

    /// The optical centre's position in the world at the start (m).
    pub fn camera_start_world(&self) -> Vector3<f64> {
        let d = self.look.direction();
        Vector3::new(
            self.start_xy_m[0] + self.turning_radius_m * d[0],
            self.start_xy_m[1] + self.turning_radius_m * d[1],
            self.camera_height_m,
        )
    }
}

fn textured(pose: Isometry3<f64>, width_m: f64, height_m: f64, seed: u64) -> Result<Plane> {
    let texel = 0.01;
    let w = (width_m / texel).round().max(2.0) as usize;
    let h = (height_m / texel).round().max(2.0) as usize;
    let img = natural_texture(w, h, seed)?;
    // Darken toward mid-grey so the texture stays grey (chroma 0) but visible.
    Plane::textured_gray(pose, img, texel)
}

/// A pose whose z axis (plane normal) is `normal` (world), x along `x_axis`.
fn plane_pose(centre: Vector3<f64>, x_axis: Vector3<f64>, normal: Vector3<f64>) -> Isometry3<f64> {
    let y = normal.cross(&x_axis);
    let r = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[
        x_axis, y, normal,
    ]));
    Isometry3::from_parts(
        Translation3::from(centre),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// Adds the textured floor and a textured wall `wall_m` beyond `along` (world unit
/// direction in the floor plane) from `origin`.
fn add_room(
    scene: &mut Scene,
    origin: Vector3<f64>,
    along: Vector3<f64>,
    wall_m: f64,
    seed: u64,
) -> Result<()> {
    let side = Vector3::new(-along.y, along.x, 0.0);
    let wall_centre = Vector3::new(origin.x, origin.y, 1.0) + along * wall_m;
    scene.add_plane(textured(
        plane_pose(wall_centre, side, -along),
        8.0,
        2.0,
        seed,
    )?);
    let floor_centre = Vector3::new(origin.x, origin.y, 0.0) + along * (0.5 * wall_m);
    scene.add_plane(textured(
        plane_pose(floor_centre, side, Vector3::z()),
        8.0,
        wall_m + 2.0,
        seed ^ 0x5eed,
    )?);
    scene.set_background([0.5, 0.5, 0.5])?;
    Ok(())
}

/// A touching scene: a `target_width_m` wide, 40 cm tall, 2 cm thick target box whose
/// face is `distance_m` from the camera's optical centre along the viewing direction of
/// `params` (centred on the optical axis plus `lateral_m` to the camera's right),
/// a wall 1.5 m behind it and the floor. The target is solid `"target"`.
///
/// # Errors
/// On non-positive sizes.
pub fn touch_scene(
    params: &EvrParams,
    target_width_m: f64,
    distance_m: f64,
    lateral_m: f64,
    seed: u64,
) -> Result<Scene> {
    if !(target_width_m > 0.0 && distance_m > 0.0) {
        return Err(Error::invalid(
            "target_width_m/distance_m",
            "must be positive",
        ));
    }
    let mut scene = Scene::new();
    let d = params.look.direction();
    let along = Vector3::new(d[0], d[1], 0.0);
    // Camera x (right) in the world: along x (-z) = ... for a level camera, right =
    // along x up.
    let right = along.cross(&Vector3::z());
    let cam = params.camera_start_world();
    let centre = cam + along * (distance_m + 0.01) + right * lateral_m;
    let yaw = right.y.atan2(right.x);
    let pose = Isometry3::from_parts(
        Translation3::new(centre.x, centre.y, 0.2),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    );
    scene.add_box(
        "target",
        pose,
        Vector3::new(0.5 * target_width_m, 0.01, 0.2),
        TARGET_RGB,
    )?;
    add_room(&mut scene, cam, along, distance_m + 1.5, seed)?;
    Ok(scene)
}

/// A clearing scene: two 50 cm wide, 40 cm tall, 2 cm thick panels (`"left"`,
/// `"right"`) leaving an `opening_m` gap whose near face is `distance_m` ahead of the
/// optical centre, the gap's centre `lateral_m` to the camera's right, a wall 3 m behind.
///
/// # Errors
/// On non-positive sizes.
pub fn opening_scene(
    params: &EvrParams,
    opening_m: f64,
    distance_m: f64,
    lateral_m: f64,
    seed: u64,
) -> Result<Scene> {
    if !(opening_m > 0.0 && distance_m > 0.0) {
        return Err(Error::invalid("opening_m/distance_m", "must be positive"));
    }
    let mut scene = Scene::new();
    let d = params.look.direction();
    let along = Vector3::new(d[0], d[1], 0.0);
    let right = along.cross(&Vector3::z());
    let cam = params.camera_start_world();
    let yaw = right.y.atan2(right.x);
    let panel_w = 0.5;
    for (name, s) in [("left", -1.0), ("right", 1.0)] {
        let c = cam
            + along * (distance_m + 0.01)
            + right * (lateral_m + s * (0.5 * opening_m + 0.5 * panel_w));
        scene.add_box(
            name,
            Isometry3::from_parts(
                Translation3::new(c.x, c.y, 0.2),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
            ),
            Vector3::new(0.5 * panel_w, 0.01, 0.2),
            PANEL_RGB,
        )?;
    }
    add_room(&mut scene, cam, along, distance_m + 3.0, seed)?;
    Ok(scene)
}

/// The base with its ROI camera, behind [`hal::Robot`] (see the module documentation).
pub struct EvrRobot {
    base: OmniBase,
    params: EvrParams,
    scene: Arc<Scene>,
    calibration: Calibration,
    frame_period_ns: i64,
    next_frame_k: i64,
    pending: Vec<(i64, Isometry3<f64>)>,
    substep_ns: i64,
    seed: u64,
    touches: Vec<TouchEvent>,
}

impl std::fmt::Debug for EvrRobot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EvrRobot")
            .field("base", &self.base)
            .field("params", &self.params)
            .finish_non_exhaustive()
    }
}

impl EvrRobot {
    /// A robot in `scene`; `seed` drives the image noise.
    ///
    /// # Errors
    /// On invalid settings.
    pub fn new(scene: Arc<Scene>, params: EvrParams, seed: u64) -> Result<Self> {
        if params.subpixels == 0 || params.subpixels > 64 {
            return Err(Error::invalid("subpixels", "must be in 1..=64"));
        }
        if !(params.noise_sigma.is_finite() && params.noise_sigma >= 0.0) {
            return Err(Error::invalid("noise_sigma", "must be >= 0"));
        }
        if !(params.fps.is_finite() && params.fps > 0.0) {
            return Err(Error::invalid("fps", "must be positive"));
        }
        let calibration = params.calibration()?;
        let d = params.look.direction();
        let pan_tilt = PanTilt {
            offset_m: Vector3::new(
                params.turning_radius_m * d[0],
                params.turning_radius_m * d[1],
                params.camera_height_m - params.half_extents_m.z,
            ),
            pan_rad: params.look.pan_rad(),
            tilt_rad: 0.0,
        };
        // The base's own camera is not used (this robot renders its ROI itself): give it
        // a tiny one at a low rate.
        let tiny = Calibration::pinhole_with_hfov(8, 8, 1.0)?;
        let base_params = OmniBaseParams {
            start_xy_m: params.start_xy_m,
            start_yaw_rad: 0.0,
            half_extents_m: params.half_extents_m,
            gain_b: params.gain_b,
            mode: CommandMode::Acceleration,
            leak_time_constant_s: params.leak_time_constant_s,
            pan_tilt,
            camera: SimCameraParams {
                fps: 1.0,
                buffer_frames: 1,
                render: crate::render::RenderParams {
                    supersample: 1,
                    ..Default::default()
                },
                ..Default::default()
            },
            substep_ns: 1_000_000,
        };
        let base = OmniBase::new(scene.clone(), tiny, base_params, seed)?;
        Ok(Self {
            base,
            frame_period_ns: (1e9 / params.fps).round() as i64,
            params,
            scene,
            calibration,
            next_frame_k: 0,
            pending: Vec::new(),
            substep_ns: 1_000_000,
            seed,
            touches: Vec::new(),
        })
    }

    /// The settings.
    pub fn params(&self) -> &EvrParams {
        &self.params
    }

    /// The base (ground truth: pose, touches).
    pub fn base(&self) -> &OmniBase {
        &self.base
    }

    /// Every touch event so far (ground truth for evaluation), oldest first.
    pub fn touch_events(&mut self) -> &[TouchEvent] {
        self.base.poll_touches(&mut self.touches);
        &self.touches
    }

    /// Renders the ROI strip (or the full frame) at `world_from_camera`.
    fn render(&self, world_from_camera: &Isometry3<f64>, seed: u64) -> Result<RgbImage> {
        let (w, h) = (self.calibration.width(), self.calibration.height());
        let rows = if self.params.roi_rows == 0 {
            h
        } else {
            self.params.roi_rows.min(h)
        };
        let v0 = (h - rows) / 2;
        let n = self.params.subpixels;
        let origin = world_from_camera.translation.vector;
        let rot = world_from_camera.rotation;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0f32, self.params.noise_sigma.max(1e-12))
            .map_err(|e| Error::invalid("noise_sigma", e.to_string()))?;
        let mut px = Vec::with_capacity(w * rows);
        for v in v0..v0 + rows {
            for u in 0..w {
                let mut acc = [0.0f32; 3];
                for i in 0..n {
                    let du = (i as f64 + 0.5) / n as f64 - 0.5;
                    let ray = self
                        .calibration
                        .unproject(&nalgebra::Vector2::new(u as f64 + du, v as f64))?;
                    let c = self.scene.radiance(&origin, &(rot * ray.normalize()));
                    for k in 0..3 {
                        acc[k] += c[k];
                    }
                }
                let inv = 1.0 / n as f32;
                px.push(acc.map(|a| {
                    let z = if self.params.noise_sigma > 0.0 {
                        noise.sample(&mut rng)
                    } else {
                        0.0
                    };
                    ((a * inv + z).clamp(0.0, 1.0) * 255.0).round() as u8
                }));
            }
        }
        Ok(RgbImage::from_vec(w, rows, px)?)
    }
}

impl Clock for EvrRobot {
    fn now_ns(&self) -> i64 {
        self.base.now_ns()
    }
}

impl Actuator for EvrRobot {
    fn actuator_names(&self) -> &[String] {
        self.base.actuator_names()
    }

    fn command(&mut self, control: &Control) -> hal::Result<()> {
        self.base.command(control)
    }

    fn stop(&mut self) -> hal::Result<()> {
        self.base.stop()
    }
}

impl Camera for EvrRobot {
    fn camera_id(&self) -> &str {
        "cam0"
    }

    fn poll_frames(&mut self, out: &mut Vec<ImageFrame>) -> hal::Result<()> {
        for (stamp_ns, pose) in std::mem::take(&mut self.pending) {
            let seed = self
                .seed
                .wrapping_add(stamp_ns as u64)
                .wrapping_mul(0x2545_f491_4f6c_dd1d);
            out.push(ImageFrame {
                stamp_ns,
                camera_id: "cam0".into(),
                image: FrameImage::Rgb(self.render(&pose, seed)?),
            });
        }
        Ok(())
    }

    fn calibration(&self) -> Option<Calibration> {
        Some(self.calibration)
    }
}

impl TactileSensor for EvrRobot {
    fn poll_tactile(&mut self, out: &mut Vec<TactileFrame>) -> hal::Result<()> {
        self.base.poll_tactile(out)
    }
}

impl Robot for EvrRobot {
    fn step(&mut self, dt_ns: i64) -> hal::Result<i64> {
        if dt_ns <= 0 {
            return Err(Error::invalid("dt_ns", format!("must be > 0, got {dt_ns}")).into());
        }
        let end = self.base.now_ns() + dt_ns;
        while self.base.now_ns() < end {
            let h = (end - self.base.now_ns()).min(self.substep_ns);
            self.base.step(h)?;
            let now = self.base.now_ns();
            while self.next_frame_k * self.frame_period_ns <= now {
                let stamp = self.next_frame_k * self.frame_period_ns;
                self.pending.push((stamp, self.base.world_from_camera()));
                self.next_frame_k += 1;
                if self.pending.len() > 8 {
                    self.pending.remove(0);
                }
            }
        }
        Ok(self.base.now_ns())
    }

    fn camera(&mut self) -> Option<&mut dyn Camera> {
        Some(self)
    }

    fn actuator(&mut self) -> Option<&mut dyn Actuator> {
        Some(self)
    }

    fn tactile(&mut self) -> Option<&mut dyn TactileSensor> {
        Some(self)
    }

    fn ground_truth(&self) -> Option<Pose> {
        self.base.ground_truth()
    }
}
