//! Trajectory derivatives vs finite differences, and integration of the noise-free
//! simulated IMU recovering the trajectory.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::so3;
use embodied_sim::imu::{ImuNoise, ImuParams, SimImu};
use embodied_sim::trajectory::{
    FlappingParams, HandHeldParams, MobileRobotParams, flapping_flight, hand_held_fixating,
    mobile_robot,
};
use embodied_sim::{SinusoidTrajectory, Trajectory};
use hal::Imu;
use nalgebra::Vector3;

fn generators() -> Vec<(&'static str, SinusoidTrajectory)> {
    vec![
        (
            "hand_held",
            hand_held_fixating(&HandHeldParams::default(), 1).unwrap(),
        ),
        (
            "mobile",
            mobile_robot(&MobileRobotParams::default(), 2).unwrap(),
        ),
        (
            "flapping",
            flapping_flight(&FlappingParams::default(), 3).unwrap(),
        ),
    ]
}

#[test]
fn derivatives_match_finite_differences() {
    for (name, traj) in generators() {
        // Step relative to the fastest motion (flapping up to 60 Hz harmonics).
        let h = 1e-5;
        for i in 0..20 {
            let t = 0.137 * i as f64;
            let p = |t: f64| traj.world_from_body(t).translation.vector;
            let v_fd = (p(t + h) - p(t - h)) / (2.0 * h);
            let v = traj.velocity_mps(t);
            assert!(
                (v_fd - v).norm() < 1e-6 * (1.0 + v.norm()),
                "{name} v at {t}"
            );
            let a_fd = (traj.velocity_mps(t + h) - traj.velocity_mps(t - h)) / (2.0 * h);
            let a = traj.acceleration_mps2(t);
            assert!(
                (a_fd - a).norm() < 1e-5 * (1.0 + a.norm()),
                "{name} a at {t}"
            );
            let r0 = traj.world_from_body(t - h).rotation;
            let r1 = traj.world_from_body(t + h).rotation;
            let w_fd = so3::log_quat(&(r0.inverse() * r1)) / (2.0 * h);
            let w = traj.angular_velocity_rps(t);
            assert!(
                (w_fd - w).norm() < 1e-5 * (1.0 + w.norm()),
                "{name} w at {t}: {w_fd} vs {w}"
            );
        }
    }
}

#[test]
fn generators_are_seeded_and_in_range() {
    let a = hand_held_fixating(&HandHeldParams::default(), 5).unwrap();
    let b = hand_held_fixating(&HandHeldParams::default(), 5).unwrap();
    let c = hand_held_fixating(&HandHeldParams::default(), 6).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    // The hand-held camera keeps the patch within 0.15 rad of its optical axis (the
    // fixation is first order in lateral / distance).
    let p = HandHeldParams::default();
    for i in 0..100 {
        let pose = a.world_from_body(0.1 * i as f64);
        let d = pose
            .inverse_transform_point(&p.target_m.into())
            .coords
            .normalize();
        assert!(d.z > 0.15f64.cos(), "patch {:.3} rad off axis", d.z.acos());
    }
    // Flapping rotation frequency lies in 12-20 Hz.
    let f = flapping_flight(&FlappingParams::default(), 9).unwrap();
    let f0 = f.rotation_terms[0].freq_hz;
    assert!((12.0..=20.0).contains(&f0));
    // The mobile robot stays at its height.
    let m = mobile_robot(&MobileRobotParams::default(), 1).unwrap();
    for i in 0..30 {
        assert!((m.world_from_body(0.3 * i as f64).translation.z - 0.3).abs() < 1e-12);
    }
}

/// Integrates gyro (midpoint rotation) and accelerometer (trapezoid on world
/// acceleration) from the true initial state and compares with the trajectory.
fn integrate_and_compare(traj: &SinusoidTrajectory, duration_s: f64) -> (f64, f64) {
    let params = ImuParams {
        noise: ImuNoise::none(),
        ..ImuParams::default()
    };
    let mut imu = SimImu::new(traj, params, 0).unwrap();
    let g = params.gravity_mps2;
    // Raw streams at their own rates.
    let n_g = (duration_s * params.gyro_rate_hz) as usize;
    let gyro: Vec<_> = (0..=n_g).map(|_| imu.next_gyro()).collect();
    let n_a = (duration_s * params.accel_rate_hz) as usize;
    let accel: Vec<_> = (0..=n_a).map(|_| imu.next_accel()).collect();
    // Orientation at the accelerometer stamps, from the gyro (linear interpolation of
    // the rate between gyro samples, midpoint rule per gyro interval).
    let mut r = traj.world_from_body(0.0).rotation;
    let mut rot_at = vec![r];
    let mut gi = 0;
    let omega_at = |t_ns: i64, gi: usize| {
        let (t0, w0) = gyro[gi];
        let (t1, w1) = gyro[gi + 1];
        w0 + (w1 - w0) * ((t_ns - t0) as f64 / (t1 - t0) as f64)
    };
    let mut t_prev = 0i64;
    for &(t_ns, _) in accel.iter().skip(1) {
        // Sub-intervals split at gyro stamps.
        let mut t = t_prev;
        while t < t_ns {
            while gyro[gi + 1].0 <= t {
                gi += 1;
            }
            let t_next = gyro[gi + 1].0.min(t_ns);
            let mid = (t + t_next) / 2;
            let w = omega_at(mid, gi);
            r *= so3::exp_quat(&(w * ((t_next - t) as f64 * 1e-9)));
            t = t_next;
        }
        rot_at.push(r);
        t_prev = t_ns;
    }
    let mut p = traj.world_from_body(0.0).translation.vector;
    let mut v = traj.velocity_mps(0.0);
    let a_world = |k: usize| rot_at[k] * accel[k].1 + g;
    let mut worst_p: f64 = 0.0;
    let mut worst_r: f64 = 0.0;
    for k in 1..accel.len() {
        let dt = (accel[k].0 - accel[k - 1].0) as f64 * 1e-9;
        let (a0, a1) = (a_world(k - 1), a_world(k));
        p += v * dt + (a0 * (2.0 / 6.0) + a1 * (1.0 / 6.0)) * dt * dt;
        v += (a0 + a1) * 0.5 * dt;
        let truth = traj.world_from_body(accel[k].0 as f64 * 1e-9);
        worst_p = worst_p.max((p - truth.translation.vector).norm());
        worst_r = worst_r.max(so3::log_quat(&(truth.rotation.inverse() * rot_at[k])).norm());
    }
    (worst_p, worst_r)
}

#[test]
fn integrating_noise_free_imu_recovers_trajectory() {
    let traj = hand_held_fixating(&HandHeldParams::default(), 11).unwrap();
    let (dp, dr) = integrate_and_compare(&traj, 3.0);
    assert!(dp < 2e-3, "position drift {dp} m over 3 s");
    assert!(dr < 1e-4, "rotation drift {dr} rad over 3 s");
    let traj = mobile_robot(&MobileRobotParams::default(), 12).unwrap();
    let (dp, dr) = integrate_and_compare(&traj, 3.0);
    assert!(dp < 2e-3, "position drift {dp} m over 3 s");
    assert!(dr < 1e-4, "rotation drift {dr} rad over 3 s");
}

#[test]
fn resting_imu_reads_gravity_and_noise_is_seeded() {
    let rest = SinusoidTrajectory::fixed(nalgebra::Isometry3::identity());
    let mut imu = SimImu::new(
        &rest,
        ImuParams {
            noise: ImuNoise::none(),
            ..ImuParams::default()
        },
        0,
    )
    .unwrap();
    let (_, f) = imu.next_accel();
    assert!((f - Vector3::new(0.0, 0.0, 9.81)).norm() < 1e-12);
    let (_, w) = imu.next_gyro();
    assert!(w.norm() < 1e-12);

    let mut a = SimImu::new(&rest, ImuParams::default(), 4).unwrap();
    let mut b = SimImu::new(&rest, ImuParams::default(), 4).unwrap();
    a.set_now_ns(100_000_000);
    b.set_now_ns(100_000_000);
    let (mut sa, mut sb) = (Vec::new(), Vec::new());
    a.poll_imu(&mut sa).unwrap();
    b.poll_imu(&mut sb).unwrap();
    assert_eq!(sa, sb);
    // 400 Hz: stamps 0, 2.5 ms, ..., 100 ms.
    assert_eq!(sa.len(), 41);
    assert_eq!(sa[1].stamp_ns, 2_500_000);
    // Gyro white noise: sample std close to density * sqrt(rate).
    let sigma = ImuNoise::consumer().gyro_noise_density * 400f64.sqrt();
    let m2: f64 = sa.iter().map(|s| s.gyro.norm_squared()).sum::<f64>() / (3.0 * sa.len() as f64);
    assert!(
        (m2.sqrt() / sigma - 1.0).abs() < 0.3,
        "{} vs {sigma}",
        m2.sqrt()
    );
    // Polling again delivers nothing new.
    sa.clear();
    a.poll_imu(&mut sa).unwrap();
    assert!(sa.is_empty());
}

#[test]
fn time_offset_shifts_the_measured_motion() {
    let traj = flapping_flight(&FlappingParams::default(), 1).unwrap();
    let offset = 0.004;
    let p = ImuParams {
        noise: ImuNoise::none(),
        time_offset_s: offset,
        ..ImuParams::default()
    };
    let mut imu = SimImu::new(&traj, p, 0).unwrap();
    for _ in 0..10 {
        let (stamp, w) = imu.next_gyro();
        let truth = traj.angular_velocity_rps(stamp as f64 * 1e-9 - offset);
        assert!((w - truth).norm() < 1e-12);
    }
}
