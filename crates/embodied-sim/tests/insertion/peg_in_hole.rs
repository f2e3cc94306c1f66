//! Peg-in-hole against Whitney's analysis (ASME J. Dyn. Sys. 1982) and chamfer geometry.

use embodied_sim::worlds::insertion::assemblies::{AssemblyParams, PegShape, assembly, round_peg};
use embodied_sim::worlds::insertion::world::pose_from_mm_deg;
use embodied_sim::worlds::insertion::{GraspParams, InsertionWorld, SolverParams, WorldParams};
use nalgebra::Isometry3;

/// Pushes along `-y` only (the gripper keeps its lateral position and tilt) from `start`
/// for `ticks` ticks; returns the depths reached after each tick.
fn pure_insertion(world: &mut InsertionWorld, start: &[f64; 6], ticks: usize) -> Vec<f64> {
    let mut command = *start;
    command[1] = -14.0;
    let command = pose_from_mm_deg(&command).unwrap();
    (0..ticks)
        .map(|_| {
            world.step(&command).unwrap();
            world.truth().insertion_depth_mm
        })
        .collect()
}

/// A round peg (10 mm) in a hole of clearance ratio `c = (R - r)/R`, tilted by `theta`
/// (rad) about x with its tip 0.3 mm inside the hole, pushed straight in; returns the
/// depths after each tick and the substeps whose program failed.
///
/// Whitney's analysis holds the peg's tilt: the grasp is 100 times stiffer than the
/// default gel, which would let the wedged peg un-tilt and slide in (a compliant wrist
/// is the remedy for wedging, not a case of it).
fn tilted_round_peg(theta: f64, mu: f64) -> (Vec<f64>, usize) {
    let (r, hole_r) = (5.0, 5.05);
    let a = round_peg(r, hole_r, 15.0, 64).unwrap();
    let start = [0.0, -0.3, 0.0, theta.to_degrees(), 0.0, 0.0];
    let params = WorldParams {
        solver: SolverParams {
            friction: mu,
            ..SolverParams::default()
        },
        grasp: GraspParams {
            shear_modulus_mpa: 100.0 * GraspParams::default().shear_modulus_mpa,
            ..GraspParams::default()
        },
        ..WorldParams::default()
    };
    let mut world =
        InsertionWorld::new(a.peg, a.hole, params, pose_from_mm_deg(&start).unwrap()).unwrap();
    let depths = pure_insertion(&mut world, &start, 10);
    (depths, world.truth().flagged_substeps)
}

#[test]
fn whitney_wedging_angle_separates_insertion_from_wedging() {
    let mu = 0.3;
    let c = 0.05 / 5.05;
    // Whitney: two-point contact at depth l ~ c D / theta wedges when l < mu D, i.e. for
    // tilts above theta_w = c / mu (small angles).
    let theta_w = c / mu;
    let (inside, flagged) = tilted_round_peg(0.5 * theta_w, mu);
    assert!(
        *inside.last().unwrap() > 8.0,
        "a peg inside the wedging angle stopped at {inside:?}"
    );
    assert_eq!(flagged, 0, "inside the wedging angle");
    // Wedged on solved programs, not on failed ones (a failed program holds the peg too).
    let (outside, flagged) = tilted_round_peg(2.0 * theta_w, mu);
    assert_eq!(flagged, 0, "outside the wedging angle: {outside:?}");
    let n = outside.len();
    let diameter = 10.1;
    assert!(
        outside[n - 1] < mu * diameter,
        "a peg outside the wedging angle got to {} mm ({outside:?})",
        outside[n - 1]
    );
    assert!(
        (outside[n - 1] - outside[n - 3]).abs() < 0.02,
        "the wedged peg still progresses: {outside:?}"
    );
    for theta in [0.5 * theta_w, 2.0 * theta_w] {
        let (frictionless, flagged) = tilted_round_peg(theta, 0.0);
        assert!(
            *frictionless.last().unwrap() > 8.0,
            "mu = 0, tilt {theta}: stopped at {frictionless:?}"
        );
        assert_eq!(flagged, 0, "mu = 0, tilt {theta}");
    }
}

fn offset_insertion(shape: PegShape, params: &AssemblyParams) -> f64 {
    let a = assembly(shape, params).unwrap();
    // 1 mm lateral offset (along z, the grasp's shear axis), tip 0.5 mm above the face.
    let start = [0.0, 0.5, 1.0, 0.0, 0.0, 0.0];
    let mut world = InsertionWorld::new(
        a.peg,
        a.hole,
        WorldParams::default(),
        pose_from_mm_deg(&start).unwrap(),
    )
    .unwrap();
    *pure_insertion(&mut world, &start, 7).last().unwrap()
}

#[test]
fn chamfered_peg_at_1mm_offset_slides_in_and_sharp_one_does_not() {
    for shape in [PegShape::Round, PegShape::Square] {
        let chamfered = offset_insertion(shape, &AssemblyParams::chamfered());
        assert!(chamfered > 8.0, "{shape:?} chamfered: depth {chamfered} mm");
        let sharp = offset_insertion(shape, &AssemblyParams::default());
        assert!(sharp < 0.5, "{shape:?} sharp: depth {sharp} mm");
    }
}

#[test]
fn every_assembly_takes_its_aligned_peg() {
    for shape in PegShape::ALL {
        for params in [AssemblyParams::default(), AssemblyParams::chamfered()] {
            let a = assembly(shape, &params).unwrap();
            let start = [0.0, 0.5, 0.0, 0.0, 0.0, 0.0];
            let mut world = InsertionWorld::new(
                a.peg,
                a.hole,
                WorldParams::default(),
                Isometry3::translation(0.0, 0.5, 0.0),
            )
            .unwrap();
            let depth = *pure_insertion(&mut world, &start, 7).last().unwrap();
            assert!(depth > 8.0, "{shape:?} {params:?}: depth {depth} mm");
            assert_eq!(world.truth().flagged_substeps, 0);
        }
    }
}
