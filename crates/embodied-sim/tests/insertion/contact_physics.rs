//! Coulomb friction, non-penetration and force balance of the quasi-static solver.

use embodied_sim::worlds::insertion::world::pose_from_mm_deg;
use embodied_sim::worlds::insertion::{
    GraspParams, InsertionWorld, QuasiStaticSolver, SolverParams, WorldParams,
};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

use crate::common::{SpringTo, boxed, flat_plate};

const MU: f64 = 0.3;

/// A 10 mm cube with its origin at the centre of its bottom face, resting on the plate,
/// pressed with `f_n` and pulled along x with `f_t` by a soft spring (1 N/mm) attached at
/// that origin (so the pull makes no tipping moment). Returns the cube's final x (mm) and
/// the spring's tangential and normal force on it.
fn push_block(f_n: f64, f_t: f64) -> (f64, f64, f64) {
    let k = 1.0;
    let cube = boxed([0.0, 5.0, 0.0], [5.0, 5.0, 5.0]);
    let plate = flat_plate();
    let mut solver = QuasiStaticSolver::new(SolverParams {
        friction: MU,
        ..SolverParams::default()
    })
    .unwrap();
    let spring = SpringTo {
        target: Isometry3::translation(f_t / k, -f_n / k, 0.0),
        k,
        k_rot: 1e5,
        force_n: Vector3::zeros(),
    };
    let mut pose = Isometry3::identity();
    for _ in 0..3 {
        let (next, info) = solver
            .tick(&cube, &pose, &plate, &Isometry3::identity(), &spring)
            .unwrap();
        assert!(!info.flagged, "{info:?}");
        pose = next;
    }
    let t = pose.translation.vector;
    (t.x, k * (f_t / k - t.x), k * (-f_n / k - t.y).abs())
}

#[test]
fn block_sticks_below_mu_fn_and_slides_above_it() {
    let f_n = 10.0;
    let (x_stick, ft_stick, fn_stick) = push_block(f_n, 0.99 * MU * f_n);
    assert!(x_stick.abs() < 1e-4, "sticking block moved {x_stick} mm");
    assert!(ft_stick / fn_stick < MU);
    let (x_slide, ft_slide, fn_slide) = push_block(f_n, 1.01 * MU * f_n);
    // Coulomb: it slides until the spring's pull has fallen to mu times the normal force.
    let want = 0.01 * MU * f_n; // (f_t - mu f_n) / k with k = 1 N/mm
    assert!(
        (x_slide - want).abs() < 0.05 * want,
        "sliding block moved {x_slide} mm, Coulomb says {want}"
    );
    assert!(
        (ft_slide / fn_slide - MU).abs() < 1e-3,
        "sliding friction ratio {}",
        ft_slide / fn_slide
    );
}

/// A cube on a plate tilted by `theta` about z, under a 1 N weight along world -y and a
/// weak regularizing spring (0.01 N/mm) at its current pose; returns the displacement
/// along the slope (mm, downhill positive) after one tick.
fn incline_slide(theta: f64, mu: f64) -> f64 {
    let cube = boxed([0.0, 5.0, 0.0], [5.0, 5.0, 5.0]);
    let plate = flat_plate();
    let world_from_plate = Isometry3::from_parts(
        Vector3::zeros().into(),
        UnitQuaternion::from_euler_angles(0.0, 0.0, theta),
    );
    let mut solver = QuasiStaticSolver::new(SolverParams {
        friction: mu,
        max_solves: 40,
        ..SolverParams::default()
    })
    .unwrap();
    let pose = world_from_plate;
    let weight = SpringTo {
        target: pose,
        k: 0.01,
        k_rot: 1e4,
        force_n: Vector3::new(0.0, -1.0, 0.0),
    };
    let (next, info) = solver
        .tick(&cube, &pose, &plate, &world_from_plate, &weight)
        .unwrap();
    assert!(!info.flagged, "{info:?}");
    // Downhill along the slope: the plate's -x axis tips down for theta > 0.
    let downhill = world_from_plate.rotation * Vector3::new(-1.0, 0.0, 0.0);
    (next.translation.vector - pose.translation.vector).dot(&downhill)
}

#[test]
fn incline_holds_iff_tan_theta_at_most_mu() {
    for mu in [0.2_f64, 0.5] {
        let holds = incline_slide((0.98 * mu).atan(), mu);
        assert!(holds.abs() < 1e-3, "mu {mu}: held block moved {holds} mm");
        let slides = incline_slide((1.02 * mu).atan(), mu);
        // (m g sin - mu m g cos) / k, with m g = 1 N and k = 0.01 N/mm.
        let theta = (1.02 * mu).atan();
        let want = (theta.sin() - mu * theta.cos()) / 0.01;
        assert!(
            (slides - want).abs() < 0.05 * want,
            "mu {mu}: slid {slides} mm, Coulomb says {want}"
        );
    }
}

/// A key-like bar (2 x 40 x 8 mm) held in the gel grasp, tip on the plate.
fn key_on_plate(params: WorldParams) -> InsertionWorld {
    let bar = boxed([0.0, 20.0, 0.0], [1.0, 20.0, 4.0]);
    InsertionWorld::new(bar, flat_plate(), params, Isometry3::identity()).unwrap()
}

/// Force the arm can push with through the grasp before the key slips (N).
const ARM_PUSH_N: f64 = 30.0;

#[test]
fn key_pushed_into_face_stops_and_reaction_equals_push() {
    let params = WorldParams {
        grasp: GraspParams {
            grip_force_n: 1e3, // no slip: the whole push reaches the face
            ..GraspParams::default()
        },
        ..WorldParams::default()
    };
    let k_y = params.grasp.translational_stiffness_n_per_mm().y;
    let mut world = key_on_plate(params);
    let command = pose_from_mm_deg(&[0.0, -ARM_PUSH_N / k_y, 0.0, 0.0, 0.0, 0.0]).unwrap();
    for _ in 0..60 {
        world.step(&command).unwrap();
    }
    let truth = *world.truth();
    assert!(
        (world.world_from_gripper().translation.vector.y + ARM_PUSH_N / k_y).abs() < 1e-9,
        "the arm did not reach its command"
    );
    assert!(truth.max_penetration_mm <= 0.005, "{truth:?}");
    assert!(truth.insertion_depth_mm < 0.005, "{truth:?}");
    assert_eq!(truth.flagged_substeps, 0);
    let spring = world.grasp().spring_force_world(&truth.world_from_object);
    let weight = Vector3::new(0.0, 0.0, -params.grasp.object_mass_kg * 9.81);
    assert!(
        (spring.y + ARM_PUSH_N).abs() < 0.01 * ARM_PUSH_N,
        "the grasp pushes with {spring:?}"
    );
    let imbalance = truth.contact_force_n + spring + weight;
    assert!(
        imbalance.norm() < 1e-3 * ARM_PUSH_N,
        "contact {:?} + spring {spring:?} + weight != 0",
        truth.contact_force_n
    );
}

#[test]
fn grasp_slip_starts_at_the_pad_friction_force() {
    let params = WorldParams::default();
    let limit = params.grasp.slip_force_n();
    let mut world = key_on_plate(params);
    let mut last_force = 0.0;
    for tick in 0..500 {
        let command = pose_from_mm_deg(&[0.0, -0.02 * tick as f64, 0.0, 0.0, 0.0, 0.0]).unwrap();
        world.step(&command).unwrap();
        let truth = world.truth();
        let force = truth.contact_force_n.y;
        if truth.slip_mm.norm() > 0.0 {
            assert!(last_force < limit, "slipped only after {last_force} N");
            assert!(
                (force - limit).abs() < 0.01 * limit,
                "slip began at {force} N, pad friction gives {limit} N"
            );
            return;
        }
        assert!(force <= limit * 1.0001, "no slip at {force} N > {limit} N");
        last_force = force;
    }
    panic!("the key never slipped (last force {last_force} N, limit {limit} N)");
}

#[test]
fn ticks_at_half_the_step_agree_to_10_um() {
    // The key pressed on the face and dragged sideways (sliding friction) and tilted.
    let run = |dt_s: f64, ticks: usize| {
        let mut world = key_on_plate(WorldParams {
            dt_s,
            ..WorldParams::default()
        });
        let mut poses = Vec::new();
        for i in 0..ticks {
            let s = (i + 1) as f64 * dt_s;
            let command = pose_from_mm_deg(&[2.0 * s, -1.0, 0.5 * s, 0.0, 0.0, 3.0 * s]).unwrap();
            world.step(&command).unwrap();
            poses.push(world.truth().world_from_object);
        }
        poses
    };
    let full = run(0.1, 10);
    let half = run(0.05, 20);
    for (i, pose) in full.iter().enumerate() {
        let other = half[2 * i + 1];
        // Compare the whole key: its tip and its far end.
        for p in [
            nalgebra::Point3::new(0.0, 0.0, 0.0),
            nalgebra::Point3::new(0.0, 40.0, 0.0),
        ] {
            let d = (pose * p - other * p).norm();
            assert!(d < 0.010, "tick {i}: full and half steps differ by {d} mm");
        }
    }
}

#[test]
fn program_gap_holds_a_contact_within_the_slop_and_pushes_out_only_the_excess() {
    use embodied_sim::worlds::insertion::solver::program_gap;
    let slop = 1e-3;
    // Open contacts enter as measured: they may close to zero.
    assert_eq!(program_gap(0.2, slop), 0.2);
    assert_eq!(program_gap(0.0, slop), 0.0);
    // Within the slop: held (may not deepen), not pushed out.
    assert_eq!(program_gap(-1e-6, slop), 0.0);
    assert_eq!(program_gap(-slop, slop), 0.0);
    // Deeper: pushed out to -slop, i.e. by the excess only.
    assert!((program_gap(-3e-3, slop) - -2e-3).abs() < 1e-15);
    // Without a slop every negative gap is pushed out in full.
    assert_eq!(program_gap(-1e-6, 0.0), -1e-6);
    // The slop must lie inside the penetration tolerance.
    for bad in [-1e-3, 0.005, f64::NAN] {
        let params = SolverParams {
            penetration_slop_mm: bad,
            ..SolverParams::default()
        };
        assert!(
            QuasiStaticSolver::new(params).is_err(),
            "slop {bad} accepted"
        );
    }
}
