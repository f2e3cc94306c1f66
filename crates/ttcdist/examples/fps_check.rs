//! The full pipeline (tracking included) on a rendered 4 s synthetic sequence at a chosen
//! frame rate: the EuRoC-like case of `tests/ttcdist_trajectory.rs` (seed 11, 1.4 m,
//! 4 m of path, no supersampling) at 30 fps, which the tracker once lost.
//!
//! ```text
//! cargo run --release -p ttcdist --example fps_check -- [fps] [seed]
//! ```
//!
//! Prints the failed frames, the depth error against the simulator's truth and the ATE.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::align::{Alignment, ate};
use embodied_core::image::GrayImage;
use embodied_sim::worlds::ttc::{Event, SequenceConfig, SequenceSpec, TtcSequence};
use lk_tracker::Rect;
use nalgebra::Vector3;
use ttcdist::{Pipeline, PipelineParams};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let fps: f64 = args.get(1).map_or(30.0, |s| s.parse().unwrap());
    let seed: u64 = args.get(2).map_or(11, |s| s.parse().unwrap());
    let config = SequenceConfig {
        fps,
        supersample: 1,
        ..SequenceConfig::default()
    };
    let spec = SequenceSpec {
        name: "euroc-like".into(),
        duration_s: 4.0,
        length_m: 4.0,
        distance_m: 1.4,
        patch_width_m: 0.55,
        seed,
    };
    let seq = TtcSequence::new(spec, config).unwrap();
    let mut image = GrayImage::new(1, 1, 0.0).unwrap();
    seq.render_frame_into(0, &mut image).unwrap();
    let (x, y, w, h) = seq.patch_window_px(100).unwrap();
    let mut pipe = Pipeline::new(
        *seq.pinhole(),
        &image,
        0.0,
        Rect::new(x, y, w, h),
        PipelineParams::default(),
    )
    .unwrap();
    let r0 = seq.world_from_camera(0.0).rotation;
    let c0 = seq.world_from_camera(0.0).translation.vector;
    let target = r0.inverse_transform_vector(&(seq.patch_centre_m() - c0));
    let (mut failed, mut first_error) = (0usize, None);
    let (mut est, mut truth) = (Vec::new(), Vec::new());
    let (mut rel_sq, mut n) = (0.0, 0usize);
    for e in seq.events().unwrap() {
        match e {
            Event::Gyro { t_s, gyro_rps } => pipe.push_gyro(t_s, gyro_rps).unwrap(),
            Event::Accel { t_s, accel_mps2 } => pipe.push_accel(t_s, accel_mps2).unwrap(),
            Event::Frame { index: 0, .. } => {}
            Event::Frame { t_s, index } => {
                seq.render_frame_into(index, &mut image).unwrap();
                match pipe.push_frame(t_s, &image) {
                    Ok(out) => {
                        let pose = seq.world_from_camera(t_s);
                        let c = r0.inverse_transform_vector(&(pose.translation.vector - c0));
                        if let (Some(z), Some(p)) = (out.depth, out.camera_position) {
                            rel_sq += (z / (target.z - c.z) - 1.0).powi(2);
                            n += 1;
                            est.push(Vector3::from(p));
                            truth.push(pose.translation.vector);
                        }
                    }
                    Err(e) => {
                        failed += 1;
                        first_error.get_or_insert(e.to_string());
                    }
                }
            }
        }
    }
    let a = ate(&est, &truth, Alignment::Rigid).unwrap();
    println!(
        "{fps} fps, seed {seed}: {} frames, {failed} failed{}, {} with depth, depth rel. RMS {:.2} %, ATE {:.2} cm",
        seq.frame_count(),
        first_error.map_or(String::new(), |e| format!(" (first: {e})")),
        n,
        100.0 * (rel_sq / n.max(1) as f64).sqrt(),
        100.0 * a.rmse
    );
}
