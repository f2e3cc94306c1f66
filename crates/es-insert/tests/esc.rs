//! The extremum seeking controller (4.4, 4.5) against analytic answers: the minimum of a
//! known quadratic, the ripple the modulation must leave, and the exactness of the
//! discretization (the same trajectory at any tick rate).
#![allow(clippy::unwrap_used)]

use es_insert::esc::{DISSERTATION_AMPLITUDE, DISSERTATION_FREQUENCY_HZ, Esc, EscParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `L = sum_i c_i (theta_i - theta*_i)^2` in the dissertation's units (m, rad): curvatures
/// chosen so that every channel converges at 0.03-0.06 /s with the dissertation's gains
/// (rate `k_i c_i b_i Re G_hpf(w_i)`).
const CURVATURE: [f64; 6] = [350.0, 350.0, 350.0, 0.5, 0.5, 0.5];
const MINIMUM: [f64; 6] = [1.0e-3, -2.0e-3, 0.5e-3, 0.05, -0.03, 0.02];

fn quadratic(theta: &[f64]) -> f64 {
    (0..6)
        .map(|i| CURVATURE[i] * (theta[i] - MINIMUM[i]).powi(2))
        .sum()
}

/// Runs the closed loop at `rate_hz` for `duration_s` from an offset start; returns
/// `(t, theta_hat, theta)` at every tick.
fn closed_loop(rate_hz: f64, duration_s: f64) -> Vec<(f64, Vec<f64>, Vec<f64>)> {
    let start: Vec<f64> = (0..6)
        .map(|i| MINIMUM[i] + [2.0e-3, 1.5e-3, -2.0e-3, 0.1, -0.08, 0.09][i])
        .collect();
    let mut esc = Esc::new(EscParams::dissertation(), &start).unwrap();
    let n = (duration_s * rate_hz).round() as usize;
    let mut out = Vec::with_capacity(n + 1);
    for k in 0..=n {
        let t = k as f64 / rate_hz;
        let theta = esc.modulated(t).unwrap();
        esc.update(t, quadratic(&theta)).unwrap();
        out.push((t, esc.estimate().to_vec(), theta));
    }
    out
}

#[test]
fn finds_the_minimum_of_a_6d_quadratic_and_ripples_by_the_modulation_amplitude() {
    let run = closed_loop(100.0, 500.0);
    // Steady state: the last 100 s.
    let tail: Vec<_> = run.iter().filter(|(t, _, _)| *t >= 400.0).collect();
    for i in 0..6 {
        let b = DISSERTATION_AMPLITUDE[i];
        let w = std::f64::consts::TAU * DISSERTATION_FREQUENCY_HZ[i];
        // The estimate sits at the minimum to within a tenth of the modulation amplitude.
        let mean_hat: f64 = tail.iter().map(|(_, h, _)| h[i]).sum::<f64>() / tail.len() as f64;
        assert!(
            (mean_hat - MINIMUM[i]).abs() < 0.1 * b,
            "channel {i}: mean estimate {mean_hat} vs minimum {} (b = {b})",
            MINIMUM[i]
        );
        // The applied parameter oscillates about the minimum by b sin(w t): its
        // least-squares sine component is b, the cosine one 0 (both to 2 % of b). (The
        // other channels' 2 w_j terms, demodulated at w_i, leave a slower ripple in
        // theta_hat besides; it is orthogonal to sin and cos of w_i over the window.)
        let (mut ss, mut sc, mut cc, mut ys, mut yc) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (t, _, th) in &tail {
            let (s, c) = (w * t).sin_cos();
            let y = th[i] - MINIMUM[i];
            ss += s * s;
            sc += s * c;
            cc += c * c;
            ys += y * s;
            yc += y * c;
        }
        let det = ss * cc - sc * sc;
        let a_sin = (ys * cc - yc * sc) / det;
        let a_cos = (yc * ss - ys * sc) / det;
        assert!(
            (a_sin - b).abs() < 0.02 * b && a_cos.abs() < 0.02 * b,
            "channel {i}: ripple sin {a_sin} cos {a_cos}, modulation amplitude {b}"
        );
    }
}

#[test]
fn closed_loop_at_10_hz_follows_the_100_hz_trajectory() {
    let fast = closed_loop(100.0, 200.0);
    let slow = closed_loop(10.0, 200.0);
    // The first-order hold of a sinusoid sampled at 10 Hz is off by at most
    // h^2 w^2 / 8 = 4.9 % of its amplitude at the fastest channel (1.05 Hz); the
    // gradient estimate, hence the trajectory's deviation from the 100 Hz one, by as much
    // of the distance travelled.
    let offsets = [2.0e-3, 1.5e-3, 2.0e-3, 0.1, 0.08, 0.09];
    for (k, (t, h_slow, _)) in slow.iter().enumerate() {
        let (t_fast, h_fast, _) = &fast[10 * k];
        assert!((t - t_fast).abs() < 1e-9);
        for i in 0..6 {
            let d = (h_slow[i] - h_fast[i]).abs();
            assert!(
                d < 0.05 * offsets[i],
                "t = {t} s, channel {i}: 10 Hz {} vs 100 Hz {} (offset {})",
                h_slow[i],
                h_fast[i],
                offsets[i]
            );
        }
    }
}

/// A piecewise-linear objective with knots every 0.1 s (seeded values).
fn knots(seed: u64, n: usize) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..=n).map(|_| rng.random_range(-1.0..1.0)).collect()
}

fn piecewise_linear(knots: &[f64], t: f64) -> f64 {
    let x = t / 0.1;
    let i = (x.floor() as usize).min(knots.len() - 2);
    let f = x - i as f64;
    knots[i] * (1.0 - f) + knots[i + 1] * f
}

#[test]
fn discretization_is_exact_the_same_signal_at_10_hz_100_hz_and_jittered_ticks() {
    let n = 300; // 30 s
    let k = knots(7, n);
    let params = EscParams::dissertation();
    let theta0 = [0.0; 6];
    let mut at10 = Esc::new(params.clone(), &theta0).unwrap();
    let mut at100 = Esc::new(params.clone(), &theta0).unwrap();
    let mut jitter = Esc::new(params, &theta0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for j in 0..=n {
        let t = j as f64 * 0.1;
        // The jittered controller sees 1-4 irregular samples inside each 0.1 s segment.
        if j > 0 {
            let m = rng.random_range(1..=4);
            let mut cuts: Vec<f64> = (0..m).map(|_| rng.random_range(0.0..0.1)).collect();
            cuts.sort_by(f64::total_cmp);
            for c in cuts {
                let tc = t - 0.1 + c;
                jitter.update(tc, piecewise_linear(&k, tc)).unwrap();
            }
            for q in 1..10 {
                let tq = t - 0.1 + 0.01 * q as f64;
                at100.update(tq, piecewise_linear(&k, tq)).unwrap();
            }
        }
        let l = piecewise_linear(&k, t);
        at10.update(t, l).unwrap();
        at100.update(t, l).unwrap();
        jitter.update(t, l).unwrap();
        let scale = at10
            .estimate()
            .iter()
            .fold(1e-6, |m: f64, v| m.max(v.abs()));
        for i in 0..6 {
            let (a, b, c) = (
                at10.estimate()[i],
                at100.estimate()[i],
                jitter.estimate()[i],
            );
            assert!(
                (a - b).abs() <= 1e-9 * scale && (a - c).abs() <= 1e-9 * scale,
                "t = {t}, channel {i}: 10 Hz {a}, 100 Hz {b}, jittered {c}"
            );
        }
    }
    assert!(
        at10.estimate().iter().any(|v| v.abs() > 1e-6),
        "the signal moved nothing"
    );
}

#[test]
fn a_constant_objective_moves_nothing_and_a_ramp_moves_down_its_slope() {
    let mut esc = Esc::new(EscParams::dissertation(), &[0.0; 6]).unwrap();
    for k in 0..1000 {
        esc.update(k as f64 * 0.077, 5.0).unwrap();
    }
    assert!(
        esc.estimate().iter().all(|v| v.abs() < 1e-15),
        "{:?}",
        esc.estimate()
    );
    // L = Y (m): the Y channel descends at k b Re G(w) / 2 = 1.1 * 0.2 mm * 0.584 / 2.
    let mut esc = Esc::new(EscParams::dissertation(), &[0.0; 6]).unwrap();
    let (rate, t_end) = (100.0, 300.0);
    for k in 0..=(t_end * rate) as usize {
        let t = k as f64 / rate;
        let y = esc.modulated(t).unwrap()[1];
        esc.update(t, y).unwrap();
    }
    let w = std::f64::consts::TAU * 0.83;
    let a = std::f64::consts::TAU * 0.7;
    let re_g = w * w / (w * w + a * a);
    let expected = -1.1 * 0.2e-3 * re_g / 2.0 * t_end;
    let got = esc.estimate()[1];
    // The filters' start-up lag costs about 1/a + 1/c of travel (< 0.5 s of 300 s).
    assert!(
        (got - expected).abs() < 0.005 * expected.abs(),
        "Y after {t_end} s: {got} m, expected {expected} m"
    );
}

#[test]
fn invalid_input_is_an_error_not_a_panic() {
    let p = EscParams::dissertation();
    assert!(Esc::new(p.clone(), &[0.0; 5]).is_err());
    assert!(Esc::new(p.clone(), &[f64::NAN; 6]).is_err());
    let mut bad = p.clone();
    bad.channels[2].frequency_hz = 0.0;
    assert!(Esc::new(bad, &[0.0; 6]).is_err());
    let mut esc = Esc::new(p, &[0.0; 6]).unwrap();
    esc.update(1.0, 0.0).unwrap();
    assert!(esc.update(0.5, 0.0).is_err());
    assert!(esc.update(2.0, f64::INFINITY).is_err());
    assert!(esc.modulated_into(1.0, &mut [0.0; 3]).is_err());
}
