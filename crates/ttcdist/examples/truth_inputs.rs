//! Isolates the estimator from the tracker on the synthetic Table 2.1 sequences
//! (`embodied_sim::worlds::ttc`): instead of tracking rendered images, each frame's
//! affine homography is the exact first-order (Jacobian) approximation, at the patch
//! centre, of the true plane-induced homography in the rotation-compensated frame
//! (rotation from the gyro integrator, as the pipeline uses it). What error remains is the
//! estimator's (modelling, window fit, observer) plus the IMU's, never the tracker's.
//!
//! ```text
//! cargo run --release -p ttcdist --example truth_inputs -- [seed] [imu: none|noisy|accel|gyro|consumer|tactical] [slant: on|off] [phi: planar|fronto] [bias: online|none]
//! ```
//!
//! Prints per sequence the RMS relative depth error and the ATE (rigid SE(3) alignment,
//! as `ttcdist-trajectory`). Used to find the cause of issue 5 (docs/ttcdist.md).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::align::{Alignment, ate};
use embodied_sim::ImuNoise;
use embodied_sim::worlds::ttc::{Event, ImuVariant, SequenceConfig, TtcSequence, table_2_1};
use lk_tracker::Status;
use nalgebra::{Matrix3, Vector3};
use std::time::{Duration, Instant};
use ttcdist::{Estimator, PhiSlant, PipelineParams};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(1).map_or(1, |s| s.parse().unwrap());
    // none | noisy | accel (gyro noise-free) | gyro (accelerometer noise-free)
    let imu = args.get(2).map_or("none", String::as_str);
    let noisy = imu != "none";
    let slant = args.get(3).is_none_or(|s| s != "off");
    let fronto = args.get(4).is_some_and(|s| s == "fronto");
    let mut config = match imu {
        "consumer" => SequenceConfig::with_imu(ImuVariant::Consumer),
        "tactical" => SequenceConfig::with_imu(ImuVariant::Tactical),
        _ => SequenceConfig::default(),
    };
    let bias_none = args.get(5).is_some_and(|s| s == "none");
    let clean = ImuNoise::none();
    match imu {
        "none" => config.imu.noise = clean,
        "accel" => {
            config.imu.noise.gyro_noise_density = 0.0;
            config.imu.noise.gyro_bias_random_walk = 0.0;
            config.imu.noise.gyro_bias_initial_rps = clean.gyro_bias_initial_rps;
        }
        "gyro" => {
            config.imu.noise.accel_noise_density = 0.0;
            config.imu.noise.accel_bias_random_walk = 0.0;
            config.imu.noise.accel_bias_initial_mps2 = clean.accel_bias_initial_mps2;
        }
        _ => {}
    }
    // Diagnosis: the consumer IMU without some of its scale-factor and misalignment
    // errors, NO_SCALE=all|gyro_scale|gyro_mis|accel.
    let no_scale = std::env::var("NO_SCALE").unwrap_or_default();
    if no_scale == "all" || no_scale == "gyro_scale" {
        config.imu.errors.gyro_scale = Vector3::zeros();
    }
    if no_scale == "all" || no_scale == "gyro_mis" {
        config.imu.errors.gyro_misalignment_rad = Vector3::zeros();
    }
    if no_scale == "all" || no_scale == "accel" {
        config.imu.errors.accel_scale = Vector3::zeros();
        config.imu.errors.accel_misalignment_rad = Vector3::zeros();
    }
    if !slant {
        config.max_slant_rad = 0.0;
    }
    let params = PipelineParams {
        phi_slant: if fronto {
            PhiSlant::FrontoParallel
        } else {
            PhiSlant::default()
        },
        bias: if bias_none {
            ttcdist::bias::BiasEstimation::None
        } else {
            ttcdist::bias::BiasEstimation::Online
        },
        imu_lever_arm_m: config.imu.errors.lever_arm_m.into(),
        ..PipelineParams::default()
    };
    let mut params = params;
    if let Ok(v) = std::env::var("ACCEL_BIAS") {
        params.bias_params.accel = v != "0";
    }
    if std::env::var_os("REFRAME").is_some() {
        params.bias_params.reframe = true;
    }
    if let Some(v) = std::env::var_os("BIAS_WINDOW_S") {
        params.bias_params.window_s = v.to_string_lossy().parse().unwrap();
    }
    if let Some(v) = std::env::var_os("LONG_AFTER") {
        params.bias_params.long_after_windows = v.to_string_lossy().parse().unwrap();
    }
    if let Ok(v) = std::env::var("EXACT_LAG") {
        params.bias_params.exact_lag = v != "0";
    }
    if let Ok(v) = std::env::var("OBSERVED_ONLY") {
        params.bias_params.observed_only = v != "0";
    }
    if let Some(v) = std::env::var_os("FORGET_S") {
        params.bias_params.forget_s = v.to_string_lossy().parse().unwrap();
    }
    if std::env::var("CONSTRAINT").is_ok_and(|v| v == "tau") {
        params.constraint = ttcdist::Constraint::Tau;
    }
    if let Some(v) = std::env::var_os("INFO_SCALE") {
        params.bias_params.information_scale = v.to_string_lossy().parse().unwrap();
    }
    println!("seed {seed}, imu noisy {noisy}, slant {slant}, params {params:?}");
    let dump = std::env::var_os("TRUTH_DUMP").is_some();
    let mut sum = 0.0;
    // Time spent in the estimator's push_* calls (the truth construction excluded).
    let mut busy = Duration::ZERO;
    let mut frames = 0usize;
    for spec in table_2_1(seed) {
        let seq = TtcSequence::new(spec, config).unwrap();
        let r0 = seq.world_from_camera(0.0).rotation;
        let c0 = seq.world_from_camera(0.0).translation.vector;
        let plane = seq.patch_plane().world_from_plane();
        // Plane in the first camera frame: p^T X = 1 with p = n / d.
        let n = r0.inverse_transform_vector(&(plane.rotation * Vector3::z()));
        let d = n.dot(&r0.inverse_transform_vector(&(plane.translation.vector - c0)));
        let p = n / d;
        let target = r0.inverse_transform_vector(&(seq.patch_centre_m() - c0));
        let x0 = [target.x / target.z, target.y / target.z];
        let mut est = Estimator::new(0.0, x0, params.clone()).unwrap();
        let (mut et, mut ep, mut rp) = (Vec::new(), Vec::new(), Vec::new());
        let mut rel_sq = 0.0;
        let mut last_bias = None;
        let mut count = 0usize;
        // ORACLE=gyro|accel|both: subtract the simulator's true turn-on biases from the
        // samples (diagnosis: what error each bias alone leaves).
        let oracle = std::env::var("ORACLE").unwrap_or_default();
        let (obg, oba) = seq.initial_imu_biases();
        let obg = if oracle == "gyro" || oracle == "both" {
            obg
        } else {
            Vector3::zeros()
        };
        let oba = if oracle == "accel" || oracle == "both" {
            oba
        } else {
            Vector3::zeros()
        };
        for e in seq.events().unwrap() {
            match e {
                Event::Gyro { t_s, gyro_rps } => {
                    let clock = Instant::now();
                    est.push_gyro(t_s, (Vector3::from(gyro_rps) - obg).into())
                        .unwrap();
                    busy += clock.elapsed();
                }
                Event::Accel { t_s, accel_mps2 } => {
                    let clock = Instant::now();
                    est.push_accel(t_s, (Vector3::from(accel_mps2) - oba).into())
                        .unwrap();
                    busy += clock.elapsed();
                }
                Event::Frame { index: 0, .. } => {}
                Event::Frame { t_s, .. } => {
                    let pose = seq.world_from_camera(t_s);
                    // Fixed-frame camera offset and the estimated compensation.
                    let c = r0.inverse_transform_vector(&(pose.translation.vector - c0));
                    let r_true = (r0.inverse() * pose.rotation).to_rotation_matrix();
                    let r_est = est.gyro().rotation_at(t_s).to_rotation_matrix();
                    // Compensated coordinates: R_est R_true^T (X - c), X on the plane.
                    let h: Matrix3<f64> = r_est.matrix()
                        * r_true.matrix().transpose()
                        * (Matrix3::identity() - c * p.transpose());
                    let xh = h * Vector3::new(x0[0], x0[1], 1.0);
                    let w = xh.z;
                    let f = [xh.x / w, xh.y / w];
                    let mut a = [[0.0; 3]; 2];
                    for i in 0..2 {
                        for j in 0..2 {
                            a[i][j] = (h[(i, j)] - f[i] * h[(2, j)]) / w;
                        }
                        a[i][2] = f[i] - a[i][0] * x0[0] - a[i][1] * x0[1];
                    }
                    let clock = Instant::now();
                    let out = est.push_affine(t_s, &a, Status::Converged).unwrap();
                    busy += clock.elapsed();
                    frames += 1;
                    last_bias = out.imu_bias;
                    let z_true = target.z - c.z;
                    if let Some(z) = out.depth {
                        rel_sq += (z / z_true - 1.0).powi(2);
                        count += 1;
                        if dump {
                            eprintln!(
                                "{} {t_s:.3} {z:.5} {z_true:.5} {:?} {:?} {:?}",
                                seq.spec().name,
                                out.mode,
                                out.solutions.map(|s| s.map(|s| (s.z0 * 1e4).round() / 1e4)),
                                out.excitation_mps2.map(|e| (e * 100.0).round() / 100.0)
                            );
                        }
                    }
                    if let Some(q) = out.camera_position {
                        et.push(t_s);
                        ep.push(Vector3::from(q));
                        rp.push(pose.translation.vector);
                    }
                }
            }
        }
        if std::env::var_os("MOTION_STATS").is_some() {
            // What excites the heading gyro bias: depth change and rotation, RMS over the
            // sequence, and the camera's rotation rate RMS per camera axis.
            let (mut zs, mut rs, mut ws) = (Vec::new(), Vec::new(), [0.0f64; 3]);
            let steps = (seq.spec().duration_s * 100.0) as usize;
            for k in 0..steps {
                let t = k as f64 / 100.0;
                let pose = seq.world_from_camera(t);
                let c = r0.inverse_transform_vector(&(pose.translation.vector - c0));
                zs.push(target.z - c.z);
                let rel = r0.inverse() * pose.rotation;
                rs.push(rel.scaled_axis());
                let next = seq.world_from_camera(t + 0.01).rotation;
                let w = (pose.rotation.inverse() * next).scaled_axis() / 0.01;
                for i in 0..3 {
                    ws[i] += w[i] * w[i];
                }
            }
            let n = zs.len() as f64;
            let zm = zs.iter().sum::<f64>() / n;
            let zsd = (zs.iter().map(|z| (z - zm).powi(2)).sum::<f64>() / n).sqrt();
            let rm = rs.iter().fold(Vector3::zeros(), |a, r| a + r) / n;
            let rsd = rs
                .iter()
                .fold(Vector3::zeros(), |a, r| {
                    a + (r - rm).component_mul(&(r - rm))
                })
                .map(|v| (v / n).sqrt());
            println!(
                "  motion: depth mean {zm:.3} m sd {:.1} cm; rotation sd (first camera x y z) {:.3} {:.3} {:.3} rad; rate rms (camera) {:.3} {:.3} {:.3} rad/s; gravity in first camera {:?}",
                100.0 * zsd,
                rsd.x,
                rsd.y,
                rsd.z,
                (ws[0] / n).sqrt(),
                (ws[1] / n).sqrt(),
                (ws[2] / n).sqrt(),
                r0.inverse_transform_vector(&Vector3::z())
                    .map(|v| (v * 100.0).round() / 100.0)
                    .as_slice()
            );
        }
        let (bg, ba) = seq.initial_imu_biases();
        if std::env::var_os("BIAS_DEBUG").is_some() {
            println!("  {last_bias:?}");
        }
        if let Some(b) = last_bias {
            let f = |c: &ttcdist::bias::Component| {
                c.value().map_or("n/o".to_string(), |v| format!("{v:.5}"))
            };
            println!(
                "  gyro bias true {:.5} {:.5} {:.5} est {} {} {}; accel true {:.3} {:.3} {:.3} est {} {} {}",
                bg.x,
                bg.y,
                bg.z,
                f(&b.gyro_rps[0]),
                f(&b.gyro_rps[1]),
                f(&b.gyro_rps[2]),
                ba.x,
                ba.y,
                ba.z,
                f(&b.accel_mps2[0]),
                f(&b.accel_mps2[1]),
                f(&b.accel_mps2[2]),
            );
        }
        let a = ate(&ep, &rp, Alignment::Rigid).unwrap();
        let s = ate(&ep, &rp, Alignment::Similarity).unwrap();
        sum += 100.0 * a.rmse;
        println!(
            "{}: depth rel. RMS {:.3} %, ATE {:.2} cm (Sim3 {:.2} cm, scale {:.3}), {} poses",
            seq.spec().name,
            100.0 * (rel_sq / count.max(1) as f64).sqrt(),
            100.0 * a.rmse,
            100.0 * s.rmse,
            s.alignment.scale,
            et.len()
        );
    }
    println!("mean ATE {:.2} cm", sum / 10.0);
    println!(
        "estimator: {frames} frames in {:.3} s of push_* calls, {:.0} frames/s (IMU samples included)",
        busy.as_secs_f64(),
        frames as f64 / busy.as_secs_f64()
    );
}
