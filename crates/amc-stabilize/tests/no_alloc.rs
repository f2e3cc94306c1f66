//! `Stabilizer::push_into` allocates nothing per frame after warm-up (ring buffers, reused
//! outputs), in both modes and with full-resolution output on one thread.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use amc_stabilize::synth::{RotationWorld, periodic_shake};
use amc_stabilize::{Mode, OutputSize, Stabilizer, StabilizerParams};
use embodied_core::camera::{Camera, Pinhole};

#[test]
fn push_into_allocates_nothing_after_warm_up() {
    let cam = Camera::new(128, 72, Pinhole::new(74.0, 74.0, 63.5, 35.5).unwrap()).unwrap();
    let world = RotationWorld::new(260, 180, 74.0, 1).unwrap();
    let frames: Vec<_> = (0..16)
        .map(|i| world.render(&cam, &periodic_shake(i, 60.0, 1.0)).unwrap())
        .collect();
    for (mode, output, levels) in [
        (Mode::Smooth, OutputSize::Processing, 1),
        (Mode::Smooth, OutputSize::Processing, 2),
        (Mode::Saccade, OutputSize::Processing, 2),
        (Mode::Smooth, OutputSize::Full, 2),
    ] {
        let params = StabilizerParams {
            mode,
            output,
            downsample: 2,
            parallel: false,
            lk_pyramid_levels: levels,
            ..StabilizerParams::default()
        };
        let mut stab = Stabilizer::new(cam, 60.0, params).unwrap();
        let mut out = stab.output_buffer();
        // Warm-up: the first frame builds the template; the window fills over N_avg frames.
        for f in &frames[..8] {
            stab.push_into(f, &mut out).unwrap();
        }
        let n = allocation_counter::measure(|| {
            for f in &frames[8..] {
                stab.push_into(f, &mut out).unwrap();
            }
        })
        .count_total;
        assert_eq!(
            n, 0,
            "{mode:?} {output:?} {levels} levels: {n} allocations in 8 frames"
        );
    }
}
