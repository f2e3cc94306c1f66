//! L1: a cylinder pin-tumbler lock with a warded keyway and its V-cut key.
//!
//! The blade (2 mm thick, 8 mm tall) has two side grooves that clear the keyway's two
//! wards (ribs along the slot walls, one on each side at different heights), so a blade
//! without them cannot enter. Its top edge is cut in 90-degree V-cuts under five spring
//! pins that hang from the keyway's ceiling; the tip's ramp lifts them as the key goes in,
//! and at full depth each pin rests in its cut, compressed by the cut's height above the
//! pin's stop. The face slopes toward the slot; the slot's top and bottom edges are sharp
//! (where the dissertation's L1 failures stuck).

use nalgebra::Vector3;

use super::super::fixture::Setup;
use super::super::shapes::{PlateParams, convex_piece, cuboid_piece, plate_with_hole};
use super::super::{Error, Result};
use super::pins::{KeyFace, Pin, PinSpring, SpringPins};
use super::{HEAD_LENGTH_MM, check_common, lock_setup};

/// Half the blade's thickness (mm).
const HALF_T: f64 = 1.0;
/// Bottom and uncut top of the blade (mm).
const BOTTOM: f64 = -4.0;
const TOP: f64 = 4.0;
/// The grooves: `z` band and how deep each cuts into the blade from its side (mm).
const GROOVE_LOW: [f64; 2] = [-2.1, -0.9];
const GROOVE_HIGH: [f64; 2] = [0.9, 2.1];
const GROOVE_DEPTH: f64 = 0.7;
/// Height of the cut edge's base: below it the blade is the grooved prism (mm).
const BITTING_BASE: f64 = 2.1;
/// Height of the profile at the tip, before the ramp that lifts the pins (mm).
const TIP_TOP: f64 = 2.3;
/// Ceiling of the keyway above the uncut top (mm), where the pins come down.
const CEILING_GAP: f64 = 0.6;
/// Lowest reach of a pin's tip with no key (mm).
const PIN_STOP_Z: f64 = 2.4;

/// Parameters of the pin-tumbler lock and key.
#[derive(Debug, Clone, PartialEq)]
pub struct PinTumblerParams {
    /// Clearance between blade and keyway per side (mm), in the blade's thickness (`x`).
    /// Default 0.1.
    pub clearance_mm: f64,
    /// Clearance in the blade's height (`z`) below the blade and between the grooves and
    /// the wards, per side (mm). Default 0.1 (as `clearance_mm`).
    pub height_clearance_mm: f64,
    /// Depth of the keyway (mm). Default 22.
    pub depth_mm: f64,
    /// Distance of the first pin from the key's tip at full depth (mm). Default 4.
    pub first_pin_mm: f64,
    /// Pin spacing (mm). Default 3.8 (the common 0.150 in).
    pub pin_spacing_mm: f64,
    /// Cut depth below the uncut top at each pin (mm), one per pin. Default
    /// `[0.6, 1.2, 0.3, 0.9, 1.4]`.
    pub cuts_mm: Vec<f64>,
    /// Rise of the face 5 mm out from the slot (mm; > 0 slopes toward it). Default 0.8.
    pub face_rise_mm: f64,
    /// The pins' spring.
    pub spring: PinSpring,
}

impl Default for PinTumblerParams {
    fn default() -> Self {
        Self {
            clearance_mm: 0.1,
            height_clearance_mm: 0.1,
            depth_mm: 22.0,
            first_pin_mm: 4.0,
            pin_spacing_mm: 3.8,
            cuts_mm: vec![0.6, 1.2, 0.3, 0.9, 1.4],
            face_rise_mm: 0.8,
            spring: PinSpring::default(),
        }
    }
}

/// The key's top edge `(y, z)`: the tip's ramp, a V-cut at each pin, flat between.
pub fn bitting_profile(params: &PinTumblerParams, blade_mm: f64) -> Result<Vec<[f64; 2]>> {
    let mut pts = vec![[0.0, TIP_TOP], [TOP - TIP_TOP, TOP]];
    for (k, &cut) in params.cuts_mm.iter().enumerate() {
        if !(0.0..=TOP - PIN_STOP_Z - 0.1).contains(&cut) {
            return Err(Error::invalid(
                "cuts_mm",
                format!(
                    "cut {k} must be in [0, {}] mm so the pin still touches it, got {cut}",
                    TOP - PIN_STOP_Z - 0.1
                ),
            ));
        }
        let y = params.first_pin_mm + params.pin_spacing_mm * k as f64;
        let last = pts[pts.len() - 1][0];
        if y - cut <= last || y + cut >= blade_mm {
            return Err(Error::invalid(
                "pin_spacing_mm",
                format!("the V-cut of pin {k} at {y} mm overlaps its neighbour or the blade's end"),
            ));
        }
        if cut > 0.0 {
            pts.extend([[y - cut, TOP], [y, TOP - cut], [y + cut, TOP]]);
        }
    }
    pts.push([blade_mm, TOP]);
    Ok(pts)
}

/// Builds the lock and its key.
pub fn build(params: &PinTumblerParams) -> Result<Setup> {
    check_common(params.clearance_mm, params.depth_mm, 10.0)?;
    let hcl = params.height_clearance_mm;
    if !(hcl.is_finite() && hcl > 0.0 && hcl < 0.55) {
        return Err(Error::invalid(
            "height_clearance_mm",
            format!("must be in (0, 0.55) mm so the wards stay in the grooves, got {hcl}"),
        ));
    }
    let cl = params.clearance_mm;
    let depth = params.depth_mm;
    // The blade reaches 2 mm out of the keyway at full depth, so the head clears the face.
    let blade = depth + 2.0 + params.face_rise_mm.max(0.0);
    let profile = bitting_profile(params, blade)?;

    let mut key = vec![
        cuboid_piece([-HALF_T, 0.0, BOTTOM], [HALF_T, blade, GROOVE_LOW[0]])?,
        cuboid_piece(
            [-HALF_T, 0.0, GROOVE_LOW[0]],
            [HALF_T - GROOVE_DEPTH, blade, GROOVE_LOW[1]],
        )?,
        cuboid_piece(
            [-HALF_T, 0.0, GROOVE_LOW[1]],
            [HALF_T, blade, GROOVE_HIGH[0]],
        )?,
        cuboid_piece(
            [-HALF_T + GROOVE_DEPTH, 0.0, GROOVE_HIGH[0]],
            [HALF_T, blade, GROOVE_HIGH[1]],
        )?,
    ];
    for seg in profile.windows(2) {
        let (a, b) = (seg[0], seg[1]);
        let mut pts = Vec::with_capacity(8);
        for x in [-HALF_T, HALF_T] {
            pts.extend([
                [x, a[0], BITTING_BASE],
                [x, a[0], a[1]],
                [x, b[0], BITTING_BASE],
                [x, b[0], b[1]],
            ]);
        }
        key.push(convex_piece("bitting segment", &pts)?);
    }
    key.push(cuboid_piece(
        [-HALF_T, blade, -7.0],
        [HALF_T, blade + HEAD_LENGTH_MM, 7.0],
    )?);

    let (x0, x1) = (-HALF_T - cl, HALF_T + cl);
    let (z0, z1) = (BOTTOM - hcl, TOP + CEILING_GAP);
    let slot = [[x0, z0], [x1, z0], [x1, z1], [x0, z1]];
    let mut body = plate_with_hole(
        &slot,
        &PlateParams {
            depth_mm: depth,
            wall_mm: 5.0,
            chamfer_mm: 0.0,
            face_rise_mm: params.face_rise_mm,
        },
    )?;
    // The wards: ribs on the slot's walls, reaching into the grooves, flush with the face.
    body.push(cuboid_piece(
        [HALF_T - GROOVE_DEPTH + cl, -depth, GROOVE_LOW[0] + hcl],
        [x1 + 0.5, 0.0, GROOVE_LOW[1] - hcl],
    )?);
    body.push(cuboid_piece(
        [x0 - 0.5, -depth, GROOVE_HIGH[0] + hcl],
        [-HALF_T + GROOVE_DEPTH - cl, 0.0, GROOVE_HIGH[1] - hcl],
    )?);

    let faces = vec![KeyFace::TopProfile {
        points: profile,
        half_width_mm: HALF_T,
    }];
    let pins = (0..params.cuts_mm.len())
        .map(|k| Pin {
            axis_point_mm: Vector3::new(
                0.0,
                params.first_pin_mm + params.pin_spacing_mm * k as f64 - depth,
                z1,
            ),
            push_dir: -Vector3::z(),
            stop_mm: z1 - PIN_STOP_Z,
            face: 0,
        })
        .collect();
    lock_setup(
        ["pin-tumbler key", "pin-tumbler lock"],
        key,
        body,
        depth,
        SpringPins::new(faces, pins, params.spring)?,
        blade,
    )
}

/// Height of the cut edge under pin `k` at full depth (key frame `z`, mm): where the pin
/// rests, so its compression is this minus the pin's stop height.
pub fn cut_height_mm(params: &PinTumblerParams, k: usize) -> Option<f64> {
    params.cuts_mm.get(k).map(|c| TOP - c)
}

/// Height the pins reach down to with no key (lock `z`, mm).
pub const fn pin_stop_height_mm() -> f64 {
    PIN_STOP_Z
}
