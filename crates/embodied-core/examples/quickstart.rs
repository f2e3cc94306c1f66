//! A first use of embodied-core: a rotation, a camera, a signal and a least-squares fit.
//!
//! Run: `cargo run -p embodied-core --example embodied-core-quickstart`

use embodied_core::camera::{Camera, KannalaBrandt};
use embodied_core::lsq::{LeastSquares, LsqParams};
use embodied_core::signal::double_integral;
use embodied_core::so3;
use nalgebra::Vector3;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // SO(3): exp and log are inverse, accurate near 0 and near pi.
    let phi = Vector3::new(0.1, -0.4, 3.0);
    let r = so3::exp(&phi);
    println!(
        "log(exp(phi)) = {:?} (phi = {:?})",
        so3::log(&r).as_slice(),
        phi.as_slice()
    );

    // A fisheye camera: a point 100 degrees off the axis projects and unprojects.
    let lens = KannalaBrandt::new(190.0, 190.0, 319.5, 239.5, [0.02, -0.01, 0.002, -0.0003])?;
    let camera = Camera::new(640, 480, lens)?;
    let point = Vector3::new(1.0, 0.2, -0.18);
    let px = camera.project(&point)?;
    let bearing = camera.unproject(&px)?;
    println!(
        "pixel {:?}, bearing {:?}",
        px.as_slice(),
        bearing.as_slice()
    );

    // The double integral J{f} of (2.6): for f = 1 it is t^2 / 2.
    let h_s = 0.01;
    let j = double_integral(&[1.0; 101], h_s)?;
    println!("J{{1}}(1 s) = {:.6} (t^2 / 2 = 0.5)", j[100]);

    // Least squares that refuses a rank-deficient problem: fit y = 2 + 3 x.
    let mut system = LeastSquares::new(2)?;
    for i in 0..10 {
        let x = f64::from(i);
        system.push_row(&[1.0, x], 2.0 + 3.0 * x)?;
    }
    let fit = system.solve(&LsqParams::default())?;
    println!("fit {:?} (2, 3), condition {:.1}", fit.x, fit.condition);
    Ok(())
}
