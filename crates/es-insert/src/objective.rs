//! The control objective (4.2), (4.3): how far the tip still is from full depth along the
//! insertion axis, plus the strain weighted by `lambda`.
//!
//! ```text
//! L_insertion = | Y - (Y(t0) - d) |                 (4.2)
//! L           = L_insertion + lambda L_strain        (4.3),   lambda = 0.0005 m / px
//! ```
//!
//! `Y` is the calibrated arm's tip position along the insertion axis (m; insertion along
//! `-Y`), `d` the depth to go from the start. Success when `L_insertion < 0.5 mm`.

use crate::{Error, Result};

/// The objective's parameters (with the dissertation's as `Default`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Objective {
    /// `Y(t0)`: the tip's position along the insertion axis at the start (m).
    pub y0_m: f64,
    /// `d`: the depth to insert from the start (m).
    pub depth_m: f64,
    /// `lambda` (m per px of strain). Dissertation: 0.0005.
    pub lambda_m_per_px: f64,
    /// Success when `L_insertion` is below this (m). Dissertation: 0.5 mm.
    pub success_margin_m: f64,
}

/// The dissertation's `lambda` (4.3), metres of objective per pixel of strain.
pub const DISSERTATION_LAMBDA_M_PER_PX: f64 = 0.0005;
/// The dissertation's success margin on `L_insertion` (m).
pub const DISSERTATION_SUCCESS_MARGIN_M: f64 = 0.5e-3;

impl Objective {
    /// The dissertation's objective for a start at `y0_m` and a depth `depth_m` to go.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a non-finite start or a depth `<= 0`.
    pub fn new(y0_m: f64, depth_m: f64) -> Result<Self> {
        let o = Self {
            y0_m,
            depth_m,
            lambda_m_per_px: DISSERTATION_LAMBDA_M_PER_PX,
            success_margin_m: DISSERTATION_SUCCESS_MARGIN_M,
        };
        o.validate()?;
        Ok(o)
    }

    /// Checks every number.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] naming the field.
    pub fn validate(&self) -> Result<()> {
        if !self.y0_m.is_finite() {
            return Err(Error::invalid(
                "y0_m",
                format!("must be finite, got {}", self.y0_m),
            ));
        }
        embodied_core::check::positive("depth_m", self.depth_m)?;
        embodied_core::check::non_negative("lambda_m_per_px", self.lambda_m_per_px)?;
        embodied_core::check::positive("success_margin_m", self.success_margin_m)?;
        Ok(())
    }

    /// `L_insertion` (4.2) at tip position `y_m` (m).
    pub fn insertion_m(&self, y_m: f64) -> f64 {
        (y_m - (self.y0_m - self.depth_m)).abs()
    }

    /// `L` (4.3) at tip position `y_m` with strain `strain_px` (after the dead band).
    pub fn loss(&self, y_m: f64, strain_px: f64) -> f64 {
        self.insertion_m(y_m) + self.lambda_m_per_px * strain_px
    }

    /// Whether the controller declares success at `y_m`: `L_insertion < 0.5 mm`.
    pub fn succeeded(&self, y_m: f64) -> bool {
        self.insertion_m(y_m) < self.success_margin_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loss_is_distance_to_full_depth_plus_weighted_strain() {
        let o = Objective::new(0.001, 0.020).unwrap();
        // Full depth is at y = -19 mm.
        assert!((o.insertion_m(-0.019)).abs() < 1e-15);
        assert!((o.insertion_m(0.001) - 0.020).abs() < 1e-15);
        assert!((o.loss(-0.009, 10.0) - (0.010 + 0.005)).abs() < 1e-15);
        assert!(o.succeeded(-0.0186) && !o.succeeded(-0.0184));
        assert!(Objective::new(0.0, 0.0).is_err());
        assert!(Objective::new(f64::NAN, 0.01).is_err());
    }
}
