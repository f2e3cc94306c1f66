//! An omnidirectional mobile base (chapter 3's RoboMaster EP, emulated): velocity
//! commands with an unknown input gain `b`, acceleration commands emulated by a leaky
//! integrator, a box-shaped body that touches scene solids through parry, and a camera
//! on a pan-tilt mount.
//!
//! Frames: the body frame has x forward, y left, z up, its origin at the centre of the
//! box, which stands on the floor (`z = half height`). The base moves in the floor plane:
//! position `(x, y)` (m) and yaw (rad, about world z).
//!
//! Dynamics over each internal substep `h` (1 ms by default), with `u` the held command
//! (embodied units of the robot's action, body frame):
//! - [`CommandMode::Velocity`] (actuators `vx`, `vy`, `wz`): body velocity `b u`.
//! - [`CommandMode::Acceleration`] (actuators `ax`, `ay`, `aw`): a velocity command `v`
//!   obeys `dv/dt = u - v / tau` (`tau` = 10 s by default, integrated exactly) and the
//!   body moves at `b v`; the procedure sees acceleration inputs, as the dissertation
//!   emulated them on a velocity-controlled robot.
//!
//! Contact: a move that would make the body box penetrate a [`Solid`] is cut back by
//! bisection to the last pose that does not (within 1/256 of the substep), so the body
//! stops at the target's surface; the first such contact with a solid emits a
//! [`TouchEvent`] (`Began`), and leaving it (gap above 1 mm) emits `Ended`.

use std::sync::Arc;

use embodied_core::camera::Camera as CameraCalibration;
use hal::msg::{Control, FrameImage, ImageFrame, Pose, TactileFrame};
use hal::traits::{Actuator, Camera, Clock, Robot, TactileSensor};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use parry3d::math::{Pose as ParryPose, Rot3, Vec3};
use parry3d::shape::Cuboid;

use crate::render::Renderer;
use crate::rig::{SimCameraParams, render_frame};
use crate::scene::{Scene, Solid};
use crate::{Error, Result};

/// How the base interprets its inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CommandMode {
    /// Inputs `vx, vy, wz` are velocities (times the unknown gain `b`).
    #[default]
    Velocity,
    /// Inputs `ax, ay, aw` are accelerations of a leaky-integrated velocity command.
    Acceleration,
}

/// The camera's mount on the body: an offset, then pan about body z and tilt about the
/// panned camera's x axis (positive tilt looks down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanTilt {
    /// The camera's optical centre in the body frame (m).
    pub offset_m: Vector3<f64>,
    /// Pan (rad, about body z; positive turns left).
    pub pan_rad: f64,
    /// Tilt (rad; positive looks down).
    pub tilt_rad: f64,
}

impl PanTilt {
    /// `body_from_camera` (camera frame x right, y down, z forward).
    pub fn body_from_camera(&self) -> Isometry3<f64> {
        // Level camera looking along body x: camera x = -body y, y = -body z, z = body x.
        let level = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
            -Vector3::y(),
            -Vector3::z(),
            Vector3::x(),
        ]));
        let pan = Rotation3::from_axis_angle(&Vector3::z_axis(), self.pan_rad);
        // Rotating about camera +x by -tilt turns z toward +y (down).
        let tilt = Rotation3::from_axis_angle(&Vector3::x_axis(), -self.tilt_rad);
        Isometry3::from_parts(
            Translation3::from(self.offset_m),
            UnitQuaternion::from_rotation_matrix(&(pan * level * tilt)),
        )
    }
}

/// Settings of an [`OmniBase`].
#[derive(Debug, Clone, PartialEq)]
pub struct OmniBaseParams {
    /// Start position on the floor (m, world x and y).
    pub start_xy_m: [f64; 2],
    /// Start yaw (rad, about world z).
    pub start_yaw_rad: f64,
    /// Half the body box's length, width and height (m).
    pub half_extents_m: Vector3<f64>,
    /// The input gain `b` the procedure does not know (dimensionless: metres per
    /// embodied unit).
    pub gain_b: f64,
    /// Velocity or acceleration inputs.
    pub mode: CommandMode,
    /// Time constant of the acceleration-emulating leaky integrator (s).
    pub leak_time_constant_s: f64,
    /// The camera mount.
    pub pan_tilt: PanTilt,
    /// The camera.
    pub camera: SimCameraParams,
    /// Internal integration step (ns).
    pub substep_ns: i64,
}

impl Default for OmniBaseParams {
    /// A RoboMaster EP-sized box (32 x 25.4 x 20 cm), `b = 1`, velocity inputs, 10 s leak,
    /// camera 10 cm above the box centre at its front, level, 30 fps grey.
    fn default() -> Self {
        let half = Vector3::new(0.16, 0.127, 0.1);
        Self {
            start_xy_m: [0.0, 0.0],
            start_yaw_rad: 0.0,
            half_extents_m: half,
            gain_b: 1.0,
            mode: CommandMode::Velocity,
            leak_time_constant_s: 10.0,
            pan_tilt: PanTilt {
                offset_m: Vector3::new(half.x, 0.0, half.z),
                pan_rad: 0.0,
                tilt_rad: 0.0,
            },
            camera: SimCameraParams::default(),
            substep_ns: 1_000_000,
        }
    }
}

/// Whether a touch began or ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TouchPhase {
    /// The body reached the solid.
    Began,
    /// The body left it.
    Ended,
}

/// A contact between the robot's body and a scene solid.
#[derive(Debug, Clone, PartialEq)]
pub struct TouchEvent {
    /// When (ns, robot clock).
    pub stamp_ns: i64,
    /// Began or ended.
    pub phase: TouchPhase,
    /// The solid's name.
    pub solid: String,
    /// The contact point (world, m): on the body's surface, midway to the solid's.
    pub point_world_m: Vector3<f64>,
    /// The contact normal (world, unit), from the body toward the solid.
    pub normal_world: Vector3<f64>,
}

/// Gap (m) above which a touching solid counts as left.
const RELEASE_GAP_M: f32 = 1e-3;

fn to_parry(pose: &Isometry3<f64>) -> ParryPose {
    let t = pose.translation.vector;
    let q = pose.rotation.coords; // [x, y, z, w]
    ParryPose::from_parts(
        Vec3::new(t.x as f32, t.y as f32, t.z as f32),
        Rot3::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32).normalize(),
    )
}

fn from_parry(v: Vec3) -> Vector3<f64> {
    Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

fn cuboid(h: &Vector3<f64>) -> Cuboid {
    Cuboid::new(Vec3::new(h.x as f32, h.y as f32, h.z as f32))
}

/// The omnidirectional base (see the module documentation).
pub struct OmniBase {
    params: OmniBaseParams,
    scene: Arc<Scene>,
    renderer: Renderer,
    frame_period_ns: i64,
    next_frame_k: i64,
    pending_frames: Vec<(i64, Isometry3<f64>)>,
    names: Vec<String>,
    body: Cuboid,
    solids: Vec<(Solid, Cuboid, ParryPose)>,
    touching: Vec<bool>,
    touches: Vec<TouchEvent>,
    /// Position (m) and yaw (rad).
    xy_m: [f64; 2],
    yaw_rad: f64,
    /// Held input `u` and, in acceleration mode, the integrated velocity command.
    input: [f64; 3],
    velocity_command: [f64; 3],
    now_ns: i64,
    seed: u64,
}

impl std::fmt::Debug for OmniBase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OmniBase")
            .field("now_ns", &self.now_ns)
            .field("xy_m", &self.xy_m)
            .field("yaw_rad", &self.yaw_rad)
            .finish_non_exhaustive()
    }
}

impl OmniBase {
    /// A base in `scene`, seeing it through `calibration`; `seed` drives image noise.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a non-finite start, non-positive half extents, gain,
    /// time constant or substep, or bad camera settings.
    pub fn new(
        scene: Arc<Scene>,
        calibration: CameraCalibration,
        params: OmniBaseParams,
        seed: u64,
    ) -> Result<Self> {
        let frame_period_ns = params.camera.validate()?;
        let finite_start =
            params.start_xy_m.iter().all(|c| c.is_finite()) && params.start_yaw_rad.is_finite();
        if !finite_start {
            return Err(Error::invalid("start_xy_m/start_yaw_rad", "must be finite"));
        }
        if !params
            .half_extents_m
            .iter()
            .all(|h| h.is_finite() && *h > 0.0)
        {
            return Err(Error::invalid("half_extents_m", "must be positive (m)"));
        }
        for (name, v) in [
            ("gain_b", params.gain_b),
            ("leak_time_constant_s", params.leak_time_constant_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(name, format!("must be positive, got {v}")));
            }
        }
        if params.substep_ns <= 0 {
            return Err(Error::invalid("substep_ns", "must be > 0"));
        }
        let pt = &params.pan_tilt;
        if !(pt.offset_m.iter().all(|c| c.is_finite())
            && pt.pan_rad.is_finite()
            && pt.tilt_rad.is_finite())
        {
            return Err(Error::invalid("pan_tilt", "must be finite"));
        }
        let names: Vec<String> = match params.mode {
            CommandMode::Velocity => ["vx", "vy", "wz"],
            CommandMode::Acceleration => ["ax", "ay", "aw"],
        }
        .iter()
        .map(|s| s.to_string())
        .collect();
        let solids: Vec<_> = scene
            .solids()
            .iter()
            .map(|s| {
                (
                    s.clone(),
                    cuboid(&s.half_extents_m),
                    to_parry(&s.world_from_box),
                )
            })
            .collect();
        let renderer = Renderer::new(calibration, params.camera.render)?;
        Ok(Self {
            body: cuboid(&params.half_extents_m),
            touching: vec![false; solids.len()],
            solids,
            xy_m: params.start_xy_m,
            yaw_rad: params.start_yaw_rad,
            renderer,
            frame_period_ns,
            next_frame_k: 0,
            pending_frames: Vec::new(),
            names,
            touches: Vec::new(),
            input: [0.0; 3],
            velocity_command: [0.0; 3],
            now_ns: 0,
            scene,
            params,
            seed,
        })
    }

    /// The settings.
    pub fn params(&self) -> &OmniBaseParams {
        &self.params
    }

    /// The body's pose `world_from_body` now.
    pub fn world_from_body(&self) -> Isometry3<f64> {
        self.body_pose(self.xy_m, self.yaw_rad)
    }

    /// The camera's pose `world_from_camera` now.
    pub fn world_from_camera(&self) -> Isometry3<f64> {
        self.world_from_body() * self.params.pan_tilt.body_from_camera()
    }

    /// Sets the pan-tilt angles (rad), effective at once.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a non-finite angle.
    pub fn set_pan_tilt(&mut self, pan_rad: f64, tilt_rad: f64) -> Result<()> {
        if !(pan_rad.is_finite() && tilt_rad.is_finite()) {
            return Err(Error::invalid("pan_rad/tilt_rad", "must be finite"));
        }
        self.params.pan_tilt.pan_rad = pan_rad;
        self.params.pan_tilt.tilt_rad = tilt_rad;
        Ok(())
    }

    /// The velocity command the body currently follows (embodied units; in acceleration
    /// mode the leaky integrator's state), body frame `[vx, vy, wz]`.
    pub fn velocity_command(&self) -> [f64; 3] {
        match self.params.mode {
            CommandMode::Velocity => self.input,
            CommandMode::Acceleration => self.velocity_command,
        }
    }

    /// Whether the body touches the solid with index `solid` now.
    pub fn is_touching(&self, solid: usize) -> bool {
        self.touching.get(solid).copied().unwrap_or(false)
    }

    /// Appends the touch events since the last call, oldest first.
    pub fn poll_touches(&mut self, out: &mut Vec<TouchEvent>) {
        out.append(&mut self.touches);
    }

    fn body_pose(&self, xy: [f64; 2], yaw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(xy[0], xy[1], self.params.half_extents_m.z),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        )
    }

    /// The solid the body penetrates at this pose, with its contact, if any.
    fn penetration(
        &self,
        xy: [f64; 2],
        yaw: f64,
    ) -> Result<Option<(usize, parry3d::query::Contact)>> {
        let body = to_parry(&self.body_pose(xy, yaw));
        for (i, (solid, shape, pose)) in self.solids.iter().enumerate() {
            let c = parry3d::query::contact(&body, &self.body, pose, shape, 0.0).map_err(|_| {
                Error::ContactUnsupported {
                    solid: solid.name.clone(),
                }
            })?;
            if let Some(c) = c
                && c.dist < 0.0
            {
                return Ok(Some((i, c)));
            }
        }
        Ok(None)
    }

    /// The pose after moving for `frac` of a substep of `h_s` at body velocity `vel`.
    fn advance(&self, vel: [f64; 3], h_s: f64, frac: f64) -> ([f64; 2], f64) {
        let dt = h_s * frac;
        let yaw_mid = self.yaw_rad + 0.5 * vel[2] * dt;
        let (s, c) = yaw_mid.sin_cos();
        (
            [
                self.xy_m[0] + (c * vel[0] - s * vel[1]) * dt,
                self.xy_m[1] + (s * vel[0] + c * vel[1]) * dt,
            ],
            self.yaw_rad + vel[2] * dt,
        )
    }

    fn substep(&mut self, h_ns: i64) -> Result<()> {
        let h_s = h_ns as f64 * 1e-9;
        let b = self.params.gain_b;
        let cmd_mid = match self.params.mode {
            CommandMode::Velocity => self.input,
            CommandMode::Acceleration => {
                let tau = self.params.leak_time_constant_s;
                let e = (-h_s / tau).exp();
                let old = self.velocity_command;
                self.velocity_command =
                    [0, 1, 2].map(|k| old[k] * e + tau * self.input[k] * (1.0 - e));
                [0, 1, 2].map(|k| 0.5 * (old[k] + self.velocity_command[k]))
            }
        };
        let vel = cmd_mid.map(|u| b * u);
        let end_ns = self.now_ns + h_ns;
        let (xy, yaw) = self.advance(vel, h_s, 1.0);
        match self.penetration(xy, yaw)? {
            None => {
                self.xy_m = xy;
                self.yaw_rad = yaw;
            }
            Some((i, contact)) => {
                // Cut the move back to the last fraction that does not penetrate.
                let (mut lo, mut hi) = (0.0, 1.0);
                for _ in 0..8 {
                    let mid = 0.5 * (lo + hi);
                    let (xy_m, yaw_m) = self.advance(vel, h_s, mid);
                    if self.penetration(xy_m, yaw_m)?.is_some() {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                let (xy_l, yaw_l) = self.advance(vel, h_s, lo);
                self.xy_m = xy_l;
                self.yaw_rad = yaw_l;
                if !self.touching[i] {
                    self.touching[i] = true;
                    self.touches.push(TouchEvent {
                        stamp_ns: end_ns,
                        phase: TouchPhase::Began,
                        solid: self.solids[i].0.name.clone(),
                        point_world_m: 0.5
                            * (from_parry(contact.point1) + from_parry(contact.point2)),
                        normal_world: from_parry(contact.normal1),
                    });
                }
            }
        }
        // Releases: a touching solid whose gap now exceeds the release gap.
        let body = to_parry(&self.world_from_body());
        for i in 0..self.solids.len() {
            if !self.touching[i] {
                continue;
            }
            let (solid, shape, pose) = &self.solids[i];
            let gap = parry3d::query::distance(&body, &self.body, pose, shape).map_err(|_| {
                Error::ContactUnsupported {
                    solid: solid.name.clone(),
                }
            })?;
            if gap.distance > RELEASE_GAP_M {
                self.touching[i] = false;
                let c = parry3d::query::contact(&body, &self.body, pose, shape, 1.0)
                    .ok()
                    .flatten();
                self.touches.push(TouchEvent {
                    stamp_ns: end_ns,
                    phase: TouchPhase::Ended,
                    solid: solid.name.clone(),
                    point_world_m: c.map_or(self.world_from_body().translation.vector, |c| {
                        from_parry(c.point1)
                    }),
                    normal_world: c.map_or(Vector3::zeros(), |c| from_parry(c.normal1)),
                });
            }
        }
        self.now_ns = end_ns;
        // Frames exposed in this substep are rendered at this pose when polled.
        while self.next_frame_k * self.frame_period_ns <= self.now_ns {
            let stamp = self.next_frame_k * self.frame_period_ns;
            self.pending_frames.push((stamp, self.world_from_camera()));
            self.next_frame_k += 1;
            let cap = self.params.camera.buffer_frames;
            if self.pending_frames.len() > cap {
                let excess = self.pending_frames.len() - cap;
                self.pending_frames.drain(..excess);
            }
        }
        Ok(())
    }
}

impl Clock for OmniBase {
    fn now_ns(&self) -> i64 {
        self.now_ns
    }
}

impl Actuator for OmniBase {
    fn actuator_names(&self) -> &[String] {
        &self.names
    }

    fn command(&mut self, control: &Control) -> hal::Result<()> {
        let mut next = [0.0; 3];
        for (k, name) in self.names.iter().enumerate() {
            next[k] = control.get(name).ok_or_else(|| {
                Error::invalid(
                    "control",
                    format!("missing input `{name}`; this base takes {:?}", self.names),
                )
            })?;
            if !next[k].is_finite() {
                return Err(
                    Error::invalid("control", format!("input `{name}` is not finite")).into(),
                );
            }
        }
        if let Some(extra) = control.names().iter().find(|n| !self.names.contains(n)) {
            return Err(Error::invalid(
                "control",
                format!("unknown input `{extra}`; this base takes {:?}", self.names),
            )
            .into());
        }
        self.input = next;
        Ok(())
    }

    fn stop(&mut self) -> hal::Result<()> {
        self.input = [0.0; 3];
        self.velocity_command = [0.0; 3];
        Ok(())
    }
}

impl Camera for OmniBase {
    fn camera_id(&self) -> &str {
        &self.params.camera.camera_id
    }

    fn poll_frames(&mut self, out: &mut Vec<ImageFrame>) -> hal::Result<()> {
        for (stamp_ns, pose) in std::mem::take(&mut self.pending_frames) {
            // The base moves little within a frame: every row sees the pose at the stamp.
            let seed = self
                .seed
                .wrapping_add(stamp_ns as u64)
                .wrapping_mul(0x2545_f491_4f6c_dd1d);
            out.push(render_frame(
                &self.renderer,
                &self.scene,
                &self.params.camera,
                stamp_ns,
                &|_| pose,
                seed,
            )?);
        }
        Ok(())
    }

    fn calibration(&self) -> Option<CameraCalibration> {
        Some(*self.renderer.camera())
    }
}

/// Side of the tactile frame (pixels).
const TACTILE_SIZE: usize = 16;

impl TactileSensor for OmniBase {
    /// A bumper skin: one 16 x 16 grey frame per poll (stamped now) over the body's
    /// front face (columns along body -y, rows along body -z), 1 within 2 px of the
    /// contact point of every solid being touched, 0 elsewhere. Contacts on other faces
    /// are projected onto the front face.
    fn poll_tactile(&mut self, out: &mut Vec<TactileFrame>) -> hal::Result<()> {
        let h = self.params.half_extents_m;
        let body = self.world_from_body();
        let mut img = embodied_core::image::GrayImage::new(TACTILE_SIZE, TACTILE_SIZE, 0.0)?;
        let bp = to_parry(&body);
        for (i, (_, shape, pose)) in self.solids.iter().enumerate() {
            if !self.touching[i] {
                continue;
            }
            let Ok(Some(c)) =
                parry3d::query::contact(&bp, &self.body, pose, shape, 2.0 * RELEASE_GAP_M)
            else {
                continue;
            };
            let p = body.inverse_transform_point(&nalgebra::Point3::from(from_parry(c.point1)));
            let n = TACTILE_SIZE as f64;
            let u = ((-p.y + h.y) / (2.0 * h.y) * n - 0.5).clamp(0.0, n - 1.0);
            let v = ((-p.z + h.z) / (2.0 * h.z) * n - 0.5).clamp(0.0, n - 1.0);
            for y in 0..TACTILE_SIZE {
                for x in 0..TACTILE_SIZE {
                    if (x as f64 - u).hypot(y as f64 - v) <= 2.0 {
                        img[(x, y)] = 1.0;
                    }
                }
            }
        }
        out.push(TactileFrame {
            stamp_ns: self.now_ns,
            sensor_id: "bumper".into(),
            image: FrameImage::Gray(img),
        });
        Ok(())
    }
}

impl Robot for OmniBase {
    fn step(&mut self, dt_ns: i64) -> hal::Result<i64> {
        if dt_ns <= 0 {
            return Err(Error::invalid("dt_ns", format!("must be > 0, got {dt_ns}")).into());
        }
        let mut left = dt_ns;
        while left > 0 {
            let h = left.min(self.params.substep_ns);
            self.substep(h)?;
            left -= h;
        }
        Ok(self.now_ns)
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
        let pose = self.world_from_body();
        Some(Pose {
            stamp_ns: self.now_ns,
            frame_id: "world".into(),
            position: pose.translation.vector,
            orientation: pose.rotation,
        })
    }
}
