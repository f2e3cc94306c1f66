//! Criterion benchmarks of `Stabilizer::push_into` (Algorithm 1): 320x180 input processed
//! at full resolution (downsample 1) to the 240x134 processing output, smooth and saccade,
//! on one thread; the synthetic benchmark's 1280x720 fisheye input (downsample 4) to the
//! processing output on one thread; 1280x720 input (downsample 4) to 1280x720 output on
//! all threads.

#![allow(missing_docs)]

use amc_stabilize::averaging::{RecursiveAverage, direct_into};
use amc_stabilize::synth::periodic_shake;
use amc_stabilize::synth::{RotationWorld, shaking_frames};
use amc_stabilize::warp::{
    PackedFrame, PixelMap, downsample_box_rgb_into, source_from_output_matrix,
};
use amc_stabilize::{
    LkSelection, Mode, OutputSize, Parallelism, RotationParams, Stabilizer, StabilizerParams,
};
use criterion::{Criterion, criterion_group};
use embodied_core::camera::{Camera, KannalaBrandt, Pinhole};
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
    parallel: Parallelism,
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
        parallel: Parallelism::Serial,
        ..StabilizerParams::default()
    };
    if let Ok(out_cam) = Pinhole::new(185.0, 185.0, 119.5, 66.5) {
        stages(
            c,
            "320x180",
            &cam,
            &frames,
            &out_cam,
            (240, 134),
            Parallelism::Serial,
        );
    }
    // `Parallelism::Serial` (and an output below PARALLEL_MIN_PIXELS): one thread.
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
                rotation: RotationParams {
                    selection: LkSelection::Subsample(16_000),
                    finest_row_step: 1,
                    ..RotationParams::default()
                },
                ..small.clone()
            },
        );
        // The optional rolling-shutter warp (six parameters, per-pixel readout time).
        run(
            c,
            "smooth_320x180_rolling_shutter",
            cam,
            &frames,
            StabilizerParams {
                rolling_shutter_readout_s: 0.008,
                ..small.clone()
            },
        );
    }
    drop(frames);
    // The synthetic benchmark's camera (`embodied_sim::worlds::flight`): a ~133 deg
    // Kannala–Brandt fisheye, 1280 x 720 input downsampled 4x, the processing output
    // (240 x 134) rendered from the distorted frames in one pass; one thread.
    if let (Ok(world), Ok(model)) = (
        RotationWorld::new(2400, 1600, 560.0, 4),
        KannalaBrandt::new(560.0, 560.0, 639.5, 359.5, [-0.01, 0.0, 0.0, 0.0]),
    ) && let Ok(cam) = Camera::new(1280, 720, model)
        && let Ok(frames) = shaking_frames(&world, &cam, 60.0, 1.5, 30)
    {
        run(
            c,
            "smooth_fisheye_1280x720_processing",
            cam,
            &frames,
            StabilizerParams {
                parallel: Parallelism::Serial,
                ..StabilizerParams::default()
            },
        );
    }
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
        stages(
            c,
            "1280x720",
            &cam,
            &frames,
            &out_cam,
            (1280, 720),
            Parallelism::Rows,
        );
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

/// The pre-issue-7 warp kernel (u64 SWAR, 16-bit lanes, chunk-major over the sources),
/// kept here as the speed and bit-exactness reference of `stage_profile`.
mod reference {
    use embodied_core::image::RgbImage;

    const LANE_MASK: u64 = 0x0000_00FF_00FF_00FF;
    const LANE_HALF: u64 = 0x0000_0080_0080_0080;

    pub struct Packed {
        pub w: usize,
        pub h: usize,
        pub data: Vec<u64>,
    }

    pub fn pack(img: &RgbImage) -> Packed {
        Packed {
            w: img.width(),
            h: img.height(),
            data: img
                .as_slice()
                .iter()
                .map(|p| u64::from(p[0]) | (u64::from(p[1]) << 16) | (u64::from(p[2]) << 32))
                .collect(),
        }
    }

    fn magic_round(x: f32) -> u32 {
        (x + 8_388_608.0).to_bits().wrapping_sub(0x4B00_0000)
    }

    fn accumulate_chunk(
        src: &Packed,
        m: &[f32; 9],
        y: usize,
        x0: usize,
        sums: &mut [u64],
        counts: &mut [u32],
    ) {
        const N: usize = 128;
        let (w, h) = (src.w, src.h);
        let (wm1, hm1) = ((w - 1) as f32, (h - 1) as f32);
        let (wm2, hm2) = ((w - 2) as i32, (h - 2) as i32);
        let yf = y as f32;
        let (c0, c1, c2) = (m[1] * yf + m[2], m[4] * yf + m[5], m[7] * yf + m[8]);
        for (cs, (sums, counts)) in sums.chunks_mut(N).zip(counts.chunks_mut(N)).enumerate() {
            let len = sums.len();
            let mut idx = [0u32; N];
            let mut wx = [0u32; N];
            let mut wy = [0u32; N];
            let mut ok = [false; N];
            let base = x0 + cs * N;
            for k in 0..len {
                let xf = (base + k) as f32;
                let hz = m[6] * xf + c2;
                let iz = 1.0 / hz;
                let u = (m[0] * xf + c0) * iz;
                let v = (m[3] * xf + c1) * iz;
                let inside = hz > 0.0 && u >= 0.0 && v >= 0.0 && u <= wm1 && v <= hm1;
                let (u, v) = if inside { (u, v) } else { (0.0, 0.0) };
                let xi = (magic_round(u - 0.5) as i32).clamp(0, wm2);
                let yi = (magic_round(v - 0.5) as i32).clamp(0, hm2);
                wx[k] = magic_round((u - xi as f32) * 256.0).min(256);
                wy[k] = magic_round((v - yi as f32) * 256.0).min(256);
                idx[k] = (yi as u32) * (w as u32) + xi as u32;
                ok[k] = inside;
            }
            for k in 0..len {
                if !ok[k] {
                    continue;
                }
                let i = idx[k] as usize;
                let (fx, fy) = (u64::from(wx[k]), u64::from(wy[k]));
                let d = &src.data;
                let (p00, p10, p01, p11) = (d[i], d[i + 1], d[i + w], d[i + w + 1]);
                let top = ((p00 * (256 - fx) + p10 * fx + LANE_HALF) >> 8) & LANE_MASK;
                let bottom = ((p01 * (256 - fx) + p11 * fx + LANE_HALF) >> 8) & LANE_MASK;
                sums[k] += ((top * (256 - fy) + bottom * fy + LANE_HALF) >> 8) & LANE_MASK;
                counts[k] += 1;
            }
        }
    }

    /// The old `direct_into` on one thread (maps as `PixelMap` matrices).
    pub fn direct(
        sources: &[Packed],
        maps: &[[f32; 9]],
        out: &mut RgbImage,
        valid: &mut [u8],
    ) -> usize {
        const CHUNK: usize = 128;
        let w = out.width();
        let total = sources.len() as u32;
        let mut nvalid = 0;
        for (y, (o, m)) in out
            .as_mut_slice()
            .chunks_mut(w)
            .zip(valid.chunks_mut(w))
            .enumerate()
        {
            let mut sums = [0u64; CHUNK];
            let mut counts = [0u32; CHUNK];
            for (ci, (oc, mc)) in o.chunks_mut(CHUNK).zip(m.chunks_mut(CHUNK)).enumerate() {
                let len = oc.len();
                sums[..len].fill(0);
                counts[..len].fill(0);
                for (s, map) in sources.iter().zip(maps) {
                    accumulate_chunk(s, map, y, ci * CHUNK, &mut sums[..len], &mut counts[..len]);
                }
                for ((op, mp), (&s, &c)) in oc
                    .iter_mut()
                    .zip(mc.iter_mut())
                    .zip(sums.iter().zip(&counts))
                {
                    *op = if c == 0 {
                        [0; 3]
                    } else {
                        [s & 0xFFFF, (s >> 16) & 0xFFFF, (s >> 32) & 0xFFFF]
                            .map(|v| ((v as u32 + c / 2) / c).min(255) as u8)
                    };
                    *mp = u8::from(c == total);
                    nvalid += usize::from(c == total);
                }
            }
        }
        nvalid
    }

    /// A map's matrix in `f32` (as `PixelMap::new`).
    pub fn matrix(m: &nalgebra::Matrix3<f64>) -> [f32; 9] {
        let mut a = [0.0f32; 9];
        for r in 0..3 {
            for c in 0..3 {
                a[3 * r + c] = m[(r, c)] as f32;
            }
        }
        a
    }
}

/// The profiles' repetitions: `AMC_STAGE_REPS`, else `default`.
fn stage_reps(default: usize) -> usize {
    std::env::var("AMC_STAGE_REPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// The minimum wall time (s) of `reps` runs of `f`: robust to other jobs on a shared
/// machine, unlike a mean.
fn time_min(reps: usize, f: &mut dyn FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t = std::time::Instant::now();
        f();
        best = best.min(t.elapsed().as_secs_f64());
    }
    best
}

/// `AMC_STAGE_PROFILE=1 cargo bench -p amc-stabilize --bench stabilize`: per-stage
/// minimum-of-N wall times (N = `AMC_STAGE_REPS`, default 5), the reference (pre-issue-7) and the current kernel
/// interleaved (robust on a shared, loaded machine), and their outputs compared.
fn stage_profile() {
    let reps = stage_reps(5);
    let time_min = |f: &mut dyn FnMut()| time_min(reps, f);
    for (w, h, f, zoom, ow, oh) in [
        (320usize, 180usize, 185.0, 1.0, 240usize, 134usize),
        (1280, 720, 740.0, 320.0 / 240.0, 1280, 720),
    ] {
        let (Ok(world), Ok(model)) = (
            RotationWorld::new(w * 5 / 4 + 120, h * 5 / 4 + 140, f, 3),
            Pinhole::new(f, f, (w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0),
        ) else {
            return;
        };
        let Ok(cam) = Camera::new(w, h, model) else {
            return;
        };
        let Ok(frames) = shaking_frames(&world, &cam, 60.0, 1.5, 6) else {
            return;
        };
        let out_cam = if zoom == 1.0 {
            Pinhole::new(f, f, model.cx() - 40.0, model.cy() - 23.0)
        } else {
            Pinhole::new(f * zoom, f * zoom, model.cx(), model.cy())
        };
        let Ok(out_cam) = out_cam else {
            return;
        };
        let view = periodic_shake(3, 60.0, 1.5);
        let mats: Vec<_> = (0..6)
            .map(|i| {
                let r = periodic_shake(i, 60.0, 1.5).inverse() * view;
                source_from_output_matrix(&model, &r, &out_cam)
            })
            .collect();
        let maps: Vec<PixelMap> = mats.iter().map(PixelMap::new).collect();
        let ref_maps: Vec<[f32; 9]> = mats.iter().map(reference::matrix).collect();
        let ref_src: Vec<_> = frames.iter().map(reference::pack).collect();
        let packed: Vec<PackedFrame> = frames.iter().map(PackedFrame::from_rgb).collect();
        let (Ok(mut out_a), Ok(mut out_b), Ok(mut valid_b)) = (
            RgbImage::new(ow, oh, [0; 3]),
            RgbImage::new(ow, oh, [0; 3]),
            Image::new(ow, oh, 0u8),
        ) else {
            return;
        };
        let mut valid_a = vec![0u8; ow * oh];
        let mut p = packed[0].clone();
        let mut rp = reference::pack(&frames[0]);
        for _ in 0..4 {
            let t_ref_pack = time_min(&mut || rp = reference::pack(&frames[1]));
            let t_pack = time_min(&mut || p.pack_from(&frames[1], Parallelism::Serial));
            let t_ref = time_min(&mut || {
                reference::direct(&ref_src, &ref_maps, &mut out_a, &mut valid_a);
            });
            let t_new = time_min(&mut || {
                let _ = direct_into(
                    &packed,
                    &maps,
                    &mut out_b,
                    &mut valid_b,
                    Parallelism::Serial,
                );
            });
            let t_new_par = time_min(&mut || {
                let _ = direct_into(&packed, &maps, &mut out_b, &mut valid_b, Parallelism::Rows);
            });
            if w >= 1280 {
                let mut small = RgbImage::new(1, 1, [0; 3]).unwrap_or_else(|_| frames[0].clone());
                let t_core = time_min(&mut || {
                    let _ = frames[1].downsample_box_into(4, &mut small);
                });
                let t_box = time_min(&mut || {
                    let _ = downsample_box_rgb_into(&frames[1], 4, &mut small, Parallelism::Serial);
                });
                println!(
                    "  box 4x4 downsampling, 1 thread: embodied_core {:.3} ms, warp::downsample_box_rgb_into {:.3} ms",
                    1e3 * t_core,
                    1e3 * t_box
                );
            }
            println!(
                "{w}x{h} -> {ow}x{oh}: pack ref {:.3} ms new {:.3} ms | direct6 1 thread ref {:.3} ms new {:.3} ms, parallel new {:.3} ms",
                1e3 * t_ref_pack,
                1e3 * t_pack,
                1e3 * t_ref,
                1e3 * t_new,
                1e3 * t_new_par
            );
        }
        let same = out_a.as_slice() == out_b.as_slice() && valid_a == valid_b.as_slice();
        let diff = out_a
            .as_slice()
            .iter()
            .zip(out_b.as_slice())
            .flat_map(|(a, b)| (0..3).map(move |c| (f64::from(a[c]) - f64::from(b[c])).powi(2)))
            .sum::<f64>();
        println!(
            "  outputs bit-identical: {same}; RMS difference {:.4} grey levels",
            (diff / (3 * ow * oh) as f64).sqrt()
        );
    }
}

/// `AMC_PUSH_PROFILE=1 cargo bench -p amc-stabilize --bench stabilize`: `push_into` per
/// frame, minimum over `AMC_STAGE_REPS` (default 7) identical runs from a fresh
/// stabilizer (deterministic, so run `r` repeats run 0), summed over frames 6..90: robust
/// to other jobs on a shared machine, unlike a median. The criterion benches'
/// configurations (`AMC_PUSH_ONLY=<substring>` selects some).
fn push_profile() {
    use std::time::Instant;
    let reps = stage_reps(7);
    let frames_n = 90;
    // `AMC_PUSH_ONLY=<substring>`: only the configurations whose name contains it.
    let only = std::env::var("AMC_PUSH_ONLY").unwrap_or_default();
    // `AMC_PUSH_COLD=<MB>`: before every push, write and read a buffer of that size (more
    // than the last-level cache), untimed, as the benchmark binary's renderer does
    // between frames: the stabilizer's own state then comes from memory.
    let cold_mb: usize = std::env::var("AMC_PUSH_COLD")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    let mut evict = vec![0u64; cold_mb << 17];
    let mut evict_caches = move || {
        for (i, v) in evict.iter_mut().enumerate() {
            *v = v.wrapping_add(i as u64);
        }
        std::hint::black_box(evict.iter().fold(0u64, |a, &v| a ^ v));
    };
    let mut profile = |name: &str, cam: Camera, frames: &[RgbImage], params: StabilizerParams| {
        if !name.contains(only.as_str()) {
            return;
        }
        let mut best = vec![f64::INFINITY; frames_n];
        for _ in 0..reps {
            let Ok(mut stab) = Stabilizer::new(cam, 60.0, params.clone()) else {
                return;
            };
            let mut out = stab.output_buffer();
            for (i, b) in best.iter_mut().enumerate() {
                if cold_mb > 0 {
                    evict_caches();
                }
                let t = Instant::now();
                let _ = stab.push_into(&frames[i % frames.len()], &mut out);
                *b = b.min(t.elapsed().as_secs_f64());
            }
        }
        let t: f64 = best[6..].iter().sum::<f64>() / (frames_n - 6) as f64;
        println!(
            "{name:<40} {:8.3} ms/frame  {:7.1} fps  (per-frame min of {reps}{})",
            1e3 * t,
            1.0 / t,
            if cold_mb > 0 {
                format!(", caches evicted by {cold_mb} MB before each push")
            } else {
                String::new()
            }
        );
    };
    let small = StabilizerParams {
        downsample: 1,
        parallel: Parallelism::Serial,
        ..StabilizerParams::default()
    };
    if let (Ok(world), Ok(model)) = (
        RotationWorld::new(520, 320, 185.0, 1),
        Pinhole::new(185.0, 185.0, 159.5, 89.5),
    ) && let Ok(cam) = Camera::new(320, 180, model)
        && let Ok(frames) = shaking_frames(&world, &cam, 60.0, 1.5, 30)
    {
        profile("smooth_320x180", cam, &frames, small.clone());
        let sacc = StabilizerParams {
            mode: Mode::Saccade,
            ..small.clone()
        };
        profile("saccade_320x180", cam, &frames, sacc);
        let rolling = StabilizerParams {
            rolling_shutter_readout_s: 0.008,
            ..small.clone()
        };
        profile("smooth_320x180_rolling_shutter", cam, &frames, rolling);
    }
    if let (Ok(world), Ok(model)) = (
        RotationWorld::new(2400, 1600, 560.0, 4),
        KannalaBrandt::new(560.0, 560.0, 639.5, 359.5, [-0.01, 0.0, 0.0, 0.0]),
    ) && let Ok(cam) = Camera::new(1280, 720, model)
        && let Ok(frames) = shaking_frames(&world, &cam, 60.0, 1.5, 30)
    {
        let p = StabilizerParams {
            parallel: Parallelism::Serial,
            ..StabilizerParams::default()
        };
        profile(
            "smooth_fisheye_1280x720_processing",
            cam,
            &frames,
            p.clone(),
        );
        let rolling = StabilizerParams {
            rolling_shutter_readout_s: 0.008,
            ..p.clone()
        };
        profile(
            "smooth_fisheye_1280x720_processing_rolling_shutter",
            cam,
            &frames,
            rolling,
        );
        let full = StabilizerParams {
            output: OutputSize::Full,
            ..StabilizerParams::default()
        };
        profile(
            "smooth_fisheye_1280x720_full_output",
            cam,
            &frames,
            full.clone(),
        );
        let sacc = StabilizerParams {
            mode: Mode::Saccade,
            ..full
        };
        profile("saccade_fisheye_1280x720_full_output", cam, &frames, sacc);
    }
    // `AMC_PUSH_FLIGHT=<sequence>` (e.g. FF2): the synthetic benchmark's own frames
    // (embodied-sim, full settings, seed 1, frames 0..90 rendered once), the path its
    // `fps_stab` times: rotation with translation parallax, rolling shutter, motion blur
    // and corrupted rows take more Gauss–Newton passes than the pure shake above.
    if let Ok(name) = std::env::var("AMC_PUSH_FLIGHT")
        && let Some(spec) = embodied_sim::worlds::flight::sequence(&name)
        && let Ok(seq) = embodied_sim::worlds::flight::FlightSequence::new(
            &spec,
            &embodied_sim::worlds::flight::BenchmarkConfig::full(),
            1,
        )
    {
        let frames: Vec<RgbImage> = (0..frames_n)
            .filter_map(|i| seq.render(i).ok().map(|f| f.image))
            .collect();
        let p = StabilizerParams {
            parallel: Parallelism::Serial,
            ..StabilizerParams::default()
        };
        if frames.len() == frames_n {
            profile(
                &format!("smooth_flight_{name}_processing"),
                *seq.camera(),
                &frames,
                p,
            );
        }
    }
    if let (Ok(world), Ok(model)) = (
        RotationWorld::new(1600, 1000, 740.0, 2),
        Pinhole::new(740.0, 740.0, 639.5, 359.5),
    ) && let Ok(cam) = Camera::new(1280, 720, model)
        && let Ok(frames) = shaking_frames(&world, &cam, 60.0, 1.5, 30)
    {
        let full = StabilizerParams {
            output: OutputSize::Full,
            ..StabilizerParams::default()
        };
        profile("smooth_1280x720_full_output", cam, &frames, full.clone());
        let sacc = StabilizerParams {
            mode: Mode::Saccade,
            ..full
        };
        profile("saccade_1280x720_full_output", cam, &frames, sacc);
    }
}

/// `AMC_LENS_PROFILE=1 cargo bench -p amc-stabilize --bench stabilize`: the direct
/// average (5.14) of 6 frames at the processing resolution (320 x 180 -> 240 x 134, one
/// thread), the same packed frames and rotations read as pinhole frames
/// ([`direct_into`]) and as the benchmark's fisheye ([`direct_into_distorted`]),
/// alternated, minimum of `AMC_STAGE_REPS` (default 15): what the lens costs.
fn lens_profile() {
    use amc_stabilize::averaging::direct_into_distorted;
    use amc_stabilize::lens::SourceLens;
    let reps = stage_reps(15);
    let time_min = |f: &mut dyn FnMut()| time_min(reps, f);
    let (f, cx, cy) = (140.0, 159.5, 89.5);
    let (Ok(world), Ok(pin), Ok(kb)) = (
        RotationWorld::new(520, 320, f, 3),
        Pinhole::new(f, f, cx, cy),
        KannalaBrandt::new(f, f, cx, cy, [-0.01, 0.0, 0.0, 0.0]),
    ) else {
        return;
    };
    let (Ok(cam), Ok(fisheye), Ok(out_cam)) = (
        Camera::new(320, 180, pin),
        Camera::new(320, 180, kb),
        Pinhole::new(f, f, cx - 40.0, cy - 23.0),
    ) else {
        return;
    };
    let (Ok(frames), Ok(lens)) = (
        shaking_frames(&world, &cam, 60.0, 1.5, 6),
        SourceLens::new(&fisheye),
    ) else {
        return;
    };
    let packed: Vec<PackedFrame> = frames.iter().map(PackedFrame::from_rgb).collect();
    let view = periodic_shake(3, 60.0, 1.5);
    let maps: Vec<PixelMap> = (0..6)
        .map(|i| {
            let r = periodic_shake(i, 60.0, 1.5).inverse() * view;
            PixelMap::new(&source_from_output_matrix(&pin, &r, &out_cam))
        })
        .collect();
    let (Ok(mut out), Ok(mut valid)) = (RgbImage::new(240, 134, [0; 3]), Image::new(240, 134, 0u8))
    else {
        return;
    };
    for _ in 0..5 {
        let t_pin = time_min(&mut || {
            let _ = direct_into(&packed, &maps, &mut out, &mut valid, Parallelism::Serial);
        });
        let t_lens = time_min(&mut || {
            let _ = direct_into_distorted(
                &packed,
                &maps,
                &lens,
                &mut out,
                &mut valid,
                Parallelism::Serial,
            );
        });
        println!(
            "direct6 320x180 -> 240x134, 1 thread: pinhole {:.3} ms, fisheye lens {:.3} ms ({:.2}x)",
            1e3 * t_pin,
            1e3 * t_lens,
            t_lens / t_pin
        );
    }
}

fn main() {
    if std::env::var_os("AMC_LENS_PROFILE").is_some() {
        lens_profile();
        return;
    }
    if std::env::var_os("AMC_STAGE_PROFILE").is_some() {
        stage_profile();
        return;
    }
    if std::env::var_os("AMC_PUSH_PROFILE").is_some() {
        push_profile();
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
