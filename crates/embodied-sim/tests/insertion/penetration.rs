//! Non-penetration along whole scripted trials, checked against an independent geometric
//! query: after every tick, parry's one-shot `contact` between every pair of convex pieces
//! of key and lock (no manifold kept between calls, no coherence, no feature clipping),
//! whose deepest overlap must stay within the solver's 5 µm tolerance.

use std::f64::consts::TAU;

use embodied_sim::worlds::insertion::campaign::{
    CampaignParams, DITHER_AMPLITUDE, DITHER_HZ, run_trial, start_pose,
};
use embodied_sim::worlds::insertion::world::pose_from_mm_deg;
use embodied_sim::worlds::insertion::{Fixture, InsertionWorld, LockKind};
use nalgebra::Isometry3;
use parry3d::math::{Pose, Rot3, Vec3};
use parry3d::shape::Compound;

fn parry_pose(p: &Isometry3<f64>) -> Pose {
    let (t, q) = (p.translation.vector, p.rotation.coords);
    Pose::from_parts(
        Vec3::new(t.x as f32, t.y as f32, t.z as f32),
        Rot3::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32).normalize(),
    )
}

/// Deepest overlap (mm, 0 when none) of `object` at `world_from_object` with `fixture`
/// at the origin, piece by piece.
fn deepest_overlap_mm(
    object: &Compound,
    world_from_object: &Isometry3<f64>,
    fixture: &Compound,
) -> f64 {
    let pose = parry_pose(world_from_object);
    let mut deepest = 0.0_f64;
    for (p1, s1) in object.shapes() {
        for (p2, s2) in fixture.shapes() {
            let c = parry3d::query::contact(&(pose * *p1), s1.as_ref(), p2, s2.as_ref(), 0.0)
                .expect("convex pieces have a contact query");
            if let Some(c) = c {
                deepest = deepest.max(-f64::from(c.dist));
            }
        }
    }
    deepest
}

/// Trial `index` of the seeded campaign on `lock` (its start raised as the campaign
/// raises it), replayed for `seconds`; returns the deepest overlap over its ticks and
/// the world's flagged and failed substeps.
fn replay(lock: LockKind, seed: u64, index: usize, seconds: f64) -> (f64, usize, usize) {
    let params = CampaignParams {
        fixture: Fixture::Lock(lock),
        seed,
        duration_s: seconds,
        ..CampaignParams::default()
    };
    let start = run_trial(&params, start_pose(&params, index))
        .unwrap()
        .start_mm_deg;
    let setup = params.fixture.build().unwrap();
    let (object, fixture) = (setup.object.clone(), setup.fixture.clone());
    let mut world =
        InsertionWorld::from_setup(setup, params.world, pose_from_mm_deg(&start).unwrap()).unwrap();
    let ticks = (seconds / params.world.dt_s).round() as usize;
    let mut deepest = 0.0_f64;
    for i in 0..ticks {
        let t = (i + 1) as f64 * params.world.dt_s;
        let mut command = start;
        command[1] -= params.push_speed_mm_s * t;
        for k in 0..6 {
            command[k] += DITHER_AMPLITUDE[k] * (TAU * DITHER_HZ[k] * t).sin();
        }
        world.step(&pose_from_mm_deg(&command).unwrap()).unwrap();
        deepest = deepest.max(deepest_overlap_mm(
            &object,
            &world.truth().world_from_object,
            &fixture,
        ));
    }
    let truth = world.truth();
    (deepest, truth.flagged_substeps, truth.failed_substeps)
}

#[test]
fn dimpled_blade_turning_at_the_slot_edge_stays_out_of_the_walls() {
    // Trial 2 of the dimpled campaign (seed 25): the blade enters 3.2 mm tilted by 4-5
    // degrees and rests on the slot's sharp edge, then turns about its tip toward it.
    let (deepest, flagged, failed) = replay(LockKind::Dimpled, 25, 2, 7.0);
    assert!(
        deepest <= 0.005,
        "the blade overlaps a wall by {deepest} mm"
    );
    assert_eq!((flagged, failed), (0, 0));
}
