//! Parameters of the chapter-2 pipeline and the choices it offers.

use embodied_core::check::positive;
use serde::{Deserialize, Serialize};

use crate::bias::{BiasEstimation, BiasParams, InitialBias};
use crate::homography::{PhiSlant, SlantModel};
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

/// Parameters of [`Pipeline`](super::Pipeline) and [`Estimator`](super::Estimator);
/// `Default` gives the dissertation's values (section 2.6.1), except `phi_slant`, which is
/// ours: the slanted-plane reading of (2.3), because a real patch is rarely
/// fronto-parallel ([`PhiSlant::FrontoParallel`] is the dissertation's).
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
    /// the dissertation's reading, biased by `sqrt(1 + q . delta)` on a tilted patch.
    /// With `slant` fronto-parallel, `Planar` also removes the same plane's bias from the
    /// frequency of contact of the tau-constraint
    /// ([`frequency_of_contact_slanted`](crate::homography::frequency_of_contact_slanted)).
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
    /// IMU bias estimation: [`BiasEstimation::Online`] (ours, issue 29);
    /// [`BiasEstimation::None`] is the dissertation's estimator. Online applies with
    /// [`Feedback::MeasuredAcceleration`] only: with efference copies the window has no
    /// accelerometer to separate the biases by, and none are estimated.
    pub bias: BiasEstimation,
    /// Settings of the online bias estimation.
    pub bias_params: BiasParams,
    /// A starting bias estimate (e.g. [`crate::bias::Standstill`]'s): `None`.
    pub initial_bias: Option<InitialBias>,
    /// IMU stamps lag the motion they measure by this much (s): a sample stamped `s`
    /// is used at `s - imu_time_offset_s`. 0.
    pub imu_time_offset_s: f64,
    /// The IMU origin in the camera frame (m): the accelerometer's lever-arm terms
    /// `alpha x r + w x (w x r)` are removed with the gyro's rate and its derivative.
    /// Zero.
    pub imu_lever_arm_m: [f64; 3],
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
            bias: BiasEstimation::Online,
            bias_params: BiasParams::default(),
            initial_bias: None,
            imu_time_offset_s: 0.0,
            imu_lever_arm_m: [0.0; 3],
        }
    }
}

impl PipelineParams {
    pub(crate) fn check(&self) -> Result<()> {
        positive("window_s", self.window_s)?;
        positive("rate_hz", self.rate_hz)?;
        positive("max_condition", self.max_condition)?;
        positive("rate_fit_s", self.rate_fit_s)?;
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
        if !(self.imu_time_offset_s.is_finite()
            && self.imu_lever_arm_m.iter().all(|v| v.is_finite()))
        {
            return Err(Error::invalid(
                "imu_time_offset_s/imu_lever_arm_m",
                "must be finite",
            ));
        }
        if self.bias_params.solve_every == 0 {
            return Err(Error::invalid("bias_params.solve_every", "at least 1"));
        }
        positive("bias_params.forget_s", self.bias_params.forget_s)?;
        positive("bias_params.window_s", self.bias_params.window_s)?;
        positive(
            "bias_params.prior_gyro_rps",
            self.bias_params.prior_gyro_rps,
        )?;
        positive(
            "bias_params.prior_accel_mps2",
            self.bias_params.prior_accel_mps2,
        )?;
        if self.patch_pixels < 16 {
            return Err(Error::invalid("patch_pixels", "at least 16 pixels"));
        }
        Ok(())
    }

    pub(crate) fn window_samples(&self) -> usize {
        (self.window_s * self.rate_hz).round() as usize + 1
    }

    /// Grid samples of the bias window.
    pub(crate) fn bias_window_samples(&self) -> usize {
        (self.bias_params.window_s * self.rate_hz).round() as usize + 1
    }
}
