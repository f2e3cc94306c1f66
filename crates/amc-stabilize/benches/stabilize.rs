//! Criterion benchmarks of `Stabilizer::push_into` (Algorithm 1): 320x180 input processed
//! at full resolution (downsample 1) to the 240x134 processing output, smooth and saccade,
//! on one thread; 1280x720 input (downsample 4) to 1280x720 output on all threads.

#![allow(missing_docs)]

use amc_stabilize::synth::{RotationWorld, shaking_frames};
use amc_stabilize::{LkSelection, Mode, OutputSize, Stabilizer, StabilizerParams};
use criterion::{Criterion, criterion_group, criterion_main};
use embodied_core::camera::{Camera, Pinhole};
use embodied_core::image::RgbImage;

fn run(c: &mut Criterion, name: &str, cam: Camera, frames: &[RgbImage], params: StabilizerParams) {
    let Ok(mut stab) = Stabilizer::new(cam, 60.0, params) else {
        return;
    };
    let mut out = stab.output_buffer();
    // Warm up over one period of the shake.
    for f in frames {
        let _ = stab.push_into(f, &mut out);
    }
    let mut i = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            let r = stab.push_into(&frames[i % frames.len()], &mut out);
            i += 1;
            r
        })
    });
}

fn bench(c: &mut Criterion) {
    let Ok(world) = RotationWorld::new(520, 320, 185.0, 1) else {
        return;
    };
    let Ok(model) = Pinhole::new(185.0, 185.0, 159.5, 89.5) else {
        return;
    };
    let Ok(cam) = Camera::new(320, 180, model) else {
        return;
    };
    let Ok(frames) = shaking_frames(&world, &cam, 60.0, 1.5, 30) else {
        return;
    };
    let small = StabilizerParams {
        downsample: 1,
        parallel: false,
        ..StabilizerParams::default()
    };
    // `parallel: false` (and an output below PARALLEL_MIN_PIXELS): one thread.
    {
        run(c, "smooth_320x180", cam, &frames, small.clone());
        run(
            c,
            "saccade_320x180",
            cam,
            &frames,
            StabilizerParams {
                mode: Mode::Saccade,
                ..small.clone()
            },
        );
        run(
            c,
            "smooth_320x180_subsample_16000",
            cam,
            &frames,
            StabilizerParams {
                lk_selection: LkSelection::Subsample(16_000),
                ..small.clone()
            },
        );
    }
    drop(frames);
    let Ok(world) = RotationWorld::new(1600, 1000, 740.0, 2) else {
        return;
    };
    let Ok(model) = Pinhole::new(740.0, 740.0, 639.5, 359.5) else {
        return;
    };
    let Ok(cam) = Camera::new(1280, 720, model) else {
        return;
    };
    let Ok(frames) = shaking_frames(&world, &cam, 60.0, 1.5, 30) else {
        return;
    };
    let full = StabilizerParams {
        output: OutputSize::Full,
        ..StabilizerParams::default()
    };
    run(c, "smooth_1280x720_full_output", cam, &frames, full.clone());
    run(
        c,
        "saccade_1280x720_full_output",
        cam,
        &frames,
        StabilizerParams {
            mode: Mode::Saccade,
            ..full
        },
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(4));
    targets = bench
}
criterion_main!(benches);
