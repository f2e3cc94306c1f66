//! The four locks against geometry and physics: each takes its own key to full depth
//! under a pure insertion push, refuses the other locks' keys and its own key rolled by
//! 10 degrees at the face, and its pins push with the force their spring constant gives.
//!
//! Geometry as built by default (16-gon tubes, 8-segment half-round): coarse enough for
//! seconds per test in debug builds, with every clearance still the nominal 0.1 mm.
//! The refusal tests check where the key stops, not the solver: a key pressed on the face
//! can have flagged substeps (counted in the world's truth; their statistics are the
//! campaign's), the aligned insertions must have none.

use embodied_sim::worlds::insertion::locks::pin_tumbler::{
    self, PinTumblerParams, cut_height_mm, pin_stop_height_mm,
};
use embodied_sim::worlds::insertion::locks::{LockKind, SpringPins};
use embodied_sim::worlds::insertion::world::pose_from_mm_deg;
use embodied_sim::worlds::insertion::{Fixture, InsertionWorld, Setup, WorldParams};
use nalgebra::{Point3, Vector3};

/// Pushes along `-y` only, `push_mm` past the face, from `start`, for at most `ticks`
/// ticks (stops early once the tip has not moved for three ticks); returns the depth.
fn push_in(world: &mut InsertionWorld, start: &[f64; 6], push_mm: f64, ticks: usize) -> f64 {
    let mut command = *start;
    command[1] = -push_mm;
    let command = pose_from_mm_deg(&command).unwrap();
    let mut depths: Vec<f64> = Vec::new();
    for _ in 0..ticks {
        world.step(&command).unwrap();
        depths.push(world.truth().insertion_depth_mm);
        let n = depths.len();
        if n > 4 && (depths[n - 1] - depths[n - 4]).abs() < 1e-3 {
            break;
        }
    }
    world.truth().insertion_depth_mm
}

fn world_at(setup: Setup, start: &[f64; 6]) -> InsertionWorld {
    InsertionWorld::from_setup(
        setup,
        WorldParams::default(),
        pose_from_mm_deg(start).unwrap(),
    )
    .unwrap()
}

const ABOVE: [f64; 6] = [0.0, 0.5, 0.0, 0.0, 0.0, 0.0];

#[test]
fn every_lock_takes_its_aligned_key_to_full_depth() {
    for kind in LockKind::ALL {
        let setup = Fixture::Lock(kind).build().unwrap();
        let depth = setup.depth_mm;
        let mut world = world_at(setup, &ABOVE);
        let reached = push_in(&mut world, &ABOVE, depth + 1.0, 40);
        let truth = *world.truth();
        assert!(
            world.inserted() && reached < depth + 0.005,
            "{}: the aligned key reached {reached} mm of {depth} mm",
            kind.name()
        );
        assert_eq!(truth.flagged_substeps, 0, "{}: {truth:?}", kind.name());
        assert!(
            truth.max_penetration_mm <= 0.005,
            "{}: {truth:?}",
            kind.name()
        );
    }
}

/// The face's lowest point within 5 mm of the keyhole (mm below `y = 0`): a key that
/// does not enter cannot get deeper than this.
fn face_relief_mm(kind: LockKind) -> f64 {
    match kind {
        LockKind::Dimpled => 1.2,
        _ => 0.2,
    }
}

#[test]
fn every_lock_refuses_the_other_locks_keys() {
    for lock in LockKind::ALL {
        for key in LockKind::ALL.into_iter().filter(|k| *k != lock) {
            let own = Fixture::Lock(lock).build().unwrap();
            let other = Fixture::Lock(key).build().unwrap();
            let setup = Setup {
                object: other.object,
                pad_center_in_object_mm: other.pad_center_in_object_mm,
                pins: SpringPins::none(),
                ..own
            };
            let mut world = world_at(setup, &ABOVE);
            let reached = push_in(&mut world, &ABOVE, 2.5, 12);
            let push = world.truth().contact_force_n.y;
            assert!(
                reached < face_relief_mm(lock) + 0.05 && push > 2.0,
                "the {} lock let the {} key in to {reached} mm (face reaction {push} N)",
                lock.name(),
                key.name()
            );
        }
    }
}

#[test]
fn a_key_rolled_10_degrees_is_stopped_by_the_face() {
    let rolled = [0.0, 0.5, 0.0, 0.0, 10.0, 0.0];
    for kind in LockKind::ALL {
        let mut world = world_at(Fixture::Lock(kind).build().unwrap(), &rolled);
        let reached = push_in(&mut world, &rolled, 2.5, 12);
        assert!(
            reached < face_relief_mm(kind) + 0.05,
            "{}: a key rolled by 10 degrees got in to {reached} mm",
            kind.name()
        );
    }
}

#[test]
fn pin_tumbler_pins_push_on_the_blade_as_their_spring_constant_says() {
    let params = PinTumblerParams::default();
    let setup = pin_tumbler::build(&params).unwrap();
    let depth = setup.depth_mm;
    let mut world = world_at(setup, &ABOVE);
    push_in(&mut world, &ABOVE, depth + 1.0, 40);
    assert!(world.inserted(), "{:?}", world.truth());
    let key = world.truth().world_from_object;
    // Where each cut's root is, from the bitting and the key's true pose, and so how far
    // each pin is lifted above its stop.
    let spring = params.spring;
    let mut want_z = 0.0;
    for k in 0..params.cuts_mm.len() {
        let y = params.first_pin_mm + params.pin_spacing_mm * k as f64;
        let root = key * Point3::new(0.0, y, cut_height_mm(&params, k).unwrap());
        let lift = root.z - pin_stop_height_mm();
        let contact = world.pins().contact(k, &key).unwrap();
        assert!(
            (contact.compression_mm - lift).abs() < 0.02,
            "pin {k} is lifted {} mm, its cut's root is {lift} mm above the stop",
            contact.compression_mm
        );
        want_z -= spring.preload_n + spring.stiffness_n_per_mm * lift;
    }
    // Quasi-static balance: what the pins push with is what the keyway, the grasp and
    // gravity hold against.
    let truth = world.truth();
    let grasp = world.grasp().spring_force_world(&key);
    let weight = Vector3::new(0.0, 0.0, -world.grasp().params().object_mass_kg * 9.81);
    let pins_z = -(truth.contact_force_n.z + grasp.z + weight.z);
    assert!(
        (pins_z - want_z).abs() < 0.01 * want_z.abs(),
        "the pins push the blade with {pins_z} N along z; their springs say {want_z} N"
    );
}
