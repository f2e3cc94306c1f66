//! One ESC trial in the simulated insertion world, logged per tick as CSV (issue 26's
//! diagnosis of why keys stay at the face): commanded and measured tip `Y`, the key's true
//! depth, the contact force, the gel's shear, the strain (corner norm and after the dead
//! band), the objective and the `Y` channel's gradient signal and estimate.
//!
//! ```text
//! cargo run --release -p es-insert --example trace_trial -- \
//!     --lock tubular --depth-mm 3 --start 0,0.5,0,0,0,0 --time-s 60 > trace.csv
//! ```
//!
//! `--clearance-mm` (tubular, pin-tumbler) changes the keyway (and `HEIGHT_CLEARANCE_MM` in
//! the environment the pin-tumbler's height clearance alone); `--lambda`, `--amp-mm x,y,z`
//! and `--amp-deg` override the dissertation's values for
//! diagnosis only (what the world does with a smaller wiggle or no strain term); the
//! summary goes to stderr.
#![allow(clippy::unwrap_used, clippy::print_stdout, clippy::print_stderr)]

use embodied_core::image::GrayImage;
use embodied_sim::worlds::insertion::locks::{pin_tumbler, tubular};
use embodied_sim::worlds::insertion::world::{pose_from_mm_deg, pose_to_mm_deg};
use embodied_sim::worlds::insertion::{
    GelParams, GelSensor, InsertionWorld, LockKind, PadLoad, Setup, WorldParams,
};
use es_insert::procedure::{Controller, mm_deg_from_si, si_from_mm_deg};
use es_insert::{InsertParams, StrainReading};

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .map(|i| args[i + 1].clone())
}

fn floats(s: &str) -> Vec<f64> {
    s.split(',').map(|v| v.trim().parse().unwrap()).collect()
}

fn setup_for(lock: &str, depth_mm: Option<f64>, clearance_mm: Option<f64>) -> Setup {
    match (lock, depth_mm, clearance_mm) {
        ("tubular", d, c) if d.is_some() || c.is_some() => {
            let p = tubular::TubularParams::default();
            tubular::build(&tubular::TubularParams {
                depth_mm: d.unwrap_or(p.depth_mm),
                clearance_mm: c.unwrap_or(p.clearance_mm),
                ..p
            })
            .unwrap()
        }
        ("pin-tumbler", d, c)
            if d.is_some() || c.is_some() || std::env::var("HEIGHT_CLEARANCE_MM").is_ok() =>
        {
            let p = pin_tumbler::PinTumblerParams::default();
            pin_tumbler::build(&pin_tumbler::PinTumblerParams {
                depth_mm: d.unwrap_or(p.depth_mm),
                clearance_mm: c.unwrap_or(p.clearance_mm),
                height_clearance_mm: std::env::var("HEIGHT_CLEARANCE_MM")
                    .map_or(p.height_clearance_mm, |v| v.parse().unwrap()),
                ..p
            })
            .unwrap()
        }
        (name, _, _) => LockKind::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .unwrap_or_else(|| panic!("unknown lock {name}"))
            .build()
            .unwrap(),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let lock = arg(&args, "--lock").unwrap_or_else(|| "tubular".into());
    let depth = arg(&args, "--depth-mm").map(|s| s.parse::<f64>().unwrap());
    let start_v = floats(&arg(&args, "--start").unwrap_or_else(|| "0,0.5,0,0,0,0".into()));
    let time_s: f64 = arg(&args, "--time-s").map_or(60.0, |s| s.parse().unwrap());
    let seed: u64 = arg(&args, "--seed").map_or(1, |s| s.parse().unwrap());
    let mut params = InsertParams {
        time_limit_s: time_s,
        ..InsertParams::default()
    };
    if let Some(l) = arg(&args, "--lambda") {
        params.lambda_m_per_px = l.parse().unwrap();
    }
    if let Some(a) = arg(&args, "--amp-mm") {
        for (c, v) in params.esc.channels.iter_mut().zip(floats(&a)) {
            c.amplitude = v * 1e-3;
        }
    }
    if let Some(a) = arg(&args, "--amp-deg") {
        for c in &mut params.esc.channels[3..] {
            c.amplitude = a.parse::<f64>().unwrap().to_radians();
        }
    }
    let clearance = arg(&args, "--clearance-mm").map(|s| s.parse::<f64>().unwrap());
    let setup = setup_for(&lock, depth, clearance);
    let wp = WorldParams::default();
    let mut start = [0.0; 6];
    start.copy_from_slice(&start_v);
    let start = setup.clear_start(wp.solver.prediction_mm, start).unwrap();
    let depth_m = (start[1] + setup.depth_mm) * 1e-3;
    let mut gel = GelSensor::new(
        GelParams {
            seed,
            ..GelParams::default()
        },
        &wp.grasp,
    )
    .unwrap();
    let mut world =
        InsertionWorld::from_setup(setup, wp, pose_from_mm_deg(&start).unwrap()).unwrap();
    let mut frame = GrayImage::new(1, 1, 0.0).unwrap();
    eprintln!(
        "# lock {lock} start {start:?} depth to go {:.2} mm",
        depth_m * 1e3
    );
    println!(
        "t_s,cmd_y_mm,meas_y_mm,cmd_x_mm,cmd_z_mm,depth_true_mm,fx_n,fy_n,fz_n,shear_u_mm,shear_v_mm,twist_mrad,corner_px,strain_px,loss_mm,grad_y,est_y_mm,state"
    );
    let mut controller: Option<Controller> = None;
    let mut command = si_from_mm_deg(&start);
    let mut last_load = PadLoad::NONE;
    let (mut max_depth, mut ticks) = (f64::NEG_INFINITY, 0usize);
    loop {
        let t = world.t_s();
        let load = PadLoad::from_grasp(world.grasp(), &world.truth().world_from_object);
        last_load = if load.normal_force_n > 0.0 {
            load
        } else {
            last_load
        };
        gel.record(t, load).unwrap();
        let new_frame = gel.poll(t, &mut frame).unwrap().is_some();
        let pose = si_from_mm_deg(&pose_to_mm_deg(world.world_from_gripper()));
        let c = controller
            .get_or_insert_with(|| Controller::new(params.clone(), pose, t, depth_m).unwrap());
        let d = c.on_tick(t, &pose, new_frame.then_some(&frame)).unwrap();
        let truth = world.truth();
        max_depth = max_depth.max(truth.insertion_depth_mm);
        let (corner, strain) = match d.strain {
            Some(StrainReading::Registered {
                corner_norm_px,
                strain_px,
                ..
            }) => (format!("{corner_norm_px:.3}"), format!("{strain_px:.3}")),
            Some(StrainReading::Unregistered { .. }) => ("nan".into(), "nan".into()),
            None => (String::new(), String::new()),
        };
        let f = truth.contact_force_n;
        println!(
            "{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.3},{:.3},{:.3},{:.4},{:.4},{:.3},{},{},{},{:.5},{:.4},{}",
            t,
            command[1] * 1e3,
            pose[1] * 1e3,
            command[0] * 1e3,
            command[2] * 1e3,
            truth.insertion_depth_mm,
            f.x,
            f.y,
            f.z,
            load.shear_mm[0],
            load.shear_mm[1],
            load.twist_rad * 1e3,
            corner,
            strain,
            d.loss.map_or(String::new(), |l| format!("{:.4}", l * 1e3)),
            c.gradient_signal()[1] * 1e3,
            c.estimate()[1] * 1e3,
            d.state.as_str()
        );
        if d.state.is_final() {
            break;
        }
        command = d.command;
        world
            .step(&pose_from_mm_deg(&mm_deg_from_si(&command)).unwrap())
            .unwrap();
        ticks += 1;
    }
    let c = controller.unwrap();
    eprintln!(
        "# end {:?} after {ticks} ticks, t {:.1} s; true depth {:.3} mm (max {max_depth:.3}), inserted {}; counts {:?}; estimate {:?}",
        c.state(),
        world.t_s(),
        world.truth().insertion_depth_mm,
        world.inserted(),
        c.counts(),
        mm_deg_from_si(&c.estimate())
    );
}
