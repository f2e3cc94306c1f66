//! The kernel against the scalar reference sampler, band by band and source by source.

#![allow(clippy::unwrap_used)]
use super::*;
use embodied_core::camera::Pinhole;
use embodied_core::image::{Image, RgbImage};
use nalgebra::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::Parallelism;
use crate::averaging::direct_into;
use crate::warp::{
    PackedFrame, PixelMap, downsample_box_rgb_into, sample_rgb_u8, source_from_output_matrix,
    warp_rgb_into,
};

/// The benchmark's fisheye at the processing resolution (`embodied_sim`'s 1280 x 720
/// Kannala–Brandt camera downsampled 4x) and output maps into its 240 x 134 margin
/// crop, rotated by up to ~35° and by 60°.
fn benchmark_lens_and_maps() -> (crate::lens::SourceLens, Vec<PixelMap>) {
    use embodied_core::camera::{Camera, KannalaBrandt};
    let model = KannalaBrandt::new(140.0, 140.0, 159.875, 89.875, [-0.01, 0.0, 0.0, 0.0]);
    let cam = Camera::new(320, 180, model.unwrap()).unwrap();
    let lens = crate::lens::SourceLens::new(&cam).unwrap();
    let out = Pinhole::new(140.0, 140.0, 119.5, 66.5).unwrap();
    let maps = [
        [0.0, 0.0, 0.0],
        [0.1, -0.2, 0.05],
        [-0.3, 0.25, 0.4],
        [0.0, 1.05, 0.0],
    ]
    .into_iter()
    .map(|w| {
        let r = Rotation3::from_scaled_axis(Vector3::from(w));
        PixelMap::new(&source_from_output_matrix(lens.virtual_camera(), &r, &out))
    })
    .collect();
    (lens, maps)
}

/// Source positions of every output pixel through `c`, row-major; `None` where the
/// lens does not see the ray. With `banded`, as [`direct_rows`] sweeps them (the
/// knots of each row from the cubic through its band's four knot rows), else as the
/// single warps do (knots projected at every row).
fn lens_positions<L: Project32>(
    c: &Projected<'_, L>,
    map: &PixelMap,
    (w, h): (usize, usize),
    banded: bool,
) -> Vec<Option<(f32, f32)>> {
    let m = c.source.ray_matrix(&map.m);
    let mut out = vec![None; w * h];
    let mut scratch = Scratch::new();
    for y in 0..h {
        for sx0 in (0..w).step_by(BAND_SEGMENT) {
            if banded {
                c.fill_band(map, y / KNOT * KNOT, sx0, &mut scratch.band);
            }
            let band = banded.then_some(&scratch.band);
            for x0 in (sx0..w.min(sx0 + BAND_SEGMENT)).step_by(CHUNK) {
                let len = (w - x0).min(CHUNK);
                if let Some(b) = band {
                    assert!(b.column_of(y, x0).is_some(), "the band holds ({x0}, {y})");
                }
                c.for_each_position(&m, band, y, x0, len, |k, u, v, seen| {
                    if k < len {
                        out[y * w + x0 + k] = seen.then_some((u, v));
                    }
                });
            }
        }
    }
    out
}

#[test]
fn interpolated_lens_matches_the_exact_projection() {
    let (lens, maps) = benchmark_lens_and_maps();
    let Lens32::KannalaBrandt(kb) = &lens.lens else {
        panic!("a fisheye lens");
    };
    let size = (240, 134);
    assert!(interpolates(&lens, &maps, size));
    for banded in [false, true] {
        let mut worst = 0.0f32;
        for map in &maps {
            let exact = lens_positions(&Projected::new(&lens, kb, false), map, size, false);
            let interp = lens_positions(&Projected::new(&lens, kb, true), map, size, banded);
            for (e, i) in exact.iter().zip(&interp) {
                // Coverage is identical ...
                assert_eq!(e.is_some(), i.is_some());
                if let (Some(e), Some(i)) = (e, i) {
                    worst = worst.max((e.0 - i.0).abs().max((e.1 - i.1).abs()));
                }
            }
        }
        eprintln!("interpolated lens (banded: {banded}): worst {worst:.2e} px");
        // ... and the positions within the cubic's error (2e-4 px predicted for this
        // lens at this focal length along a row, about as much again across the rows of a
        // band) plus the f32 rounding of both.
        assert!(worst < 5e-4, "banded {banded}: worst {worst} px");
    }
}

/// The banded sweep's first knot row is the row-by-row knots bit for bit (the weights
/// at the band's first row are 0, 1, 0, 0), and the rows between differ from them.
#[test]
fn a_band_reproduces_its_first_row_exactly() {
    let (lens, maps) = benchmark_lens_and_maps();
    let Lens32::KannalaBrandt(kb) = &lens.lens else {
        panic!("a fisheye lens");
    };
    let c = Projected::new(&lens, kb, true);
    let size = (240, 134);
    let rows = lens_positions(&c, &maps[2], size, false);
    let bands = lens_positions(&c, &maps[2], size, true);
    let (w, h) = size;
    let (mut same, mut differ) = (0, 0);
    for y in 0..h {
        let row = |p: &[Option<(f32, f32)>]| p[y * w..(y + 1) * w].to_vec();
        if y % KNOT == 0 {
            assert_eq!(row(&rows), row(&bands), "row {y}");
            same += 1;
        } else if row(&rows) != row(&bands) {
            differ += 1;
        }
    }
    assert_eq!(same, h.div_ceil(KNOT));
    assert!(differ > h / 2, "{differ} rows differ");
}

#[test]
fn interpolated_lens_is_exact_where_a_row_crosses_the_edge_of_the_field() {
    use embodied_core::camera::{Camera, KannalaBrandt};
    // theta_d = theta (1 - 0.2 theta^2) peaks at theta = 1.29 rad (74°): the lens sees
    // nothing beyond. Turned by 0.8 rad, the output's right part is outside the field.
    let model = KannalaBrandt::new(140.0, 140.0, 159.5, 89.5, [-0.2, 0.0, 0.0, 0.0]);
    let cam = Camera::new(320, 180, model.unwrap()).unwrap();
    let lens = crate::lens::SourceLens::new(&cam).unwrap();
    let Lens32::KannalaBrandt(kb) = &lens.lens else {
        panic!("a fisheye lens");
    };
    let out = Pinhole::new(140.0, 140.0, 119.5, 66.5).unwrap();
    let r = Rotation3::from_scaled_axis(Vector3::new(0.1, 0.8, 0.0));
    let map = PixelMap::new(&source_from_output_matrix(lens.virtual_camera(), &r, &out));
    let size = (240, 134);
    let exact = lens_positions(&Projected::new(&lens, kb, false), &map, size, false);
    let unseen = exact.iter().filter(|p| p.is_none()).count();
    assert!(unseen > 1000 && unseen < exact.len() / 2, "{unseen} unseen");
    for banded in [false, true] {
        // Forced (the check would refuse this lens: its curvature near the edge).
        let interp = lens_positions(&Projected::new(&lens, kb, true), &map, size, banded);
        for (k, (e, i)) in exact.iter().zip(&interp).enumerate() {
            assert_eq!(e.is_some(), i.is_some(), "banded {banded}, pixel {k}");
            if let (Some(e), Some(i)) = (e, i) {
                assert!(i.0.is_finite() && i.1.is_finite() && e.0.is_finite());
            }
        }
    }
}

#[test]
fn a_strongly_distorted_lens_at_low_resolution_is_evaluated_exactly() {
    use embodied_core::camera::{Camera, RadTan};
    // Barrel distortion of -30 % at the corners of a 160 x 90 frame: the cubic between
    // knots 8 px apart misses by ~0.06 px, so every pixel is projected exactly.
    let model = RadTan::new(70.0, 70.0, 79.5, 44.5, [-0.3, 0.1, 0.0, 0.0, 0.0]).unwrap();
    let lens = crate::lens::SourceLens::new(&Camera::new(160, 90, model).unwrap()).unwrap();
    let out = Pinhole::new(70.0, 70.0, 59.5, 33.5).unwrap();
    let map = PixelMap::new(&source_from_output_matrix(
        lens.virtual_camera(),
        &Rotation3::identity(),
        &out,
    ));
    assert!(!interpolates(&lens, &[map], (120, 67)));
    // The benchmark's fisheye interpolates, but not with this map among its maps.
    let (bench, mut maps) = benchmark_lens_and_maps();
    assert!(interpolates(&bench, &maps, (240, 134)));
    maps.push(PixelMap::new(&source_from_output_matrix(
        bench.virtual_camera(),
        &Rotation3::identity(),
        &Pinhole::new(20.0, 20.0, 119.5, 66.5).unwrap(),
    )));
    assert!(!interpolates(&bench, &maps, (240, 134)));
}

fn random_image(w: usize, h: usize, rng: &mut ChaCha8Rng) -> RgbImage {
    let mut img = RgbImage::new(w, h, [0; 3]).unwrap();
    for p in img.as_mut_slice() {
        *p = [rng.random(), rng.random(), rng.random()];
    }
    img
}

/// Rotations of up to ~6° (parts of the output uncovered) and one behind the camera.
fn random_maps(n: usize, rng: &mut ChaCha8Rng) -> Vec<PixelMap> {
    let cam = Pinhole::new(80.0, 80.0, 49.5, 29.5).unwrap();
    let out = Pinhole::new(80.0, 80.0, 39.5, 23.5).unwrap();
    (0..n)
        .map(|_| {
            let w = Vector3::new(
                rng.random_range(-0.1..0.1),
                rng.random_range(-0.1..0.1),
                rng.random_range(-0.1..0.1),
            );
            PixelMap::new(&source_from_output_matrix(
                &cam,
                &Rotation3::from_scaled_axis(w),
                &out,
            ))
        })
        .chain(std::iter::once(PixelMap::new(&source_from_output_matrix(
            &cam,
            &Rotation3::from_scaled_axis(Vector3::new(0.0, 3.0, 0.0)),
            &out,
        ))))
        .collect()
}

/// The SWAR kernel against the scalar bilinear sampler `sample_rgb_u8` (its own
/// floor and weight rounding): coverage identical, values within one grey level
/// (weight rounding ties), nearly all equal.
#[test]
fn kernel_warp_matches_the_scalar_bilinear_sampler() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let src = random_image(100, 60, &mut rng);
    let packed = PackedFrame::from_rgb(&src);
    let (mut equal, mut total) = (0usize, 0usize);
    for map in random_maps(6, &mut rng) {
        let mut out = RgbImage::new(80, 48, [0; 3]).unwrap();
        let mut valid = Image::new(80, 48, 0u8).unwrap();
        let n = warp_rgb_into(&packed, &map, &mut out, &mut valid, Parallelism::Serial).unwrap();
        let mut covered = 0;
        for y in 0..48 {
            for x in 0..80 {
                let (u, v) = map.apply(x as f32, y as f32);
                let want = sample_rgb_u8(&src, u, v);
                let got = out.as_slice()[y * 80 + x];
                assert_eq!(
                    valid.as_slice()[y * 80 + x] == 1,
                    want.is_some(),
                    "({x}, {y})"
                );
                let want = want.unwrap_or([0; 3]);
                covered += usize::from(valid.as_slice()[y * 80 + x] == 1);
                for c in 0..3 {
                    assert!(
                        (i32::from(got[c]) - i32::from(want[c])).abs() <= 1,
                        "({x}, {y}) channel {c}: {} vs {}",
                        got[c],
                        want[c]
                    );
                }
                equal += usize::from(got == want);
                total += 1;
            }
        }
        assert_eq!(n, covered);
    }
    assert!(equal * 100 >= total * 99, "{equal} of {total} equal");
}

/// The direct average of the kernel against the mean of the scalar samples; the
/// validity mask is coverage by every frame.
#[test]
fn kernel_average_matches_the_mean_of_scalar_samples() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let frames: Vec<RgbImage> = (0..6).map(|_| random_image(100, 60, &mut rng)).collect();
    // Six partly covering rotations (without the map behind the camera).
    let maps = &random_maps(6, &mut rng)[..6];
    let packed: Vec<PackedFrame> = frames.iter().map(PackedFrame::from_rgb).collect();
    let mut out = RgbImage::new(80, 48, [0; 3]).unwrap();
    let mut valid = Image::new(80, 48, 0u8).unwrap();
    let n = direct_into(&packed, maps, &mut out, &mut valid, Parallelism::Serial).unwrap();
    let mut nvalid = 0;
    for y in 0..48 {
        for x in 0..80 {
            let samples: Vec<[u8; 3]> = frames
                .iter()
                .zip(maps)
                .filter_map(|(f, m)| {
                    let (u, v) = m.apply(x as f32, y as f32);
                    sample_rgb_u8(f, u, v)
                })
                .collect();
            let ok = samples.len() == frames.len();
            assert_eq!(valid.as_slice()[y * 80 + x] == 1, ok);
            nvalid += usize::from(ok);
            let got = out.as_slice()[y * 80 + x];
            for c in 0..3 {
                let want = if samples.is_empty() {
                    0.0
                } else {
                    samples.iter().map(|s| f64::from(s[c])).sum::<f64>() / samples.len() as f64
                };
                assert!(
                    (f64::from(got[c]) - want).abs() <= 1.5,
                    "({x}, {y}): {got:?}"
                );
            }
        }
    }
    assert_eq!(n, nvalid);
    assert!(nvalid > 0 && nvalid < 80 * 48);
}

/// The vector tap gather of packed frames (permutes within one or two rows, scalar
/// fallback for wider spans) gives exactly the taps of the per-pixel path (an
/// `RgbImage` source, which has no packed rows): same outputs bit for bit, for
/// rolls up to ~45 degrees (groups over two or more rows), a 2.5x minification
/// (spans over 15 columns) and partial coverage.
#[test]
fn vector_gather_equals_the_per_pixel_gather() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let src = random_image(100, 60, &mut rng);
    let packed = PackedFrame::from_rgb(&src);
    let cam = Pinhole::new(80.0, 80.0, 49.5, 29.5).unwrap();
    let mut maps = random_maps(6, &mut rng);
    for (roll, f_out) in [
        (0.02, 80.0),
        (0.3, 80.0),
        (0.8, 80.0),
        (0.05, 32.0),
        (0.0, 120.0),
    ] {
        let out = Pinhole::new(f_out, f_out, 39.5, 23.5).unwrap();
        maps.push(PixelMap::new(&source_from_output_matrix(
            &cam,
            &Rotation3::from_scaled_axis(Vector3::new(0.01, -0.02, roll)),
            &out,
        )));
    }
    // Every map but the one behind the camera covers part of the output.
    let mut covered = 0;
    for map in &maps {
        let mut a = RgbImage::new(80, 48, [0; 3]).unwrap();
        let mut b = RgbImage::new(80, 48, [0; 3]).unwrap();
        let mut va = Image::new(80, 48, 0u8).unwrap();
        let mut vb = Image::new(80, 48, 0u8).unwrap();
        let na = warp_rgb_into(&packed, map, &mut a, &mut va, Parallelism::Serial).unwrap();
        let nb = warp_rgb_into(&src, map, &mut b, &mut vb, Parallelism::Serial).unwrap();
        assert_eq!(na, nb);
        covered += usize::from(na > 0);
        assert_eq!(va.as_slice(), vb.as_slice());
        assert_eq!(a.as_slice(), b.as_slice());
    }
    assert_eq!(covered, maps.len() - 1);
}

/// The parallel box downsampling gives the values of `embodied_core`'s.
#[test]
fn box_downsampling_matches_embodied_core() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let img = random_image(301, 263, &mut rng);
    for factor in [1, 2, 3, 4, 5, 8] {
        let mut want = RgbImage::new(1, 1, [0; 3]).unwrap();
        img.downsample_box_into(factor, &mut want).unwrap();
        for parallel in [Parallelism::Serial, Parallelism::Rows] {
            let mut got = RgbImage::new(1, 1, [0; 3]).unwrap();
            downsample_box_rgb_into(&img, factor, &mut got, parallel).unwrap();
            assert_eq!(got, want, "factor {factor}");
        }
    }
    // Factor 4's groups of 8 output pixels: widths that end a group exactly at the
    // image's end (where the last 16-byte load would leave the image), one that leaves
    // a remainder of input columns, and rows shorter than a group; extreme values
    // (sums up to 16 x 255, rounding at every half).
    for (w, h) in [(320, 180), (64, 8), (32, 4), (33, 7), (130, 9), (1280, 12)] {
        for bright in [false, true] {
            let mut img = random_image(w, h, &mut rng);
            if bright {
                for p in img.as_mut_slice() {
                    *p = p.map(|c| if c > 127 { 255 } else { c / 16 * 16 + 8 });
                }
            }
            let mut want = RgbImage::new(1, 1, [0; 3]).unwrap();
            img.downsample_box_into(4, &mut want).unwrap();
            let mut got = RgbImage::new(1, 1, [0; 3]).unwrap();
            downsample_box_rgb_into(&img, 4, &mut got, Parallelism::Serial).unwrap();
            assert_eq!(got, want, "{w} x {h}");
        }
    }
    let mut out = RgbImage::new(1, 1, [0; 3]).unwrap();
    assert!(downsample_box_rgb_into(&img, 0, &mut out, Parallelism::Serial).is_err());
    assert!(downsample_box_rgb_into(&img, 400, &mut out, Parallelism::Serial).is_err());
}

/// The 16-bit lane sums hold at most `MAX_FRAMES` frames: larger windows are errors.
#[test]
fn recursive_window_capacity_is_bounded_by_the_lane_width() {
    use crate::averaging::{MAX_FRAMES, RecursiveAverage};
    assert!(RecursiveAverage::new(8, 8, MAX_FRAMES).is_ok());
    assert!(RecursiveAverage::new(8, 8, MAX_FRAMES + 1).is_err());
    assert!(RecursiveAverage::new(8, 8, 0).is_err());
    assert!(RecursiveAverage::new(0, 8, 4).is_err());
}
