//! The tactile gel image against its elastic model, measured the way chapter 4's
//! controller measures it: homography Lucas–Kanade (lk-tracker) between rendered frames.
//!
//! - a known shear moves the markers in the contact patch by that shear (no-slip contact);
//! - a twist turns them by its angle;
//! - the rigid-punch solution's shear stiffness is Mindlin's (16 G r / 3 for nu = 1/2);
//! - nothing on the pad: the reference pattern up to the noise;
//! - the frame rate and the latency delay a step by the right number of frames;
//! - the pad load read from the grasp is the object's deviation in the grasp;
//! - a key pushed on a face shears the rendered gel by contact force over shear stiffness.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::image::GrayImage;
use embodied_sim::worlds::insertion::tactile::punch_shear_stiffness_n_per_mm;
use embodied_sim::worlds::insertion::{GelParams, GelSensor, Grasp, GraspParams, PadLoad};
use lk_tracker::{Homography, HomographyGeometry, Rect, Solver, SolverParams, Warp};
use nalgebra::{Isometry3, Translation3};

/// The grasp's pad squeezed by the grip, nothing else.
fn gripped() -> PadLoad {
    PadLoad {
        normal_force_n: GraspParams::default().grip_force_n,
        ..PadLoad::NONE
    }
}

fn sensor() -> GelSensor {
    GelSensor::new(GelParams::default(), &GraspParams::default()).unwrap()
}

fn frame(sensor: &mut GelSensor, load: &PadLoad) -> GrayImage {
    let mut out = GrayImage::new(1, 1, 0.0).unwrap();
    sensor.render(load, &mut out).unwrap();
    out
}

/// The warped corners of `rect` registering `template` to `image` (homography LK).
fn register(template: &GrayImage, image: &GrayImage, rect: Rect) -> [[f64; 2]; 4] {
    let geometry = HomographyGeometry::from_rect(&rect).unwrap();
    let mut solver =
        Solver::<Homography>::new(template, rect, geometry.clone(), SolverParams::default())
            .unwrap();
    let (warp, info) = solver
        .solve(image, &Homography::identity(&geometry))
        .unwrap();
    assert!(info.status.is_usable(), "{info:?}");
    warp.warped_corners()
}

/// The middle of the contact patch (10 x 8 mm = 172 x 138 px at the Mini's scale).
const INNER: Rect = Rect {
    x: 100,
    y: 75,
    width: 120,
    height: 90,
};

#[test]
fn a_shear_moves_the_patch_markers_by_the_shear() {
    let mut s = sensor();
    let mm_per_px = s.params().mm_per_px;
    let before = frame(&mut s, &gripped());
    for shear in [[0.1, -0.05], [-0.06, 0.08]] {
        let after = frame(
            &mut s,
            &PadLoad {
                shear_mm: shear,
                ..gripped()
            },
        );
        let corners = register(&before, &after, INNER);
        for (c, r) in corners.iter().zip(INNER.corners()) {
            for k in 0..2 {
                let want = shear[k] / mm_per_px;
                let got = c[k] - r[k];
                assert!(
                    (got - want).abs() < 0.05 * want.abs() + 0.05,
                    "shear {shear:?} mm: corner moved {got} px along {k}, the no-slip patch says {want}"
                );
            }
        }
    }
}

#[test]
fn a_twist_turns_the_patch_markers_by_its_angle() {
    let mut s = sensor();
    let before = frame(&mut s, &gripped());
    let twist = 0.02;
    let after = frame(
        &mut s,
        &PadLoad {
            twist_rad: twist,
            ..gripped()
        },
    );
    let c = register(&before, &after, INNER);
    let r = INNER.corners();
    // The angle of the diagonals before and after, and the centre's motion.
    let angle = |a: [f64; 2], b: [f64; 2]| (b[1] - a[1]).atan2(b[0] - a[0]);
    for (i, j) in [(0, 2), (1, 3)] {
        let turned = angle(c[i], c[j]) - angle(r[i], r[j]);
        assert!(
            (turned - twist).abs() < 0.05 * twist,
            "diagonal {i}-{j} turned {turned} rad, the twist is {twist}"
        );
    }
    let centre_moved = (0..2)
        .map(|k| (c.iter().map(|p| p[k]).sum::<f64>() - r.iter().map(|p| p[k]).sum::<f64>()) / 4.0)
        .fold(0.0_f64, |m, d| m.max(d.abs()));
    assert!(
        centre_moved < 0.05,
        "the pad centre moved {centre_moved} px under a pure twist"
    );
}

#[test]
fn outside_the_patch_the_shear_decays() {
    let mut s = sensor();
    let mm_per_px = s.params().mm_per_px;
    let before = frame(&mut s, &gripped());
    let shear = 0.1;
    let after = frame(
        &mut s,
        &PadLoad {
            shear_mm: [0.0, shear],
            ..gripped()
        },
    );
    // A strip left of the patch (the patch starts at x = 74 px): it follows, but less.
    let strip = Rect::new(8, 60, 56, 120);
    let corners = register(&before, &after, strip);
    let moved: f64 = corners
        .iter()
        .zip(strip.corners())
        .map(|(c, r)| c[1] - r[1])
        .sum::<f64>()
        / 4.0;
    let inside = shear / mm_per_px;
    assert!(
        moved > 0.1 * inside && moved < 0.8 * inside,
        "the gel beside the patch moved {moved} px, the patch {inside} px"
    );
}

#[test]
fn punch_shear_stiffness_is_mindlins() {
    // A square punch against the circle of equal area (their stiffnesses agree to ~1 %
    // for the normal punch; the same holds in shear), G = 0.15 MPa.
    let g = 0.15;
    let side = 6.0;
    let radius = side / std::f64::consts::PI.sqrt();
    let mindlin = 16.0 * g * radius / 3.0;
    let k = punch_shear_stiffness_n_per_mm([side, side], 0.4, g).unwrap();
    assert!(
        (k - mindlin).abs() < 0.04 * mindlin,
        "boundary elements give {k} N/mm, Mindlin's equal-area circle {mindlin} N/mm"
    );
    assert!(punch_shear_stiffness_n_per_mm([side, 0.0], 0.4, g).is_err());
    assert!(
        punch_shear_stiffness_n_per_mm([side, side], 0.01, g).is_err(),
        "360000 cells"
    );
    let tiny = GelParams {
        width_px: 8,
        ..GelParams::default()
    };
    assert!(GelSensor::new(tiny, &GraspParams::default()).is_err());
}

#[test]
fn nothing_on_the_pad_is_the_reference_up_to_noise() {
    let mut s = sensor();
    let sigma = s.params().noise_sigma;
    let img = frame(&mut s, &PadLoad::NONE);
    let n = img.len() as f64;
    let (mut mean, mut square) = (0.0, 0.0);
    for (a, b) in img.as_slice().iter().zip(s.reference().as_slice()) {
        let d = f64::from(a - b);
        mean += d / n;
        square += d * d / n;
    }
    let rms = square.sqrt();
    assert!(mean.abs() < 0.01 * sigma, "mean difference {mean}");
    assert!(
        (rms - sigma).abs() < 0.02 * sigma,
        "rms {rms}, noise sigma {sigma}"
    );
}

#[test]
fn the_grip_darkens_the_patch_centre_by_the_shading() {
    let params = GelParams {
        noise_sigma: 0.0,
        ..GelParams::default()
    };
    let mut s = GelSensor::new(params, &GraspParams::default()).unwrap();
    // At the centre the Hertz pressure is its peak 3N / (2 pi a b): at the grip force the
    // reference pressure, at twice the grip twice the darkening.
    let (x, y) = (160, 120);
    for (scale, darkening) in [
        (1.0, params.pressure_shading),
        (2.0, 2.0 * params.pressure_shading),
    ] {
        let load = PadLoad {
            normal_force_n: scale * GraspParams::default().grip_force_n,
            ..PadLoad::NONE
        };
        let img = frame(&mut s, &load);
        let ratio = f64::from(img[(x, y)] / s.reference()[(x, y)]);
        assert!(
            (ratio - (1.0 - darkening)).abs() < 1e-3,
            "grip x{scale}: brightness ratio {ratio}, want {}",
            1.0 - darkening
        );
    }
}

#[test]
fn latency_delays_a_step_by_the_right_number_of_frames() {
    let params = GelParams {
        frame_rate_hz: 13.0,
        latency_s: 0.1,
        ..GelParams::default()
    };
    let mut s = GelSensor::new(params, &GraspParams::default()).unwrap();
    let step_t = 0.5;
    let sheared = PadLoad {
        shear_mm: [0.1, 0.0],
        ..gripped()
    };
    let mut first = None;
    let mut out = GrayImage::new(1, 1, 0.0).unwrap();
    let mut shifted_from = None;
    // Held since before the first frame (whose state is from -latency).
    s.record(-1.0, gripped()).unwrap();
    for i in 0..120 {
        let t = i as f64 / 100.0;
        let load = if t >= step_t { sheared } else { gripped() };
        s.record(t, load).unwrap();
        while let Some(f) = s.poll(t, &mut out).unwrap() {
            let Some(reference) = &first else {
                first = Some(out.clone());
                continue;
            };
            let moved = register(reference, &out, INNER)[0][0] - INNER.corners()[0][0];
            if moved > 0.5 * 0.1 / params.mm_per_px && shifted_from.is_none() {
                shifted_from = Some(f.index);
            }
        }
    }
    // Frame k (at k / 13 s) shows the state at k / 13 - 0.1 s: the step at 0.5 s first
    // appears in frame ceil(13 (0.5 + 0.1)) = 8.
    let want = (params.frame_rate_hz * (step_t + params.latency_s)).ceil() as u64;
    assert_eq!(want, 8);
    assert_eq!(
        shifted_from,
        Some(want),
        "the step showed from frame {shifted_from:?}"
    );
    assert!(
        s.record(0.2, gripped()).is_err(),
        "a state recorded back in time"
    );
}

#[test]
fn the_pad_load_is_the_objects_deviation_in_the_grasp() {
    let mut grasp = Grasp::new(GraspParams::default()).unwrap();
    grasp.set_gripper(Isometry3::identity());
    // The object 0.2 mm along the gripper's y and -0.1 mm along z from rest: the gel in the
    // patch moves with it (image u = gripper y, v = gripper z).
    let world_from_object: Isometry3<f64> = Translation3::new(0.0, 0.2, -0.1).into();
    let load = PadLoad::from_grasp(&grasp, &world_from_object);
    assert!((load.shear_mm[0] - 0.2).abs() < 1e-9, "{load:?}");
    assert!((load.shear_mm[1] + 0.1).abs() < 1e-9, "{load:?}");
    assert!(load.twist_rad.abs() < 1e-12, "{load:?}");
    assert!((load.normal_force_n - grasp.params().grip_force_n).abs() < 1e-9);
}

#[test]
fn a_key_pushed_on_a_face_shears_the_gel_by_force_over_stiffness() {
    use embodied_sim::worlds::insertion::world::pose_from_mm_deg;
    use embodied_sim::worlds::insertion::{InsertionWorld, WorldParams};
    use parry3d::math::{Pose, Vec3};
    use parry3d::shape::{Compound, SharedShape};
    // A key-like bar (2 x 40 x 8 mm, tip at its origin) held above a flat plate (face y = 0),
    // the gripper commanded 0.2 mm into the face: the face stops the key, the grasp shears.
    let piece = |c: [f32; 3], h: [f32; 3]| {
        Compound::new(vec![(
            Pose::from_translation(Vec3::new(c[0], c[1], c[2])),
            SharedShape::cuboid(h[0], h[1], h[2]),
        )])
    };
    let bar = piece([0.0, 20.0, 0.0], [1.0, 20.0, 4.0]);
    let plate = piece([0.0, -5.0, 0.0], [30.0, 5.0, 30.0]);
    let params = WorldParams::default();
    let mut world = InsertionWorld::new(bar, plate, params, Isometry3::identity()).unwrap();
    let command = pose_from_mm_deg(&[0.0, -0.2, 0.0, 0.0, 0.0, 0.0]).unwrap();
    for _ in 0..10 {
        world.step(&command).unwrap();
    }
    let truth = *world.truth();
    // Physics: the spring carries the contact force, so the gel shears by F / k_s.
    let k_s = params.grasp.translational_stiffness_n_per_mm().y;
    let shear_mm = truth.contact_force_n.y / k_s;
    assert!(shear_mm > 0.15, "contact force {:?}", truth.contact_force_n);
    let mut s = sensor();
    let before = frame(&mut s, &gripped());
    let after = frame(
        &mut s,
        &PadLoad::from_grasp(world.grasp(), &truth.world_from_object),
    );
    let corners = register(&before, &after, INNER);
    let moved = corners
        .iter()
        .zip(INNER.corners())
        .map(|(c, r)| c[0] - r[0])
        .sum::<f64>()
        / 4.0;
    let want = shear_mm / s.params().mm_per_px;
    assert!(
        (moved - want).abs() < 0.05 * want,
        "the markers moved {moved} px, contact force over shear stiffness says {want} px"
    );
}
