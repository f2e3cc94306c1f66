#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The pieces of Algorithm 1 against independent truths: the SO(3) view filter (5.11), the
//! recursive average (5.15) against the direct one (5.14), warps, and the metrics (5.4.2) on
//! hand-computed images.

use amc_stabilize::averaging::{RecursiveAverage, direct_into};
use amc_stabilize::metrics::{self, FrameMetrics, Scratch, SequenceMetrics};
use amc_stabilize::warp::{PixelMap, source_from_output_matrix, warp_rgb_into};
use amc_stabilize::{Error, Parallelism, ViewFilter};
use embodied_core::camera::Pinhole;
use embodied_core::image::{GrayImage, Image, RgbImage};
use embodied_core::so3;
use nalgebra::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn angle_between(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    so3::log(&(a.inverse() * b)).norm()
}

#[test]
fn view_filter_step_response_follows_the_scalar_recursion() {
    // A step of 10 degrees about a fixed axis: the view stays on the geodesic, so the
    // remaining angle obeys e_{n+1} = e_n (1 - alpha(e_n)), alpha = a + b e (5.11).
    let dt = 1.0 / 60.0;
    let (a, b) = (2.0 * dt, 40.0 * dt);
    let mut f = ViewFilter::for_frame_period(dt, 2.0, 40.0).unwrap();
    let axis = Vector3::new(0.3, -0.8, 0.5).normalize();
    let target = so3::exp(&(axis * 10f64.to_radians()));
    let mut e = 10f64.to_radians();
    for n in 0..400 {
        let v = f.update(&target);
        e *= 1.0 - (a + b * e);
        let got = angle_between(&v, &target);
        assert!(
            (got - e).abs() < 1e-9,
            "step {n}: remaining angle {got} vs scalar recursion {e}"
        );
        // The view lies on the geodesic from I to the target.
        let w = so3::log(&v);
        assert!(w.normalize().dot(&axis) > 1.0 - 1e-9 || w.norm() < 1e-12);
    }
    // Converged: after 400 frames (6.7 s) the remaining angle is (1 - a)^n-small.
    assert!(angle_between(f.view(), &target).to_degrees() < 1e-4);
    // First step moves alpha(10 deg) of the way: a + b * 0.1745 = 0.0333 + 0.1164.
    let mut g = ViewFilter::for_frame_period(dt, 2.0, 40.0).unwrap();
    let v1 = g.update(&target);
    let moved = so3::log(&v1).norm() / 10f64.to_radians();
    assert!((moved - (a + b * 10f64.to_radians())).abs() < 1e-12);
}

#[test]
fn view_filter_lag_under_constant_rotation_matches_the_fixed_point() {
    // Orientation turning at w rad/frame: the steady lag e solves alpha(e) e = w, i.e.
    // b e^2 + a e - w = 0.
    let dt = 1.0 / 60.0;
    let (a, b) = (2.0 * dt, 40.0 * dt);
    let w_per_frame = 30f64.to_radians() * dt; // 30 deg/s
    let axis = Vector3::new(0.0, 1.0, 0.0);
    let mut f = ViewFilter::for_frame_period(dt, 2.0, 40.0).unwrap();
    let mut lag = 0.0;
    for n in 1..=2000 {
        let r = so3::exp(&(axis * (w_per_frame * n as f64)));
        let v = f.update(&r);
        lag = angle_between(&v, &r);
    }
    // After the update the view lags by e' = e (1 - alpha(e)) where e is the lag before
    // the update, which is e' + w at steady state.
    let e = (-a + (a * a + 4.0 * b * w_per_frame).sqrt()) / (2.0 * b);
    let expected_after = e - w_per_frame;
    assert!(
        (lag - expected_after).abs() < 1e-6,
        "steady lag {lag} rad vs fixed point {expected_after} rad"
    );
}

#[test]
fn view_filter_rejects_bad_parameters() {
    assert!(matches!(
        ViewFilter::for_frame_period(0.0, 2.0, 40.0),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(ViewFilter::new(-0.1, 1.0, Rotation3::identity()).is_err());
    assert!(ViewFilter::new(0.1, f64::NAN, Rotation3::identity()).is_err());
}

fn random_rgb(w: usize, h: usize, rng: &mut ChaCha8Rng) -> RgbImage {
    Image::from_fn(w, h, |_, _| [rng.random(), rng.random(), rng.random()]).unwrap()
}

#[test]
fn recursive_average_equals_the_direct_average_frame_for_frame() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let cam = Pinhole::new(80.0, 80.0, 39.5, 29.5).unwrap();
    let out_cam = Pinhole::new(80.0, 80.0, 29.5, 21.5).unwrap();
    let n_avg = 4;
    let mut rec = RecursiveAverage::new(60, 44, n_avg).unwrap();
    let mut frames = Vec::new();
    let mut maps = Vec::new();
    let mut out_d = RgbImage::new(60, 44, [0; 3]).unwrap();
    let mut val_d = Image::new(60, 44, 0u8).unwrap();
    let mut out_r = out_d.clone();
    let mut val_r = val_d.clone();
    for j in 0..12 {
        let frame = random_rgb(80, 60, &mut rng);
        let w = Vector3::new(
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.2..0.2),
        );
        let map = PixelMap::new(&source_from_output_matrix(&cam, &so3::exp(&w), &out_cam));
        rec.push(&frame, &map, Parallelism::Serial).unwrap();
        frames.push(frame);
        maps.push(map);
        let lo = frames.len().saturating_sub(n_avg);
        let nd = direct_into(
            &frames[lo..],
            &maps[lo..],
            &mut out_d,
            &mut val_d,
            Parallelism::Serial,
        )
        .unwrap();
        let nr = rec.render_into(&mut out_r, &mut val_r);
        assert_eq!(rec.len(), frames.len() - lo);
        assert_eq!(nd, nr, "frame {j}: valid counts differ");
        assert_eq!(out_d, out_r, "frame {j}: images differ");
        assert_eq!(val_d, val_r, "frame {j}: masks differ");
        // With these rotations some pixels are not covered by every frame.
        if j >= n_avg {
            assert!(nd < 60 * 44);
        }
    }
}

#[test]
fn direct_average_of_identical_frames_is_the_frame_and_validity_is_coverage() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let f = random_rgb(20, 10, &mut rng);
    let id = PixelMap::identity();
    // A shift by +5 px in x: output x maps to source x + 5.
    let shift = PixelMap::new(&nalgebra::Matrix3::new(
        1.0, 0.0, 5.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,
    ));
    let mut out = RgbImage::new(20, 10, [0; 3]).unwrap();
    let mut valid = Image::new(20, 10, 0u8).unwrap();
    let n = direct_into(
        &[&f, &f],
        &[id, id],
        &mut out,
        &mut valid,
        Parallelism::Serial,
    )
    .unwrap();
    assert_eq!(n, 200);
    assert_eq!(out, f);
    let n = direct_into(
        &[&f, &f],
        &[id, shift],
        &mut out,
        &mut valid,
        Parallelism::Serial,
    )
    .unwrap();
    // Columns 15..19 map to source x 20..24 in the shifted frame: not covered.
    assert_eq!(n, 15 * 10);
    for y in 0..10 {
        for x in 0..20 {
            assert_eq!(valid[(x, y)], u8::from(x < 15));
            if x >= 15 {
                // Only the unshifted frame covers it: the mean of one frame.
                assert_eq!(out[(x, y)], f[(x, y)]);
            }
        }
    }
    // Mismatched inputs are errors, not panics.
    assert!(direct_into(&[&f], &[id, id], &mut out, &mut valid, Parallelism::Serial).is_err());
    let mut small = Image::new(3, 3, 0u8).unwrap();
    assert!(matches!(
        warp_rgb_into(&f, &id, &mut out, &mut small, Parallelism::Serial),
        Err(Error::FrameSize { .. })
    ));
}

#[test]
fn warp_by_a_known_rotation_moves_a_point_where_the_projection_says() {
    // A bright dot at pixel (30, 20) of the source; the output camera rotated by R sees
    // it at K R^-1 K^-1 (30, 20).
    let cam = Pinhole::new(50.0, 50.0, 31.5, 23.5).unwrap();
    let mut src = RgbImage::new(64, 48, [0; 3]).unwrap();
    src[(30, 20)] = [255; 3];
    let r = so3::exp(&Vector3::new(0.02, -0.03, 0.05)); // source_from_output
    let map = PixelMap::new(&source_from_output_matrix(&cam, &r, &cam));
    let mut out = src.clone();
    let mut valid = Image::new(64, 48, 0u8).unwrap();
    warp_rgb_into(&src, &map, &mut out, &mut valid, Parallelism::Serial).unwrap();
    let ray = r.inverse() * cam.unproject(&nalgebra::Vector2::new(30.0, 20.0)).unwrap();
    let p = cam.project(&ray).unwrap();
    // Intensity-weighted centroid of the warped dot.
    let (mut sx, mut sy, mut s) = (0.0, 0.0, 0.0);
    for y in 0..48 {
        for x in 0..64 {
            let v = f64::from(out[(x, y)][0]);
            sx += v * x as f64;
            sy += v * y as f64;
            s += v;
        }
    }
    assert!(s > 0.0);
    assert!(
        ((sx / s - p.x).powi(2) + (sy / s - p.y).powi(2)).sqrt() < 0.15,
        "centroid ({}, {}) vs projection ({}, {})",
        sx / s,
        sy / s,
        p.x,
        p.y
    );
}

#[test]
fn rms_difference_on_hand_computed_images() {
    let a = RgbImage::new(4, 3, [10, 20, 30]).unwrap();
    let mut b = RgbImage::new(4, 3, [13, 20, 26]).unwrap();
    // Per pixel: squared differences 9, 0, 16 -> mean 25/3.
    let expected = (25.0f64 / 3.0).sqrt() / 255.0;
    assert!((metrics::rms_difference(&a, &b, None).unwrap() - expected).abs() < 1e-12);
    // A pixel with a huge difference outside the mask does not count.
    b[(0, 0)] = [255, 255, 255];
    let mut mask = Image::new(4, 3, 1u8).unwrap();
    mask[(0, 0)] = 0;
    assert!((metrics::rms_difference(&a, &b, Some(&mask)).unwrap() - expected).abs() < 1e-12);
    assert!(metrics::rms_difference(&a, &b, None).unwrap() > expected);
    let empty = Image::new(4, 3, 0u8).unwrap();
    assert!(metrics::rms_difference(&a, &b, Some(&empty)).is_err());
    let c = RgbImage::new(3, 3, [0; 3]).unwrap();
    assert!(matches!(
        metrics::rms_difference(&a, &c, None),
        Err(Error::FrameSize { .. })
    ));
}

#[test]
fn normal_flow_of_a_shifted_ramp_is_the_shift() {
    // I0 = s x, I1 = s (x - d): I_t = -s d, gradient s, normal flow d (5.16).
    let (s, d) = (0.1f32, 0.7f32);
    let i0 = GrayImage::from_fn(12, 8, |x, _| 0.1 + s * x as f32 * 0.5).unwrap();
    let i1 = GrayImage::from_fn(12, 8, |x, _| 0.1 + s * (x as f32 - d) * 0.5).unwrap();
    // Slope is s / 2 = 0.05 per px, below 15/255 = 0.0588: discarded, no pixel qualifies.
    let mut scratch = Scratch::default();
    assert!(metrics::normal_flow_rms_gray(&i0, &i1, None, &mut scratch).is_err());
    let i0 = GrayImage::from_fn(12, 8, |x, _| 0.05 + s * x as f32 * 0.7).unwrap();
    let i1 = GrayImage::from_fn(12, 8, |x, _| 0.05 + s * (x as f32 - d) * 0.7).unwrap();
    let nf = metrics::normal_flow_rms_gray(&i0, &i1, None, &mut scratch).unwrap();
    assert!((nf - f64::from(d)).abs() < 1e-5, "normal flow {nf} vs {d}");
    // Masking out all but one interior 3x3 block leaves exactly its centre pixel.
    let mut mask = Image::new(12, 8, 0u8).unwrap();
    for y in 2..5 {
        for x in 3..6 {
            mask[(x, y)] = 1;
        }
    }
    let nf = metrics::normal_flow_rms_gray(&i0, &i1, Some(&mask), &mut scratch).unwrap();
    assert!((nf - f64::from(d)).abs() < 1e-5);
}

#[test]
fn sharpness_of_a_ramp_in_one_channel() {
    // Red rises by 10 per pixel: gradient 10/255 per px in one of three channels.
    let img = RgbImage::from_fn(10, 6, |x, _| [(10 * x) as u8, 50, 50]).unwrap();
    let mut scratch = Scratch::default();
    let s = metrics::sharpness(&img, None, &mut scratch).unwrap();
    let expected = (10.0 / 255.0) / 3f64.sqrt();
    assert!((s - expected).abs() < 1e-6, "sharpness {s} vs {expected}");
    let flat = RgbImage::new(10, 6, [90, 90, 90]).unwrap();
    assert_eq!(metrics::sharpness(&flat, None, &mut scratch).unwrap(), 0.0);
}

#[test]
fn angular_velocity_of_a_steady_turn() {
    // 1 degree per frame about z at 60 fps: 60 deg/s at every frame.
    let q: Vec<[f64; 4]> = (0..10)
        .map(|i| {
            let r = so3::exp(&Vector3::new(0.0, 0.0, (i as f64).to_radians()));
            so3::quat_to_wxyz(&so3::rotation_to_quat(&r))
        })
        .collect();
    let rms = metrics::angular_velocity_rms_dps(&q, 60.0).unwrap();
    assert!((rms - 60.0).abs() < 1e-9);
    // Alternating +-1 deg: still 60 deg/s.
    let alt: Vec<[f64; 4]> = (0..10)
        .map(|i| {
            let a = if i % 2 == 0 { 0.5f64 } else { -0.5 };
            let r = so3::exp(&Vector3::new(a.to_radians(), 0.0, 0.0));
            so3::quat_to_wxyz(&so3::rotation_to_quat(&r))
        })
        .collect();
    assert!((metrics::angular_velocity_rms_dps(&alt, 60.0).unwrap() - 60.0).abs() < 1e-9);
    assert!(metrics::angular_velocity_rms_dps(&q[..1], 60.0).is_err());
    assert!(metrics::angular_velocity_rms_dps(&q, 0.0).is_err());
    assert!(metrics::angular_velocity_rms_dps(&[[0.0; 4], [1.0, 0.0, 0.0, 0.0]], 60.0).is_err());
}

#[test]
fn sequence_metrics_rows_and_summary() {
    let a = RgbImage::from_fn(10, 6, |x, _| [(10 * x) as u8, 50, 50]).unwrap();
    let b = RgbImage::from_fn(10, 6, |x, _| [(10 * x + 3) as u8, 50, 50]).unwrap();
    let id = [1.0, 0.0, 0.0, 0.0];
    let r = so3::exp(&Vector3::new(0.0, 2f64.to_radians(), 0.0));
    let q1 = so3::quat_to_wxyz(&so3::rotation_to_quat(&r));
    let mut m = SequenceMetrics::new(30.0).unwrap();
    let m0 = m.push(&a, None, Some(id), Some(id)).unwrap();
    assert_eq!(m0.rms_difference, None);
    assert_eq!(m0.angular_velocity_dps, None);
    let m1 = m.push(&b, None, Some(q1), Some(id)).unwrap();
    // Red differs by 3 everywhere, green and blue by 0: RMS = sqrt(9 / 3) / 255.
    assert!((m1.rms_difference.unwrap() - 3f64.sqrt() / 255.0).abs() < 1e-12);
    assert!((m1.angular_velocity_dps.unwrap() - 60.0).abs() < 1e-9);
    assert_eq!(m1.view_angular_velocity_dps, Some(0.0));
    let row = m1.csv_row();
    assert_eq!(
        row.split(',').count(),
        FrameMetrics::csv_header().split(',').count()
    );
    assert!(FrameMetrics::csv_row(&m0).starts_with("0,,"));
    let s = m.summary();
    assert_eq!(s.frames, 2);
    assert!((s.angular_velocity_rms_dps.unwrap() - 60.0).abs() < 1e-9);
    let small = RgbImage::new(3, 3, [0; 3]).unwrap();
    assert!(matches!(
        m.push(&small, None, None, None),
        Err(Error::FrameSize { .. })
    ));
}

#[test]
fn subpixel_warp_of_a_ramp_interpolates_linearly_up_to_the_borders() {
    // Red = 20 x: a shift by +0.3 px samples 20 (x + 0.3), including at u in [0, 0.5)
    // next to the left border; the last column maps outside and is not covered.
    let img = RgbImage::from_fn(12, 5, |x, _| [(20 * x) as u8, 100, 7]).unwrap();
    for dx in [0.3, 0.5, 0.999, -0.25] {
        let map = PixelMap::new(&nalgebra::Matrix3::new(
            1.0, 0.0, dx, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,
        ));
        let mut out = img.clone();
        let mut valid = Image::new(12, 5, 0u8).unwrap();
        warp_rgb_into(&img, &map, &mut out, &mut valid, Parallelism::Serial).unwrap();
        for y in 0..5 {
            for x in 0..12 {
                let u = x as f64 + dx;
                let inside = (0.0..=11.0).contains(&u);
                assert_eq!(valid[(x, y)], u8::from(inside), "dx {dx}, x {x}");
                if inside {
                    let expect = 20.0 * u;
                    let got = f64::from(out[(x, y)][0]);
                    assert!(
                        (got - expect).abs() <= 0.6,
                        "dx {dx}, x {x}: {got} vs {expect}"
                    );
                    assert_eq!(out[(x, y)][1], 100);
                    assert_eq!(out[(x, y)][2], 7);
                }
            }
        }
    }
}
