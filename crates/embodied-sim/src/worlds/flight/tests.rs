#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::TAU;

use embodied_core::image::RgbImage;
use embodied_core::so3;
use nalgebra::Vector3;

use super::*;
use crate::render::Shutter;
use crate::scene::Plane;
use crate::trajectory::Trajectory;

/// Distance from a point to a finite plane rectangle.
fn distance_to_plane(p: &Vector3<f64>, plane: &Plane) -> f64 {
    let local = plane
        .world_from_plane()
        .inverse_transform_point(&(*p).into());
    let dx = (local.x.abs() - 0.5 * plane.width_m()).max(0.0);
    let dy = (local.y.abs() - 0.5 * plane.height_m()).max(0.0);
    (dx * dx + dy * dy + local.z * local.z).sqrt()
}

#[test]
fn fifteen_sequences_with_the_dissertations_names() {
    let names: Vec<&str> = SEQUENCES.iter().map(|s| s.name).collect();
    assert_eq!(
        names,
        [
            "UD", "LR", "FB", "Yaw", "Circle1", "Circle2", "FF1", "FF2", "FF3", "Hand", "Hall",
            "Stairs", "Atrium1", "Atrium2", "Lab"
        ]
    );
    assert_eq!(sequence("atrium2").unwrap().name, "Atrium2");
    assert!(sequence("nope").is_none());
}

#[test]
fn flights_hit_their_targets_and_stay_clear_of_every_surface() {
    for spec in &SEQUENCES {
        let traj = flight_trajectory(spec, 7).unwrap();
        let w = frame_angular_velocity_rms_dps(&traj, 60.0, 20.0, 0.0);
        let v = speed_rms_mps(&traj, 60.0, 20.0);
        assert!(
            (w / spec.target_w_rms_dps - 1.0).abs() < 0.03,
            "{}: image-based omega RMS {w:.1} vs {}",
            spec.name,
            spec.target_w_rms_dps
        );
        assert!(
            (78.0..=160.0).contains(&w),
            "{}: omega RMS {w:.1} outside Table 5.1's range",
            spec.name
        );
        assert!(
            (v / spec.target_speed_rms_mps - 1.0).abs() < 0.03 && (0.55..=1.7).contains(&v),
            "{}: speed RMS {v:.3} vs {}",
            spec.name,
            spec.target_speed_rms_mps
        );
        // The camera never comes within 40 cm of a surface.
        let scene = build_scene(spec.scene, 7, 64.0).unwrap();
        let mut closest = f64::INFINITY;
        for i in 0..(20 * 20) {
            let p = traj.world_from_body(i as f64 / 20.0).translation.vector;
            for plane in scene.planes() {
                closest = closest.min(distance_to_plane(&p, plane));
            }
        }
        assert!(
            closest > 0.4,
            "{}: {closest:.2} m from a surface",
            spec.name
        );
    }
}

#[test]
fn flapping_dominates_the_angular_velocity_spectrum_between_12_and_20_hz() {
    let spec = sequence("FF2").unwrap();
    let traj = flight_trajectory(&spec, 3).unwrap();
    // Power of omega_x (pitch) at 0.25 Hz resolution over 4 s at 1 kHz.
    let n = 4000;
    let wx: Vec<f64> = (0..n)
        .map(|i| traj.angular_velocity_rps(i as f64 / 1000.0).x)
        .collect();
    let power = |f: f64| {
        let (mut re, mut im) = (0.0, 0.0);
        for (i, w) in wx.iter().enumerate() {
            let a = TAU * f * i as f64 / 1000.0;
            re += w * a.cos();
            im += w * a.sin();
        }
        re * re + im * im
    };
    let freqs: Vec<f64> = (1..400).map(|k| k as f64 * 0.25).collect();
    let best = freqs
        .iter()
        .copied()
        .max_by(|a, b| power(*a).total_cmp(&power(*b)))
        .unwrap();
    assert!((11.0..=21.5).contains(&best), "peak at {best} Hz");
}

#[test]
fn derivatives_match_finite_differences() {
    for name in ["Yaw", "Circle1", "Hand", "Stairs"] {
        let traj = flight_trajectory(&sequence(name).unwrap(), 5).unwrap();
        let h = 1e-6;
        for &t in &[0.1, 3.7, 11.2] {
            let p = |t| traj.world_from_body(t).translation.vector;
            let v_fd = (p(t + h) - p(t - h)) / (2.0 * h);
            assert!((v_fd - traj.velocity_mps(t)).norm() < 1e-5, "{name} v");
            let a_fd = (traj.velocity_mps(t + h) - traj.velocity_mps(t - h)) / (2.0 * h);
            assert!((a_fd - traj.acceleration_mps2(t)).norm() < 1e-3, "{name} a");
            let q0 = traj.world_from_body(t - h).rotation;
            let q1 = traj.world_from_body(t + h).rotation;
            let w_fd = so3::log_quat(&(q0.inverse() * q1)) / (2.0 * h);
            let w = traj.angular_velocity_rps(t);
            assert!((w_fd - w).norm() < 1e-5 * (1.0 + w.norm()), "{name} omega");
        }
    }
}

#[test]
fn frames_render_deterministically_with_real_depth() {
    let config = BenchmarkConfig {
        width: 96,
        height: 54,
        duration_s: 0.1,
        texel_scale: 4.0,
        ..BenchmarkConfig::full()
    };
    let spec = sequence("Lab").unwrap();
    let seq = FlightSequence::new(&spec, &config, 11).unwrap();
    assert_eq!(seq.num_frames(), 6);
    let a = seq.render(3).unwrap();
    let b = FlightSequence::new(&spec, &config, 11)
        .unwrap()
        .render(3)
        .unwrap();
    assert_eq!(a.image, b.image);
    assert_eq!(a.orientation_0i, b.orientation_0i);
    let c = FlightSequence::new(&spec, &config, 12)
        .unwrap()
        .render(3)
        .unwrap();
    assert_ne!(a.image, c.image);
    assert!(seq.render(6).is_err());
    // Textured: grey levels spread over a good part of the range.
    let g = a.image.to_gray();
    let (lo, hi) = g
        .as_slice()
        .iter()
        .fold((1.0f32, 0.0f32), |(l, h), &v| (l.min(v), h.max(v)));
    assert!(hi - lo > 0.4, "contrast {lo}..{hi}");
    // Frame 0's ground truth is the identity; depths in view differ by > 2x.
    assert!(seq.orientation_0i(0).angle() < 1e-12);
    let cam = seq.camera();
    let pose = seq.world_from_camera(0);
    let mut depths = Vec::new();
    for v in (0..54).step_by(6) {
        for u in (0..96).step_by(8) {
            let ray = cam
                .unproject(&nalgebra::Vector2::new(u as f64, v as f64))
                .unwrap()
                .normalize();
            if let Some((_, s, _, _)) = seq
                .scene()
                .cast(&pose.translation.vector, &(pose.rotation * ray))
            {
                depths.push(s);
            }
        }
    }
    let max = depths.iter().copied().fold(0.0, f64::max);
    let min = depths.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(max > 2.0 * min, "depths {min:.2}..{max:.2} m");
}

#[test]
fn bad_settings_are_errors() {
    let spec = sequence("UD").unwrap();
    let bad = [
        BenchmarkConfig {
            width: 4,
            ..BenchmarkConfig::quick()
        },
        BenchmarkConfig {
            fps: 0.0,
            ..BenchmarkConfig::quick()
        },
        BenchmarkConfig {
            readout_s: 0.1,
            ..BenchmarkConfig::quick()
        },
        BenchmarkConfig {
            corrupted_rows_per_frame: -1.0,
            ..BenchmarkConfig::quick()
        },
        BenchmarkConfig {
            exposure_s: 0.02,
            ..BenchmarkConfig::quick()
        },
        BenchmarkConfig {
            exposure_s: -0.001,
            ..BenchmarkConfig::quick()
        },
        BenchmarkConfig {
            exposure_samples: 0,
            ..BenchmarkConfig::quick()
        },
    ];
    for c in bad {
        assert!(FlightSequence::new(&spec, &c, 1).is_err(), "{c:?}");
    }
}

#[test]
fn exposure_samples_span_each_rows_window_around_its_rolling_shutter_time() {
    let e = 0.008;
    assert_eq!(exposure_offset(e, 1, 17, 0), 0.0);
    for k in [2, 4, 7] {
        for v in 0..50 {
            let offs: Vec<f64> = (0..k).map(|i| exposure_offset(e, k, v, i)).collect();
            assert!(
                offs.iter().all(|o| (-0.5 * e..=0.5 * e).contains(o)),
                "{offs:?}"
            );
            // Evenly spaced by e / k, centred on the row time to within e / (2 k).
            for w in offs.windows(2) {
                assert!((w[1] - w[0] - e / k as f64).abs() < 1e-12);
            }
            let mean = offs.iter().sum::<f64>() / k as f64;
            assert!(mean.abs() <= 0.5 * e / k as f64 + 1e-12);
        }
        // Four neighbouring rows sample different instants (stratified).
        let firsts: Vec<f64> = (0..4).map(|v| exposure_offset(e, k, v, 0)).collect();
        for (i, a) in firsts.iter().enumerate() {
            for b in &firsts[i + 1..] {
                assert!((a - b).abs() > 0.1 * e / k as f64, "{firsts:?}");
            }
        }
    }
}

#[test]
fn an_exposure_blurs_a_flapping_flight_and_zero_exposure_is_instantaneous() {
    let base = BenchmarkConfig {
        width: 160,
        height: 90,
        duration_s: 0.1,
        texel_scale: 4.0,
        noise_sigma: 0.0,
        corrupted_rows_per_frame: 0.0,
        ..BenchmarkConfig::full()
    };
    let spec = sequence("FF2").unwrap();
    let gradient_rms = |img: &RgbImage| {
        let g = img.to_gray();
        let (w, h) = g.dimensions();
        let d = g.as_slice();
        let mut acc = 0.0f64;
        for y in 0..h - 1 {
            for x in 0..w - 1 {
                let i = y * w + x;
                let (gx, gy) = (d[i + 1] - d[i], d[i + w] - d[i]);
                acc += f64::from(gx * gx + gy * gy);
            }
        }
        (acc / ((w - 1) * (h - 1)) as f64).sqrt()
    };
    let render = |exposure_s: f64, exposure_samples: usize| {
        let c = BenchmarkConfig {
            exposure_s,
            exposure_samples,
            ..base
        };
        FlightSequence::new(&spec, &c, 3)
            .unwrap()
            .render(4)
            .unwrap()
    };
    let sharp = render(0.0, 4);
    // Zero exposure: the instantaneous rolling-shutter render of the row poses.
    let seq = FlightSequence::new(
        &spec,
        &BenchmarkConfig {
            exposure_s: 0.0,
            ..base
        },
        3,
    )
    .unwrap();
    let lt = base.line_time_s();
    let t0 = seq.frame_time_s(4);
    let direct = seq
        .renderer
        .render(
            seq.scene(),
            Shutter::Rolling(&|v| seq.trajectory().world_from_body(t0 + v as f64 * lt)),
            None,
            mix(mix(3 ^ name_hash("FF2")) ^ 4),
        )
        .unwrap();
    assert_eq!(sharp.image, direct);
    // One sample at the centre of the window: the same instants as no exposure.
    assert_eq!(render(0.008, 1).image, sharp.image);
    // A 16 ms exposure of the shaking camera blurs: the gradients drop.
    let blurred = render(1.0 / 60.0, 8);
    let (g0, g1) = (gradient_rms(&sharp.image), gradient_rms(&blurred.image));
    assert!(g1 < 0.9 * g0, "gradient RMS {g1} blurred vs {g0} sharp");
    // The ground truth is the exposure's centre: unchanged.
    assert_eq!(blurred.orientation_0i, sharp.orientation_0i);
}
