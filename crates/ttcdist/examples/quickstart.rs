//! Depth from the Phi-constraint in a few lines: a camera oscillating along its optical
//! axis 3 m in front of a planar patch, the accelerometer and the patch's exact affine
//! homography (2.3) fed to the estimator, the estimated depth printed beside the truth.
//!
//! ```text
//! cargo run -p ttcdist --example ttcdist-quickstart
//! ```

use lk_tracker::Status;
use ttcdist::{EstimateMode, Estimator, PipelineParams};

fn main() -> Result<(), ttcdist::Error> {
    // Camera position along the optical axis c(t) = 0.5 sin(w t), the patch at Z0 = 3 m.
    let (z0, amp, w) = (3.0, 0.5, 2.0 * std::f64::consts::PI * 0.8);
    let depth_at = |t: f64| z0 - amp * (w * t).sin();
    let mut estimator = Estimator::new(0.0, [0.0, 0.0], PipelineParams::default())?;
    let mut next_accel = 0;
    println!("   t (s)   true depth (m)   estimate (m)   based on");
    for frame in 1..=6 * 90 {
        let t = f64::from(frame) / 90.0;
        // The accelerometer at 250 Hz: specific force c'' - g, gravity along +y (down).
        while f64::from(next_accel) / 250.0 <= t {
            let ta = f64::from(next_accel) / 250.0;
            estimator.push_accel(ta, [0.0, -9.81, -amp * w * w * (w * ta).sin()])?;
            next_accel += 1;
        }
        // The patch's affine homography relative to the first frame: A = Z0/Z I.
        let scale = z0 / depth_at(t);
        let affine = [[scale, 0.0, 0.0], [0.0, scale, 0.0]];
        let estimate = estimator.push_affine(t, &affine, Status::Converged)?;
        if frame % 45 == 0 {
            let based_on = match estimate.mode {
                EstimateMode::Waiting => "window filling",
                EstimateMode::Observed { .. } => "Phi-constraint (2.8)",
                EstimateMode::DeadReckoning => "dead reckoning",
            };
            let shown = estimate
                .depth
                .map_or("-".to_string(), |z| format!("{z:.4}"));
            println!("{t:8.2}   {:14.4}   {shown:>12}   {based_on}", depth_at(t));
        }
    }
    Ok(())
}
