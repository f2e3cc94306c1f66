//! Renderer tests: rendered plane corners vs the analytic projection (pinhole and
//! fisheye), noise determinism, rolling shutter and corrupted rows.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use embodied_core::camera::{Camera, KannalaBrandt, Pinhole};
use embodied_sim::{Plane, RenderParams, Renderer, Scene, Shutter, camera_looking_at};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector2, Vector3};

const W: usize = 120;
const H: usize = 90;

/// A white 1.0 x 0.8 m rectangle 2 m in front of a camera at the origin looking along
/// world +x, tilted 15 degrees and rolled 6 degrees, over black.
fn scene_and_pose() -> (Scene, Isometry3<f64>, Plane) {
    let world_from_camera = camera_looking_at(
        &Vector3::new(0.0, 0.0, 1.0),
        &Vector3::new(2.0, 0.0, 1.0),
        &Vector3::z(),
    )
    .unwrap();
    // The plane's frame: the camera's frame moved 2 m forward, then tilted and rolled.
    let camera_from_plane = Isometry3::from_parts(
        Translation3::new(0.05, -0.03, 2.0),
        UnitQuaternion::from_euler_angles(0.0, 15f64.to_radians(), 6f64.to_radians()),
    );
    let plane = Plane::flat(world_from_camera * camera_from_plane, 1.0, 0.8, [1.0; 3]).unwrap();
    let mut scene = Scene::new();
    scene.add_plane(plane.clone());
    (scene, world_from_camera, plane)
}

/// The sub-pixel position where a row (or column) of coverage values crosses the edge,
/// from the coverage sum over `[a, b]`: `inside_high` when the inside lies at larger
/// coordinates.
fn edge_crossing(values: &[f32], a: usize, inside_high: bool) -> f64 {
    let sum: f64 = values.iter().map(|&c| f64::from(c)).sum();
    let n = values.len() as f64;
    if inside_high {
        a as f64 - 0.5 + (n - sum)
    } else {
        a as f64 - 0.5 + sum
    }
}

/// Least-squares line `x = p0 + p1 (y - y0)` (or quadratic, `quad`) through points.
fn fit(points: &[(f64, f64)], y0: f64, quad: bool) -> Vec<f64> {
    let k = if quad { 3 } else { 2 };
    let mut ata = nalgebra::DMatrix::<f64>::zeros(k, k);
    let mut atb = nalgebra::DVector::<f64>::zeros(k);
    for &(y, x) in points {
        let d = y - y0;
        let row: Vec<f64> = (0..k).map(|i| d.powi(i as i32)).collect();
        for i in 0..k {
            atb[i] += row[i] * x;
            for j in 0..k {
                ata[(i, j)] += row[i] * row[j];
            }
        }
    }
    let sol = ata.lu().solve(&atb).unwrap();
    sol.iter().copied().collect()
}

fn eval(p: &[f64], y0: f64, y: f64) -> f64 {
    p.iter()
        .enumerate()
        .map(|(i, c)| c * (y - y0).powi(i as i32))
        .sum()
}

/// Measures the image corner nearest `guess` from the two edges leaving it toward
/// `next_a` and `next_b` (one near-vertical, one near-horizontal), `centre` inside.
fn measure_corner(
    img: &embodied_core::image::GrayImage,
    guess: Vector2<f64>,
    neighbours: [Vector2<f64>; 2],
    centre: Vector2<f64>,
    quad: bool,
) -> Vector2<f64> {
    let mut vertical = None; // x as a function of y
    let mut horizontal = None; // y as a function of x
    for n in neighbours {
        let d = (n - guess).normalize();
        let mut pts = Vec::new();
        for s in 3..=16 {
            let q = guess + d * f64::from(s);
            if d.y.abs() > d.x.abs() {
                let y = q.y.round() as usize;
                let a = (q.x.round() as usize).saturating_sub(5);
                let row: Vec<f32> = (a..=a + 10).map(|x| img[(x, y)]).collect();
                pts.push((y as f64, edge_crossing(&row, a, centre.x > q.x)));
            } else {
                let x = q.x.round() as usize;
                let a = (q.y.round() as usize).saturating_sub(5);
                let col: Vec<f32> = (a..=a + 10).map(|y| img[(x, y)]).collect();
                pts.push((x as f64, edge_crossing(&col, a, centre.y > q.y)));
            }
        }
        if d.y.abs() > d.x.abs() {
            vertical = Some(fit(&pts, guess.y, quad));
        } else {
            horizontal = Some(fit(&pts, guess.x, quad));
        }
    }
    let (v, h) = (vertical.unwrap(), horizontal.unwrap());
    let mut c = guess;
    for _ in 0..50 {
        c.x = eval(&v, guess.y, c.y);
        c.y = eval(&h, guess.x, c.x);
    }
    c
}

fn check_corners(camera: Camera, quad: bool) -> f64 {
    let (scene, world_from_camera, plane) = scene_and_pose();
    let params = RenderParams {
        supersample: 6,
        ..RenderParams::default()
    };
    let renderer = Renderer::new(camera, params).unwrap();
    let img = renderer
        .render::<f32>(&scene, Shutter::Global(&world_from_camera), None, 0)
        .unwrap();
    let px: Vec<Vector2<f64>> = plane
        .corners_world()
        .iter()
        .map(|p| {
            let pc = world_from_camera.inverse_transform_point(&(*p).into());
            camera.project(&pc.coords).unwrap()
        })
        .collect();
    let centre = px.iter().sum::<Vector2<f64>>() / 4.0;
    let mut worst: f64 = 0.0;
    for i in 0..4 {
        assert!(camera.contains(&px[i]), "corner {i} at {:?} outside", px[i]);
        let m = measure_corner(
            &img,
            px[i],
            [px[(i + 1) % 4], px[(i + 3) % 4]],
            centre,
            quad,
        );
        worst = worst.max((m - px[i]).norm());
    }
    worst
}

#[test]
fn pinhole_corners_match_analytic_projection_within_half_pixel() {
    let camera = Camera::new(W, H, Pinhole::new(80.0, 80.0, 59.5, 44.5).unwrap()).unwrap();
    let worst = check_corners(camera, false);
    eprintln!("worst corner error {worst} px");
    assert!(worst < 0.5, "worst corner error {worst} px");
}

#[test]
fn fisheye_corners_match_analytic_projection_within_half_pixel() {
    let kb = KannalaBrandt::new(70.0, 70.0, 59.5, 44.5, [0.05, -0.02, 0.005, 0.0]).unwrap();
    let camera = Camera::new(W, H, kb).unwrap();
    let worst = check_corners(camera, true);
    eprintln!("worst corner error {worst} px");
    assert!(worst < 0.5, "worst corner error {worst} px");
}

#[test]
fn noise_is_seeded_and_rgb_matches_gray() {
    let (scene, pose, _) = scene_and_pose();
    let camera = Camera::pinhole_with_hfov(64, 48, 1.2).unwrap();
    let params = RenderParams {
        supersample: 2,
        noise_sigma: 0.02,
        corrupted_row_probability: 0.0,
    };
    let r = Renderer::new(camera, params).unwrap();
    let a = r
        .render::<f32>(&scene, Shutter::Global(&pose), None, 7)
        .unwrap();
    let b = r
        .render::<f32>(&scene, Shutter::Global(&pose), None, 7)
        .unwrap();
    let c = r
        .render::<f32>(&scene, Shutter::Global(&pose), None, 8)
        .unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    let clean = Renderer::new(
        camera,
        RenderParams {
            supersample: 2,
            ..RenderParams::default()
        },
    )
    .unwrap();
    let g = clean
        .render::<f32>(&scene, Shutter::Global(&pose), None, 0)
        .unwrap();
    let rgb = clean
        .render::<[u8; 3]>(&scene, Shutter::Global(&pose), None, 0)
        .unwrap();
    for (x, y) in g.as_slice().iter().zip(rgb.as_slice()) {
        assert!((x * 255.0 - f32::from(y[0])).abs() <= 0.5 + 1e-3);
    }
}

#[test]
fn textured_plane_is_seen_and_rolling_shutter_shifts_rows() {
    let tex = embodied_core::texture::natural_texture(64, 64, 3).unwrap();
    let pose = camera_looking_at(&Vector3::zeros(), &Vector3::x(), &Vector3::z()).unwrap();
    let plane_pose = pose * Isometry3::translation(0.0, 0.0, 1.0);
    let mut scene = Scene::new();
    scene.add_plane(Plane::textured_gray(plane_pose, tex, 0.03).unwrap());
    let camera = Camera::pinhole_with_hfov(64, 48, 1.0).unwrap();
    let r = Renderer::new(camera, RenderParams::default()).unwrap();
    let global = r
        .render::<f32>(&scene, Shutter::Global(&pose), None, 0)
        .unwrap();
    let var: f32 = {
        let m = global.as_slice().iter().sum::<f32>() / global.len() as f32;
        global
            .as_slice()
            .iter()
            .map(|v| (v - m) * (v - m))
            .sum::<f32>()
            / global.len() as f32
    };
    assert!(var > 1e-3, "texture should be visible, variance {var}");
    // A pose per row: the first row as the global shutter, later rows shifted.
    let rolling = r
        .render::<f32>(
            &scene,
            Shutter::Rolling(&|v| pose * Isometry3::translation(0.002 * v as f64, 0.0, 0.0)),
            None,
            0,
        )
        .unwrap();
    assert_eq!(rolling.row(0), global.row(0));
    assert_ne!(rolling.row(40), global.row(40));
}

#[test]
fn corrupted_rows_are_seeded() {
    let (scene, pose, _) = scene_and_pose();
    let camera = Camera::pinhole_with_hfov(64, 48, 1.2).unwrap();
    let params = RenderParams {
        supersample: 1,
        noise_sigma: 0.0,
        corrupted_row_probability: 0.2,
    };
    let r = Renderer::new(camera, params).unwrap();
    let clean = Renderer::new(
        camera,
        RenderParams {
            supersample: 1,
            ..RenderParams::default()
        },
    )
    .unwrap();
    let a = r
        .render::<f32>(&scene, Shutter::Global(&pose), None, 1)
        .unwrap();
    let ref_img = clean
        .render::<f32>(&scene, Shutter::Global(&pose), None, 1)
        .unwrap();
    let bad = (0..48).filter(|&y| a.row(y) != ref_img.row(y)).count();
    assert!(bad > 2 && bad < 25, "{bad} corrupted rows of 48");
    assert_eq!(
        a,
        r.render::<f32>(&scene, Shutter::Global(&pose), None, 1)
            .unwrap()
    );
}

#[test]
fn bad_params_are_errors() {
    let camera = Camera::pinhole_with_hfov(8, 8, 1.0).unwrap();
    for p in [
        RenderParams {
            supersample: 0,
            ..RenderParams::default()
        },
        RenderParams {
            noise_sigma: -1.0,
            ..RenderParams::default()
        },
        RenderParams {
            corrupted_row_probability: 2.0,
            ..RenderParams::default()
        },
    ] {
        assert!(matches!(
            Renderer::new(camera, p),
            Err(embodied_sim::Error::InvalidArgument { .. })
        ));
    }
    assert!(Plane::flat(Isometry3::identity(), -1.0, 1.0, [0.5; 3]).is_err());
}
