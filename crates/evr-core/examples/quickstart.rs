//! Size and distance in units of the robot's own action, in a few lines: a robot of
//! unknown gain `b` moves towards a target of unknown width `d`; from `Phi_W` (distance in
//! target widths, what vision sees) and its own command `u`, the window estimator (3.10)
//! finds `d/b` and `x/b`. Printed for three gains: the embodied figures change with `b`,
//! their ratio `x/d` (what a robot needs to act) does not.
//!
//! ```text
//! cargo run -p evr-core --example evr-core-quickstart
//! ```

use evr_core::estimate::{Scratch, estimate_embodied};
use evr_core::{InputTrack, WindowParams};

fn main() -> Result<(), evr_core::Error> {
    let (d, x0, v0) = (0.15, 1.5, -0.1);
    let t_s: Vec<f64> = (0..=60).map(|k| f64::from(k) / 30.0).collect();
    // The command u(t) = 1 - t and its exact double integral t^2/2 - t^3/6.
    let u: Vec<f64> = t_s.iter().map(|t| 1.0 - t).collect();
    let input = InputTrack::linear(&t_s, &u)?;
    let mut scratch = Scratch::default();
    println!("  b    d/b (est.)   d/b (true)   x0/b (est.)   x0/d = (x0/b)/(d/b)");
    for b in [0.5, 1.0, 2.0] {
        let phi: Vec<f64> = t_s
            .iter()
            .map(|t| (x0 + v0 * t + b * (t * t / 2.0 - t * t * t / 6.0)) / d)
            .collect();
        let s = estimate_embodied(&t_s, &phi, &input, &WindowParams::default(), &mut scratch)?;
        println!(
            "{b:4.1}   {:10.5}   {:10.5}   {:11.5}   {:10.5}",
            s.d_over_b,
            d / b,
            s.x0_over_b,
            s.x0_over_b / s.d_over_b
        );
    }
    Ok(())
}
