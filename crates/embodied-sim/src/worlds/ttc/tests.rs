use super::*;

fn quick_spec(duration_s: f64, length_m: f64) -> SequenceSpec {
    SequenceSpec {
        name: "q".into(),
        duration_s,
        length_m,
        distance_m: 1.5,
        patch_width_m: 0.55,
        seed: 7,
    }
}

#[test]
fn table_sequences_match_lengths_excite_and_keep_the_patch_in_view() {
    for spec in table_2_1(1) {
        let (d, l) = (spec.duration_s, spec.length_m);
        let s = SequenceMotion::new(&spec, &SequenceConfig::default())
            .unwrap()
            .stats(d);
        eprintln!("{d} s {l} m: {s:?}");
        // Independent truth: the spec's length; a 1 kHz midpoint sum of a smooth
        // speed is accurate far below 1 %.
        assert!((s.length_m - l).abs() < 0.01 * l, "{} vs {l}", s.length_m);
        // Table 2.1's motions accelerate "often over 2 m/s^2".
        assert!(s.fraction_above_2mps2 > 0.3, "{s:?}");
        assert!(s.rms_acceleration_mps2 > 2.0, "{s:?}");
        // The patch stays in front and in view (half the vertical FOV is 0.51 rad).
        assert!(s.min_distance_m > 0.5, "{s:?}");
        assert!(s.max_off_axis_rad < 0.35, "{s:?} over {d} s");
    }
}

#[test]
fn events_are_time_ordered_at_the_d435i_rates() {
    let seq = TtcSequence::new(quick_spec(2.0, 2.0), SequenceConfig::default()).unwrap();
    let (mut g, mut a, mut f) = (0, 0, 0);
    let mut last = f64::NEG_INFINITY;
    for e in seq.events().unwrap() {
        assert!(e.t_s() >= last);
        last = e.t_s();
        match e {
            Event::Gyro { .. } => g += 1,
            Event::Accel { .. } => a += 1,
            Event::Frame { .. } => f += 1,
        }
    }
    assert_eq!((g, a, f), (801, 501, 181));
}

#[test]
fn a_resting_imu_sample_is_gravity_plus_motion() {
    // Noise-free IMU: the accelerometer equals R^T (a - g), checked against the
    // trajectory's closed-form derivatives.
    let mut config = SequenceConfig::default();
    config.imu.noise = crate::imu::ImuNoise::none();
    let seq = TtcSequence::new(quick_spec(1.0, 1.0), config).unwrap();
    for e in seq.events().unwrap().take(50) {
        if let Event::Accel { t_s, accel_mps2 } = e {
            let pose = seq.world_from_camera(t_s);
            let want = pose.rotation.inverse()
                * (seq.trajectory().acceleration_mps2(t_s) + Vector3::new(0.0, 0.0, 9.81));
            for k in 0..3 {
                assert!((accel_mps2[k] - want[k]).abs() < 1e-9);
            }
        }
    }
}

#[test]
fn the_patch_region_matches_the_general_renderer() {
    // Independent check of the region ray caster: embodied-sim's Renderer (1 ray per
    // pixel, no noise) on the same scene and pose gives the same grey levels inside
    // the patch window; the window is textured; outside the region is background.
    let config = SequenceConfig {
        width: 212,
        height: 120,
        focal_px: 107.0,
        supersample: 1,
        noise_sigma: 0.0,
        quantize_8bit: false,
        ..SequenceConfig::default()
    };
    let seq = TtcSequence::new(quick_spec(1.0, 1.0), config).unwrap();
    let mut ours = GrayImage::new(1, 1, 0.0).unwrap();
    seq.render_frame_into(10, &mut ours).unwrap();
    let renderer = crate::render::Renderer::new(
        *seq.camera(),
        crate::render::RenderParams {
            supersample: 1,
            noise_sigma: 0.0,
            corrupted_row_probability: 0.0,
        },
    )
    .unwrap();
    let pose = seq.world_from_camera(seq.frame_time_s(10));
    let reference: GrayImage = renderer
        .render(seq.scene(), crate::render::Shutter::Global(&pose), None, 0)
        .unwrap();
    let (x, y, w, h) = seq.patch_window_px(25).unwrap();
    let mut values = Vec::new();
    for yy in y..y + h {
        for xx in x..x + w {
            let a = ours.get(xx, yy).unwrap();
            assert!(
                (a - reference.get(xx, yy).unwrap()).abs() < 1e-4,
                "({xx}, {yy})"
            );
            values.push(a);
        }
    }
    let mean = values.iter().sum::<f32>() / values.len() as f32;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / values.len() as f32;
    assert!(var.sqrt() > 0.03, "patch not textured: std {}", var.sqrt());
    // Corner pixel: the renderer sees the wall or the floor, the region render the
    // background grey.
    assert_eq!(ours.get(0, 0).unwrap(), 0.5);
    assert!(reference.get(0, 0).unwrap() != 0.5);
}
