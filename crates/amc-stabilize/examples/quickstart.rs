//! A first run of the stabilizer: a camera shaking by a degree at 10–12 Hz over a
//! synthetic panorama, smooth mode (5.11), each frame's estimated orientation against the
//! truth and how much of the output is covered.
//!
//! `cargo run -p amc-stabilize --example amc-stabilize-quickstart`

use amc_stabilize::synth::{RotationWorld, periodic_shake};
use amc_stabilize::{Mode, Stabilizer, StabilizerParams};
use embodied_core::camera::{Camera, Pinhole};
use embodied_core::so3;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let camera = Camera::new(640, 360, Pinhole::new(400.0, 400.0, 319.5, 179.5)?)?;
    let world = RotationWorld::new(3600, 1200, 600.0, 1)?;
    let fps = 60.0;
    // The dissertation's parameters but a 2x (not 4x) downsampling of this small input.
    let params = StabilizerParams {
        mode: Mode::Smooth,
        downsample: 2,
        ..StabilizerParams::default()
    };
    let mut stab = Stabilizer::new(camera, fps, params)?;
    let (w, h) = stab.output_size();
    println!(
        "input 640 x 360, processing {:?}, output {w} x {h}",
        stab.processing_size()
    );
    println!("frame  error (deg)  valid  view angle (deg)");
    let first = periodic_shake(0, fps, 1.0);
    for j in 0..30 {
        let shake = periodic_shake(j, fps, 1.0);
        let out = stab.push(&world.render(&camera, &shake)?)?;
        let truth = first.inverse() * shake;
        let estimate = so3::quat_to_rotation(&so3::quat_from_wxyz(out.orientation_wxyz)?);
        let view = so3::quat_to_rotation(&so3::quat_from_wxyz(out.view_wxyz)?);
        println!(
            "{j:5}  {:11.4}  {:5.3}  {:16.3}",
            estimate.angle_to(&truth).to_degrees(),
            out.valid_fraction,
            view.angle().to_degrees()
        );
    }
    Ok(())
}
