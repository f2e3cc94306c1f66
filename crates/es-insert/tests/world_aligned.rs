//! The controller in the simulated insertion world, an aligned key (issue 26's diagnosis,
//! docs/results/es-insert/2026-12-22-why-keys-stay-at-the-face.md): with the lateral
//! wiggle inside the keyway's 0.1 mm clearance the key goes in and the world's ground
//! truth agrees; with the dissertation's 0.2 / 0.5 mm X / Z wiggle the same key lands on
//! the face (the world's keyways are tighter than the wiggle).
#![allow(clippy::unwrap_used)]

use embodied_core::image::GrayImage;
use embodied_sim::worlds::insertion::locks::tubular;
use embodied_sim::worlds::insertion::world::{pose_from_mm_deg, pose_to_mm_deg};
use embodied_sim::worlds::insertion::{GelParams, GelSensor, InsertionWorld, PadLoad, WorldParams};
use es_insert::procedure::{Controller, mm_deg_from_si, si_from_mm_deg};
use es_insert::{InsertParams, State};

/// Runs an aligned 3 mm tubular key from 0.5 mm above the face; returns the controller's
/// end state, the time (s), whether the world says it is in, and the deepest true tip (mm).
fn aligned_tubular(params: InsertParams) -> (State, f64, bool, f64) {
    let setup = tubular::build(&tubular::TubularParams {
        depth_mm: 3.0,
        ..Default::default()
    })
    .unwrap();
    let start = [0.0, 0.5, 0.0, 0.0, 0.0, 0.0];
    let depth_m = (start[1] + setup.depth_mm) * 1e-3;
    let wp = WorldParams::default();
    let mut gel = GelSensor::new(
        GelParams {
            seed: 1,
            ..GelParams::default()
        },
        &wp.grasp,
    )
    .unwrap();
    let mut world =
        InsertionWorld::from_setup(setup, wp, pose_from_mm_deg(&start).unwrap()).unwrap();
    let mut frame = GrayImage::new(1, 1, 0.0).unwrap();
    let mut controller: Option<Controller> = None;
    let mut deepest = f64::NEG_INFINITY;
    loop {
        let t = world.t_s();
        let load = PadLoad::from_grasp(world.grasp(), &world.truth().world_from_object);
        gel.record(t, load).unwrap();
        let new_frame = gel.poll(t, &mut frame).unwrap().is_some();
        let pose = si_from_mm_deg(&pose_to_mm_deg(world.world_from_gripper()));
        let c = controller
            .get_or_insert_with(|| Controller::new(params.clone(), pose, t, depth_m).unwrap());
        let d = c.on_tick(t, &pose, new_frame.then_some(&frame)).unwrap();
        deepest = deepest.max(world.truth().insertion_depth_mm);
        if d.state.is_final() {
            return (d.state, t, world.inserted(), deepest);
        }
        world
            .step(&pose_from_mm_deg(&mm_deg_from_si(&d.command)).unwrap())
            .unwrap();
    }
}

#[test]
fn an_aligned_key_goes_in_when_the_lateral_wiggle_fits_the_clearance() {
    let mut params = InsertParams {
        time_limit_s: 60.0,
        ..InsertParams::default()
    };
    params.esc.channels[0].amplitude = 0.05e-3;
    params.esc.channels[2].amplitude = 0.05e-3;
    let (state, t, inserted, deepest) = aligned_tubular(params);
    assert_eq!(state, State::Succeeded, "t {t} s, deepest {deepest} mm");
    assert!(
        inserted,
        "the controller claims success, the world does not"
    );
    // 3 mm at the Y channel's 0.064 mm/s, less the 0.5 mm margin and the 0.2 mm wiggle.
    assert!((25.0..55.0).contains(&t), "took {t} s");
}

#[test]
fn with_the_dissertations_wiggle_the_aligned_key_stays_at_the_face() {
    let params = InsertParams {
        time_limit_s: 30.0,
        ..InsertParams::default()
    };
    let (state, _, inserted, deepest) = aligned_tubular(params);
    // When the world's keyways get the room the dissertation's 0.5 mm Z wiggle needs, this
    // fails: then restore the aligned-key test with the dissertation's parameters.
    assert!(matches!(state, State::Aborted(_)), "{state:?}");
    assert!(!inserted && deepest < 1.0, "deepest {deepest} mm");
}
