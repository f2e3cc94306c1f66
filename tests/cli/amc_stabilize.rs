//! End-to-end test of `amc-stabilize` on a short synthetic sequence (tiny frames, coarse
//! textures, so it runs in seconds in a debug build): results.json carries every field,
//! and the stabilized streams behave as the method says against the simulator's ground
//! truth: less normal flow than the input (saccade least), almost every pixel valid, the
//! estimated angular velocity close to the true one, and, flown without translation, the
//! estimated orientation within a fraction of a degree of the true one.

use std::path::Path;
use std::process::{Command, Output};

/// `amc-stabilize ARGS... EXTRA...`.
fn amc_stabilize(args: &[&str], extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_amc-stabilize"))
        .args(args)
        .args(extra)
        .output()
        .unwrap()
}

/// Asserts that the run `out` succeeded and returns the `results.json` it wrote into
/// `out_dir`.
fn results_json(out: &Output, out_dir: &Path) -> serde_json::Value {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    serde_json::from_str(&std::fs::read_to_string(out_dir.join("results.json")).unwrap()).unwrap()
}

fn run(dir: &Path, extra: &[&str]) -> serde_json::Value {
    std::fs::create_dir_all(dir).unwrap();
    let out = amc_stabilize(
        &[
            "--quick",
            "--sequences",
            "Hall",
            "--duration",
            "0.5",
            "--width",
            "192",
            "--texel-scale",
            "4",
            "--seed",
            "5",
            "-o",
            dir.to_str().unwrap(),
        ],
        extra,
    );
    let json = results_json(&out, dir);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("Table 5.2") && stdout.contains("NF RMS"),
        "{stdout}"
    );
    // A quick run's "NO" against a goal must not read as the benchmark's verdict.
    assert!(
        stdout.contains("--quick: two short, small sequences, to check that everything runs"),
        "{stdout}"
    );
    json
}

fn get<'a>(json: &'a serde_json::Value, mode: &str) -> &'a serde_json::Value {
    json["sequences"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["mode"] == mode)
        .unwrap_or_else(|| panic!("no {mode} row"))
}

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

#[test]
fn quick_run_stabilizes_against_ground_truth() {
    let dir = std::env::temp_dir().join(format!("embodied-amc-{}", std::process::id()));
    let json = run(&dir, &["--rotation-only"]);
    assert_eq!(json["seed"], 5);
    assert!(json["fps_stab"].as_f64().unwrap() > 0.0);
    assert!(json["fps_sacc"].as_f64().unwrap() > 0.0);
    let (none, stab, sacc) = (get(&json, "none"), get(&json, "stab"), get(&json, "sacc"));
    for r in [none, stab, sacc] {
        for key in ["nf_rms", "di_rms", "sharpness", "valid_pct", "w_rms_dps"] {
            assert!(f(r, key).is_finite(), "{key} in {r}");
        }
        assert_eq!(r["name"], "Hall");
        assert_eq!(r["frames"], 30);
    }
    assert!(f(stab, "w_view_rms_dps").is_finite());
    assert!(f(sacc, "w_view_rms_dps").is_finite());
    // Image motion: stabilized below the input, saccade below both.
    let (n0, n1, n2) = (f(none, "nf_rms"), f(stab, "nf_rms"), f(sacc, "nf_rms"));
    assert!(n1 < 0.9 * n0, "NF stab {n1} vs none {n0}");
    assert!(n2 < 0.5 * n1, "NF sacc {n2} vs stab {n1}");
    assert!(f(stab, "valid_pct") > 95.0 && f(sacc, "valid_pct") > 90.0);
    // The estimate against the simulator's truth ("none" carries the true rotation).
    let (w_true, w_est) = (f(none, "w_rms_dps"), f(stab, "w_rms_dps"));
    assert!(w_true > 40.0, "the sequence shakes: {w_true} deg/s");
    assert!(
        (w_est / w_true - 1.0).abs() < 0.15,
        "omega RMS {w_est} vs truth {w_true}"
    );
    let err = f(stab, "orientation_error_deg_rms");
    assert!(
        err < 0.5,
        "orientation error {err} deg RMS without translation"
    );
    assert!(f(stab, "frame_rotation_error_deg_rms") < 0.3);
    // The per-frame CSV has a row per frame and stream, and the plot exists.
    let csv = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3 * 30);
    assert!(dir.join("fig5_4_Hall.png").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sharpness_study_separates_resampling_averaging_and_motion_blur() {
    let dir = std::env::temp_dir().join(format!("embodied-amc-sharp-{}", std::process::id()));
    // Pure rotation, global shutter, instantaneous exposure: the averaged frames can be
    // registered exactly, so only resampling and averaging remain.
    let flags = [
        "--rotation-only",
        "--readout-ms",
        "0",
        "--corrupted-rows",
        "0",
    ];
    let mut args: Vec<&str> = flags.to_vec();
    args.extend(["--exposure-ms", "0", "--sharpness-study"]);
    let json = run(&dir, &args);
    assert_eq!(json["render"]["exposure_s"], 0.0);
    let s = |mode: &str| f(get(&json, mode), "sharpness");
    for mode in ["gt1", "gt6", "gt1s", "gt6s", "est6s"] {
        assert!(s(mode) > 0.0, "{mode}");
    }
    // Two bilinear resamplings (undistort, then rotate) lose more detail than one.
    assert!(s("gt1s") > s("gt1"), "{} vs {}", s("gt1s"), s("gt1"));
    assert!(s("gt6s") > s("gt6"), "{} vs {}", s("gt6s"), s("gt6"));
    // Averaging never sharpens (the gradient RMS of a mean is at most the mean RMS).
    assert!(s("gt6") <= 1.01 * s("gt1") && s("gt6s") <= 1.01 * s("gt1s"));
    // With exact rotations to find, the estimator's output is the true-rotation average
    // (the stabilizer samples each distorted frame once, like gt6s).
    assert!(
        (s("stab") / s("gt6s") - 1.0).abs() < 0.03,
        "stab {} vs gt6s {}",
        s("stab"),
        s("gt6s")
    );
    assert!((s("est6s") / s("gt6s") - 1.0).abs() < 0.03);
    // A 16 ms exposure of the shaking camera blurs the input.
    let mut args: Vec<&str> = flags.to_vec();
    args.extend(["--exposure-ms", "16", "--exposure-samples", "4"]);
    let blurred = run(&dir.join("blur"), &args);
    let (sharp_none, blur_none) = (s("none"), f(get(&blurred, "none"), "sharpness"));
    assert!(
        blur_none < 0.95 * sharp_none,
        "none sharpness {blur_none} blurred vs {sharp_none}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A folder `<dir>/frames_in` of 12 frames (160 x 96) of a texture shifted sideways.
fn shifted_frames(dir: &Path) -> std::path::PathBuf {
    let frames = dir.join("frames_in");
    std::fs::create_dir_all(&frames).unwrap();
    let tex = embodied_core_texture(400, 240);
    for i in 0..12 {
        let dx = (i as f64 * 0.9).sin() * 3.0;
        let img = image::RgbImage::from_fn(160, 96, |x, y| {
            let (sx, sy) = ((x as f64 + 100.0 + dx) as usize, y as usize + 60);
            let v = tex[sy * 400 + sx];
            image::Rgb([v, v / 2 + 60, 255 - v])
        });
        img.save(frames.join(format!("f{i:03}.png"))).unwrap();
    }
    frames
}

/// `amc-stabilize FRAMES -o OUT` at the processing resolution, PNG frames out, 30 fps,
/// plus `extra` arguments.
fn stabilize_folder(frames: &Path, out: &Path, extra: &[&str]) -> Output {
    amc_stabilize(
        &[
            frames.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--downsample",
            "1",
            "--output",
            "processing",
            "--frames",
            "--fps",
            "30",
        ],
        extra,
    )
}

#[test]
fn rolling_shutter_readout_reaches_the_stabilizer_and_a_bad_one_is_an_error() {
    let dir = std::env::temp_dir().join(format!("embodied-amc-rs-{}", std::process::id()));
    let frames = shifted_frames(&dir);
    let run_with =
        |ms: &str, out: &Path| stabilize_folder(&frames, out, &["--rolling-shutter-ms", ms]);
    let out_dir = dir.join("out");
    let json = results_json(&run_with("8", &out_dir), &out_dir);
    assert_eq!(json["params"]["rolling_shutter_readout_s"], 0.008);
    let tum = std::fs::read_to_string(out_dir.join("orientation_tum.txt")).unwrap();
    assert_eq!(tum.lines().count(), 12);
    // Gyroflow's rolling-shutter correction reads the readout time (ms, top to bottom).
    let gcsv = std::fs::read_to_string(out_dir.join("frames_in.gcsv")).unwrap();
    assert!(
        gcsv.contains("\nframe_readout_time,8.000\nframe_readout_direction,0\n"),
        "{gcsv}"
    );
    // 50 ms is longer than a frame at 30 fps.
    let bad = run_with("50", &dir.join("bad"));
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success());
    assert!(
        stderr
            .contains("--rolling-shutter-ms 50 ms is longer than a frame at 30.00 fps (33.33 ms)"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_input_that_does_not_exist_is_named_in_the_error() {
    let dir = std::env::temp_dir().join(format!("embodied-amc-missing-{}", std::process::id()));
    let missing = dir.join("no_such_video.mp4");
    let out = amc_stabilize(
        &[
            missing.to_str().unwrap(),
            "-o",
            dir.join("out").to_str().unwrap(),
        ],
        &[],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    // Said as it is, not as a missing ffprobe or an unreadable video.
    assert!(
        stderr.contains("no_such_video.mp4 does not exist"),
        "{stderr}"
    );
    assert!(!stderr.contains("ffprobe"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_output_named_like_a_video_file_is_refused_before_anything_is_written() {
    let dir = std::env::temp_dir().join(format!("embodied-amc-out-{}", std::process::id()));
    let frames = shifted_frames(&dir);
    let file_like = dir.join("stable.mp4");
    let out = amc_stabilize(
        &[frames.to_str().unwrap(), "-o", file_like.to_str().unwrap()],
        &[],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("names the output folder"), "{stderr}");
    assert!(
        stderr.contains("-o ") && stderr.contains("stable "),
        "{stderr}"
    );
    assert!(!file_like.exists(), "no folder named stable.mp4");
    // An existing folder of that name is taken as it is.
    std::fs::create_dir_all(&file_like).unwrap();
    let ok = stabilize_folder(&frames, &file_like, &[]);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(file_like.join("results.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_input_that_breaks_off_keeps_the_frames_before_it() {
    let dir = std::env::temp_dir().join(format!("embodied-amc-break-{}", std::process::id()));
    let frames = shifted_frames(&dir);
    // A 13th frame of another size: a camera that switched mode, a stray file.
    image::RgbImage::new(150, 96)
        .save(frames.join("f012.png"))
        .unwrap();
    let out_dir = dir.join("out");
    let out = stabilize_folder(&frames, &out_dir, &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("frame 12 is 150 x 96, the first was 160 x 96"),
        "{stderr}"
    );
    // Everything before the break is written.
    let tum = std::fs::read_to_string(out_dir.join("orientation_tum.txt")).unwrap();
    assert_eq!(tum.lines().count(), 12);
    assert_eq!(
        std::fs::read_dir(out_dir.join("frames")).unwrap().count(),
        12
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("results.json")).unwrap())
            .unwrap();
    assert_eq!(json["frames"], 12);
    assert!(json["stopped_early"].as_str().unwrap().contains("frame 12"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn real_input_folder_writes_video_tum_and_gcsv() {
    // A folder of frames from the synthetic run's camera would need the renderer; a
    // shifted texture is enough for the readers and writers (pinhole, default FOV).
    let dir = std::env::temp_dir().join(format!("embodied-amc-in-{}", std::process::id()));
    let frames = shifted_frames(&dir);
    let out_dir = dir.join("out");
    let out = stabilize_folder(&frames, &out_dir, &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("no --intrinsics"), "{stderr}");
    let tum = std::fs::read_to_string(out_dir.join("orientation_tum.txt")).unwrap();
    assert_eq!(tum.lines().count(), 12);
    let gcsv = std::fs::read_to_string(out_dir.join("frames_in.gcsv")).unwrap();
    let mut lines = gcsv.lines();
    assert_eq!(lines.next(), Some("GYROFLOW IMU LOG"));
    assert!(
        !gcsv.contains("frame_readout_time"),
        "global shutter: {gcsv}"
    );
    assert!(gcsv.contains("\nt,gx,gy,gz\n"));
    // One angular velocity per consecutive pair; the image moves only sideways, so the
    // rotation is about the camera y axis (gy dominates).
    let rows: Vec<Vec<f64>> = gcsv
        .lines()
        .skip_while(|l| *l != "t,gx,gy,gz")
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 11);
    let sum = |k: usize| rows.iter().map(|r| r[k].abs()).sum::<f64>();
    assert!(sum(2) > 3.0 * (sum(1) + sum(3)), "{rows:?}");
    let n_frames = std::fs::read_dir(out_dir.join("frames")).unwrap().count();
    assert_eq!(n_frames, 12);
    let json = results_json(&out, &out_dir);
    assert_eq!(json["frames"], 12);
    assert_eq!(json["camera_assumed"], true);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mcap_image_topic_is_read_at_its_stamped_rate() {
    use embodied_core::image::RgbImage;
    use hal::mcap_log::{McapRecorder, RecorderOptions};
    use hal::msg::{FrameImage, ImageFrame, Message};
    let dir = std::env::temp_dir().join(format!("embodied-amc-mcap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("shaky.mcap");
    let tex = embodied_core_texture(400, 240);
    let mut rec = McapRecorder::create(&path, RecorderOptions::default()).unwrap();
    for i in 0..10i64 {
        let dy = (i as f64 * 1.3).sin() * 2.0;
        let img = RgbImage::from_fn(128, 72, |x, y| {
            let v = tex[((y as f64 + 80.0 + dy) as usize) * 400 + x + 120];
            [v, 255 - v, v / 3]
        })
        .unwrap();
        let frame = ImageFrame {
            stamp_ns: i * 40_000_000,
            camera_id: "cam0".into(),
            image: FrameImage::Rgb(img),
        };
        rec.write("/cam0/image_raw", &Message::Image(frame))
            .unwrap();
    }
    rec.finish().unwrap();
    let out_dir = dir.join("out");
    let out = amc_stabilize(
        &[
            path.to_str().unwrap(),
            "-o",
            out_dir.to_str().unwrap(),
            "--downsample",
            "1",
            "--output",
            "processing",
            "--frames",
            "--mode",
            "saccade",
        ],
        &[],
    );
    let json = results_json(&out, &out_dir);
    assert_eq!(json["frames"], 10);
    // 40 ms between stamps.
    assert!(
        (json["fps"].as_f64().unwrap() - 25.0).abs() < 1e-6,
        "{json}"
    );
    assert_eq!(json["sequences"][1]["mode"], "sacc");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A smooth random texture (bytes), deterministic.
fn embodied_core_texture(w: usize, h: usize) -> Vec<u8> {
    let mut v = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            let (xf, yf) = (x as f64, y as f64);
            let s = (xf * 0.21).sin() * (yf * 0.17).cos()
                + (xf * 0.05 + yf * 0.08).sin()
                + 0.5 * ((xf * 0.37 - yf * 0.29).sin());
            v[y * w + x] = (128.0 + 50.0 * s).clamp(0.0, 255.0) as u8;
        }
    }
    v
}

/// A fisheye user's path end to end: frames of a Kannala–Brandt camera (ROS camera_info,
/// `distortion_model: equidistant`) turning about its y axis by a known 0.4° per frame,
/// stabilized at full resolution (the lens projection at 320 x 192) from the estimate at
/// 160 x 96: the TUM orientations' angles follow the true turn, and every output frame is
/// written.
#[test]
fn fisheye_camera_info_input_follows_a_known_turn() {
    use amc_stabilize::synth::RotationWorld;
    use embodied_core::camera::{Camera, KannalaBrandt};
    use nalgebra::{Rotation3, UnitQuaternion, Vector3};

    let dir = std::env::temp_dir().join(format!("embodied-amc-fe-{}", std::process::id()));
    let frames = dir.join("fisheye_in");
    std::fs::create_dir_all(&frames).unwrap();
    let (w, h) = (320usize, 192usize);
    let (f, cx, cy, k) = (150.0, 159.5, 95.5, [0.02, -0.005, 0.001, 0.0]);
    let cam = Camera::new(w, h, KannalaBrandt::new(f, f, cx, cy, k).unwrap()).unwrap();
    // The texture covers +-76 degrees horizontally, beyond the lens's corners plus the turn,
    // magnified 2.5x (smooth, so that bilinear resampling is accurate).
    let world = RotationWorld::new(480, 240, 60.0, 4).unwrap();
    let step = 0.4f64.to_radians();
    let n = 12;
    for i in 0..n {
        let r = Rotation3::from_axis_angle(&Vector3::y_axis(), step * i as f64);
        let img = world.render(&cam, &r).unwrap();
        let rgb = image::RgbImage::from_fn(w as u32, h as u32, |x, y| {
            image::Rgb(img[(x as usize, y as usize)])
        });
        rgb.save(frames.join(format!("f{i:03}.png"))).unwrap();
    }
    let yaml = dir.join("camera_info.yaml");
    std::fs::write(
        &yaml,
        format!(
            "image_width: {w}\nimage_height: {h}\ncamera_name: fisheye\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [{f}, 0.0, {cx}, 0.0, {f}, {cy}, 0.0, 0.0, 1.0]\ndistortion_model: equidistant\ndistortion_coefficients:\n  rows: 1\n  cols: 4\n  data: [{}, {}, {}, {}]\n",
            k[0], k[1], k[2], k[3]
        ),
    )
    .unwrap();
    let out_dir = dir.join("out");
    let out = amc_stabilize(
        &[
            frames.to_str().unwrap(),
            "-o",
            out_dir.to_str().unwrap(),
            "--intrinsics",
            yaml.to_str().unwrap(),
            "--downsample",
            "2",
            "--frames",
            "--fps",
            "30",
        ],
        &[],
    );
    let json = results_json(&out, &out_dir);
    assert_eq!(json["camera_assumed"], false);
    // TUM rows: t tx ty tz qx qy qz qw; the rotation's angle does not depend on whether
    // the file holds R_0i or its inverse.
    let tum = std::fs::read_to_string(out_dir.join("orientation_tum.txt")).unwrap();
    let rows: Vec<Vec<f64>> = tum
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), n);
    let mut worst = 0.0f64;
    for (i, r) in rows.iter().enumerate() {
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(r[7], r[4], r[5], r[6]));
        let truth = step * i as f64;
        worst = worst.max((q.angle() - truth).abs().to_degrees());
        if i > 0 {
            let axis = q.axis().unwrap();
            assert!(axis.y.abs() > 0.99, "frame {i}: axis {axis:?}");
        }
    }
    eprintln!("fisheye CLI: worst angle error {worst:.4} deg over {n} frames");
    assert!(worst < 0.03, "angle error {worst} deg");
    let written = std::fs::read_dir(out_dir.join("frames")).unwrap().count();
    assert_eq!(written, n);
    // The first output frame (view = identity, one frame averaged) against the output
    // pinhole view rendered directly from the texture: the full-resolution lens
    // projection through the command line.
    let params = amc_stabilize::StabilizerParams {
        downsample: 2,
        output: amc_stabilize::OutputSize::Full,
        ..amc_stabilize::StabilizerParams::default()
    };
    let stab = amc_stabilize::Stabilizer::new(cam, 30.0, params).unwrap();
    let (ow, oh) = stab.output_size();
    let ideal = world
        .render(
            &Camera::new(ow, oh, *stab.output_camera()).unwrap(),
            &Rotation3::identity(),
        )
        .unwrap();
    let got = image::open(out_dir.join("frames").join("frame_000000.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(got.dimensions(), (ow as u32, oh as u32));
    let mut sum2 = 0.0;
    for (x, y, p) in got.enumerate_pixels() {
        let d = f64::from(p[0]) - f64::from(ideal[(x as usize, y as usize)][0]);
        sum2 += d * d;
    }
    let rms = (sum2 / (ow * oh) as f64).sqrt();
    eprintln!("fisheye CLI: first frame vs the ideal pinhole view, RMS {rms:.2} grey levels");
    assert!(rms < 2.0, "RMS {rms}");
    let _ = std::fs::remove_dir_all(&dir);
}
