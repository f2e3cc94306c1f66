//! The whole chapter-2 pipeline (Fig. 2.2): gyro rotation -> rotation-compensated affine
//! patch tracking -> Phi and F -> sliding-window tau- or Phi-constraint per axis ->
//! Luenberger observer -> 3D position `X = x Z`.
//!
//! [`Estimator`] is everything after the tracker (it takes affine homographies, so a
//! caller with its own tracker or a geometric simulation can use it); [`Pipeline`] adds
//! the tracker.
//!
//! Timing: the window is a uniform grid of `rate_hz` (100 Hz) samples `t_k = k / rate_hz`
//! over the last `window_s` (2 s) seconds; every stream is linearly interpolated onto the
//! grid (controls are held: a command applies until the next one). A grid sample is
//! formed once frames, the frame-to-frame flow (stamped at frame midpoints) and the
//! acceleration (or control) streams reach its time; each grid sample runs one window
//! solve per axis (once the window is full) and one observer step. A frame between grid
//! samples reports the last observer state propagated by Phi to the frame time.

use std::collections::VecDeque;

use embodied_core::camera::Pinhole;
use embodied_core::image::GrayImage;
use lk_tracker::{Affine, PixelSelection, Rect, SolverParams, Status, Tracker, TrackerParams};
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use crate::constraints::{
    AxisSolution, WindowParams, WindowSolver, cumulative_integral_into, tau_effect_into,
};
use crate::error::check_finite;
use crate::gyro::GyroIntegrator;
use crate::homography::{self, Affine2, PhiSlant, SlantEstimator, SlantModel};
use crate::observer::Luenberger;
use crate::warp::RotatedAffine;
use crate::{Error, Result};

/// Which constraint estimates depth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Constraint {
    /// The Phi-constraint (Theorem 2.3.1, least squares (2.8)): Phi straight from the
    /// affine homography; unknowns `Z0, X'0_i, g_i`.
    Phi,
    /// The tau-constraint (Theorem 2.3.2, least squares (2.7)): frequency of contact F
    /// from `dA/dt A^-1`, Phi integrated from F; unknowns `Z0, g_i`.
    Tau,
}

/// What drives the constraint's right-hand side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Feedback {
    /// The accelerometer (specific force, rotated to the fixed frame by the gyro).
    MeasuredAcceleration,
    /// Efference copies: the control input `u` (commanded camera acceleration, embodied
    /// units) in place of the acceleration (Corollary 2.5.1).
    EfferenceCopy,
}

/// Parameters of [`Pipeline`] and [`Estimator`]; `Default` gives the dissertation's
/// values (section 2.6.1), except `phi_slant` (the slanted-plane reading of (2.3),
/// measured in docs/ttcdist.md; [`PhiSlant::FrontoParallel`] is the dissertation's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PipelineParams {
    /// Constraint: [`Constraint::Phi`].
    pub constraint: Constraint,
    /// Feedback: [`Feedback::MeasuredAcceleration`].
    pub feedback: Feedback,
    /// Pixels drawn from the patch per frame: 4000.
    pub patch_pixels: usize,
    /// Draw the patch pixels of largest gradient instead of an even subsample: `false`.
    pub largest_gradient: bool,
    /// Window length: 2 s.
    pub window_s: f64,
    /// Grid rate of the window: 100 Hz.
    pub rate_hz: f64,
    /// Excitation gate on the bias-corrected acceleration RMS: 2 m/s^2 (with efference
    /// copies the same number in effort units).
    pub excitation_threshold_mps2: f64,
    /// Luenberger gains `L = diag(2, 20)` (2.9).
    pub observer_gain: [f64; 2],
    /// Largest condition number of a window problem (2.9.3): 1e6.
    pub max_condition: f64,
    /// Recovery of F from `B` (2.5): fronto-parallel by default.
    pub slant: SlantModel,
    /// How Phi is read from `A` (2.3): [`PhiSlant::Planar`] by default (the plane's
    /// depth gradient estimated online); [`PhiSlant::FrontoParallel`] is (2.3) literally,
    /// the dissertation's reading, biased by 1.5-3 % on patches tilted by 0.15 rad
    /// (docs/ttcdist.md, issue 5). With `slant` fronto-parallel, `Planar` also removes
    /// the same plane's bias from the frequency of contact of the tau-constraint
    /// ([`homography::frequency_of_contact_slanted`]).
    pub phi_slant: PhiSlant,
    /// Tracker pyramid levels: 1.
    pub pyramid_levels: usize,
    /// Tracker Gauss-Newton iterations per frame: 30.
    pub max_iterations: usize,
    /// Span of the least-squares line through `ln Phi_33` on the grid that gives the
    /// smoothed depth rate `F_Z` used for dead reckoning and as the rate observation when
    /// no z-axis solution exists: 0.1 s (frame-to-frame differences of a noisy `A` are
    /// too noisy to feed the observer's rate gain of 20/s).
    pub rate_fit_s: f64,
}

impl Default for PipelineParams {
    fn default() -> Self {
        Self {
            constraint: Constraint::Phi,
            feedback: Feedback::MeasuredAcceleration,
            patch_pixels: 4000,
            largest_gradient: false,
            window_s: 2.0,
            rate_hz: 100.0,
            excitation_threshold_mps2: 2.0,
            observer_gain: [2.0, 20.0],
            max_condition: 1e6,
            slant: SlantModel::FrontoParallel,
            phi_slant: PhiSlant::Planar,
            pyramid_levels: 1,
            max_iterations: 30,
            rate_fit_s: 0.1,
        }
    }
}

impl PipelineParams {
    fn check(&self) -> Result<()> {
        let pos = |name: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(
                    name,
                    format!("must be positive and finite, got {v}"),
                ))
            }
        };
        pos("window_s", self.window_s)?;
        pos("rate_hz", self.rate_hz)?;
        pos("max_condition", self.max_condition)?;
        pos("rate_fit_s", self.rate_fit_s)?;
        if !(self.excitation_threshold_mps2.is_finite() && self.excitation_threshold_mps2 >= 0.0) {
            return Err(Error::invalid(
                "excitation_threshold_mps2",
                format!(
                    "must be finite and >= 0, got {}",
                    self.excitation_threshold_mps2
                ),
            ));
        }
        let n = (self.window_s * self.rate_hz).round();
        if n < 4.0 {
            return Err(Error::invalid(
                "window_s",
                format!(
                    "window_s * rate_hz must give at least 4 samples, got {n} ({} s at {} Hz)",
                    self.window_s, self.rate_hz
                ),
            ));
        }
        if self.patch_pixels < 16 {
            return Err(Error::invalid("patch_pixels", "at least 16 pixels"));
        }
        Ok(())
    }

    fn window_samples(&self) -> usize {
        (self.window_s * self.rate_hz).round() as usize + 1
    }
}

/// What the latest estimate is based on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum EstimateMode {
    /// No depth observation yet (the window is filling, or no axis has been excited).
    Waiting,
    /// The latest grid step observed depth from the axes in the bitmask (x = 1, y = 2,
    /// z = 4).
    Observed {
        /// Bitmask of the axes whose window solve passed the gate.
        axes: u8,
    },
    /// No axis excited in the latest window: depth dead-reckoned with Phi.
    DeadReckoning,
}

fn ser_status<S: serde::Serializer>(s: &Status, ser: S) -> std::result::Result<S::Ok, S::Error> {
    ser.serialize_str(s.as_str())
}

/// The pipeline's output for one frame.
#[derive(Debug, Clone, Serialize)]
pub struct Estimate {
    /// Frame time (s).
    pub t_s: f64,
    /// Camera position in the fixed frame (axes of the first frame's camera orientation,
    /// origin at the patch centre): `-X = -x Z^` (section 2.4.2), metres (embodied
    /// units with efference copies). `None` until the first depth observation.
    pub camera_position: Option<[f64; 3]>,
    /// Rotation fixed_from_camera integrated from the gyro, quaternion `[w, x, y, z]`.
    pub fixed_from_camera_wxyz: [f64; 4],
    /// Filtered depth `Z^` of the patch centre (same units as `camera_position`).
    pub depth: Option<f64>,
    /// Filtered depth rate `Z'^` (observer state).
    pub depth_rate: Option<f64>,
    /// What the estimate is based on.
    pub mode: EstimateMode,
    /// Tracker status of this frame.
    #[serde(serialize_with = "ser_status")]
    pub track: Status,
    /// Phi's third column for the patch centre relative to the first frame (2.2).
    pub phi: [f64; 3],
    /// Latest frequency of contact F (2.1) of the patch centre (1/s).
    pub frequency_of_contact: [f64; 3],
    /// The patch centre in the rotation-compensated frame (normalized coordinates).
    pub centre: [f64; 2],
    /// The latest window solutions per axis (`None`: gated out or ill posed).
    pub solutions: [Option<AxisSolution>; 3],
    /// Bias-corrected acceleration RMS per axis over the latest window (the excitation
    /// gate's measure; 0 until the window is full).
    pub excitation_mps2: [f64; 3],
    /// Latest gravity estimate per axis in the fixed frame (`g` of (2.8); with efference
    /// copies a constant input bias).
    pub gravity: [Option<f64>; 3],
}

/// A fixed-capacity FIFO (no allocation once full).
#[derive(Debug, Clone)]
struct Ring<T> {
    buf: VecDeque<T>,
    cap: usize,
}

impl<T: Copy> Ring<T> {
    fn new(cap: usize) -> Self {
        Self {
            buf: VecDeque::with_capacity(cap),
            cap,
        }
    }
    fn push(&mut self, v: T) {
        if self.buf.len() == self.cap {
            self.buf.pop_front();
        }
        self.buf.push_back(v);
    }
    fn len(&self) -> usize {
        self.buf.len()
    }
    fn back(&self) -> Option<&T> {
        self.buf.back()
    }
    fn is_full(&self) -> bool {
        self.buf.len() == self.cap
    }
}

/// Linear interpolation of a stamped 3-vector stream at `t` (held outside its range).
fn interp3(ring: &Ring<(f64, [f64; 3])>, t: f64) -> Option<[f64; 3]> {
    let n = ring.len();
    if n == 0 {
        return None;
    }
    let b = &ring.buf;
    if t >= b[n - 1].0 {
        return Some(b[n - 1].1);
    }
    if t <= b[0].0 {
        return Some(b[0].1);
    }
    let mut i = n - 1;
    while i > 0 && b[i - 1].0 > t {
        i -= 1;
    }
    let (t0, v0) = b[i - 1];
    let (t1, v1) = b[i];
    let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
    Some([
        v0[0] + w * (v1[0] - v0[0]),
        v0[1] + w * (v1[1] - v0[1]),
        v0[2] + w * (v1[2] - v0[2]),
    ])
}

/// Zero-order hold: the latest value stamped at or before `t` (zero before the first).
fn hold3(ring: &Ring<(f64, [f64; 3])>, t: f64) -> [f64; 3] {
    ring.buf
        .iter()
        .rev()
        .find(|(ts, _)| *ts <= t)
        .map_or([0.0; 3], |(_, v)| *v)
}

#[derive(Debug, Clone, Copy)]
struct FrameRec {
    t: f64,
    a: Affine2,
    phi: [f64; 3],
    centre: [f64; 2],
}

#[derive(Debug, Clone, Copy)]
struct GridRec {
    t: f64,
    phi: [f64; 3],
    f: [f64; 3],
    a: [f64; 3],
}

/// The estimator after the tracker: gyro, accelerometer/control and affine homographies
/// in, depth and position out (everything of Fig. 2.2 but the patch tracking).
#[derive(Debug, Clone)]
pub struct Estimator {
    params: PipelineParams,
    window: WindowParams,
    h_s: f64,
    n: usize,
    centre0: [f64; 2],
    gyro: GyroIntegrator,
    accel: Ring<(f64, [f64; 3])>,
    control: Ring<(f64, [f64; 3])>,
    frames: Ring<FrameRec>,
    flows: Ring<(f64, [f64; 3])>,
    grid: Ring<GridRec>,
    next_k: i64,
    solver: WindowSolver,
    cols: [Vec<f64>; 3],
    acc: [Vec<f64>; 3],
    fbuf: Vec<[f64; 3]>,
    scratch: Vec<f64>,
    observer: Luenberger,
    /// Grid time and Phi_33 of the observer state.
    obs_t: f64,
    obs_phi33: f64,
    gravity: [Option<f64>; 3],
    solutions: [Option<AxisSolution>; 3],
    excitation: [f64; 3],
    window_solved: bool,
    mode: EstimateMode,
    last_control_t: f64,
    /// Depth and Phi_33 of the last constraint observation (the dead-reckoning anchor).
    anchor: Option<(f64, f64)>,
    /// Smoothed F_Z at the latest grid sample.
    fz_smooth: f64,
    /// The plane's depth gradient for [`PhiSlant::Planar`].
    slant_estimator: SlantEstimator,
}

impl Estimator {
    /// An estimator whose fixed frame is the camera orientation at `t0_s` and whose
    /// fixated point is the patch centre `centre0` (normalized coordinates of the first
    /// frame).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for invalid parameters or non-finite inputs.
    pub fn new(t0_s: f64, centre0: [f64; 2], params: PipelineParams) -> Result<Self> {
        params.check()?;
        check_finite("centre0", &centre0)?;
        let n = params.window_samples();
        let h_s = 1.0 / params.rate_hz;
        let window = WindowParams {
            excitation_threshold_mps2: params.excitation_threshold_mps2,
            max_condition: params.max_condition,
        };
        let mut e = Self {
            window,
            h_s,
            n,
            centre0,
            gyro: GyroIntegrator::new(t0_s)?,
            accel: Ring::new(64),
            control: Ring::new(64),
            frames: Ring::new(8),
            flows: Ring::new(8),
            grid: Ring::new(n),
            next_k: (t0_s * params.rate_hz).ceil() as i64,
            solver: WindowSolver::new(n),
            cols: [vec![0.0; n], vec![0.0; n], vec![0.0; n]],
            acc: [vec![0.0; n], vec![0.0; n], vec![0.0; n]],
            fbuf: vec![[0.0; 3]; n],
            scratch: vec![0.0; 2 * n],
            observer: Luenberger::new(params.observer_gain)?,
            obs_t: t0_s,
            obs_phi33: 1.0,
            gravity: [None; 3],
            solutions: [None; 3],
            excitation: [0.0; 3],
            window_solved: false,
            mode: EstimateMode::Waiting,
            last_control_t: f64::NEG_INFINITY,
            anchor: None,
            fz_smooth: 0.0,
            slant_estimator: SlantEstimator::default(),
            params,
        };
        e.frames.push(FrameRec {
            t: t0_s,
            a: homography::IDENTITY,
            phi: [0.0, 0.0, 1.0],
            centre: centre0,
        });
        Ok(e)
    }

    /// The parameters.
    pub fn params(&self) -> &PipelineParams {
        &self.params
    }

    /// The outcome of the latest window: the bitmask of axes whose constraint observed
    /// depth (x = 1, y = 2, z = 4).
    ///
    /// # Errors
    /// [`Error::NotExcited`] with `axis = 3` (no axis) and the largest axis power when the
    /// window is full but no axis passed the gate and the well-posedness check;
    /// [`Error::InvalidArgument`] while the window is still filling.
    pub fn window_status(&self) -> Result<u8> {
        if !self.window_solved {
            return Err(Error::invalid(
                "window",
                format!(
                    "the {} s window is not full yet ({} of {} samples)",
                    self.params.window_s,
                    self.grid.len(),
                    self.n
                ),
            ));
        }
        let mut mask = 0u8;
        for (i, s) in self.solutions.iter().enumerate() {
            if s.is_some() {
                mask |= 1 << i;
            }
        }
        if mask == 0 {
            return Err(Error::NotExcited {
                axis: 3,
                power: self.excitation.iter().copied().fold(0.0, f64::max),
                threshold: self.params.excitation_threshold_mps2,
            });
        }
        Ok(mask)
    }

    /// The gyro integrator (`R(t)` = fixed_from_camera).
    pub fn gyro(&self) -> &GyroIntegrator {
        &self.gyro
    }

    /// Gyro sample (camera frame, rad/s).
    ///
    /// # Errors
    /// [`Error::TimeOrder`], [`Error::InvalidArgument`] for non-finite values.
    pub fn push_gyro(&mut self, t_s: f64, gyro_rps: [f64; 3]) -> Result<()> {
        self.gyro.push(t_s, gyro_rps)
    }

    /// Accelerometer sample (specific force, camera frame, m/s^2), rotated to the fixed
    /// frame with the gyro rotation at `t_s`: `a^m = R a_c^m`.
    ///
    /// # Errors
    /// [`Error::TimeOrder`], [`Error::InvalidArgument`] for non-finite values.
    pub fn push_accel(&mut self, t_s: f64, accel_mps2: [f64; 3]) -> Result<()> {
        check_finite(
            "accel sample",
            &[t_s, accel_mps2[0], accel_mps2[1], accel_mps2[2]],
        )?;
        if let Some((prev, _)) = self.accel.back() {
            if t_s < *prev {
                return Err(Error::TimeOrder {
                    stream: "accel",
                    t_s,
                    previous_s: *prev,
                });
            }
        }
        let r = self.gyro.rotation_at(t_s);
        let a = r * nalgebra::Vector3::from(accel_mps2);
        self.accel.push((t_s, [a.x, a.y, a.z]));
        Ok(())
    }

    /// Control input (efference copy), camera frame, embodied units; rotated like the
    /// acceleration and held until the next one.
    ///
    /// # Errors
    /// [`Error::TimeOrder`], [`Error::InvalidArgument`] for non-finite values.
    pub fn push_control(&mut self, t_s: f64, u: [f64; 3]) -> Result<()> {
        check_finite("control sample", &[t_s, u[0], u[1], u[2]])?;
        if t_s < self.last_control_t {
            return Err(Error::TimeOrder {
                stream: "control",
                t_s,
                previous_s: self.last_control_t,
            });
        }
        self.last_control_t = t_s;
        let r = self.gyro.rotation_at(t_s);
        let a = r * nalgebra::Vector3::from(u);
        self.control.push((t_s, [a.x, a.y, a.z]));
        Ok(())
    }

    /// A new affine homography `A` (normalized coordinates, first frame ->
    /// rotation-compensated frame at `t_s`, (2.3)) and the tracker status it came with.
    ///
    /// # Errors
    /// [`Error::TimeOrder`] for a frame not after the previous one,
    /// [`Error::InvalidArgument`] for a degenerate homography.
    pub fn push_affine(&mut self, t_s: f64, a: &Affine2, track: Status) -> Result<Estimate> {
        check_finite("affine homography", a.as_flattened())?;
        check_finite("frame time", &[t_s])?;
        let prev = *self
            .frames
            .back()
            .ok_or_else(|| Error::invalid("frames", "no first frame"))?;
        if t_s <= prev.t {
            return Err(Error::TimeOrder {
                stream: "frame",
                t_s,
                previous_s: prev.t,
            });
        }
        let mut slant_estimator = self.slant_estimator;
        let phi = match self.params.phi_slant {
            PhiSlant::FrontoParallel => homography::phi_from_affine(a, self.centre0)?,
            PhiSlant::Planar => {
                slant_estimator.push(a, self.centre0);
                homography::phi_from_affine_slanted(a, self.centre0, slant_estimator.q())?
            }
        };
        let b = homography::flow_matrix(&prev.a, a, t_s - prev.t)?;
        let mid_centre = [
            0.5 * (prev.centre[0] + phi.centre[0]),
            0.5 * (prev.centre[1] + phi.centre[1]),
        ];
        let f = match (self.params.phi_slant, self.params.slant) {
            (PhiSlant::Planar, SlantModel::FrontoParallel) => {
                let dt = t_s - prev.t;
                let velocity = [
                    (phi.centre[0] - prev.centre[0]) / dt,
                    (phi.centre[1] - prev.centre[1]) / dt,
                ];
                homography::frequency_of_contact_slanted(
                    &b,
                    mid_centre,
                    self.centre0,
                    velocity,
                    slant_estimator.q(),
                )
            }
            _ => homography::frequency_of_contact(&b, mid_centre, self.params.slant),
        };
        self.slant_estimator = slant_estimator;
        self.flows.push((0.5 * (prev.t + t_s), f));
        self.frames.push(FrameRec {
            t: t_s,
            a: *a,
            phi: phi.column,
            centre: phi.centre,
        });
        self.process_grid();
        Ok(self.estimate_at(t_s, track, phi.column, phi.centre, f))
    }

    fn estimate_at(
        &self,
        t_s: f64,
        track: Status,
        phi: [f64; 3],
        centre: [f64; 2],
        f: [f64; 3],
    ) -> Estimate {
        let depth = self.observer.z.map(|z| z * phi[2] / self.obs_phi33);
        let depth_rate = self.observer.z.map(|_| self.observer.dz);
        let camera_position = depth.map(|z| [-centre[0] * z, -centre[1] * z, -z]);
        let q = self.gyro.rotation_at(t_s);
        Estimate {
            t_s,
            camera_position,
            fixed_from_camera_wxyz: [q.w, q.i, q.j, q.k],
            depth,
            depth_rate,
            mode: self.mode,
            track,
            phi,
            frequency_of_contact: f,
            centre,
            solutions: self.solutions,
            excitation_mps2: self.excitation,
            gravity: self.gravity,
        }
    }

    fn frame_phi_at(&self, t: f64) -> [f64; 3] {
        let b = &self.frames.buf;
        let n = b.len();
        let mut i = n - 1;
        while i > 0 && b[i - 1].t > t {
            i -= 1;
        }
        if i == 0 {
            return b[0].phi;
        }
        let (f0, f1) = (&b[i - 1], &b[i]);
        let w = ((t - f0.t) / (f1.t - f0.t)).clamp(0.0, 1.0);
        [
            f0.phi[0] + w * (f1.phi[0] - f0.phi[0]),
            f0.phi[1] + w * (f1.phi[1] - f0.phi[1]),
            f0.phi[2] + w * (f1.phi[2] - f0.phi[2]),
        ]
    }

    fn process_grid(&mut self) {
        loop {
            let t = self.next_k as f64 / self.params.rate_hz;
            let Some(last_frame) = self.frames.back() else {
                return;
            };
            if t > last_frame.t {
                return;
            }
            let Some((last_flow_t, _)) = self.flows.back() else {
                return;
            };
            if t > *last_flow_t && self.params.constraint == Constraint::Tau {
                return;
            }
            let a = match self.params.feedback {
                Feedback::MeasuredAcceleration => {
                    match self.accel.back() {
                        Some((ta, _)) if *ta >= t => {}
                        _ => return,
                    }
                    match interp3(&self.accel, t) {
                        Some(a) => a,
                        None => return,
                    }
                }
                Feedback::EfferenceCopy => hold3(&self.control, t),
            };
            let phi = self.frame_phi_at(t);
            let f = interp3(&self.flows, t).unwrap_or([0.0; 3]);
            self.grid.push(GridRec { t, phi, f, a });
            self.next_k += 1;
            self.grid_step();
        }
    }

    /// Slope of the least-squares line through `ln Phi_33` over the last
    /// `rate_fit_s` of grid samples: the smoothed `F_Z = Z'/Z`.
    fn smoothed_fz(&self) -> f64 {
        let n = self.grid.len();
        let m = ((self.params.rate_fit_s * self.params.rate_hz).round() as usize + 1)
            .clamp(2, n.max(2));
        if n < 2 {
            return 0.0;
        }
        let m = m.min(n);
        let (mut st, mut sy, mut stt, mut sty) = (0.0, 0.0, 0.0, 0.0);
        for (j, g) in self.grid.buf.iter().skip(n - m).enumerate() {
            let t = j as f64 * self.h_s;
            let y = g.phi[2].ln();
            st += t;
            sy += y;
            stt += t * t;
            sty += t * y;
        }
        let mf = m as f64;
        let den = mf * stt - st * st;
        if den > 0.0 {
            (mf * sty - st * sy) / den
        } else {
            0.0
        }
    }

    fn grid_step(&mut self) {
        let n_now = self.grid.len();
        let Some(&cur) = self.grid.back() else {
            return;
        };
        self.fz_smooth = self.smoothed_fz();
        let mut observed = false;
        if self.grid.is_full() {
            observed = self.solve_window(&cur);
        }
        if !observed {
            // Dead reckoning (section 2.4.2): the last observed depth carried by Phi,
            // its rate by the smoothed F; the observer filters them like observations.
            if let Some((z_a, phi_a)) = self.anchor {
                let z_obs = z_a * cur.phi[2] / phi_a;
                let dz_obs = self.fz_smooth * z_obs;
                let (ddz0, ddz1) = self.depth_acceleration(n_now, &cur);
                self.observer.observe(self.h_s, z_obs, dz_obs, ddz0, ddz1);
                self.mode = EstimateMode::DeadReckoning;
            }
        }
        self.obs_t = cur.t;
        self.obs_phi33 = cur.phi[2];
    }

    /// The observer's input `Z'' = -(a_Z + g_Z)` at the previous and current grid sample
    /// (zero while gravity along z is unknown).
    fn depth_acceleration(&self, n_now: usize, cur: &GridRec) -> (f64, f64) {
        let prev_a = if n_now >= 2 {
            self.grid.buf[n_now - 2].a[2]
        } else {
            cur.a[2]
        };
        match self.gravity[2] {
            Some(g) => (-(prev_a + g), -(cur.a[2] + g)),
            None => (0.0, 0.0),
        }
    }

    /// Solves the window ending at `cur`; returns whether depth was observed.
    fn solve_window(&mut self, cur: &GridRec) -> bool {
        let n = self.n;
        let h = self.h_s;
        let first = self.grid.buf[0];
        for (k, g) in self.grid.buf.iter().enumerate() {
            for i in 0..3 {
                self.acc[i][k] = g.a[i];
            }
            self.fbuf[k] = g.f;
        }
        match self.params.constraint {
            Constraint::Phi => {
                for (k, g) in self.grid.buf.iter().enumerate() {
                    self.cols[0][k] = (g.phi[0] - first.phi[0]) / first.phi[2];
                    self.cols[1][k] = (g.phi[1] - first.phi[1]) / first.phi[2];
                    self.cols[2][k] = g.phi[2] / first.phi[2] - 1.0;
                }
            }
            Constraint::Tau => {
                for i in 0..3 {
                    tau_effect_into(
                        &self.fbuf[..n],
                        h,
                        i,
                        &mut self.scratch,
                        &mut self.cols[i][..n],
                    );
                }
            }
        }
        self.window_solved = true;
        for i in 0..3 {
            self.excitation[i] = crate::constraints::excitation_power(&self.acc[i][..n]);
        }
        let mut mask = 0u8;
        let mut z0_sum = 0.0;
        let mut count = 0usize;
        for i in 0..3 {
            let r = match self.params.constraint {
                Constraint::Phi => {
                    self.solver
                        .solve_phi(i, &self.cols[i][..n], &self.acc[i][..n], h, &self.window)
                }
                Constraint::Tau => self.solver.solve_tau(
                    i,
                    &self.cols[i][..n],
                    first.f[i],
                    &self.acc[i][..n],
                    h,
                    &self.window,
                ),
            };
            match r {
                Ok(sol) if sol.z0.is_finite() && sol.z0 > 0.0 => {
                    mask |= 1 << i;
                    z0_sum += sol.z0;
                    count += 1;
                    self.gravity[i] = Some(sol.g);
                    self.solutions[i] = Some(sol);
                }
                _ => self.solutions[i] = None,
            }
        }
        if count == 0 {
            return false;
        }
        let z0 = z0_sum / count as f64;
        let ratio = cur.phi[2] / first.phi[2];
        let z_obs = z0 * ratio;
        // Depth rate at the window end from the z row of the constraint with the mean Z0
        // known: Z'(T) = Z'0 - g_z T - int a_z, fitted over the whole window (needs no z
        // excitation, no lag). Falls back to the smoothed F_Z Z on a degenerate window.
        let t_end = (n - 1) as f64 * h;
        let (col, rest) = self.scratch.split_at_mut(n);
        for (k, c) in col.iter_mut().enumerate() {
            *c = match self.params.constraint {
                Constraint::Phi => self.cols[2][k],
                Constraint::Tau => self.cols[2][k] + k as f64 * h * first.f[2],
            };
        }
        let fit = self
            .solver
            .solve_rate_known_depth(col, z0, &self.acc[2][..n], h, &self.window);
        let dz_obs = match fit {
            Ok((dz0, g)) if dz0.is_finite() && g.is_finite() => {
                self.gravity[2] = Some(g);
                cumulative_integral_into(&self.acc[2][..n], h, &mut rest[..n]);
                dz0 - g * t_end - rest[n - 1]
            }
            _ => self.fz_smooth * z_obs,
        };
        let (ddz0, ddz1) = self.depth_acceleration(n, cur);
        self.observer.observe(h, z_obs, dz_obs, ddz0, ddz1);
        self.anchor = Some((z_obs, cur.phi[2]));
        self.mode = EstimateMode::Observed { axes: mask };
        true
    }
}

/// The full pipeline: gyro-compensated affine patch tracking and [`Estimator`].
#[derive(Debug, Clone)]
pub struct Pipeline {
    camera: Pinhole,
    tracker: Tracker<RotatedAffine>,
    estimator: Estimator,
    k: Matrix3<f64>,
    k_inv: Matrix3<f64>,
    /// The last two tracked affines (pixels) with their times, for the constant-velocity
    /// prediction of the next one (equal entries: no velocity known).
    last: [(f64, Affine2); 2],
    /// The rotation homography `H` of the last good frame (with `last[1]`).
    last_h: Matrix3<f64>,
    /// Running mean of the tracker's final loss over accepted frames (0: none yet).
    loss_ema: f64,
    /// Frames rejected in a row for their loss alone (after [`MAX_LOSS_REJECTIONS`] the
    /// next one is accepted, so a lasting change of appearance cannot lock the tracker).
    loss_rejections: usize,
    tracked: usize,
}

/// Consecutive frames rejected for a high loss before one is accepted anyway.
const MAX_LOSS_REJECTIONS: usize = 3;

/// A tracked affine is rejected when its loss exceeds this multiple of the running mean.
const LOSS_RATIO_RETRY: f64 = 3.0;
/// Largest accepted frame-to-frame area change of the patch (ratio of determinants).
const MAX_AREA_RATIO: f64 = 1.5;

/// `det` of an affine's linear part.
fn affine_det(a: &Affine2) -> f64 {
    a[0][0] * a[1][1] - a[0][1] * a[1][0]
}

/// The affine through three point correspondences `src[i] -> dst[i]` (`None` when the
/// source points are collinear).
fn affine_from_3(src: &[[f64; 2]; 3], dst: &[[f64; 2]; 3]) -> Option<Affine2> {
    let m = Matrix3::new(
        src[0][0], src[0][1], 1.0, src[1][0], src[1][1], 1.0, src[2][0], src[2][1], 1.0,
    );
    let inv = m.try_inverse()?;
    let mut out = [[0.0; 3]; 2];
    for (r, row) in out.iter_mut().enumerate() {
        let b = nalgebra::Vector3::new(dst[0][r], dst[1][r], dst[2][r]);
        let x = inv * b;
        *row = [x[0], x[1], x[2]];
    }
    out.as_flattened()
        .iter()
        .all(|v| v.is_finite())
        .then_some(out)
}

impl Pipeline {
    /// `camera`: pinhole intrinsics of the (undistorted) images; `patch`: the fixated
    /// planar patch's rectangle in `first_frame` (pixels), taken at `t_s`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for invalid parameters, [`Error::Tracker`] when the
    /// patch is outside the image or lacks texture.
    pub fn new(
        camera: Pinhole,
        first_frame: &GrayImage,
        t_s: f64,
        patch: Rect,
        params: PipelineParams,
    ) -> Result<Self> {
        params.check()?;
        let selection = if params.largest_gradient {
            PixelSelection::LargestGradient(params.patch_pixels)
        } else {
            PixelSelection::Subsample(params.patch_pixels)
        };
        let tracker_params = TrackerParams {
            solver: SolverParams {
                selection,
                max_iterations: params.max_iterations,
                ..SolverParams::default()
            },
            pyramid_levels: params.pyramid_levels,
            reset_every: None,
            finest_selection: None,
        };
        let tracker = Tracker::new(first_frame, patch, (), tracker_params)?;
        if let Some(s) = tracker.solver(0) {
            if !s.template_info().textured {
                return Err(Error::Tracking {
                    t_s,
                    status: Status::InsufficientTexture,
                });
            }
        }
        let c = patch.corners();
        let centre_px = [
            0.25 * (c[0][0] + c[1][0] + c[2][0] + c[3][0]),
            0.25 * (c[0][1] + c[1][1] + c[2][1] + c[3][1]),
        ];
        let centre0 = [
            (centre_px[0] - camera.cx()) / camera.fx(),
            (centre_px[1] - camera.cy()) / camera.fy(),
        ];
        let estimator = Estimator::new(t_s, centre0, params)?;
        Ok(Self {
            camera,
            tracker,
            estimator,
            k: camera.k_matrix(),
            k_inv: camera.k_inv_matrix(),
            last: [(t_s, homography::IDENTITY); 2],
            last_h: Matrix3::identity(),
            loss_ema: 0.0,
            loss_rejections: 0,
            tracked: 0,
        })
    }

    /// The estimator behind the tracker.
    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }

    /// The camera.
    pub fn camera(&self) -> &Pinhole {
        &self.camera
    }

    /// Gyro sample, camera frame (x right, y down, z forward), rad/s. Samples arrive in
    /// time order, interleaved with frames; a frame at `t` uses the samples up to `t`.
    ///
    /// # Errors
    /// As [`Estimator::push_gyro`].
    pub fn push_gyro(&mut self, t_s: f64, gyro_rps: [f64; 3]) -> Result<()> {
        self.estimator.push_gyro(t_s, gyro_rps)
    }

    /// Accelerometer sample (specific force, camera frame, m/s^2, gravity included as an
    /// IMU measures it).
    ///
    /// # Errors
    /// As [`Estimator::push_accel`].
    pub fn push_accel(&mut self, t_s: f64, accel_mps2: [f64; 3]) -> Result<()> {
        self.estimator.push_accel(t_s, accel_mps2)
    }

    /// Control input (efference copy), same frame as acceleration, embodied units; used
    /// when `params.feedback == EfferenceCopy`.
    ///
    /// # Errors
    /// As [`Estimator::push_control`].
    pub fn push_control(&mut self, t_s: f64, u: [f64; 3]) -> Result<()> {
        self.estimator.push_control(t_s, u)
    }

    /// A new frame: tracks the patch and updates the estimate.
    ///
    /// The tracker is warm-started from the last two affines extrapolated to `t_s` at
    /// constant velocity, composed with the gyro rotation at `t_s`. When that attempt
    /// fails, flips or shrinks/grows the patch implausibly, or ends with a loss well above
    /// the running mean (a false convergence outside the basin of attraction), it is
    /// retried from the "patch still in the image" prediction `H^-1 H_prev A_prev` (a
    /// fixating camera), and the better valid result is kept. A frame whose attempts all
    /// fail, or whose best loss is still above that bound (at most
    /// 3 frames in a row), is not used: the tracker and the prediction are reset to the last good
    /// affine (without velocity), so one bad frame never poisons the next.
    ///
    /// # Errors
    /// [`Error::Tracking`] when the tracker loses the patch (the frame is not used; the
    /// pipeline stays usable), [`Error::TimeOrder`], [`Error::Tracker`].
    pub fn push_frame(&mut self, t_s: f64, image: &GrayImage) -> Result<Estimate> {
        let prev_t = self.last[1].0;
        if t_s <= prev_t {
            return Err(Error::TimeOrder {
                stream: "frame",
                t_s,
                previous_s: prev_t,
            });
        }
        let q = self.estimator.gyro.rotation_at(t_s);
        let r = q.to_rotation_matrix();
        let h = self.k * r.matrix().transpose() * self.k_inv;
        let [(t0, a0), (t1, a1)] = self.last;
        let mut pred = a1;
        if t1 > t0 {
            let w = (t_s - t1) / (t1 - t0);
            for r in 0..2 {
                for c in 0..3 {
                    pred[r][c] = a1[r][c] + w * (a1[r][c] - a0[r][c]);
                }
            }
        }
        let first = self.attempt(h, &pred, image)?;
        let suspicious = match &first {
            Ok((_, loss, _)) => self.loss_ema <= 0.0 || *loss > LOSS_RATIO_RETRY * self.loss_ema,
            Err(_) => true,
        };
        let mut best = first;
        if suspicious {
            if let Some(still) = self.static_prediction(&h) {
                let second = self.attempt(h, &still, image)?;
                best = match (best, second) {
                    (Ok(a), Ok(b)) => Ok(if b.1 < a.1 { b } else { a }),
                    (Ok(a), Err(_)) => Ok(a),
                    (Err(_), Ok(b)) => Ok(b),
                    (Err(e), Err(_)) => Err(e),
                };
            }
        }
        let best = match best {
            Ok((_, loss, _))
                if self.loss_ema > 0.0
                    && loss > LOSS_RATIO_RETRY * self.loss_ema
                    && self.loss_rejections < MAX_LOSS_REJECTIONS =>
            {
                self.loss_rejections += 1;
                Err(Status::Diverged)
            }
            other => other,
        };
        let (rows, loss, status) = match best {
            Ok(v) => v,
            Err(status) => {
                self.reset_to_last_good(h, t1, a1)?;
                return Err(Error::Tracking { t_s, status });
            }
        };
        let a_n = homography::normalize_affine(&self.camera, &rows);
        let est = match self.estimator.push_affine(t_s, &a_n, status) {
            Ok(est) => est,
            Err(e) => {
                self.reset_to_last_good(h, t1, a1)?;
                return Err(e);
            }
        };
        let affine = Affine::from_rows(rows)?;
        self.tracker.set_estimate(RotatedAffine::new(h, affine))?;
        self.last = [self.last[1], (t_s, rows)];
        self.last_h = h;
        self.loss_ema = if self.loss_ema > 0.0 {
            0.9 * self.loss_ema + 0.1 * loss
        } else {
            loss
        };
        self.loss_rejections = 0;
        self.tracked += 1;
        Ok(est)
    }

    /// One tracking attempt from `pred`: the affine rows, final loss and status of a
    /// plausible result, or the reason it was rejected (the tracker's estimate is left
    /// for the caller to set).
    #[allow(clippy::type_complexity)]
    fn attempt(
        &mut self,
        h: Matrix3<f64>,
        pred: &Affine2,
        image: &GrayImage,
    ) -> Result<std::result::Result<(Affine2, f64, Status), Status>> {
        let Ok(affine) = Affine::from_rows(*pred) else {
            return Ok(Err(Status::Diverged));
        };
        self.tracker.set_estimate(RotatedAffine::new(h, affine))?;
        let (w, info) = self.tracker.track(image)?;
        if !info.status.is_usable() {
            return Ok(Err(info.status));
        }
        let rows = w.affine.rows();
        let det = affine_det(&rows);
        let det_prev = affine_det(&self.last[1].1);
        let plausible = det.is_finite()
            && det > 0.0
            && det_prev > 0.0
            && (det / det_prev) < MAX_AREA_RATIO
            && (det_prev / det) < MAX_AREA_RATIO
            && info.loss.is_finite();
        if !plausible {
            return Ok(Err(Status::Diverged));
        }
        Ok(Ok((rows, info.loss, info.status)))
    }

    /// The affine that keeps the patch where it was in the last good image under the new
    /// rotation: the affine fit of `H^-1 H_prev A_prev` at three patch corners.
    fn static_prediction(&self, h: &Matrix3<f64>) -> Option<Affine2> {
        let h_inv = h.try_inverse()?;
        let m = h_inv * self.last_h;
        let a = self.last[1].1;
        let c = self.tracker.rect().corners();
        let src = [c[0], c[1], c[3]];
        let mut dst = [[0.0; 2]; 3];
        for (d, p) in dst.iter_mut().zip(&src) {
            let x = homography::apply(&a, *p);
            let v = m * nalgebra::Vector3::new(x[0], x[1], 1.0);
            if !(v.z.is_finite() && v.z > 0.0) {
                return None;
            }
            *d = [v.x / v.z, v.y / v.z];
        }
        affine_from_3(&src, &dst)
    }

    /// After a rejected frame: the tracker back on the last good affine (under the new
    /// rotation) and no velocity for the next prediction.
    fn reset_to_last_good(&mut self, h: Matrix3<f64>, t1: f64, a1: Affine2) -> Result<()> {
        self.last = [(t1, a1), (t1, a1)];
        let affine = Affine::from_rows(a1).unwrap_or(self.tracker.estimate().affine);
        self.tracker.set_estimate(RotatedAffine::new(h, affine))?;
        Ok(())
    }
}
