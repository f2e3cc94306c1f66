//! IMU bias estimation (issue 29) against the simulator's ground truth: biases recovered
//! on a noise-free sequence with known biases, "not observable" for an unexcited window,
//! the standstill initialisation, and the camera-IMU time offset applied.
//!
//! The estimator is fed the exact affine homography of each frame (the first-order
//! approximation at the patch centre of the true plane-induced homography in the
//! rotation-compensated frame, as `examples/truth_inputs.rs`), so what is tested is the
//! estimator and the IMU model, not the tracker.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::align::{Alignment, ate};
use embodied_sim::ImuNoise;
use embodied_sim::worlds::ttc::{Event, SequenceConfig, SequenceSpec, TtcSequence};
use lk_tracker::Status;
use nalgebra::{Matrix3, Vector3};
use ttcdist::bias::window::{Bounds, Component, JointSolver, Sample};
use ttcdist::bias::{BiasEstimation, ImuBiasEstimate, Standstill, StandstillParams};
use ttcdist::{Error, Estimator, PipelineParams};

fn spec(duration_s: f64, length_m: f64, seed: u64) -> SequenceSpec {
    SequenceSpec {
        name: "bias".into(),
        duration_s,
        length_m,
        distance_m: 1.5,
        patch_width_m: 0.55,
        seed,
    }
}

/// Runs the estimator on exact affines; returns the ATE (cm) and the last bias estimate.
fn run(seq: &TtcSequence, params: PipelineParams) -> (f64, Option<ImuBiasEstimate>) {
    let r0 = seq.world_from_camera(0.0).rotation;
    let c0 = seq.world_from_camera(0.0).translation.vector;
    let plane = seq.patch_plane().world_from_plane();
    let n = r0.inverse_transform_vector(&(plane.rotation * Vector3::z()));
    let d = n.dot(&r0.inverse_transform_vector(&(plane.translation.vector - c0)));
    let p = n / d;
    let target = r0.inverse_transform_vector(&(seq.patch_centre_m() - c0));
    let x0 = [target.x / target.z, target.y / target.z];
    let mut est = Estimator::new(0.0, x0, params).unwrap();
    let (mut ep, mut rp) = (Vec::new(), Vec::new());
    let mut bias = None;
    for e in seq.events().unwrap() {
        match e {
            Event::Gyro { t_s, gyro_rps } => est.push_gyro(t_s, gyro_rps).unwrap(),
            Event::Accel { t_s, accel_mps2 } => est.push_accel(t_s, accel_mps2).unwrap(),
            Event::Frame { index: 0, .. } => {}
            Event::Frame { t_s, .. } => {
                let pose = seq.world_from_camera(t_s);
                let c = r0.inverse_transform_vector(&(pose.translation.vector - c0));
                let r_true = (r0.inverse() * pose.rotation).to_rotation_matrix();
                let r_est = est.gyro().rotation_at(t_s).to_rotation_matrix();
                let h: Matrix3<f64> = r_est.matrix()
                    * r_true.matrix().transpose()
                    * (Matrix3::identity() - c * p.transpose());
                let xh = h * Vector3::new(x0[0], x0[1], 1.0);
                let f = [xh.x / xh.z, xh.y / xh.z];
                let mut a = [[0.0; 3]; 2];
                for i in 0..2 {
                    for j in 0..2 {
                        a[i][j] = (h[(i, j)] - f[i] * h[(2, j)]) / xh.z;
                    }
                    a[i][2] = f[i] - a[i][0] * x0[0] - a[i][1] * x0[1];
                }
                let out = est.push_affine(t_s, &a, Status::Converged).unwrap();
                bias = out.imu_bias;
                if let Some(q) = out.camera_position {
                    ep.push(Vector3::from(q));
                    rp.push(pose.translation.vector);
                }
            }
        }
    }
    (100.0 * ate(&ep, &rp, Alignment::Rigid).unwrap().rmse, bias)
}

fn clean_config() -> SequenceConfig {
    let mut c = SequenceConfig::default();
    c.imu.noise = ImuNoise::none();
    c
}

#[test]
fn biases_are_recovered_on_a_noise_free_sequence_with_known_biases() {
    let mut config = clean_config();
    let gyro = Vector3::new(0.012, -0.015, 0.010); // 0.6-0.9 deg/s
    let accel = Vector3::new(0.30, -0.25, 0.35);
    config.imu.noise.gyro_bias_initial_rps = gyro;
    config.imu.noise.accel_bias_initial_mps2 = accel;
    let seq = TtcSequence::new(spec(14.0, 12.0, 5), config).unwrap();
    assert_eq!(seq.initial_imu_biases(), (gyro, accel));
    let (ate_online, est) = run(&seq, PipelineParams::default());
    let est = est.expect("online estimation reports biases");
    let (ate_none, _) = run(
        &seq,
        PipelineParams {
            bias: BiasEstimation::None,
            ..PipelineParams::default()
        },
    );
    eprintln!("ATE online {ate_online:.2} cm, none {ate_none:.2} cm, {est:?}");
    // The gyro bias: every component within 20 % of the truth (the motion excites all
    // three over 14 s).
    for j in 0..3 {
        let v = est.gyro_rps[j].value().expect("gyro bias observed");
        assert!(
            (v - gyro[j]).abs() < 0.2 * gyro[j].abs(),
            "gyro {j}: {v} vs {}",
            gyro[j]
        );
    }
    // The accelerometer bias where reported: within 20 %.
    for j in 0..3 {
        if let Some(v) = est.accel_mps2[j].value() {
            assert!(
                (v - accel[j]).abs() < 0.2 * accel[j].abs(),
                "accel {j}: {v} vs {}",
                accel[j]
            );
        }
    }
    // And the trajectory is the better for it.
    assert!(ate_online < 0.5 * ate_none, "{ate_online} vs {ate_none}");
}

/// A window of a camera translating without rotating in front of the patch at 1.5 m
/// (`Q = X / Z0` and `a = -X'' - g` exact), at 100 Hz over 2 s.
fn translating_window(amplitude_m: f64) -> (Vec<Sample>, f64) {
    let g = Vector3::new(0.0, 9.81, 0.0); // gravity along +y (camera y down)
    let z0 = 1.5;
    let depth0 = z0 + 0.8 * amplitude_m * 1.0f64.sin();
    let samples = (0..201)
        .map(|k| {
            let t = k as f64 * 0.01;
            let w = [4.1, 3.3, 2.7];
            let x = Vector3::new(
                amplitude_m * (w[0] * t).sin(),
                0.6 * amplitude_m * (w[1] * t + 0.4).sin(),
                z0 + 0.8 * amplitude_m * (w[2] * t + 1.0).sin(),
            );
            let xdd = Vector3::new(
                -w[0] * w[0] * amplitude_m * (w[0] * t).sin(),
                -w[1] * w[1] * 0.6 * amplitude_m * (w[1] * t + 0.4).sin(),
                -w[2] * w[2] * 0.8 * amplitude_m * (w[2] * t + 1.0).sin(),
            );
            let q = x / depth0;
            let a = -xdd - g;
            Sample {
                q: [q.x, q.y, q.z],
                a: [a.x, a.y, a.z],
                r: Matrix3::identity(),
                lag: [0.0; 6],
            }
        })
        .collect();
    (samples, depth0)
}

#[test]
fn an_unexcited_window_reports_the_biases_as_not_observable() {
    let bounds = Bounds {
        gyro_std_rps: 0.05f64.to_radians(),
        accel_std_mps2: 0.05,
    };
    let mut solver = JointSolver::new(201);
    // Translation without rotation: the accelerometer bias is indistinguishable from
    // gravity (R constant), whatever the acceleration.
    let (samples, z0) = translating_window(0.2);
    let w = solver.solve(&samples, 0.01, z0, &bounds).unwrap();
    for (j, c) in w.accel.iter().enumerate() {
        assert!(
            matches!(c, Component::NotObservable { .. }),
            "accel {j} without rotation: {c:?}"
        );
    }
    // The gyro bias across gravity is seen through g t^3/6 even so: a number, near the
    // true residual 0 (exact data).
    for j in [0, 2] {
        let v = w.gyro[j].value().expect("tilt components observed");
        assert!(v.abs() < 1e-4, "gyro {j}: {v}");
    }
    // A camera at rest: nothing but gravity; the component along gravity (y) has no
    // signal at all.
    let (still, z0) = translating_window(0.0);
    let w = solver.solve(&still, 0.01, z0, &bounds).unwrap();
    assert!(
        matches!(w.gyro[1], Component::NotObservable { .. }),
        "{:?}",
        w.gyro[1]
    );
}

#[test]
fn standstill_initialisation_recovers_the_gyro_bias_of_a_sequence_starting_at_rest() {
    let mut config = SequenceConfig::default(); // BMI055 noise and bias walk
    let gyro = Vector3::new(0.015, -0.009, 0.012);
    let accel = Vector3::new(0.2, 0.4, -0.3);
    config.imu.noise.gyro_bias_initial_rps = gyro;
    config.imu.noise.accel_bias_initial_mps2 = accel;
    config.start_at_rest_s = 1.0;
    let seq = TtcSequence::new(spec(4.0, 3.0, 8), config).unwrap();
    let mut still = Standstill::new(0.0, StandstillParams::default());
    let mut moving = Standstill::new(
        2.0,
        StandstillParams {
            duration_s: 0.5,
            ..StandstillParams::default()
        },
    );
    for e in seq.events().unwrap() {
        match e {
            Event::Gyro { t_s, gyro_rps } => {
                still.push_gyro(t_s, gyro_rps);
                moving.push_gyro(t_s, gyro_rps);
            }
            Event::Accel { t_s, accel_mps2 } => {
                still.push_accel(t_s, accel_mps2);
                moving.push_accel(t_s, accel_mps2);
            }
            Event::Frame { .. } => {}
        }
    }
    let init = still.result().unwrap();
    // The mean of 200 samples of white noise 0.0049 rad/s: within 4 sigma = 0.0014.
    for j in 0..3 {
        assert!(
            (init.gyro_rps[j] - gyro[j]).abs() < 1.4e-3,
            "{:?} vs {gyro}",
            init.gyro_rps
        );
    }
    // Along gravity (the first camera's orientation from the simulator): the bias
    // component `accel . u`, u the unit specific force at rest.
    let r0 = seq.world_from_camera(0.0).rotation;
    let u = r0.inverse_transform_vector(&Vector3::z());
    let want = accel.dot(&u);
    let got = Vector3::from(init.accel_mps2).dot(&u);
    assert!((got - want).abs() < 0.02, "{got} vs {want}");
    // Two seconds in, the camera moves: no initialisation.
    assert!(matches!(moving.result(), Err(Error::NotAtRest { .. })));
    // The pipeline seeded with it starts from the right gyro bias.
    let params = PipelineParams {
        initial_bias: Some(init),
        ..PipelineParams::default()
    };
    let est = Estimator::new(0.0, [0.0, 0.0], params).unwrap();
    let b = est.imu_bias().unwrap();
    for j in 0..3 {
        let v = b.gyro_rps[j].value().expect("known from the standstill");
        assert!((v - gyro[j]).abs() < 1.4e-3);
    }
}

#[test]
fn a_sequence_with_a_5_ms_imu_offset_scores_like_the_aligned_one_when_the_offset_is_given() {
    let config = SequenceConfig::default();
    let mut late = config;
    late.imu.time_offset_s = 0.005;
    let aligned = TtcSequence::new(spec(6.0, 5.0, 9), config).unwrap();
    let shifted = TtcSequence::new(spec(6.0, 5.0, 9), late).unwrap();
    let (ate_aligned, _) = run(&aligned, PipelineParams::default());
    let (ate_given, _) = run(
        &shifted,
        PipelineParams {
            imu_time_offset_s: 0.005,
            ..PipelineParams::default()
        },
    );
    let (ate_ignored, _) = run(&shifted, PipelineParams::default());
    eprintln!(
        "ATE aligned {ate_aligned:.3}, offset given {ate_given:.3}, ignored {ate_ignored:.3} cm"
    );
    assert!(
        (ate_given - ate_aligned).abs() < 0.1 * ate_aligned + 0.05,
        "{ate_given} vs {ate_aligned}"
    );
}

#[test]
fn efference_copy_feedback_estimates_no_biases() {
    // The joint solve reads the accelerometer; with efference copies the window holds the
    // control input, so online estimation must stay off rather than fit biases to it.
    let online = PipelineParams {
        bias: BiasEstimation::Online,
        ..PipelineParams::default()
    };
    let measured = Estimator::new(0.0, [0.0, 0.0], online.clone()).unwrap();
    assert!(measured.imu_bias().is_some());
    let efference = Estimator::new(
        0.0,
        [0.0, 0.0],
        PipelineParams {
            feedback: ttcdist::Feedback::EfferenceCopy,
            ..online
        },
    )
    .unwrap();
    assert!(efference.imu_bias().is_none());
}
