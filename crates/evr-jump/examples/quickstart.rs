//! Oscillate, identify, plan and jump a 2 m line in the rapier world.
//!
//! `cargo run --release -p evr-jump --example evr-jump-quickstart`

use embodied_sim::worlds::jump::{JumpWorld, JumpWorldParams};
use evr_jump::procedure::{MeasureParams, jump_plan, measure};
use evr_jump::{IdentifyParams, PlanParams, identify, plan_jump};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let wp = JumpWorldParams {
        line_distance_m: 2.0,
        ..JumpWorldParams::default()
    };
    let mut world = JumpWorld::new(wp)?;
    let (fy, cy) = world.fy_cy_px();
    let m = measure(&mut world, &MeasureParams::new(fy, cy))?;
    let id = identify(&m.log, &IdentifyParams::default())?;
    println!(
        "d = {:.4} (true {:.4}), g_b = {:.4} (true {:.4}) embodied units",
        id.d_embodied,
        wp.line_distance_m / wp.gain,
        id.g_bias,
        wp.gravity_mps2 / wp.gain
    );
    let plan = plan_jump(
        &id,
        m.phi_peak_to_peak * id.d_embodied,
        &PlanParams::default(),
    )?;
    jump_plan(&mut world, &plan, &m, 1.0)?;
    println!("{:?}", world.outcome());
    Ok(())
}
