//! The simulated gel's strain gain: corner-displacement norm (4.1) of the homography LK
//! registration for a pure shear along each image axis and a pure twist of the contact
//! patch (issue 26's hypothesis (a): how many px a blocked key's push makes).
//!
//! `cargo run --release -p es-insert --example gel_gain`
#![allow(clippy::unwrap_used, clippy::print_stdout)]

use embodied_core::image::GrayImage;
use embodied_sim::worlds::insertion::{GelParams, GelSensor, GraspParams, PadLoad};
use es_insert::{StrainParams, StrainReading, TactileStrain};

fn corner_norm(load: PadLoad) -> f64 {
    let mut gel = GelSensor::new(GelParams::default(), &GraspParams::default()).unwrap();
    let mut strain = TactileStrain::new(StrainParams::default()).unwrap();
    let mut frame = GrayImage::new(320, 240, 0.0).unwrap();
    let rest = PadLoad {
        normal_force_n: load.normal_force_n,
        ..PadLoad::NONE
    };
    gel.render(&rest, &mut frame).unwrap();
    strain.update(&frame).unwrap();
    let mut last = f64::NAN;
    // Ramp to the load in 10 frames (the tracker is warm-started, as in a trial).
    for k in 1..=10 {
        let s = k as f64 / 10.0;
        let l = PadLoad {
            shear_mm: [load.shear_mm[0] * s, load.shear_mm[1] * s],
            twist_rad: load.twist_rad * s,
            ..load
        };
        gel.render(&l, &mut frame).unwrap();
        last = match strain.update(&frame).unwrap() {
            StrainReading::Registered { corner_norm_px, .. } => corner_norm_px,
            StrainReading::Unregistered { .. } => f64::NAN,
        };
    }
    last
}

fn main() {
    let p = GelParams::default();
    println!(
        "mm_per_px {:.4}; rigid-shift corner norm per mm = 2 / mm_per_px = {:.1} px/mm",
        p.mm_per_px,
        2.0 / p.mm_per_px
    );
    for (name, load) in [
        ("shear u (insertion axis) 0.1 mm", [0.1, 0.0, 0.0]),
        ("shear u 0.2 mm", [0.2, 0.0, 0.0]),
        ("shear v (gripper z) 0.1 mm", [0.0, 0.1, 0.0]),
        ("shear v 0.4 mm", [0.0, 0.4, 0.0]),
        ("twist 0.01 rad", [0.0, 0.0, 0.01]),
        ("twist 0.033 rad", [0.0, 0.0, 0.033]),
    ] {
        let n = corner_norm(PadLoad {
            shear_mm: [load[0], load[1]],
            twist_rad: load[2],
            normal_force_n: 15.0,
            tilt_rad: [0.0, 0.0],
        });
        println!("{name}: corner norm {n:.2} px");
    }
}
