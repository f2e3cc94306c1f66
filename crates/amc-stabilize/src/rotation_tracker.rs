//! The rotation estimate of Algorithm 1 (5.5, 5.6) behind one interface, for a global- or
//! a rolling-shutter camera.
//!
//! - [`RotationTracker::Global`]: Algorithm 1's warp, `lk_tracker::Rotation`, with the
//!   tracker's own template replacement every `N_track` frames.
//! - [`RotationTracker::Rolling`] (`StabilizerParams::rolling_shutter_readout_s > 0`,
//!   not in the dissertation): `lk_tracker::RollingRotation`, the middle-row rotation plus
//!   the angular velocity during the readout. Every `N_track` frames the template is
//!   replaced by the tracked frame re-rendered as a global-shutter frame at its middle time
//!   (`RollingGeometry::global_shutter_into` with the velocity just estimated), so the
//!   orientations refer to the middle rows, as the ground truth of the synthetic benchmark.
//!
//!   The first frame's own readout velocity cannot be seen from frame pairs (to first
//!   order only the difference of two frames' velocities shows), so it stays in the first
//!   template, and in every template re-rendered after it, as the same distortion (fixed
//!   in frame-0 coordinates): the solver's velocities are offset by it, the rotations
//!   are not. The reported velocities add the offset `R_j0 b_0`, estimated from the
//!   orientations themselves: the mean angular velocity between two frames,
//!   `log(R_0,j-1^T R_0j) / dt`, must equal the mean of the two frames' readout
//!   velocities (trapezoid); `b_0` is the running mean of the difference (the last
//!   [`BIAS_WINDOW`] frames at most). Feeding the offset back into the re-rendered
//!   templates was tried: it removes the offset from the templates but adds the
//!   estimate's noise to them, and the frame-to-frame rotation error rose from 0.069° to
//!   0.093° (`tests/rolling_shutter.rs`).

use embodied_core::image::GrayImage;
use embodied_core::so3;
use lk_tracker::{
    Info, Rect, RollingGeometry, RollingRotation, Rotation, Tracker, TrackerParams, Warp,
};
use nalgebra::{Rotation3, Vector3};

use crate::Result;

/// Frames of the running mean of the readout-velocity offset (module docs): the mean of
/// all frames so far, then an exponential average over this many (4 s at 60 fps).
pub(crate) const BIAS_WINDOW: f64 = 240.0;

/// A rotation tracker of either shutter (module docs).
// One per stabilizer, never moved in a hot loop: boxing would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub(crate) enum RotationTracker {
    /// Global shutter: Algorithm 1.
    Global(Tracker<Rotation>),
    /// Rolling shutter.
    Rolling {
        tracker: Tracker<RollingRotation>,
        geometry: RollingGeometry,
        /// Replace the template every this many frames (`N_track`).
        n_track: usize,
        /// The re-rendered template.
        template: GrayImage,
        /// Readout time over frame period (`T / dt`): rad/s * dt -> rad per readout.
        readout_over_dt: f64,
        /// The first template's readout velocity, frame-0 coordinates (rad per readout),
        /// and the frames averaged into it.
        bias: (Vector3<f64>, f64),
        /// `R_0,j-1` and the readout velocity reported for frame `j - 1`.
        last: Option<(Rotation3<f64>, Vector3<f64>)>,
    },
}

impl RotationTracker {
    /// A tracker with `first` as the template. `rolling`: the readout geometry of a
    /// rolling-shutter camera (the first template is used as it is: its own readout
    /// stays in the orientations as a constant offset).
    pub(crate) fn new(
        first: &GrayImage,
        rect: Rect,
        camera: embodied_core::camera::Pinhole,
        params: TrackerParams,
        rolling: Option<(RollingGeometry, f64)>,
    ) -> Result<Self> {
        Ok(match rolling {
            None => Self::Global(Tracker::new(first, rect, camera, params)?),
            Some((geometry, readout_over_dt)) => {
                let n_track = params.reset_every.unwrap_or(usize::MAX);
                let params = TrackerParams {
                    reset_every: None,
                    ..params
                };
                Self::Rolling {
                    tracker: Tracker::new(first, rect, geometry.clone(), params)?,
                    geometry,
                    n_track,
                    template: first.clone(),
                    readout_over_dt,
                    bias: (Vector3::zeros(), 0.0),
                    last: None,
                }
            }
        })
    }

    /// See `lk_tracker::Tracker::set_coarse_step_tol_px`.
    pub(crate) fn set_coarse_step_tol_px(&mut self, tol: f64) -> Result<()> {
        match self {
            Self::Global(t) => t.set_coarse_step_tol_px(tol)?,
            Self::Rolling { tracker, .. } => tracker.set_coarse_step_tol_px(tol)?,
        }
        Ok(())
    }

    /// `R_jk`, the current estimate (image_from_template), and the readout velocity (rad
    /// per readout, zero for a global shutter).
    pub(crate) fn estimate(&self) -> (Rotation3<f64>, Vector3<f64>) {
        match self {
            Self::Global(t) => (*t.estimate().rotation(), Vector3::zeros()),
            Self::Rolling { tracker, .. } => {
                let e = tracker.estimate();
                (*e.rotation(), *e.omega_per_readout())
            }
        }
    }

    /// The readout velocity of the last tracked frame (rad per readout, camera frame;
    /// zero for a global shutter), with the first frame's offset removed (module docs).
    pub(crate) fn readout_velocity(&self) -> Vector3<f64> {
        match self {
            Self::Global(_) => Vector3::zeros(),
            Self::Rolling { last, .. } => last.map_or(Vector3::zeros(), |(_, w)| w),
        }
    }

    /// `R_k0`, the current template's orientation relative to the first.
    pub(crate) fn template_from_first(&self) -> Rotation3<f64> {
        match self {
            Self::Global(t) => *t.template_from_first().rotation(),
            Self::Rolling { tracker, .. } => *tracker.template_from_first().rotation(),
        }
    }

    /// Replaces the estimate (the next solve's start).
    pub(crate) fn set_estimate(&mut self, r: &Rotation3<f64>, omega: &Vector3<f64>) -> Result<()> {
        match self {
            Self::Global(t) => {
                let w = Rotation::from_rotation(t.estimate().camera(), r)?;
                t.set_estimate(w)?;
            }
            Self::Rolling {
                tracker, geometry, ..
            } => {
                tracker.set_estimate(RollingRotation::new(geometry.clone(), *r, *omega)?)?;
            }
        }
        Ok(())
    }

    /// Aligns `image` to the template (5.5, 5.6) and replaces the template every
    /// `N_track` frames when the solve was usable.
    pub(crate) fn track(&mut self, image: &GrayImage) -> Result<Info> {
        match self {
            Self::Global(t) => Ok(t.track(image)?.1),
            Self::Rolling {
                tracker,
                geometry,
                n_track,
                template,
                readout_over_dt,
                bias,
                last,
            } => {
                let (_, info) = tracker.track(image)?;
                if !info.status.is_usable() {
                    *last = None;
                    return Ok(info);
                }
                let est = tracker.estimate();
                let raw = *est.omega_per_readout();
                let r_0j = (est.rotation() * tracker.template_from_first().rotation()).inverse();
                // The first template's offset, on the image side.
                let (b0, n) = *bias;
                let omega = raw + r_0j.inverse() * b0;
                if let Some((r_prev, w_prev)) = last.as_ref() {
                    let mean = so3::log(&(r_prev.inverse() * r_0j)) * *readout_over_dt;
                    let gain = 1.0 / (n + 1.0).min(BIAS_WINDOW);
                    *bias = (b0 + r_0j * (mean - 0.5 * (w_prev + omega)) * gain, n + 1.0);
                }
                *last = Some((r_0j, omega));
                if tracker.frames_since_reset() >= *n_track {
                    let omega = raw;
                    geometry.global_shutter_into(image, &omega, template)?;
                    tracker.rebase(template)?;
                    // The next frame starts from the last readout velocity.
                    tracker.set_estimate(RollingRotation::new(
                        geometry.clone(),
                        Rotation3::identity(),
                        omega,
                    )?)?;
                }
                Ok(info)
            }
        }
    }

    /// Gauss–Newton iterations of the last solve per level.
    pub(crate) fn level_iterations(&self) -> &[usize] {
        match self {
            Self::Global(t) => t.level_iterations(),
            Self::Rolling { tracker, .. } => tracker.level_iterations(),
        }
    }

    /// Passes of the last solve per level.
    pub(crate) fn level_passes(&self) -> &[usize] {
        match self {
            Self::Global(t) => t.level_passes(),
            Self::Rolling { tracker, .. } => tracker.level_passes(),
        }
    }

    /// Template pixels per level (level 0 first).
    pub(crate) fn level_pixels(&self) -> Vec<usize> {
        fn pixels<W: Warp>(t: &Tracker<W>) -> Vec<usize> {
            (0..t.params().pyramid_levels)
                .filter_map(|l| t.solver(l).map(|s| s.template_info().num_pixels))
                .collect()
        }
        match self {
            Self::Global(t) => pixels(t),
            Self::Rolling { tracker, .. } => pixels(tracker),
        }
    }
}
