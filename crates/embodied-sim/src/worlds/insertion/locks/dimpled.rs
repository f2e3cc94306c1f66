//! L2: a dimpled cam lock and its key.
//!
//! The blade is a plain 3 x 7 mm bar whose two flat sides carry conical dimples; side pins
//! come through both walls of the slot and press on the sides, dropping into the dimples
//! at full depth, so the push needed varies along the insertion. The blade's sides are
//! bevelled at the tip to lift the pins; its top and bottom edges stay sharp, as do the
//! slot's (L2's failures caught there). The keyhole is raised: the face slopes away.

use nalgebra::Vector3;

use super::super::fixture::Setup;
use super::super::shapes::{PlateParams, convex_piece, cuboid_piece, plate_with_hole};
use super::super::{Error, Result};
use super::pins::{Dimple, KeyFace, Pin, PinSpring, SpringPins};
use super::{HEAD_LENGTH_MM, check_common, lock_setup};

/// Half the blade's thickness and height (mm).
const HALF_T: f64 = 1.5;
const HALF_H: f64 = 3.5;
/// The side bevel at the tip (mm, 45 degrees).
const BEVEL: f64 = 1.0;

/// Parameters of the dimpled lock and key.
#[derive(Debug, Clone, PartialEq)]
pub struct DimpledParams {
    /// Clearance between blade and slot per side (mm). Default 0.1.
    pub clearance_mm: f64,
    /// Depth of the keyway (mm). Default 20.
    pub depth_mm: f64,
    /// The dimples, alternating sides (`+x` first), in the key frame. Default four pits
    /// of radius 0.8–1.2 mm with 30-degree walls.
    pub dimples: Vec<Dimple>,
    /// How far a side pin reaches into the blade's space with no key (mm). Default 0.8.
    pub pin_reach_mm: f64,
    /// Fall of the face 5 mm out from the slot (mm, > 0). Default 1.2.
    pub face_fall_mm: f64,
    /// The pins' spring.
    pub spring: PinSpring,
}

impl Default for DimpledParams {
    fn default() -> Self {
        let pit = |y_mm, z_mm, radius_mm| Dimple {
            y_mm,
            z_mm,
            radius_mm,
            wall_deg: 30.0,
        };
        Self {
            clearance_mm: 0.1,
            depth_mm: 20.0,
            dimples: vec![
                pit(5.0, 1.5, 0.8),
                pit(9.0, -1.5, 1.0),
                pit(13.0, 1.5, 1.2),
                pit(17.0, -1.5, 0.9),
            ],
            pin_reach_mm: 0.8,
            face_fall_mm: 1.2,
            spring: PinSpring::default(),
        }
    }
}

/// Builds the lock and its key.
pub fn build(params: &DimpledParams) -> Result<Setup> {
    check_common(params.clearance_mm, params.depth_mm, 8.0)?;
    let cl = params.clearance_mm;
    let depth = params.depth_mm;
    if !(params.pin_reach_mm > 0.0 && params.pin_reach_mm < BEVEL) {
        return Err(Error::invalid(
            "pin_reach_mm",
            format!(
                "must be in (0, {BEVEL}) mm so the tip's bevel lifts the pins, got {}",
                params.pin_reach_mm
            ),
        ));
    }
    if !(params.face_fall_mm.is_finite() && params.face_fall_mm >= 0.0) {
        return Err(Error::invalid("face_fall_mm", "must be finite and >= 0"));
    }
    let blade = depth + 2.0;
    for (k, d) in params.dimples.iter().enumerate() {
        let inside = d.y_mm - d.radius_mm > BEVEL
            && d.y_mm + d.radius_mm < depth
            && d.z_mm.abs() + d.radius_mm < HALF_H
            && d.wall_deg > 0.0
            && d.wall_deg < 60.0
            && d.depth_mm() < params.pin_reach_mm;
        if !inside {
            return Err(Error::invalid(
                "dimples",
                format!(
                    "dimple {k} must lie on the blade behind the bevel and be shallower than the pins' reach: {d:?}"
                ),
            ));
        }
    }
    let key = vec![
        convex_piece(
            "dimpled key tip",
            &[
                [-HALF_T + BEVEL, 0.0, -HALF_H],
                [HALF_T - BEVEL, 0.0, -HALF_H],
                [-HALF_T + BEVEL, 0.0, HALF_H],
                [HALF_T - BEVEL, 0.0, HALF_H],
                [-HALF_T, BEVEL, -HALF_H],
                [HALF_T, BEVEL, -HALF_H],
                [-HALF_T, BEVEL, HALF_H],
                [HALF_T, BEVEL, HALF_H],
            ],
        )?,
        cuboid_piece([-HALF_T, BEVEL, -HALF_H], [HALF_T, blade, HALF_H])?,
        cuboid_piece(
            [-HALF_T, blade, -7.0],
            [HALF_T, blade + HEAD_LENGTH_MM, 7.0],
        )?,
    ];
    let (x1, z1) = (HALF_T + cl, HALF_H + cl);
    let body = plate_with_hole(
        &[[-x1, -z1], [x1, -z1], [x1, z1], [-x1, z1]],
        &PlateParams {
            depth_mm: depth,
            wall_mm: 5.0,
            chamfer_mm: 0.0,
            face_rise_mm: -params.face_fall_mm,
        },
    )?;
    let face = |side: f64| KeyFace::DimpledSide {
        side,
        half_thickness_mm: HALF_T,
        z_range_mm: [-HALF_H, HALF_H],
        length_mm: blade,
        bevel_mm: BEVEL,
        dimples: params
            .dimples
            .iter()
            .enumerate()
            .filter(|(k, _)| (k % 2 == 0) == (side > 0.0))
            .map(|(_, d)| *d)
            .collect(),
    };
    let pins = params
        .dimples
        .iter()
        .enumerate()
        .map(|(k, d)| {
            let side = if k % 2 == 0 { 1.0 } else { -1.0 };
            Pin {
                axis_point_mm: Vector3::new(side * x1, d.y_mm - depth, d.z_mm),
                push_dir: Vector3::new(-side, 0.0, 0.0),
                stop_mm: x1 - (HALF_T - params.pin_reach_mm),
                face: k % 2,
            }
        })
        .collect();
    lock_setup(
        ["dimpled key", "dimpled lock"],
        key,
        body,
        depth,
        SpringPins::new(vec![face(1.0), face(-1.0)], pins, params.spring)?,
        blade,
    )
}

/// Half the blade's thickness (mm): a side pin's compression on the flat is this minus
/// `HALF_T - pin_reach`, i.e. the pin's reach.
pub const fn half_thickness_mm() -> f64 {
    HALF_T
}
