//! The basin of convergence: for increasing perturbations of the true warp from the
//! identity, the fraction of seeded trials from which the solver (or the pyramid
//! tracker) recovers the truth. `lk-bench --basin` prints these.
//!
//! Each trial draws a random direction (shift direction, rotation sign, scale up or down,
//! corner directions, rotation axis) for the given magnitude, renders the image of the
//! problem's scene through the true warp ([`crate::synth`]), solves from the identity
//! and counts a success when the status is usable and the corner RMS error
//! ([`crate::synth::corner_rms_px`]) is below `success_px`.

use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::solver::Solver;
use crate::synth::{self, Problem, corner_rms_px};
use crate::tracker::{Tracker, TrackerParams};
use crate::warp::{Affine, Homography, Rotation, Translation, Warp};
use crate::{Error, Result};

/// Which warp (with its benchmark problem of [`crate::synth`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WarpKind {
    /// [`synth::translation_problem`].
    Translation,
    /// [`synth::affine_problem`].
    Affine,
    /// [`synth::homography_problem`].
    Homography,
    /// [`synth::rotation_problem`].
    Rotation,
}

impl WarpKind {
    /// The warp's name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Translation => Translation::NAME,
            Self::Affine => Affine::NAME,
            Self::Homography => Homography::NAME,
            Self::Rotation => Rotation::NAME,
        }
    }

    /// The perturbations that make sense for this warp.
    pub fn perturbations(self) -> &'static [Perturbation] {
        match self {
            Self::Translation => &[Perturbation::Shift],
            Self::Affine => &[
                Perturbation::Shift,
                Perturbation::InPlaneRotation,
                Perturbation::Scale,
            ],
            Self::Homography => &[
                Perturbation::Shift,
                Perturbation::InPlaneRotation,
                Perturbation::Scale,
                Perturbation::Corners,
            ],
            Self::Rotation => &[Perturbation::Shift, Perturbation::Rotation3d],
        }
    }
}

/// The kind of true warp, with its magnitude's unit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Perturbation {
    /// A shift of the rectangle centre by `m` pixels in a random direction (for the
    /// rotation warp: the rotation about an axis in the image plane that moves the
    /// principal point by `m` pixels).
    Shift,
    /// An in-plane rotation about the rectangle centre by `m` radians, random sign (for
    /// the rotation warp use [`Perturbation::Rotation3d`]).
    InPlaneRotation,
    /// A scale change about the rectangle centre by the factor `1 + m` or `1 / (1 + m)`.
    Scale,
    /// Each rectangle corner displaced by `m` pixels in its own random direction.
    Corners,
    /// A 3D camera rotation by `m` radians about a uniformly random axis.
    Rotation3d,
}

impl Perturbation {
    /// Unit of the magnitude.
    pub fn unit(self) -> &'static str {
        match self {
            Self::Shift | Self::Corners => "px",
            Self::InPlaneRotation | Self::Rotation3d => "rad",
            Self::Scale => "ratio-1",
        }
    }

    /// Lowercase name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Shift => "shift",
            Self::InPlaneRotation => "in_plane_rotation",
            Self::Scale => "scale",
            Self::Corners => "corners",
            Self::Rotation3d => "rotation_3d",
        }
    }

    /// A default magnitude ladder.
    pub fn default_magnitudes(self) -> Vec<f64> {
        match self {
            Self::Shift | Self::Corners => vec![
                0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 20.0, 24.0, 32.0, 40.0, 48.0, 64.0,
            ],
            Self::InPlaneRotation | Self::Rotation3d => [
                1.0f64, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 16.0, 20.0, 24.0, 30.0, 40.0, 50.0,
            ]
            .iter()
            .map(|d| d.to_radians())
            .collect(),
            Self::Scale => vec![
                0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0,
            ],
        }
    }
}

/// Settings of a basin measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct BasinConfig {
    /// Magnitudes to test, increasing.
    pub magnitudes: Vec<f64>,
    /// Trials per magnitude.
    pub trials: usize,
    /// Seed of the scene and of the random directions.
    pub seed: u64,
    /// Pyramid levels (1 = plain solver).
    pub pyramid_levels: usize,
    /// Success when the corner RMS error is below this (pixels).
    pub success_px: f64,
    /// Gaussian image noise (intensity units) added to each rendered image.
    pub noise_sigma: f64,
}

impl Default for BasinConfig {
    fn default() -> Self {
        Self {
            magnitudes: Vec::new(),
            trials: 40,
            seed: 1,
            pyramid_levels: 1,
            success_px: 0.1,
            noise_sigma: 0.0,
        }
    }
}

/// Success statistics at one magnitude.
#[derive(Clone, Debug, PartialEq)]
pub struct BasinPoint {
    /// The magnitude (unit of the perturbation).
    pub magnitude: f64,
    /// Number of trials.
    pub trials: usize,
    /// Number of successes.
    pub successes: usize,
    /// `successes / trials`.
    pub success_rate: f64,
    /// Median corner RMS error over the trials (pixels).
    pub median_error_px: f64,
}

/// A basin measurement for one warp and perturbation.
#[derive(Clone, Debug, PartialEq)]
pub struct BasinCurve {
    /// The warp's name.
    pub warp: &'static str,
    /// The perturbation.
    pub perturbation: Perturbation,
    /// Unit of the magnitudes.
    pub unit: &'static str,
    /// Pyramid levels used.
    pub pyramid_levels: usize,
    /// One point per magnitude.
    pub points: Vec<BasinPoint>,
    /// The largest magnitude up to which every tested magnitude succeeded at least 95% of
    /// the time (`None` if the smallest already failed).
    pub reach_95: Option<f64>,
}

/// Measures the basin of convergence of `kind` under `perturbation`.
///
/// # Errors
/// [`Error::InvalidParameter`] when the perturbation does not apply to the warp, no
/// magnitude or trial is given, or a magnitude is negative; solver errors.
pub fn measure(
    kind: WarpKind,
    perturbation: Perturbation,
    config: &BasinConfig,
) -> Result<BasinCurve> {
    if !kind.perturbations().contains(&perturbation) {
        return Err(Error::invalid(
            "perturbation",
            format!(
                "{} does not apply to the {} warp",
                perturbation.name(),
                kind.name()
            ),
        ));
    }
    if config.magnitudes.is_empty() || config.trials == 0 {
        return Err(Error::invalid(
            "config",
            "give at least one magnitude and one trial",
        ));
    }
    if config
        .magnitudes
        .iter()
        .any(|m| !(m.is_finite() && *m >= 0.0))
    {
        return Err(Error::invalid("magnitudes", "must be finite and >= 0"));
    }
    let points = match kind {
        WarpKind::Translation => run(
            &synth::translation_problem(config.seed)?,
            perturbation,
            config,
            |_, m| Translation::new(m[(0, 2)], m[(1, 2)]),
        )?,
        WarpKind::Affine => run(
            &synth::affine_problem(config.seed)?,
            perturbation,
            config,
            |_, m| {
                Affine::from_rows([
                    [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
                    [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
                ])
            },
        )?,
        WarpKind::Homography => run(
            &synth::homography_problem(config.seed)?,
            perturbation,
            config,
            |p, m| Homography::from_matrix(&p.geometry, m),
        )?,
        WarpKind::Rotation => {
            run_rotation(&synth::rotation_problem(config.seed)?, perturbation, config)?
        }
    };
    let mut reach_95 = None;
    for p in &points {
        if p.success_rate >= 0.95 {
            reach_95 = Some(p.magnitude);
        } else {
            break;
        }
    }
    Ok(BasinCurve {
        warp: kind.name(),
        perturbation,
        unit: perturbation.unit(),
        pyramid_levels: config.pyramid_levels,
        points,
        reach_95,
    })
}

/// A random unit 2-vector.
fn direction(rng: &mut ChaCha8Rng) -> (f64, f64) {
    let a = rng.random_range(0.0..std::f64::consts::TAU);
    (a.cos(), a.sin())
}

/// The 3x3 matrix of a 2D perturbation about centre `c` (corners handled separately).
fn planar_matrix(
    perturbation: Perturbation,
    m: f64,
    c: (f64, f64),
    rng: &mut ChaCha8Rng,
) -> Matrix3<f64> {
    let to = Matrix3::new(1.0, 0.0, c.0, 0.0, 1.0, c.1, 0.0, 0.0, 1.0);
    let from = Matrix3::new(1.0, 0.0, -c.0, 0.0, 1.0, -c.1, 0.0, 0.0, 1.0);
    match perturbation {
        Perturbation::Shift => {
            let (dx, dy) = direction(rng);
            Matrix3::new(1.0, 0.0, m * dx, 0.0, 1.0, m * dy, 0.0, 0.0, 1.0)
        }
        Perturbation::InPlaneRotation => {
            let a = if rng.random_bool(0.5) { m } else { -m };
            let (s, co) = a.sin_cos();
            to * Matrix3::new(co, -s, 0.0, s, co, 0.0, 0.0, 0.0, 1.0) * from
        }
        Perturbation::Scale => {
            let f = if rng.random_bool(0.5) {
                1.0 + m
            } else {
                1.0 / (1.0 + m)
            };
            to * Matrix3::new(f, 0.0, 0.0, 0.0, f, 0.0, 0.0, 0.0, 1.0) * from
        }
        Perturbation::Corners | Perturbation::Rotation3d => Matrix3::identity(),
    }
}

fn summarize(magnitude: f64, mut errors: Vec<f64>, successes: usize) -> BasinPoint {
    let trials = errors.len();
    errors.sort_by(f64::total_cmp);
    let median_error_px = errors.get(trials / 2).copied().unwrap_or(f64::NAN);
    BasinPoint {
        magnitude,
        trials,
        successes,
        success_rate: successes as f64 / trials.max(1) as f64,
        median_error_px,
    }
}

/// Solves one trial from the identity; returns (usable, corner error).
fn solve_trial<W: Warp>(
    problem: &Problem<W>,
    truth: &W,
    config: &BasinConfig,
    solver: &mut Option<Solver<W>>,
    trial_seed: u64,
) -> Result<(bool, f64)> {
    let mut image = problem.render(truth)?;
    if config.noise_sigma > 0.0 {
        synth::add_gaussian_noise(&mut image, config.noise_sigma, trial_seed)?;
    }
    let id = W::identity(&problem.geometry);
    let (w, info) = if config.pyramid_levels > 1 {
        let mut tracker = Tracker::new(
            problem.template(),
            problem.rect,
            problem.geometry.clone(),
            TrackerParams {
                solver: problem.params.clone(),
                pyramid_levels: config.pyramid_levels,
                reset_every: None,
                finest_selection: None,
            },
        )?;
        tracker.track(&image)?
    } else {
        let s = match solver {
            Some(s) => s,
            None => solver.insert(Solver::new(
                problem.template(),
                problem.rect,
                problem.geometry.clone(),
                problem.params.clone(),
            )?),
        };
        s.solve(&image, &id)?
    };
    let err = corner_rms_px(&w, truth, &problem.rect);
    Ok((info.status.is_usable(), err))
}

fn run<W: Warp>(
    problem: &Problem<W>,
    perturbation: Perturbation,
    config: &BasinConfig,
    from_matrix: impl Fn(&Problem<W>, &Matrix3<f64>) -> Result<W>,
) -> Result<Vec<BasinPoint>> {
    let c = problem.rect_centre();
    sweep(problem, config, |m, rng| {
        if perturbation == Perturbation::Corners {
            let id = W::identity(&problem.geometry);
            let mut p = id.params();
            for d in p.chunks_exact_mut(2) {
                let (dx, dy) = direction(rng);
                d[0] = m * dx;
                d[1] = m * dy;
            }
            W::from_params(&problem.geometry, &p)
        } else {
            from_matrix(problem, &planar_matrix(perturbation, m, c, rng))
        }
    })
}

fn run_rotation(
    problem: &Problem<Rotation>,
    perturbation: Perturbation,
    config: &BasinConfig,
) -> Result<Vec<BasinPoint>> {
    let cam = problem.geometry;
    sweep(problem, config, |m, rng| {
        let w = match perturbation {
            Perturbation::Shift => {
                // Principal point moves by (fx wy, -fy wx).
                let (dx, dy) = direction(rng);
                Vector3::new(-m * dy / cam.fy(), m * dx / cam.fx(), 0.0)
            }
            _ => {
                // Uniform axis on the sphere.
                let z: f64 = rng.random_range(-1.0..1.0);
                let (c, s) = direction(rng);
                let r = (1.0 - z * z).sqrt();
                Vector3::new(r * c, r * s, z) * m
            }
        };
        Rotation::from_params(&cam, w.as_slice())
    })
}

/// For each magnitude `m` of the config, `config.trials` trials from the truths
/// `truth(m, rng)` (one seeded stream over the whole sweep), summarized.
fn sweep<W: Warp>(
    problem: &Problem<W>,
    config: &BasinConfig,
    mut truth: impl FnMut(f64, &mut ChaCha8Rng) -> Result<W>,
) -> Result<Vec<BasinPoint>> {
    let mut solver = None;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0xBA51_0000);
    let mut out = Vec::with_capacity(config.magnitudes.len());
    for &m in &config.magnitudes {
        let mut errors = Vec::with_capacity(config.trials);
        let mut successes = 0;
        for t in 0..config.trials {
            let truth = truth(m, &mut rng)?;
            let (ok, err) = solve_trial(problem, &truth, config, &mut solver, t as u64)?;
            if ok && err < config.success_px {
                successes += 1;
            }
            errors.push(err);
        }
        out.push(summarize(m, errors, successes));
    }
    Ok(out)
}
