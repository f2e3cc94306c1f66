//! End-to-end tests of the `lk-track` binary: image pairs with a known warp written as PNG,
//! the binary run on them, its JSON checked against the truth.

use std::path::{Path, PathBuf};

use embodied_core::image::{GrayImage, save_gray};
use embodied_core::texture::natural_texture;

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("embodied-lk-track-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `B(u) = T(W^-1(u))` for an affine W(x) = M x + t, by bilinear sampling of T.
fn warp_affine(t: &GrayImage, m: [[f64; 2]; 2], tr: [f64; 2]) -> GrayImage {
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    let inv = [
        [m[1][1] / det, -m[0][1] / det],
        [-m[1][0] / det, m[0][0] / det],
    ];
    GrayImage::from_fn(t.width(), t.height(), |u, v| {
        let (du, dv) = (u as f64 - tr[0], v as f64 - tr[1]);
        let x = inv[0][0] * du + inv[0][1] * dv;
        let y = inv[1][0] * du + inv[1][1] * dv;
        t.sample_bilinear(x as f32, y as f32).unwrap_or(0.5)
    })
    .unwrap()
}

/// `lk-track ARGS`: success, the JSON printed (null when none), stderr.
fn run(args: &[&str]) -> (bool, serde_json::Value, String) {
    let r = super::run(env!("CARGO_BIN_EXE_lk-track"), args);
    let json = serde_json::from_str(&r.stdout).unwrap_or(serde_json::Value::Null);
    (r.code == Some(0), json, r.stderr)
}

fn write_pair(dir: &Path, m: [[f64; 2]; 2], tr: [f64; 2]) -> (String, String) {
    // A smooth-ish texture: the average of 2x2 blocks of a larger one keeps detail at the
    // pixel scale while limiting aliasing of the dead-leaves edges.
    let big = natural_texture(400, 400, 11).unwrap();
    let t = big.downsample_box(2).unwrap();
    let b = warp_affine(&t, m, tr);
    let (ta, tb) = (dir.join("a.png"), dir.join("b.png"));
    save_gray(&ta, &t).unwrap();
    save_gray(&tb, &b).unwrap();
    (ta.display().to_string(), tb.display().to_string())
}

fn corners_truth(rect: [f64; 4], m: [[f64; 2]; 2], tr: [f64; 2]) -> Vec<[f64; 2]> {
    let [x, y, w, h] = rect;
    [(x, y), (x + w, y), (x + w, y + h), (x, y + h)]
        .iter()
        .map(|&(px, py)| {
            [
                m[0][0] * px + m[0][1] * py + tr[0],
                m[1][0] * px + m[1][1] * py + tr[1],
            ]
        })
        .collect()
}

fn corner_rms(json: &serde_json::Value, truth: &[[f64; 2]]) -> f64 {
    let corners = json["corners"].as_array().expect("corners array");
    assert_eq!(corners.len(), 4);
    let mut s = 0.0;
    for (c, t) in corners.iter().zip(truth) {
        let (x, y) = (c[0].as_f64().unwrap(), c[1].as_f64().unwrap());
        s += (x - t[0]).powi(2) + (y - t[1]).powi(2);
    }
    (s / 4.0).sqrt()
}

#[test]
fn affine_pair_is_recovered_with_the_documented_json() {
    let dir = temp_dir("affine");
    let m = [[1.02, 0.01], [-0.015, 0.99]];
    let tr = [1.3, -0.8];
    let (a, b) = write_pair(&dir, m, tr);
    let (ok, json, stderr) = run(&[
        "--warp",
        "affine",
        "--template",
        &a,
        "--image",
        &b,
        "--rect",
        "50,50,100,100",
        "--pixels",
        "4000",
    ]);
    assert!(ok, "{stderr}");
    for key in [
        "warp",
        "params",
        "corners",
        "status",
        "iterations",
        "rms",
        "last_step_px",
        "valid_fraction",
        "micros",
    ] {
        assert!(json.get(key).is_some(), "missing {key} in {json}");
    }
    assert_eq!(json["warp"], "affine");
    assert_eq!(json["status"], "converged", "{json}");
    // Converged by the step tolerance (2e-3 px), not by a stalled line search: no note.
    assert!(json["last_step_px"].as_f64().unwrap() < 0.02, "{json}");
    assert!(!stderr.contains("short of the minimum"), "{stderr}");
    assert_eq!(json["params"].as_array().unwrap().len(), 6);
    let err = corner_rms(&json, &corners_truth([50.0, 50.0, 100.0, 100.0], m, tr));
    assert!(err < 0.1, "corner RMS {err} px: {json}");
}

#[test]
fn translation_and_homography_pairs_are_recovered() {
    let dir = temp_dir("trans-homog");
    let m = [[1.0, 0.0], [0.0, 1.0]];
    let tr = [2.4, 1.7];
    let (a, b) = write_pair(&dir, m, tr);
    let truth = corners_truth([60.0, 60.0, 40.0, 40.0], m, tr);
    for warp in ["translation", "homography"] {
        let (ok, json, stderr) = run(&[
            "--warp",
            warp,
            "--template",
            &a,
            "--image",
            &b,
            "--rect",
            "60,60,40,40",
        ]);
        assert!(ok, "{warp}: {stderr}");
        let err = corner_rms(&json, &truth);
        assert!(err < 0.1, "{warp}: corner RMS {err} px: {json}");
    }
}

/// An 11 px shift is outside the single-level basin on this texture and inside that of a
/// 4-level pyramid (x16 coarser at the top: 0.7 px there).
#[test]
fn pyramid_recovers_a_shift_beyond_the_single_level_basin() {
    let dir = temp_dir("pyramid");
    let m = [[1.0, 0.0], [0.0, 1.0]];
    let tr = [9.0, -7.0];
    let (a, b) = write_pair(&dir, m, tr);
    let truth = corners_truth([60.0, 60.0, 60.0, 60.0], m, tr);
    let solve = |levels: &str| {
        let (ok, json, stderr) = run(&[
            "--warp",
            "translation",
            "--template",
            &a,
            "--image",
            &b,
            "--rect",
            "60,60,60,60",
            "--pyramid",
            levels,
        ]);
        assert!(ok, "{stderr}");
        corner_rms(&json, &truth)
    };
    let single = solve("1");
    assert!(
        single > 1.0,
        "the single level should not reach an 11 px shift: {single} px"
    );
    let pyramid = solve("4");
    assert!(pyramid < 0.1, "4-level pyramid corner RMS {pyramid} px");
}

#[test]
fn bad_input_gives_a_clear_error() {
    let dir = temp_dir("errors");
    let (a, b) = write_pair(&dir, [[1.0, 0.0], [0.0, 1.0]], [0.0, 0.0]);
    let missing = dir.join("nope.png").display().to_string();
    let affine = |extra: &[&str]| {
        let mut args = vec!["--warp", "affine", "--template", &a, "--image", &b];
        args.extend_from_slice(extra);
        args.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let cases: [(Vec<String>, &str); 5] = [
        (
            ["--warp", "affine", "--template", &missing, "--image", &b]
                .map(String::from)
                .to_vec(),
            "nope.png",
        ),
        (
            ["--warp", "rotation", "--template", &a, "--image", &b]
                .map(String::from)
                .to_vec(),
            "--fx",
        ),
        (affine(&["--rect", "190,190,50,50"]), "--rect"),
        (affine(&["--init", "1,2"]), "6 parameters"),
        (affine(&["--rect", "1,2,3"]), "x,y,w,h"),
    ];
    for (args, phrase) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let (ok, _, stderr) = run(&args);
        assert!(!ok && stderr.contains(phrase), "{args:?}: {stderr}");
    }
}
