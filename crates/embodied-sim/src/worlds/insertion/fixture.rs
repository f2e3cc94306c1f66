//! The registry of everything an object can be inserted into: the four locks and the
//! five peg-in-hole assemblies with and without chamfers, by name.

use nalgebra::Vector3;
use parry3d::shape::Compound;

use super::assemblies::{AssemblyParams, PegShape, assembly};
use super::contact::ContactFinder;
use super::locks::{LockKind, SpringPins};
use super::world::pose_from_mm_deg;
use super::{Error, Result};

/// A lock or an assembly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Fixture {
    /// One of chapter 4's locks with its key.
    Lock(LockKind),
    /// A peg-in-hole assembly, sharp or with the chapter's 0.707 mm chamfers.
    Assembly {
        /// The peg's profile.
        shape: PegShape,
        /// Whether peg tip and hole edge are chamfered.
        chamfered: bool,
    },
}

/// The object, the fixture it goes into, and what a trial needs to know of them.
pub struct Setup {
    /// The held object (key or peg; tip at its origin, along `+y`).
    pub object: Compound,
    /// The fixed lock or plate (face at `y = 0`, hole along `-y`).
    pub fixture: Compound,
    /// Full insertion depth (mm): `d` of (4.2).
    pub depth_mm: f64,
    /// Spring-loaded pins acting on the object (empty for most fixtures).
    pub pins: SpringPins,
    /// Where the gel pads hold the object (object frame, mm).
    pub pad_center_in_object_mm: Vector3<f64>,
}

impl Setup {
    /// `start` (tip pose, mm and degrees) raised along `+y` in 0.25 mm steps until the
    /// object held there is clear of the fixture by `prediction_mm` (at most 10 mm): where
    /// a trial may begin without an overlap the solver would have to push out.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when 10 mm above `start` is still not clear, or for a
    /// non-finite pose or prediction distance.
    pub fn clear_start(&self, prediction_mm: f64, start: [f64; 6]) -> Result<[f64; 6]> {
        let mut finder = ContactFinder::new(prediction_mm)?;
        let mut contacts = Vec::new();
        let mut pose = start;
        for _ in 0..=40 {
            finder.find(
                &self.object,
                &pose_from_mm_deg(&pose)?,
                &self.fixture,
                &nalgebra::Isometry3::identity(),
                &mut contacts,
            )?;
            if contacts.is_empty() {
                return Ok(pose);
            }
            pose[1] += 0.25;
        }
        Err(Error::invalid(
            "start",
            format!("the object at {start:?} is not clear of the fixture within 10 mm above it"),
        ))
    }
}

impl std::fmt::Debug for Setup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Setup")
            .field("depth_mm", &self.depth_mm)
            .field("pins", &self.pins.pins.len())
            .finish_non_exhaustive()
    }
}

impl Fixture {
    /// Every fixture: the locks L1..L4, then each assembly sharp and chamfered.
    pub const ALL: [Fixture; 14] = {
        let mut all = [Fixture::Lock(LockKind::PinTumbler); 14];
        let mut i = 0;
        while i < 4 {
            all[i] = Fixture::Lock(LockKind::ALL[i]);
            i += 1;
        }
        while i < 14 {
            all[i] = Fixture::Assembly {
                shape: PegShape::ALL[(i - 4) / 2],
                chamfered: (i - 4) % 2 == 1,
            };
            i += 1;
        }
        all
    };

    /// The default fixture: the pin-tumbler lock.
    pub const DEFAULT: Fixture = Fixture::Lock(LockKind::PinTumbler);

    /// The fixture's name: a lock's (`pin-tumbler`, ...), or an assembly's shape with
    /// `-chamfered` for the chamfered variant (`round`, `round-chamfered`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Fixture::Lock(kind) => kind.name(),
            Fixture::Assembly { shape, chamfered } => match (shape, chamfered) {
                (PegShape::Round, false) => "round",
                (PegShape::Round, true) => "round-chamfered",
                (PegShape::Square, false) => "square",
                (PegShape::Square, true) => "square-chamfered",
                (PegShape::KeyedRectangle, false) => "keyed",
                (PegShape::KeyedRectangle, true) => "keyed-chamfered",
                (PegShape::D, false) => "d",
                (PegShape::D, true) => "d-chamfered",
                (PegShape::Triangle, false) => "triangle",
                (PegShape::Triangle, true) => "triangle-chamfered",
            },
        }
    }

    /// A one-line description for listings.
    pub fn describe(self) -> &'static str {
        match self {
            Fixture::Lock(LockKind::PinTumbler) => {
                "L1 pin-tumbler: warded slot, V-cut key lifting 5 spring pins, face sloping in, sharp slot edges"
            }
            Fixture::Lock(LockKind::Dimpled) => {
                "L2 dimpled: 3 x 7 mm blade, 4 side pins into conical dimples, raised keyhole (face slopes away)"
            }
            Fixture::Lock(LockKind::Tubular) => {
                "L3 tubular: 9 mm tube over a central post, tab against the key's slot, flat face"
            }
            Fixture::Lock(LockKind::DiscDetainer) => {
                "L4 disc-detainer: 6 mm half-round blade through aligned discs, face sloping in"
            }
            Fixture::Assembly {
                chamfered: false, ..
            } => "peg-in-hole, 0.1 mm diametral clearance, sharp edges",
            Fixture::Assembly {
                chamfered: true, ..
            } => "peg-in-hole, 0.1 mm diametral clearance, 0.707 mm 45-degree chamfers",
        }
    }

    /// The fixture called `name`; the error lists the names there are.
    pub fn from_name(name: &str) -> Result<Fixture> {
        Fixture::ALL
            .into_iter()
            .find(|f| f.name() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = Fixture::ALL.iter().map(|f| f.name()).collect();
                Error::invalid(
                    "fixture",
                    format!(
                        "no lock or assembly is called `{name}`; there are: {}",
                        names.join(", ")
                    ),
                )
            })
    }

    /// Builds the object and the fixture with their default parameters.
    pub fn build(self) -> Result<Setup> {
        match self {
            Fixture::Lock(kind) => kind.build(),
            Fixture::Assembly { shape, chamfered } => {
                let params = if chamfered {
                    AssemblyParams::chamfered()
                } else {
                    AssemblyParams::default()
                };
                let a = assembly(shape, &params)?;
                Ok(Setup {
                    object: a.peg,
                    fixture: a.hole,
                    depth_mm: a.depth_mm,
                    pins: SpringPins::none(),
                    pad_center_in_object_mm: super::GraspParams::default().pad_center_in_object_mm,
                })
            }
        }
    }
}
