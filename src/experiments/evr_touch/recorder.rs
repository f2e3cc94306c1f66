//! The simulated robot wrapped so that the ground truth is recorded at every step (for
//! plots; the procedure cannot see it), and the motion settings of a camera look.

use embodied_sim::worlds::evr::{EvrParams, EvrRobot, Look};
use evr_core::{AxisMap, MotionParams};
use hal::traits::{Actuator, Camera, Clock, Robot, TactileSensor};

/// A robot wrapper that records the ground truth (camera-to-target distance along the
/// view and lateral offset) at every step, for plots; the procedure cannot see it.
pub struct Recorder<'a> {
    /// The simulated robot.
    pub inner: &'a mut EvrRobot,
    /// Target plane's position along the view (world, m) and the view direction.
    pub plane_m: f64,
    /// The target's (or opening's) centre to the right of the camera's start (m).
    pub lateral_m: f64,
    /// `(t_s, distance_m, lateral_m)`: the target relative to the camera, as the
    /// procedure estimates it (in metres).
    pub truth: Vec<(f64, f64, f64)>,
    /// The camera's rightward position at the start (m, set by [`Recorder::new`]).
    right0_m: f64,
}

impl<'a> Recorder<'a> {
    /// A recorder around `inner`, whose target plane lies `plane_m` along the view and
    /// `lateral_m` to the right of the camera's start.
    pub fn new(inner: &'a mut EvrRobot, plane_m: f64, lateral_m: f64) -> Self {
        let p = inner.base().world_from_camera().translation.vector;
        let d = inner.params().look.direction();
        let right0_m = p.x * d[1] - p.y * d[0];
        Self {
            inner,
            plane_m,
            lateral_m,
            truth: Vec::new(),
            right0_m,
        }
    }
}

impl Recorder<'_> {
    fn record(&mut self) {
        let p = self.inner.base().world_from_camera().translation.vector;
        let d = self.inner.params().look.direction();
        let along = p.x * d[0] + p.y * d[1];
        let right = p.x * d[1] - p.y * d[0];
        self.truth.push((
            self.inner.now_s(),
            self.plane_m - along,
            self.lateral_m - (right - self.right0_m),
        ));
    }
}

impl Clock for Recorder<'_> {
    fn now_ns(&self) -> i64 {
        self.inner.now_ns()
    }
}

impl Robot for Recorder<'_> {
    fn step(&mut self, dt_ns: i64) -> hal::Result<i64> {
        let t = self.inner.step(dt_ns)?;
        self.record();
        Ok(t)
    }
    fn camera(&mut self) -> Option<&mut dyn Camera> {
        Some(self.inner)
    }
    fn actuator(&mut self) -> Option<&mut dyn Actuator> {
        Some(self.inner)
    }
    fn tactile(&mut self) -> Option<&mut dyn TactileSensor> {
        Some(self.inner)
    }
}

/// Motion settings for a camera looking `look` on the simulated base.
pub fn motion_for(look: Look) -> MotionParams {
    let [(f, fs), (l, ls)] = look.axes();
    MotionParams {
        forward: AxisMap::new(f, fs),
        lateral: Some(AxisMap::new(l, ls)),
        ..MotionParams::default()
    }
}

/// The robot of `template` with gain `b` looking `look`, and the position along the view
/// (world, m) of a plane `start_m` in front of its camera's start.
pub fn configured(template: &EvrParams, b: f64, look: Look, start_m: f64) -> (EvrParams, f64) {
    let params = EvrParams {
        gain_b: b,
        look,
        ..template.clone()
    };
    let cam0 = params.camera_start_world();
    let d = look.direction();
    let plane_m = cam0.x * d[0] + cam0.y * d[1] + start_m;
    (params, plane_m)
}
