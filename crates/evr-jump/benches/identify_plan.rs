//! Speed of the identification (3.23) and of identification + planning (3.24, 3.25) on
//! a 14 s measurement log recorded in the rapier world at the nominal 3 m (the issue's
//! goal: identification + planning under 30 ms on one core).
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use embodied_sim::worlds::jump::{JumpWorld, JumpWorldParams};
use evr_jump::procedure::{MeasureParams, measure};
use evr_jump::{IdentifyParams, PlanParams, identify, plan_jump};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut world = JumpWorld::new(JumpWorldParams::default()).unwrap();
    let (fy, cy) = world.fy_cy_px();
    let m = measure(&mut world, &MeasureParams::new(fy, cy)).unwrap();
    let ip = IdentifyParams::default();
    let mut g = c.benchmark_group("evr-jump");
    g.sample_size(20);
    g.bench_function("identify (50 basis, 14 s log)", |b| {
        b.iter(|| identify(black_box(&m.log), &ip).unwrap())
    });
    g.bench_function("identify + plan", |b| {
        b.iter(|| {
            let id = identify(black_box(&m.log), &ip).unwrap();
            let d_m = m.phi_peak_to_peak * id.d_embodied;
            plan_jump(&id, d_m, &PlanParams::default()).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
