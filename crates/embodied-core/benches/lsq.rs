//! Criterion benchmark of a 4000 x 3 least-squares solve (the size of a per-axis window of
//! the tau-constraint over many samples), by QR and by normal-equation Cholesky, including
//! the rank/conditioning check.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use embodied_core::lsq::{LeastSquares, LsqMethod, LsqParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn lsq_4000x3(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut ls = LeastSquares::with_capacity(3, 4000).unwrap();
    for i in 0..4000 {
        let t = i as f64 * 0.01;
        let row = [1.0, t, rng.random_range(-1.0..1.0)];
        ls.push_row(&row, 2.0 + 0.5 * t + rng.random_range(-0.1..0.1))
            .unwrap();
    }
    let mut group = c.benchmark_group("lsq_4000x3");
    for (name, method) in [
        ("qr", LsqMethod::Qr),
        ("normal_cholesky", LsqMethod::NormalCholesky),
    ] {
        let params = LsqParams {
            method,
            ..LsqParams::default()
        };
        group.bench_function(name, |b| b.iter(|| black_box(ls.solve(&params).unwrap())));
    }
    group.finish();
}

criterion_group!(benches, lsq_4000x3);
criterion_main!(benches);
