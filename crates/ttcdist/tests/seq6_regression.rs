//! Regression: synthetic sequence 6 of Table 2.1 (seed 1; fast rotation, about 0.5 rad/s
//! while fixating) must keep tracking its patch over its first 2 s. It once failed from
//! frame 19 on: the gyro-compensated warm start left the tracker 3 px outside its basin
//! at the first frame, the false convergence fed the constant-velocity prediction, and
//! the affine flipped (negative determinant) with every later frame poisoned.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::image::GrayImage;
use embodied_sim::worlds::ttc::{Event, SequenceConfig, TtcSequence, table_2_1};
use lk_tracker::Rect;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use ttcdist::{Pipeline, PipelineParams};

/// Renders frame 0 of `seq` into `img` and starts a pipeline (default parameters) on the
/// sequence's 100 px patch window there; returns it and the window.
fn pipeline_on_first_frame(seq: &TtcSequence, img: &mut GrayImage) -> (Pipeline, Rect) {
    seq.render_frame_into(0, img).unwrap();
    let (x, y, pw, ph) = seq.patch_window_px(100).unwrap();
    let rect = Rect::new(x, y, pw, ph);
    let p = Pipeline::new(*seq.pinhole(), img, 0.0, rect, PipelineParams::default()).unwrap();
    (p, rect)
}

#[test]
fn seq6_tracks_first_two_seconds_against_ground_truth() {
    let spec = table_2_1(1).into_iter().nth(5).unwrap();
    assert_eq!(spec.name, "seq6");
    let seq = TtcSequence::new(spec, SequenceConfig::default()).unwrap();
    let (w, h) = (seq.config().width, seq.config().height);
    let mut img = GrayImage::new(w, h, 0.0).unwrap();
    let (mut p, rect) = pipeline_on_first_frame(&seq, &mut img);
    let k = *seq.pinhole();
    let centre_m = seq.patch_centre_m();
    let fixed_from_world = seq.world_from_camera(0.0).rotation.inverse();
    // Ground truth: depth of the patch centre along the first optical axis, and its pixel.
    let true_depth = |t_s: f64| {
        (fixed_from_world * (centre_m - seq.world_from_camera(t_s).translation.vector)).z
    };
    let true_px = |t_s: f64| seq.project(t_s, &centre_m).unwrap();
    let z0 = true_depth(0.0);
    // The template centre differs from the projected patch centre by the rectangle's
    // rounding: a constant offset, measured at frame 0.
    let c = rect.corners();
    let rect_centre = [
        0.25 * (c[0][0] + c[1][0] + c[2][0] + c[3][0]),
        0.25 * (c[0][1] + c[1][1] + c[2][1] + c[3][1]),
    ];
    let p0 = true_px(0.0);
    let offset = [rect_centre[0] - p0.x, rect_centre[1] - p0.y];
    let mut failed = Vec::new();
    let (mut frames, mut worst_px, mut worst_depth) = (0usize, 0.0f64, 0.0f64);
    for e in seq.events().unwrap() {
        if e.t_s() > 2.0 {
            break;
        }
        match e {
            Event::Gyro { t_s, gyro_rps } => p.push_gyro(t_s, gyro_rps).unwrap(),
            Event::Accel { t_s, accel_mps2 } => p.push_accel(t_s, accel_mps2).unwrap(),
            Event::Frame { index: 0, .. } => {}
            Event::Frame { t_s, index } => {
                seq.render_frame_into(index, &mut img).unwrap();
                frames += 1;
                match p.push_frame(t_s, &img) {
                    Ok(est) => {
                        // The tracked centre, back in the current image: K R^T c.
                        let q = est.fixed_from_camera_wxyz;
                        let q = UnitQuaternion::from_quaternion(Quaternion::new(
                            q[0], q[1], q[2], q[3],
                        ));
                        let d = q.inverse() * Vector3::new(est.centre[0], est.centre[1], 1.0);
                        let u = k.fx() * d.x / d.z + k.cx() - offset[0];
                        let v = k.fy() * d.y / d.z + k.cy() - offset[1];
                        let t = true_px(t_s);
                        worst_px = worst_px.max((u - t.x).hypot(v - t.y));
                        worst_depth = worst_depth.max((est.phi[2] - true_depth(t_s) / z0).abs());
                    }
                    Err(_) => failed.push(index),
                }
            }
        }
    }
    assert!(frames > 170, "{frames} frames");
    assert!(failed.is_empty(), "failed frames: {failed:?}");
    assert!(worst_px < 1.0, "worst centre error {worst_px:.2} px");
    assert!(worst_depth < 0.02, "worst Phi_33 error {worst_depth:.4}");
}

/// A frame the tracker cannot follow (here a blank one) is rejected and does not poison
/// the next frames: tracking resumes on the next real frame, against ground truth.
#[test]
fn a_bad_frame_does_not_poison_later_frames() {
    let spec = table_2_1(1).into_iter().nth(5).unwrap();
    let seq = TtcSequence::new(spec, SequenceConfig::default()).unwrap();
    let (w, h) = (seq.config().width, seq.config().height);
    let mut img = GrayImage::new(w, h, 0.0).unwrap();
    let blank = GrayImage::new(w, h, 0.5).unwrap();
    let (mut p, _) = pipeline_on_first_frame(&seq, &mut img);
    let centre_m = seq.patch_centre_m();
    let fixed_from_world = seq.world_from_camera(0.0).rotation.inverse();
    let true_depth = |t_s: f64| {
        (fixed_from_world * (centre_m - seq.world_from_camera(t_s).translation.vector)).z
    };
    let z0 = true_depth(0.0);
    let (mut ok_after, mut worst_depth, mut blank_failed) = (0usize, 0.0f64, false);
    for e in seq.events().unwrap() {
        if e.t_s() > 0.6 {
            break;
        }
        match e {
            Event::Gyro { t_s, gyro_rps } => p.push_gyro(t_s, gyro_rps).unwrap(),
            Event::Accel { t_s, accel_mps2 } => p.push_accel(t_s, accel_mps2).unwrap(),
            Event::Frame { index: 0, .. } => {}
            Event::Frame { t_s, index: 20 } => {
                blank_failed = p.push_frame(t_s, &blank).is_err();
            }
            Event::Frame { t_s, index } => {
                seq.render_frame_into(index, &mut img).unwrap();
                let est = p.push_frame(t_s, &img);
                if index > 20 {
                    let est = est.unwrap_or_else(|e| panic!("frame {index} after the blank: {e}"));
                    ok_after += 1;
                    worst_depth = worst_depth.max((est.phi[2] - true_depth(t_s) / z0).abs());
                }
            }
        }
    }
    assert!(blank_failed, "the blank frame must be rejected");
    assert!(ok_after > 25);
    assert!(worst_depth < 0.02, "worst Phi_33 error {worst_depth:.4}");
}
