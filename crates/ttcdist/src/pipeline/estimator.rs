//! [`Estimator`]: everything of Fig. 2.2 after the patch tracker — the streams on the
//! window's grid, one window solve per axis ((2.7) or (2.8)) and the Luenberger observer
//! (2.9).

use lk_tracker::Status;
use nalgebra::{Matrix3, SVector, Vector3};

use super::streams::{Ring, hold3, interp3};
use super::{Constraint, Estimate, EstimateMode, Feedback, PipelineParams};
use crate::bias::window::{Bounds, JointSolver, Sample};
use crate::bias::{BiasEstimation, BiasFilter};
use crate::constraints::{
    AxisSolution, WindowParams, WindowSolver, cumulative_integral_into, tau_effect_into,
};
use crate::error::check_finite;
use crate::gyro::GyroIntegrator;
use crate::homography::{self, Affine2, PhiSlant, SlantEstimator, SlantModel};
use crate::observer::Luenberger;
use crate::{Error, Result};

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
    /// fixed_from_camera at `t`.
    r: Matrix3<f64>,
    /// The bias corrections (gyro, accelerometer) applied when the sample was formed.
    used: [f64; 6],
}

/// The online bias estimation's state (issue 29; [`crate::bias`]).
#[derive(Debug, Clone)]
struct BiasState {
    filter: BiasFilter,
    joint: JointSolver,
    samples: Vec<Sample>,
    windows_seen: usize,
    /// The grid samples of the bias window (`bias_params.window_s`, at least the depth
    /// window).
    long: Ring<GridRec>,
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
    /// Online bias estimation, when enabled.
    bias: Option<BiasState>,
    /// Time of the last gyro sample (IMU-offset corrected).
    last_gyro_t: Option<f64>,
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
            // The joint solve reads the accelerometer; with efference copies the window
            // holds the control input instead, so there is nothing to separate biases by.
            bias: match (params.bias, params.feedback) {
                (BiasEstimation::None, _) | (_, Feedback::EfferenceCopy) => None,
                (BiasEstimation::Online, Feedback::MeasuredAcceleration) => {
                    let m = params.bias_window_samples().max(n);
                    Some(BiasState {
                        filter: BiasFilter::new(params.bias_params, params.initial_bias.as_ref()),
                        joint: JointSolver::new(m),
                        samples: Vec::with_capacity(m),
                        windows_seen: 0,
                        long: Ring::new(m),
                    })
                }
            },
            last_gyro_t: None,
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
        let t = t_s - self.params.imu_time_offset_s;
        let b = self.gyro_correction();
        self.gyro
            .push(t, [gyro_rps[0] - b.x, gyro_rps[1] - b.y, gyro_rps[2] - b.z])?;
        if let (Some(state), Some(t_prev)) = (self.bias.as_mut(), self.last_gyro_t) {
            let r = self.gyro.rotation_at(t).to_rotation_matrix();
            state.filter.track_rotation(t - t_prev, r.matrix(), &b);
        }
        self.last_gyro_t = Some(t);
        Ok(())
    }

    /// The gyro bias correction in use (zero without online estimation).
    fn gyro_correction(&self) -> Vector3<f64> {
        self.bias
            .as_ref()
            .map_or_else(Vector3::zeros, |s| s.filter.gyro_bias())
    }

    /// The accelerometer bias correction in use.
    fn accel_correction(&self) -> Vector3<f64> {
        match &self.bias {
            Some(s) if self.params.bias_params.accel => s.filter.accel_bias(),
            _ => Vector3::zeros(),
        }
    }

    /// The current IMU bias estimate (`None` without online estimation).
    pub fn imu_bias(&self) -> Option<crate::bias::ImuBiasEstimate> {
        self.bias.as_ref().map(|s| s.filter.estimate())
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
        let t_s = t_s - self.params.imu_time_offset_s;
        let mut f = Vector3::from(accel_mps2) - self.accel_correction();
        let lever = Vector3::from(self.params.imu_lever_arm_m);
        if lever != Vector3::zeros() {
            // Specific force at the camera: f_imu - alpha x r - w x (w x r), with the
            // rate's derivative over the last 5 ms of gyro samples.
            let w = self.gyro.rate_at(t_s);
            let alpha = (w - self.gyro.rate_at(t_s - 0.005)) / 0.005;
            f -= alpha.cross(&lever) + w.cross(&w.cross(&lever));
        }
        let r = self.gyro.rotation_at(t_s);
        let a = r * f;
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
        let eps = self.frame_drift();
        let camera_position = depth.map(|z| {
            let p = Vector3::new(-centre[0] * z, -centre[1] * z, -z);
            let p = p - eps.cross(&p);
            [p.x, p.y, p.z]
        });
        let q = embodied_core::so3::exp_quat(&(-eps)) * self.gyro.rotation_at(t_s);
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
            imu_bias: self.imu_bias(),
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
            let r = *self.gyro.rotation_at(t).to_rotation_matrix().matrix();
            let (bg, ba) = (self.gyro_correction(), self.accel_correction());
            let used = [bg.x, bg.y, bg.z, ba.x, ba.y, ba.z];
            let rec = GridRec {
                t,
                phi,
                f,
                a,
                r,
                used,
            };
            self.grid.push(rec);
            if let Some(state) = self.bias.as_mut() {
                state.long.push(rec);
            }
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
        self.update_bias(z0);
        let (ddz0, ddz1) = self.depth_acceleration(n, cur);
        self.observer.observe(h, z_obs, dz_obs, ddz0, ddz1);
        self.anchor = Some((z_obs, cur.phi[2]));
        self.mode = EstimateMode::Observed { axes: mask };
        true
    }

    /// Every `solve_every` windows: the joint least squares with the residual biases
    /// ([`crate::bias::window`]) on the window just solved, fused into the filter.
    fn update_bias(&mut self, z0: f64) {
        let Some(state) = self.bias.as_mut() else {
            return;
        };
        state.windows_seen += 1;
        if (state.windows_seen - 1) % self.params.bias_params.solve_every != 0 {
            return;
        }
        // The bias window: the longer ring once it holds more than the depth window and
        // the first windows have brought the residual biases down (the joint solve is
        // linear in them, and a long window with a large residual is far from linear).
        let src = if state.long.len() > self.grid.len()
            && state.filter.windows() >= self.params.bias_params.long_after_windows
        {
            &state.long.buf
        } else {
            &self.grid.buf
        };
        let first = src[0];
        let (c0, p0) = (self.centre0, first.phi[2]);
        // The depth at the bias window's start, carried from the depth window's by Phi.
        let z0 = z0 * p0 / self.grid.buf[0].phi[2];
        state.samples.clear();
        // The reference: the corrections in use now (those of the window's last sample),
        // the samples formed under earlier ones carrying the difference as `lag`; or,
        // without `exact_lag`, the window's mean correction and no lag.
        let exact = self.params.bias_params.exact_lag;
        let mut reference = [0.0; 6];
        if exact {
            reference = src[src.len() - 1].used;
        } else {
            for g in src {
                for (r, u) in reference.iter_mut().zip(g.used) {
                    *r += u / src.len() as f64;
                }
            }
        }
        for g in src {
            let mut lag = [0.0; 6];
            if exact {
                for (j, v) in lag.iter_mut().enumerate() {
                    *v = reference[j] - g.used[j];
                }
            }
            state.samples.push(Sample {
                q: [
                    (g.phi[0] + c0[0]) / p0,
                    (g.phi[1] + c0[1]) / p0,
                    g.phi[2] / p0,
                ],
                a: g.a,
                r: g.r,
                lag,
            });
        }
        let used = SVector::<f64, 6>::from(reference);
        let bounds = Bounds {
            gyro_std_rps: self.params.bias_params.max_std_gyro_rps,
            accel_std_mps2: self.params.bias_params.max_std_accel_mps2,
        };
        let n = state.samples.len();
        let t_end = self.grid.buf[self.grid.len() - 1].t;
        let sol = state.joint.solve(&state.samples, self.h_s, z0, &bounds);
        if let Some(w) = sol {
            let kappa = self.params.bias_params.information_scale
                * self.params.bias_params.solve_every as f64
                / (n.max(2) - 1) as f64;
            state.filter.update(t_end, &w, &used, kappa);
        }
    }

    /// The fixed frame's drift to undo in reported poses (zero unless `reframe`).
    fn frame_drift(&self) -> Vector3<f64> {
        match &self.bias {
            Some(s) if self.params.bias_params.reframe => s.filter.frame_drift(),
            _ => Vector3::zeros(),
        }
    }
}
