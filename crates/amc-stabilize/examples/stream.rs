//! Streams a synthetic pure-rotation shaking sequence through the stabilizer and prints
//! the throughput, the solver statuses and the orientation error against the known
//! rotations. Frames are rendered one at a time (bounded memory), so the peak RSS of this
//! program (`/usr/bin/time -v`) is the stabilizer's plus one frame.
//!
//! `cargo run --release -p amc-stabilize --example stream -- [WIDTH HEIGHT DOWNSAMPLE
//! smooth|saccade processing|full FRAMES AMPLITUDE_DEG SUBSAMPLE]`

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::time::Instant;

use amc_stabilize::synth::{RotationWorld, periodic_shake};
use amc_stabilize::{LkSelection, Mode, OutputSize, Stabilizer, StabilizerParams};
use embodied_core::camera::{Camera, Pinhole};
use embodied_core::image::RgbImage;
use embodied_core::so3;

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
    let tol: f64 = arg(8, "0.002").parse().unwrap();
    let levels: usize = arg(9, "2").parse().unwrap();
    let tm: f64 = arg(10, "0").parse().unwrap();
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
        lk_selection: if sub > 0 {
            LkSelection::Subsample(sub)
        } else {
            LkSelection::All
        },
        lk_step_tol_px: tol,
        lk_pyramid_levels: levels,
        lk_template_margin: tm,
        ..StabilizerParams::default()
    };
    let mut stab = Stabilizer::new(cam, 60.0, params).unwrap();
    let mut out = stab.output_buffer();
    let mut frame = RgbImage::new(w, h, [0; 3]).unwrap();
    let mut status = BTreeMap::new();
    let (mut iters, mut err2, mut total_s) = (0usize, 0.0, 0.0);
    let r0 = periodic_shake(0, 60.0, amp);
    for i in 0..n {
        let truth = periodic_shake(i, 60.0, amp);
        world.render_into(&cam, &truth, &mut frame);
        let t = Instant::now();
        stab.push_into(&frame, &mut out).unwrap();
        total_s += t.elapsed().as_secs_f64();
        *status.entry(out.track.as_str()).or_insert(0usize) += 1;
        iters += out.track_iterations;
        let est = so3::quat_to_rotation(&so3::quat_from_wxyz(out.orientation_wxyz).unwrap());
        let e = so3::log(&(est.inverse() * (r0.inverse() * truth)))
            .norm()
            .to_degrees();
        err2 += e * e;
    }
    println!(
        "{w}x{h} ds {ds} {mode:?} {output:?} -> {:?}: {:.3} ms/frame ({:.0} fps), mean LK iterations {:.2}, statuses {status:?}, orientation RMS error {:.4} deg, rayon threads {}",
        stab.output_size(),
        1e3 * total_s / n as f64,
        n as f64 / total_s,
        iters as f64 / n as f64,
        (err2 / n as f64).sqrt(),
        rayon::current_num_threads()
    );
}
