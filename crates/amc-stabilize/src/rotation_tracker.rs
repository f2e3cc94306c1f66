//! The rotation estimate of Algorithm 1 (5.5, 5.6) behind one interface, for a global- or
//! a rolling-shutter camera.
//!
//! - [`RotationTracker::Global`]: Algorithm 1's warp, `lk_tracker::Rotation`, with the
//!   tracker's own template replacement every `N_track` frames.
//! - [`RotationTracker::Rolling`] (`StabilizerParams::rolling_shutter_readout_s > 0`,
//!   not in the dissertation): `lk_tracker::RollingRotation`, the middle-row rotation plus
//!   the angular velocity during the readout, so the orientations refer to the frames'
//!   middle rows (the ground truth of the synthetic benchmark). The templates are the
//!   tracked frames as they are, rolling shutter and all, replaced every `N_track` frames
//!   like Algorithm 1's. To first order in the readout rotations only the difference of
//!   two frames' velocities distorts one against the other, so the solver's velocity is
//!   relative to the template's: `w_solver = w_j - R_jk w_k`.
//!
//!   The templates are not re-rendered as global-shutter frames: the velocity estimate
//!   also absorbs translation parallax, and a re-rendered template would carry that error
//!   to the next `N_track` frames (the measurement is in `docs/results/amc-stabilize/`).
//!
//!   The reported velocity is `w_j = w_solver + R_jk c`, `c` the estimate of the
//!   template's own velocity: at a template replacement `c <- w_j` of the new template's
//!   frame, and for every pair of consecutive frames `c` is pulled (gain
//!   [`VELOCITY_GAIN`]) towards agreement with the orientations: the mean angular velocity
//!   between two frames, `log(R_0,j-1^T R_0j) / dt`, must equal the mean of the two
//!   frames' readout velocities (trapezoid). This also finds the first frame's velocity,
//!   which no frame pair shows.

use embodied_core::image::GrayImage;
use embodied_core::so3;
use lk_tracker::{
    Info, Rect, RollingGeometry, RollingRotation, Rotation, Tracker, TrackerParams, Warp,
};
use nalgebra::{Rotation3, Vector3};

use crate::Result;

/// Gain per frame pair of the template-velocity correction (module docs).
pub(crate) const VELOCITY_GAIN: f64 = 0.2;

/// A rotation tracker of either shutter (module docs).
// One per stabilizer, never moved in a hot loop: boxing would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
pub(crate) enum RotationTracker {
    /// Global shutter: Algorithm 1.
    Global(Tracker<Rotation>),
    /// Rolling shutter.
    Rolling {
        /// Replaces its template every `N_track` frames.
        tracker: Tracker<RollingRotation>,
        /// Readout time over frame period (`T / dt`): rad/s * dt -> rad per readout.
        readout_over_dt: f64,
        /// `c`, the current template's own readout velocity (rad per readout, template
        /// frame).
        template_velocity: Vector3<f64>,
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
            Some((geometry, readout_over_dt)) => Self::Rolling {
                tracker: Tracker::new(first, rect, geometry, params)?,
                readout_over_dt,
                template_velocity: Vector3::zeros(),
                last: None,
            },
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
    /// zero for a global shutter): the solver's relative velocity plus the template's
    /// (module docs).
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
            Self::Rolling { tracker, .. } => {
                let geometry = tracker.estimate().geometry().clone();
                tracker.set_estimate(RollingRotation::new(geometry, *r, *omega)?)?;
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
                readout_over_dt,
                template_velocity,
                last,
            } => {
                let (w, info) = tracker.track(image)?;
                if !info.status.is_usable() {
                    *last = None;
                    return Ok(info);
                }
                // `w` is this frame's solve, R_jk; after a template replacement the tracker
                // already holds the next template (estimate identity, template_from_first
                // = R_j0).
                let rebased = tracker.frames_since_reset() == 0;
                let r_jk = *w.rotation();
                let r_j0 = if rebased {
                    *tracker.template_from_first().rotation()
                } else {
                    r_jk * tracker.template_from_first().rotation()
                };
                let r_0j = r_j0.inverse();
                let mut omega = w.omega_per_readout() + r_jk * *template_velocity;
                if let Some((r_prev, w_prev)) = last.as_ref() {
                    let mean = so3::log(&(r_prev.inverse() * r_0j)) * *readout_over_dt;
                    let correction = (mean - 0.5 * (w_prev + omega)) * VELOCITY_GAIN;
                    omega += correction;
                    *template_velocity += r_jk.inverse() * correction;
                }
                if rebased {
                    // This frame is the template now: c is its velocity (its own frame).
                    *template_velocity = omega;
                }
                *last = Some((r_0j, omega));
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
