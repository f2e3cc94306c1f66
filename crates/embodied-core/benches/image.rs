//! Criterion benchmarks of `embodied_core::image`: bilinear sampling, pyramid reduction and
//! box downsampling, and the fisheye undistortion table.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use embodied_core::camera::{Camera, KannalaBrandt, UndistortMap};
use embodied_core::image::{GrayImage, Image, RgbImage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn textured(width: usize, height: usize, seed: u64) -> GrayImage {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    Image::from_fn(width, height, |_, _| rng.random::<f32>()).unwrap()
}

fn bench_bilinear(c: &mut Criterion) {
    let img = textured(640, 480, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let points: Vec<(f32, f32)> = (0..4096)
        .map(|_| (rng.random_range(0.0..639.0), rng.random_range(0.0..479.0)))
        .collect();
    let mut group = c.benchmark_group("bilinear_640x480");
    group.throughput(Throughput::Elements(points.len() as u64));
    group.bench_function("sample_bilinear", |b| {
        b.iter(|| {
            let mut sum = 0.0f32;
            for &(x, y) in black_box(&points) {
                sum += img.sample_bilinear(x, y).unwrap_or(0.0);
            }
            black_box(sum)
        })
    });
    group.bench_function("sample_bilinear_masked", |b| {
        b.iter(|| {
            let mut sum = 0.0f32;
            for &(x, y) in black_box(&points) {
                let (v, ok) = img.sample_bilinear_masked(x, y);
                sum += if ok { v } else { 0.0 };
            }
            black_box(sum)
        })
    });
    group.finish();
}

fn bench_pyr_down(c: &mut Criterion) {
    let mut group = c.benchmark_group("pyr_down");
    for (w, h) in [(1280, 720), (640, 480)] {
        let img = textured(w, h, 3);
        let mut out = img.pyr_down();
        let mut scratch = vec![0.0; w];
        group.throughput(Throughput::Elements((w * h) as u64));
        group.bench_function(format!("{w}x{h}"), |b| {
            b.iter(|| {
                black_box(&img).pyr_down_into(&mut out, &mut scratch);
                black_box(&out);
            })
        });
    }
    group.finish();
}

fn bench_box(c: &mut Criterion) {
    let mut group = c.benchmark_group("downsample_box_1280x720_by_4");
    group.throughput(Throughput::Elements(1280 * 720));
    let img = textured(1280, 720, 4);
    let mut out = img.downsample_box(4).unwrap();
    group.bench_function("gray_f32", |b| {
        b.iter(|| {
            black_box(&img).downsample_box_into(4, &mut out).unwrap();
            black_box(&out);
        })
    });
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let rgb: RgbImage = Image::from_fn(1280, 720, |_, _| rng.random()).unwrap();
    let mut rgb_out = rgb.downsample_box(4).unwrap();
    group.bench_function("rgb_u8", |b| {
        b.iter(|| {
            black_box(&rgb)
                .downsample_box_into(4, &mut rgb_out)
                .unwrap();
            black_box(&rgb_out);
        })
    });
    group.finish();
}

/// `UndistortMap::apply_into` at the synthetic flight benchmark's processing resolution: a
/// 320 x 180 Kannala–Brandt frame to the 320 x 180 pinhole the rotation tracker uses.
fn bench_undistort(c: &mut Criterion) {
    let kb = KannalaBrandt::new(140.0, 140.0, 159.5, 89.5, [0.05, -0.02, 0.005, -0.001]).unwrap();
    let source = Camera::new(320, 180, kb).unwrap();
    let target = Camera::pinhole_with_hfov(320, 180, 100f64.to_radians()).unwrap();
    let map = UndistortMap::new(&source, &target, None).unwrap();
    let img = textured(320, 180, 6);
    let mut out = map.apply(&img, 0.0).unwrap();
    let mut group = c.benchmark_group("undistort_fisheye_320x180");
    group.throughput(Throughput::Elements(320 * 180));
    group.bench_function("apply_into", |b| {
        b.iter(|| {
            map.apply_into(black_box(&img), 0.0, &mut out).unwrap();
            black_box(&out);
        })
    });
    group.finish();
}

criterion_group!(
    benches,
    bench_bilinear,
    bench_pyr_down,
    bench_box,
    bench_undistort
);
criterion_main!(benches);
