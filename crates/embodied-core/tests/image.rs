//! Tests of `embodied_core::image`: sampling, gradients, pyramids, downsampling and I/O.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use embodied_core::Error;
use embodied_core::image::{
    GaussianPyramid, GrayImage, Image, RgbImage, load_gray, load_rgb, save_gray, save_rgb,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn affine_image(w: usize, h: usize, a: f32, b: f32, c: f32) -> GrayImage {
    Image::from_fn(w, h, |x, y| a * x as f32 + b * y as f32 + c).unwrap()
}

fn temp_dir(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("embodied-core-image-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn constructors_validate_sizes() {
    assert!(matches!(
        Image::from_vec(3, 2, vec![0.0f32; 5]),
        Err(Error::DimensionMismatch {
            expected: 6,
            got: 5,
            ..
        })
    ));
    assert!(matches!(
        Image::from_vec(0, 2, Vec::<f32>::new()),
        Err(Error::InvalidArgument { .. })
    ));
    assert!(matches!(
        Image::new(4, 0, 0u8),
        Err(Error::InvalidArgument { .. })
    ));
    assert!(matches!(
        Image::new(usize::MAX, 2, 0u8),
        Err(Error::InvalidArgument { .. })
    ));
    let img = Image::from_vec(3, 2, vec![0, 1, 2, 3, 4, 5]).unwrap();
    assert_eq!(img.dimensions(), (3, 2));
    assert_eq!(img.len(), 6);
}

#[test]
fn accessors_are_row_major() {
    let mut img = Image::from_fn(4, 3, |x, y| 10 * y + x).unwrap();
    assert_eq!(img.get(1, 2), Some(21));
    assert_eq!(img[(3, 1)], 13);
    assert_eq!(img.get(4, 0), None);
    assert_eq!(img.get(0, 3), None);
    assert_eq!(img.row(1), Some(&[10, 11, 12, 13][..]));
    assert_eq!(img.row(3), None);
    assert_eq!(img.rows().count(), 3);
    img[(0, 0)] = 99;
    img.row_mut(2).unwrap()[0] = 7;
    assert_eq!(img.as_slice()[0], 99);
    assert_eq!(img.get(0, 2), Some(7));
    let doubled = img.map(|v| 2 * v);
    assert_eq!(doubled.get(1, 1), Some(22));
}

#[test]
fn bilinear_is_exact_on_affine_intensity() {
    let (w, h) = (64, 48);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..10 {
        let a = rng.random_range(-0.01f32..0.01);
        let b = rng.random_range(-0.01f32..0.01);
        let c = rng.random_range(0.3f32..0.7);
        let img = affine_image(w, h, a, b, c);
        for _ in 0..500 {
            let x = rng.random_range(0.0..=(w - 1) as f32);
            let y = rng.random_range(0.0..=(h - 1) as f32);
            let v = img.sample_bilinear(x, y).unwrap();
            let expected = a * x + b * y + c;
            assert!(
                (v - expected).abs() < 2e-6,
                "at ({x}, {y}): {v} vs {expected}"
            );
            assert_eq!(img.sample_bilinear_masked(x, y), (v, true));
        }
    }
}

#[test]
fn bilinear_border_is_valid_and_outside_is_none() {
    let (w, h) = (10, 7);
    let img = affine_image(w, h, 0.05, 0.1, 0.1);
    let f = |x: f32, y: f32| 0.05 * x + 0.1 * y + 0.1;
    let (xm, ym) = ((w - 1) as f32, (h - 1) as f32);
    for (x, y) in [
        (0.0, 0.0),
        (xm, 0.0),
        (0.0, ym),
        (xm, ym),
        (xm, 2.5),
        (3.25, ym),
    ] {
        let v = img.sample_bilinear(x, y).unwrap();
        assert!((v - f(x, y)).abs() < 1e-6, "border ({x}, {y})");
    }
    let eps = 1e-3;
    for (x, y) in [
        (-eps, 1.0),
        (xm + eps, 1.0),
        (1.0, -eps),
        (1.0, ym + eps),
        (f32::NAN, 1.0),
        (1.0, f32::INFINITY),
    ] {
        assert_eq!(img.sample_bilinear(x, y), None, "outside ({x}, {y})");
        assert_eq!(img.sample_bilinear_masked(x, y), (0.0, false));
    }
    // A one-pixel-wide image: only x = 0 is inside, and y interpolates.
    let column = Image::from_vec(1, 3, vec![0.0f32, 0.5, 1.0]).unwrap();
    assert_eq!(column.sample_bilinear(0.0, 1.5), Some(0.75));
    assert_eq!(column.sample_bilinear(0.1, 1.0), None);
}

#[test]
fn rgb_bilinear_is_exact_per_channel_on_affine_colour() {
    let img: RgbImage = Image::from_fn(20, 12, |x, y| {
        [(2 * x + 3 * y) as u8, (5 * x + y + 10) as u8, 100]
    })
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..500 {
        let x = rng.random_range(0.0..=19.0f32);
        let y = rng.random_range(0.0..=11.0f32);
        let [r, g, b] = img.sample_bilinear(x, y).unwrap();
        assert!((r - (2.0 * x + 3.0 * y)).abs() < 1e-4);
        assert!((g - (5.0 * x + y + 10.0)).abs() < 1e-4);
        assert!((b - 100.0).abs() < 1e-4);
    }
    assert_eq!(img.sample_bilinear(19.01, 0.0), None);
}

#[test]
fn to_gray_uses_rec601_weights() {
    let img: RgbImage =
        Image::from_vec(4, 1, vec![[255, 0, 0], [0, 255, 0], [0, 0, 255], [255; 3]]).unwrap();
    let g = img.to_gray();
    let expected = [0.299, 0.587, 0.114, 1.0];
    for (v, e) in g.as_slice().iter().zip(expected) {
        assert!((v - e).abs() < 1e-6, "{v} vs {e}");
    }
    let mut out = GrayImage::new(1, 1, 0.0).unwrap();
    img.to_gray_into(&mut out);
    assert_eq!(out, g);
}

/// Checks `g` against `expected` on pixels at least `margin` from the border.
fn assert_interior(g: &GrayImage, margin: usize, tol: f32, expected: impl Fn(f32, f32) -> f32) {
    for y in margin..g.height() - margin {
        for x in margin..g.width() - margin {
            let v = g[(x, y)];
            let e = expected(x as f32, y as f32);
            assert!((v - e).abs() <= tol, "at ({x}, {y}): {v} vs {e}");
        }
    }
}

#[test]
fn gradients_recover_the_slope_of_a_linear_ramp() {
    let (a, b) = (0.013f32, -0.007f32);
    let img = affine_image(31, 23, a, b, 0.5);
    let (sx, sy) = img.sobel();
    assert_interior(&sx, 1, 1e-6, |_, _| a);
    assert_interior(&sy, 1, 1e-6, |_, _| b);
    let (cx, cy) = img.central_differences();
    assert_interior(&cx, 1, 1e-6, |_, _| a);
    assert_interior(&cy, 1, 1e-6, |_, _| b);
    // Replicated border: one-sided half difference on the first column.
    assert!((cx[(0, 5)] - 0.5 * a).abs() < 1e-6);
    // The `_into` variants resize a wrongly sized output and agree.
    let mut gx = GrayImage::new(2, 2, 0.0).unwrap();
    let mut gy = GrayImage::new(2, 2, 0.0).unwrap();
    img.sobel_into(&mut gx, &mut gy);
    assert_eq!((gx, gy), (sx, sy));
    let mut gx = GrayImage::new(31, 23, 9.0).unwrap();
    let mut gy = GrayImage::new(31, 23, 9.0).unwrap();
    img.central_differences_into(&mut gx, &mut gy);
    assert_eq!((gx, gy), (cx, cy));
}

#[test]
fn gradients_are_exact_on_quadratics() {
    // f = s^2 (x^2 + x y + y^2): grad = s^2 (2x + y, x + 2y); both stencils are exact.
    let s2 = 1e-4f32;
    let img = Image::from_fn(25, 19, |x, y| {
        let (x, y) = (x as f32, y as f32);
        s2 * (x * x + x * y + y * y)
    })
    .unwrap();
    let (sx, sy) = img.sobel();
    let (cx, cy) = img.central_differences();
    let tol = 1e-6;
    assert_interior(&sx, 1, tol, |x, y| s2 * (2.0 * x + y));
    assert_interior(&sy, 1, tol, |x, y| s2 * (x + 2.0 * y));
    assert_interior(&cx, 1, tol, |x, y| s2 * (2.0 * x + y));
    assert_interior(&cy, 1, tol, |x, y| s2 * (x + 2.0 * y));
}

#[test]
fn gradient_error_on_a_smooth_wave_is_second_order() {
    // f = 0.5 + 0.4 sin(k x) cos(k y). The stencils' exact responses are
    //   central: sin(k) / k * f_x        = (1 - k^2/6 + ...) f_x
    //   Sobel:   sin(k) (1 + cos k) / 2k * f_x = (1 - 5 k^2/12 + ...) f_x,
    // i.e. second order in the pixel step; check both the exact response and its order.
    for k in [0.1f32, 0.2, 0.4] {
        let img = Image::from_fn(40, 40, |x, y| {
            0.5 + 0.4 * (k * x as f32).sin() * (k * y as f32).cos()
        })
        .unwrap();
        let fx = |x: f32, y: f32| 0.4 * k * (k * x).cos() * (k * y).cos();
        let central = k.sin() / k;
        let sobel = k.sin() * (1.0 + k.cos()) / (2.0 * k);
        let (cx, _) = img.central_differences();
        let (sx, _) = img.sobel();
        assert_interior(&cx, 1, 2e-6, |x, y| central * fx(x, y));
        assert_interior(&sx, 1, 2e-6, |x, y| sobel * fx(x, y));
        let k2 = k * k;
        assert!(((1.0 - central) / (k2 / 6.0) - 1.0).abs() < 0.02);
        assert!(((1.0 - sobel) / (5.0 * k2 / 12.0) - 1.0).abs() < 0.05);
    }
}

#[test]
fn pyramid_sizes_and_constant_image() {
    let img = GrayImage::new(37, 20, 0.25).unwrap();
    let pyr = GaussianPyramid::new(&img, 4).unwrap();
    let sizes: Vec<_> = pyr.levels().iter().map(|l| l.dimensions()).collect();
    assert_eq!(sizes, vec![(37, 20), (19, 10), (10, 5), (5, 3)]);
    for level in pyr.levels() {
        assert!(level.as_slice().iter().all(|&v| (v - 0.25).abs() < 1e-7));
    }
    assert_eq!(pyr.num_levels(), 4);
    assert!(pyr.level(4).is_none());
    assert!(matches!(
        GaussianPyramid::new(&img, 0),
        Err(Error::InvalidArgument { name: "levels", .. })
    ));
    // A 1 x 1 image stays 1 x 1.
    let dot = GrayImage::new(1, 1, 0.5).unwrap();
    assert_eq!(dot.pyr_down(), dot);
}

#[test]
fn pyramid_preserves_a_ramp_at_x0_equal_2_pow_l_x_l() {
    // The binomial kernel is symmetric, so it maps a linear ramp to itself: level l pixel
    // (x_l, y_l) must equal the ramp at (2^l x_l, 2^l y_l), which pins down the coordinate
    // relation (away from the replicated border, 2 pixels at every level).
    let (a, b, c) = (0.004f32, 0.003f32, 0.1f32);
    let img = affine_image(101, 67, a, b, c);
    let pyr = GaussianPyramid::new(&img, 4).unwrap();
    for (l, level) in pyr.levels().iter().enumerate() {
        let s = (1 << l) as f32;
        assert_interior(level, 2, 1e-5, |x, y| a * s * x + b * s * y + c);
    }
}

#[test]
fn pyramid_of_a_smooth_image_approximates_the_subsampled_original() {
    let f = |x: f32, y: f32| 0.5 + 0.3 * (0.03 * x).sin() * (0.025 * y + 0.4).cos();
    let img = Image::from_fn(160, 120, |x, y| f(x as f32, y as f32)).unwrap();
    let pyr = GaussianPyramid::new(&img, 4).unwrap();
    for (l, level) in pyr.levels().iter().enumerate() {
        let s = (1 << l) as f32;
        // Blurring by a kernel of variance v per axis changes a smooth f by about
        // v/2 (f_xx + f_yy); the accumulated variance at level l, in level-0 pixels, is
        // sum_{i<l} 4^i = (4^l - 1)/3 (each binomial pass has variance 1 in its level's
        // pixels). Allow 20% over that leading-order bound.
        let var = ((1u32 << (2 * l)) - 1) as f32 / 3.0;
        let tol = 1.2 * 0.5 * var * 0.3 * (0.03f32.powi(2) + 0.025f32.powi(2)) + 1e-5;
        assert_interior(level, 2, tol, |x, y| f(s * x, s * y));
    }
}

#[test]
fn pyramid_rebuild_reuses_buffers_and_matches_new() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let a = Image::from_fn(50, 30, |_, _| rng.random::<f32>()).unwrap();
    let b = Image::from_fn(50, 30, |_, _| rng.random::<f32>()).unwrap();
    let mut pyr = GaussianPyramid::new(&a, 3).unwrap();
    let ptrs: Vec<_> = pyr.levels().iter().map(|l| l.as_slice().as_ptr()).collect();
    pyr.rebuild(&b);
    let fresh = GaussianPyramid::new(&b, 3).unwrap();
    assert_eq!(pyr.levels(), fresh.levels());
    let after: Vec<_> = pyr.levels().iter().map(|l| l.as_slice().as_ptr()).collect();
    assert_eq!(ptrs, after, "rebuild of the same size must not reallocate");
    // pyr_down_into agrees with pyr_down.
    let mut out = GrayImage::new(1, 1, 0.0).unwrap();
    let mut scratch = Vec::new();
    b.pyr_down_into(&mut out, &mut scratch);
    assert_eq!(out, b.pyr_down());
}

#[test]
fn box_downsampling_of_a_ramp_is_the_block_mean() {
    let (a, b, c) = (0.01f32, 0.02f32, 0.05f32);
    let img = affine_image(37, 21, a, b, c);
    for factor in [1usize, 2, 3, 4, 7, 8] {
        let small = img.downsample_box(factor).unwrap();
        assert_eq!(small.dimensions(), (37 / factor, 21 / factor));
        let f = factor as f32;
        let centre = (f - 1.0) / 2.0;
        assert_interior(&small, 0, 2e-6, |x, y| {
            a * (f * x + centre) + b * (f * y + centre) + c
        });
    }
    let mut out = GrayImage::new(1, 1, 0.0).unwrap();
    img.downsample_box_into(4, &mut out).unwrap();
    assert_eq!(out, img.downsample_box(4).unwrap());
}

#[test]
fn box_downsampling_rgb_rounds_the_block_mean() {
    let img: RgbImage = Image::from_fn(17, 9, |x, y| {
        [(10 * x) as u8, (20 * y) as u8, (x + y) as u8]
    })
    .unwrap();
    for factor in [1usize, 2, 3, 4, 5, 8] {
        let small = img.downsample_box(factor).unwrap();
        assert_eq!(small.dimensions(), (17 / factor, 9 / factor));
        let f = factor as f32;
        for y in 0..small.height() {
            for x in 0..small.width() {
                let x0 = f * x as f32 + (f - 1.0) / 2.0;
                let y0 = f * y as f32 + (f - 1.0) / 2.0;
                let expected = [10.0 * x0, 20.0 * y0, x0 + y0];
                let got = small[(x, y)];
                for ch in 0..3 {
                    assert!(
                        (f32::from(got[ch]) - expected[ch]).abs() <= 0.5,
                        "factor {factor} at ({x}, {y}) channel {ch}"
                    );
                }
            }
        }
    }
}

#[test]
fn box_downsampling_rejects_bad_factors() {
    let img = GrayImage::new(8, 5, 0.0).unwrap();
    for factor in [0, 6, 9] {
        assert!(matches!(
            img.downsample_box(factor),
            Err(Error::InvalidArgument { name: "factor", .. })
        ));
    }
    let rgb: RgbImage = Image::new(8, 5, [0; 3]).unwrap();
    assert!(matches!(
        rgb.downsample_box(0),
        Err(Error::InvalidArgument { .. })
    ));
    assert!(rgb.downsample_box(5).is_ok());
}

#[test]
fn png_gray_round_trip_within_one_level() {
    let dir = temp_dir("gray");
    let path = dir.join("gray.png");
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let img = Image::from_fn(33, 17, |_, _| rng.random_range(-0.1f32..1.1)).unwrap();
    save_gray(&path, &img).unwrap();
    let back = load_gray(&path).unwrap();
    assert_eq!(back.dimensions(), img.dimensions());
    for (v, w) in img.as_slice().iter().zip(back.as_slice()) {
        assert!((v.clamp(0.0, 1.0) - w).abs() <= 0.5 / 255.0 + 1e-6);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn png_rgb_round_trip_is_exact_and_gray_load_of_colour_uses_rec601() {
    let dir = temp_dir("rgb");
    let path = dir.join("rgb.png");
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let img: RgbImage = Image::from_fn(21, 13, |_, _| rng.random()).unwrap();
    save_rgb(&path, &img).unwrap();
    assert_eq!(load_rgb(&path).unwrap(), img);
    let gray = load_gray(&path).unwrap();
    for (v, w) in gray.as_slice().iter().zip(img.to_gray().as_slice()) {
        assert!((v - w).abs() < 1e-5);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn png_16_bit_loads_at_full_precision() {
    let dir = temp_dir("gray16");
    let path = dir.join("gray16.png");
    let values: Vec<u16> = (0..64u16).map(|i| i * 1021 + 7).collect();
    image::ImageBuffer::<image::Luma<u16>, _>::from_raw(8, 8, values.clone())
        .unwrap()
        .save(&path)
        .unwrap();
    let img = load_gray(&path).unwrap();
    for (v, raw) in img.as_slice().iter().zip(&values) {
        assert!((v - f32::from(*raw) / 65535.0).abs() < 1e-6);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn loading_a_missing_file_reports_its_path() {
    let path = std::env::temp_dir().join("embodied-core-no-such-file-8d1f.png");
    match load_gray(&path) {
        Err(Error::ImageIo { path: p, .. }) => assert_eq!(p, path),
        other => panic!("expected ImageIo, got {other:?}"),
    }
    assert!(matches!(load_rgb(&path), Err(Error::ImageIo { .. })));
    // Saving into a missing directory also carries the path.
    let bad = path.join("sub").join("x.png");
    let img = GrayImage::new(2, 2, 0.5).unwrap();
    assert!(matches!(save_gray(&bad, &img), Err(Error::ImageIo { path: p, .. }) if p == bad));
}

/// CRC-32 (ISO-HDLC, as PNG chunks use), bitwise: enough for a handful of header bytes.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xedb8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// A PNG file whose header claims `width x height` grey pixels, with a token IDAT: what a
/// hostile or broken file looks like to a loader before it decodes a pixel.
fn png_claiming(width: u32, height: u32) -> Vec<u8> {
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |kind: &[u8], data: &[u8]| {
        png.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        png.extend_from_slice(&body);
        png.extend_from_slice(&crc32(&body).to_be_bytes());
    };
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&width.to_be_bytes());
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[8, 0, 0, 0, 0]); // 8-bit grey, deflate, no filter, no interlace
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01]);
    chunk(b"IEND", &[]);
    png
}

#[test]
fn an_image_above_the_pixel_limit_is_refused_from_its_header() {
    assert_eq!(crc32(b"IEND"), 0xae42_6082, "the PNG CRC of an IEND chunk");
    let dir = temp_dir("huge");
    let path = dir.join("huge.png");
    std::fs::write(&path, png_claiming(20_000, 20_000)).unwrap();
    for result in [load_gray(&path).map(|_| ()), load_rgb(&path).map(|_| ())] {
        match result {
            Err(Error::ImageTooLarge {
                width: 20_000,
                height: 20_000,
                max_pixels,
                ..
            }) => assert_eq!(max_pixels, embodied_core::image::MAX_PIXELS),
            other => panic!("expected ImageTooLarge, got {other:?}"),
        }
    }
    // One row more than the limit allows is refused; a size within it gets past the
    // check (and then fails on the token pixel data, as a decode error).
    let side = 1u32 << 13;
    std::fs::write(&path, png_claiming(side, side + 1)).unwrap();
    assert!(matches!(load_gray(&path), Err(Error::ImageTooLarge { .. })));
    std::fs::write(&path, png_claiming(side, side)).unwrap();
    assert!(matches!(load_gray(&path), Err(Error::ImageIo { .. })));
    let _ = std::fs::remove_dir_all(&dir);
}
