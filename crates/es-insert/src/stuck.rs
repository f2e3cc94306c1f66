//! Beyond the dissertation: a stuck/wedged detector with back-off and retry.
//!
//! Chapter 4's failure analysis names two modes the plain controller cannot leave: the key
//! stuck or wedged on a sharp keyhole edge (L1, L2), and the key slid over a face that
//! slopes away (L2, L3). Both show as *no progress in depth while the strain stays above
//! the dead band*. Over a sliding window of [`BackoffParams::window_s`], when the tip went
//! less than [`BackoffParams::min_progress_m`] deeper while at least
//! [`BackoffParams::strained_fraction`] of the frames read a strain above the dead band,
//! the controller backs the estimate off along the insertion axis and retries from a
//! seeded random lateral and angular offset. Reported as its own controller
//! (`esc+backoff`), never mixed into the dissertation's rows.

use std::collections::VecDeque;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{Error, Result};

/// Parameters of the detector and the back-off (documented defaults; not the
/// dissertation's, which had none).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BackoffParams {
    /// Length of the sliding window (s). Default 20.
    pub window_s: f64,
    /// Progress in depth below which the window counts as no progress (m). Default 0.3 mm.
    pub min_progress_m: f64,
    /// Fraction of the window's frames whose strain must be above the dead band. Default 0.8.
    pub strained_fraction: f64,
    /// How far the estimate backs off along the insertion axis (m). Default 1.5 mm.
    pub retreat_m: f64,
    /// Largest lateral (X, Z) offset of a retry (m). Default 0.5 mm.
    pub lateral_jitter_m: f64,
    /// Largest angular offset of a retry about each axis (rad). Default 1 degree.
    pub angle_jitter_rad: f64,
    /// Most back-offs per trial. Default 6.
    pub max_backoffs: usize,
    /// Seed of the retry offsets.
    pub seed: u64,
}

impl Default for BackoffParams {
    fn default() -> Self {
        Self {
            window_s: 20.0,
            min_progress_m: 0.3e-3,
            strained_fraction: 0.8,
            retreat_m: 1.5e-3,
            lateral_jitter_m: 0.5e-3,
            angle_jitter_rad: 1f64.to_radians(),
            max_backoffs: 6,
            seed: 0,
        }
    }
}

impl BackoffParams {
    /// Checks every number.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] naming the field.
    pub fn validate(&self) -> Result<()> {
        embodied_core::check::positive("window_s", self.window_s)?;
        embodied_core::check::non_negative("min_progress_m", self.min_progress_m)?;
        embodied_core::check::non_negative("retreat_m", self.retreat_m)?;
        embodied_core::check::non_negative("lateral_jitter_m", self.lateral_jitter_m)?;
        embodied_core::check::non_negative("angle_jitter_rad", self.angle_jitter_rad)?;
        if !(0.0..=1.0).contains(&self.strained_fraction) {
            return Err(Error::invalid(
                "strained_fraction",
                format!("must be in [0, 1], got {}", self.strained_fraction),
            ));
        }
        Ok(())
    }
}

/// The detector's state: the window of `(t_s, y_m, strained)` samples.
#[derive(Debug, Clone)]
pub struct StuckDetector {
    params: BackoffParams,
    window: VecDeque<(f64, f64, bool)>,
    rng: ChaCha8Rng,
    backoffs: usize,
}

impl StuckDetector {
    /// A detector with an empty window.
    ///
    /// # Errors
    /// As [`BackoffParams::validate`].
    pub fn new(params: BackoffParams) -> Result<Self> {
        params.validate()?;
        Ok(Self {
            rng: ChaCha8Rng::seed_from_u64(params.seed),
            params,
            window: VecDeque::new(),
            backoffs: 0,
        })
    }

    /// Back-offs so far.
    pub fn backoffs(&self) -> usize {
        self.backoffs
    }

    /// Takes one frame's tip position `y_m` (insertion along `-y`) and whether its strain
    /// was above the dead band; `true` when the window shows the object stuck.
    pub fn observe(&mut self, t_s: f64, y_m: f64, strained: bool) -> bool {
        self.window.push_back((t_s, y_m, strained));
        while self
            .window
            .front()
            .is_some_and(|&(t0, _, _)| t_s - t0 > self.params.window_s)
        {
            self.window.pop_front();
        }
        let (Some(&(t_first, y_first, _)), Some(_)) = (self.window.front(), self.window.back())
        else {
            return false;
        };
        if t_s - t_first < 0.95 * self.params.window_s {
            return false;
        }
        let deepest = self
            .window
            .iter()
            .map(|s| s.1)
            .fold(f64::INFINITY, f64::min);
        let progress = y_first - deepest;
        let strained = self.window.iter().filter(|s| s.2).count() as f64 / self.window.len() as f64;
        progress < self.params.min_progress_m
            && strained >= self.params.strained_fraction
            && self.backoffs < self.params.max_backoffs
    }

    /// The estimate to retry from after a detection: `theta` (`[X Y Z alpha beta gamma]`,
    /// m and rad) backed off along `+Y` with a seeded lateral and angular offset; clears
    /// the window.
    pub fn back_off(&mut self, theta: &[f64; 6]) -> [f64; 6] {
        self.window.clear();
        self.backoffs += 1;
        let p = self.params;
        let mut u = |r: f64| {
            if r > 0.0 {
                self.rng.random_range(-r..=r)
            } else {
                0.0
            }
        };
        [
            theta[0] + u(p.lateral_jitter_m),
            theta[1] + p.retreat_m,
            theta[2] + u(p.lateral_jitter_m),
            theta[3] + u(p.angle_jitter_rad),
            theta[4] + u(p.angle_jitter_rad),
            theta[5] + u(p.angle_jitter_rad),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_progress_under_strain_is_stuck_progress_or_no_strain_is_not() {
        let p = BackoffParams::default();
        // Stuck: 25 s at one depth, always strained.
        let mut d = StuckDetector::new(p).unwrap();
        let fired = (0..=325).any(|k| d.observe(k as f64 / 13.0, -0.002, true));
        assert!(fired);
        // Moving 1 mm per 20 s under strain: progress, not stuck.
        let mut d = StuckDetector::new(p).unwrap();
        let fired = (0..=325).any(|k| {
            let t = k as f64 / 13.0;
            d.observe(t, -0.002 - 0.05e-3 * t, true)
        });
        assert!(!fired);
        // Still but unstrained (free in the air): not stuck.
        let mut d = StuckDetector::new(p).unwrap();
        let fired = (0..=325).any(|k| d.observe(k as f64 / 13.0, -0.002, false));
        assert!(!fired);
    }

    #[test]
    fn back_off_retreats_along_plus_y_within_the_jitter() {
        let p = BackoffParams::default();
        let mut d = StuckDetector::new(p).unwrap();
        let b = d.back_off(&[0.0, -0.003, 0.0, 0.0, 0.0, 0.0]);
        assert!((b[1] - (-0.003 + p.retreat_m)).abs() < 1e-15);
        assert!(b[0].abs() <= p.lateral_jitter_m && b[2].abs() <= p.lateral_jitter_m);
        assert!(b[3..].iter().all(|a| a.abs() <= p.angle_jitter_rad));
        assert_eq!(d.backoffs(), 1);
    }
}
