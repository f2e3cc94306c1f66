//! Time per tactile frame of the strain measurement (4.1): gel frames of the simulator at
//! 320 x 240 under a slowly growing shear and twist, registered to the first.
//!
//! `cargo run -p es-insert --example strain_speed --release` (or `--profile dev`, which
//! builds es-insert and its dependencies at opt-level 3).
#![allow(clippy::unwrap_used)]

use std::time::Instant;

use embodied_core::image::GrayImage;
use embodied_sim::worlds::insertion::{GelParams, GelSensor, GraspParams, PadLoad};
use es_insert::{StrainParams, StrainReading, TactileStrain};

fn main() {
    let mut gel = GelSensor::new(GelParams::default(), &GraspParams::default()).unwrap();
    let mut strain = TactileStrain::new(StrainParams::default()).unwrap();
    let mut frame = GrayImage::new(320, 240, 0.0).unwrap();
    let n = 400;
    let frames: Vec<GrayImage> = (0..n)
        .map(|k| {
            let s = k as f64 / n as f64;
            let load = PadLoad {
                shear_mm: [0.3 * s, -0.2 * s],
                twist_rad: 0.02 * s,
                normal_force_n: 15.0,
                tilt_rad: [0.0, 0.0],
            };
            gel.render(&load, &mut frame).unwrap();
            frame.clone()
        })
        .collect();
    strain.update(&frames[0]).unwrap();
    let mut times = Vec::with_capacity(n);
    let mut last = 0.0;
    let mut unregistered = 0;
    for f in &frames[1..] {
        let t = Instant::now();
        let r = strain.update(f).unwrap();
        times.push(t.elapsed().as_secs_f64());
        match r {
            StrainReading::Registered { corner_norm_px, .. } => last = corner_norm_px,
            StrainReading::Unregistered { .. } => unregistered += 1,
        }
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let p90 = times[times.len() * 9 / 10];
    println!(
        "strain per 320x240 frame: median {:.3} ms, p90 {:.3} ms over {} frames ({} unregistered); last corner norm {:.1} px",
        1e3 * median,
        1e3 * p90,
        times.len(),
        unregistered,
        last
    );
}
