//! Tactile strain (4.1) against known homographies: the simulator's gel pattern warped by
//! a homography given by its corner displacements must read the norm of those
//! displacements; the dead band; a frame that cannot register is a status.
#![allow(clippy::unwrap_used)]

use embodied_core::image::GrayImage;
use embodied_sim::worlds::insertion::{GelParams, GelSensor, GraspParams};
use es_insert::{StrainParams, StrainReading, TactileStrain};
use lk_tracker::{Homography, HomographyGeometry, Rect, Status, Warp};

fn gel_reference() -> GrayImage {
    GelSensor::new(GelParams::default(), &GraspParams::default())
        .unwrap()
        .reference()
        .clone()
}

/// `reference` seen through the homography moving the 10 %-margin patch corners by
/// `corner_moves` (px): `I(y) = R(H^-1 y)`, bilinear.
fn warped(reference: &GrayImage, corner_moves: &[f64; 8]) -> GrayImage {
    let rect = Rect::with_margins(320, 240, 0.1).unwrap();
    let geometry = HomographyGeometry::from_rect(&rect).unwrap();
    let h = Homography::from_params(&geometry, corner_moves).unwrap();
    let inv = h.inverse().unwrap();
    GrayImage::from_fn(320, 240, |x, y| {
        let (u, v) = inv.apply_f64(x as f64, y as f64);
        reference.sample_bilinear(u as f32, v as f32).unwrap_or(0.6)
    })
    .unwrap()
}

fn norm(p: &[f64; 8]) -> f64 {
    p.iter().map(|v| v * v).sum::<f64>().sqrt()
}

#[test]
fn strain_of_a_known_homography_is_its_corner_displacement_norm() {
    let reference = gel_reference();
    let mut strain = TactileStrain::new(StrainParams::default()).unwrap();
    assert_eq!(strain.update(&reference).unwrap().strain_px(), Some(0.0));
    // A growing shear with a twist and a little perspective, as a loaded pad shows it.
    let shape = [1.0, 0.4, 1.2, 0.2, 0.9, -0.3, 0.7, -0.1];
    for scale in [1.0, 2.0, 4.0, 6.0, 8.0] {
        let moves = shape.map(|v| v * scale);
        let frame = warped(&reference, &moves);
        let reading = strain.update(&frame).unwrap();
        let StrainReading::Registered { corner_norm_px, .. } = reading else {
            panic!("scale {scale}: {reading:?}");
        };
        // Each corner to 0.1 px (bilinear rendering and registration of a textured
        // 256 x 192 patch agree to a few hundredths of a pixel), so the norm to 0.2 px.
        let truth = norm(&moves);
        assert!(
            (corner_norm_px - truth).abs() < 0.2,
            "scale {scale}: strain {corner_norm_px} px, corner displacement {truth} px"
        );
        let est = strain.homography().unwrap().params();
        for (i, (e, m)) in est.iter().zip(&moves).enumerate() {
            assert!(
                (e - m).abs() < 0.1,
                "scale {scale}, parameter {i}: {e} vs {m}"
            );
        }
    }
}

#[test]
fn strain_below_the_dead_band_reads_zero_above_it_reads_the_norm() {
    let reference = gel_reference();
    let mut strain = TactileStrain::new(StrainParams::default()).unwrap();
    strain.update(&reference).unwrap();
    // 2.5 px of corner displacement in total: below 3 px, reported as 0.
    let small = [0.625, 0.625, 0.625, 0.625, 0.625, 0.625, 0.625, 0.625];
    let r = strain.update(&warped(&reference, &small)).unwrap();
    let StrainReading::Registered {
        strain_px,
        corner_norm_px,
        ..
    } = r
    else {
        panic!("{r:?}");
    };
    assert_eq!(strain_px, 0.0);
    assert!((corner_norm_px - 1.77).abs() < 0.2, "{corner_norm_px}");
    // A 1.25 px translation of every corner: norm 3.54 px, above the band.
    let big = small.map(|v| 2.0 * v);
    let r = strain.update(&warped(&reference, &big)).unwrap();
    let s = r.strain_px().unwrap();
    assert!((s - 3.54).abs() < 0.2, "{s}");
}

#[test]
fn a_frame_that_cannot_register_is_a_status_not_a_number() {
    // A flat first frame has no texture: every later frame is unregistered.
    let mut strain = TactileStrain::new(StrainParams::default()).unwrap();
    let flat = GrayImage::new(320, 240, 0.5).unwrap();
    strain.update(&flat).unwrap();
    let r = strain.update(&gel_reference()).unwrap();
    assert_eq!(
        r,
        StrainReading::Unregistered {
            status: Status::InsufficientTexture
        }
    );
    assert_eq!(r.strain_px(), None);
}

#[test]
fn frames_of_another_size_are_resized_to_320_by_240() {
    let reference = gel_reference();
    // The same pattern at 640 x 480 (pixel-doubled).
    let big = GrayImage::from_fn(640, 480, |x, y| reference.get(x / 2, y / 2).unwrap()).unwrap();
    let mut strain = TactileStrain::new(StrainParams::default()).unwrap();
    strain.update(&big).unwrap();
    let r = strain.update(&big).unwrap();
    assert_eq!(r.strain_px(), Some(0.0), "{r:?}");
}
