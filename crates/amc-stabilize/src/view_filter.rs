//! The low-pass filter on SO(3) that computes the stable view (5.7)–(5.11).
//!
//! With the view `R_view = R^view_{0,j}` and the estimated orientation `R_0j`:
//! the stabilizing rotation of the current frame is `R^stab_{j,j} = R_view^T R_0j` (5.7),
//! its logarithm `w = log(R_view^T R_0j)` is the geodesic from the view to the estimate, and
//! the view moves a fraction `alpha(|w|)` along it (5.11):
//! `R_view <- R_view exp(alpha(|w|) w)`, with `alpha(|w|) = a + b |w|`, `a = 2 dt`,
//! `b = 40 dt` (per radian), `dt` the frame period. `alpha` is clamped to `[0, 1]`
//! (for `|w| > (1 - a) / b`, about 83° at 60 fps, the unclamped filter would overshoot
//! the estimate); the dissertation's values never reach the clamp in normal use.

use embodied_core::check::non_negative;
use embodied_core::so3;
use nalgebra::Rotation3;

use crate::{Error, Result};

/// The SO(3) view filter of (5.11).
#[derive(Clone, Debug, PartialEq)]
pub struct ViewFilter {
    a: f64,
    b: f64,
    view: Rotation3<f64>,
}

impl ViewFilter {
    /// A filter with `alpha(|w|) = a + b |w|` (`a` dimensionless, `b` per radian), starting at
    /// the view `initial`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `a` and `b` are finite and `>= 0`, `a <= 1`.
    pub fn new(a: f64, b: f64, initial: Rotation3<f64>) -> Result<Self> {
        if !(a.is_finite() && (0.0..=1.0).contains(&a)) {
            return Err(Error::invalid("a", format!("must be in [0, 1], got {a}")));
        }
        non_negative("b", b)?;
        Ok(Self {
            a,
            b,
            view: initial,
        })
    }

    /// The dissertation's filter for frame period `dt_s`: `a = a_per_dt dt`,
    /// `b = b_per_dt dt` (defaults 2 and 40).
    ///
    /// # Errors
    /// As [`ViewFilter::new`], and when `dt_s` is not positive.
    pub fn for_frame_period(dt_s: f64, a_per_dt: f64, b_per_dt: f64) -> Result<Self> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(Error::invalid(
                "dt_s",
                format!("the frame period must be positive, got {dt_s}"),
            ));
        }
        Self::new(a_per_dt * dt_s, b_per_dt * dt_s, Rotation3::identity())
    }

    /// `alpha(|w|) = clamp(a + b |w|, 0, 1)` for a geodesic of `angle_rad`.
    pub fn alpha(&self, angle_rad: f64) -> f64 {
        (self.a + self.b * angle_rad.abs()).clamp(0.0, 1.0)
    }

    /// One step of (5.11) towards the estimate `orientation` (`R_0j`); returns the new view.
    pub fn update(&mut self, orientation: &Rotation3<f64>) -> Rotation3<f64> {
        let w = so3::log(&(self.view.inverse() * orientation));
        let alpha = self.alpha(w.norm());
        let mut v = self.view * so3::exp(&(w * alpha));
        v.renormalize();
        self.view = v;
        v
    }

    /// The current view `R^view_{0,j}`.
    pub fn view(&self) -> &Rotation3<f64> {
        &self.view
    }

    /// Replaces the view (e.g. a saccade to the current orientation).
    pub fn set_view(&mut self, view: Rotation3<f64>) {
        self.view = view;
    }

    /// `a` (dimensionless).
    pub fn a(&self) -> f64 {
        self.a
    }

    /// `b` (per radian).
    pub fn b(&self) -> f64 {
        self.b
    }
}
