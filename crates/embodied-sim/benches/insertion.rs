//! Criterion benchmark of chapter 4's insertion world: what one tick costs.
//!
//! The contact set stands in for a lock's (a pin-tumbler key touches its keyway's walls
//! and pins at several points): a square peg 5 mm deep in its 0.1 mm-clearance hole,
//! pushed into one corner and twisted, so that it touches two or more walls.
//!
//! - `contacts`: parry's manifolds between the peg and the hole plate (one query);
//! - `tick`: one quasi-static tick (contacts + convex solves until settled) at that pose,
//!   the grasp spring pulling it further into the corner;
//! - `world_step`: one 13 Hz control tick of the whole world under an extremum-seeking
//!   wiggle (arm, substeps, grasp slip), the unit the chapter-4 campaign pays per strain
//!   sample;
//! - `tactile/render_320x240`: one GelSight-Mini-like frame under shear, twist and grip.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use embodied_core::image::GrayImage;
use embodied_sim::worlds::insertion::assemblies::{AssemblyParams, PegShape, assembly};
use embodied_sim::worlds::insertion::world::pose_from_mm_deg;
use embodied_sim::worlds::insertion::{
    ContactFinder, GelParams, GelSensor, InsertionWorld, PadLoad, QuasiStaticSolver, SolverParams,
    WorldParams,
};
use nalgebra::Isometry3;

/// The world with the peg inserted 5 mm and pressed into a corner (tilted 1 degree).
fn pressed_world() -> InsertionWorld {
    let a = assembly(PegShape::Square, &AssemblyParams::default()).unwrap();
    let above = pose_from_mm_deg(&[0.0, 0.5, 0.0, 0.0, 0.0, 0.0]).unwrap();
    let mut world = InsertionWorld::new(a.peg, a.hole, WorldParams::default(), above).unwrap();
    let down = pose_from_mm_deg(&[0.0, -5.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
    for _ in 0..6 {
        world.step(&down).unwrap();
    }
    let press = pose_from_mm_deg(&PRESS).unwrap();
    for _ in 0..8 {
        world.step(&press).unwrap();
    }
    world
}

/// The pressing command `[x, y, z, a, b, c]` (mm, degrees).
const PRESS: [f64; 6] = [0.4, -5.5, 0.3, 0.0, 1.0, 0.5];

fn bench_insertion(c: &mut Criterion) {
    let world = pressed_world();
    let a = assembly(PegShape::Square, &AssemblyParams::default()).unwrap();
    let pose = world.truth().world_from_object;
    let fixture = Isometry3::identity();
    let mut group = c.benchmark_group("insertion");

    let mut finder = ContactFinder::new(SolverParams::default().prediction_mm).unwrap();
    let mut contacts = Vec::new();
    group.bench_function("contacts/square_peg_pressed", |b| {
        b.iter(|| {
            finder
                .find(&a.peg, &pose, &a.hole, &fixture, &mut contacts)
                .unwrap();
            black_box(contacts.len())
        })
    });
    eprintln!("square_peg_pressed: {} contacts", contacts.len());

    let mut solver = QuasiStaticSolver::new(SolverParams::default()).unwrap();
    let grasp = world.grasp().clone();
    let (_, info) = solver
        .tick(&a.peg, &pose, &a.hole, &fixture, &grasp)
        .unwrap();
    eprintln!("tick at the pressed pose: {info:?}");
    group.bench_function("tick/square_peg_pressed", |b| {
        b.iter(|| {
            black_box(
                solver
                    .tick(&a.peg, &pose, &a.hole, &fixture, &grasp)
                    .unwrap(),
            )
        })
    });

    let mut world = pressed_world();
    let mut k = 0_u64;
    let start = world.truth().substeps;
    group.bench_function("world_step/square_peg_wiggle", |b| {
        b.iter(|| {
            // The chapter's ESC amplitudes and frequencies on x, z and the three angles.
            let t = k as f64 / 13.0;
            k += 1;
            let w = |f: f64| (std::f64::consts::TAU * f * t).sin();
            let command = pose_from_mm_deg(&[
                PRESS[0] - 0.2 + 0.2 * w(0.9),
                PRESS[1],
                PRESS[2] - 0.2 + 0.5 * w(0.7),
                0.675 * w(1.05),
                PRESS[4] + 0.675 * w(1.0),
                PRESS[5] + 0.675 * w(0.95),
            ])
            .unwrap();
            black_box(world.step(&command).unwrap())
        })
    });
    let truth = world.truth();
    eprintln!(
        "wiggle: {k} control ticks, {:.2} substeps each, {} flagged, max penetration {:.2e} mm",
        (truth.substeps - start) as f64 / k.max(1) as f64,
        truth.flagged_substeps,
        truth.max_penetration_mm
    );

    let mut sensor = GelSensor::new(GelParams::default(), &world.grasp().params().clone()).unwrap();
    let load = PadLoad::from_grasp(world.grasp(), &world.truth().world_from_object);
    eprintln!("pad load after the wiggle: {load:?}");
    let mut image = GrayImage::new(1, 1, 0.0).unwrap();
    group.bench_function("tactile/render_320x240", |b| {
        b.iter(|| {
            sensor.render(&load, &mut image).unwrap();
            black_box(image[(160, 120)])
        })
    });
    group.finish();
}

criterion_group!(benches, bench_insertion);
criterion_main!(benches);
