//! `ttcdist-invariance`: closed-loop control on the Phi-constraint's estimate with measured
//! acceleration vs efference copies, actuator gain `b` in {1, 2} (chapter 2, section
//! 2.6.2, Fig. 2.4, Corollary 2.5.1).
//!
//! A robot carrying a camera drives to unit distance from a square visual target. It is a
//! double integrator along the camera's optical axis behind an actuator with a transport
//! delay, a first-order lag and an unknown gain `b`
//! ([`embodied_sim::worlds::invariance`]):
//!
//! `u_applied = lag_tau(u(t - T))`, `c'' = b u_applied`.
//!
//! The controller is the PD law `u = kp (Z^ - 1) + kd Z'^` on the estimator's depth and
//! depth rate, `K = diag(kp, kd) = diag(2, 2)`, tuned for `b = 1`. With measured
//! acceleration the estimate is metric and the loop gain is `b K`: the delay and lag that
//! cost `b = 1` a little overshoot leave `b = 2` with almost no phase margin, and it
//! oscillates. With efference copies the estimator is fed `u_applied` (the command as the
//! motor controllers apply it, known to the robot, so that `X'' = b u` holds as Corollary
//! 2.5.1 assumes), its estimate is `X / b` and the loop is the same for every `b`: in
//! embodied (effort) units the trajectories coincide.
//!
//! The first `probe_s` seconds are an open-loop probing motion `u = -A cos(2 pi f t)`
//! (the constraint needs acceleration before there is an estimate); the closed loop runs
//! after it. Phi comes from the **geometry** of the target: a 5 x 5 grid of its points
//! projected by a pinhole camera with Gaussian pixel noise, an affine homography fitted to
//! them by least squares (not from rendered images); gyro and accelerometer have white
//! noise. Runs start 3 units from the target in their own units (3 m with measured
//! acceleration, 3 effort units = 3 b metres with efference copies), so the
//! efference-copy runs start from the same embodied state.

use std::path::Path;

use anyhow::{Context, Result, anyhow};
use embodied_sim::worlds::invariance::{InvarianceWorld, InvarianceWorldParams};
use lk_tracker::Status;
use serde::Serialize;
use ttcdist::affine_fit::affine_least_squares;
use ttcdist::bias::BiasEstimation;
use ttcdist::control::PdController;
use ttcdist::homography::normalize_affine;
use ttcdist::{Estimator, Feedback, PipelineParams};

use super::{Headline, Settings};
use crate::plot::{Figure, Panel, Series};
use crate::report::{Table, write_json};

/// Parameters of the experiment (all in `results.json`, flat as they have always been).
#[derive(Debug, Clone, Serialize)]
pub struct InvarianceParams {
    /// Actuator gains `b` tried with each feedback.
    pub gains: Vec<f64>,
    /// The PD law on the estimate.
    #[serde(flatten)]
    pub controller: ControllerParams,
    /// The probing motion and the closed loop after it.
    #[serde(flatten)]
    pub schedule: ScheduleParams,
    /// The plant, target and sensors.
    #[serde(flatten)]
    pub world: InvarianceWorldParams,
    /// How a run is scored.
    #[serde(flatten)]
    pub scoring: ScoringParams,
    /// Estimator parameters (the dissertation's, feedback set per run).
    pub pipeline: PipelineParams,
}

/// The PD law `u = kp (Z^ - target) + kd Z'^` on the optical axis.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerParams {
    /// Position gain `kp` (1/s^2).
    pub kp: f64,
    /// Velocity gain `kd` (1/s).
    pub kd: f64,
    /// Target distance (m with measured acceleration, effort units with efference copies).
    pub target: f64,
}

/// Where a run starts and how long each phase lasts.
#[derive(Debug, Clone, Serialize)]
pub struct ScheduleParams {
    /// Start distance from the target in each run's units: metres with measured
    /// acceleration, effort units (`b` metres each) with efference copies, so that the
    /// efference-copy runs start from the same embodied state.
    pub start_distance: f64,
    /// Open-loop probing time before the loop closes (s).
    pub probe_s: f64,
    /// Probing amplitude `A` (effort units).
    pub probe_amplitude: f64,
    /// Probing frequency (Hz).
    pub probe_hz: f64,
    /// Closed-loop time (s).
    pub closed_loop_s: f64,
}

/// How a run's error curve is scored.
#[derive(Debug, Clone, Serialize)]
pub struct ScoringParams {
    /// Settling band around the target (embodied units).
    pub settle_band: f64,
    /// Length of the final stretch whose RMS error measures sustained oscillation (s).
    pub tail_s: f64,
}

impl InvarianceParams {
    /// Default (full) or quick settings. Fig. 2.4's gains `b` in {1, 2} and
    /// `K = diag(2, 2)` are the dissertation's; the plant
    /// ([`InvarianceWorldParams::default`]), the probing motion and the scoring are ours
    /// (section 2.6.2 does not give them); quick settings shorten the closed loop.
    pub fn new(quick: bool) -> Self {
        Self {
            gains: vec![1.0, 2.0],
            controller: ControllerParams {
                kp: 2.0,
                kd: 2.0,
                target: 1.0,
            },
            schedule: ScheduleParams {
                start_distance: 3.0,
                probe_s: 3.0,
                probe_amplitude: 5.0,
                probe_hz: 1.0,
                closed_loop_s: if quick { 12.0 } else { 20.0 },
            },
            world: InvarianceWorldParams::default(),
            scoring: ScoringParams {
                settle_band: 0.05,
                tail_s: 4.0,
            },
            // Fig. 2.4 is the dissertation's estimator: no bias estimation (this world's
            // IMU has white noise and no bias), so both feedbacks run the same estimator.
            pipeline: PipelineParams {
                bias: BiasEstimation::None,
                ..PipelineParams::default()
            },
        }
    }
}

/// One run's figures (`results.json` `runs`).
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// `"measured_acceleration"` or `"efference_copy"`.
    pub feedback: String,
    /// Actuator gain.
    pub b: f64,
    /// Largest excursion past the target after the loop closed, as a fraction of the
    /// error when it closed.
    pub overshoot: f64,
    /// Time after the loop closed from which the error stays within `settle_band`
    /// (`None`: it never does).
    pub settling_s: Option<f64>,
    /// `|error|` at the end (embodied units).
    pub final_error: f64,
    /// RMS error over the last `tail_s` seconds (sustained oscillation).
    pub tail_error_rms: f64,
    /// The estimator's depth at the end (embodied units).
    pub final_estimate: Option<f64>,
    /// Whether the camera came closer than 0.1 m to the target (the run stops).
    pub collided: bool,
}

/// One run: summary and curves.
#[derive(Debug, Clone)]
pub struct Run {
    /// Summary.
    pub summary: RunSummary,
    /// `(t, error)` at frame times (embodied units; metres for measured acceleration,
    /// effort units with efference copies).
    pub error: Vec<(f64, f64)>,
    /// `(t, true distance m, estimated depth, command u)` at frame times.
    pub trace: Vec<(f64, f64, Option<f64>, f64)>,
}

fn feedback_name(f: Feedback) -> &'static str {
    match f {
        Feedback::MeasuredAcceleration => "measured_acceleration",
        Feedback::EfferenceCopy => "efference_copy",
    }
}

/// Simulates one run.
///
/// # Errors
/// When the estimator rejects an input (a bug) or the target leaves the view.
pub fn run_one(p: &InvarianceParams, feedback: Feedback, b: f64, seed: u64) -> Result<Run> {
    let scale = match feedback {
        Feedback::MeasuredAcceleration => 1.0,
        Feedback::EfferenceCopy => b,
    };
    let (sched, ctl) = (&p.schedule, &p.controller);
    let mut world = InvarianceWorld::new(p.world.clone(), b, sched.start_distance * scale, seed)?;
    let cam = *world.camera();
    let mut first = Vec::new();
    world.project_target_into(&mut first);
    let centre_px = [
        first.iter().map(|c| c[0]).sum::<f64>() / first.len() as f64,
        first.iter().map(|c| c[1]).sum::<f64>() / first.len() as f64,
    ];
    let centre0 = [
        (centre_px[0] - cam.cx()) / cam.fx(),
        (centre_px[1] - cam.cy()) / cam.fy(),
    ];
    let params = PipelineParams {
        feedback,
        ..p.pipeline.clone()
    };
    let mut est = Estimator::new(0.0, centre0, params)?;
    let controller = PdController {
        kp: ctl.kp,
        kd: ctl.kd,
        target: [0.0, 0.0, ctl.target],
        axes: [false, false, true],
    };
    let total_s = sched.probe_s + sched.closed_loop_s;
    let steps = (total_s / p.world.sim_dt_s).round() as i64;
    let mut error = Vec::new();
    let mut trace = Vec::new();
    let mut collided = false;
    let mut last_depth = None;
    let mut points = Vec::with_capacity(first.len());
    let w_probe = 2.0 * std::f64::consts::PI * sched.probe_hz;
    for _ in 1..=steps {
        let acc = world.step();
        let t = world.t_s();
        if world.distance_m() < 0.1 {
            collided = true;
            break;
        }
        // Efference copy: the applied command, at the physics rate.
        est.push_control(t, [0.0, 0.0, world.applied_command()])?;
        while let Some((tg, gyro)) = world.next_gyro() {
            est.push_gyro(tg, gyro)?;
        }
        while let Some((ta, specific_force)) = world.next_accel(acc) {
            est.push_accel(ta, specific_force)?;
        }
        if let Some(tf) = world.next_frame() {
            world.project_target_into(&mut points);
            if !InvarianceWorld::in_image(&points) {
                return Err(anyhow!("the target left the image at t = {tf:.2} s"));
            }
            let a_pix = affine_least_squares(&first, &points)
                .ok_or_else(|| anyhow!("degenerate target points at t = {tf:.2} s"))?;
            let a_n = normalize_affine(&cam, &a_pix);
            let e = est.push_affine(tf, &a_n, Status::Converged)?;
            let u_cmd = if tf < sched.probe_s {
                -sched.probe_amplitude * (w_probe * tf).cos()
            } else {
                match (e.depth, e.depth_rate) {
                    (Some(z), Some(dz)) => controller.command([0.0, 0.0, z], [0.0, 0.0, dz])[2],
                    _ => 0.0,
                }
            };
            world.command(tf, u_cmd);
            last_depth = e.depth;
            let d = world.distance_m();
            error.push((tf, d / scale - ctl.target));
            trace.push((tf, d, e.depth, u_cmd));
        }
    }
    let closed: Vec<(f64, f64)> = error
        .iter()
        .copied()
        .filter(|(t, _)| *t >= p.schedule.probe_s)
        .collect();
    let e0 = closed.first().map_or(1.0, |x| x.1.abs().max(1e-9));
    let overshoot = closed
        .iter()
        .map(|(_, e)| -e.signum() * closed.first().map_or(1.0, |x| x.1.signum()) * e.abs())
        .fold(0.0f64, f64::max)
        / e0;
    let settling_s = if collided {
        None
    } else {
        let last_out = closed
            .iter()
            .rposition(|(_, e)| e.abs() > p.scoring.settle_band);
        match last_out {
            None => Some(0.0),
            Some(i) if i + 1 < closed.len() => Some(closed[i + 1].0 - p.schedule.probe_s),
            Some(_) => None,
        }
    };
    let t_end = error.last().map_or(0.0, |x| x.0);
    let tail: Vec<f64> = error
        .iter()
        .filter(|(t, _)| *t >= t_end - p.scoring.tail_s)
        .map(|x| x.1)
        .collect();
    let tail_error_rms =
        (tail.iter().map(|e| e * e).sum::<f64>() / tail.len().max(1) as f64).sqrt();
    let final_error = error.last().map_or(f64::NAN, |x| x.1.abs());
    Ok(Run {
        summary: RunSummary {
            feedback: feedback_name(feedback).into(),
            b,
            overshoot,
            settling_s,
            final_error,
            tail_error_rms,
            final_estimate: last_depth,
            collided,
        },
        error,
        trace,
    })
}

/// `results.json`.
#[derive(Debug, Serialize)]
struct Results<'a> {
    experiment: &'static str,
    seed: u64,
    quick: bool,
    params: &'a InvarianceParams,
    runs: Vec<RunSummary>,
    /// Largest `|e_b(t) - e_1(t)|` between the efference-copy runs (embodied units).
    efference_copy_max_curve_difference: Option<f64>,
    /// Largest `|e_b(t) - e_1(t)|` between the measured-acceleration runs (metres).
    measured_max_curve_difference: Option<f64>,
    notes: &'static str,
}

fn max_curve_difference(runs: &[Run], feedback: &str) -> Option<f64> {
    let sel: Vec<&Run> = runs
        .iter()
        .filter(|r| r.summary.feedback == feedback)
        .collect();
    let base = sel.iter().find(|r| r.summary.b == 1.0).or(sel.first())?;
    let mut worst: Option<f64> = None;
    for r in &sel {
        if std::ptr::eq(*r, *base) {
            continue;
        }
        for (a, b) in base.error.iter().zip(&r.error) {
            let d = (a.1 - b.1).abs();
            worst = Some(worst.map_or(d, |w: f64| w.max(d)));
        }
    }
    worst
}

fn write_csv(path: &Path, runs: &[Run]) -> Result<()> {
    let mut s = String::from("feedback,b,t_s,error,distance_m,estimate,u\n");
    for r in runs {
        for (&(t, e), &(_, d, z, u)) in r.error.iter().zip(&r.trace) {
            s.push_str(&format!(
                "{},{},{t:.4},{e:.6},{d:.6},{},{u:.6}\n",
                r.summary.feedback,
                r.summary.b,
                z.map_or(String::new(), |z| format!("{z:.6}"))
            ));
        }
    }
    std::fs::write(path, s).with_context(|| format!("cannot write {}", path.display()))
}

fn plot(path: &Path, runs: &[Run], p: &InvarianceParams) -> Result<()> {
    let mut fig = Figure::new(
        "Fig. 2.4 (simulated): error to the target, K = diag(2, 2)",
        2,
    );
    for (feedback, title, unit) in [
        (
            "measured_acceleration",
            "measured acceleration",
            "error (m)",
        ),
        ("efference_copy", "efference copies", "error (effort units)"),
    ] {
        let mut panel = Panel::new(title, "t (s)", unit);
        for (i, r) in runs
            .iter()
            .filter(|r| r.summary.feedback == feedback)
            .enumerate()
        {
            panel = panel
                .series(Series::line(format!("b = {}", r.summary.b), r.error.clone()).colour(i));
        }
        panel = panel.series(
            Series::dashed(
                "loop closes",
                vec![
                    (p.schedule.probe_s, -1.0),
                    (p.schedule.probe_s, p.schedule.start_distance),
                ],
            )
            .colour(7),
        );
        fig = fig.panel(panel);
    }
    fig.write_png(path, (1400, 500))?;
    Ok(())
}

/// Runs every feedback x gain combination with `params`, writes `results.json`,
/// `errors.csv` and `errors.png` into `out`, and returns the runs.
///
/// # Errors
/// When a run fails or a file cannot be written.
pub fn run_all(params: &InvarianceParams, seed: u64, quick: bool, out: &Path) -> Result<Vec<Run>> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let mut runs = Vec::new();
    for feedback in [Feedback::MeasuredAcceleration, Feedback::EfferenceCopy] {
        for &b in &params.gains {
            runs.push(run_one(params, feedback, b, seed)?);
        }
    }
    let results = Results {
        experiment: "ttcdist-invariance",
        seed,
        quick,
        params,
        runs: runs.iter().map(|r| r.summary.clone()).collect(),
        efference_copy_max_curve_difference: max_curve_difference(&runs, "efference_copy"),
        measured_max_curve_difference: max_curve_difference(&runs, "measured_acceleration"),
        notes: "Phi from a 5x5 grid of target points projected by a pinhole camera with Gaussian pixel noise (affine fitted by least squares), not rendered images; actuator = transport delay + first-order lag + gain b; efference copy = the applied (delayed, lagged) command",
    };
    write_json(&out.join("results.json"), &results)?;
    write_csv(&out.join("errors.csv"), &runs)?;
    plot(&out.join("errors.png"), &runs, params)?;
    Ok(runs)
}

/// Prints the table of runs.
pub fn print_table(runs: &[Run]) {
    let mut t = Table::new([
        "feedback",
        "b",
        "overshoot %",
        "settling (s)",
        "final |e|",
        "tail RMS e",
        "dissertation (Fig. 2.4)",
    ])
    .left_aligned(1);
    for r in runs {
        let s = &r.summary;
        let diss = match (s.feedback.as_str(), s.b == 1.0) {
            ("measured_acceleration", true) => "settles",
            ("measured_acceleration", false) => "oscillates",
            _ => "settles, same as b = 1",
        };
        t.row([
            s.feedback.clone(),
            format!("{}", s.b),
            format!("{:.1}", 100.0 * s.overshoot),
            s.settling_s.map_or("never".into(), |v| format!("{v:.2}")),
            format!("{:.3}", s.final_error),
            format!("{:.3}", s.tail_error_rms),
            diss.into(),
        ]);
    }
    println!("{}", t.render());
}

/// Headline figures of the runs.
pub fn headlines(runs: &[Run], p: &InvarianceParams) -> Vec<Headline> {
    let mut h = Vec::new();
    let ec_diff = max_curve_difference(runs, "efference_copy");
    h.push(
        Headline::new(
            "efference copies: max |e_b2 - e_b1| (effort units)",
            ec_diff,
            None,
            "<= 0.05 (same trajectories)",
            ec_diff.map(|d| d <= 0.05),
        )
        .note("Fig. 2.4: b = 1 and b = 2 curves coincide"),
    );
    for r in runs {
        let s = &r.summary;
        let settles = s.settling_s.is_some() && s.tail_error_rms < p.scoring.settle_band;
        let (goal, met) = if s.feedback == "measured_acceleration" && s.b != 1.0 {
            ("oscillates (tail RMS > band)", !settles)
        } else {
            ("settles", settles)
        };
        h.push(
            Headline::new(
                format!("{} b = {}: settling time (s)", s.feedback, s.b),
                s.settling_s,
                None,
                goal,
                Some(met),
            )
            .note(format!(
                "overshoot {:.0}%, tail RMS error {:.3}",
                100.0 * s.overshoot,
                s.tail_error_rms
            )),
        );
    }
    h
}

/// Runs the experiment with its default (or quick) parameters.
///
/// # Errors
/// When a run fails or a file cannot be written.
pub fn reproduce(settings: &Settings) -> Result<Vec<Headline>> {
    let params = InvarianceParams::new(settings.quick);
    let runs = run_all(&params, settings.seed, settings.quick, &settings.out)?;
    Ok(headlines(&runs, &params))
}
