//! `Stabilizer::push_into` allocates nothing per frame after warm-up (ring buffers, reused
//! outputs), in both modes and with full-resolution output on one thread, including the
//! frames where the rotation solver's template is replaced (every `N_track` frames:
//! lk-tracker reuses its template buffers); also for a fisheye camera (distorted frames
//! sampled once through the undistortion table), and with the rolling-shutter warp.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use amc_stabilize::synth::{RotationWorld, periodic_shake};
use amc_stabilize::{
    LkWarmStart, Mode, OutputSize, Parallelism, RotationParams, Stabilizer, StabilizerParams,
};
use embodied_core::camera::{Camera, KannalaBrandt, Pinhole};

#[test]
fn push_into_allocates_nothing_after_warm_up() {
    let cam = Camera::new(128, 72, Pinhole::new(74.0, 74.0, 63.5, 35.5).unwrap()).unwrap();
    let world = RotationWorld::new(260, 180, 74.0, 1).unwrap();
    let frames: Vec<_> = (0..16)
        .map(|i| world.render(&cam, &periodic_shake(i, 60.0, 1.0)).unwrap())
        .collect();
    let velocity = LkWarmStart::Velocity {
        gain: 1.0,
        frames: 3.0,
    };
    for (mode, output, levels, warm) in [
        (
            Mode::Smooth,
            OutputSize::Processing,
            1,
            LkWarmStart::Previous,
        ),
        (
            Mode::Smooth,
            OutputSize::Processing,
            2,
            LkWarmStart::Previous,
        ),
        (Mode::Smooth, OutputSize::Processing, 3, velocity),
        (
            Mode::Saccade,
            OutputSize::Processing,
            2,
            LkWarmStart::Previous,
        ),
        (Mode::Smooth, OutputSize::Full, 2, LkWarmStart::Previous),
    ] {
        let params = StabilizerParams {
            mode,
            output,
            rotation: RotationParams {
                pyramid_levels: levels,
                warm_start: warm,
                ..RotationParams::default()
            },
            ..serial_half_res()
        };
        assert_no_allocation_after_warm_up(cam, &frames, params, &format!("{levels} levels"));
    }
    // The rolling-shutter warp, its re-rendered templates and the velocity offset.
    let params = StabilizerParams {
        rolling_shutter_readout_s: 0.008,
        ..serial_half_res()
    };
    assert_no_allocation_after_warm_up(cam, &frames, params, "rolling shutter");
}

/// Half resolution (`downsample: 2`) on one thread, the setting every case starts from.
fn serial_half_res() -> StabilizerParams {
    StabilizerParams {
        downsample: 2,
        parallel: Parallelism::Serial,
        ..StabilizerParams::default()
    }
}

/// Pushes `frames` (the first 8 warm up: the template is built, the window fills over
/// `N_avg` frames) and asserts that every later `push_into` allocates nothing, template
/// replacements included.
fn assert_no_allocation_after_warm_up(
    cam: Camera,
    frames: &[embodied_core::image::RgbImage],
    params: StabilizerParams,
    label: &str,
) {
    let (mode, output) = (params.mode, params.output);
    let mut stab = Stabilizer::new(cam, 60.0, params).unwrap();
    let mut out = stab.output_buffer();
    for f in &frames[..8] {
        stab.push_into(f, &mut out).unwrap();
    }
    for (j, f) in frames.iter().enumerate().skip(8) {
        let n = allocation_counter::measure(|| {
            stab.push_into(f, &mut out).unwrap();
        })
        .count_total;
        assert_eq!(
            n, 0,
            "{label} {mode:?} {output:?}: frame {j} allocated {n} times"
        );
    }
}

#[test]
fn fisheye_push_into_allocates_nothing_after_warm_up() {
    let fe = KannalaBrandt::new(74.0, 74.0, 63.5, 35.5, [0.03, -0.01, 0.0, 0.0]).unwrap();
    let cam = Camera::new(128, 72, fe).unwrap();
    let world = RotationWorld::new(260, 180, 74.0, 2).unwrap();
    let frames: Vec<_> = (0..16)
        .map(|i| world.render(&cam, &periodic_shake(i, 60.0, 1.0)).unwrap())
        .collect();
    for (mode, output) in [
        (Mode::Smooth, OutputSize::Processing),
        (Mode::Saccade, OutputSize::Processing),
        (Mode::Smooth, OutputSize::Full),
        (Mode::Saccade, OutputSize::Full),
    ] {
        let params = StabilizerParams {
            mode,
            output,
            rotation: RotationParams {
                pyramid_levels: 2,
                ..RotationParams::default()
            },
            ..serial_half_res()
        };
        assert_no_allocation_after_warm_up(cam, &frames, params, "fisheye");
    }
    let params = StabilizerParams {
        rolling_shutter_readout_s: 0.008,
        rotation: RotationParams {
            pyramid_levels: 2,
            ..RotationParams::default()
        },
        ..serial_half_res()
    };
    assert_no_allocation_after_warm_up(cam, &frames, params, "fisheye rolling shutter");
}
