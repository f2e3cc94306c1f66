//! Streams a synthetic pure-rotation shaking sequence through the stabilizer and prints
//! the throughput, the solver statuses and the orientation error against the known
//! rotations. Frames are rendered one at a time (bounded memory), so the peak RSS of this
//! program (`/usr/bin/time -v`) is the stabilizer's plus one frame.
//!
//! `cargo run --release -p amc-stabilize --example stream -- [WIDTH HEIGHT DOWNSAMPLE
//! smooth|saccade processing|full FRAMES AMPLITUDE_DEG SUBSAMPLE STEP_TOL LEVELS
//! TEMPLATE_MARGIN COARSE_TOL WARM_GAIN WARM_FRAMES REPS ONLY]`
//!
//! Defaults: `320 180 1 smooth processing 300 1.5 0` and the library defaults after
//! that. `SUBSAMPLE 0` = all pixels; `COARSE_TOL 0` = `lk_coarse_step_tol_px: None`;
//! `WARM_GAIN 0` = `LkWarmStart::Previous` (Algorithm 1), else
//! `LkWarmStart::Velocity { gain, frames }`. Prints the mean LK iterations per frame in
//! total and per pyramid level (level 0 first).
//!
//! `REPS > 0` (default 0) adds a load-robust timing for the shared, busy development
//! machine: the frames are pre-rendered, the whole stream is pushed `REPS` times through
//! fresh stabilizers, and each frame's time is the minimum over the repetitions; the
//! same for the estimation part alone (grey conversion, pyramid, rotation solve and
//! template rebuilds: an `lk_tracker::Tracker<Rotation>` with the stabilizer's solver
//! parameters, `LkWarmStart::Previous` only, input at the processing resolution).
//!
//! `ONLY = lk` (with `REPS > 0`) runs and prints only the estimation-part timing (for
//! profiling the estimation with `perf record`); any other value, or none, runs everything.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::time::Instant;

use amc_stabilize::synth::{RotationWorld, periodic_shake};
use amc_stabilize::{
    LkSelection, LkWarmStart, Mode, OutputSize, RotationParams, Stabilizer, StabilizerParams,
};
use embodied_core::camera::{Camera, Pinhole};
use embodied_core::image::{GrayImage, RgbImage};
use embodied_core::so3;
use lk_tracker::{Rect, Rotation, Tracker};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: &str| a.get(i).cloned().unwrap_or_else(|| d.to_string());
    let w: usize = arg(0, "320").parse().unwrap();
    let h: usize = arg(1, "180").parse().unwrap();
    let ds: usize = arg(2, "1").parse().unwrap();
    let mode = if arg(3, "smooth") == "saccade" {
        Mode::Saccade
    } else {
        Mode::Smooth
    };
    let output = if arg(4, "processing") == "full" {
        OutputSize::Full
    } else {
        OutputSize::Processing
    };
    let n: usize = arg(5, "300").parse().unwrap();
    let amp: f64 = arg(6, "1.5").parse().unwrap();
    let sub: usize = arg(7, "0").parse().unwrap();
    let d = StabilizerParams::default();
    let tol: f64 = arg(8, &d.rotation.step_tol_px.to_string()).parse().unwrap();
    let levels: usize = arg(9, &d.rotation.pyramid_levels.to_string())
        .parse()
        .unwrap();
    let tm: f64 = arg(10, &d.rotation.template_margin.to_string())
        .parse()
        .unwrap();
    let coarse_tol: f64 = arg(
        11,
        &d.rotation.coarse_step_tol_px.unwrap_or(0.0).to_string(),
    )
    .parse()
    .unwrap();
    let (dg, dfr) = match d.rotation.warm_start {
        LkWarmStart::Previous => (0.0, 1.0),
        LkWarmStart::Velocity { gain, frames } => (gain, frames),
    };
    let warm_gain: f64 = arg(12, &dg.to_string()).parse().unwrap();
    let warm_frames: f64 = arg(13, &dfr.to_string()).parse().unwrap();
    let reps: usize = arg(14, "0").parse().unwrap();
    let only_lk = arg(15, "all") == "lk";
    let f = 0.578 * w as f64; // ~81 deg horizontal field of view
    let cam = Camera::new(
        w,
        h,
        Pinhole::new(f, f, (w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0).unwrap(),
    )
    .unwrap();
    let world = RotationWorld::new(w * 5 / 4 + 120, h * 5 / 4 + 140, f, 3).unwrap();
    let params = StabilizerParams {
        mode,
        output,
        downsample: ds,
        rotation: RotationParams {
            selection: if sub > 0 {
                LkSelection::Subsample(sub)
            } else {
                LkSelection::All
            },
            step_tol_px: tol,
            pyramid_levels: levels,
            template_margin: tm,
            coarse_step_tol_px: (coarse_tol > 0.0).then_some(coarse_tol),
            warm_start: if warm_gain > 0.0 {
                LkWarmStart::Velocity {
                    gain: warm_gain,
                    frames: warm_frames,
                }
            } else {
                LkWarmStart::Previous
            },
            ..RotationParams::default()
        },
        ..StabilizerParams::default()
    };
    if reps > 0 {
        robust_timing(cam, &params, &world, n, amp, reps, only_lk);
        if only_lk {
            return;
        }
    }
    let mut stab = Stabilizer::new(cam, 60.0, params).unwrap();
    let mut out = stab.output_buffer();
    let mut frame = RgbImage::new(w, h, [0; 3]).unwrap();
    let mut status = BTreeMap::new();
    let (mut iters, mut err2, mut total_s) = (0usize, 0.0, 0.0);
    let mut level_iters: Vec<usize> = Vec::new();
    let mut level_passes: Vec<usize> = Vec::new();
    let r0 = periodic_shake(0, 60.0, amp);
    for i in 0..n {
        let truth = periodic_shake(i, 60.0, amp);
        world.render_into(&cam, &truth, &mut frame);
        let t = Instant::now();
        stab.push_into(&frame, &mut out).unwrap();
        total_s += t.elapsed().as_secs_f64();
        *status.entry(out.track.as_str()).or_insert(0usize) += 1;
        iters += out.track_iterations;
        for (l, &k) in stab.last_level_iterations().iter().enumerate() {
            if level_iters.len() <= l {
                level_iters.resize(l + 1, 0);
            }
            level_iters[l] += k;
        }
        for (l, &k) in stab.last_level_passes().iter().enumerate() {
            if level_passes.len() <= l {
                level_passes.resize(l + 1, 0);
            }
            level_passes[l] += k;
        }
        let est = so3::quat_to_rotation(&so3::quat_from_wxyz(out.orientation_wxyz).unwrap());
        let e = so3::log(&(est.inverse() * (r0.inverse() * truth)))
            .norm()
            .to_degrees();
        err2 += e * e;
    }
    let px = stab.level_pixels();
    let mpix: f64 = level_passes
        .iter()
        .zip(&px)
        .map(|(&p, &q)| (p * q) as f64)
        .sum::<f64>()
        / n as f64
        / 1e6;
    println!(
        "LK passes per frame per level {:?} over {px:?} pixels: {mpix:.3} M pixel evaluations per frame",
        level_passes
            .iter()
            .map(|&k| (100.0 * k as f64 / n as f64).round() / 100.0)
            .collect::<Vec<_>>()
    );
    println!(
        "{w}x{h} ds {ds} {mode:?} {output:?} -> {:?}: {:.3} ms/frame ({:.0} fps), mean LK iterations {:.2} (per level {:?}), statuses {status:?}, orientation RMS error {:.6} deg, rayon threads {}",
        stab.output_size(),
        1e3 * total_s / n as f64,
        n as f64 / total_s,
        iters as f64 / n as f64,
        level_iters
            .iter()
            .map(|&k| (100.0 * k as f64 / n as f64).round() / 100.0)
            .collect::<Vec<_>>(),
        (err2 / n as f64).sqrt(),
        rayon::current_num_threads()
    );
}

/// Per-frame minimum over `reps` runs of `run` (which returns per-frame seconds); the sum
/// over frames divided by their number (ms per frame).
fn min_of_reps(reps: usize, mut run: impl FnMut() -> Vec<f64>) -> f64 {
    let mut best: Vec<f64> = Vec::new();
    for _ in 0..reps {
        let t = run();
        if best.is_empty() {
            best = t;
        } else {
            best.iter_mut().zip(&t).for_each(|(b, &x)| *b = b.min(x));
        }
    }
    1e3 * best.iter().sum::<f64>() / best.len().max(1) as f64
}

/// The load-robust timing of `REPS` (see the module docs).
fn robust_timing(
    cam: Camera,
    params: &StabilizerParams,
    world: &RotationWorld,
    n: usize,
    amp: f64,
    reps: usize,
    only_lk: bool,
) {
    let frames: Vec<RgbImage> = (0..n)
        .map(|i| {
            let mut f = RgbImage::new(cam.width(), cam.height(), [0; 3]).unwrap();
            world.render_into(&cam, &periodic_shake(i, 60.0, amp), &mut f);
            f
        })
        .collect();
    let push_ms = min_of_reps(if only_lk { 0 } else { reps }, || {
        let mut stab = Stabilizer::new(cam, 60.0, params.clone()).unwrap();
        let mut out = stab.output_buffer();
        frames
            .iter()
            .map(|f| {
                let t = Instant::now();
                stab.push_into(f, &mut out).unwrap();
                t.elapsed().as_secs_f64()
            })
            .collect()
    });
    let stab = Stabilizer::new(cam, 60.0, params.clone()).unwrap();
    let (pw, ph) = stab.processing_size();
    if (pw, ph) != (cam.width(), cam.height()) {
        println!("robust timing: push_into {push_ms:.3} ms/frame (min of {reps} runs per frame)");
        return;
    }
    let tracker_params = params.tracker_params();
    let mut gray = GrayImage::new(pw, ph, 0.0).unwrap();
    let lk_ms = min_of_reps(reps, || {
        frames[0].to_gray_into(&mut gray);
        let mut t = Tracker::<Rotation>::new(
            &gray,
            Rect::new(0, 0, pw, ph),
            *stab.processing_camera(),
            tracker_params.clone(),
        )
        .unwrap();
        if let Some(tol) = params.rotation.coarse_step_tol_px {
            t.set_coarse_step_tol_px(tol).unwrap();
        }
        let mut times = vec![0.0];
        for f in &frames[1..] {
            let s = Instant::now();
            f.to_gray_into(&mut gray);
            t.track(&gray).unwrap();
            times.push(s.elapsed().as_secs_f64());
        }
        times
    });
    println!(
        "robust timing (min of {reps} runs per frame): push_into {push_ms:.3} ms/frame, estimation part {lk_ms:.3} ms/frame"
    );
}
