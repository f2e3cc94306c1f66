//! Tests of `embodied_core::signal`: time series, integrals, J{f} (2.6), filters and the
//! exponential bank.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::PI;

use embodied_core::Error;
use embodied_core::signal::{
    ExponentialBank, HighPass, LowPass, TimeSeries, cumulative_trapezoid,
    cumulative_trapezoid_into, cumulative_trapezoid_stamped, double_integral, double_integral_into,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Asserts `|got - expected| <= rel_tol * scale` elementwise, `scale` = max |expected|
/// (at least 1e-300).
fn assert_close_rel(got: &[f64], expected: &[f64], rel_tol: f64, what: &str) {
    assert_eq!(got.len(), expected.len(), "{what}: lengths");
    let scale = expected.iter().fold(1e-300f64, |m, v| m.max(v.abs()));
    for (k, (g, e)) in got.iter().zip(expected).enumerate() {
        assert!(
            (g - e).abs() <= rel_tol * scale,
            "{what}: sample {k}: {g} vs {e} (scale {scale})"
        );
    }
}

/// Evaluates `c0 + c1 t + c2 t^2 + c3 t^3` and its exact J{}:
/// J{t^k}(t) = t^(k+2) / ((k+1)(k+2)).
fn cubic_and_j(c: [f64; 4], t: f64) -> (f64, f64) {
    let f = c[0] + t * (c[1] + t * (c[2] + t * c[3]));
    let j = c[0] * t.powi(2) / 2.0
        + c[1] * t.powi(3) / 6.0
        + c[2] * t.powi(4) / 12.0
        + c[3] * t.powi(5) / 20.0;
    (f, j)
}

fn check_j_on(c: [f64; 4], n: usize, h: f64, rel_tol: f64) {
    let (f, j): (Vec<f64>, Vec<f64>) = (0..n).map(|k| cubic_and_j(c, k as f64 * h)).unzip();
    let got = double_integral(&f, h).unwrap();
    assert_close_rel(&got, &j, rel_tol, &format!("J of {c:?}, n = {n}, h = {h}"));
}

#[test]
fn double_integral_is_exact_on_monomials_up_to_cubic() {
    for n in [4, 5, 6, 7, 8, 50, 51, 1000, 1001] {
        for h in [0.001, 0.01, 0.37] {
            for k in 0..4 {
                let mut c = [0.0; 4];
                c[k] = 1.0;
                check_j_on(c, n, h, 1e-12);
            }
        }
    }
}

#[test]
fn double_integral_is_exact_on_random_cubics() {
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    for _ in 0..200 {
        let c = [
            rng.random_range(-2.0..2.0),
            rng.random_range(-2.0..2.0),
            rng.random_range(-2.0..2.0),
            rng.random_range(-2.0..2.0),
        ];
        let n = rng.random_range(4..120);
        let h = rng.random_range(0.001..0.1);
        check_j_on(c, n, h, 1e-12);
    }
}

#[test]
fn double_integral_with_few_samples_is_exact_to_degree_n_minus_1() {
    assert_eq!(double_integral(&[], 0.1).unwrap(), Vec::<f64>::new());
    assert_eq!(double_integral(&[3.0], 0.1).unwrap(), vec![0.0]);
    // Two samples: exact on lines.
    check_j_on([0.7, -1.3, 0.0, 0.0], 2, 0.25, 1e-14);
    // Three samples: exact on quadratics.
    check_j_on([0.7, -1.3, 2.1, 0.0], 3, 0.25, 1e-14);
    // Four samples (one first and one last interval, no interior): exact on cubics.
    check_j_on([0.7, -1.3, 2.1, -0.4], 4, 0.25, 1e-14);
}

#[test]
fn double_integral_converges_at_fourth_order_on_a_quartic() {
    // Not exact beyond cubics, but the error falls as h^4.
    let err = |n: usize| {
        let h = 1.0 / (n - 1) as f64;
        let f: Vec<f64> = (0..n).map(|k| (k as f64 * h).powi(4)).collect();
        let j = double_integral(&f, h).unwrap();
        (j[n - 1] - 1.0 / 30.0).abs()
    };
    let (e1, e2) = (err(21), err(41));
    assert!(e1 > 0.0);
    let ratio = e1 / e2;
    assert!((12.0..20.0).contains(&ratio), "error ratio {ratio}");
}

#[test]
fn double_integral_rejects_bad_input() {
    assert!(matches!(
        double_integral(&[1.0, 2.0], 0.0),
        Err(Error::InvalidArgument { name: "h_s", .. })
    ));
    assert!(matches!(
        double_integral(&[1.0, 2.0], f64::NAN),
        Err(Error::InvalidArgument { .. })
    ));
    assert!(matches!(
        double_integral(&[1.0, f64::INFINITY, 2.0], 0.1),
        Err(Error::NonFinite { index: 1, .. })
    ));
    let mut out = [0.0; 3];
    assert!(matches!(
        double_integral_into(&[1.0, 2.0], 0.1, &mut out),
        Err(Error::DimensionMismatch {
            expected: 2,
            got: 3,
            ..
        })
    ));
    let mut out = [9.0; 5];
    double_integral_into(&[1.0; 5], 0.5, &mut out).unwrap();
    assert_close_rel(&out, &[0.0, 0.125, 0.5, 1.125, 2.0], 1e-15, "J{1} = t^2/2");
}

#[test]
fn cumulative_trapezoid_is_exact_on_linear_functions() {
    let (a, b, dt) = (1.7, -0.3, 0.05);
    let v: Vec<f64> = (0..40).map(|k| a + b * k as f64 * dt).collect();
    let expected: Vec<f64> = (0..40)
        .map(|k| {
            let t = k as f64 * dt;
            a * t + 0.5 * b * t * t
        })
        .collect();
    assert_close_rel(
        &cumulative_trapezoid(&v, dt).unwrap(),
        &expected,
        1e-14,
        "uniform",
    );
    let mut out = vec![0.0; 40];
    cumulative_trapezoid_into(&v, dt, &mut out).unwrap();
    assert_close_rel(&out, &expected, 1e-14, "uniform into");
    assert!(matches!(
        cumulative_trapezoid(&v, -1.0),
        Err(Error::InvalidArgument { name: "dt_s", .. })
    ));
    assert!(matches!(
        cumulative_trapezoid_into(&v, dt, &mut out[..3]),
        Err(Error::DimensionMismatch { .. })
    ));

    // Non-uniform stamps, as a free function and on a TimeSeries.
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut t = vec![0.3];
    for _ in 1..60 {
        t.push(t[t.len() - 1] + rng.random_range(0.001..0.2));
    }
    let v: Vec<f64> = t.iter().map(|&t| a + b * t).collect();
    let prim = |t: f64| a * t + 0.5 * b * t * t;
    let expected: Vec<f64> = t.iter().map(|&ti| prim(ti) - prim(t[0])).collect();
    assert_close_rel(
        &cumulative_trapezoid_stamped(&t, &v).unwrap(),
        &expected,
        1e-13,
        "stamped",
    );
    let series = TimeSeries::new(t.clone(), v).unwrap();
    let integral = series.cumulative_trapezoid();
    assert_eq!(integral.t_s(), &t[..]);
    assert_close_rel(integral.values(), &expected, 1e-13, "series");
    assert!(matches!(
        cumulative_trapezoid_stamped(&[0.0, 0.0], &[1.0, 1.0]),
        Err(Error::NonMonotonicStamps { index: 1, .. })
    ));
}

#[test]
fn time_series_validates_its_input() {
    assert!(matches!(
        TimeSeries::new(vec![0.0, 1.0], vec![1.0]),
        Err(Error::DimensionMismatch {
            expected: 2,
            got: 1,
            ..
        })
    ));
    assert!(matches!(
        TimeSeries::<f64>::new(vec![], vec![]),
        Err(Error::TooFewSamples { .. })
    ));
    assert!(matches!(
        TimeSeries::new(vec![0.0, 1.0, 0.5], vec![0.0; 3]),
        Err(Error::NonMonotonicStamps { index: 2, t_s }) if t_s == 0.5
    ));
    assert!(matches!(
        TimeSeries::new(vec![0.0, 1.0, 1.0], vec![0.0; 3]),
        Err(Error::NonMonotonicStamps { index: 2, .. })
    ));
    assert!(matches!(
        TimeSeries::new(vec![0.0, f64::NAN], vec![0.0; 2]),
        Err(Error::NonFinite {
            what: "t_s",
            index: 1
        })
    ));
    assert!(matches!(
        TimeSeries::new(vec![0.0, 1.0], vec![[0.0, f64::NAN]; 2]),
        Err(Error::NonFinite {
            what: "values",
            index: 0
        })
    ));
}

fn random_stamps(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    let mut t = vec![rng.random_range(-1.0..1.0)];
    for _ in 1..n {
        t.push(t[t.len() - 1] + rng.random_range(0.001..0.1));
    }
    t
}

#[test]
fn interpolation_of_a_linear_function_is_exact_and_range_checked() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let t = random_stamps(&mut rng, 100);
    let f = |t: f64| 2.5 * t - 0.75;
    let series = TimeSeries::new(t.clone(), t.iter().map(|&t| f(t)).collect()).unwrap();
    let (a, b) = (series.first_t_s(), series.last_t_s());
    let times: Vec<f64> = (0..500).map(|_| rng.random_range(a..=b)).collect();
    let mut out = vec![0.0; times.len()];
    series.interpolate_into(&times, &mut out).unwrap();
    for (&ti, &v) in times.iter().zip(&out) {
        assert!((v - f(ti)).abs() < 1e-12, "at {ti}");
        assert_eq!(series.interpolate(ti).unwrap(), v);
    }
    assert!((series.interpolate(a).unwrap() - f(a)).abs() < 1e-12);
    assert!((series.interpolate(b).unwrap() - f(b)).abs() < 1e-12);
    for bad in [a - 1e-9, b + 1e-9, f64::NAN] {
        assert!(matches!(
            series.interpolate(bad),
            Err(Error::InvalidArgument { name: "t_s", .. })
        ));
    }
    assert!(matches!(
        series.interpolate_into(&times, &mut out[..2]),
        Err(Error::DimensionMismatch { .. })
    ));
    // A single-sample series is defined at its one stamp only.
    let one = TimeSeries::new(vec![2.0], vec![7.0]).unwrap();
    assert_eq!(one.interpolate(2.0).unwrap(), 7.0);
    assert!(one.interpolate(2.1).is_err());
}

#[test]
fn resampling_a_linear_function_is_exact() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let t = random_stamps(&mut rng, 200);
    let f = |t: f64| [1.0 - 0.5 * t, 3.0 * t];
    let series = TimeSeries::new(t.clone(), t.iter().map(|&t| f(t)).collect()).unwrap();
    let (a, b) = (series.first_t_s(), series.last_t_s());
    let (t0, t1) = (a + 0.01, a + 1.0);
    let uniform = series.resample_uniform(100.0, t0, t1).unwrap();
    assert_eq!(uniform.len(), 100, "t1 = t0 + 99/rate is on the grid");
    for (k, (&tk, v)) in uniform.t_s().iter().zip(uniform.values()).enumerate() {
        assert!((tk - (t0 + k as f64 / 100.0)).abs() < 1e-12);
        let e = f(tk);
        assert!((v[0] - e[0]).abs() < 1e-12 && (v[1] - e[1]).abs() < 1e-12);
    }
    // Whole span, and a span of zero length.
    let all = series.resample_uniform(37.0, a, b).unwrap();
    assert!(*all.t_s().last().unwrap() <= b);
    assert_eq!(series.resample_uniform(10.0, t0, t0).unwrap().len(), 1);
    for (rate, s, e) in [
        (0.0, t0, t1),
        (f64::INFINITY, t0, t1),
        (10.0, a - 0.1, t1),
        (10.0, t0, b + 0.1),
        (10.0, t1, t0),
    ] {
        assert!(matches!(
            series.resample_uniform(rate, s, e),
            Err(Error::InvalidArgument { .. })
        ));
    }
}

#[test]
fn nalgebra_vector_series_interpolates() {
    use nalgebra::Vector3;
    let series = TimeSeries::new(
        vec![0.0, 1.0, 3.0],
        vec![
            Vector3::new(0.0, 1.0, 2.0),
            Vector3::new(1.0, 1.0, 0.0),
            Vector3::new(3.0, 0.0, 0.0),
        ],
    )
    .unwrap();
    let v = series.interpolate(2.0).unwrap();
    assert!((v - Vector3::new(2.0, 0.5, 0.0)).norm() < 1e-15);
}

#[test]
fn low_pass_and_high_pass_step_responses_are_exact() {
    let (fc, dt) = (3.0, 0.002);
    let wc = 2.0 * PI * fc;
    let u = vec![1.0; 500];
    let mut lp = LowPass::new(fc, dt).unwrap();
    let y = lp.filter(&u);
    let mut hp = HighPass::new(fc, dt).unwrap();
    let mut yh = vec![0.0; u.len()];
    hp.filter_into(&u, &mut yh).unwrap();
    for k in 0..u.len() {
        let t = k as f64 * dt;
        assert!((y[k] - (1.0 - (-wc * t).exp())).abs() < 1e-13, "lp at {k}");
        assert!((yh[k] - (-wc * t).exp()).abs() < 1e-13, "hp at {k}");
    }
    assert!((lp.pole() - (-wc * dt).exp()).abs() < 1e-16);
    // reset returns to rest; reset_to starts without a transient.
    lp.reset();
    assert_eq!(lp.step(1.0), 0.0);
    lp.reset_to(1.0);
    assert_eq!(lp.filter(&[1.0; 10]), vec![1.0; 10]);
    hp.reset_to(1.0);
    assert!(hp.filter(&[1.0; 10]).iter().all(|&v| v.abs() < 1e-15));
    hp.reset();
    assert_eq!(hp.step(1.0), 1.0);
}

/// Amplitude of the component at `w` (rad/s) of `y` over the samples `from..` by
/// projection onto sin and cos over whole periods.
fn amplitude(y: &[f64], dt: f64, w: f64, from: usize, periods_len: usize) -> f64 {
    let (mut s, mut c) = (0.0, 0.0);
    for (k, &yk) in y.iter().enumerate().skip(from).take(periods_len) {
        let t = k as f64 * dt;
        s += yk * (w * t).sin();
        c += yk * (w * t).cos();
    }
    2.0 * (s * s + c * c).sqrt() / periods_len as f64
}

#[test]
fn sinusoid_steady_state_magnitude_matches_the_analytic_response() {
    let dt = 1e-4;
    let fc = 2.0;
    for f in [0.5, 2.0, 8.0] {
        let (w, wc) = (2.0 * PI * f, 2.0 * PI * fc);
        // Settle for 2 s (25 time constants), then measure over 4 whole periods.
        let settle = (2.0 / dt) as usize;
        let window = (4.0 / f / dt).round() as usize;
        let u: Vec<f64> = (0..settle + window)
            .map(|k| (w * k as f64 * dt).sin())
            .collect();
        let y = LowPass::new(fc, dt).unwrap().filter(&u);
        let yh = HighPass::new(fc, dt).unwrap().filter(&u);
        let r = w / wc;
        let lp_mag = 1.0 / (1.0 + r * r).sqrt();
        let hp_mag = r / (1.0 + r * r).sqrt();
        let a_lp = amplitude(&y, dt, w, settle, window);
        let a_hp = amplitude(&yh, dt, w, settle, window);
        assert!(
            (a_lp - lp_mag).abs() < 2e-3,
            "lp at {f} Hz: {a_lp} vs {lp_mag}"
        );
        assert!(
            (a_hp - hp_mag).abs() < 2e-3,
            "hp at {f} Hz: {a_hp} vs {hp_mag}"
        );
    }
}

#[test]
fn filters_reject_bad_parameters() {
    for (fc, dt) in [
        (0.0, 0.01),
        (-1.0, 0.01),
        (f64::NAN, 0.01),
        (f64::INFINITY, 0.01),
        (1.0, 0.0),
        (1.0, -0.01),
        (1.0, f64::NAN),
    ] {
        assert!(matches!(
            LowPass::new(fc, dt),
            Err(Error::InvalidArgument { .. })
        ));
        assert!(matches!(
            HighPass::new(fc, dt),
            Err(Error::InvalidArgument { .. })
        ));
    }
    assert!(matches!(
        LowPass::new(0.0, 0.1),
        Err(Error::InvalidArgument {
            name: "cutoff_hz",
            ..
        })
    ));
    let mut lp = LowPass::new(1.0, 0.01).unwrap();
    let mut out = [0.0; 2];
    assert!(matches!(
        lp.filter_into(&[1.0; 3], &mut out),
        Err(Error::DimensionMismatch { .. })
    ));
    assert_eq!(lp.state(), 0.0, "state untouched on error");
}

const TAUS: [f64; 4] = [0.008, 0.05, 0.2, 0.5];

#[test]
fn exponential_bank_step_and_ramp_responses_are_exact() {
    let dt = 0.001;
    let n = 3000;
    let bank = ExponentialBank::new(&TAUS, dt).unwrap();
    let m = bank.len();
    let step = bank.filter(&vec![1.0; n]).unwrap();
    let ramp_in: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
    let ramp = bank.filter(&ramp_in).unwrap();
    for k in 0..n {
        let t = k as f64 * dt;
        for (i, &tau) in TAUS.iter().enumerate() {
            let e = (-t / tau).exp();
            assert!(
                (step[k * m + i] - (1.0 - e)).abs() < 1e-12,
                "step k={k} tau={tau}"
            );
            let r = t - tau * (1.0 - e);
            assert!((ramp[k * m + i] - r).abs() < 1e-12, "ramp k={k} tau={tau}");
        }
    }
}

#[test]
fn exponential_bank_matches_brute_force_convolution_of_the_linear_interpolant() {
    let dt = 0.01;
    let n = 60;
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let u: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let bank = ExponentialBank::new(&TAUS, dt).unwrap();
    let mut y = vec![0.0; n * TAUS.len()];
    bank.filter_into(&u, &mut y).unwrap();
    // Composite Simpson on a fine grid of the first-order-hold input.
    let sub = 200;
    let hf = dt / sub as f64;
    let u_at = |s: f64| {
        let i = ((s / dt).floor() as usize).min(n - 2);
        let frac = s / dt - i as f64;
        u[i] + frac * (u[i + 1] - u[i])
    };
    for k in [1, 2, 7, 30, n - 1] {
        let tk = k as f64 * dt;
        for (i, &tau) in TAUS.iter().enumerate() {
            let g = |s: f64| (-(tk - s) / tau).exp() / tau * u_at(s);
            let m = k * sub;
            let mut acc = g(0.0) + g(tk);
            for j in 1..m {
                acc += if j % 2 == 1 { 4.0 } else { 2.0 } * g(j as f64 * hf);
            }
            let brute = acc * hf / 3.0;
            let got = y[k * TAUS.len() + i];
            assert!(
                (got - brute).abs() < 1e-8,
                "k={k} tau={tau}: {got} vs {brute}"
            );
        }
    }
    // Row-major layout: column i equals a single-tau bank.
    let single = ExponentialBank::new(&TAUS[2..3], dt)
        .unwrap()
        .filter(&u)
        .unwrap();
    for k in 0..n {
        assert_eq!(single[k], y[k * TAUS.len() + 2]);
    }
}

#[test]
fn exponential_bank_rejects_bad_input() {
    assert!(matches!(
        ExponentialBank::new(&[], 0.001),
        Err(Error::TooFewSamples { .. })
    ));
    assert!(matches!(
        ExponentialBank::new(&[0.1, -0.2], 0.001),
        Err(Error::InvalidArgument { name: "taus_s", .. })
    ));
    assert!(matches!(
        ExponentialBank::new(&[0.1], 0.0),
        Err(Error::InvalidArgument { name: "dt_s", .. })
    ));
    let bank = ExponentialBank::new(&[0.1, 0.2], 0.001).unwrap();
    assert!(matches!(
        bank.filter(&[0.0, f64::NAN]),
        Err(Error::NonFinite {
            what: "u",
            index: 1
        })
    ));
    let mut out = [0.0; 5];
    assert!(matches!(
        bank.filter_into(&[0.0; 3], &mut out),
        Err(Error::DimensionMismatch {
            expected: 6,
            got: 5,
            ..
        })
    ));
    assert_eq!(bank.filter(&[]).unwrap(), Vec::<f64>::new());
    // Coefficients have unit DC gain.
    let [a, b0, b1] = bank.coefficients(0).unwrap();
    assert!((a + b0 + b1 - 1.0).abs() < 1e-15);
    assert!(bank.coefficients(2).is_none());
}
