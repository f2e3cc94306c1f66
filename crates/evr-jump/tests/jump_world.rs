#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The whole procedure in the rapier world: oscillate, identify, plan, jump.

use embodied_sim::worlds::jump::{JumpWorld, JumpWorldParams, Surface};
use evr_jump::procedure::{MeasureParams, jump_plan, measure};
use evr_jump::{IdentifyParams, PlanParams, identify, plan_jump};
use hal::traits::{Actuator, Camera, Clock, Robot};

/// The world, with the body's height recorded after every step (ground truth the
/// procedure never sees).
struct Recorded {
    world: JumpWorld,
    body_z_m: Vec<f64>,
}

impl Clock for Recorded {
    fn now_ns(&self) -> i64 {
        self.world.now_ns()
    }
}

impl Robot for Recorded {
    fn step(&mut self, dt_ns: i64) -> hal::Result<i64> {
        let t = Robot::step(&mut self.world, dt_ns)?;
        self.body_z_m.push(self.world.body_position_m().z);
        Ok(t)
    }
    fn camera(&mut self) -> Option<&mut dyn Camera> {
        Robot::camera(&mut self.world)
    }
    fn actuator(&mut self) -> Option<&mut dyn Actuator> {
        Robot::actuator(&mut self.world)
    }
}

/// Identifies the log and checks issue 24's goals against the world's truth: `d / b`
/// within 1 %, `g / b` within 0.02 %.
fn identify_within_goals(
    log: &evr_jump::MeasurementLog,
    wp: &JumpWorldParams,
) -> evr_jump::Identification {
    let id = identify(log, &IdentifyParams::default()).unwrap();
    let (d_true, g_true) = (wp.line_distance_m / wp.gain, wp.gravity_mps2 / wp.gain);
    let d_err = (id.d_embodied - d_true).abs() / d_true;
    let g_err = (id.g_bias - g_true).abs() / g_true;
    assert!(d_err < 0.01, "d {} vs {d_true}", id.d_embodied);
    assert!(g_err < 2e-4, "g_b {} vs {g_true}", id.g_bias);
    id
}

#[test]
fn oscillation_at_three_metres_stays_inside_the_stroke_and_identifies_d() {
    // At 3 m one pixel is 3 cm of height: the top of the stroke must not be found early
    // (it was: a 1 px stroke), and the body must stay off the stroke's ends (it did not:
    // the foot was lifted), or d is off by a factor of 30.
    let wp = JumpWorldParams::default();
    assert_eq!(wp.line_distance_m, 3.0);
    let world = JumpWorld::new(wp).unwrap();
    let (fy, cy) = world.fy_cy_px();
    let mut robot = Recorded {
        world,
        body_z_m: Vec::new(),
    };
    let m = measure(&mut robot, &MeasureParams::new(fy, cy)).unwrap();
    // Body centre = foot centre (0.05 m above the platform) + leg extension.
    let (z_lo, z_hi) = (0.05 + wp.stroke_min_m, 0.05 + wp.stroke_max_m);
    let logged = &robot.body_z_m[robot.body_z_m.len() - m.log.len()..];
    let lo = logged.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = logged.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let stroke = z_hi - z_lo;
    assert!(
        lo > z_lo + 0.1 * stroke && hi < z_hi - 0.1 * stroke,
        "body z {lo:.3}..{hi:.3} m, stroke {z_lo:.3}..{z_hi:.3} m"
    );
    // Peak-to-peak near half the stroke (amplitude 1/4 of the range, 3.4.4).
    assert!(
        ((hi - lo) / stroke - 0.5).abs() < 0.15,
        "peak-to-peak {:.3} of the stroke",
        (hi - lo) / stroke
    );
    identify_within_goals(&m.log, &wp);
}

#[test]
fn quick_rapier_jump_at_two_metres_lands() {
    let wp = JumpWorldParams {
        line_distance_m: 2.0,
        ..JumpWorldParams::default()
    };
    let mut world = JumpWorld::new(wp).unwrap();
    let (fy, cy) = world.fy_cy_px();
    let m = measure(&mut world, &MeasureParams::new(fy, cy)).unwrap();
    let id = identify_within_goals(&m.log, &wp);
    let d_m = m.phi_peak_to_peak * id.d_embodied;
    let plan = plan_jump(&id, d_m, &PlanParams::default()).unwrap();
    jump_plan(&mut world, &plan, &m, 1.0).unwrap();
    let out = world.outcome();
    assert!(matches!(out.landing, Some((Surface::Far, _))), "{out:?}");
    // The body leaves with the planned velocity (3.24), in metres through the world's
    // gain, and the angle the legs were tilted to.
    let (vx, vz) = out.launch_velocity_mps;
    let (speed, want) = ((vx * vx + vz * vz).sqrt(), plan.v_launch * wp.gain);
    assert!(
        (speed / want - 1.0).abs() < 0.01,
        "launch speed {speed} vs {want} m/s"
    );
    assert!((vz.atan2(vx) - plan.launch_angle_rad).abs() < 0.5f64.to_radians());
    // The flight: the 0.22 kg of legs and feet yanked along at the end of the stroke take
    // 2.2 % of the body's momentum (4.4 % of the range) and the joint drags the foot while
    // the leg extends; the flight stays within 10 % of the gap.
    let err = (out.return_x_m.unwrap() - out.launch_x_m - wp.line_distance_m).abs();
    assert!(err < 0.1 * wp.line_distance_m, "flight error {err} m");
}
