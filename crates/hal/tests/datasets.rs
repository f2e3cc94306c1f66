//! Dataset readers on tiny synthetic folders: EuRoC (frames, IMU, ground truth,
//! sensor.yaml), log summaries of EuRoC folders and MCAP files, and their bad-input errors.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::fs;
use std::path::Path;

use embodied_core::image::{Image, save_gray};
use hal::euroc::Euroc;
use hal::info::log_info;
use hal::mcap_log::{McapRecorder, RecorderOptions};
use hal::{Error, FrameImage, ImuSample, Message};
use nalgebra::Vector3;

const SENSOR_YAML: &str = "\
sensor_type: camera
comment: VI-Sensor cam0 (MT9M034)
T_BS:
  cols: 4
  rows: 4
  data: [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975,
         0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768,
        -0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949,
         0.0, 0.0, 0.0, 1.0]
rate_hz: 20
resolution: [752, 480]
camera_model: pinhole
intrinsics: [458.654, 457.296, 367.215, 248.375] #fu, fv, cu, cv
distortion_model: radial-tangential
distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
";

/// Writes a EuRoC folder: 3 frames of 8 x 6 pixels, 5 IMU samples, 2 poses.
fn synthetic_euroc(root: &Path) {
    let cam = root.join("mav0/cam0");
    fs::create_dir_all(cam.join("data")).unwrap();
    let mut csv = String::from("#timestamp [ns],filename\n");
    for i in 0..3u32 {
        let t = 1_403_636_579_763_555_584u64 + u64::from(i) * 50_000_000;
        let img = Image::from_fn(8, 6, |x, y| ((x + y) as f32 * 10.0 + i as f32) / 255.0).unwrap();
        save_gray(cam.join(format!("data/{t}.png")), &img).unwrap();
        csv.push_str(&format!("{t},{t}.png\n"));
    }
    fs::write(cam.join("data.csv"), csv).unwrap();
    fs::write(cam.join("sensor.yaml"), SENSOR_YAML).unwrap();

    let imu = root.join("mav0/imu0");
    fs::create_dir_all(&imu).unwrap();
    let mut csv = String::from(
        "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n",
    );
    for i in 0..5u64 {
        let t = 1_403_636_579_758_555_392u64 + i * 5_000_000;
        csv.push_str(&format!(
            "{t},-0.099134701513277898,0.14730578886832138,0.02722713633111154,8.1476917083333333,-0.37592158333333331,-2.4026292499999999\n"
        ));
    }
    fs::write(imu.join("data.csv"), csv).unwrap();

    let gt = root.join("mav0/state_groundtruth_estimate0");
    fs::create_dir_all(&gt).unwrap();
    fs::write(
        gt.join("data.csv"),
        "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]\n\
1403636580838555648,4.688319,-1.786938,0.783338,0.534108,-0.153029,-0.827383,-0.082152,-0.027876,0.033207,0.800006,-0.003172,0.021267,0.078502,-0.025266,0.136696,0.075593\n\
1403636580843555328,4.688177,-1.786770,0.787350,0.534640,-0.152990,-0.826976,-0.082863,-0.029272,0.033992,0.804771,-0.003172,0.021267,0.078502,-0.025266,0.136696,0.075593\n",
    )
    .unwrap();
}

#[test]
fn euroc_folder_reads_frames_imu_ground_truth_and_intrinsics() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_euroc(dir.path());
    for path in [dir.path().to_path_buf(), dir.path().join("mav0")] {
        let ds = Euroc::open(&path).unwrap();
        assert_eq!(ds.cameras.len(), 1);
        let cam = ds.camera("cam0").unwrap();
        assert_eq!(cam.frames.len(), 3);
        let frame = cam.load_gray(2).unwrap();
        assert_eq!(frame.stamp_ns, 1_403_636_579_863_555_584);
        assert_eq!(frame.camera_id, "cam0");
        let FrameImage::Gray(g) = &frame.image else {
            panic!("grey expected")
        };
        assert_eq!(g.dimensions(), (8, 6));
        assert_eq!(g[(3, 1)], 42.0 / 255.0);
        assert_eq!(cam.frames_gray().count(), 3);
        assert!(cam.load_gray(3).is_err());

        let calib = cam.calibration.as_ref().unwrap();
        assert_eq!((calib.width, calib.height), (752, 480));
        assert_eq!(calib.fx, 458.654);
        let t_bs = calib.body_from_camera.unwrap();
        assert_eq!(t_bs[(0, 3)], -0.0216401454975);
        // EuRoC's radial-tangential lens [k1, k2, p1, p2] is the core's RadTan (k3 = 0).
        let camera = calib.camera().unwrap();
        let embodied_core::camera::CameraModel::RadTan(radtan) = camera.model() else {
            panic!("radial-tangential expected, got {:?}", camera.model())
        };
        assert_eq!(
            radtan.coefficients(),
            [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0.0]
        );

        assert_eq!(ds.imu.len(), 5);
        assert_eq!(ds.imu[1].stamp_ns, 1_403_636_579_763_555_392);
        assert_eq!(
            ds.imu[0].gyro_rps().unwrap().x,
            "-0.099134701513277898".parse::<f64>().unwrap()
        );
        assert_eq!(
            ds.imu[0].accel_mps2().unwrap().z,
            "-2.4026292499999999".parse::<f64>().unwrap()
        );
        assert_eq!(ds.ground_truth.len(), 2);
        let q = ds.ground_truth[0].orientation;
        assert!((q.w - 0.534108).abs() < 1e-5 && (q.j + 0.827383).abs() < 1e-5);
        assert_eq!(ds.ground_truth[0].position.x, 4.688319);
    }
}

#[test]
fn euroc_errors_name_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    assert!(matches!(
        Euroc::open(dir.path()),
        Err(Error::InvalidArgument { .. })
    ));
    synthetic_euroc(dir.path());
    let imu_csv = dir.path().join("mav0/imu0/data.csv");
    let mut text = fs::read_to_string(&imu_csv).unwrap();
    text.push_str("12x,1,2,3,4,5,6\n");
    fs::write(&imu_csv, text).unwrap();
    let err = Euroc::open(dir.path()).unwrap_err();
    assert!(matches!(err, Error::Parse { line: 7, .. }), "{err}");
    assert!(err.to_string().contains("data.csv:7"), "{err}");

    // A frame listed but missing is an error when loaded, naming the file.
    fs::write(&imu_csv, "#t\n").unwrap();
    let ds = Euroc::open(dir.path()).unwrap();
    let cam = ds.camera("cam0").unwrap();
    fs::remove_file(&cam.frames[0].1).unwrap();
    let err = cam.load_gray(0).unwrap_err();
    assert!(err.to_string().contains(".png"), "{err}");
}

#[test]
fn log_info_summarizes_euroc_and_mcap() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_euroc(dir.path());
    let info = log_info(dir.path()).unwrap();
    assert_eq!(info.format, "euroc");
    let names: Vec<_> = info.topics.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, ["cam0", "imu0", "state_groundtruth_estimate0"]);
    assert_eq!(info.message_count, 10);
    let cam = &info.topics[0];
    assert_eq!(cam.count, 3);
    assert!((cam.rate_hz().unwrap() - 20.0).abs() < 1e-9);

    let path = dir.path().join("log.mcap");
    let mut rec = McapRecorder::create(&path, RecorderOptions::default()).unwrap();
    for i in 0..11 {
        let s = ImuSample::si(
            1_000_000_000 + i * 5_000_000,
            Vector3::zeros(),
            Vector3::zeros(),
        );
        rec.write("/imu", &Message::Imu(s)).unwrap();
    }
    rec.finish().unwrap();
    let info = log_info(&path).unwrap();
    assert_eq!(info.format, "mcap");
    assert_eq!(info.topics.len(), 1);
    let t = &info.topics[0];
    assert_eq!(
        (t.name.as_str(), t.type_name.as_str(), t.count),
        ("/imu", "sensor_msgs/msg/Imu", 11)
    );
    assert_eq!((t.first_ns, t.last_ns), (1_000_000_000, 1_050_000_000));
    assert!((t.rate_hz().unwrap() - 200.0).abs() < 1e-9);
    assert!(info.damage.is_none());
    let json = serde_json::to_value(&info).unwrap();
    assert_eq!(json["topics"][0]["type"], "sensor_msgs/msg/Imu");
    assert_eq!(json["topics"][0]["first_ns"], 1_000_000_000);

    // A truncated file: the intact part is summarized and the damage reported.
    let bytes = fs::read(&path).unwrap();
    fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let info = log_info(&path).unwrap();
    assert!(info.damage.unwrap().contains("damaged"));
}
