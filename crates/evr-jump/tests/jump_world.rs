#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The whole procedure in the rapier world: oscillate, identify, plan, jump a 2 m line.

use embodied_sim::worlds::jump::{JumpWorld, JumpWorldParams, Surface};
use evr_jump::procedure::{MeasureParams, jump_plan, measure};
use evr_jump::{IdentifyParams, PlanParams, identify, plan_jump};

#[test]
fn quick_rapier_jump_at_two_metres_lands() {
    let wp = JumpWorldParams {
        line_distance_m: 2.0,
        ..JumpWorldParams::default()
    };
    let mut world = JumpWorld::new(wp).unwrap();
    let (fy, cy) = world.fy_cy_px();
    let m = measure(&mut world, &MeasureParams::new(fy, cy)).unwrap();
    let id = identify(&m.log, &IdentifyParams::default()).unwrap();
    let (d_true, g_true) = (wp.line_distance_m / wp.gain, wp.gravity_mps2 / wp.gain);
    eprintln!(
        "d {} (true {d_true}) g_b {} (true {g_true}) frames {} qp {:.1} ms total {:.1} ms p2p {} bottom {} top {}",
        id.d_embodied,
        id.g_bias,
        id.frames,
        id.qp_ms,
        id.total_ms,
        m.phi_peak_to_peak,
        m.phi_bottom,
        m.phi_top
    );
    assert!(
        (id.d_embodied - d_true).abs() / d_true < 0.02,
        "d {} vs {d_true}",
        id.d_embodied
    );
    assert!(
        (id.g_bias - g_true).abs() / g_true < 1e-3,
        "g_b {} vs {g_true}",
        id.g_bias
    );
    let d_m = m.phi_peak_to_peak * id.d_embodied;
    let plan = plan_jump(&id, d_m, &PlanParams::default()).unwrap();
    jump_plan(&mut world, &plan, &m, 1.0).unwrap();
    let out = world.outcome();
    eprintln!("{out:?}");
    assert!(matches!(out.landing, Some((Surface::Far, _))), "{out:?}");
    let err = (out.return_x_m.unwrap() - out.launch_x_m - wp.line_distance_m).abs();
    assert!(err < 0.05 * wp.line_distance_m, "landing error {err} m");
}
