//! Compounds of convex pieces for keys, pegs, locks and holes (millimetres).
//!
//! Profiles are polygons in the fixture's `(x, z)` plane; the insertion axis is `y`, the
//! fixture face is `y = 0` and material lies at `y < 0`. A plate with a (possibly
//! non-convex) polygonal hole is one convex slab per hole edge: the band between the edge
//! and its offset by the wall thickness, cut by the mitre lines at its ends, so the slabs
//! tile the material around the hole without gaps and every hole face is a face of one
//! convex piece. A chamfer cuts each slab's (or each prism's) leading edge at 45 degrees.

use nalgebra::Vector2;
use parry3d::math::{Pose, Vec3};
use parry3d::shape::{Compound, SharedShape};

use super::{Error, Result};

/// A 2-D point `(x, z)` of a profile (mm).
pub type Point2 = [f64; 2];

/// Signed area of a polygon (positive when counter-clockwise in `(x, z)`).
pub fn signed_area(poly: &[Point2]) -> f64 {
    let n = poly.len();
    (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        * 0.5
}

/// The polygon counter-clockwise, checked for size and finiteness.
fn ccw(what: &'static str, poly: &[Point2]) -> Result<Vec<Point2>> {
    if poly.len() < 3 || poly.iter().flatten().any(|v| !v.is_finite()) {
        return Err(Error::Shape {
            what,
            reason: format!("a profile needs >= 3 finite vertices, got {}", poly.len()),
        });
    }
    let area = signed_area(poly);
    if area.abs() < 1e-9 {
        return Err(Error::Shape {
            what,
            reason: "the profile has zero area".into(),
        });
    }
    let mut p = poly.to_vec();
    if area < 0.0 {
        p.reverse();
    }
    Ok(p)
}

/// Outward unit normal of edge `a -> b` of a counter-clockwise polygon.
fn edge_normal(a: Point2, b: Point2) -> Vector2<f64> {
    let d = Vector2::new(b[0] - a[0], b[1] - a[1]);
    Vector2::new(d.y, -d.x).normalize()
}

/// Mitre vectors: vertex `i` of the polygon offset outward by `w` is `v_i + w m_i`.
fn mitres(poly: &[Point2]) -> Vec<Vector2<f64>> {
    let n = poly.len();
    (0..n)
        .map(|i| {
            let prev = edge_normal(poly[(i + n - 1) % n], poly[i]);
            let next = edge_normal(poly[i], poly[(i + 1) % n]);
            (prev + next) / (1.0 + prev.dot(&next)).max(1e-6)
        })
        .collect()
}

/// The polygon offset outward by `dist` mm (inward when negative), edges kept parallel.
pub fn offset_polygon(poly: &[Point2], dist: f64) -> Result<Vec<Point2>> {
    let p = ccw("offset polygon", poly)?;
    let m = mitres(&p);
    Ok(p.iter()
        .zip(&m)
        .map(|(v, m)| [v[0] + dist * m.x, v[1] + dist * m.y])
        .collect())
}

/// A regular `n`-gon approximating a circle of radius `r_mm` about `(cx, cz)`:
/// `circumscribed` puts the edges on the circle (for holes), otherwise the vertices (for
/// pegs), so the clearance is never smaller than the circles'.
pub fn circle(cx: f64, cz: f64, r_mm: f64, n: usize, circumscribed: bool) -> Vec<Point2> {
    let step = std::f64::consts::TAU / n as f64;
    let r = if circumscribed {
        r_mm / (0.5 * step).cos()
    } else {
        r_mm
    };
    (0..n)
        .map(|k| {
            let a = step * k as f64;
            [cx + r * a.cos(), cz + r * a.sin()]
        })
        .collect()
}

fn v3(x: f64, y: f64, z: f64) -> Vec3 {
    Vec3::new(x as f32, y as f32, z as f32)
}

/// A convex piece: the hull of `points` (fixture or object frame, mm).
pub fn convex_piece(what: &'static str, points: &[[f64; 3]]) -> Result<(Pose, SharedShape)> {
    let pts: Vec<Vec3> = points.iter().map(|p| v3(p[0], p[1], p[2])).collect();
    Ok((Pose::IDENTITY, hull(what, &pts)?))
}

/// An axis-aligned box from corner `lo` to corner `hi` (mm).
pub fn cuboid_piece(lo: [f64; 3], hi: [f64; 3]) -> Result<(Pose, SharedShape)> {
    if !(0..3).all(|k| hi[k] > lo[k]) {
        return Err(Error::Shape {
            what: "box",
            reason: format!("needs hi > lo on every axis, got {lo:?}..{hi:?}"),
        });
    }
    let c = v3(
        0.5 * (lo[0] + hi[0]),
        0.5 * (lo[1] + hi[1]),
        0.5 * (lo[2] + hi[2]),
    );
    let h = v3(
        0.5 * (hi[0] - lo[0]),
        0.5 * (hi[1] - lo[1]),
        0.5 * (hi[2] - lo[2]),
    );
    Ok((
        Pose::from_translation(c),
        SharedShape::cuboid(h.x, h.y, h.z),
    ))
}

fn hull(what: &'static str, points: &[Vec3]) -> Result<SharedShape> {
    SharedShape::convex_hull(points).ok_or_else(|| Error::Shape {
        what,
        reason: "the convex hull of the piece is degenerate".into(),
    })
}

/// A convex prism of the convex `profile` between `y_tip` and `y_back` (`y_tip <
/// y_back`), its tip edge chamfered by `chamfer_mm` at 45 degrees (0 for none).
pub fn prism(profile: &[Point2], y_tip: f64, y_back: f64, chamfer_mm: f64) -> Result<SharedShape> {
    if !(y_back - y_tip > chamfer_mm && chamfer_mm >= 0.0) {
        return Err(Error::Shape {
            what: "prism",
            reason: format!(
                "needs y_back - y_tip > chamfer >= 0, got {y_tip}..{y_back}, chamfer {chamfer_mm}"
            ),
        });
    }
    let p = ccw("prism profile", profile)?;
    let mut pts = Vec::with_capacity(3 * p.len());
    for v in &p {
        pts.push(v3(v[0], y_back, v[1]));
        pts.push(v3(v[0], y_tip + chamfer_mm, v[1]));
    }
    if chamfer_mm > 0.0 {
        for v in offset_polygon(&p, -chamfer_mm)? {
            pts.push(v3(v[0], y_tip, v[1]));
        }
    } else {
        for v in &p {
            pts.push(v3(v[0], y_tip, v[1]));
        }
    }
    hull("prism", &pts)
}

/// Parameters of a plate with a hole.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlateParams {
    /// Depth of the hole below the face (mm); a floor closes it there.
    pub depth_mm: f64,
    /// Wall thickness around the hole (mm).
    pub wall_mm: f64,
    /// 45-degree chamfer leg at the hole's edge (mm; 0 for a sharp edge).
    pub chamfer_mm: f64,
    /// Height of the face at the wall's outer edge above the hole's edge (mm): > 0 a face
    /// that slopes toward the opening, < 0 one that slopes away (a raised keyhole), 0 flat.
    pub face_rise_mm: f64,
}

/// The convex pieces (in the fixture frame) of a plate at `y in [-depth, 0]` with the
/// polygonal `hole` (any simple polygon), a floor at `y = -depth`, and an optional chamfer.
pub fn plate_with_hole(hole: &[Point2], params: &PlateParams) -> Result<Vec<(Pose, SharedShape)>> {
    let PlateParams {
        depth_mm,
        wall_mm,
        chamfer_mm,
        face_rise_mm,
    } = *params;
    if !(depth_mm > chamfer_mm
        && wall_mm > chamfer_mm
        && chamfer_mm >= 0.0
        && face_rise_mm.is_finite()
        && depth_mm + face_rise_mm.min(0.0) > 0.0)
    {
        return Err(Error::Shape {
            what: "plate",
            reason: format!(
                "needs depth and wall > chamfer >= 0 and a face above the floor, got depth {depth_mm}, wall {wall_mm}, chamfer {chamfer_mm}, rise {face_rise_mm}"
            ),
        });
    }
    let p = ccw("hole profile", hole)?;
    let m = mitres(&p);
    let n = p.len();
    let mut pieces = Vec::with_capacity(n + 1);
    for i in 0..n {
        let j = (i + 1) % n;
        let (a, b) = (
            Vector2::new(p[i][0], p[i][1]),
            Vector2::new(p[j][0], p[j][1]),
        );
        // Largest wall (<= wall_mm) for which this slab's outer edge keeps its direction.
        let dir = b - a;
        let shrink = (m[j] - m[i]).dot(&dir);
        let mut w = wall_mm;
        if shrink < 0.0 {
            w = w.min(0.9 * dir.norm_squared() / -shrink);
        }
        let c = chamfer_mm.min(0.5 * w);
        // The face rises linearly with the distance from the hole's edge.
        let rise = |o: f64| face_rise_mm * o / wall_mm;
        let mut pts = Vec::with_capacity(10);
        for (v, mv) in [(a, m[i]), (b, m[j])] {
            let at = |o: f64, y: f64| v3(v.x + o * mv.x, y, v.y + o * mv.y);
            pts.push(at(0.0, -depth_mm));
            pts.push(at(w, -depth_mm));
            pts.push(at(w, rise(w)));
            if c > 0.0 {
                pts.push(at(0.0, -c));
                pts.push(at(c, rise(c)));
            } else {
                pts.push(at(0.0, 0.0));
            }
        }
        pieces.push((Pose::IDENTITY, hull("hole wall slab", &pts)?));
    }
    // The floor: a box under the hole and its walls.
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for v in &p {
        for k in 0..2 {
            lo[k] = lo[k].min(v[k] - wall_mm);
            hi[k] = hi[k].max(v[k] + wall_mm);
        }
    }
    let floor_half = v3(0.5 * (hi[0] - lo[0]), 1.0, 0.5 * (hi[1] - lo[1]));
    let floor_center = v3(
        0.5 * (hi[0] + lo[0]),
        -depth_mm - 1.0,
        0.5 * (hi[1] + lo[1]),
    );
    pieces.push((
        Pose::from_translation(floor_center),
        SharedShape::cuboid(floor_half.x, floor_half.y, floor_half.z),
    ));
    Ok(pieces)
}

/// A compound of `pieces`, or an error when there are none.
pub fn compound(what: &'static str, pieces: Vec<(Pose, SharedShape)>) -> Result<Compound> {
    if pieces.is_empty() {
        return Err(Error::Shape {
            what,
            reason: "a compound needs at least one piece".into(),
        });
    }
    Ok(Compound::new(pieces))
}
