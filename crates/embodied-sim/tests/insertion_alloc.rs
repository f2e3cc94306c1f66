//! What one insertion tick and one tactile frame allocate once the solver has seen its contact set: the contact
//! query and the program rewrite allocate nothing; clarabel's solve itself is counted and
//! bounded (it is a dependency; the count is what it does per interior-point solve).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::image::GrayImage;
use embodied_sim::worlds::insertion::assemblies::{AssemblyParams, PegShape, assembly};
use embodied_sim::worlds::insertion::{
    ContactFinder, GelParams, GelSensor, Grasp, GraspParams, PadLoad, QuasiStaticSolver,
    SolverParams,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};

fn allocations_during(f: impl FnOnce()) -> u64 {
    allocation_counter::measure(f).count_total
}

/// A square peg 5 mm deep in its hole, pushed against one corner and slightly twisted:
/// contacts on two walls (a lock-like contact set).
fn pressed_peg() -> (
    parry3d::shape::Compound,
    parry3d::shape::Compound,
    Isometry3<f64>,
    Grasp,
) {
    let a = assembly(PegShape::Square, &AssemblyParams::default()).unwrap();
    let world_from_object = Isometry3::from_parts(
        Translation3::new(0.05, -5.0, 0.05),
        UnitQuaternion::from_euler_angles(0.0, 0.002, 0.0),
    );
    let mut grasp = Grasp::new(GraspParams::default()).unwrap();
    grasp.set_gripper(Isometry3::from_parts(
        Translation3::new(0.3, -5.3, 0.2),
        UnitQuaternion::from_euler_angles(0.0, 0.01, 0.0),
    ));
    (a.peg, a.hole, world_from_object, grasp)
}

#[test]
fn contact_query_allocates_nothing_in_steady_state() {
    let (peg, hole, pose, _) = pressed_peg();
    let mut finder = ContactFinder::new(0.3).unwrap();
    let mut out = Vec::new();
    finder
        .find(&peg, &pose, &hole, &Isometry3::identity(), &mut out)
        .unwrap();
    assert!(out.len() >= 4, "only {} contacts", out.len());
    let n = allocations_during(|| {
        for _ in 0..5 {
            finder
                .find(&peg, &pose, &hole, &Isometry3::identity(), &mut out)
                .unwrap();
        }
    });
    assert_eq!(n, 0, "5 contact queries allocated {n} times");
}

#[test]
fn a_tick_allocates_only_inside_clarabel_and_boundedly() {
    let (peg, hole, pose, grasp) = pressed_peg();
    let mut solver = QuasiStaticSolver::new(SolverParams::default()).unwrap();
    let fixture = Isometry3::identity();
    // Warm up: the programs for the contact counts this pose visits are built.
    let mut next = pose;
    for _ in 0..3 {
        next = solver.tick(&peg, &pose, &hole, &fixture, &grasp).unwrap().0;
    }
    let mut info = None;
    let n = allocations_during(|| {
        info = Some(solver.tick(&peg, &pose, &hole, &fixture, &grasp).unwrap());
    });
    let (again, info) = info.unwrap();
    assert!(info.contacts >= 4 && !info.flagged, "{info:?}");
    assert_eq!(again, next, "the same tick gave another answer");
    // clarabel 0.11 allocates a fixed handful of times per solve (it clears and refills
    // its timers' nested maps); nothing grows with the contact count or the iterations.
    let per_solve = n as f64 / info.solves as f64;
    eprintln!(
        "tick: {n} allocations over {} solves ({} iterations, {} contacts)",
        info.solves, info.qp_iterations, info.contacts
    );
    assert!(
        per_solve <= 8.0,
        "{n} allocations over {} solves",
        info.solves
    );
}

#[test]
fn tactile_frames_allocate_nothing_after_the_first() {
    let mut sensor = GelSensor::new(GelParams::default(), &GraspParams::default()).unwrap();
    let mut image = GrayImage::new(1, 1, 0.0).unwrap();
    let load = PadLoad {
        shear_mm: [0.05, -0.02],
        twist_rad: 0.01,
        normal_force_n: 15.0,
        tilt_rad: [0.001, 0.0],
    };
    // The first frame sizes the caller's image.
    sensor.render(&load, &mut image).unwrap();
    let n = allocations_during(|| {
        for i in 0..4 {
            let t = 0.05 * f64::from(i);
            sensor.record(t, load).unwrap();
            sensor.poll(t, &mut image).unwrap();
        }
    });
    assert_eq!(
        n, 0,
        "4 recorded states and their frames allocated {n} times"
    );
}
