#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The touching and clearing procedures on the simulated base (embodied-sim), against
//! the simulator's ground truth, at a reduced resolution so the test takes seconds.

use std::sync::Arc;

use embodied_sim::worlds::evr::{EvrParams, EvrRobot, Look, opening_scene, touch_scene};
use evr_core::clear::{self, ClearParams};
use evr_core::touch::{self, Contact, TouchParams};
use evr_core::{AxisMap, MotionParams};

fn small(look: Look, b: f64) -> EvrParams {
    EvrParams {
        gain_b: b,
        look,
        image_size: (768, 432),
        roi_rows: 2,
        subpixels: 4,
        ..EvrParams::default()
    }
}

fn motion(look: Look) -> MotionParams {
    let [(f, fs), (l, ls)] = look.axes();
    MotionParams {
        forward: AxisMap::new(f, fs),
        lateral: Some(AxisMap::new(l, ls)),
        ..MotionParams::default()
    }
}

#[test]
fn touching_measures_target_and_body_in_embodied_units() {
    for (look, b) in [(Look::Left, 1.0), (Look::Right, 2.0)] {
        let p = small(look, b);
        let scene = touch_scene(&p, 0.15, 1.5, 0.01, 3).unwrap();
        let truth_extent = p.camera_to_body_m(look) / b;
        let mut robot = EvrRobot::new(Arc::new(scene), p, 5).unwrap();
        let tp = TouchParams {
            motion: motion(look),
            ..TouchParams::default()
        };
        let out = touch::run(&mut robot, &tp).unwrap();
        let target = out.measurement.d_over_b;
        eprintln!(
            "{look:?} b={b}: target {target} (truth {}), extent {:?} (truth {truth_extent}), contact {:?}",
            0.15 / b,
            out.body_extent,
            out.contact
        );
        assert!((target - 0.15 / b).abs() < 0.03 * 0.15 / b);
        assert_eq!(out.contact, Some(Contact::Sensor));
        let ext = out.body_extent.unwrap();
        assert!((ext - truth_extent).abs() < 0.05 * truth_extent);
        assert!(robot.touch_events().iter().any(|e| e.solid == "target"));
    }
}

#[test]
fn clearing_passes_a_wide_opening_and_refuses_a_narrow_one() {
    let b = 1.0;
    let body = 0.254 / b; // as if measured by touches with a nodal mount
    for (opening, fits) in [(0.40, true), (0.20, false)] {
        let p = EvrParams {
            turning_radius_m: 0.0,
            ..small(Look::Forward, b)
        };
        let scene = opening_scene(&p, opening, 1.5, 0.02, 4).unwrap();
        let mut robot = EvrRobot::new(Arc::new(scene), p, 6).unwrap();
        let out = clear::run(&mut robot, &ClearParams::default(), body).unwrap();
        let est = out.measurement.d_over_b;
        eprintln!(
            "opening {opening}: est {est}, fits {}, through {}",
            out.fits, out.drove_through
        );
        assert!((est - opening / b).abs() < 0.03 * opening / b);
        assert_eq!(out.fits, fits);
        let collided = robot.touch_events().iter().any(|e| e.solid != "target");
        assert!(!collided, "collided with the opening's side");
        if fits {
            assert!(out.drove_through);
            // Ground truth: the body is past the panels' plane (1.5 m + 2 cm ahead).
            let x = robot.base().world_from_body().translation.vector.x;
            assert!(x - 0.16 > 1.52, "body front at {x}");
        }
    }
}
