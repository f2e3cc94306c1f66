//! The IMU's turn-on biases, scale factor, misalignment and lever arm against analytic
//! answers, and the trajectory that starts at rest.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::so3;
use embodied_sim::imu::{ImuNoise, ImuParams, SimImu};
use embodied_sim::trajectory::{HandHeldParams, StartAtRest, hand_held_fixating};
use embodied_sim::worlds::ttc::{ImuVariant, SequenceConfig, TtcSequence, table_2_1};
use embodied_sim::{ImuErrors, SinusoidTrajectory, Trajectory, TurnOnBias};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// A camera spinning at a constant body rate about its own origin: `R(t) = exp(w t)`.
struct Spin(Vector3<f64>);

impl Trajectory for Spin {
    fn world_from_body(&self, t_s: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_scaled_axis(self.0 * t_s),
        )
    }
    fn velocity_mps(&self, _: f64) -> Vector3<f64> {
        Vector3::zeros()
    }
    fn acceleration_mps2(&self, _: f64) -> Vector3<f64> {
        Vector3::zeros()
    }
    fn angular_velocity_rps(&self, _: f64) -> Vector3<f64> {
        self.0
    }
}

fn clean(turn_on: Option<TurnOnBias>, errors: ImuErrors) -> ImuParams {
    ImuParams {
        noise: ImuNoise::none(),
        turn_on,
        errors,
        ..ImuParams::default()
    }
}

#[test]
fn turn_on_biases_are_seeded_within_the_datasheet_bounds_and_read_at_rest() {
    let rest = SinusoidTrajectory::fixed(Isometry3::identity());
    let bmi = TurnOnBias::bmi055();
    assert!((bmi.gyro_max_rps - 1f64.to_radians()).abs() < 1e-15);
    assert!((bmi.accel_max_mps2 - 0.070 * 9.81).abs() < 1e-12);
    let mut draws = Vec::new();
    for seed in 0..20u64 {
        let p = clean(Some(bmi), ImuErrors::default());
        let (g, a) = p.initial_biases(seed);
        for c in g.iter() {
            assert!((0.5 * bmi.gyro_max_rps..=bmi.gyro_max_rps).contains(&c.abs()));
        }
        for c in a.iter() {
            assert!((0.5 * bmi.accel_max_mps2..=bmi.accel_max_mps2).contains(&c.abs()));
        }
        assert_eq!(p.initial_biases(seed), (g, a), "same seed, same draw");
        // The resting, noise-free IMU reads exactly gravity plus the drawn bias.
        let mut imu = SimImu::new(&rest, p, seed).unwrap();
        let (_, w) = imu.next_gyro();
        let (_, f) = imu.next_accel();
        assert!((w - g).norm() < 1e-15);
        assert!((f - Vector3::new(0.0, 0.0, 9.81) - a).norm() < 1e-12);
        draws.push(g);
    }
    // Signs differ between seeds (not one fixed pattern).
    assert!(draws.iter().any(|g| g.x > 0.0) && draws.iter().any(|g| g.x < 0.0));
    let adis = TurnOnBias::adis16448();
    assert!(adis.gyro_max_rps < 0.2 * bmi.gyro_max_rps);
}

#[test]
fn scale_factor_and_misalignment_act_as_the_documented_matrix() {
    // A constant body rate about a fixed axis: the rotation vector grows linearly.
    let w = Vector3::new(0.4, -0.7, 0.25);
    let traj = Spin(w);
    let errors = ImuErrors {
        gyro_scale: Vector3::new(0.01, -0.02, 0.005),
        gyro_misalignment_rad: Vector3::new(0.003, 0.0, -0.002),
        ..ImuErrors::default()
    };
    let mut imu = SimImu::new(&traj, clean(None, errors), 0).unwrap();
    let (_, got) = imu.next_gyro();
    // T = (I + diag(s)) (I + [m]x), written out by hand.
    let (s, m) = (errors.gyro_scale, errors.gyro_misalignment_rad);
    let mw = w + m.cross(&w);
    let want = Vector3::new((1.0 + s.x) * mw.x, (1.0 + s.y) * mw.y, (1.0 + s.z) * mw.z);
    assert!((got - want).norm() < 1e-12, "{got} vs {want}");
}

#[test]
fn lever_arm_adds_the_centripetal_acceleration_of_a_spinning_camera() {
    // The camera spins at a constant rate about its own origin (no translation); an IMU
    // r away from it feels omega x (omega x r) on top of gravity.
    let w = Vector3::new(0.0, 2.0, 0.0);
    let traj = Spin(w);
    let r = Vector3::new(0.05, 0.0, 0.02);
    let errors = ImuErrors {
        lever_arm_m: r,
        ..ImuErrors::default()
    };
    let mut imu = SimImu::new(&traj, clean(None, errors), 0).unwrap();
    let (_, f) = imu.next_accel();
    let gravity_in_body = Vector3::new(0.0, 0.0, 9.81); // R = I at t = 0
    let want = gravity_in_body + w.cross(&w.cross(&r));
    // |omega x (omega x r)| = 4 * 0.0539 m/s^2; the central difference of a constant
    // rate is exact.
    assert!((f - want).norm() < 1e-9, "{f} vs {want}");
}

#[test]
fn start_at_rest_holds_still_then_moves_with_exact_derivatives() {
    let inner = hand_held_fixating(&HandHeldParams::default(), 3).unwrap();
    let traj = StartAtRest {
        inner: inner.clone(),
        rest_s: 1.0,
        ramp_s: 0.5,
    };
    let p0 = inner.world_from_body(0.0);
    for i in 0..10 {
        let t = 0.1 * i as f64;
        assert!(traj.velocity_mps(t).norm() == 0.0);
        assert!(traj.angular_velocity_rps(t).norm() == 0.0);
        assert!(traj.acceleration_mps2(t).norm() == 0.0);
        assert_eq!(traj.world_from_body(t), p0);
    }
    // After the ramp: the inner motion shifted by rest + ramp / 2.
    let t = 4.0;
    let shifted = inner.world_from_body(t - 1.25);
    assert!(
        (traj.world_from_body(t).translation.vector - shifted.translation.vector).norm() < 1e-12
    );
    // Derivatives against finite differences, on the ramp and after it.
    let h = 1e-5;
    for &t in &[1.1, 1.3, 1.45, 2.0, 3.7] {
        let p = |t: f64| traj.world_from_body(t).translation.vector;
        let v_fd = (p(t + h) - p(t - h)) / (2.0 * h);
        assert!((v_fd - traj.velocity_mps(t)).norm() < 1e-6, "v at {t}");
        let a_fd = (traj.velocity_mps(t + h) - traj.velocity_mps(t - h)) / (2.0 * h);
        assert!((a_fd - traj.acceleration_mps2(t)).norm() < 1e-5, "a at {t}");
        let r0 = traj.world_from_body(t - h).rotation;
        let r1 = traj.world_from_body(t + h).rotation;
        let w_fd = so3::log_quat(&(r0.inverse() * r1)) / (2.0 * h);
        assert!(
            (w_fd - traj.angular_velocity_rps(t)).norm() < 1e-5,
            "w at {t}"
        );
    }
}

#[test]
fn consumer_variant_draws_per_sequence_biases_and_keeps_the_motion() {
    let spec = table_2_1(1).remove(0);
    let ideal = TtcSequence::new(spec.clone(), SequenceConfig::default()).unwrap();
    let consumer = TtcSequence::new(spec, SequenceConfig::with_imu(ImuVariant::Consumer)).unwrap();
    // Same motion.
    assert_eq!(
        ideal.world_from_camera(3.3),
        consumer.world_from_camera(3.3)
    );
    let (g_ideal, _) = ideal.initial_imu_biases();
    let (g, a) = consumer.initial_imu_biases();
    assert!(g_ideal.amax() < 0.003);
    // BMI055-scale: every axis between half and all of 1 deg/s / 70 mg (plus the
    // ideal variant's small fixed biases).
    for c in (g - g_ideal).iter() {
        assert!((0.5 * 1f64.to_radians()..=1f64.to_radians()).contains(&c.abs()));
    }
    assert!(a.amax() > 0.3 && a.amax() < 0.75);
}

#[test]
fn start_at_rest_without_rest_is_the_inner_trajectory_at_every_time() {
    // Including t = 0 and before it (an IMU time offset samples there): the sequences
    // without a rest must see exactly the motion they saw before the wrapper existed.
    let inner = hand_held_fixating(&HandHeldParams::default(), 3).unwrap();
    let traj = StartAtRest {
        inner: inner.clone(),
        rest_s: 0.0,
        ramp_s: 0.0,
    };
    for &t in &[-0.01, 0.0, 1e-9, 0.0025, 1.0, 7.3] {
        assert_eq!(
            traj.world_from_body(t),
            inner.world_from_body(t),
            "pose at {t}"
        );
        assert_eq!(traj.velocity_mps(t), inner.velocity_mps(t), "v at {t}");
        assert_eq!(
            traj.acceleration_mps2(t),
            inner.acceleration_mps2(t),
            "a at {t}"
        );
        assert_eq!(
            traj.angular_velocity_rps(t),
            inner.angular_velocity_rps(t),
            "w at {t}"
        );
    }
}
