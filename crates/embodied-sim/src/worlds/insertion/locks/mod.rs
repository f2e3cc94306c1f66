//! The four locks of chapter 4 (Fig. 4.5), each with its key, parametric in millimetres,
//! as compounds of convex pieces.
//!
//! | module | lock | keyhole and face |
//! | --- | --- | --- |
//! | [`pin_tumbler`] | L1, cylinder pin-tumbler | warded slot, V-cut bitting lifting five spring pins; face slopes toward the slot, sharp top and bottom edges |
//! | [`dimpled`] | L2, dimpled cam lock | plain slot, side pins pressing into conical dimples; raised keyhole (face slopes away), sharp edges on key and slot |
//! | [`tubular`] | L3, tubular cam lock | 9 mm round key over a central post, a tab in the opening against the key's slot; flat face |
//! | [`disc_detainer`] | L4, disc-detainer padlock | half-round blade through aligned disc gates; face slopes in |
//! | [`pins`] | | spring-loaded pins as potential terms of the key's pose |
//!
//! Frame (the insertion world's): the lock's face is at `y = 0` at the keyhole's edge,
//! the keyway runs along `-y` to its floor at `-depth_mm`, where the key's tip stops at
//! full insertion (the depth `d` of (4.2)). The key's frame has its tip at the origin and
//! its blade along `+y`; the pose `[0; 6]` holds it aligned with its own keyway.

pub mod dimpled;
pub mod disc_detainer;
pub mod pin_tumbler;
pub mod pins;
pub mod tubular;

pub use pins::{Dimple, KeyFace, Pin, PinContact, PinSpring, SpringPins};

use nalgebra::Vector3;
use parry3d::math::Pose;
use parry3d::shape::SharedShape;

use super::fixture::Setup;
use super::shapes::compound;
use super::{Error, Result};

/// The four lock types.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LockKind {
    /// L1: cylinder pin-tumbler.
    PinTumbler,
    /// L2: dimpled cam lock.
    Dimpled,
    /// L3: tubular cam lock.
    Tubular,
    /// L4: disc-detainer padlock.
    DiscDetainer,
}

impl LockKind {
    /// Every lock, in the dissertation's order L1..L4.
    pub const ALL: [LockKind; 4] = [
        LockKind::PinTumbler,
        LockKind::Dimpled,
        LockKind::Tubular,
        LockKind::DiscDetainer,
    ];

    /// The lock's name (`pin-tumbler`, `dimpled`, `tubular`, `disc-detainer`).
    pub fn name(self) -> &'static str {
        match self {
            LockKind::PinTumbler => "pin-tumbler",
            LockKind::Dimpled => "dimpled",
            LockKind::Tubular => "tubular",
            LockKind::DiscDetainer => "disc-detainer",
        }
    }

    /// The lock and its key with default parameters (the key is the setup's object).
    pub fn build(self) -> Result<Setup> {
        match self {
            LockKind::PinTumbler => pin_tumbler::build(&pin_tumbler::PinTumblerParams::default()),
            LockKind::Dimpled => dimpled::build(&dimpled::DimpledParams::default()),
            LockKind::Tubular => tubular::build(&tubular::TubularParams::default()),
            LockKind::DiscDetainer => {
                disc_detainer::build(&disc_detainer::DiscDetainerParams::default())
            }
        }
    }
}

/// Length of every key's head behind the blade (mm); the pads hold its middle.
const HEAD_LENGTH_MM: f64 = 14.0;

/// Checks the parameters every lock shares.
fn check_common(clearance_mm: f64, depth_mm: f64, min_depth_mm: f64) -> Result<()> {
    if !(clearance_mm.is_finite() && clearance_mm > 0.0 && clearance_mm < 0.5) {
        return Err(Error::invalid(
            "clearance_mm",
            format!("the keyway's clearance per side must be in (0, 0.5) mm, got {clearance_mm}"),
        ));
    }
    if !(depth_mm.is_finite() && depth_mm >= min_depth_mm && depth_mm <= 60.0) {
        return Err(Error::invalid(
            "depth_mm",
            format!("the keyway depth must be in [{min_depth_mm}, 60] mm, got {depth_mm}"),
        ));
    }
    Ok(())
}

/// A lock's [`Setup`]: `names` of key and lock, their pieces, and the pads holding the
/// middle of the key's head behind its `blade_mm` blade.
fn lock_setup(
    names: [&'static str; 2],
    key: Vec<(Pose, SharedShape)>,
    body: Vec<(Pose, SharedShape)>,
    depth_mm: f64,
    pins: SpringPins,
    blade_mm: f64,
) -> Result<Setup> {
    Ok(Setup {
        object: compound(names[0], key)?,
        fixture: compound(names[1], body)?,
        depth_mm,
        pins,
        pad_center_in_object_mm: Vector3::new(0.0, blade_mm + 0.5 * HEAD_LENGTH_MM, 0.0),
    })
}
