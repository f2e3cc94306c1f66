//! A seeded random campaign of scripted insertions, for the world's penetration and
//! solver-failure statistics (not a controller: the next issue's extremum seeking drives
//! the world through the same [`InsertionWorld::step`]).
//!
//! Each trial starts the object at a random offset: lateral `x`, `z` and the three Euler
//! angles drawn uniformly from chapter 4's 6-DOF ranges (Table 4.2: +-2.5 mm, +-10
//! degrees), its tip 0.5 mm above the face or, where a tilted object would already touch
//! the lock there, raised in 0.25 mm steps until it is clear of it. The gripper is then pushed along `-y` at a constant speed
//! while the six coordinates are dithered at the extremum seeking's amplitudes and
//! frequencies (4.4), so the object slides, tilts, jams and slips in the grasp as under the
//! controller, without feedback.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::fixture::Fixture;
use super::world::{InsertionWorld, WorldParams, pose_from_mm_deg};
use super::{Error, Result};

/// Dither amplitudes of (4.4): `[X, Y, Z]` mm, `[alpha, beta, gamma]` degrees.
pub const DITHER_AMPLITUDE: [f64; 6] = [0.2, 0.2, 0.5, 0.675, 0.675, 0.675];
/// Dither frequencies of (4.4) (Hz).
pub const DITHER_HZ: [f64; 6] = [0.9, 0.83, 0.7, 1.05, 1.0, 0.95];

/// Campaign parameters (with `Default`: 100 trials on the pin-tumbler lock).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CampaignParams {
    /// What to insert into.
    pub fixture: Fixture,
    /// Number of trials. Default 100.
    pub trials: usize,
    /// Seed of the start poses (trial `i` uses the stream `seed + i`).
    pub seed: u64,
    /// Largest lateral start offset along `x` and `z` (mm). Default 2.5.
    pub max_offset_mm: f64,
    /// Largest start angle about each axis (degrees). Default 10.
    pub max_angle_deg: f64,
    /// Simulated time per trial (s). Default 20.
    pub duration_s: f64,
    /// Speed of the scripted push along `-y` (mm/s). Default 1.
    pub push_speed_mm_s: f64,
    /// The world.
    pub world: WorldParams,
}

impl Default for CampaignParams {
    fn default() -> Self {
        Self {
            fixture: Fixture::DEFAULT,
            trials: 100,
            seed: 0,
            max_offset_mm: 2.5,
            max_angle_deg: 10.0,
            duration_s: 20.0,
            push_speed_mm_s: 1.0,
            world: WorldParams::default(),
        }
    }
}

/// One trial's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialStats {
    /// Start pose `[x, y, z, a, b, c]` (mm, degrees).
    pub start_mm_deg: [f64; 6],
    /// Depth reached (mm).
    pub depth_mm: f64,
    /// Whether the object got to within 0.5 mm of full depth.
    pub inserted: bool,
    /// Ticks taken.
    pub ticks: usize,
    /// Substeps solved.
    pub substeps: usize,
    /// Substeps flagged (penetration above tolerance or a failed program).
    pub flagged_substeps: usize,
    /// Substeps whose convex program failed.
    pub failed_substeps: usize,
    /// Deepest penetration of each tick (mm).
    pub tick_penetration_mm: Vec<f64>,
    /// Slip of the object in the grasp at the end (mm).
    pub slip_mm: f64,
}

/// The campaign's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignReport {
    /// Every trial, in order.
    pub trials: Vec<TrialStats>,
}

impl CampaignReport {
    /// Deepest penetration of all ticks (mm).
    pub fn max_penetration_mm(&self) -> f64 {
        self.tick_penetrations().fold(0.0, f64::max)
    }

    /// The `q`-quantile (`0..=1`, nearest rank) of the ticks' deepest penetrations (mm).
    pub fn penetration_quantile_mm(&self, q: f64) -> f64 {
        let mut all: Vec<f64> = self.tick_penetrations().collect();
        if all.is_empty() {
            return 0.0;
        }
        all.sort_by(f64::total_cmp);
        let rank = ((q.clamp(0.0, 1.0) * all.len() as f64).ceil() as usize).clamp(1, all.len());
        all[rank - 1]
    }

    fn tick_penetrations(&self) -> impl Iterator<Item = f64> + '_ {
        self.trials
            .iter()
            .flat_map(|t| t.tick_penetration_mm.iter().copied())
    }

    /// Total ticks, substeps, flagged substeps and failed substeps.
    pub fn counts(&self) -> (usize, usize, usize, usize) {
        self.trials.iter().fold((0, 0, 0, 0), |a, t| {
            (
                a.0 + t.ticks,
                a.1 + t.substeps,
                a.2 + t.flagged_substeps,
                a.3 + t.failed_substeps,
            )
        })
    }

    /// Trials with at least one flagged substep.
    pub fn flagged_trials(&self) -> usize {
        self.trials
            .iter()
            .filter(|t| t.flagged_substeps > 0)
            .count()
    }

    /// Trials that ended inserted.
    pub fn inserted_trials(&self) -> usize {
        self.trials.iter().filter(|t| t.inserted).count()
    }
}

/// The start pose of trial `index`.
pub fn start_pose(params: &CampaignParams, index: usize) -> [f64; 6] {
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed.wrapping_add(index as u64));
    let (o, a) = (params.max_offset_mm, params.max_angle_deg);
    let mut u = |r: f64| {
        if r > 0.0 {
            rng.random_range(-r..=r)
        } else {
            0.0
        }
    };
    [u(o), 0.5, u(o), u(a), u(a), u(a)]
}

/// Runs one trial from `start` (mm, degrees), raised until the object is clear of the
/// fixture.
pub fn run_trial(params: &CampaignParams, start: [f64; 6]) -> Result<TrialStats> {
    let setup = params.fixture.build()?;
    let start = setup.clear_start(params.world.solver.prediction_mm, start)?;
    let mut world = InsertionWorld::from_setup(setup, params.world, pose_from_mm_deg(&start)?)?;
    let ticks = (params.duration_s / params.world.dt_s).round() as usize;
    let floor = -(world.depth_mm() + 1.0);
    let mut tick_penetration_mm = Vec::with_capacity(ticks);
    for i in 0..ticks {
        let t = (i + 1) as f64 * params.world.dt_s;
        let mut command = start;
        command[1] = (start[1] - params.push_speed_mm_s * t).max(floor);
        for k in 0..6 {
            command[k] += DITHER_AMPLITUDE[k] * (std::f64::consts::TAU * DITHER_HZ[k] * t).sin();
        }
        world.step(&pose_from_mm_deg(&command)?)?;
        tick_penetration_mm.push(world.truth().last_step_max_penetration_mm);
    }
    let truth = world.truth();
    Ok(TrialStats {
        start_mm_deg: start,
        depth_mm: truth.insertion_depth_mm,
        inserted: world.inserted(),
        ticks,
        substeps: truth.substeps,
        flagged_substeps: truth.flagged_substeps,
        failed_substeps: truth.failed_substeps,
        tick_penetration_mm,
        slip_mm: truth.slip_mm.norm(),
    })
}

/// Runs the campaign (trials in parallel; the same seed gives the same figures).
pub fn run_campaign(params: &CampaignParams) -> Result<CampaignReport> {
    let positive = [
        ("max_offset_mm", params.max_offset_mm, true),
        ("max_angle_deg", params.max_angle_deg, true),
        ("duration_s", params.duration_s, false),
        ("push_speed_mm_s", params.push_speed_mm_s, true),
    ];
    for (name, v, zero_ok) in positive {
        if !(v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0))) {
            return Err(Error::invalid(
                name,
                format!("must be finite and > 0, got {v}"),
            ));
        }
    }
    let trials = (0..params.trials)
        .into_par_iter()
        .map(|i| run_trial(params, start_pose(params, i)))
        .collect::<Result<Vec<_>>>()?;
    Ok(CampaignReport { trials })
}
