//! The rolling-shutter rotation warp against independent truths: its Jacobian against
//! finite differences of the exact map, recovery of a known rotation and readout angular
//! velocity from an image rendered row by row by the exact rolling-shutter model (where
//! the rotation-only warp is measurably biased), the global-shutter re-rendering, and the
//! errors.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::f64::consts::PI;

use embodied_core::camera::Pinhole;
use embodied_core::image::GrayImage;
use embodied_core::so3;
use lk_tracker::synth::{self, Scene};
use lk_tracker::{
    Rect, RollingGeometry, RollingRotation, Rotation, RowTime, SolverParams, Tracker,
    TrackerParams, Warp,
};
use nalgebra::{Rotation3, Vector3};

const MARGIN: usize = 96;

fn camera() -> Pinhole {
    synth::rotation_camera().unwrap()
}

fn rows_geometry() -> RollingGeometry {
    RollingGeometry {
        camera: camera(),
        row_time: RowTime::rows(180).unwrap(),
    }
}

/// Readout times that are not a function of the row alone (as a fisheye's are): the
/// source row of pinhole pixel `(x, y)` bends with the radius, like a barrel-distorted
/// lens's.
fn bent_geometry() -> RollingGeometry {
    let (w, h) = (320usize, 180usize);
    let rows: Vec<f32> = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            let rho = ((x - 159.5).powi(2) + (y - 89.5).powi(2)) / (160.0 * 160.0);
            89.5 + (y - 89.5) * (1.0 - 0.25 * rho)
        })
        .collect();
    let row_time = RowTime::from_source_rows(&camera(), w, h, &rows, h).unwrap();
    assert!(
        row_time.fit_error() * 180.0 < 1e-3,
        "{}",
        row_time.fit_error()
    );
    RollingGeometry {
        camera: camera(),
        row_time,
    }
}

/// The exact rolling-shutter image of `scene`: pixel `p` of row time `s(p)` sees the ray
/// `R^T exp(s w) K^-1 p` of the global-shutter template (no implicit equation: each image
/// pixel's own time is known).
fn render_rolling(
    scene_base: &GrayImage,
    geometry: &RollingGeometry,
    r: &Rotation3<f64>,
    omega: &Vector3<f64>,
) -> GrayImage {
    let k = geometry.camera.k_matrix();
    let k_inv = geometry.camera.k_inv_matrix();
    let m = MARGIN as f64;
    GrayImage::from_fn(320, 180, |x, y| {
        let (xf, yf) = (x as f64, y as f64);
        let s = geometry.row_time.at(xf, yf);
        let d = r.inverse() * so3::exp(&(s * omega)) * (k_inv * Vector3::new(xf, yf, 1.0));
        let q = k * d;
        scene_base
            .sample_bilinear((q.x / q.z + m) as f32, (q.y / q.z + m) as f32)
            .unwrap_or(0.5)
    })
    .unwrap()
}

/// The scene's texture with its margins (the base) and the global-shutter template cut
/// from it (template pixel `x` = base pixel `x + MARGIN`).
fn scene_base(seed: u64) -> (GrayImage, GrayImage) {
    let (w, h) = (320 + 2 * MARGIN, 180 + 2 * MARGIN);
    let tex = embodied_core::texture::natural_texture(w, h, seed).unwrap();
    let base = synth::gaussian_blur(&tex, synth::DEFAULT_PSF_SIGMA).unwrap();
    let template = Scene::from_base(base.clone(), MARGIN)
        .unwrap()
        .template()
        .clone();
    (base, template)
}

fn angle_deg(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    (a.inverse() * b).angle().to_degrees()
}

#[test]
fn jacobian_matches_finite_differences_of_the_exact_map() {
    for geometry in [rows_geometry(), bent_geometry()] {
        let id = RollingRotation::identity(&geometry);
        for &(x, y) in &[(10.0, 12.0), (160.0, 90.0), (300.0, 170.0), (75.5, 140.25)] {
            let j = id.d_warp_d_params_at_identity(x, y);
            for i in 0..6 {
                let eps = 1e-6;
                let mut p = [0.0; 6];
                p[i] = eps;
                let a = RollingRotation::from_params(&geometry, &p)
                    .unwrap()
                    .apply_f64(x, y);
                p[i] = -eps;
                let b = RollingRotation::from_params(&geometry, &p)
                    .unwrap()
                    .apply_f64(x, y);
                let num = [(a.0 - b.0) / (2.0 * eps), (a.1 - b.1) / (2.0 * eps)];
                for (row, n) in num.iter().enumerate() {
                    let err = (j[(row, i)] - n).abs();
                    assert!(
                        err < 1e-4 * (1.0 + n.abs()),
                        "param {i} row {row} at ({x}, {y}): analytic {} numeric {n}",
                        j[(row, i)]
                    );
                }
            }
        }
    }
}

#[test]
fn f32_map_agrees_with_the_exact_map() {
    // The per-pixel map is a series in the readout rotation, exact to second order: its
    // difference from the exact map must be small at 0.045 rad per readout (320 deg/s at
    // 8 ms) and shrink like the cube of the rate. The frame's corners (which land outside
    // the image, |s| up to 0.6) are the worst case.
    let max_error = |scale: f64| {
        let w = RollingRotation::new(
            bent_geometry(),
            so3::exp(&Vector3::new(0.02, -0.03, 0.05)),
            Vector3::new(0.03, -0.02, 0.025) * scale,
        )
        .unwrap();
        let mut worst = 0.0f64;
        for &(x, y) in &[
            (0.0, 0.0),
            (319.0, 0.0),
            (160.0, 90.0),
            (5.0, 179.0),
            (300.0, 170.0),
        ] {
            let (u, v) = w.apply(x as f32, y as f32);
            let (ue, ve) = w.apply_f64(x, y);
            worst = worst.max((f64::from(u) - ue).hypot(f64::from(v) - ve));
        }
        worst
    };
    let (full, half) = (max_error(1.0), max_error(0.5));
    eprintln!("f32 map vs exact: {full:.5} px at 0.045 rad per readout, {half:.5} px at half");
    assert!(full < 0.015, "{full} px");
    assert!(half < full / 5.0, "third order: {half} vs {full} px");
}

#[test]
fn recovers_rotation_and_readout_velocity_where_the_rotation_warp_is_biased() {
    let (base, template) = scene_base(5);
    for (geometry, name) in [(rows_geometry(), "rows"), (bent_geometry(), "bent")] {
        // 2 degrees about a tilted axis; 0.025 rad per readout = 180 deg/s at 8 ms.
        let r = so3::exp(&(Vector3::new(0.3, -0.8, 0.5).normalize() * 2.0f64.to_radians()));
        let omega = Vector3::new(0.6, 0.7, -0.4).normalize() * 0.025;
        let image = render_rolling(&base, &geometry, &r, &omega);
        let rect = Rect::new(0, 0, 320, 180);
        let params = TrackerParams {
            solver: SolverParams::default(),
            pyramid_levels: 3,
            reset_every: None,
            finest_selection: None,
        };
        let mut rolling =
            Tracker::<RollingRotation>::new(&template, rect, geometry.clone(), params.clone())
                .unwrap();
        let (w, info) = rolling.track(&image).unwrap();
        assert!(info.status.is_usable(), "{name}: {:?}", info.status);
        let rot_err = angle_deg(w.rotation(), &r);
        let omega_err = (w.omega_per_readout() - omega).norm() / omega.norm();
        let mut global = Tracker::<Rotation>::new(&template, rect, camera(), params).unwrap();
        let (g, _) = global.track(&image).unwrap();
        let global_err = angle_deg(g.rotation(), &r);
        eprintln!(
            "{name}: rolling rotation error {rot_err:.5} deg, omega error {:.2} %; rotation-only error {global_err:.5} deg",
            100.0 * omega_err
        );
        assert!(rot_err < 0.005, "{name}: rotation error {rot_err} deg");
        assert!(omega_err < 0.03, "{name}: omega error {omega_err}");
        assert!(
            global_err > 5.0 * rot_err,
            "{name}: the rotation-only warp should be biased by the readout (got {global_err} vs {rot_err})"
        );
    }
}

#[test]
fn global_shutter_rendering_undoes_the_readout() {
    let (base, template) = scene_base(9);
    let geometry = bent_geometry();
    let omega = Vector3::new(-0.2, 0.9, 0.3).normalize() * 0.03;
    // R = I: the rolling frame of the template's own pose.
    let rolling = render_rolling(&base, &geometry, &Rotation3::identity(), &omega);
    let mut fixed = GrayImage::new(1, 1, 0.0).unwrap();
    geometry
        .global_shutter_into(&rolling, &omega, &mut fixed)
        .unwrap();
    // Compare inside a border the readout may move pixels across (~ f |w| / 2 = 2.4 px).
    let rms = |a: &GrayImage| {
        let mut s = 0.0;
        let mut n = 0.0;
        for y in 8..172 {
            for x in 8..312 {
                let d = f64::from(a.get(x, y).unwrap() - template.get(x, y).unwrap());
                s += d * d;
                n += 1.0;
            }
        }
        (s / n).sqrt()
    };
    let (before, after) = (rms(&rolling), rms(&fixed));
    eprintln!("RMS against the global-shutter frame: rolling {before:.4}, re-rendered {after:.4}");
    assert!(
        after < 0.25 * before,
        "re-rendering should remove the readout: {after} vs {before}"
    );
}

#[test]
fn pyramid_scaling_keeps_the_map() {
    // Level l of a level-0 warp: x_l = f x_0, so W_l(f x) = f W_0(x).
    for geometry in [rows_geometry(), bent_geometry()] {
        let w = RollingRotation::new(
            geometry,
            so3::exp(&Vector3::new(0.01, 0.02, -0.03)),
            Vector3::new(0.02, 0.01, 0.03),
        )
        .unwrap();
        let f = 0.25;
        let wl = w.scaled(f).unwrap();
        for &(x, y) in &[(30.0, 20.0), (200.0, 150.0)] {
            let (u0, v0) = w.apply_f64(x, y);
            let (ul, vl) = wl.apply_f64(f * x, f * y);
            assert!(
                (ul - f * u0).abs() < 1e-3 && (vl - f * v0).abs() < 1e-3,
                "({ul}, {vl}) vs ({}, {})",
                f * u0,
                f * v0
            );
        }
    }
}

#[test]
fn increments_converge_to_the_composed_map() {
    // W o W(d)^-1 (x) for a small increment d: the updated warp's map at x equals the old
    // warp at the point W(.; d) sends to x (found by fixed-point iteration), to second
    // order in d.
    let geometry = rows_geometry();
    let w = RollingRotation::new(
        geometry.clone(),
        so3::exp(&Vector3::new(0.02, -0.01, 0.04)),
        Vector3::new(0.02, -0.015, 0.01),
    )
    .unwrap();
    let d = [1e-4, -2e-4, 1.5e-4, 2e-4, 1e-4, -3e-4];
    let inc = RollingRotation::from_params(&geometry, &d).unwrap();
    let mut updated = w.clone();
    updated.compose_inverse_increment(&d).unwrap();
    for &(x, y) in &[(40.0, 30.0), (160.0, 90.0), (290.0, 160.0)] {
        // y0 with inc(y0) = (x, y).
        let (mut a, mut b) = (x, y);
        for _ in 0..50 {
            let (u, v) = inc.apply_f64(a, b);
            a -= u - x;
            b -= v - y;
        }
        let want = w.apply_f64(a, b);
        let got = updated.apply_f64(x, y);
        let err = ((want.0 - got.0).powi(2) + (want.1 - got.1).powi(2)).sqrt();
        // The increment moves points by ~0.05 px; first-order exactness leaves ~1e-3 of it.
        assert!(err < 2e-3, "({x}, {y}): {err} px");
    }
}

#[test]
fn errors_are_typed() {
    let g = rows_geometry();
    assert!(RollingRotation::from_params(&g, &[0.0; 3]).is_err());
    assert!(RollingRotation::from_params(&g, &[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]).is_err());
    let w = RollingRotation::new(
        g.clone(),
        Rotation3::identity(),
        Vector3::new(0.0, 0.01, 0.0),
    )
    .unwrap();
    assert!(w.inverse().is_err(), "no inverse of this form");
    assert!(w.to_matrix().is_none());
    let w0 = RollingRotation::new(
        g,
        Rotation3::from_euler_angles(0.0, PI / 90.0, 0.0),
        Vector3::zeros(),
    )
    .unwrap();
    assert!(w0.inverse().is_ok());
    assert!(RowTime::rows(0).is_err());
    assert!(RowTime::from_source_rows(&camera(), 4, 4, &[0.0; 15], 4).is_err());
    let mut solver_geometry = rows_geometry();
    solver_geometry.row_time = RowTime::rows(90).unwrap();
    assert!(
        RollingRotation::identity(&rows_geometry())
            .compose(&RollingRotation::identity(&solver_geometry))
            .is_err()
    );
}

#[test]
fn row_time_polynomial_fits_a_fisheye_undistortion() {
    use embodied_core::camera::{Camera, KannalaBrandt, UndistortMap};
    // The synthetic benchmark's lens at the processing resolution (153 deg diagonal).
    let fe = KannalaBrandt::new(140.0, 140.0, 159.5, 89.5, [-0.01, 0.0, 0.0, 0.0]).unwrap();
    let source = Camera::new(320, 180, fe).unwrap();
    let target = Camera::new(320, 180, Pinhole::new(140.0, 140.0, 159.5, 89.5).unwrap()).unwrap();
    let map = UndistortMap::new(&source, &target, None).unwrap();
    let rows = map.planes().1;
    let rt = RowTime::from_source_rows(
        &Pinhole::new(140.0, 140.0, 159.5, 89.5).unwrap(),
        320,
        180,
        rows,
        180,
    )
    .unwrap();
    let err_rows = rt.fit_error() * 180.0;
    eprintln!("row-time fit error {err_rows:.4} rows");
    assert!(err_rows < 0.02, "fit error {err_rows} rows");
    // Independently: the times at a few pixels from the exact projection.
    for &(x, y) in &[(0.0, 0.0), (319.0, 179.0), (40.0, 150.0), (160.0, 10.0)] {
        let ray = target.unproject(&nalgebra::Vector2::new(x, y)).unwrap();
        let p = source.project(&ray).unwrap();
        let want = (p.y - 89.5) / 180.0;
        assert!(
            (rt.at(x, y) - want).abs() * 180.0 < 0.02,
            "({x}, {y}): {} vs {want}",
            rt.at(x, y)
        );
    }
}
