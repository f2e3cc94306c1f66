//! L4: a disc-detainer padlock and its half-round key.
//!
//! At rest the discs' gates line up into a half-round keyway (the key turns the discs
//! only after it is in, which this world does not simulate), so insertion sees a
//! half-round channel through the disc stack. The blade is a 6 mm half-round bar; the face
//! slopes in toward the keyhole, whose edge carries a small chamfer (L4 was the easiest
//! lock).

use parry3d::math::Pose;

use super::super::Result;
use super::super::fixture::Setup;
use super::super::shapes::{
    PlateParams, Point2, cuboid_piece, offset_polygon, plate_with_hole, prism,
};
use super::pins::SpringPins;
use super::{HEAD_LENGTH_MM, check_common, lock_setup};

/// Radius of the half-round blade (mm).
const RADIUS: f64 = 3.0;

/// Parameters of the disc-detainer lock and key.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscDetainerParams {
    /// Clearance between blade and keyway per side (mm). Default 0.1.
    pub clearance_mm: f64,
    /// Depth of the keyway (mm). Default 18.
    pub depth_mm: f64,
    /// Segments of the half circle. Default 8.
    pub arc_segments: usize,
    /// Rise of the face 5 mm out from the keyhole (mm, > 0: slopes in). Default 1.0.
    pub face_rise_mm: f64,
    /// 45-degree chamfer of the keyhole's edge (mm). Default 0.2.
    pub chamfer_mm: f64,
}

impl Default for DiscDetainerParams {
    fn default() -> Self {
        Self {
            clearance_mm: 0.1,
            depth_mm: 18.0,
            arc_segments: 8,
            face_rise_mm: 1.0,
            chamfer_mm: 0.2,
        }
    }
}

/// The blade's half-round profile `(x, z)`: flat side at `z = -R/2`, arc above.
fn half_round(segments: usize) -> Vec<Point2> {
    let zc = -0.5 * RADIUS;
    (0..=segments)
        .map(|k| {
            let a = std::f64::consts::PI * k as f64 / segments as f64;
            [RADIUS * a.cos(), zc + RADIUS * a.sin()]
        })
        .collect()
}

/// Builds the lock and its key.
pub fn build(params: &DiscDetainerParams) -> Result<Setup> {
    check_common(params.clearance_mm, params.depth_mm, 8.0)?;
    let depth = params.depth_mm;
    let blade = depth + 2.0 + params.face_rise_mm.max(0.0);
    let profile = half_round(params.arc_segments.clamp(4, 64));
    let key = vec![
        (Pose::IDENTITY, prism(&profile, 0.0, blade, 0.0)?),
        cuboid_piece(
            [-RADIUS, blade, -6.0],
            [RADIUS, blade + HEAD_LENGTH_MM, 6.0],
        )?,
    ];
    let keyway = offset_polygon(&profile, params.clearance_mm)?;
    let body = plate_with_hole(
        &keyway,
        &PlateParams {
            depth_mm: depth,
            wall_mm: 5.0,
            chamfer_mm: params.chamfer_mm,
            face_rise_mm: params.face_rise_mm,
        },
    )?;
    lock_setup(
        ["disc-detainer key", "disc-detainer lock"],
        key,
        body,
        depth,
        SpringPins::none(),
        blade,
    )
}
