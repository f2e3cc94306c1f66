//! Five peg-in-hole assemblies of basic geometry in the spirit of AutoMate (round, square,
//! rectangular with a key tab, D-profile, triangular), parametric in millimetres.
//!
//! Each peg is a compound of convex prisms along `+y` from its tip at `y = 0`; each hole is
//! a plate whose face is `y = 0` with the hole along `-y` and a floor at its depth. The hole
//! profile is the peg's profile offset outward by half the diametral clearance. Chamfered
//! variants cut a 45-degree chamfer of the given leg on the peg's tip and on the hole's
//! edge (chapter 4's 0.707 mm chamfers; the capture range under pure insertion force is
//! then about two legs plus the clearance).

use parry3d::math::Pose;
use parry3d::shape::Compound;

use super::Result;
use super::shapes::{
    PlateParams, Point2, circle, compound, offset_polygon, plate_with_hole, prism,
};

/// The five assemblies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PegShape {
    /// Round peg, 10 mm diameter.
    Round,
    /// Square peg, 10 mm side.
    Square,
    /// Rectangular peg 12 x 6 mm with a 2 x 1 mm key tab on a long side.
    KeyedRectangle,
    /// D-profile: 10 mm circle with a flat 1.5 mm in from one side.
    D,
    /// Equilateral triangle, 12 mm side.
    Triangle,
}

impl PegShape {
    /// Every assembly, in a fixed order.
    pub const ALL: [PegShape; 5] = [
        PegShape::Round,
        PegShape::Square,
        PegShape::KeyedRectangle,
        PegShape::D,
        PegShape::Triangle,
    ];

    /// A short lower-case name (`round`, `square`, `keyed`, `d`, `triangle`).
    pub fn name(self) -> &'static str {
        match self {
            PegShape::Round => "round",
            PegShape::Square => "square",
            PegShape::KeyedRectangle => "keyed",
            PegShape::D => "d",
            PegShape::Triangle => "triangle",
        }
    }

    /// The peg's convex profile pieces (x, z; mm) and the hole's outline before clearance.
    fn profiles(self, round_sides: usize) -> (Vec<Vec<Point2>>, Vec<Point2>) {
        match self {
            PegShape::Round => {
                let c = circle(0.0, 0.0, 5.0, round_sides, false);
                (vec![c.clone()], c)
            }
            PegShape::Square => {
                let s = rect(-5.0, -5.0, 5.0, 5.0);
                (vec![s.clone()], s)
            }
            PegShape::KeyedRectangle => {
                let body = rect(-6.0, -3.0, 6.0, 3.0);
                let tab = rect(-1.0, 3.0, 1.0, 4.0);
                let outline = vec![
                    [-6.0, -3.0],
                    [6.0, -3.0],
                    [6.0, 3.0],
                    [1.0, 3.0],
                    [1.0, 4.0],
                    [-1.0, 4.0],
                    [-1.0, 3.0],
                    [-6.0, 3.0],
                ];
                (vec![body, tab], outline)
            }
            PegShape::D => {
                let flat_z = 3.5;
                let mut d: Vec<Point2> = circle(0.0, 0.0, 5.0, round_sides, false)
                    .into_iter()
                    .filter(|p| p[1] < flat_z)
                    .collect();
                let x = (25.0_f64 - flat_z * flat_z).sqrt();
                // Insert the flat's ends in angular order (after the last point with z < flat).
                let split = d
                    .iter()
                    .position(|p| p[0] < 0.0 && p[1] > 0.0)
                    .unwrap_or(d.len());
                d.insert(split, [-x, flat_z]);
                d.insert(split, [x, flat_z]);
                (vec![d.clone()], d)
            }
            PegShape::Triangle => {
                let r = 12.0 / 3.0_f64.sqrt();
                let t: Vec<Point2> = (0..3)
                    .map(|k| {
                        let a =
                            std::f64::consts::FRAC_PI_2 + std::f64::consts::TAU * k as f64 / 3.0;
                        [r * a.cos(), r * a.sin()]
                    })
                    .collect();
                (vec![t.clone()], t)
            }
        }
    }
}

fn rect(x0: f64, z0: f64, x1: f64, z1: f64) -> Vec<Point2> {
    vec![[x0, z0], [x1, z0], [x1, z1], [x0, z1]]
}

/// Parameters of an assembly (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AssemblyParams {
    /// Diametral clearance between peg and hole. Default 0.1.
    pub clearance_mm: f64,
    /// 45-degree chamfer leg on peg tip and hole edge (0: sharp). Default 0.
    pub chamfer_mm: f64,
    /// Hole depth (mm). Default 15.
    pub depth_mm: f64,
    /// Peg length (mm). Default 40.
    pub peg_length_mm: f64,
    /// Sides of the polygons that stand for circles. Default 64.
    pub round_sides: usize,
}

impl Default for AssemblyParams {
    fn default() -> Self {
        Self {
            clearance_mm: 0.1,
            chamfer_mm: 0.0,
            depth_mm: 15.0,
            peg_length_mm: 40.0,
            round_sides: 64,
        }
    }
}

impl AssemblyParams {
    /// The chapter's chamfered variant (0.707 mm legs).
    pub fn chamfered() -> Self {
        Self {
            chamfer_mm: 0.707,
            ..Self::default()
        }
    }
}

/// A peg and its hole.
pub struct Assembly {
    /// Which assembly.
    pub shape: PegShape,
    /// The peg (tip at its origin, along `+y`).
    pub peg: Compound,
    /// The plate with the hole (face `y = 0`).
    pub hole: Compound,
    /// Hole depth (mm).
    pub depth_mm: f64,
}

impl std::fmt::Debug for Assembly {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Assembly")
            .field("shape", &self.shape)
            .field("depth_mm", &self.depth_mm)
            .finish_non_exhaustive()
    }
}

/// Builds the assembly `shape` with `params`.
pub fn assembly(shape: PegShape, params: &AssemblyParams) -> Result<Assembly> {
    let (pieces, outline) = shape.profiles(params.round_sides.max(8));
    let mut peg = Vec::with_capacity(pieces.len());
    for p in &pieces {
        peg.push((
            Pose::IDENTITY,
            prism(p, 0.0, params.peg_length_mm, params.chamfer_mm)?,
        ));
    }
    let hole_outline = if shape == PegShape::Round {
        circle(
            0.0,
            0.0,
            5.0 + 0.5 * params.clearance_mm,
            params.round_sides.max(8),
            true,
        )
    } else {
        offset_polygon(&outline, 0.5 * params.clearance_mm)?
    };
    let plate = plate_with_hole(
        &hole_outline,
        &PlateParams {
            depth_mm: params.depth_mm,
            wall_mm: 4.0,
            chamfer_mm: params.chamfer_mm,
            face_rise_mm: 0.0,
        },
    )?;
    Ok(Assembly {
        shape,
        peg: compound("peg", peg)?,
        hole: compound("hole plate", plate)?,
        depth_mm: params.depth_mm,
    })
}

/// A round peg of `radius_mm` in a hole of `hole_radius_mm` (sharp edges), for Whitney's
/// wedging analysis.
pub fn round_peg(
    radius_mm: f64,
    hole_radius_mm: f64,
    depth_mm: f64,
    sides: usize,
) -> Result<Assembly> {
    let peg = prism(&circle(0.0, 0.0, radius_mm, sides, false), 0.0, 40.0, 0.0)?;
    let plate = plate_with_hole(
        &circle(0.0, 0.0, hole_radius_mm, sides, true),
        &PlateParams {
            depth_mm,
            wall_mm: 4.0,
            chamfer_mm: 0.0,
            face_rise_mm: 0.0,
        },
    )?;
    Ok(Assembly {
        shape: PegShape::Round,
        peg: compound("peg", vec![(Pose::IDENTITY, peg)])?,
        hole: compound("hole plate", plate)?,
        depth_mm,
    })
}
