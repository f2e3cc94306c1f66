//! The jumping robot and its world on rapier3d (3.4.4), behind `hal::Robot`.
//!
//! A body (a box) and a foot (a ball) joined by a prismatic joint along the body's axis
//! with the stroke as its limits; rotations are held by ideal angle controllers (locked
//! rotations), so `tilt_rad` sets the legs' angle from vertical. The leg force on the
//! body is `m_body b s(t)`, `tau s' = u - s` (the lag; exact under a held command, and
//! its mean over each step is applied), and its reaction acts on the foot. Gravity,
//! contact and the flight are rapier's. Contact of the foot with the near or far
//! platform, or the pit, marks take-off and landing.

use embodied_core::camera::Camera as Calibration;
use embodied_core::image::RgbImage;
use hal::msg::{Control, FrameImage, ImageFrame};
use hal::traits::{Actuator, Camera, Clock, Robot};
use nalgebra::Vector3;
use rapier3d::prelude::*;

use super::camera::{LineCamera, camera_pose};
use crate::{Error, Result};

/// Every parameter of the world (the sweeps of Fig. 3.11/3.12 vary these).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JumpWorldParams {
    /// Horizontal distance from the camera to the red line at rest (m): `d`.
    pub line_distance_m: f64,
    /// Leg lag time constant `1/alpha` (s).
    pub time_constant_s: f64,
    /// Gain `b`: the body's acceleration (m/s^2) per unit of leg command.
    pub gain: f64,
    /// Gravity (m/s^2).
    pub gravity_mps2: f64,
    /// Camera resolution (square, px).
    pub resolution_px: usize,
    /// Vertical field of view (deg).
    pub vfov_deg: f64,
    /// Camera frame rate (Hz).
    pub fps: f64,
    /// Columns of the image rendered around the centre (the detector needs only a few).
    pub render_columns: usize,
    /// Rays per pixel along each axis: a pixel's colour is the mean over `n x n` rays,
    /// so a line thinner than a pixel (0.17 px at 3 m) shows as its covered fraction,
    /// as on a real sensor, to within `1/n` of a pixel.
    pub supersample: usize,
    /// Standard deviation of the lens's Gaussian point-spread function along the
    /// image's y axis (px); 0 renders the pixel-sharp image the dissertation quantizes.
    pub lens_blur_px: f64,
    /// Body mass (kg).
    pub body_mass_kg: f64,
    /// Legs and feet (kg).
    pub leg_mass_kg: f64,
    /// Leg extension at the bottom and top of the stroke (m, body centre above foot centre).
    pub stroke_min_m: f64,
    /// Top of the stroke (m).
    pub stroke_max_m: f64,
    /// Command limit of the leg (embodied units).
    pub max_command: f64,
    /// Width of the red line along the jump direction (m).
    pub line_width_m: f64,
    /// Simulation step (s).
    pub dt_s: f64,
    /// Seed of the renderer's noise.
    pub seed: u64,
}

impl Default for JumpWorldParams {
    /// The dissertation's nominal trial: d = 3 m, 1/alpha = 0.1 s, b = 0.2, g = 9.81,
    /// 200 px, 90 degrees, 60 fps, 10 kg body, 0.22 kg legs.
    fn default() -> Self {
        Self {
            line_distance_m: 3.0,
            time_constant_s: 0.1,
            gain: 0.2,
            gravity_mps2: 9.81,
            resolution_px: 200,
            vfov_deg: 90.0,
            fps: 60.0,
            render_columns: 8,
            supersample: 12,
            lens_blur_px: 0.7,
            body_mass_kg: 10.0,
            leg_mass_kg: 0.22,
            stroke_min_m: 0.1,
            stroke_max_m: 0.7,
            max_command: 1e5,
            line_width_m: 0.1,
            dt_s: 1e-3,
            seed: 0,
        }
    }
}

/// What the foot touched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Surface {
    /// The platform the robot starts on.
    Near,
    /// The platform across the gap.
    Far,
    /// The floor of the gap.
    Pit,
}

/// The jump as the world saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JumpOutcome {
    /// Where the legs were switched off (body centre, m): the launch point.
    pub launch_x_m: f64,
    /// Launch height (m).
    pub launch_z_m: f64,
    /// The body's velocity `(x, z)` when the legs were switched off (m/s).
    pub launch_velocity_mps: (f64, f64),
    /// Body x when its centre came back down to the launch height (m), if it has.
    pub return_x_m: Option<f64>,
    /// Take-off time (s): the foot left the near platform.
    pub takeoff_s: Option<f64>,
    /// First surface touched after take-off and when (s).
    pub landing: Option<(Surface, f64)>,
    /// The foot's x at landing (m).
    pub landing_foot_x_m: Option<f64>,
}

/// The simulated jumping robot (see the module docs).
pub struct JumpWorld {
    p: JumpWorldParams,
    physics: PhysicsWorld,
    body: RigidBodyHandle,
    foot: RigidBodyHandle,
    foot_collider: ColliderHandle,
    grounds: [(ColliderHandle, Surface); 3],
    camera: LineCamera,
    line_x_m: f64,
    names: Vec<String>,
    step: u64,
    next_frame: u64,
    frames: Vec<ImageFrame>,
    truth: Vec<(i64, f64)>,
    command: f64,
    legs_on: bool,
    tilt_rad: f64,
    lag: f64,
    contact: Option<Surface>,
    outcome: JumpOutcome,
    image: RgbImage,
    trajectory: Vec<(f64, f64)>,
}

fn f(x: f64) -> f32 {
    x as f32
}

impl JumpWorld {
    /// Builds the world with the robot resting at the bottom of its stroke.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for non-positive sizes, masses, rates or an empty
    /// stroke; renderer errors.
    pub fn new(p: JumpWorldParams) -> Result<Self> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !(pos(p.line_distance_m)
            && pos(p.time_constant_s)
            && pos(p.gain)
            && pos(p.gravity_mps2)
            && pos(p.fps)
            && pos(p.dt_s))
        {
            return Err(Error::invalid(
                "JumpWorldParams",
                "distance, time constant, gain, gravity, fps and dt must be positive",
            ));
        }
        if !(pos(p.body_mass_kg)
            && pos(p.leg_mass_kg)
            && pos(p.stroke_min_m)
            && p.stroke_max_m > p.stroke_min_m
            && p.resolution_px >= 8)
        {
            return Err(Error::invalid(
                "JumpWorldParams",
                "masses and the stroke must be positive, stroke_max > stroke_min, resolution >= 8",
            ));
        }
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, 0.0, -f(p.gravity_mps2));
        physics.integration_parameters.dt = f(p.dt_s);
        let foot_r = 0.05;
        // The line in the middle of the far platform (3.4.4), which spans 0.6 d: a jump
        // that lands more than 0.3 d short or long of the line falls into the pit.
        let (near_edge, line_x) = (0.3, p.line_distance_m);
        let (far_start, far_end) = (line_x - 0.3 * line_x, line_x + 0.3 * line_x);
        // Platforms: boxes with their tops at z = 0; the pit floor 3 m below.
        let mut ground = |x0: f64, x1: f64, top: f64, surface: Surface| {
            let half = Vector::new(f(0.5 * (x1 - x0)), 5.0, 0.5);
            let c = ColliderBuilder::cuboid(half.x, half.y, half.z)
                .translation(Vector::new(f(0.5 * (x0 + x1)), 0.0, f(top) - 0.5))
                .friction(1.5)
                .build();
            (physics.insert_collider(c, None), surface)
        };
        let grounds = [
            ground(-10.0, near_edge, 0.0, Surface::Near),
            ground(far_start, far_end, 0.0, Surface::Far),
            ground(-10.0, line_x + 20.0, -3.0, Surface::Pit),
        ];
        let ext = p.stroke_min_m;
        let body = physics.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(0.0, 0.0, f(foot_r + ext)))
                .lock_rotations()
                .build(),
        );
        physics.insert_collider(
            ColliderBuilder::cuboid(0.15, 0.15, 0.05)
                .mass(f(p.body_mass_kg))
                .collision_groups(InteractionGroups::new(
                    Group::GROUP_2,
                    Group::NONE,
                    InteractionTestMode::And,
                ))
                .build(),
            Some(body),
        );
        let foot = physics.insert_body(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(0.0, 0.0, f(foot_r)))
                .lock_rotations()
                .build(),
        );
        let foot_collider = physics.insert_collider(
            ColliderBuilder::ball(f(foot_r))
                .mass(f(p.leg_mass_kg))
                .friction(1.5)
                .build(),
            Some(foot),
        );
        let joint = PrismaticJointBuilder::new(Vector::Z)
            .limits([-f(p.stroke_max_m), -f(p.stroke_min_m)])
            .contacts_enabled(false)
            .build();
        physics.insert_impulse_joint(body, foot, joint);
        let camera = LineCamera::new(&p, (far_start, far_end), line_x)?;
        Ok(Self {
            p,
            physics,
            body,
            foot,
            foot_collider,
            grounds,
            camera,
            line_x_m: line_x,
            names: ["leg", "legs_on", "tilt_rad"]
                .iter()
                .map(|s| s.to_string())
                .collect(),
            step: 0,
            next_frame: 0,
            frames: Vec::new(),
            truth: Vec::new(),
            command: 0.0,
            legs_on: true,
            tilt_rad: 0.0,
            lag: 0.0,
            contact: Some(Surface::Near),
            outcome: JumpOutcome {
                launch_x_m: 0.0,
                launch_z_m: 0.0,
                launch_velocity_mps: (0.0, 0.0),
                return_x_m: None,
                takeoff_s: None,
                landing: None,
                landing_foot_x_m: None,
            },
            image: RgbImage::new(1, 1, [0; 3])?,
            trajectory: Vec::new(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &JumpWorldParams {
        &self.p
    }

    /// The camera's calibration (full image).
    pub fn calibration(&self) -> &Calibration {
        &self.camera.calibration
    }

    /// The camera's `(f_y, c_y)` in pixels (the line detector's parameters).
    pub fn fy_cy_px(&self) -> (f64, f64) {
        self.camera.fy_cy_px
    }

    /// The line's x (m); the robot's camera starts at x = 0.
    pub fn line_x_m(&self) -> f64 {
        self.line_x_m
    }

    /// Body centre (m).
    pub fn body_position_m(&self) -> Vector3<f64> {
        let t = self.physics.bodies[self.body].translation();
        Vector3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z))
    }

    /// Ground-truth `phi` of every frame taken: `(stamp_ns, (z_cam - z_line)/(x_line - x_cam))`.
    pub fn phi_truth(&self) -> &[(i64, f64)] {
        &self.truth
    }

    /// The jump as seen so far.
    pub fn outcome(&self) -> JumpOutcome {
        self.outcome
    }

    /// The body centre's `(x, z)` (m) every 10 ms from the moment the legs are tilted
    /// (the jump phase; Fig. 3.11's trajectories).
    pub fn jump_trajectory_m(&self) -> &[(f64, f64)] {
        &self.trajectory
    }

    fn foot_surface(&self) -> Option<Surface> {
        self.grounds.iter().find_map(|&(c, s)| {
            let touching = self
                .physics
                .contact_pair(self.foot_collider, c)
                .is_some_and(|p| p.has_any_active_contact());
            touching.then_some(s)
        })
    }

    fn set_tilt(&mut self, tilt: f64) {
        let rot = Rotation::from_axis_angle(Vector::Y, f(tilt));
        let foot = self.physics.bodies[self.foot].translation();
        let body = self.physics.bodies[self.body].translation();
        let ext = (body - foot).length();
        let axis = rot * Vector::Z;
        for (h, t) in [(self.foot, foot), (self.body, foot + axis * ext)] {
            let b = &mut self.physics.bodies[h];
            b.set_rotation(rot, true);
            b.set_translation(t, true);
            b.set_linvel(Vector::ZERO, true);
        }
        self.tilt_rad = tilt;
    }

    fn advance(&mut self) -> Result<()> {
        let p = self.p;
        let dt = p.dt_s;
        // Lag: exact under the held command; the mean over the step is applied.
        let u = self.command.clamp(0.0, p.max_command);
        let a = (-dt / p.time_constant_s).exp();
        let mean = if self.legs_on {
            u + (self.lag - u) * p.time_constant_s / dt * (1.0 - a)
        } else {
            0.0
        };
        self.lag = if self.legs_on {
            a * self.lag + (1.0 - a) * u
        } else {
            0.0
        };
        let axis = self.physics.bodies[self.body].rotation() * Vector::Z;
        let force = axis * f(p.body_mass_kg * p.gain * mean);
        self.physics.bodies[self.body].reset_forces(true);
        self.physics.bodies[self.body].add_force(force, true);
        self.physics.bodies[self.foot].reset_forces(true);
        self.physics.bodies[self.foot].add_force(-force, true);
        let before = self.body_position_m();
        self.physics.step();
        self.step += 1;
        let t = self.step as f64 * dt;
        let now = self.body_position_m();
        // Contacts: take-off and landing.
        let surface = self.foot_surface();
        if self.contact.is_some()
            && surface.is_none()
            && self.outcome.takeoff_s.is_none()
            && !self.legs_on
        {
            self.outcome.takeoff_s = Some(t);
        }
        if self.outcome.takeoff_s.is_some() && self.outcome.landing.is_none() {
            if let Some(s) = surface {
                self.outcome.landing = Some((s, t));
                self.outcome.landing_foot_x_m =
                    Some(f64::from(self.physics.bodies[self.foot].translation().x));
            }
        }
        self.contact = surface;
        if self.tilt_rad != 0.0 && self.step % 10 == 0 {
            self.trajectory.push((now.x, now.z));
        }
        if !self.legs_on
            && self.outcome.return_x_m.is_none()
            && before.z >= self.outcome.launch_z_m
            && now.z < self.outcome.launch_z_m
        {
            let s = (before.z - self.outcome.launch_z_m) / (before.z - now.z);
            self.outcome.return_x_m = Some(before.x + s * (now.x - before.x));
        }
        // Camera frames on the control grid.
        if self.step >= self.next_frame {
            self.render_frame()?;
            let k = self.truth.len() as f64 + 1.0;
            self.next_frame = (k / p.fps / dt).ceil() as u64;
        }
        Ok(())
    }

    fn render_frame(&mut self) -> Result<()> {
        let eye = self.body_position_m();
        let pose = camera_pose(eye, self.tilt_rad);
        let stamp_ns = (self.step as f64 * self.p.dt_s * 1e9).round() as i64;
        let seed = self.p.seed ^ self.step;
        let mut img = std::mem::replace(&mut self.image, RgbImage::new(1, 1, [0; 3])?);
        self.camera.render(&pose, seed, &mut img)?;
        self.truth.push((stamp_ns, eye.z / (self.line_x_m - eye.x)));
        self.frames.push(ImageFrame {
            stamp_ns,
            camera_id: "cam0".into(),
            image: FrameImage::Rgb(img.clone()),
        });
        self.image = img;
        Ok(())
    }
}

impl Clock for JumpWorld {
    fn now_ns(&self) -> i64 {
        (self.step as f64 * self.p.dt_s * 1e9).round() as i64
    }
}

impl Actuator for JumpWorld {
    fn actuator_names(&self) -> &[String] {
        &self.names
    }

    fn command(&mut self, control: &Control) -> hal::Result<()> {
        for (name, &v) in control.names().iter().zip(control.values()) {
            if !v.is_finite() {
                return Err(hal::Error::InvalidArgument {
                    name: "control",
                    reason: format!("`{name}` is not finite"),
                });
            }
            match name.as_str() {
                "leg" => self.command = v,
                "legs_on" => {
                    let on = v > 0.5;
                    if self.legs_on && !on {
                        let x = self.body_position_m();
                        self.outcome.launch_x_m = x.x;
                        self.outcome.launch_z_m = x.z;
                        let v = self.physics.bodies[self.body].linvel();
                        self.outcome.launch_velocity_mps = (f64::from(v.x), f64::from(v.z));
                    }
                    self.legs_on = on;
                }
                "tilt_rad" => {
                    if (v - self.tilt_rad).abs() > 1e-12 {
                        self.set_tilt(v);
                    }
                }
                other => {
                    return Err(hal::Error::InvalidArgument {
                        name: "control",
                        reason: format!(
                            "unknown actuator `{other}`; expected leg, legs_on, tilt_rad"
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    fn stop(&mut self) -> hal::Result<()> {
        self.command = 0.0;
        Ok(())
    }
}

impl Camera for JumpWorld {
    fn camera_id(&self) -> &str {
        "cam0"
    }

    fn poll_frames(&mut self, out: &mut Vec<ImageFrame>) -> hal::Result<()> {
        out.append(&mut self.frames);
        Ok(())
    }

    fn calibration(&self) -> Option<Calibration> {
        Some(self.camera.calibration)
    }
}

impl Robot for JumpWorld {
    fn step(&mut self, dt_ns: i64) -> hal::Result<i64> {
        if dt_ns <= 0 {
            return Err(hal::Error::InvalidArgument {
                name: "dt_ns",
                reason: format!("must be positive, got {dt_ns}"),
            });
        }
        let steps = ((dt_ns as f64 * 1e-9 / self.p.dt_s).round() as u64).max(1);
        for _ in 0..steps {
            self.advance()?;
        }
        Ok(self.now_ns())
    }

    fn camera(&mut self) -> Option<&mut dyn Camera> {
        Some(self)
    }

    fn actuator(&mut self) -> Option<&mut dyn Actuator> {
        Some(self)
    }
}
