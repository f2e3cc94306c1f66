//! Unit tests of the calibration readers: each format read against the values written in it.

use super::*;

fn calibration(distortion: Distortion) -> Calibration {
    Calibration {
        width: 64,
        height: 48,
        fx: 50.0,
        fy: 52.0,
        cx: 31.5,
        cy: 23.5,
        distortion,
        name: None,
        body_from_camera: None,
    }
}

#[test]
fn a_pinhole_needs_no_undistortion() {
    let (p, map) = calibration(Distortion::None).undistorted_pinhole().unwrap();
    assert_eq!((p.fx(), p.fy(), p.cx(), p.cy()), (50.0, 52.0, 31.5, 23.5));
    assert!(map.is_none());
}

#[test]
fn the_undistortion_map_follows_the_radial_model() {
    // k1 only: a target pixel's normalized point (x, y) is seen at
    // (fx x (1 + k1 r^2) + cx, fy y (1 + k1 r^2) + cy) in the distorted image.
    let k1 = -0.1;
    let c = calibration(Distortion::PlumbBob(vec![k1, 0.0, 0.0, 0.0]));
    let (p, map) = c.undistorted_pinhole().unwrap();
    let map = map.unwrap();
    assert_eq!((map.width(), map.height()), (64, 48));
    assert_eq!(p.fx(), 50.0);
    for (u, v) in [(31usize, 23usize), (5, 7), (60, 40)] {
        let x = (u as f64 - c.cx) / c.fx;
        let y = (v as f64 - c.cy) / c.fy;
        let s = 1.0 + k1 * (x * x + y * y);
        let got = map.get(u, v).unwrap();
        assert!(
            (f64::from(got[0]) - (c.fx * x * s + c.cx)).abs() < 1e-3,
            "{got:?}"
        );
        assert!(
            (f64::from(got[1]) - (c.fy * y * s + c.cy)).abs() < 1e-3,
            "{got:?}"
        );
    }
}

#[test]
fn camera_from_body_inverts_the_mounting_rotation() {
    let mut c = calibration(Distortion::None);
    assert_eq!(c.camera_from_body(), Rotation3::identity());
    // The camera turned 90 degrees about the body's z axis: the body's x axis is the
    // camera's -y axis.
    let mut t = Matrix4::identity();
    t.fixed_view_mut::<3, 3>(0, 0).copy_from(
        Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), std::f64::consts::FRAC_PI_2)
            .matrix(),
    );
    t[(0, 3)] = 0.5;
    c.body_from_camera = Some(t);
    let v = c.camera_from_body() * nalgebra::Vector3::x();
    assert!(
        (v - nalgebra::Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12,
        "{v}"
    );
}

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn camera_info_equidistant_becomes_kannala_brandt() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "cam.yaml",
        "image_width: 640\nimage_height: 480\ncamera_name: fisheye\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [300.0, 0.0, 320.5, 0.0, 301.0, 240.5, 0.0, 0.0, 1.0]\ndistortion_model: equidistant\ndistortion_coefficients:\n  rows: 1\n  cols: 4\n  data: [0.01, -0.002, 0.0003, 0]\n",
    );
    let c = read_camera_info(&p).unwrap();
    assert_eq!(
        (c.width, c.height, c.fx, c.fy, c.cx, c.cy),
        (640, 480, 300.0, 301.0, 320.5, 240.5)
    );
    assert_eq!(
        c.distortion,
        Distortion::Equidistant([0.01, -0.002, 0.0003, 0.0])
    );
    let cam = c.camera().unwrap();
    assert!(matches!(
        cam.model(),
        embodied_core::camera::CameraModel::KannalaBrandt(_)
    ));
    assert_eq!(c.name.as_deref(), Some("fisheye"));
}

fn camera_matrix_text(k: &str) -> String {
    format!(
        "image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [{k}]\n"
    )
}

#[test]
fn a_camera_matrix_that_is_not_one_or_out_of_range_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let ok = write(
        dir.path(),
        "ok.yaml",
        &camera_matrix_text("300, 0, 320, 0, 300, 240, 0, 0, 1"),
    );
    assert_eq!(read_calibration(&ok).unwrap().fx, 300.0);
    for (k, phrase) in [
        (
            "300, 0, 320, 0, 300, 240, 0, 0, 5",
            "instead of [0, 0, 0, 1]",
        ),
        ("1e308, 0, 320, 0, 300, 240, 0, 0, 1", "at most 1e7 px"),
        (
            "-300, 0, 320, 0, 300, 240, 0, 0, 1",
            "focal lengths must be above 0",
        ),
        (
            "300, 0, 320, 0, 300, .nan, 0, 0, 1",
            "principal point finite",
        ),
    ] {
        let p = write(dir.path(), "bad.yaml", &camera_matrix_text(k));
        let text = read_calibration(&p).unwrap_err().to_string();
        assert!(text.contains(phrase), "{k}: {text}");
    }
    // A EuRoC sensor.yaml is recognized by its keys, and checked the same way.
    let euroc = write(
        dir.path(),
        "sensor.yaml",
        "resolution: [752, 480]\nintrinsics: [458.654, 457.296, 367.215, 248.375]\ncamera_model: pinhole\n",
    );
    assert_eq!(read_calibration(&euroc).unwrap().width, 752);
    let huge = write(
        dir.path(),
        "sensor.yaml",
        "resolution: [752, 480]\nintrinsics: [1e308, 457.296, 367.215, 248.375]\n",
    );
    assert!(read_calibration(&huge).is_err());
}

/// The radial-tangential model of a camera, or a panic naming what it is instead.
fn radtan(cam: &Camera) -> RadTan {
    match cam.model() {
        embodied_core::camera::CameraModel::RadTan(m) => *m,
        other => panic!("radial-tangential expected, got {other:?}"),
    }
}

fn plumb_bob_text(model: &str, d: &str) -> String {
    let n = d.split(',').count();
    format!(
        "image_width: 640\nimage_height: 480\ncamera_name: narrow_stereo\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [520.5, 0, 321.25, 0, 518.75, 243.5, 0, 0, 1]\ndistortion_model: {model}\ndistortion_coefficients:\n  rows: 1\n  cols: {n}\n  data: [{d}]\nrectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\nprojection_matrix:\n  rows: 3\n  cols: 4\n  data: [520.5, 0, 321.25, 0, 0, 518.75, 243.5, 0, 0, 0, 1, 0]\n"
    )
}

#[test]
fn camera_info_plumb_bob_becomes_radtan_and_zero_is_pinhole() {
    let dir = tempfile::tempdir().unwrap();
    let d = "-0.28, 0.074, 0.00019, 1.76e-05, 0.012";
    let p = write(dir.path(), "a.yaml", &plumb_bob_text("plumb_bob", d));
    let c = read_camera_info(&p).unwrap();
    assert_eq!(
        c.distortion,
        Distortion::PlumbBob(vec![-0.28, 0.074, 0.00019, 1.76e-05, 0.012])
    );
    let cam = c.camera().unwrap();
    assert_eq!((cam.width(), cam.height()), (640, 480));
    let m = radtan(&cam);
    assert_eq!(
        (m.fx(), m.fy(), m.cx(), m.cy()),
        (520.5, 518.75, 321.25, 243.5)
    );
    assert_eq!(m.coefficients(), [-0.28, 0.074, 0.00019, 1.76e-05, 0.012]);
    assert_eq!(m.radial_coefficients(), [-0.28, 0.074, 0.012]);
    assert_eq!(m.tangential_coefficients(), [0.00019, 1.76e-05]);
    assert!(cam.model().as_pinhole().is_none());
    // The camera works: a pixel round trip in the image corner.
    let px = nalgebra::Vector2::new(2.0, 3.0);
    let back = cam.project(&cam.unproject(&px).unwrap()).unwrap();
    assert!((back - px).norm() <= 1e-9, "{back:?}");

    let p = write(
        dir.path(),
        "b.yaml",
        &plumb_bob_text("plumb_bob", "0, 0, 0, 0, 0"),
    );
    let cam = read_camera_info(&p).unwrap().camera().unwrap();
    assert!(cam.model().as_pinhole().is_some());
}

#[test]
fn rational_polynomial_is_radtan_only_without_its_denominator() {
    let dir = tempfile::tempdir().unwrap();
    // k4..k6 zero: the same model as plumb_bob.
    let p = write(
        dir.path(),
        "r0.yaml",
        &plumb_bob_text(
            "rational_polynomial",
            "-0.1, 0.01, 0.001, -0.002, 0.0, 0, 0, 0",
        ),
    );
    let cam = read_camera_info(&p).unwrap().camera().unwrap();
    assert_eq!(
        radtan(&cam).coefficients(),
        [-0.1, 0.01, 0.001, -0.002, 0.0]
    );
    // A non-zero k4..k6: a clear error naming the model and keeping the coefficients.
    let p = write(
        dir.path(),
        "r1.yaml",
        &plumb_bob_text(
            "rational_polynomial",
            "-0.1, 0.01, 0.001, -0.002, 0.0, 0.2, 0, 0",
        ),
    );
    let err = read_camera_info(&p).unwrap().camera().unwrap_err();
    assert!(
        matches!(err, Error::UnsupportedDistortion { ref model, ref coefficients }
            if model == "rational_polynomial" && coefficients.len() == 8),
        "{err}"
    );
    assert!(err.to_string().contains("rational_polynomial"), "{err}");
    // Thin-prism terms and odd counts are errors too.
    let p = write(
        dir.path(),
        "r2.yaml",
        &plumb_bob_text("plumb_bob", "-0.1, 0.01, 0, 0, 0, 0, 0, 0, 0.001, 0, 0, 0"),
    );
    let err = read_camera_info(&p).unwrap().camera().unwrap_err();
    assert!(err.to_string().contains("thin-prism"), "{err}");
    let p = write(
        dir.path(),
        "r3.yaml",
        &plumb_bob_text("plumb_bob", "-0.1, 0.01, 0"),
    );
    let err = read_camera_info(&p).unwrap().camera().unwrap_err();
    assert!(err.to_string().contains("3 coefficients"), "{err}");
}

#[test]
fn opencv_filestorage_with_five_coefficients_is_radtan() {
    let dir = tempfile::tempdir().unwrap();
    // What `cv::FileStorage` writes after `calibrateCamera`: no model key.
    let p = write(
        dir.path(),
        "cv5.yml",
        "%YAML:1.0\n---\nimage_width: 1280\nimage_height: 720\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 9.1e+02, 0., 6.4e+02, 0., 9.0e+02,\n       3.6e+02, 0., 0., 1. ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ -0.12, 0.03, 1.5e-03, -7.0e-04, -0.004 ]\n",
    );
    let c = read_calibration(&p).unwrap();
    assert_eq!(
        c.distortion,
        Distortion::PlumbBob(vec![-0.12, 0.03, 1.5e-03, -7.0e-04, -0.004])
    );
    let m = radtan(&c.camera().unwrap());
    assert_eq!(
        (m.fx(), m.fy(), m.cx(), m.cy()),
        (910.0, 900.0, 640.0, 360.0)
    );
    assert_eq!(m.coefficients(), [-0.12, 0.03, 1.5e-03, -7.0e-04, -0.004]);
}

#[test]
fn euroc_sensor_yaml_radial_tangential_is_radtan_with_k3_zero() {
    let dir = tempfile::tempdir().unwrap();
    // EuRoC MH_01 cam0/sensor.yaml.
    let p = write(
        dir.path(),
        "sensor.yaml",
        "sensor_type: camera\ncomment: VI-Sensor cam0 (MT9M034)\nT_BS:\n  cols: 4\n  rows: 4\n  data: [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975,\n         0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768,\n        -0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949,\n         0.0, 0.0, 0.0, 1.0]\nrate_hz: 20\nresolution: [752, 480]\ncamera_model: pinhole\nintrinsics: [458.654, 457.296, 367.215, 248.375] #fu, fv, cu, cv\ndistortion_model: radial-tangential\ndistortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n",
    );
    let c = read_euroc_sensor_yaml(&p).unwrap();
    assert_eq!(
        c.distortion,
        Distortion::PlumbBob(vec![-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05])
    );
    let cam = c.camera().unwrap();
    assert_eq!((cam.width(), cam.height()), (752, 480));
    let m = radtan(&cam);
    assert_eq!(
        (m.fx(), m.fy(), m.cx(), m.cy()),
        (458.654, 457.296, 367.215, 248.375)
    );
    assert_eq!(
        m.coefficients(),
        [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0.0]
    );
    // This lens does not fold: every pixel of the image unprojects.
    assert_eq!(m.r_max(), f64::INFINITY);
    for px in [[-0.5, -0.5], [751.5, 479.5], [367.215, 248.375]] {
        let px = nalgebra::Vector2::new(px[0], px[1]);
        let back = cam.project(&cam.unproject(&px).unwrap()).unwrap();
        assert!((back - px).norm() <= 1e-9, "{px:?} -> {back:?}");
    }
}

#[test]
fn opencv_filestorage_with_directive_and_tags_parses() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "cv.yml",
        "%YAML:1.0\n---\nimage_width: 1280\nimage_height: 720\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 6.5e+02, 0., 6.4e+02, 0., 6.5e+02,\n       3.6e+02, 0., 0., 1. ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 4\n   dt: d\n   data: [ 0.1, 0.01, -0.001, 0.0001 ]\ndistortion_model: equidistant\n",
    );
    let c = read_calibration(&p).unwrap();
    assert_eq!((c.fx, c.cx, c.cy), (650.0, 640.0, 360.0));
    assert_eq!(
        c.distortion,
        Distortion::Equidistant([0.1, 0.01, -0.001, 0.0001])
    );
    assert!(c.camera().is_ok());
}

#[test]
fn missing_keys_and_bad_yaml_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "x.yaml", "image_width: 4\n");
    let e = read_camera_info(&p).unwrap_err().to_string();
    assert!(e.contains("image_height"), "{e}");
    let p = write(dir.path(), "y.yaml", "a: [1, 2\n");
    assert!(matches!(read_camera_info(&p), Err(Error::Yaml { .. })));
    let p = write(
        dir.path(),
        "z.yaml",
        "image_width: 4\nimage_height: 3\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 2]\n",
    );
    assert!(
        read_camera_info(&p)
            .unwrap_err()
            .to_string()
            .contains("3 x 3")
    );
}
