#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Distorted (fisheye) frames sampled once: the composed map output pixel -> virtual
//! pinhole -> fisheye pixel (the `f32` lens, `amc_stabilize::lens`) against exact `f64`
//! projection through the Kannala–Brandt model,
//! the single-pass kernel against scalar sampling at those positions, and the stabilized
//! output against the ideal pinhole view rendered directly from the scene.

use amc_stabilize::averaging::{RecursiveAverage, direct_into_distorted};
use amc_stabilize::lens::SourceLens;
use amc_stabilize::metrics::{self, Scratch};
use amc_stabilize::warp::{
    PixelMap, distorted_source_position, remap_rgb_into, sample_rgb_u8, source_from_output_matrix,
    warp_rgb_into,
};
use amc_stabilize::{Mode, Parallelism, Stabilizer, StabilizerParams};
use embodied_core::camera::{Camera, KannalaBrandt, Pinhole, UndistortMap};
use embodied_core::image::{GrayImage, Image, RgbImage};
use embodied_core::so3;
use embodied_core::texture::natural_texture;
use nalgebra::{Rotation3, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const W: usize = 320;
const H: usize = 180;

/// A strongly distorted Kannala–Brandt camera (~116° horizontal field of view).
fn fisheye() -> KannalaBrandt {
    KannalaBrandt::new(100.0, 100.0, 159.5, 89.5, [0.05, -0.02, 0.005, -0.001]).unwrap()
}

/// Its pinhole virtual camera (same `fx, fy, cx, cy`) and its lens.
fn virtual_camera_and_lens() -> (Pinhole, SourceLens) {
    let virt = Pinhole::new(100.0, 100.0, 159.5, 89.5).unwrap();
    let lens = SourceLens::new(&Camera::new(W, H, fisheye()).unwrap()).unwrap();
    assert_eq!(lens.virtual_camera(), &virt);
    (virt, lens)
}

/// The undistortion table of the two-pass reference (undistort, then warp).
fn table() -> UndistortMap {
    let (virt, _) = virtual_camera_and_lens();
    UndistortMap::new(
        &Camera::new(W, H, fisheye()).unwrap(),
        &Camera::new(W, H, virt).unwrap(),
        None,
    )
    .unwrap()
}

/// A cropped output view of the virtual camera, rotated by `source_from_output`.
fn output_map(virt: &Pinhole, source_from_output: &Rotation3<f64>) -> (Pinhole, PixelMap) {
    let out = Pinhole::new(100.0, 100.0, 159.5 - 32.0, 89.5 - 18.0).unwrap();
    let map = PixelMap::new(&source_from_output_matrix(virt, source_from_output, &out));
    (out, map)
}

#[test]
fn composed_coordinates_match_exact_fisheye_projection() {
    let fe = fisheye();
    let (virt, lens) = virtual_camera_and_lens();
    let (ow, oh) = (W - 64, H - 36);
    let mut worst = 0.0f64;
    let mut covered = 0usize;
    for w in [
        Vector3::new(0.0, 0.0, 0.0),
        Vector3::new(0.03, -0.05, 0.02),
        Vector3::new(-0.08, 0.06, -0.04),
    ] {
        let r = so3::exp(&w);
        let (out, map) = output_map(&virt, &r);
        for y in 0..oh {
            for x in 0..ow {
                let ray = r * out.unproject(&Vector2::new(x as f64, y as f64)).unwrap();
                let got = distorted_source_position(&map, &lens, x as f32, y as f32);
                // Every ray of these views is inside the lens's monotonic range.
                let exact = fe.project(&ray).unwrap();
                let (u, v) = got.unwrap_or_else(|| panic!("({x}, {y}) has no source"));
                let e = (f64::from(u) - exact.x).hypot(f64::from(v) - exact.y);
                worst = worst.max(e);
                covered += 1;
            }
        }
    }
    eprintln!("composed map: worst error {worst:.2e} px over {covered} pixels");
    assert_eq!(covered, 3 * ow * oh);
    // f32 arithmetic on ~160 px coordinates: ~1e-5 px; the arctangent's 1.4e-7 rad is
    // 1.4e-5 px at this focal length.
    assert!(worst < 1e-4, "composed map error {worst} px");
}

#[test]
fn single_pass_kernel_matches_scalar_sampling_at_the_composed_positions() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut src = RgbImage::new(W, H, [0; 3]).unwrap();
    for p in src.as_mut_slice() {
        *p = [rng.random(), rng.random(), rng.random()];
    }
    let (virt, lens) = virtual_camera_and_lens();
    // Rotations large enough that part of the output is uncovered.
    let r = so3::exp(&Vector3::new(0.2, -0.7, 0.1));
    let (_, map) = output_map(&virt, &r);
    let (ow, oh) = (W - 64, H - 36);
    let mut out = RgbImage::new(ow, oh, [0; 3]).unwrap();
    let mut valid = Image::new(ow, oh, 0u8).unwrap();
    let n = direct_into_distorted(
        &[&src],
        &[map],
        &lens,
        &mut out,
        &mut valid,
        Parallelism::Serial,
    )
    .unwrap();
    let (mut equal, mut nvalid) = (0usize, 0usize);
    for y in 0..oh {
        for x in 0..ow {
            let want = distorted_source_position(&map, &lens, x as f32, y as f32)
                .and_then(|(u, v)| sample_rgb_u8(&src, u, v));
            let ok = valid[(x, y)] == 1;
            assert_eq!(ok, want.is_some(), "({x}, {y}) coverage");
            nvalid += usize::from(ok);
            let want = want.unwrap_or([0; 3]);
            let got = out[(x, y)];
            // The kernel interpolates the lens between knots (within 1e-3 px of these
            // exact positions, `kernel::MAX_INTERPOLATION_ERROR_PX`), and quantizes each
            // weight to 1/256: an error below 1/512 px moves each of the two weights by at
            // most one step where the position lies near a rounding boundary, and a step
            // changes the value by less than one grey level, so two where both do (seen:
            // (12, 37), fractions 223.49 / 256 and 183.48 / 256).
            for c in 0..3 {
                assert!(
                    (i32::from(got[c]) - i32::from(want[c])).abs() <= 2,
                    "({x}, {y}) got {got:?} want {want:?}"
                );
            }
            equal += usize::from(got == want);
        }
    }
    assert_eq!(n, nvalid);
    assert!(nvalid > 0 && nvalid < ow * oh, "{nvalid} valid");
    assert!(equal * 100 >= nvalid * 99, "{equal} of {nvalid} equal");
    // The recursive average's warp uses the same sampler.
    let mut rec = RecursiveAverage::new(ow, oh, 2).unwrap();
    rec.push_distorted(&src, &map, &lens, Parallelism::Serial)
        .unwrap();
    let mut out2 = RgbImage::new(ow, oh, [0; 3]).unwrap();
    let mut valid2 = Image::new(ow, oh, 0u8).unwrap();
    assert_eq!(rec.render_into(&mut out2, &mut valid2), n);
    assert_eq!(out2, out);
    assert_eq!(valid2, valid);
    // A source of the wrong size is an error, not a panic.
    let small = RgbImage::new(W / 2, H / 2, [0; 3]).unwrap();
    assert!(
        direct_into_distorted(
            &[&small],
            &[map],
            &lens,
            &mut out,
            &mut valid,
            Parallelism::Serial
        )
        .is_err()
    );
    assert!(
        rec.push_distorted(&small, &map, &lens, Parallelism::Serial)
            .is_err()
    );
}

/// The scene: a smooth texture (magnified, so that bilinear interpolation is accurate)
/// seen by a camera `cam` with orientation `r_0i` (camera directions to frame-0 ones).
fn render(tex: &GrayImage, cam: &Camera, r_0i: &Rotation3<f64>) -> RgbImage {
    let tex_cam = Pinhole::new(60.0, 60.0, 449.5, 299.5).unwrap();
    Image::from_fn(cam.width(), cam.height(), |x, y| {
        let v = match cam
            .unproject(&Vector2::new(x as f64, y as f64))
            .and_then(|ray| tex_cam.project(&(r_0i * ray)))
        {
            Ok(p) => tex.sample_bilinear(p.x as f32, p.y as f32).unwrap_or(0.0),
            Err(_) => 0.0,
        };
        let b = (v * 255.0).round().clamp(0.0, 255.0) as u8;
        [b, b, b]
    })
    .unwrap()
}

fn rot_of(q: [f64; 4]) -> Rotation3<f64> {
    so3::quat_to_rotation(&so3::quat_from_wxyz(q).unwrap())
}

#[test]
fn fisheye_output_is_sampled_once_and_matches_the_ideal_pinhole_view() {
    let tex = natural_texture(900, 600, 5).unwrap();
    let cam = Camera::new(W, H, fisheye()).unwrap();
    let lut = table();
    for mode in [Mode::Smooth, Mode::Saccade] {
        let params = StabilizerParams {
            downsample: 1,
            mode,
            n_avg: 1,
            ..StabilizerParams::default()
        };
        let mut stab = Stabilizer::new(cam, 60.0, params).unwrap();
        let (ow, oh) = stab.output_size();
        let out_cam = *stab.output_camera();
        let src_cam = *stab.processing_camera();
        // A slow turn (~0.4 px per frame): sub-pixel positions in the virtual camera.
        let mut out = stab.output_buffer();
        let mut frame = RgbImage::new(W, H, [0; 3]).unwrap();
        for i in 0..6 {
            let r_0i = so3::exp(&(Vector3::new(1.0, -0.7, 0.3) * (0.004 * i as f64)));
            frame = render(&tex, &cam, &r_0i);
            stab.push_into(&frame, &mut out).unwrap();
        }
        let (r, view) = (rot_of(out.orientation_wxyz), rot_of(out.view_wxyz));
        // The ideal: the output view rendered directly from the scene.
        let ideal = render(&tex, &Camera::new(ow, oh, out_cam).unwrap(), &view);
        // The previous two-pass rendering: undistort, then warp (5.13).
        let mut undist = RgbImage::new(W, H, [0; 3]).unwrap();
        remap_rgb_into(&frame, &lut, &mut undist, Parallelism::Serial).unwrap();
        let map = PixelMap::new(&source_from_output_matrix(
            &src_cam,
            &(r.inverse() * view),
            &out_cam,
        ));
        let mut two = RgbImage::new(ow, oh, [0; 3]).unwrap();
        let mut two_valid = Image::new(ow, oh, 0u8).unwrap();
        warp_rgb_into(&undist, &map, &mut two, &mut two_valid, Parallelism::Serial).unwrap();
        assert!(out.valid_fraction > 0.95, "valid {}", out.valid_fraction);
        // RMS in grey levels.
        let rms = |a: &RgbImage, b: &RgbImage| {
            metrics::rms_difference(a, b, Some(&out.valid)).unwrap() * 255.0
        };
        let (rms_single, rms_two, rms_between) = (
            rms(&out.image, &ideal),
            rms(&two, &ideal),
            rms(&out.image, &two),
        );
        let mut s = Scratch::default();
        let mut sharp = |a: &RgbImage| metrics::sharpness(a, Some(&out.valid), &mut s).unwrap();
        let (sharp_ideal, sharp_single, sharp_two) =
            (sharp(&ideal), sharp(&out.image), sharp(&two));
        eprintln!(
            "{mode:?}: RMS vs ideal single {rms_single:.2}, two-pass {rms_two:.2}, between \
             {rms_between:.2}; sharpness ideal {sharp_ideal:.4} single {sharp_single:.4} \
             two-pass {sharp_two:.4}"
        );
        assert!(
            rms_single < rms_two,
            "single {rms_single} vs two-pass {rms_two}"
        );
        assert!(
            sharp_single > sharp_two,
            "single {sharp_single} vs two {sharp_two}"
        );
        assert!(rms_single < 4.0, "RMS vs the ideal view {rms_single}");
        assert!(rms_between < 8.0, "RMS single vs two-pass {rms_between}");
    }
}

/// Full-resolution output of a distorted camera (`OutputSize::Full`, the lens at full
/// resolution): with a static camera, each output pixel is the bilinear sample of the
/// fisheye frame at the exact `f64` projection of its ray through the Kannala–Brandt
/// model, to within rounding (random pixels,
/// ~100 grey levels per pixel of gradient, so a coordinate error of 1e-3 px shows as
/// ~0.1 grey level on average).
#[test]
fn full_resolution_fisheye_output_samples_the_exact_projection() {
    let cam = Camera::new(W, H, fisheye()).unwrap();
    let params = StabilizerParams {
        downsample: 2,
        output: amc_stabilize::OutputSize::Full,
        ..StabilizerParams::default()
    };
    let mut stab = Stabilizer::new(cam, 60.0, params).unwrap();
    // Random pixels: any error in the composed coordinates shows (a static camera keeps
    // the estimate at the identity whatever the content).
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut frame = RgbImage::new(W, H, [0; 3]).unwrap();
    for p in frame.as_mut_slice() {
        *p = [rng.random(), rng.random(), rng.random()];
    }
    let mut out = stab.output_buffer();
    for _ in 0..3 {
        stab.push_into(&frame, &mut out).unwrap();
    }
    assert_eq!(out.image.dimensions(), (W, H));
    let oc = *stab.output_camera();
    let (mut worst, mut sum, mut n) = (0i32, 0.0, 0.0);
    for y in 0..H {
        for x in 0..W {
            let ray = oc.unproject(&Vector2::new(x as f64, y as f64)).unwrap();
            let p = fisheye().project(&ray).unwrap();
            let want = sample_rgb_u8(&frame, p.x as f32, p.y as f32).unwrap();
            let d = (i32::from(want[0]) - i32::from(out.image[(x, y)][0])).abs();
            worst = worst.max(d);
            sum += f64::from(d);
            n += 1.0;
        }
    }
    eprintln!(
        "full resolution: worst {worst}, mean {} grey levels",
        sum / n
    );
    assert!(out.valid_fraction > 0.999, "valid {}", out.valid_fraction);
    // Measured: worst 1, mean 0.0033 (the closed-form lens, evaluated at every 8th pixel
    // and interpolated by cubics in between: ties of the 1/256 weight rounding; 0.0009
    // with the lens at every pixel). The interpolated undistortion table this replaced
    // (~6e-4 px) gave worst 2, mean 0.063; one at half resolution (~2.5e-3 px) 0.23.
    assert!(
        worst <= 1 && sum / n < 0.01,
        "worst {worst}, mean {}",
        sum / n
    );
}
