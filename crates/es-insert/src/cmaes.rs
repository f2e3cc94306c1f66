//! The CMA-ES baseline of section 4.4 as the dissertation ran it: instead of wiggling, it
//! samples whole tip poses from `N(m, sigma^2 diag(s) C diag(s))`, moves the arm to each,
//! lets it settle, reads the objective (4.3) there, and moves the mean and the covariance
//! toward the best samples (Hansen's weighted recombination, rank-one and rank-mu updates).
//! **Sigma adaptation is off** ("it excessively increased the pose perturbations"), and a
//! move is cut short where the strain exceeds the safety limit (the sample then scores the
//! objective where it stopped). The success and time limits are the controller's.
//!
//! Why a small loop of our own rather than a crate: the published Rust CMA-ES crates
//! (`cmaes`, `haru_cmaes`, the optimisation toolkits) run a batch `ask(); f(x) for all;
//! tell()` over a closure, with step-size adaptation built in; here each evaluation is a
//! physical move of seconds, interleaved tick by tick with the rig and cut short by the
//! strain, and sigma must stay fixed. The update equations are a few lines over nalgebra.

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::objective::Objective;
use crate::procedure::{Abort, InsertParams, Measurement, Outcome, Pose6, Rig};
use crate::strain::{StrainReading, TactileStrain};
use crate::{Error, Result};

/// Parameters of the baseline (documented choices; the dissertation gives none).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CmaParams {
    /// Fixed step size `sigma` (in units of [`CmaParams::scale`]). Default 1.
    pub sigma: f64,
    /// Per-coordinate scale `s` of the samples (m, rad). Default 0.5 mm, 1 mm along the
    /// insertion axis, 0.5 mm, 2 degrees.
    pub scale: Pose6,
    /// Population `lambda` (0: Hansen's default `4 + floor(3 ln 6)` = 9).
    pub population: usize,
    /// Time a sample pose is held before its objective is read (s). Default 0.5.
    pub settle_s: f64,
    /// Longest time allowed to reach a sample pose (s). Default 3.
    pub move_timeout_s: f64,
    /// Seed of the samples.
    pub seed: u64,
}

impl Default for CmaParams {
    fn default() -> Self {
        let deg = 2f64.to_radians();
        Self {
            sigma: 1.0,
            scale: [0.5e-3, 1.0e-3, 0.5e-3, deg, deg, deg],
            population: 0,
            settle_s: 0.5,
            move_timeout_s: 3.0,
            seed: 0,
        }
    }
}

/// Strategy state: mean, covariance, evolution path.
struct Strategy {
    mean: DVector<f64>,
    cov: DMatrix<f64>,
    path: DVector<f64>,
    weights: Vec<f64>,
    mu_eff: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
}

impl Strategy {
    fn new(n: usize, lambda: usize) -> Self {
        let mu = lambda / 2;
        let raw: Vec<f64> = (0..mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - ((i + 1) as f64).ln())
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let nf = n as f64;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let c_1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
        let c_mu =
            (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
        Self {
            mean: DVector::zeros(n),
            cov: DMatrix::identity(n, n),
            path: DVector::zeros(n),
            weights,
            mu_eff,
            c_c,
            c_1,
            c_mu,
        }
    }

    /// A sample `m + sigma A z` (normalized coordinates), `A A' = C`.
    fn sample(&self, sigma: f64, rng: &mut ChaCha8Rng) -> DVector<f64> {
        let n = self.mean.len();
        let a = self
            .cov
            .clone()
            .cholesky()
            .map(|c| c.l())
            .unwrap_or_else(|| DMatrix::identity(n, n));
        let z = DVector::from_fn(n, |_, _| StandardNormal.sample(rng));
        &self.mean + sigma * a * z
    }

    /// Moves the mean and covariance toward the best samples (`ranked`: best first).
    fn update(&mut self, sigma: f64, ranked: &[DVector<f64>]) {
        let old = self.mean.clone();
        let mut mean = DVector::zeros(old.len());
        for (w, x) in self.weights.iter().zip(ranked) {
            mean += *w * x;
        }
        let step = (&mean - &old) / sigma;
        self.path = (1.0 - self.c_c) * &self.path
            + (self.c_c * (2.0 - self.c_c) * self.mu_eff).sqrt() * &step;
        let mut rank_mu = DMatrix::zeros(old.len(), old.len());
        for (w, x) in self.weights.iter().zip(ranked) {
            let y = (x - &old) / sigma;
            rank_mu += *w * &y * y.transpose();
        }
        self.cov = (1.0 - self.c_1 - self.c_mu) * &self.cov
            + self.c_1 * &self.path * self.path.transpose()
            + self.c_mu * rank_mu;
        self.mean = mean;
    }
}

/// Tracks time, success and the limits while the baseline moves the rig.
struct Run<'a> {
    rig: &'a mut dyn Rig,
    params: &'a InsertParams,
    objective: Objective,
    strain: TactileStrain,
    t0_s: f64,
    last: Measurement,
    last_strain_px: f64,
    ticks: usize,
    frames: usize,
    unregistered: usize,
    max_strain_px: f64,
}

/// What a tick of a move found.
enum Seen {
    Nothing,
    OverLimit,
    Done(Option<Abort>),
}

impl Run<'_> {
    fn step(&mut self, command: &Pose6) -> Result<Seen> {
        self.last = self.rig.step(command)?;
        self.ticks += 1;
        let mut seen = Seen::Nothing;
        if self.last.new_frame {
            self.frames += 1;
            match self.strain.update(self.rig.frame())? {
                StrainReading::Registered {
                    strain_px,
                    corner_norm_px,
                    ..
                } => {
                    self.max_strain_px = self.max_strain_px.max(corner_norm_px);
                    self.last_strain_px = strain_px;
                    if corner_norm_px > self.params.strain_limit_px {
                        seen = Seen::OverLimit;
                    }
                }
                StrainReading::Unregistered { .. } => self.unregistered += 1,
            }
        }
        if self.objective.succeeded(self.last.pose[1]) {
            return Ok(Seen::Done(None));
        }
        let elapsed = self.last.t_s - self.t0_s;
        if elapsed >= self.params.time_limit_s {
            return Ok(Seen::Done(Some(Abort::TimeLimit { elapsed_s: elapsed })));
        }
        Ok(seen)
    }

    fn loss(&self) -> f64 {
        self.objective.loss(self.last.pose[1], self.last_strain_px)
    }
}

fn to_pose(start: &Pose6, scale: &Pose6, x: &DVector<f64>) -> Pose6 {
    let mut p = *start;
    for i in 0..6 {
        p[i] += scale[i] * x[i];
    }
    p
}

fn close(a: &Pose6, b: &Pose6, scale: &Pose6) -> bool {
    (0..6).all(|i| (a[i] - b[i]).abs() < 0.05 * scale[i])
}

/// Runs the CMA-ES baseline on `rig` (`depth_m` to go) with the controller's limits and
/// objective from `params` (its ESC channels are not used).
///
/// # Errors
/// [`Error::InvalidArgument`] on invalid parameters; the rig's and the tracker's errors.
pub fn insert_cma(
    rig: &mut dyn Rig,
    params: &InsertParams,
    cma: &CmaParams,
    depth_m: f64,
) -> Result<Outcome> {
    embodied_core::check::positive("sigma", cma.sigma)?;
    embodied_core::check::non_negative("settle_s", cma.settle_s)?;
    embodied_core::check::positive("move_timeout_s", cma.move_timeout_s)?;
    if cma.scale.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(Error::invalid(
            "scale",
            format!("must be > 0, got {:?}", cma.scale),
        ));
    }
    let first = rig.read()?;
    let start = first.pose;
    let objective = Objective {
        y0_m: start[1],
        depth_m,
        lambda_m_per_px: params.lambda_m_per_px,
        success_margin_m: params.success_margin_m,
    };
    objective.validate()?;
    let mut strain = TactileStrain::new(params.strain.clone())?;
    if first.new_frame {
        strain.update(rig.frame())?;
    }
    let lambda = if cma.population == 0 {
        4 + (3.0 * 6f64.ln()).floor() as usize
    } else {
        cma.population.max(2)
    };
    let mut strategy = Strategy::new(6, lambda);
    let mut rng = ChaCha8Rng::seed_from_u64(cma.seed);
    let mut run = Run {
        rig,
        params,
        objective,
        strain,
        t0_s: first.t_s,
        last: first,
        last_strain_px: 0.0,
        ticks: 0,
        frames: usize::from(first.new_frame),
        unregistered: 0,
        max_strain_px: 0.0,
    };
    let end = 'outer: loop {
        let mut scored: Vec<(f64, DVector<f64>)> = Vec::with_capacity(lambda);
        for _ in 0..lambda {
            let x = strategy.sample(cma.sigma, &mut rng);
            let target = to_pose(&start, &cma.scale, &x);
            // Move (cut short above the strain limit), then settle and score.
            let t_move = run.last.t_s;
            let mut cut = false;
            while !close(&run.last.pose, &target, &cma.scale)
                && run.last.t_s - t_move < cma.move_timeout_s
            {
                match run.step(&target)? {
                    Seen::Done(end) => break 'outer end,
                    Seen::OverLimit => {
                        cut = true;
                        break;
                    }
                    Seen::Nothing => {}
                }
            }
            let hold = run.last.pose;
            let t_settle = run.last.t_s;
            while !cut && run.last.t_s - t_settle < cma.settle_s {
                match run.step(&hold)? {
                    Seen::Done(end) => break 'outer end,
                    Seen::OverLimit => cut = true,
                    Seen::Nothing => {}
                }
            }
            // Score the pose actually reached, in normalized coordinates.
            let reached = DVector::from_fn(6, |i, _| (run.last.pose[i] - start[i]) / cma.scale[i]);
            scored.push((run.loss(), if cut { reached } else { x }));
        }
        scored.sort_by(|a, b| a.0.total_cmp(&b.0));
        let ranked: Vec<DVector<f64>> = scored.into_iter().map(|(_, x)| x).collect();
        strategy.update(cma.sigma, &ranked);
    };
    let elapsed = run.last.t_s - run.t0_s;
    Ok(Outcome {
        succeeded: end.is_none(),
        abort: end,
        time_s: elapsed,
        ticks: run.ticks,
        frames: run.frames,
        unregistered_frames: run.unregistered,
        max_strain_px: run.max_strain_px,
        backoffs: 0,
        estimate: to_pose(&start, &cma.scale, &strategy.mean),
    })
}
