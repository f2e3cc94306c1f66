//! End-to-end tests of `ttcdist-trajectory`: the quick synthetic run writes results.json,
//! TUM files and plots with finite ATEs well below what a motionless estimate would
//! score; the EuRoC and MCAP modes run on a tiny synthetic EuRoC folder and MCAP log
//! written here (camera rotated and offset from the IMU body frame by `T_BS`) and score
//! their ATE against the recordings' ground truth.

use std::fmt::Write as _;
use std::path::Path;

use embodied_core::image::{GrayImage, save_gray};
use embodied_sim::worlds::ttc::{Event, SequenceConfig, SequenceSpec, TtcSequence};
use hal::mcap_log::{McapRecorder, RecorderOptions};
use hal::msg::{FrameImage, ImageFrame, ImuSample, Message, Pose};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::{read_json, run};

const AMC: &str = env!("CARGO_BIN_EXE_amc-stabilize");
const LOG_INFO: &str = env!("CARGO_BIN_EXE_log-info");
const TRAJECTORY: &str = env!("CARGO_BIN_EXE_ttcdist-trajectory");

/// Root-mean-square distance of `points` from their mean: the ATE of an estimate that
/// stands still (after alignment a constant estimate sits at the mean).
fn rms_excursion(points: &[Vector3<f64>]) -> f64 {
    let mean = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
    (points
        .iter()
        .map(|p| (p - mean).norm_squared())
        .sum::<f64>()
        / points.len() as f64)
        .sqrt()
}

fn tum_positions(path: &Path) -> Vec<(i64, Vector3<f64>)> {
    hal::tum::read_tum(path)
        .unwrap()
        .into_iter()
        .map(|p| (p.stamp_ns, p.position))
        .collect()
}

#[test]
fn quick_synthetic_run_writes_results_tum_files_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let args = ["--quick", "--sequences", "1", "--seed", "3", "--out"];
    let mut args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
    args.push(dir.path().display().to_string());
    let r = run(TRAJECTORY, &args).ok();
    assert!(
        r.stdout.contains("seq1") && r.stdout.contains("frames/s"),
        "{}",
        r.stdout
    );
    // Class 9: the progress reaches a pipe as plain lines.
    assert!(
        r.stderr.contains("frames: ") && r.stderr.contains("elapsed"),
        "{}",
        r.stderr
    );
    let json = read_json(&dir.path().join("results.json"));
    assert_eq!(json["seed"], 3);
    assert!(json["fps"].as_f64().unwrap() > 0.0);
    let seqs = json["sequences"].as_array().unwrap();
    assert_eq!(seqs.len(), 1);
    let s = &seqs[0];
    assert_eq!(s["name"], "seq1");
    assert!((s["duration_s"].as_f64().unwrap() - 4.0).abs() < 1e-9);
    assert!(s["length_m"].as_f64().unwrap() > 1.0);
    for (key, mean_key, name) in [
        ("ate_phi_cm", "mean_ate_phi_cm", "phi"),
        ("ate_tau_cm", "mean_ate_tau_cm", "tau"),
    ] {
        let ate_cm = s[key].as_f64().unwrap_or_else(|| panic!("{key}: {s}"));
        assert!(ate_cm.is_finite() && ate_cm >= 0.0);
        assert_eq!(json[mean_key].as_f64().unwrap(), ate_cm);
        // The estimate's stamps and the ground truth at those stamps.
        let est = tum_positions(&dir.path().join(format!("seq1_{name}.tum")));
        let truth = tum_positions(&dir.path().join("seq1_groundtruth.tum"));
        assert!(est.len() > 90, "{name}: only {} positions", est.len());
        let at_est: Vec<Vector3<f64>> = est
            .iter()
            .map(|(t, _)| {
                truth
                    .iter()
                    .find(|(u, _)| (u - t).abs() < 1_000_000)
                    .unwrap()
                    .1
            })
            .collect();
        // Physics bounds: an estimate that stood still would score the RMS excursion of
        // the camera (about 20 cm here), and so would one with confused axes or a wrong
        // time base; a metric estimate must do at least twice as well, and stay below
        // 20 cm in any case (a 10 % depth-scale error on this +-0.3 m motion costs about
        // 3 cm).
        let still = 100.0 * rms_excursion(&at_est);
        assert!(still > 5.0, "the quick sequence barely moves: {still} cm");
        assert!(
            ate_cm < 0.5 * still,
            "{name}: ATE {ate_cm} cm vs standing still {still} cm"
        );
        assert!(ate_cm < 20.0, "{name}: ATE {ate_cm} cm");
    }
    assert!(dir.path().join("seq1.png").is_file());
}

/// A EuRoC folder of a 4 s synthetic sequence: 848x480 frames at 90 fps, IMU at 200 Hz in
/// a body frame rotated and offset from the camera by `body_from_camera`, ground truth of
/// the body at 200 Hz.
///
/// The same data also go to the MCAP log `mcap` (topics `/cam0`, `/imu0` in the body
/// frame, `/gt` camera poses).
fn write_recordings(root: &Path, mcap: &Path, body_from_camera: &Isometry3<f64>) -> TtcSequence {
    // 90 fps, the D435i's rate of chapter 2. (Since the track validation of the seq6 fix,
    // 20 and 30 fps work too: `cargo run --release -p ttcdist --example fps_check -- 30`,
    // results in docs/ttcdist.md.)
    let mut config = SequenceConfig {
        fps: 90.0,
        supersample: 1,
        ..SequenceConfig::default()
    };
    config.imu.gyro_rate_hz = 200.0;
    config.imu.accel_rate_hz = 200.0;
    let spec = SequenceSpec {
        name: "euroc".into(),
        duration_s: 4.0,
        length_m: 4.0,
        distance_m: 1.4,
        patch_width_m: 0.55,
        seed: 11,
    };
    let seq = TtcSequence::new(spec, config).unwrap();
    let t0: i64 = 1_403_636_579_000_000_000;
    let ns = |t_s: f64| t0 + (t_s * 1e9).round() as i64;
    let mav = root.join("mav0");
    let cam = mav.join("cam0");
    std::fs::create_dir_all(cam.join("data")).unwrap();
    std::fs::create_dir_all(mav.join("imu0")).unwrap();
    std::fs::create_dir_all(mav.join("state_groundtruth_estimate0")).unwrap();
    let r = body_from_camera.rotation.to_rotation_matrix();
    let m = body_from_camera.to_homogeneous();
    let mut yaml = String::from("sensor_type: camera\nT_BS:\n  cols: 4\n  rows: 4\n  data: [");
    let cells: Vec<String> = (0..4)
        .flat_map(|i| (0..4).map(move |j| (i, j)))
        .map(|(i, j)| format!("{:.15}", m[(i, j)]))
        .collect();
    yaml.push_str(&cells.join(", "));
    let p = seq.pinhole();
    write!(
        yaml,
        "]\nrate_hz: 90\nresolution: [848, 480]\ncamera_model: pinhole\nintrinsics: [{}, {}, {}, {}]\n\
         distortion_model: radial-tangential\ndistortion_coefficients: [0.0, 0.0, 0.0, 0.0]\n",
        p.fx(),
        p.fy(),
        p.cx(),
        p.cy()
    )
    .unwrap();
    std::fs::write(cam.join("sensor.yaml"), yaml).unwrap();
    let mut frames = String::from("#timestamp [ns],filename\n");
    let mut imu = String::from(
        "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n",
    );
    let mut image = GrayImage::new(1, 1, 0.0).unwrap();
    let mut gyro = Vec::new();
    let mut accel = Vec::new();
    let mut log = McapRecorder::create(mcap, RecorderOptions::default()).unwrap();
    for e in seq.events().unwrap() {
        match e {
            Event::Gyro { t_s, gyro_rps } => gyro.push((t_s, r * Vector3::from(gyro_rps))),
            Event::Accel { t_s, accel_mps2 } => {
                let a = r * Vector3::from(accel_mps2);
                accel.push(a);
                let &(tg, g) = gyro.last().unwrap();
                assert!((tg - t_s).abs() < 1e-9, "gyro and accel stamps differ");
                let imu = ImuSample::si(ns(t_s), g, a);
                log.write("/imu0", &Message::Imu(imu)).unwrap();
                let pose = seq.world_from_camera(t_s);
                let gt = Pose {
                    stamp_ns: ns(t_s),
                    frame_id: "world".into(),
                    position: pose.translation.vector,
                    orientation: pose.rotation,
                };
                log.write("/gt", &Message::Pose(gt)).unwrap();
            }
            Event::Frame { t_s, index } => {
                seq.render_frame_into(index, &mut image).unwrap();
                let name = format!("{}.png", ns(t_s));
                save_gray(cam.join("data").join(&name), &image).unwrap();
                writeln!(frames, "{},{name}", ns(t_s)).unwrap();
                let frame = ImageFrame {
                    stamp_ns: ns(t_s),
                    camera_id: "cam0".into(),
                    image: FrameImage::Gray(image.clone()),
                };
                log.write("/cam0", &Message::Image(frame)).unwrap();
            }
        }
    }
    log.finish().unwrap();
    for ((t_s, g), a) in gyro.iter().zip(&accel) {
        writeln!(
            imu,
            "{},{},{},{},{},{},{}",
            ns(*t_s),
            g.x,
            g.y,
            g.z,
            a.x,
            a.y,
            a.z
        )
        .unwrap();
    }
    let mut gt = String::from(
        "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]\n",
    );
    for k in 0..=800 {
        let t_s = k as f64 / 200.0;
        let body = seq.world_from_camera(t_s) * body_from_camera.inverse();
        let (p, q) = (body.translation.vector, body.rotation);
        writeln!(
            gt,
            "{},{},{},{},{},{},{},{},0,0,0,0,0,0,0,0,0",
            ns(t_s),
            p.x,
            p.y,
            p.z,
            q.w,
            q.i,
            q.j,
            q.k
        )
        .unwrap();
    }
    std::fs::write(cam.join("data.csv"), frames).unwrap();
    std::fs::write(mav.join("imu0/data.csv"), imu).unwrap();
    std::fs::write(mav.join("state_groundtruth_estimate0/data.csv"), gt).unwrap();
    seq
}

/// Checks a real-data run's results.json: both constraints, ATE finite and well below
/// what standing still would score.
fn check_real_results(out_dir: &Path, seq: &TtcSequence) {
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("results.json")).unwrap())
            .unwrap();
    assert_eq!(json["frames"], 361);
    let runs = json["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    // The camera's excursion over the evaluated part: what standing still would score,
    // and what IMU axes confused by a mishandled T_BS would score at best.
    let truth: Vec<Vector3<f64>> = (180..=360)
        .map(|k| seq.world_from_camera(k as f64 / 90.0).translation.vector)
        .collect();
    let still_cm = 100.0 * rms_excursion(&truth);
    for run in runs {
        let name = run["constraint"].as_str().unwrap();
        let ate_cm = run["ate_cm"]
            .as_f64()
            .unwrap_or_else(|| panic!("{name}: no ATE: {run}"));
        assert!(ate_cm.is_finite());
        assert!(
            ate_cm < 0.5 * still_cm,
            "{name}: {ate_cm} cm vs {still_cm} cm"
        );
        assert!(ate_cm < 20.0, "{name}: {ate_cm} cm");
        assert!(out_dir.join(format!("{name}.tum")).is_file());
    }
}

#[test]
fn euroc_and_mcap_modes_estimate_a_trajectory_and_score_it_against_the_ground_truth() {
    let data = tempfile::tempdir().unwrap();
    // The body (IMU) frame is the camera frame turned 90 degrees about its optical axis
    // and offset by a few centimetres, as on EuRoC's VI-Sensor.
    let body_from_camera = Isometry3::from_parts(
        Translation3::new(0.02, -0.06, 0.01),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
    );
    let mcap = data.path().join("log.mcap");
    let seq = write_recordings(data.path(), &mcap, &body_from_camera);
    let (x, y, w, h) = seq.patch_window_px(100).unwrap();
    let patch = format!("{x},{y},{w},{h}");

    let euroc_out = tempfile::tempdir().unwrap();
    let rect = ["--rect", &patch, "--out"];
    let mut euroc = vec!["--euroc".to_string(), data.path().display().to_string()];
    euroc.extend(rect.iter().map(|s| s.to_string()));
    let mut args = euroc.clone();
    args.push(euroc_out.path().display().to_string());
    run(TRAJECTORY, &args).ok();
    check_real_results(euroc_out.path(), &seq);

    // The MCAP log: intrinsics and T_BS from the same sensor.yaml.
    let mcap_out = tempfile::tempdir().unwrap();
    let sensor_yaml = data
        .path()
        .join("mav0/cam0/sensor.yaml")
        .display()
        .to_string();
    let mcap_args = |image_topic: &str, out: &Path| {
        let mut a: Vec<String> = [
            "--mcap",
            &mcap.display().to_string(),
            "--image-topic",
            image_topic,
            "--imu-topic",
            "/imu0",
            "--pose-topic",
            "/gt",
            "--intrinsics",
            &sensor_yaml,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        a.extend(rect.iter().map(|s| s.to_string()));
        a.push(out.display().to_string());
        a
    };
    run(TRAJECTORY, mcap_args("/cam0", mcap_out.path())).ok();
    check_real_results(mcap_out.path(), &seq);

    // Class 3: a topic that is not there is named, with the topics that are.
    let scratch = tempfile::tempdir().unwrap();
    run(
        TRAJECTORY,
        mcap_args("/camera/image_raw", &scratch.path().join("a")),
    )
    .fails(2, "has no topic `/camera/image_raw`")
    .fails(2, "/cam0 (sensor_msgs/msg/Image, 361)");
    run(
        AMC,
        [mcap.as_os_str(), "--image-topic".as_ref(), "/imu0".as_ref()],
    )
    .fails(2, "carries 801 messages of type sensor_msgs/msg/Imu");
    // Class 1: two frames are too few for a position: exit 1, and why.
    let mut short = euroc.clone();
    short.push(scratch.path().join("b").display().to_string());
    short.extend(["--max-frames".to_string(), "2".to_string()]);
    run(TRAJECTORY, &short).fails(1, "estimated no position in 2 frames");
    // Class 8: amc-stabilize reads the EuRoC folder's cam0, with its sensor.yaml.
    let amc_out = scratch.path().join("amc");
    run(
        AMC,
        [
            data.path().as_os_str(),
            "--intrinsics".as_ref(),
            sensor_yaml.as_ref(),
            "--max-frames".as_ref(),
            "3".as_ref(),
            "-o".as_ref(),
            amc_out.as_os_str(),
        ],
    )
    .ok();
    assert_eq!(read_json(&amc_out.join("results.json"))["frames"], 3);
    // Class 10: an image the dataset lists but that is missing.
    let first = std::fs::read_dir(data.path().join("mav0/cam0/data"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    std::fs::remove_file(&first).unwrap();
    run(LOG_INFO, [data.path().as_os_str(), "--check".as_ref()])
        .fails(1, "--check found 1 problems");
}

/// Class 2 (docs/cli.md): an MCAP image topic whose frames change size part-way is
/// refused at the first frame of the new size, named with both sizes.
#[test]
fn frames_that_change_size_mid_stream_are_refused_naming_the_frame() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("resized.mcap");
    let mut log = McapRecorder::create(&mcap, RecorderOptions::default()).unwrap();
    let big = embodied_core::texture::natural_texture(160, 120, 5).unwrap();
    let small = embodied_core::texture::natural_texture(80, 60, 5).unwrap();
    let t0 = 1_000_000_000i64;
    for k in 0..400i64 {
        let stamp_ns = t0 + k * 5_000_000;
        let imu = ImuSample::si(stamp_ns, Vector3::zeros(), Vector3::new(0.0, 0.0, 9.81));
        log.write("/imu", &Message::Imu(imu)).unwrap();
        if k % 10 == 0 {
            let image = if k < 30 { big.clone() } else { small.clone() };
            let frame = ImageFrame {
                stamp_ns,
                camera_id: "cam".into(),
                image: FrameImage::Gray(image),
            };
            log.write("/cam", &Message::Image(frame)).unwrap();
        }
    }
    log.finish().unwrap();
    let yaml = dir.path().join("camera_info.yaml");
    std::fs::write(
        &yaml,
        "image_width: 160\nimage_height: 120\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [100, 0, 79.5, 0, 100, 59.5, 0, 0, 1]\n",
    )
    .unwrap();
    let args = [
        "--mcap".as_ref(),
        mcap.as_os_str(),
        "--image-topic".as_ref(),
        "/cam".as_ref(),
        "--imu-topic".as_ref(),
        "/imu".as_ref(),
        "--intrinsics".as_ref(),
        yaml.as_os_str(),
    ];
    run(TRAJECTORY, args).fails(
        2,
        "frame 3 (stamp 1150000000 ns) is 80 x 60, the first was 160 x 120",
    );
}
