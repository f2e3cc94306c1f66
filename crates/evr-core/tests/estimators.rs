#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Estimators (3.10), (3.11), (3.16)/(3.17), the excitation check (3.37), the sliding
//! window and the closed-loop invariance (3.12), each against an independent truth: an
//! exact simulation of the double integrator (or of a first-order actuator lag).

use evr_core::actuator::{ActuatorProblem, BasisFunction, estimate_actuator};
use evr_core::control::{Pid, PidGains};
use evr_core::estimate::{Scratch, estimate_embodied, estimate_unbiased};
use evr_core::{Error, InputTrack, Segment, SlidingWindow, WindowParams};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Exact double integrator `x'' = b u` with `u` held over steps of `h`: returns the
/// state at time `t` (not necessarily on the grid).
struct Truth {
    h: f64,
    u: Vec<f64>,
    b: f64,
    x0: f64,
    v0: f64,
}

impl Truth {
    fn state(&self, t: f64) -> (f64, f64) {
        let (mut x, mut v) = (self.x0, self.v0);
        let mut s = 0.0;
        for &u in &self.u {
            let dt = (t - s).min(self.h);
            if dt <= 0.0 {
                break;
            }
            x += v * dt + 0.5 * self.b * u * dt * dt;
            v += self.b * u * dt;
            s += self.h;
        }
        (x, v)
    }

    fn track(&self) -> InputTrack {
        let t: Vec<f64> = (0..self.u.len()).map(|k| k as f64 * self.h).collect();
        InputTrack::zero_order_hold(&t, &self.u, self.u.len() as f64 * self.h).unwrap()
    }
}

/// The touching oscillation: `u = -A cos(w t)` (acceleration of the distance), 100 Hz.
fn oscillation(b: f64, x0: f64, v0: f64, seconds: f64) -> Truth {
    let h = 0.01;
    let w = 2.0 * std::f64::consts::PI / 3.0;
    let a = 0.25 * w * w;
    let n = (seconds / h).round() as usize;
    Truth {
        h,
        u: (0..n).map(|k| -a * (w * k as f64 * h).cos()).collect(),
        b,
        x0,
        v0,
    }
}

/// Phi_W = x / d at 30 fps over `[t0, t1]`.
fn phi_samples(truth: &Truth, d: f64, t0: f64, t1: f64) -> (Vec<f64>, Vec<f64>) {
    let mut t = Vec::new();
    let mut p = Vec::new();
    let mut k = (t0 * 30.0).ceil() as i64;
    while (k as f64) / 30.0 <= t1 {
        let tk = k as f64 / 30.0;
        t.push(tk);
        p.push(truth.state(tk).0 / d);
        k += 1;
    }
    (t, p)
}

#[test]
fn noise_free_oscillation_recovers_the_embodied_state() {
    for b in [0.5, 1.0, 2.0] {
        let (d, x0, v0) = (0.15, 1.5, 0.0);
        let truth = oscillation(b, x0, v0, 10.0);
        let (t, p) = phi_samples(&truth, d, 7.0, 10.0);
        let input = truth.track();
        let mut s = Scratch::default();
        let params = WindowParams::default();
        let (xw, vw) = truth.state(t[0]);
        let (xe, ve) = truth.state(*t.last().unwrap());
        let e = estimate_embodied(&t, &p, &input, &params, &mut s).unwrap();
        let u = estimate_unbiased(&t, &p, &input, &params, &mut s)
            .unwrap()
            .to_embodied()
            .unwrap();
        for est in [e, u] {
            assert!((est.d_over_b - d / b).abs() < 1e-6 * d / b, "d/b {est:?}");
            assert!((est.x0_over_b - xw / b).abs() < 1e-6, "x0/b {est:?}");
            assert!((est.v0_over_b - vw / b).abs() < 1e-6, "v0/b {est:?}");
            assert!((est.x_end_over_b - xe / b).abs() < 1e-6);
            assert!((est.v_end_over_b - ve / b).abs() < 1e-6);
        }
    }
}

#[test]
fn zero_input_is_not_excited() {
    let truth = Truth {
        h: 0.01,
        u: vec![0.0; 400],
        b: 1.0,
        x0: 1.0,
        v0: -0.1,
    };
    let (t, p) = phi_samples(&truth, 0.2, 0.0, 3.0);
    let mut s = Scratch::default();
    let params = WindowParams::default();
    let r = estimate_unbiased(&t, &p, &truth.track(), &params, &mut s);
    assert!(matches!(r, Err(Error::NotExcited { .. })), "{r:?}");
    let r = estimate_embodied(&t, &p, &truth.track(), &params, &mut s);
    assert!(matches!(r, Err(Error::NotExcited { .. })), "{r:?}");
    // The message says what happened.
    let msg = r.unwrap_err().to_string();
    assert!(msg.contains("did not excite"), "{msg}");
}

#[test]
fn unbiased_form_is_unbiased_under_zero_mean_noise() {
    // Monte-Carlo mean of b/d over 2000 noisy windows vs the truth, within 4 standard
    // errors; noise of 2% of Phi_W's mean.
    let (b, d) = (1.0, 0.15);
    let truth = oscillation(b, 1.5, 0.0, 10.0);
    let (t, p) = phi_samples(&truth, d, 7.0, 10.0);
    let input = truth.track();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let noise = Normal::new(0.0, 0.02 * 8.0).unwrap();
    let mut s = Scratch::default();
    let params = WindowParams::default();
    let n = 2000;
    let mut vals = Vec::with_capacity(n);
    for _ in 0..n {
        let pn: Vec<f64> = p.iter().map(|v| v + noise.sample(&mut rng)).collect();
        vals.push(
            estimate_unbiased(&t, &pn, &input, &params, &mut s)
                .unwrap()
                .b_over_d,
        );
    }
    let mean = vals.iter().sum::<f64>() / n as f64;
    let var = vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let se = (var / n as f64).sqrt();
    let truth_bd = b / d;
    assert!(
        (mean - truth_bd).abs() < 4.0 * se,
        "mean {mean} vs {truth_bd}, se {se}"
    );
    // The noise is large enough that the test means something.
    assert!(var.sqrt() > 0.01 * truth_bd);
}

#[test]
fn error_falls_as_the_resolution_rises() {
    // Quantize the target's width to whole pixels with a random quantization boundary
    // (3.5.4); mean |error| of d/b over 26 offsets at each resolution.
    let (b, d) = (1.0, 0.15);
    let truth = oscillation(b, 1.5, 0.0, 10.0);
    let (t, _) = phi_samples(&truth, d, 7.0, 10.0);
    let input = truth.track();
    let mut s = Scratch::default();
    let params = WindowParams::default();
    let mut errs = Vec::new();
    for res in [100.0, 200.0, 400.0, 800.0, 1600.0] {
        let f = res / 2.0; // focal length (px) for a 90 degree field of view
        let mut sum = 0.0;
        for q in 0..26 {
            let delta = -0.5 + q as f64 / 25.0;
            let pq: Vec<f64> = t
                .iter()
                .map(|&tk| {
                    let w_px = f * d / truth.state(tk).0;
                    1.0 / (((w_px + delta).round() - delta).max(1.0) / f)
                })
                .collect();
            let est = estimate_unbiased(&t, &pq, &input, &params, &mut s)
                .unwrap()
                .to_embodied()
                .unwrap();
            sum += (est.d_over_b - d / b).abs() / (d / b);
        }
        errs.push(sum / 26.0);
    }
    for w in errs.windows(2) {
        assert!(w[1] < w[0], "error does not fall with resolution: {errs:?}");
    }
    // Roughly like 1/resolution: 16x the resolution gives at least 6x less error.
    assert!(errs[4] < errs[0] / 6.0, "{errs:?}");
}

#[test]
fn sliding_window_matches_the_batch_estimate() {
    let (b, d) = (2.0, 0.15);
    let truth = oscillation(b, 2.0, 0.0, 10.0);
    let mut win = SlidingWindow::new(3.0, WindowParams::default()).unwrap();
    let (t, p) = phi_samples(&truth, d, 0.0, 10.0);
    let mut k = 0;
    for (j, &u) in truth.u.iter().enumerate() {
        let t0 = j as f64 * truth.h;
        win.push_input(Segment {
            t0_s: t0,
            t1_s: t0 + truth.h,
            u0: u,
            u1: u,
        })
        .unwrap();
        while k < t.len() && t[k] <= t0 + truth.h + 1e-12 {
            win.push_phi(t[k], p[k]).unwrap();
            k += 1;
        }
    }
    let est = win.estimate_unbiased().unwrap().to_embodied().unwrap();
    assert!((est.d_over_b - d / b).abs() < 1e-6 * d / b, "{est:?}");
    assert!(est.t_end_s - est.t0_s <= 3.0 + 1e-9);
    assert!(est.t_end_s - est.t0_s > 2.9);
    let (xe, _) = truth.state(est.t_end_s);
    assert!((est.x_end_over_b - xe / b).abs() < 1e-6);
    // Known scale: position and velocity from a short span.
    let st = win.estimate_with_scale(d / b, 0.5).unwrap();
    let (xe, ve) = truth.state(st.t_end_s);
    assert!((st.x_end_over_b - xe / b).abs() < 1e-6);
    assert!((st.v_end_over_b - ve / b).abs() < 1e-6);
}

/// First-order lag `x_act' = (u - x_act)/tau`, `X'' = b x_act`, simulated with RK4 at
/// 0.1 ms (independent of the estimator's discretization).
fn lag_truth(u: &dyn Fn(f64) -> f64, tau: f64, b: f64, t_end: f64) -> Vec<(f64, f64)> {
    let h = 1e-4;
    let n = (t_end / h).round() as usize;
    let mut s = [0.0f64, 0.0, 0.0]; // x, v, act
    let mut out = Vec::with_capacity(n + 1);
    out.push((0.0, s[0]));
    let f = |t: f64, s: [f64; 3]| [s[1], b * s[2], (u(t) - s[2]) / tau];
    for k in 0..n {
        let t = k as f64 * h;
        let k1 = f(t, s);
        let a = |s: [f64; 3], k: [f64; 3], c: f64| [0, 1, 2].map(|i| s[i] + c * k[i]);
        let k2 = f(t + 0.5 * h, a(s, k1, 0.5 * h));
        let k3 = f(t + 0.5 * h, a(s, k2, 0.5 * h));
        let k4 = f(t + h, a(s, k3, h));
        s = [0, 1, 2].map(|i| s[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        out.push(((k + 1) as f64 * h, s[0]));
    }
    out
}

#[test]
fn actuator_estimator_recovers_a_first_order_lag() {
    // Input held over 1 ms steps (a multi-sine), lag 0.1 s, b = 0.2, d = 3 (the jumping
    // nominal values); basis of three first-order responses containing the true one.
    let (tau, b, d) = (0.1, 0.2, 3.0);
    let dt = 1e-3;
    let n = 6000;
    let u_grid: Vec<f64> = (0..n)
        .map(|k| {
            let t = k as f64 * dt;
            (2.0 * t).sin() + 0.5 * (7.3 * t).sin() + 0.3 * (17.0 * t).cos()
        })
        .collect();
    let u_fn = |t: f64| u_grid[((t / dt).floor() as usize).min(n - 1)];
    let truth = lag_truth(&u_fn, tau, b, n as f64 * dt);
    // Phi_W = (X + 3) / d at 60 fps over [2, 6] s (X(0) = 0, distance 3 m).
    let mut t = Vec::new();
    let mut p = Vec::new();
    for k in 120..360 {
        let tk = k as f64 / 60.0;
        let x = truth[(tk / 1e-4).round() as usize].1;
        t.push(tk);
        p.push((x + 3.0) / d);
    }
    let basis = [
        BasisFunction::FirstOrder { tau_s: 0.03 },
        BasisFunction::FirstOrder { tau_s: 0.1 },
        BasisFunction::FirstOrder { tau_s: 0.3 },
    ];
    let inputs: [&[f64]; 1] = [&u_grid];
    let phi: [&[f64]; 1] = [&p];
    let est = estimate_actuator(&ActuatorProblem {
        input_dt_s: dt,
        input_t0_s: 0.0,
        inputs: &inputs,
        phi_t_s: &t,
        phi: &phi,
        basis: &basis,
        excitation_tolerance: 1e-12,
    })
    .unwrap();
    let c = &est.coefficients[0][0];
    assert!((c[1] - b / d).abs() < 2e-3 * b / d, "{c:?}");
    assert!(
        c[0].abs() < 2e-3 * b / d && c[2].abs() < 2e-3 * b / d,
        "{c:?}"
    );
    // (3.17): distance in units of the actuator's DC gain: X(t0)/b.
    let units = est.in_units_of(0, 0).unwrap();
    let x_t0 = truth[(t[0] / 1e-4).round() as usize].1 + 3.0;
    assert!((units.x0 - x_t0 / b).abs() < 2e-3 * x_t0 / b, "{units:?}");
    assert!((units.d - d / b).abs() < 2e-3 * d / b);

    // FIR special case: a pure 50 ms delay on a basis of delayed deltas, with a
    // broadband input (delayed copies of a smooth input are nearly dependent).
    let u_grid: Vec<f64> = (0..n)
        .map(|k| {
            let t = k as f64 * dt;
            [2.0, 7.3, 17.0, 41.0, 83.0, 131.0]
                .iter()
                .map(|w| (w * t + w).sin())
                .sum::<f64>()
        })
        .collect();
    let inputs: [&[f64]; 1] = [&u_grid];
    let delay = 0.05;
    let fir_truth = {
        let h = dt;
        let mut x = 0.0;
        let mut v = 0.0;
        let mut xs = vec![0.0; n + 1];
        for k in 0..n {
            let dk = (delay / h).round() as usize;
            let a = if k >= dk { b * u_grid[k - dk] } else { 0.0 };
            x += v * h + 0.5 * a * h * h;
            v += a * h;
            xs[k + 1] = x;
        }
        xs
    };
    let mut p2 = Vec::new();
    let mut t2 = Vec::new();
    for k in 0..=4000usize.div_ceil(10) {
        let kk = 2000 + k * 10; // every 10 ms from 2 s
        if kk > n {
            break;
        }
        t2.push(kk as f64 * dt);
        p2.push((fir_truth[kk] + 3.0) / d);
    }
    let fir: Vec<BasisFunction> = (0..5)
        .map(|i| BasisFunction::Delay {
            delay_s: 0.025 * i as f64,
        })
        .collect();
    let phi2: [&[f64]; 1] = [&p2];
    let est = estimate_actuator(&ActuatorProblem {
        input_dt_s: dt,
        input_t0_s: 0.0,
        inputs: &inputs,
        phi_t_s: &t2,
        phi: &phi2,
        basis: &fir,
        excitation_tolerance: 1e-12,
    })
    .unwrap();
    let c = &est.coefficients[0][0];
    assert!((c[2] - b / d).abs() < 1e-6, "{c:?}");
    for (i, ci) in c.iter().enumerate() {
        if i != 2 {
            assert!(ci.abs() < 1e-6, "{c:?}");
        }
    }
}

#[test]
fn actuator_estimator_reports_missing_excitation() {
    let dt = 1e-3;
    let zero = vec![0.0; 3000];
    let t: Vec<f64> = (60..180).map(|k| k as f64 / 60.0).collect();
    let p = vec![10.0; t.len()];
    let inputs: [&[f64]; 1] = [&zero];
    let phi: [&[f64]; 1] = [&p];
    let basis = [BasisFunction::FirstOrder { tau_s: 0.1 }];
    let r = estimate_actuator(&ActuatorProblem {
        input_dt_s: dt,
        input_t0_s: 0.0,
        inputs: &inputs,
        phi_t_s: &t,
        phi: &phi,
        basis: &basis,
        excitation_tolerance: 1e-10,
    });
    assert!(matches!(r, Err(Error::NotExcited { .. })), "{r:?}");
    // Two identical inputs are linearly dependent (3.35): not excited either.
    let u: Vec<f64> = (0..3000).map(|k| (k as f64 * 0.01).sin()).collect();
    let inputs2: [&[f64]; 2] = [&u, &u];
    let r = estimate_actuator(&ActuatorProblem {
        input_dt_s: dt,
        input_t0_s: 0.0,
        inputs: &inputs2,
        phi_t_s: &t,
        phi: &phi,
        basis: &basis,
        excitation_tolerance: 1e-10,
    });
    assert!(matches!(r, Err(Error::NotExcited { .. })), "{r:?}");
}

/// Measurement phase then closed loop (3.12), returning the embodied trajectory `x/b`
/// sampled every 10 ms: the truth runs in metres with gain `b`; the controller only sees
/// `Phi_W = x/d` and its own input.
fn closed_loop_embodied(b: f64, d: f64, x0_embodied: f64, gains: PidGains) -> Vec<f64> {
    let h = 0.01;
    // Measurement: 3 s of oscillation from rest at x0 = x0_embodied * b metres.
    let w = 2.0 * std::f64::consts::PI / 3.0;
    let a = 0.25 * w * w;
    let (mut x, mut v) = (x0_embodied * b, 0.0);
    let mut track = InputTrack::new();
    let mut ts = Vec::new();
    let mut ps = Vec::new();
    let mut t = 0.0;
    for k in 0..300 {
        let u = -a * (w * t).cos();
        ts.push(t);
        ps.push(x / d);
        track
            .push(Segment {
                t0_s: t,
                t1_s: t + h,
                u0: u,
                u1: u,
            })
            .unwrap();
        x += v * h + 0.5 * b * u * h * h;
        v += b * u * h;
        t = (k + 1) as f64 * h;
    }
    let mut s = Scratch::default();
    let est = estimate_unbiased(&ts, &ps, &track, &WindowParams::default(), &mut s)
        .unwrap()
        .to_embodied()
        .unwrap();
    // Closed loop on x/b = Phi d/b, velocity from the efference copy, to 0.
    let mut pid = Pid::new(gains, 10.0).unwrap();
    let mut v_hat = (v / d) * est.d_over_b; // the estimator's velocity at the end
    let mut out = Vec::new();
    for _ in 0..3000 {
        let x_hat = (x / d) * est.d_over_b;
        out.push(x_hat);
        let u = pid.update(-x_hat, -v_hat, h);
        x += v * h + 0.5 * b * u * h * h;
        v += b * u * h;
        v_hat += u * h;
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    /// (3.12): for b in {0.5, 1, 2} the closed loop in embodied units is the same, with
    /// gains chosen as if b = 1, for any target size and start.
    #[test]
    fn closed_loop_in_embodied_units_is_invariant_to_b(
        d in 0.05f64..0.5,
        x0 in 0.5f64..3.0,
        omega in 0.6f64..2.0,
    ) {
        let gains = PidGains::triple_pole(omega);
        let base = closed_loop_embodied(1.0, d, x0, gains);
        for b in [0.5, 2.0] {
            let other = closed_loop_embodied(b, d, x0, gains);
            for (p, q) in base.iter().zip(&other) {
                prop_assert!((p - q).abs() < 1e-6 * x0, "b = {b}: {p} vs {q}");
            }
        }
        // And it is stable: the embodied distance decays toward 0.
        prop_assert!(base.last().unwrap().abs() < 0.1 * x0);
    }
}

#[test]
fn random_noise_seeded_runs_repeat() {
    let mut a = ChaCha8Rng::seed_from_u64(3);
    let mut b = ChaCha8Rng::seed_from_u64(3);
    assert_eq!(a.random::<u64>(), b.random::<u64>());
}
