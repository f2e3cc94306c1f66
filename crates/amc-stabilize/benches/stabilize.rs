//! Criterion benchmarks of `Stabilizer::push_into` (Algorithm 1): 320x180 input processed
//! at full resolution (downsample 1) to the 240x134 processing output, smooth and saccade,
//! on one thread; 1280x720 input (downsample 4) to 1280x720 output on all threads.

#![allow(missing_docs)]

use amc_stabilize::synth::{RotationWorld, shaking_frames};
use amc_stabilize::{LkSelection, Mode, OutputSize, Stabilizer, StabilizerParams};
use amc_stabilize::averaging::{RecursiveAverage, direct_into};
use amc_stabilize::synth::periodic_shake;
use amc_stabilize::warp::{PackedFrame, PixelMap, source_from_output_matrix};
use criterion::{Criterion, criterion_group, criterion_main};
use embodied_core::camera::{Camera, Pinhole};
use embodied_core::image::{Image, RgbImage};

/// The render stages alone (per-stage profile): packing one frame, the direct average
/// (5.14) of `N_avg = 6` frames through shaking rotations, and one recursive update
/// (5.15) plus its render, at the output size of `out_cam`.
fn stages(
    c: &mut Criterion,
    name: &str,
    cam: &Camera,
    frames: &[RgbImage],
    out_cam: &Pinhole,
    out_size: (usize, usize),
    parallel: bool,
) {
    let Some(src_cam) = cam.model().as_pinhole() else {
        return;
    };
    let packed: Vec<PackedFrame> = frames[..6].iter().map(PackedFrame::from_rgb).collect();
    let view = periodic_shake(3, 60.0, 1.5);
    let maps: Vec<PixelMap> = (0..6)
        .map(|i| {
            let r = periodic_shake(i, 60.0, 1.5).inverse() * view;
            PixelMap::new(&source_from_output_matrix(src_cam, &r, out_cam))
        })
        .collect();
    let (Ok(mut out), Ok(mut valid)) = (
        RgbImage::new(out_size.0, out_size.1, [0; 3]),
        Image::new(out_size.0, out_size.1, 0u8),
    ) else {
        return;
    };
    let mut p = packed[0].clone();
    c.bench_function(&format!("stage_pack_{name}"), |b| {
        b.iter(|| p.pack_from(&frames[1], parallel))
    });
    c.bench_function(&format!("stage_direct6_{name}"), |b| {
        b.iter(|| direct_into(&packed, &maps, &mut out, &mut valid, parallel))
    });
    let Ok(mut rec) = RecursiveAverage::new(out_size.0, out_size.1, 6) else {
        return;
    };
    for (f, m) in packed.iter().zip(&maps) {
        let _ = rec.push(f, m, parallel);
    }
    let mut i = 0;
    c.bench_function(&format!("stage_recursive_{name}"), |b| {
        b.iter(|| {
            let _ = rec.push(&packed[i % 6], &maps[i % 6], parallel);
            i += 1;
            rec.render_into(&mut out, &mut valid)
        })
    });
}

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
    if let Ok(out_cam) = Pinhole::new(185.0, 185.0, 119.5, 66.5) {
        stages(c, "320x180", &cam, &frames, &out_cam, (240, 134), false);
    }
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
    // OutputSize::Full: the 960 x 540 crop zoomed by 4/3 about the centre.
    let z = 320.0 / 240.0;
    if let Ok(out_cam) = Pinhole::new(740.0 * z, 740.0 * z, 639.5, 359.5) {
        stages(c, "1280x720", &cam, &frames, &out_cam, (1280, 720), true);
    }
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
