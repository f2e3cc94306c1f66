//! L3: a tubular cam lock and its 9 mm round key.
//!
//! The key is a tube (9.0 mm outside, 7.6 mm inside) with a slot in its wall at the top;
//! the opening is the annulus between the lock's bore and a central post, with a tab at
//! the top that only the key's slot lets past, so the key enters in one roll only. The
//! face is flat (L3's flat face gave the controller little to go on). Circles are regular
//! polygons: the key's vertices on its circles, the lock's edges on its own, so the
//! clearance is never below the nominal one.

use parry3d::math::Pose;

use super::super::fixture::Setup;
use super::super::shapes::{
    PlateParams, circle, convex_piece, cuboid_piece, plate_with_hole, prism,
};
use super::super::{Error, Result};
use super::pins::SpringPins;
use super::{HEAD_LENGTH_MM, check_common, lock_setup};

/// Outer and inner radius of the key's tube (mm).
const R_OUT: f64 = 4.5;
const R_IN: f64 = 3.8;
/// Half the width of the tab in the opening (mm).
const TAB_HALF: f64 = 0.6;

/// Parameters of the tubular lock and key.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TubularParams {
    /// Radial clearance on each side of the tube (mm). Default 0.1.
    pub clearance_mm: f64,
    /// Depth of the annular keyway (mm). Default 8.
    pub depth_mm: f64,
    /// Sides of the polygons standing for the circles (a multiple of 4, >= 12). Default 16.
    pub sides: usize,
    /// 45-degree chamfer of the bore's edge (mm). Default 0.2.
    pub chamfer_mm: f64,
}

impl Default for TubularParams {
    fn default() -> Self {
        Self {
            clearance_mm: 0.1,
            depth_mm: 8.0,
            sides: 16,
            chamfer_mm: 0.2,
        }
    }
}

/// Builds the lock and its key.
pub fn build(params: &TubularParams) -> Result<Setup> {
    check_common(params.clearance_mm, params.depth_mm, 3.0)?;
    let n = params.sides;
    if n < 12 || n % 4 != 0 || n > 256 {
        return Err(Error::invalid(
            "sides",
            format!("must be a multiple of 4 in [12, 256], got {n}"),
        ));
    }
    let cl = params.clearance_mm;
    let depth = params.depth_mm;
    let blade = depth + 2.0;
    let step = std::f64::consts::TAU / n as f64;
    // Segment k spans [a_k, a_k + step]; the slot is segment 0, centred on +z.
    let a0 = std::f64::consts::FRAC_PI_2 - 0.5 * step;
    let r_in_vertex = R_IN / (0.5 * step).cos();
    let mut key = Vec::with_capacity(n);
    for k in 1..n {
        let (a, b) = (a0 + step * k as f64, a0 + step * (k + 1) as f64);
        let mut pts = Vec::with_capacity(8);
        for y in [0.0, blade] {
            for (r, t) in [(R_OUT, a), (R_OUT, b), (r_in_vertex, a), (r_in_vertex, b)] {
                pts.push([r * t.cos(), y, r * t.sin()]);
            }
        }
        key.push(convex_piece("tubular key segment", &pts)?);
    }
    key.push(cuboid_piece(
        [-2.0, blade, -6.0],
        [2.0, blade + HEAD_LENGTH_MM, 6.0],
    )?);
    let slot_half = R_IN * (0.5 * step).tan(); // at the slot's inner corners
    if slot_half < TAB_HALF + cl {
        return Err(Error::invalid(
            "sides",
            format!("the key's slot ({slot_half} mm half width) would not clear the tab"),
        ));
    }

    // The bore: edges on the circle of R_OUT + clearance, its vertices half a step off the
    // key's, so a key vertex always faces an edge.
    let bore: Vec<[f64; 2]> = circle(0.0, 0.0, R_OUT + cl, n, true);
    let mut body = plate_with_hole(
        &bore,
        &PlateParams {
            depth_mm: depth,
            wall_mm: 5.0,
            chamfer_mm: params.chamfer_mm,
            face_rise_mm: 0.0,
        },
    )?;
    // The post: vertices on the circle of R_IN - clearance, flush with the face.
    let post = circle(0.0, 0.0, R_IN - cl, n, false);
    body.push((Pose::IDENTITY, prism(&post, -depth - 1.0, 0.0, 0.0)?));
    body.push(cuboid_piece(
        [-TAB_HALF, -depth, R_IN - 2.0 * cl],
        [TAB_HALF, 0.0, R_OUT + 3.0 * cl],
    )?);
    lock_setup(
        ["tubular key", "tubular lock"],
        key,
        body,
        depth,
        SpringPins::none(),
        blade,
    )
}
