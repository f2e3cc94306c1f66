//! `es-insert`: chapter 4's extremum seeking wiggling in the simulated insertion world —
//! Table 4.1 (1-DOF perturbations, four locks, CMA-ES beside), Table 4.2 (random 6-DOF
//! starts), Table 4.4 (vision-initialized starts, locks and assemblies chamfered or not),
//! Fig. 4.4 (loss and pose over a trial). Success counts only when the world's ground
//! truth agrees that the object is in.

pub mod rig;
pub mod specs;
mod summary;

use std::time::Instant;

use anyhow::Result;
use embodied_sim::worlds::insertion::{Fixture, WorldParams};
use es_insert::{BackoffParams, CmaParams, InsertParams, TraceRow, insert, insert_cma};
use rayon::prelude::*;
use serde::Serialize;

use super::{Headline, Settings};
use crate::report::{progress, write_json};
use rig::WorldRig;
use specs::{ControllerKind, Plan, TrialSpec};

/// One trial's record in `results.json`.
#[derive(Debug, Clone, Serialize)]
pub struct TrialRecord {
    /// `"4.1"`, `"4.2"` or `"4.4"`.
    pub table: &'static str,
    /// `"esc"`, `"esc+backoff"` or `"cma-es"`.
    pub controller: &'static str,
    /// The lock or assembly (`pin-tumbler`, ..., `round`, ...).
    pub lock: &'static str,
    /// Assemblies: chamfered or not; `null` for locks.
    pub chamfered: Option<bool>,
    /// Table 4.1: the perturbed axis (`x`, `z`, `rx`, `ry`, `rz`).
    pub axis: Option<&'static str>,
    /// Table 4.1: the perturbation (mm or degrees).
    pub offset: Option<f64>,
    /// Start tip pose `[x y z a b c]` (mm, degrees) after clearing the face.
    pub start: [f64; 6],
    /// Counted success: the controller declared it and the ground truth agrees.
    pub success: bool,
    /// Time to the end of the trial (simulated s).
    pub time_s: f64,
    /// The world's ground truth at the end: the object is in to within 0.5 mm.
    pub ground_truth_inserted: bool,
    /// The controller declared success (`L_insertion < 0.5 mm` from the arm's position).
    pub controller_succeeded: bool,
    /// The trial was aborted (strain or time limit), or failed.
    pub aborted: bool,
    /// Why it ended without a counted success: `strain_limit`, `time_limit`,
    /// `claimed_not_inserted` (controller's success denied by the ground truth), `error: ...`.
    pub reason: Option<String>,
    /// Depth reached by the tip (mm below the face).
    pub depth_mm: f64,
    /// Full depth (mm).
    pub full_depth_mm: f64,
    /// Largest corner-displacement norm seen (px).
    pub max_strain_px: f64,
    /// Frames, frames that did not register.
    pub frames: usize,
    /// Frames that did not register.
    pub unregistered_frames: usize,
    /// Back-offs of the stuck detector.
    pub backoffs: usize,
    /// Ticks taken.
    pub ticks: usize,
    /// Wall time of the trial (s).
    pub wall_s: f64,
    /// The trial's seed.
    pub seed: u64,
}

/// What the binary can change beyond `--quick`/`--seed`.
#[derive(Debug, Clone)]
pub struct Config {
    /// Overrides the count of every table (per cell, per lock, per object).
    pub trials: Option<usize>,
    /// Simulated time limit per trial (s).
    pub time_limit_s: f64,
    /// Tables to run (`4.1`, `4.2`, `4.4`).
    pub tables: Vec<&'static str>,
    /// Whether to run the esc+backoff row.
    pub backoff: bool,
    /// Draw a progress bar.
    pub progress: bool,
}

impl Config {
    /// The defaults for `settings` (`--quick`: one lock cell per table, 4 s trials).
    pub fn for_settings(settings: &Settings) -> Self {
        Self {
            trials: None,
            time_limit_s: if settings.quick { 4.0 } else { 1500.0 },
            tables: vec!["4.1", "4.2", "4.4"],
            backoff: true,
            progress: true,
        }
    }
}

/// The parameters every trial runs with, recorded in `results.json`.
#[derive(Debug, Clone, Serialize)]
struct Parameters {
    esc: es_insert::EscParams,
    lambda_m_per_px: f64,
    success_margin_m: f64,
    strain_limit_px: f64,
    time_limit_s: f64,
    dead_band_px: f64,
    backoff: BackoffParams,
    cma: CmaParams,
    world_dt_s: f64,
    gel_frame_rate_hz: f64,
}

#[derive(Serialize)]
struct Results<'a> {
    seed: u64,
    quick: bool,
    machine: String,
    wall_s: f64,
    parameters: Parameters,
    tables: serde_json::Value,
    headlines: &'a [Headline],
    trials: &'a [TrialRecord],
}

fn plan(settings: &Settings, config: &Config) -> Plan {
    let n = config.trials;
    if settings.quick {
        return Plan {
            per_cell: n.unwrap_or(1),
            per_lock: n.unwrap_or(1),
            per_object: n.unwrap_or(1),
            cma_42: n.unwrap_or(1),
            backoff: config.backoff,
            tables: config.tables.clone(),
            locks: vec![embodied_sim::worlds::insertion::LockKind::Dimpled],
            quick: true,
        };
    }
    Plan {
        per_cell: n.unwrap_or(3),
        per_lock: n.unwrap_or(30),
        per_object: n.unwrap_or(10),
        cma_42: n.unwrap_or(5),
        backoff: config.backoff,
        tables: config.tables.clone(),
        locks: Vec::new(),
        quick: false,
    }
}

/// Runs one trial; `trace` receives Fig. 4.4's rows.
pub fn run_trial(
    spec: &TrialSpec,
    params: &InsertParams,
    trace: Option<&mut Vec<TraceRow>>,
) -> Result<TrialRecord> {
    let started = Instant::now();
    let setup = spec.fixture.build()?;
    let full_depth_mm = setup.depth_mm;
    let world_params = WorldParams::default();
    let start = setup.clear_start(world_params.solver.prediction_mm, spec.start)?;
    let mut rig = WorldRig::new(setup, world_params, start, spec.seed)?;
    // d of (4.2): from the start to full depth.
    let depth_m = (start[1] + full_depth_mm) * 1e-3;
    let outcome = match spec.controller {
        ControllerKind::Esc => insert(&mut rig, params, depth_m, trace)?,
        ControllerKind::EscBackoff => {
            let p = InsertParams {
                backoff: Some(BackoffParams {
                    seed: spec.seed,
                    ..BackoffParams::default()
                }),
                ..params.clone()
            };
            insert(&mut rig, &p, depth_m, trace)?
        }
        ControllerKind::CmaEs => {
            let cma = CmaParams {
                seed: spec.seed,
                ..CmaParams::default()
            };
            insert_cma(&mut rig, params, &cma, depth_m)?
        }
    };
    let inserted = rig.world().inserted();
    let reason = match (&outcome.abort, outcome.succeeded, inserted) {
        (Some(a), _, _) => Some(a.as_str().to_string()),
        (None, true, false) => Some("claimed_not_inserted".to_string()),
        _ => None,
    };
    Ok(TrialRecord {
        table: spec.table,
        controller: spec.controller.name(),
        lock: spec.fixture.name(),
        chamfered: chamfered(spec.fixture),
        axis: spec.axis,
        offset: spec.offset,
        start,
        success: outcome.succeeded && inserted,
        time_s: outcome.time_s,
        ground_truth_inserted: inserted,
        controller_succeeded: outcome.succeeded,
        aborted: outcome.abort.is_some(),
        reason,
        depth_mm: rig.world().truth().insertion_depth_mm,
        full_depth_mm,
        max_strain_px: outcome.max_strain_px,
        frames: outcome.frames,
        unregistered_frames: outcome.unregistered_frames,
        backoffs: outcome.backoffs,
        ticks: outcome.ticks,
        wall_s: started.elapsed().as_secs_f64(),
        seed: spec.seed,
    })
}

/// Assemblies: chamfered or not; `None` for locks.
fn chamfered(fixture: Fixture) -> Option<bool> {
    match fixture {
        Fixture::Assembly { chamfered, .. } => Some(chamfered),
        Fixture::Lock(_) => None,
    }
}

fn failed(spec: &TrialSpec, e: &anyhow::Error) -> TrialRecord {
    TrialRecord {
        table: spec.table,
        controller: spec.controller.name(),
        lock: spec.fixture.name(),
        chamfered: chamfered(spec.fixture),
        axis: spec.axis,
        offset: spec.offset,
        start: spec.start,
        success: false,
        time_s: 0.0,
        ground_truth_inserted: false,
        controller_succeeded: false,
        aborted: true,
        reason: Some(format!("error: {}", crate::report::error_chain(e))),
        depth_mm: f64::NAN,
        full_depth_mm: f64::NAN,
        max_strain_px: f64::NAN,
        frames: 0,
        unregistered_frames: 0,
        backoffs: 0,
        ticks: 0,
        wall_s: 0.0,
        seed: spec.seed,
    }
}

/// Runs the experiment with the default configuration (`reproduce`'s entry point).
///
/// # Errors
/// Writing the outputs.
pub fn reproduce(settings: &Settings) -> Result<Vec<Headline>> {
    reproduce_with(settings, &Config::for_settings(settings))
}

/// Runs the experiment with `config`.
///
/// # Errors
/// Writing the outputs.
pub fn reproduce_with(settings: &Settings, config: &Config) -> Result<Vec<Headline>> {
    std::fs::create_dir_all(&settings.out)?;
    let started = Instant::now();
    let params = InsertParams {
        time_limit_s: config.time_limit_s,
        ..InsertParams::default()
    };
    let specs = specs::trials(&plan(settings, config), settings.seed);
    let bar = progress(
        Some(specs.len() as u64),
        "es-insert trials",
        "trials",
        config.progress,
    );
    let trials: Vec<TrialRecord> = specs
        .par_iter()
        .map(|s| {
            let r = run_trial(s, &params, None).unwrap_or_else(|e| failed(s, &e));
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    // Fig. 4.4: the first Table 4.2 ESC trial that succeeded (else the first one), again
    // with its trace.
    let pick = specs
        .iter()
        .zip(&trials)
        .filter(|(s, _)| s.controller == ControllerKind::Esc && s.table != "4.1")
        .max_by_key(|(_, t)| t.success)
        .or_else(|| specs.iter().zip(&trials).next());
    if let Some((spec, _)) = pick {
        let mut trace = Vec::new();
        if run_trial(spec, &params, Some(&mut trace)).is_ok() && !trace.is_empty() {
            summary::plot_trace(&settings.out.join("fig4_4.png"), spec, &trace)?;
        }
    }
    let (tables_json, text, headlines) = summary::summarise(&trials, settings.quick);
    print!("{text}");
    let parameters = Parameters {
        esc: params.esc.clone(),
        lambda_m_per_px: params.lambda_m_per_px,
        success_margin_m: params.success_margin_m,
        strain_limit_px: params.strain_limit_px,
        time_limit_s: params.time_limit_s,
        dead_band_px: params.strain.dead_band_px,
        backoff: BackoffParams::default(),
        cma: CmaParams::default(),
        world_dt_s: WorldParams::default().dt_s,
        gel_frame_rate_hz: embodied_sim::worlds::insertion::GelParams::default().frame_rate_hz,
    };
    write_json(
        &settings.out.join("results.json"),
        &Results {
            seed: settings.seed,
            quick: settings.quick,
            machine: crate::report::machine_description(),
            wall_s: started.elapsed().as_secs_f64(),
            parameters,
            tables: tables_json,
            headlines: &headlines,
            trials: &trials,
        },
    )?;
    Ok(headlines)
}
