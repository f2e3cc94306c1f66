//! Chapter 2's ten hand-held sequences (Table 2.1), synthesized: a D435i-like grey camera
//! (848x480 at 90 fps) and IMU (gyro 400 Hz, accelerometer 250 Hz, BMI055 noise) carried
//! along a [`hand_held_fixating`] trajectory in front of one fixated, textured planar
//! patch standing before a textured wall above a textured floor.
//!
//! Each [`SequenceSpec`] gives a name, a duration and a path length (the dissertation's
//! Table 2.1 figures by default, [`table_2_1`]); [`TtcSequence::new`] draws the motion
//! (seeded), then rescales its position amplitudes so that the path length matches the
//! spec (path length is linear in the amplitude scale because the generator's random
//! draws do not depend on the amplitudes).
//!
//! Memory stays bounded: [`TtcSequence::events`] yields time-ordered gyro, accelerometer
//! and frame events without images; a frame is rendered on demand by
//! [`TtcSequence::render_frame_into`] (deterministic in the sequence seed and frame
//! index, so callers may render frames in parallel).
//!
//! Rendering: a pinhole ray caster with `n x n` supersampling per pixel, additive
//! Gaussian noise, and 8-bit quantization. [`RenderRegion::Patch`] renders only the
//! bounding box of the fixated plane's projection plus a margin and fills the rest of
//! the frame with the background grey: a patch tracker sees the same pixels as with a
//! full frame as long as it stays on the patch, at a fraction of the cost.

use std::f64::consts::TAU;

use embodied_core::camera::{Camera, Pinhole};
use embodied_core::check::{positive as check_positive, require};
use embodied_core::image::GrayImage;
use embodied_core::texture::natural_texture;
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::imu::{ImuParams, SimImu};
use crate::imu_errors::{ImuErrors, TurnOnBias};
use crate::scene::{Plane, Scene, camera_looking_at};
use crate::trajectory::{
    HandHeldParams, SinusoidTrajectory, StartAtRest, Trajectory, hand_held_fixating,
};
use crate::{Error, Result};

mod events;

pub use events::{Event, EventStream};

/// Duration (s) and path length (m) of the ten sequences of Table 2.1.
pub const TABLE_2_1_DURATION_LENGTH: [(f64, f64); 10] = [
    (15.06, 15.73),
    (26.15, 29.65),
    (32.28, 22.21),
    (36.23, 34.75),
    (16.41, 15.63),
    (16.27, 15.78),
    (8.02, 7.30),
    (32.15, 26.75),
    (26.73, 21.39),
    (40.08, 35.37),
];

/// What one sequence should look like.
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceSpec {
    /// Name (`seq1` ... `seq10`).
    pub name: String,
    /// Duration (s).
    pub duration_s: f64,
    /// Path length of the camera (m).
    pub length_m: f64,
    /// Camera-to-patch distance at rest (m).
    pub distance_m: f64,
    /// Width and height of the square fixated patch (m).
    pub patch_width_m: f64,
    /// Seed of the motion, textures, slant, image noise and IMU noise.
    pub seed: u64,
}

/// The ten sequences of Table 2.1 (durations and path lengths as the dissertation gives
/// them; distances 1.2-1.8 m and patch sizes 0.5-0.6 m drawn from `seed`).
pub fn table_2_1(seed: u64) -> Vec<SequenceSpec> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7ab1_e210);
    TABLE_2_1_DURATION_LENGTH
        .iter()
        .enumerate()
        .map(|(i, &(duration_s, length_m))| SequenceSpec {
            name: format!("seq{}", i + 1),
            duration_s,
            length_m,
            distance_m: rng.random_range(1.2..1.8),
            patch_width_m: rng.random_range(0.5..0.6),
            seed: seed.wrapping_add(1000 * (i as u64 + 1)),
        })
        .collect()
}

/// Which pixels of a frame are ray cast.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RenderRegion {
    /// Every pixel.
    Full,
    /// The bounding box of the fixated plane's projection grown by `margin_px`; the rest
    /// is the background grey.
    Patch {
        /// Margin around the plane's bounding box (pixels).
        margin_px: usize,
    },
}

/// Camera, IMU and renderer settings shared by the sequences.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SequenceConfig {
    /// Image width (pixels).
    pub width: usize,
    /// Image height (pixels).
    pub height: usize,
    /// Focal length (pixels, fx = fy); the principal point is the image centre.
    pub focal_px: f64,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Rays per pixel along each axis.
    pub supersample: usize,
    /// Standard deviation of the additive pixel noise (grey levels in `[0, 1]`).
    pub noise_sigma: f32,
    /// Round grey levels to 8 bits (what the sensor delivers).
    pub quantize_8bit: bool,
    /// Which pixels are rendered.
    pub region: RenderRegion,
    /// IMU rates and noise (the body frame is the camera frame).
    pub imu: ImuParams,
    /// Frequency range of the hand-held motion (Hz).
    pub freq_range_hz: (f64, f64),
    /// Largest tilt of the patch away from facing the camera's rest position (rad), per
    /// axis; the patch is not exactly fronto-parallel, as a real one is not.
    pub max_slant_rad: f64,
    /// The camera holds still for this long at the start (s), then starts smoothly over
    /// 0.5 s ([`StartAtRest`]); 0 (default): it moves from the first sample, as the
    /// dissertation's sequences do.
    pub start_at_rest_s: f64,
}

impl Default for SequenceConfig {
    /// The dissertation's sensor (chapter 2's D435i): the left grey imager at 848x480,
    /// 90 fps (fx = fy = 427 px, about 90 degrees horizontal field of view), 8-bit; gyro
    /// 400 Hz and accelerometer 250 Hz with its BMI055's datasheet noise. Ours: 2x2
    /// supersampling, noise 2/255, the patch region with a 24 px margin, an accelerometer
    /// bias, motion at 0.3-1.1 Hz and a patch slant up to 0.15 rad (chosen so the
    /// sequences match Table 2.1's durations and path lengths and excite the filter).
    fn default() -> Self {
        let mut imu = ImuParams::default();
        imu.noise.accel_bias_initial_mps2 = Vector3::new(0.05, -0.04, 0.03);
        imu.noise.gyro_bias_initial_rps = Vector3::new(0.002, -0.001, 0.0015);
        Self {
            width: 848,
            height: 480,
            focal_px: 427.0,
            fps: 90.0,
            supersample: 2,
            noise_sigma: 2.0 / 255.0,
            quantize_8bit: true,
            region: RenderRegion::Patch { margin_px: 24 },
            imu,
            freq_range_hz: (0.3, 1.1),
            max_slant_rad: 0.15,
            start_at_rest_s: 0.0,
        }
    }
}

/// Which IMU the ten sequences carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ImuVariant {
    /// Chapter 2's simulation so far ([`SequenceConfig::default`]): BMI055 noise, bias
    /// walk and small fixed initial biases (0.15 deg/s, 0.05 m/s^2), no scale factor,
    /// misalignment, lever arm or time offset.
    #[default]
    Ideal,
    /// A consumer IMU as it comes out of the box: BMI055 turn-on biases
    /// ([`TurnOnBias::bmi055`]: up to 1 deg/s and 70 mg per axis, drawn per sequence)
    /// and [`ImuErrors::consumer`] (scale factor, misalignment, a 2 cm lever arm).
    Consumer,
    /// As `Consumer` with the smaller biases of an ADIS16448-class IMU
    /// ([`TurnOnBias::adis16448`]).
    Tactical,
}

impl SequenceConfig {
    /// The default sequence settings with the IMU of `variant`.
    pub fn with_imu(variant: ImuVariant) -> Self {
        let mut c = Self::default();
        match variant {
            ImuVariant::Ideal => {}
            ImuVariant::Consumer | ImuVariant::Tactical => {
                c.imu.turn_on = Some(if variant == ImuVariant::Consumer {
                    TurnOnBias::bmi055()
                } else {
                    TurnOnBias::adis16448()
                });
                c.imu.errors = ImuErrors::consumer();
            }
        }
        c
    }
}

/// Ground-truth summary of a sequence's motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionStats {
    /// Path length of the camera centre (m).
    pub length_m: f64,
    /// Root-mean-square of the acceleration's norm (m/s^2, gravity excluded).
    pub rms_acceleration_mps2: f64,
    /// Fraction of the time the acceleration's norm exceeds 2 m/s^2.
    pub fraction_above_2mps2: f64,
    /// Nearest camera-to-patch-centre distance (m).
    pub min_distance_m: f64,
    /// Largest angle between the optical axis and the patch centre (rad).
    pub max_off_axis_rad: f64,
}

/// The motion of a sequence alone (no scene): what [`TtcSequence::new`] builds first.
#[derive(Debug, Clone)]
pub struct SequenceMotion {
    /// The camera's trajectory.
    pub trajectory: SinusoidTrajectory,
    /// Centre of the fixated patch (world, m).
    pub target_m: Vector3<f64>,
    /// Direction from the camera's rest position to the patch (world, not unit).
    pub view_direction: Vector3<f64>,
}

impl SequenceMotion {
    /// The motion of `spec`: a [`hand_held_fixating`] trajectory at the spec's distance,
    /// its position amplitudes scaled so that the path length is the spec's.
    ///
    /// # Errors
    /// As [`TtcSequence::new`].
    pub fn new(spec: &SequenceSpec, config: &SequenceConfig) -> Result<Self> {
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        // The patch: 1.2 m high, ahead of the origin in a random horizontal direction.
        let heading = rng.random_range(0.0..TAU);
        let view = Vector3::new(heading.cos(), heading.sin(), rng.random_range(-0.15..0.15));
        let target = Vector3::new(0.0, 0.0, 1.2);
        let mut params = HandHeldParams {
            target_m: target,
            view_direction: view,
            distance_m: spec.distance_m,
            lateral_amplitude_m: 0.2,
            axial_amplitude_m: 0.15,
            roll_amplitude_rad: 0.1,
            freq_range_hz: config.freq_range_hz,
            terms_per_axis: 2,
        };
        let motion_seed = rng.random::<u64>();
        let unit = hand_held_fixating(&params, motion_seed)?;
        let scale = spec.length_m / path_length(&unit, spec.duration_s).max(1e-9);
        params.lateral_amplitude_m *= scale;
        params.axial_amplitude_m *= scale;
        if 2.0 * params.axial_amplitude_m > spec.distance_m - 0.4 {
            return Err(Error::invalid(
                "length_m",
                format!(
                    "{} m in {} s needs axial swings of up to {:.2} m at {} m from the patch; \
                         give a larger distance_m, a longer duration or a shorter length",
                    spec.length_m,
                    spec.duration_s,
                    2.0 * params.axial_amplitude_m,
                    spec.distance_m
                ),
            ));
        }
        let trajectory = hand_held_fixating(&params, motion_seed)?;
        Ok(Self {
            trajectory,
            target_m: target,
            view_direction: view,
        })
    }

    /// Ground-truth statistics of the motion over `[0, duration_s]` (at 1 kHz).
    pub fn stats(&self, duration_s: f64) -> MotionStats {
        stats_of(&self.trajectory, &self.target_m, duration_s)
    }
}

/// Ground-truth statistics of `trajectory` fixating `target_m` over `[0, duration_s]`.
fn stats_of<T: Trajectory>(
    trajectory: &T,
    target_m: &Vector3<f64>,
    duration_s: f64,
) -> MotionStats {
    {
        let d = duration_s;
        let n = (d * 1000.0).ceil().max(1.0) as usize;
        let dt = d / n as f64;
        let (mut sq, mut above) = (0.0, 0usize);
        let (mut min_dist, mut max_angle) = (f64::INFINITY, 0.0f64);
        for i in 0..n {
            let t = (i as f64 + 0.5) * dt;
            let a = trajectory.acceleration_mps2(t).norm();
            sq += a * a;
            above += usize::from(a > 2.0);
            let pose = trajectory.world_from_body(t);
            let pc = pose.inverse_transform_point(&Point3::from(*target_m));
            min_dist = min_dist.min(pc.coords.norm());
            max_angle = max_angle.max(pc.coords.angle(&Vector3::z()));
        }
        MotionStats {
            length_m: path_length(trajectory, d),
            rms_acceleration_mps2: (sq / n as f64).sqrt(),
            fraction_above_2mps2: above as f64 / n as f64,
            min_distance_m: min_dist,
            max_off_axis_rad: max_angle,
        }
    }
}

/// A plane seen from one camera pose: the camera centre in plane coordinates, the rows of
/// the rotation from camera to plane coordinates, half width and half height (m).
type PlaneInCamera = ([f64; 3], [[f64; 3]; 3], f64, f64);

/// One synthetic sequence: motion, scene, camera and IMU.
#[derive(Debug, Clone)]
pub struct TtcSequence {
    spec: SequenceSpec,
    config: SequenceConfig,
    trajectory: StartAtRest<SinusoidTrajectory>,
    scene: Scene,
    camera: Camera,
    pinhole: Pinhole,
    patch_plane: Plane,
    target_m: Vector3<f64>,
    frames: usize,
}

/// Path length of the camera centre over `[0, duration]` (midpoint rule at 1 kHz).
fn path_length<T: Trajectory>(traj: &T, duration_s: f64) -> f64 {
    let n = (duration_s * 1000.0).ceil().max(1.0) as usize;
    let dt = duration_s / n as f64;
    (0..n)
        .map(|i| traj.velocity_mps((i as f64 + 0.5) * dt).norm() * dt)
        .sum()
}

impl TtcSequence {
    /// Builds the sequence of `spec` with `config`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a non-positive duration, length, distance, patch size,
    /// image size, focal length or rate, or when the motion cannot be scaled to the
    /// length without bringing the camera nearer than 0.4 m to the patch.
    pub fn new(spec: SequenceSpec, config: SequenceConfig) -> Result<Self> {
        check_positive("duration_s", spec.duration_s)?;
        check_positive("length_m", spec.length_m)?;
        check_positive("distance_m", spec.distance_m)?;
        check_positive("patch_width_m", spec.patch_width_m)?;
        check_positive("focal_px", config.focal_px)?;
        check_positive("fps", config.fps)?;
        require(
            config.width >= 16 && config.height >= 16,
            "width/height",
            || {
                format!(
                    "need at least 16x16 pixels, got {}x{}",
                    config.width, config.height
                )
            },
        )?;
        require((1..=8).contains(&config.supersample), "supersample", || {
            format!("must be in 1..=8, got {}", config.supersample)
        })?;
        require(
            config.noise_sigma.is_finite() && config.noise_sigma >= 0.0,
            "noise_sigma",
            || format!("must be finite and >= 0, got {}", config.noise_sigma),
        )?;
        let SequenceMotion {
            trajectory,
            target_m: target,
            view_direction: view,
        } = SequenceMotion::new(&spec, &config)?;
        if !(config.start_at_rest_s.is_finite() && config.start_at_rest_s >= 0.0) {
            return Err(Error::invalid(
                "start_at_rest_s",
                format!("must be finite and >= 0, got {}", config.start_at_rest_s),
            ));
        }
        let trajectory = StartAtRest {
            inner: trajectory,
            rest_s: config.start_at_rest_s,
            ramp_s: if config.start_at_rest_s > 0.0 {
                0.5
            } else {
                0.0
            },
        };
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed ^ 0x5ce7_e000);
        // Scene: the patch (slightly slanted), a wall 1 m behind it, a floor.
        let eye = target - view.normalize() * spec.distance_m;
        let facing = camera_looking_at(&eye, &target, &Vector3::z())?.rotation;
        let tilt = config.max_slant_rad;
        let (a, b, c) = (
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let slant = UnitQuaternion::from_scaled_axis(Vector3::new(tilt * a, tilt * b, 0.1 * c));
        let texels = 512;
        let patch_texture = natural_texture(texels, texels, rng.random())?;
        let patch_plane = Plane::textured_gray(
            Isometry3::from_parts(target.into(), facing * slant),
            patch_texture,
            spec.patch_width_m / texels as f64,
        )?;
        let mut scene = Scene::new();
        scene.set_background([0.5, 0.5, 0.5])?;
        scene.add_plane(patch_plane.clone());
        let wall_centre = target + facing * Vector3::new(0.0, 0.0, 1.0);
        let wall_texture = natural_texture(1024, 640, rng.random())?;
        scene.add_plane(Plane::textured_gray(
            Isometry3::from_parts(wall_centre.into(), facing),
            wall_texture,
            8.0 / 1024.0,
        )?);
        let floor_texture = natural_texture(1024, 1024, rng.random())?;
        let floor_pose = Isometry3::from_parts(
            Point3::new(target.x, target.y, 0.0).coords.into(),
            UnitQuaternion::identity(),
        );
        scene.add_plane(Plane::textured_gray(
            floor_pose,
            floor_texture,
            8.0 / 1024.0,
        )?);

        let cx = (config.width as f64 - 1.0) / 2.0;
        let cy = (config.height as f64 - 1.0) / 2.0;
        let pinhole = Pinhole::new(config.focal_px, config.focal_px, cx, cy)?;
        let camera = Camera::new(config.width, config.height, pinhole)?;
        let frames = (spec.duration_s * config.fps).floor() as usize + 1;
        Ok(Self {
            spec,
            config,
            trajectory,
            scene,
            camera,
            pinhole,
            patch_plane,
            target_m: target,
            frames,
        })
    }

    /// The spec.
    pub fn spec(&self) -> &SequenceSpec {
        &self.spec
    }

    /// The settings.
    pub fn config(&self) -> &SequenceConfig {
        &self.config
    }

    /// The camera's trajectory (body frame = camera frame: x right, y down, z forward).
    pub fn trajectory(&self) -> &StartAtRest<SinusoidTrajectory> {
        &self.trajectory
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The camera (pinhole, no distortion).
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The pinhole model of the camera.
    pub fn pinhole(&self) -> &Pinhole {
        &self.pinhole
    }

    /// The fixated plane.
    pub fn patch_plane(&self) -> &Plane {
        &self.patch_plane
    }

    /// Centre of the fixated patch (world, m).
    pub fn patch_centre_m(&self) -> Vector3<f64> {
        self.target_m
    }

    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.frames
    }

    /// Stamp of frame `index` (s).
    pub fn frame_time_s(&self, index: usize) -> f64 {
        index as f64 / self.config.fps
    }

    /// The camera's pose at `t_s`: `world_from_camera`.
    pub fn world_from_camera(&self, t_s: f64) -> Isometry3<f64> {
        self.trajectory.world_from_body(t_s)
    }

    /// Pixel of world point `p` in the camera at `t_s`, `None` behind the camera.
    pub fn project(&self, t_s: f64, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        let pc = self
            .world_from_camera(t_s)
            .inverse_transform_point(&Point3::from(*p));
        if pc.z <= 1e-6 {
            return None;
        }
        self.pinhole.project(&pc.coords).ok()
    }

    /// A `size_px x size_px` window centred on the patch centre's pixel in the first
    /// frame, as `(x, y, width, height)` (top-left corner, pixels), clamped to the image.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when the patch centre is not in front of the camera or
    /// the window does not fit the image.
    pub fn patch_window_px(&self, size_px: usize) -> Result<(usize, usize, usize, usize)> {
        let c = self.project(0.0, &self.target_m).ok_or_else(|| {
            Error::invalid("sequence", "the patch is behind the camera in frame 0")
        })?;
        let (w, h) = (self.config.width, self.config.height);
        require(
            size_px != 0 && size_px <= w && size_px <= h,
            "size_px",
            || format!("window of {size_px} px does not fit {w}x{h}"),
        )?;
        let half = size_px as f64 / 2.0;
        let x = (c.x - half + 0.5).round().clamp(0.0, (w - size_px) as f64) as usize;
        let y = (c.y - half + 0.5).round().clamp(0.0, (h - size_px) as f64) as usize;
        Ok((x, y, size_px, size_px))
    }

    /// Ground-truth statistics of the motion over the sequence (at 1 kHz).
    pub fn motion_stats(&self) -> MotionStats {
        stats_of(&self.trajectory, &self.target_m, self.spec.duration_s)
    }

    /// Seed of the sequence's IMU.
    fn imu_seed(&self) -> u64 {
        self.spec.seed ^ 0x5eed_0001_u64
    }

    /// The IMU's true biases at `t = 0` (the turn-on draw included), `(gyro_rps,
    /// accel_mps2)`, in the IMU's axes; they walk from there by the bias random walk.
    pub fn initial_imu_biases(&self) -> (Vector3<f64>, Vector3<f64>) {
        self.config.imu.initial_biases(self.imu_seed())
    }

    /// The time-ordered events of the sequence (IMU noise drawn from the sequence seed).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on bad IMU settings.
    pub fn events(&self) -> Result<EventStream<'_>> {
        let imu = SimImu::new(&self.trajectory, self.config.imu, self.imu_seed())?;
        Ok(EventStream {
            seq: self,
            imu,
            gyro: None,
            accel: None,
            next_frame: 0,
        })
    }

    /// The pixel rectangle `[x0, x1) x [y0, y1)` rendered for the camera at `t_s`.
    fn region_at(&self, pose: &Isometry3<f64>) -> (usize, usize, usize, usize) {
        let (w, h) = (self.config.width, self.config.height);
        let RenderRegion::Patch { margin_px } = self.config.region else {
            return (0, w, 0, h);
        };
        let (mut x0, mut x1, mut y0, mut y1) =
            (f64::INFINITY, -f64::INFINITY, f64::INFINITY, -f64::INFINITY);
        for corner in self.patch_plane.corners_world() {
            let pc = pose.inverse_transform_point(&Point3::from(corner));
            if pc.z <= 1e-3 {
                return (0, w, 0, h);
            }
            let Ok(px) = self.pinhole.project(&pc.coords) else {
                return (0, w, 0, h);
            };
            x0 = x0.min(px.x);
            x1 = x1.max(px.x);
            y0 = y0.min(px.y);
            y1 = y1.max(px.y);
        }
        let m = margin_px as f64;
        let clamp_lo = |v: f64, n: usize| (v - m).floor().clamp(0.0, n as f64) as usize;
        let clamp_hi = |v: f64, n: usize| ((v + m).ceil() + 1.0).clamp(0.0, n as f64) as usize;
        (
            clamp_lo(x0, w),
            clamp_hi(x1, w),
            clamp_lo(y0, h),
            clamp_hi(y1, h),
        )
    }

    /// Renders frame `index` into `out` (resized when its size differs): grey levels in
    /// `[0, 1]`, deterministic in the sequence seed and `index`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for an index past the last frame.
    pub fn render_frame_into(&self, index: usize, out: &mut GrayImage) -> Result<()> {
        require(index < self.frames, "index", || {
            format!("frame {index} of {} frames", self.frames)
        })?;
        let (w, h) = (self.config.width, self.config.height);
        if out.dimensions() != (w, h) {
            *out = GrayImage::new(w, h, 0.0)?;
        }
        let pose = self.world_from_camera(self.frame_time_s(index));
        let (x0, x1, y0, y1) = self.region_at(&pose);
        let bg = self.scene.background();
        let bg_gray = 0.299 * bg[0] + 0.587 * bg[1] + 0.114 * bg[2];
        let n = self.config.supersample;
        let inv_nn = 1.0 / (n * n) as f32;
        let (fx, cx, cy) = (self.config.focal_px, self.pinhole.cx(), self.pinhole.cy());
        // Per frame and plane: the camera centre in plane coordinates and the rotation
        // taking camera-frame ray directions to plane coordinates (plain arrays: the inner
        // loop runs per ray).
        let origin = pose.translation.vector;
        let planes: Vec<PlaneInCamera> = self
            .scene
            .planes()
            .iter()
            .map(|p| {
                let wp = p.world_from_plane();
                let o = wp
                    .rotation
                    .inverse_transform_vector(&(origin - wp.translation.vector));
                let m = (wp.rotation.inverse() * pose.rotation).to_rotation_matrix();
                let m = m.matrix();
                let rows = [0, 1, 2].map(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)]]);
                ([o.x, o.y, o.z], rows, 0.5 * p.width_m(), 0.5 * p.height_m())
            })
            .collect();
        let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let scene_planes = self.scene.planes();
        let ray = |d: [f64; 3]| -> f32 {
            let mut best: Option<(f64, usize, f64, f64)> = None;
            for (k, (o, m, hw, hh)) in planes.iter().enumerate() {
                let dz = dot(&m[2], &d);
                if dz.abs() < 1e-12 {
                    continue;
                }
                let s = -o[2] / dz;
                if s <= 0.0 || best.is_some_and(|b| s >= b.0) {
                    continue;
                }
                let x = o[0] + s * dot(&m[0], &d);
                let y = o[1] + s * dot(&m[1], &d);
                if x.abs() <= *hw && y.abs() <= *hh {
                    best = Some((s, k, x, y));
                }
            }
            let c = match best {
                Some((_, k, x, y)) => scene_planes[k].shade(x, y),
                None => bg,
            };
            0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]
        };
        let mut rng = ChaCha8Rng::seed_from_u64(
            self.spec
                .seed
                .wrapping_mul(0x9e37_79b9_7f4a_7c15)
                .wrapping_add(index as u64)
                .wrapping_mul(0x2545_f491_4f6c_dd1d),
        );
        let sigma = self.config.noise_sigma;
        let quantize = self.config.quantize_8bit;
        let finish = |v: f32| {
            let v = v.clamp(0.0, 1.0);
            if quantize {
                (v * 255.0).round() / 255.0
            } else {
                v
            }
        };
        let bg_value = finish(bg_gray);
        let data = out.as_mut_slice();
        let step = 1.0 / n as f64;
        for y in 0..h {
            let row = &mut data[y * w..(y + 1) * w];
            if y < y0 || y >= y1 {
                row.fill(bg_value);
                continue;
            }
            row[..x0].fill(bg_value);
            row[x1..].fill(bg_value);
            for (x, px) in row.iter_mut().enumerate().take(x1).skip(x0) {
                let mut acc = 0.0f32;
                for j in 0..n {
                    let dy = (y as f64 + (j as f64 + 0.5) * step - 0.5 - cy) / fx;
                    for i in 0..n {
                        let dx = (x as f64 + (i as f64 + 0.5) * step - 0.5 - cx) / fx;
                        acc += ray([dx, dy, 1.0]);
                    }
                }
                let mut value = acc * inv_nn;
                if sigma > 0.0 {
                    let z: f32 = StandardNormal.sample(&mut rng);
                    value += sigma * z;
                }
                *px = finish(value);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
