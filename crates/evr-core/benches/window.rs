//! Speed of one 3 s window of the estimators (the goal: well under a
//! millisecond): (3.11) on 90 frames (30 fps) with the input held over 10 ms steps, the
//! same through the sliding window, and (3.16) with three first-order basis functions.
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use evr_core::actuator::{ActuatorProblem, BasisFunction, estimate_actuator};
use evr_core::estimate::{Scratch, estimate_embodied, estimate_unbiased};
use evr_core::{InputTrack, Segment, SlidingWindow, WindowParams};
use std::hint::black_box;

fn window() -> (Vec<f64>, Vec<f64>, InputTrack) {
    let w = 2.0 * std::f64::consts::PI / 3.0;
    let a = 0.25 * w * w;
    let h = 0.01;
    let mut track = InputTrack::new();
    let (mut x, mut v) = (1.5, 0.0);
    let mut t = Vec::new();
    let mut p = Vec::new();
    for k in 0..300 {
        let tk = k as f64 * h;
        let u = -a * (w * tk).cos();
        if k % 3 == 0 {
            t.push(tk);
            p.push(x / 0.15);
        }
        track
            .push(Segment {
                t0_s: tk,
                t1_s: tk + h,
                u0: u,
                u1: u,
            })
            .unwrap();
        x += v * h + 0.5 * u * h * h;
        v += u * h;
    }
    (t, p, track)
}

fn bench(c: &mut Criterion) {
    let (t, p, track) = window();
    let params = WindowParams::default();
    let mut s = Scratch::default();
    c.bench_function("estimate_unbiased (3.11), 3 s window, 90 frames", |bch| {
        bch.iter(|| {
            black_box(
                estimate_unbiased(black_box(&t), black_box(&p), &track, &params, &mut s)
                    .unwrap()
                    .to_embodied()
                    .unwrap(),
            )
        })
    });
    c.bench_function("estimate_embodied (3.10), 3 s window, 90 frames", |bch| {
        bch.iter(|| black_box(estimate_embodied(&t, &p, &track, &params, &mut s).unwrap()))
    });
    let mut win = SlidingWindow::new(3.0, params).unwrap();
    for seg in track.segments() {
        win.push_input(*seg).unwrap();
    }
    for (tk, pk) in t.iter().zip(&p) {
        win.push_phi(*tk, *pk).unwrap();
    }
    c.bench_function("sliding window (3.11) estimate", |bch| {
        bch.iter(|| black_box(win.estimate_unbiased().unwrap()))
    });
    // (3.16): 1 ms input grid over 4 s, 60 fps outputs over the last 2 s.
    let dt = 1e-3;
    let u: Vec<f64> = (0..4000)
        .map(|k| (k as f64 * 0.004).sin() + 0.3 * (k as f64 * 0.017).sin())
        .collect();
    let tt: Vec<f64> = (120..240).map(|k| k as f64 / 60.0).collect();
    let pp: Vec<f64> = tt.iter().map(|x| 3.0 + x * x).collect();
    let basis = [
        BasisFunction::FirstOrder { tau_s: 0.03 },
        BasisFunction::FirstOrder { tau_s: 0.1 },
        BasisFunction::FirstOrder { tau_s: 0.3 },
    ];
    let inputs: [&[f64]; 1] = [&u];
    let phi: [&[f64]; 1] = [&pp];
    c.bench_function(
        "estimate_actuator (3.16), 3 first-order bases, 4 s at 1 ms",
        |bch| {
            bch.iter(|| {
                black_box(estimate_actuator(&ActuatorProblem {
                    input_dt_s: dt,
                    input_t0_s: 0.0,
                    inputs: &inputs,
                    phi_t_s: &tt,
                    phi: &phi,
                    basis: &basis,
                    excitation_tolerance: 0.0,
                }))
            })
        },
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
