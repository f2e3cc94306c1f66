#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Identification and planning against analytic truth: a first-order lag driven by
//! sinusoids has a closed-form double integral, and a push is checked by integrating
//! the lag ODE on a fine grid, independently of the planner's formulas.

use std::f64::consts::TAU;

use evr_jump::identify::{IdentifyParams, identify};
use evr_jump::plan::{PlanParams, plan_jump, projectile};
use evr_jump::{Basis, Error, MeasurementLog};

/// Gain, time constant, distance, gravity of the synthetic robot.
const B: f64 = 0.2;
const D: f64 = 3.0;
const G: f64 = 9.81;
/// Start of the oscillation (s).
const T_OSC: f64 = 4.0;

/// `∬_0^t y` of the lag `tau y' = u - y`, `y(0) = 0`, for `u = A sin(w t)`:
/// `y = A/(1 + w^2 tau^2) (sin wt - w tau cos wt + w tau e^{-t/tau})`.
fn lag_sine_double_integral(a: f64, w: f64, tau: f64, t: f64) -> f64 {
    let k = a / (1.0 + w * w * tau * tau);
    let ii_sin = t / w - (w * t).sin() / (w * w);
    let ii_cos = (1.0 - (w * t).cos()) / (w * w);
    let ii_exp = tau * t - tau * tau * (1.0 - (-t / tau).exp());
    k * (ii_sin - w * tau * ii_cos + w * tau * ii_exp)
}

/// A noise-free log: `u = u0 + a1 sin(w t') + a3 sin(3 w t')`, `t' = t - 4 s` after 4 s, held over 1 ms steps, `phi`
/// from the closed form at 60 fps frames on the 1 ms grid.
fn synthetic_log(tau: f64) -> MeasurementLog {
    let dt = 1e-3;
    let n = 14_001;
    let (u0, a1, a3, w) = (G / B, 10.0, 4.0, TAU);
    let (x0, v0) = (0.5, 0.01);
    let mut u = Vec::with_capacity(n);
    let mut phi = Vec::with_capacity(n);
    for k in 0..n {
        // The mid-step value: a held input's best match to the continuous one.
        // The oscillation starts at 4 s, as the procedure's does.
        let t = k as f64 * dt;
        let tm = (t + 0.5 * dt - T_OSC).max(0.0);
        u.push(u0 + a1 * (w * tm).sin() + a3 * (3.0 * w * tm).sin());
        let frame = (k * 60) % 1000 < 60;
        phi.push(frame.then(|| {
            let step = u0 * (0.5 * t * t - tau * t + tau * tau * (1.0 - (-t / tau).exp()));
            let to = (t - T_OSC).max(0.0);
            let ii = step
                + lag_sine_double_integral(a1, w, tau, to)
                + lag_sine_double_integral(a3, 3.0 * w, tau, to);
            (x0 + v0 * t - 0.5 * G * t * t + B * ii) / D
        }));
    }
    MeasurementLog { dt_s: dt, u, phi }
}

/// Identifies the synthetic log of lag `tau` and checks `d` and `g_b` against the
/// truth to the relative tolerances given.
fn identify_synthetic(
    tau: f64,
    params: &IdentifyParams,
    d_tol: f64,
    g_tol: f64,
) -> evr_jump::Identification {
    let id = identify(&synthetic_log(tau), params).unwrap();
    let (d_true, g_true) = (D / B, G / B);
    let d_err = (id.d_embodied - d_true).abs() / d_true;
    let g_err = (id.g_bias - g_true).abs() / g_true;
    assert!(d_err < d_tol, "d {} vs {d_true} ({d_err:e})", id.d_embodied);
    assert!(g_err < g_tol, "g_b {} vs {g_true} ({g_err:e})", id.g_bias);
    id
}

#[test]
fn noise_free_log_recovers_lag_distance_and_gravity() {
    let params = IdentifyParams::default();
    // A time constant of the basis itself, near the dissertation's 0.1 s.
    let tau = params.basis.taus_s[30];
    let id = identify_synthetic(tau, &params, 2e-3, 1e-4);
    // The step response of the identified lag against 1 - e^{-t/tau}.
    for t in [0.02, 0.05, 0.1, 0.2, 0.5, 1.0] {
        let s = id.step_response(t);
        let truth = 1.0 - (-t / tau).exp();
        assert!((s - truth).abs() < 1e-2, "step({t}) = {s} vs {truth}");
    }
    assert!(id.residual_rms < 1e-5, "residual {}", id.residual_rms);
}

#[test]
fn a_lag_between_the_basis_time_constants_is_recovered() {
    // 0.105 s falls midway (in log) between the basis's 0.1006 and 0.1094 s: the fit
    // must mix the two, and the DC gain is extrapolated from the two excited
    // frequencies. The identification may use a fifth of the 1 % budget of d (issue 24).
    let params = IdentifyParams::default();
    let tau = 0.105;
    assert!(params.basis.taus_s.iter().all(|t| (t - tau).abs() > 4e-3));
    identify_synthetic(tau, &params, 2e-3, 2e-5);
}

#[test]
fn constant_input_is_not_excited() {
    let mut log = synthetic_log(0.1);
    log.u.iter_mut().for_each(|u| *u = G / B);
    match identify(&log, &IdentifyParams::default()) {
        Err(Error::NotExcited { ratio, .. }) => assert!(ratio < 1e-9),
        other => panic!("expected NotExcited, got {other:?}"),
    }
}

#[test]
fn log_without_frames_after_the_loss_start_names_its_last_line() {
    let mut log = synthetic_log(0.1);
    for p in log.phi.iter_mut().skip(3_000) {
        *p = None;
    }
    match identify(&log, &IdentifyParams::default()) {
        Err(Error::InvalidLog { line, .. }) => assert_eq!(line, log.len() + 1),
        other => panic!("expected InvalidLog, got {other:?}"),
    }
}

/// An identification of a known lag `tau` with embodied `d` and `g_b`.
fn known(tau: f64, d: f64, g_b: f64) -> evr_jump::Identification {
    let basis = Basis::geometric(1, tau, tau, 4.0).unwrap();
    let c = vec![1.0 / basis.dc_gain(&[1.0])];
    evr_jump::Identification {
        d_embodied: d,
        g_bias: g_b,
        x0_embodied: 0.0,
        v0_embodied: 0.0,
        dc_gain_over_d: 1.0 / d,
        coefficients: c,
        basis,
        excitation: 1.0,
        residual_rms: 0.0,
        frames: 0,
        qp_status: embodied_core::qp::QpStatus::Solved,
        qp_iterations: 0,
        qp_ms: 0.0,
        total_ms: 0.0,
    }
}

/// Velocity and displacement after playing `push[k]` over step k (k < n) through the
/// lag, integrated with 100 substeps per control step.
fn simulate_push(push: &[f64], dt: f64, tau: f64) -> (f64, f64) {
    let sub = 100;
    let h = dt / sub as f64;
    let (mut y, mut v, mut x) = (0.0, 0.0, 0.0);
    for &u in &push[..push.len() - 1] {
        for _ in 0..sub {
            // RK2 midpoint on y' = (u - y)/tau, v' = y, x' = v.
            let ym = y + 0.5 * h * (u - y) / tau;
            let vm = v + 0.5 * h * y;
            x += h * vm;
            v += h * ym;
            y += h * (u - ym) / tau;
        }
    }
    (v, x)
}

#[test]
fn planned_push_reaches_the_launch_velocity_over_d_m() {
    let (d, g_b, tau, d_m) = (15.0, 49.05, 0.1, 1.5);
    let id = known(tau, d, g_b);
    let params = PlanParams::default();
    let plan = plan_jump(&id, d_m, &params).unwrap();
    let (v_l, _) = projectile(d, g_b, params.launch_angle_rad).unwrap();
    assert!((plan.v_launch - v_l).abs() < 1e-12);
    let (v, x) = simulate_push(&plan.push, plan.dt_s, tau);
    assert!((v - v_l).abs() / v_l < 1e-4, "v(T) = {v} vs v_l = {v_l}");
    assert!((x - d_m).abs() / d_m < 1e-3, "x(T) = {x} vs d_m = {d_m}");
    assert!(plan.push.iter().all(|&u| u >= -1e-9));
    assert_eq!(plan.push.len(), 251);
    assert!(plan.push[0] == 0.0 && plan.push[250] == 0.0);
    // The played command carries the gravity offset along the legs.
    let off = g_b * params.launch_angle_rad.sin();
    assert!((plan.ctrl[0] - off).abs() < 1e-12 && plan.ctrl.len() == plan.preload_steps + 250);
}

#[test]
fn projectile_lands_at_the_distance() {
    let (v, tf) = projectile(3.0, 9.81, 0.7).unwrap();
    // Integrate the flight: x = v cos t, z = v sin t - g t^2 / 2.
    assert!((v * 0.7f64.cos() * tf - 3.0).abs() < 1e-12);
    assert!((v * 0.7f64.sin() * tf - 0.5 * 9.81 * tf * tf).abs() < 1e-12);
}

#[test]
fn impossible_gap_is_refused_with_the_shortfall() {
    let (d, g_b, tau, d_m) = (15.0, 49.05, 0.1, 1.5);
    let id = known(tau, d, g_b);
    // A limit of four times gravity cannot throw the body 15 units.
    let limit = 4.0 * g_b;
    let params = PlanParams {
        max_command: Some(limit),
        ..PlanParams::default()
    };
    match plan_jump(&id, d_m, &params) {
        Err(Error::OutOfReach {
            needed_v,
            reachable_v,
            shortfall_percent,
            reachable_d,
            ..
        }) => {
            assert!(reachable_v > 0.0 && reachable_v < needed_v);
            assert!((shortfall_percent - 100.0 * (needed_v - reachable_v) / needed_v).abs() < 1e-9);
            // The reachable velocity is an upper bound: the full limit for the whole
            // push cannot give more than limit - offset times the push's velocity gain.
            let bound = (limit - g_b * params.launch_angle_rad.sin()) * 0.25;
            assert!(
                reachable_v <= bound * (1.0 + 1e-6),
                "{reachable_v} > {bound}"
            );
            assert!(reachable_d < d);
            // And the farthest jump is plannable under the same limit.
            let near = known(tau, 0.9 * reachable_d, g_b);
            assert!(plan_jump(&near, d_m, &params).is_ok());
        }
        other => panic!("expected OutOfReach, got {other:?}"),
    }
}
