#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The stabilizer on pure-rotation sequences with known rotations: frames are views of a
//! plane at infinity (a large texture seen by a pinhole camera at the origin) from known
//! orientations, so the truth of every `R_0j` is known exactly.

use amc_stabilize::averaging::direct_into;
use amc_stabilize::metrics;
use amc_stabilize::synth::RotationWorld;
use amc_stabilize::warp::{PixelMap, source_from_output_matrix};
use amc_stabilize::{
    Error, LkWarmStart, Mode, OutputSize, Parallelism, RotationParams, Stabilizer, StabilizerParams,
};
use embodied_core::camera::{Camera, KannalaBrandt, Pinhole};
use embodied_core::image::{Image, RgbImage};
use embodied_core::so3;
use nalgebra::{Rotation3, Vector2, Vector3};

/// The world: a 900 x 600 texture seen by a pinhole camera with f = 300 px looking along
/// +z (frame 0), `synth::RotationWorld`.
struct World(RotationWorld);

impl World {
    fn new(seed: u64) -> Self {
        Self(RotationWorld::new(900, 600, 300.0, seed).unwrap())
    }

    /// The frame of a camera with model `cam` and orientation `r_0i` (camera-i directions
    /// to frame-0 directions).
    fn render(&self, cam: &Camera, r_0i: &Rotation3<f64>) -> RgbImage {
        self.0.render(cam, r_0i).unwrap()
    }
}

/// Flapping-like shake: 12, 15 and 9 Hz on the three axes plus a slow yaw drift.
fn shake(i: usize, fps: f64) -> Rotation3<f64> {
    let t = i as f64 / fps;
    let tau = std::f64::consts::TAU;
    let w = Vector3::new(
        1.2f64.to_radians() * (tau * 12.0 * t).sin(),
        1.0f64.to_radians() * (tau * 15.0 * t + 0.5).sin() + 8f64.to_radians() * t,
        0.8f64.to_radians() * (tau * 9.0 * t + 1.0).sin(),
    );
    so3::exp(&w)
}

fn rot_of(q: [f64; 4]) -> Rotation3<f64> {
    so3::quat_to_rotation(&so3::quat_from_wxyz(q).unwrap())
}

fn pinhole_camera() -> Camera {
    // 192 x 108 input (96 x 54 processed at downsample 2), ~81 degree horizontal field
    // of view: small, so that the tests run in seconds in debug builds.
    Camera::new(192, 108, Pinhole::new(111.0, 111.0, 95.5, 53.5).unwrap()).unwrap()
}

/// The default parameters at half resolution (`downsample: 2`), the tests' usual setting.
fn half_res() -> StabilizerParams {
    StabilizerParams {
        downsample: 2,
        ..StabilizerParams::default()
    }
}

fn orientation_error_rms_deg(truth: &[Rotation3<f64>], est: &[[f64; 4]]) -> f64 {
    let r0 = truth[0];
    let mut s = 0.0;
    for (t, q) in truth.iter().zip(est) {
        let t0 = r0.inverse() * t;
        let e = so3::log(&(rot_of(*q).inverse() * t0)).norm().to_degrees();
        s += e * e;
    }
    (s / truth.len() as f64).sqrt()
}

#[test]
fn pure_rotation_shake_is_estimated_to_below_0_2_deg_rms() {
    let world = World::new(11);
    let cam = pinhole_camera();
    let fps = 60.0;
    let params = half_res();
    let mut stab = Stabilizer::new(cam, fps, params).unwrap();
    assert_eq!(stab.processing_size(), (96, 54));
    // Margins round(0.125 * 96) = 12 and round(0.125 * 54) = 7 px per side.
    assert_eq!(stab.output_size(), (72, 40));
    let n = 40;
    let truth: Vec<_> = (0..n).map(|i| shake(i, fps)).collect();
    let mut est = Vec::new();
    let mut views = Vec::new();
    let mut outputs = Vec::new();
    for r in &truth {
        let frame = world.render(&cam, r);
        let out = stab.push(&frame).unwrap();
        assert!(
            out.track.is_usable(),
            "frame {}: {:?}",
            out.index,
            out.track
        );
        est.push(out.orientation_wxyz);
        views.push(out.view_wxyz);
        outputs.push(out);
    }
    let err = orientation_error_rms_deg(&truth, &est);
    eprintln!("pinhole orientation RMS error {err:.4} deg");
    assert!(err < 0.2, "orientation RMS error {err:.4} deg");
    // The input shakes at about 100 deg/s; the smooth view does much less.
    let truth_q: Vec<_> = truth
        .iter()
        .map(|r| so3::quat_to_wxyz(&so3::rotation_to_quat(&(truth[0].inverse() * r))))
        .collect();
    let w_in = metrics::angular_velocity_rms_dps(&truth_q, fps).unwrap();
    let w_est = metrics::angular_velocity_rms_dps(&est, fps).unwrap();
    let w_view = metrics::angular_velocity_rms_dps(&views, fps).unwrap();
    eprintln!("angular velocity RMS: truth {w_in:.1}, estimate {w_est:.1}, view {w_view:.1} deg/s");
    assert!((w_est - w_in).abs() < 0.1 * w_in, "{w_est} vs {w_in}");
    assert!(
        w_view < 0.5 * w_in,
        "view {w_view} deg/s vs input {w_in} deg/s"
    );
    // Outputs are valid almost everywhere with 12.5% margins.
    let mean_valid: f64 =
        outputs.iter().map(|o| o.valid_fraction).sum::<f64>() / outputs.len() as f64;
    eprintln!("mean valid fraction {mean_valid:.4}");
    assert!(mean_valid > 0.9, "mean valid fraction {mean_valid}");
}

#[test]
fn saccade_mode_holds_the_view_and_removes_image_motion() {
    let world = World::new(5);
    let cam = pinhole_camera();
    let fps = 60.0;
    let params = StabilizerParams {
        mode: Mode::Saccade,
        ..half_res()
    };
    let mut stab = Stabilizer::new(cam, fps, params).unwrap();
    let mut in_metrics = metrics::SequenceMetrics::new(fps).unwrap();
    let mut out_metrics = metrics::SequenceMetrics::new(fps).unwrap();
    let mut saccades = 0;
    let mut prev_view = [1.0, 0.0, 0.0, 0.0];
    for i in 0..30 {
        let r = shake(i, fps);
        let frame = world.render(&cam, &r);
        let out = stab.push(&frame).unwrap();
        saccades += usize::from(out.saccade);
        if !out.saccade {
            // The view is fixed between saccades.
            assert_eq!(out.view_wxyz, prev_view, "frame {i}");
        }
        prev_view = out.view_wxyz;
        let small = frame.downsample_box(2).unwrap();
        in_metrics
            .push(&small, None, Some(out.orientation_wxyz), None)
            .unwrap();
        out_metrics
            .push(
                &out.image,
                Some(&out.valid),
                Some(out.orientation_wxyz),
                Some(out.view_wxyz),
            )
            .unwrap();
    }
    let si = in_metrics.summary();
    let so = out_metrics.summary();
    // 8 deg/s drift over 0.5 s with 12.5% margins: at most a couple of saccades.
    eprintln!("saccade: {saccades} saccades, input {si:?}, output {so:?}");
    assert!(saccades <= 3, "{saccades} saccades");
    let (nf_in, nf_out) = (
        si.normal_flow_rms_px.unwrap(),
        so.normal_flow_rms_px.unwrap(),
    );
    assert!(
        nf_out < 0.35 * nf_in,
        "normal flow {nf_out} px vs input {nf_in} px"
    );
    let (d_in, d_out) = (si.rms_difference.unwrap(), so.rms_difference.unwrap());
    assert!(
        d_out < 0.35 * d_in,
        "RMS difference {d_out} vs input {d_in}"
    );
}

#[test]
fn saccades_recentre_the_view_when_valid_pixels_fall_below_the_threshold() {
    // A fast pan (60 deg/s on top of the shake): the held view leaves the field of view.
    let world = World::new(6);
    let cam = pinhole_camera();
    let fps = 60.0;
    let params = StabilizerParams {
        mode: Mode::Saccade,
        ..half_res()
    };
    let mut stab = Stabilizer::new(cam, fps, params).unwrap();
    let mut saccades = 0;
    let mut prev_view = [1.0, 0.0, 0.0, 0.0];
    for i in 0..36 {
        let pan = so3::exp(&Vector3::new(0.0, 60f64.to_radians() * i as f64 / fps, 0.0));
        let out = stab
            .push(&world.render(&cam, &(pan * shake(i, fps))))
            .unwrap();
        if out.saccade {
            saccades += 1;
            eprintln!("saccade at frame {i}");
            // A saccade moves the view to the current orientation.
            assert_eq!(out.view_wxyz, out.orientation_wxyz, "frame {i}");
        } else {
            assert_eq!(out.view_wxyz, prev_view, "frame {i}");
            // Without a saccade, the frame had enough valid pixels.
            assert!(
                out.valid_fraction >= 0.9,
                "frame {i}: {}",
                out.valid_fraction
            );
        }
        prev_view = out.view_wxyz;
    }
    // 36 deg of pan in 0.6 s; the 72 px wide view (66 deg) loses 10% of its width to
    // about 6 deg of offset (plus the window of older frames): at least two saccades.
    eprintln!("{saccades} saccades during the pan");
    assert!(saccades >= 2, "{saccades} saccades");
}

#[test]
fn saccade_output_equals_the_direct_average_while_the_view_is_fixed() {
    // recenter_valid_fraction = 0: the view never moves from R_00 = I, so every output must
    // be the direct average (5.14) of the last N_avg frames warped by R_0i^T.
    let world = World::new(9);
    let cam = pinhole_camera();
    let params = StabilizerParams {
        mode: Mode::Saccade,
        recenter_valid_fraction: 0.0,
        n_avg: 4,
        ..half_res()
    };
    let mut stab = Stabilizer::new(cam, 60.0, params).unwrap();
    let src_cam = *stab.processing_camera();
    let out_cam = *stab.output_camera();
    let (ow, oh) = stab.output_size();
    let mut frames = Vec::new();
    let mut rots = Vec::new();
    let mut direct = RgbImage::new(ow, oh, [0; 3]).unwrap();
    let mut dvalid = Image::new(ow, oh, 0u8).unwrap();
    for i in 0..12 {
        let frame = world.render(&cam, &shake(i, 60.0));
        let out = stab.push(&frame).unwrap();
        assert!(!out.saccade);
        assert_eq!(out.view_wxyz, [1.0, 0.0, 0.0, 0.0]);
        frames.push(frame.downsample_box(2).unwrap());
        rots.push(rot_of(out.orientation_wxyz));
        let lo = frames.len().saturating_sub(4);
        let maps: Vec<PixelMap> = rots[lo..]
            .iter()
            .map(|r| PixelMap::new(&source_from_output_matrix(&src_cam, &r.inverse(), &out_cam)))
            .collect();
        let n = direct_into(
            &frames[lo..],
            &maps,
            &mut direct,
            &mut dvalid,
            Parallelism::Serial,
        )
        .unwrap();
        // The reported orientation went through a quaternion: allow a rare 1-level rounding
        // flip, nothing more.
        let mut differing = 0;
        for (a, b) in direct.as_slice().iter().zip(out.image.as_slice()) {
            for c in 0..3 {
                let d = (i32::from(a[c]) - i32::from(b[c])).abs();
                assert!(d <= 1, "frame {i}: a pixel differs by {d}");
                differing += usize::from(d > 0);
            }
        }
        assert!(
            differing * 1000 < 3 * ow * oh,
            "frame {i}: {differing} values differ"
        );
        let nv = (out.valid_fraction * (ow * oh) as f64).round() as usize;
        assert!(
            nv.abs_diff(n) <= ow * oh / 1000,
            "frame {i}: valid {nv} vs {n}"
        );
    }
}

#[test]
fn full_resolution_output_follows_the_low_resolution_estimate() {
    let world = World::new(2);
    let cam = pinhole_camera();
    let params = StabilizerParams {
        output: OutputSize::Full,
        ..half_res()
    };
    let mut stab = Stabilizer::new(cam, 60.0, params).unwrap();
    assert_eq!(stab.output_size(), (192, 108));
    let crop = StabilizerParams {
        output: OutputSize::FullCrop,
        ..half_res()
    };
    assert_eq!(
        Stabilizer::new(cam, 60.0, crop).unwrap().output_size(),
        (144, 80)
    );
    // With a static camera the output is the zoomed centre of the input.
    let frame = world.render(&cam, &Rotation3::identity());
    let out = stab.push(&frame).unwrap();
    assert_eq!(out.valid_fraction, 1.0);
    let oc = *stab.output_camera();
    // The output pixel (x, y) sees the same ray as the input pixel K K_out^-1 (x, y).
    let ic = Pinhole::new(111.0, 111.0, 95.5, 53.5).unwrap();
    let mut err = 0.0;
    let mut n = 0.0;
    for y in (5..103).step_by(3) {
        for x in (5..187).step_by(3) {
            let ray = oc.unproject(&Vector2::new(x as f64, y as f64)).unwrap();
            let p = ic.project(&ray).unwrap();
            let expect = frame.sample_bilinear(p.x as f32, p.y as f32).unwrap()[0];
            err += (f64::from(expect) - f64::from(out.image[(x, y)][0])).abs();
            n += 1.0;
        }
    }
    assert!(err / n < 1.0, "mean abs difference {}", err / n);
}

#[test]
fn fisheye_input_is_undistorted_and_tracked() {
    let world = World::new(4);
    let fe = KannalaBrandt::new(90.0, 90.0, 95.5, 53.5, [0.02, -0.01, 0.0, 0.0]).unwrap();
    let cam = Camera::new(320, 180, fe).unwrap();
    let fps = 60.0;
    let params = half_res();
    let mut stab = Stabilizer::new(cam, fps, params).unwrap();
    let n = 20;
    let truth: Vec<_> = (0..n).map(|i| shake(i, fps)).collect();
    let mut est = Vec::new();
    for r in &truth {
        let out = stab.push(&world.render(&cam, r)).unwrap();
        est.push(out.orientation_wxyz);
    }
    let err = orientation_error_rms_deg(&truth, &est);
    eprintln!("fisheye orientation RMS error {err:.4} deg");
    assert!(err < 0.3, "fisheye orientation RMS error {err:.4} deg");
}

#[test]
fn bad_input_is_an_error() {
    let cam = pinhole_camera();
    let p = StabilizerParams::default;
    assert!(matches!(
        Stabilizer::new(cam, 0.0, p()),
        Err(Error::InvalidParameter { name: "fps", .. })
    ));
    assert!(Stabilizer::new(cam, f64::NAN, p()).is_err());
    for (name, params) in [
        ("n_avg", StabilizerParams { n_avg: 0, ..p() }),
        ("n_track", StabilizerParams { n_track: 0, ..p() }),
        (
            "downsample",
            StabilizerParams {
                downsample: 0,
                ..p()
            },
        ),
        (
            "downsample",
            StabilizerParams {
                downsample: 16,
                ..p()
            },
        ),
        ("margin", StabilizerParams { margin: 0.5, ..p() }),
        (
            "margin",
            StabilizerParams {
                margin: -0.1,
                ..p()
            },
        ),
        (
            "margin",
            StabilizerParams {
                margin: 0.49,
                ..p()
            },
        ),
        (
            "alpha_b_per_dt",
            StabilizerParams {
                alpha_b_per_dt: -1.0,
                ..p()
            },
        ),
        (
            "recenter_valid_fraction",
            StabilizerParams {
                recenter_valid_fraction: 1.5,
                ..p()
            },
        ),
        (
            "lk_coarse_step_tol_px",
            StabilizerParams {
                rotation: RotationParams {
                    coarse_step_tol_px: Some(0.0),
                    ..RotationParams::default()
                },
                ..p()
            },
        ),
        (
            "lk_warm_start",
            StabilizerParams {
                rotation: RotationParams {
                    warm_start: LkWarmStart::Velocity {
                        gain: 1.0,
                        frames: 0.5,
                    },
                    ..RotationParams::default()
                },
                ..p()
            },
        ),
        (
            "lk_warm_start",
            StabilizerParams {
                rotation: RotationParams {
                    warm_start: LkWarmStart::Velocity {
                        gain: f64::NAN,
                        frames: 2.0,
                    },
                    ..RotationParams::default()
                },
                ..p()
            },
        ),
        (
            "lk_finest_row_step",
            StabilizerParams {
                rotation: RotationParams {
                    finest_row_step: 0,
                    ..RotationParams::default()
                },
                ..p()
            },
        ),
        (
            "lk_finest_row_step",
            StabilizerParams {
                rotation: RotationParams {
                    selection: amc_stabilize::LkSelection::Subsample(2000),
                    ..RotationParams::default()
                },
                ..p()
            },
        ),
    ] {
        match Stabilizer::new(cam, 60.0, params) {
            Err(Error::InvalidParameter { name: got, .. }) => assert_eq!(got, name),
            other => panic!("{name}: expected an InvalidParameter error, got {other:?}"),
        }
    }
    let mut stab = Stabilizer::new(cam, 60.0, p()).unwrap();
    let wrong = RgbImage::new(193, 108, [0; 3]).unwrap();
    assert!(matches!(stab.push(&wrong), Err(Error::FrameSize { .. })));
    assert_eq!(stab.frames_pushed(), 0);
    assert_eq!(stab.latency_frames(), 0);
}

#[test]
fn push_into_reuses_the_output_and_matches_push() {
    let world = World::new(8);
    let cam = pinhole_camera();
    let params = half_res();
    let mut a = Stabilizer::new(cam, 60.0, params.clone()).unwrap();
    let mut b = Stabilizer::new(cam, 60.0, params).unwrap();
    let mut out = b.output_buffer();
    for i in 0..8 {
        let frame = world.render(&cam, &shake(i, 60.0));
        let pa = a.push(&frame).unwrap();
        b.push_into(&frame, &mut out).unwrap();
        assert_eq!(pa, out);
    }
}

/// A steady turn of 1.5 deg per frame (90 deg/s at 60 fps) about a tilted axis.
fn turn(i: usize) -> Rotation3<f64> {
    so3::exp(&(Vector3::new(0.2, 1.0, 0.1).normalize() * (1.5 * i as f64).to_radians()))
}

#[test]
fn velocity_warm_start_tracks_a_steady_turn_with_fewer_iterations() {
    // A wide world (+-71 deg horizontally) so that 30 deg of turn stay inside it.
    let world = World(RotationWorld::new(1800, 600, 300.0, 21).unwrap());
    let cam = pinhole_camera();
    let fps = 60.0;
    let n = 20;
    let truth: Vec<_> = (0..n).map(turn).collect();
    let frames: Vec<_> = truth.iter().map(|r| world.render(&cam, r)).collect();
    let run = |warm: LkWarmStart| {
        let params = StabilizerParams {
            rotation: RotationParams {
                warm_start: warm,
                ..RotationParams::default()
            },
            ..half_res()
        };
        let mut stab = Stabilizer::new(cam, fps, params).unwrap();
        let (mut est, mut iters) = (Vec::new(), 0usize);
        for f in &frames {
            let out = stab.push(f).unwrap();
            assert!(
                out.track.is_usable(),
                "{warm:?} frame {}: {:?}",
                out.index,
                out.track
            );
            est.push(out.orientation_wxyz);
            iters += out.track_iterations;
        }
        (orientation_error_rms_deg(&truth, &est), iters)
    };
    let (err_prev, it_prev) = run(LkWarmStart::Previous);
    let (err_vel, it_vel) = run(LkWarmStart::Velocity {
        gain: 1.0,
        frames: 2.0,
    });
    eprintln!(
        "steady turn: previous R_kj {err_prev:.4} deg, {it_prev} iterations; velocity {err_vel:.4} deg, {it_vel} iterations"
    );
    assert!(err_prev < 0.2, "{err_prev}");
    assert!(err_vel < 0.2, "{err_vel}");
    // Constant velocity predicts a steady turn exactly: each solve starts about 1.5 deg
    // (2.7 px) closer to the truth.
    assert!(it_vel < it_prev, "{it_vel} vs {it_prev} iterations");
}

/// The finest pyramid level takes every second row by default
/// (`lk_finest_row_step = 2`), the coarser ones every pixel; with a step of 1 every level
/// takes every pixel. Both track the pure-rotation shake to well below 0.2°.
#[test]
fn the_finest_level_uses_every_second_row_by_default() {
    let world = World::new(11);
    let cam = pinhole_camera();
    let fps = 60.0;
    let truth: Vec<_> = (0..20).map(|i| shake(i, fps)).collect();
    let frames: Vec<_> = truth.iter().map(|r| world.render(&cam, r)).collect();
    let mut errors = Vec::new();
    for step in [2, 1] {
        let params = StabilizerParams {
            rotation: RotationParams {
                finest_row_step: step,
                ..RotationParams::default()
            },
            ..half_res()
        };
        assert_eq!(step == 2, params == half_res());
        let mut stab = Stabilizer::new(cam, fps, params).unwrap();
        let est: Vec<_> = frames
            .iter()
            .map(|f| stab.push(f).unwrap().orientation_wxyz)
            .collect();
        // 96 x 54 processing frame; levels 48 x 27 and 24 x 14 in full.
        let pixels = stab.level_pixels();
        assert_eq!(pixels, vec![96 * 54_usize.div_ceil(step), 48 * 27, 24 * 14]);
        errors.push(orientation_error_rms_deg(&truth, &est));
    }
    eprintln!("orientation RMS error, every second row / every row: {errors:?} deg");
    assert!(errors.iter().all(|&e| e < 0.2), "{errors:?}");
}
