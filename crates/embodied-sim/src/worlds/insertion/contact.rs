//! Contact points between the held object and the fixture, from parry's contact manifolds.
//!
//! Both bodies are compounds of convex pieces (a triangle mesh reports nothing for a fully
//! embedded part, and one convex piece per flat face avoids ghost normals at shared edges).
//! Each manifold point within the prediction distance becomes one [`Contact`]: the point on
//! the object, the unit normal pointing from the object into the fixture, and the signed
//! gap `phi` (negative when penetrating). The linearized gap after a pose increment
//! `dq = (dx, dtheta)` is `phi - n . (dx + dtheta x r)`, the rows of (Pang & Tedrake's)
//! contact Jacobian.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use parry3d::bounding_volume::BoundingVolume;
use parry3d::math::{Pose as ParryPose, Rot3, Vec3};
use parry3d::query::{ContactManifold, DefaultQueryDispatcher, PersistentQueryDispatcher};
use parry3d::shape::Compound;

use super::{Error, Result};

/// One contact point of the held object with the fixture (world frame, millimetres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// The contact point on the object's surface.
    pub point_mm: Vector3<f64>,
    /// Unit normal from the object into the fixture; the object separates along `-normal`.
    pub normal: Vector3<f64>,
    /// Signed gap along the normal (negative: penetration depth).
    pub gap_mm: f64,
}

/// Converts a world pose (f64, nalgebra) to parry's f32 pose.
pub(crate) fn to_parry(pose: &Isometry3<f64>) -> ParryPose {
    let t = pose.translation.vector;
    let q = pose.rotation.coords; // [x, y, z, w]
    ParryPose::from_parts(
        Vec3::new(t.x as f32, t.y as f32, t.z as f32),
        Rot3::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32).normalize(),
    )
}

fn from_parry(v: Vec3) -> Vector3<f64> {
    Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

/// Finds the contacts of a held compound against a fixed compound. Each pair of convex
/// pieces keeps its parry manifold between calls (its point buffer and the warm start of
/// the convex-convex query), and the fixture's BVH (built with the compound) culls the
/// pairs, so a query in steady state allocates nothing.
pub struct ContactFinder {
    prediction_mm: f64,
    /// One manifold per (object piece, fixture piece), row-major by object piece.
    manifolds: Vec<ContactManifold<(), ()>>,
    /// Piece counts `(object, fixture)` the manifolds were laid out for.
    layout: (usize, usize),
}

impl std::fmt::Debug for ContactFinder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ContactFinder")
            .field("prediction_mm", &self.prediction_mm)
            .field("layout", &self.layout)
            .finish()
    }
}

impl ContactFinder {
    /// A finder that reports points closer than `prediction_mm` (> 0).
    pub fn new(prediction_mm: f64) -> Result<Self> {
        if !(prediction_mm.is_finite() && prediction_mm > 0.0) {
            return Err(Error::invalid(
                "prediction_mm",
                format!("the contact prediction distance must be > 0 mm, got {prediction_mm}"),
            ));
        }
        Ok(Self {
            prediction_mm,
            manifolds: Vec::new(),
            layout: (0, 0),
        })
    }

    /// The prediction distance (mm).
    pub fn prediction_mm(&self) -> f64 {
        self.prediction_mm
    }

    /// Writes into `out` the contacts of `object` at `world_from_object` with `fixture` at
    /// `world_from_fixture`.
    pub fn find(
        &mut self,
        object: &Compound,
        world_from_object: &Isometry3<f64>,
        fixture: &Compound,
        world_from_fixture: &Isometry3<f64>,
        out: &mut Vec<Contact>,
    ) -> Result<()> {
        out.clear();
        let (parts1, parts2) = (object.shapes(), fixture.shapes());
        let layout = (parts1.len(), parts2.len());
        if self.layout != layout {
            self.manifolds.clear();
            self.manifolds
                .resize_with(layout.0 * layout.1, ContactManifold::new);
            self.layout = layout;
        }
        let pose1 = to_parry(world_from_object);
        let pose2 = to_parry(world_from_fixture);
        let fixture_from_object = pose2.inv_mul(&pose1);
        let prediction = self.prediction_mm as f32;
        for (i, (part_pos1, part1)) in parts1.iter().enumerate() {
            let fixture_from_part1 = fixture_from_object * *part_pos1;
            let aabb = part1.compute_aabb(&fixture_from_part1).loosened(prediction);
            let world_from_part1 = pose1 * *part_pos1;
            for j in fixture.bvh().intersect_aabb(&aabb) {
                let j = j as usize;
                let Some((part_pos2, part2)) = parts2.get(j) else {
                    continue;
                };
                let manifold = &mut self.manifolds[i * layout.1 + j];
                let part1_from_part2 = fixture_from_part1.inv_mul(part_pos2);
                DefaultQueryDispatcher
                    .contact_manifold_convex_convex(
                        &part1_from_part2,
                        part1.as_ref(),
                        part2.as_ref(),
                        None,
                        None,
                        prediction,
                        manifold,
                    )
                    .map_err(|_| Error::ContactUnsupported)?;
                let normal = from_parry(world_from_part1.rotation * manifold.local_n1);
                for p in &manifold.points {
                    if f64::from(p.dist) > self.prediction_mm {
                        continue;
                    }
                    push_unique(
                        out,
                        Contact {
                            point_mm: from_parry(world_from_part1.transform_point(p.local_p1)),
                            normal,
                            gap_mm: f64::from(p.dist),
                        },
                    );
                }
            }
        }
        Ok(())
    }
}

/// Two contacts closer than this (mm) with the same normal are one constraint.
const SAME_POINT_MM: f64 = 1e-4;

/// Adds `c` to `out` unless a contact at the same point with the same normal is there
/// already (adjacent pieces and face clipping report shared points more than once; a
/// repeated friction cone is the same constraint twice and only costs solver time). Of
/// two such reports the smaller gap is kept.
fn push_unique(out: &mut Vec<Contact>, c: Contact) {
    let same = out.iter_mut().find(|o| {
        (o.point_mm - c.point_mm).norm() < SAME_POINT_MM && o.normal.dot(&c.normal) > 1.0 - 1e-6
    });
    match same {
        Some(o) => o.gap_mm = o.gap_mm.min(c.gap_mm),
        None => out.push(c),
    }
}

/// Applies the increment `dq = (dx_mm, dtheta_rad)` (world frame) to a pose: the origin
/// moves by `dx`, the orientation turns by `exp(dtheta)` about the origin.
pub fn apply_increment(pose: &Isometry3<f64>, dq: &[f64; 6]) -> Isometry3<f64> {
    let dx = Vector3::new(dq[0], dq[1], dq[2]);
    let dtheta = Vector3::new(dq[3], dq[4], dq[5]);
    Isometry3::from_parts(
        (pose.translation.vector + dx).into(),
        UnitQuaternion::from_scaled_axis(dtheta) * pose.rotation,
    )
}

/// The rows `[n', (r x n)']` mapping `dq` to the motion along `n` of the material point at
/// `point` of a body whose origin is `origin`.
pub(crate) fn jacobian_row(
    point: &Vector3<f64>,
    origin: &Point3<f64>,
    n: &Vector3<f64>,
) -> [f64; 6] {
    let r = point - origin.coords;
    let rxn = r.cross(n);
    [n.x, n.y, n.z, rxn.x, rxn.y, rxn.z]
}

/// Two unit tangents completing `n` to an orthonormal frame.
pub(crate) fn tangents(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if n.x.abs() < 0.6 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let t1 = n.cross(&helper).normalize();
    let t2 = n.cross(&t1);
    (t1, t2)
}

/// Gap tolerance (mm) of [`reduce_coplanar`]'s implication test (f32 contact data).
const IMPLIED_GAP_MM: f64 = 1e-6;

/// Scratch of [`reduce_coplanar`] (kept between calls so that it allocates nothing).
#[derive(Debug, Default)]
pub struct Reduction {
    taken: Vec<bool>,
    group: Vec<usize>,
    /// In-plane coordinates of the group's points.
    plane: Vec<[f64; 2]>,
    order: Vec<usize>,
    hull: Vec<usize>,
}

/// Writes into `out` the contacts of `contacts` that the others do not imply.
///
/// Points with one normal on one fixture plane (`n . p + gap` equal) form a group. A
/// point of a group inside its in-plane convex hull, whose gap is at least the gap
/// interpolated from the hull vertices around it, is implied by them: the cone constraint
/// `gap - n . v(r) >= mu |T v(r)|` is concave in the point `(rho, h)` (in-plane position,
/// height along `n` with `gap = const - h`) and decreasing in `h` while `mu |dtheta| < 1`
/// (the trust region keeps `|dtheta| <= 0.015` rad), so it holds there when it holds at
/// the vertices. The program keeps its answer and its total contact wrench; only the
/// number of cones drops (a key's flat blade on a keyway wall: dozens of points, a hull
/// of a few).
pub fn reduce_coplanar(contacts: &[Contact], out: &mut Vec<Contact>, s: &mut Reduction) {
    out.clear();
    s.taken.clear();
    s.taken.resize(contacts.len(), false);
    for i in 0..contacts.len() {
        if s.taken[i] {
            continue;
        }
        let n = contacts[i].normal;
        let plane_offset = |c: &Contact| n.dot(&c.point_mm) + c.gap_mm;
        let d = plane_offset(&contacts[i]);
        s.taken[i] = true;
        s.group.clear();
        s.group.push(i);
        for (j, c) in contacts.iter().enumerate().skip(i + 1) {
            // Normals come from f32 geometry: unit to about 1e-7.
            if !s.taken[j]
                && c.normal.dot(&n) > 1.0 - 1e-6
                && (plane_offset(c) - d).abs() < SAME_POINT_MM
            {
                s.taken[j] = true;
                s.group.push(j);
            }
        }
        reduce_group(contacts, out, s, &n);
    }
}

/// Pushes the group's hull vertices and the points they do not imply.
fn reduce_group(contacts: &[Contact], out: &mut Vec<Contact>, s: &mut Reduction, n: &Vector3<f64>) {
    let (t1, t2) = tangents(n);
    s.plane.clear();
    s.plane.extend(
        s.group
            .iter()
            .map(|&j| [t1.dot(&contacts[j].point_mm), t2.dot(&contacts[j].point_mm)]),
    );
    convex_hull(&s.plane, &mut s.order, &mut s.hull);
    if s.hull.len() < 3 {
        out.extend(s.group.iter().map(|&j| contacts[j]));
        return;
    }
    for (k, &j) in s.group.iter().enumerate() {
        let on_hull = s.hull.contains(&k);
        if on_hull || !implied(k, &s.plane, &s.hull, contacts, &s.group) {
            out.push(contacts[j]);
        }
    }
}

/// Whether group point `k` lies in a fan triangle of the hull with a gap at least the
/// triangle's interpolated gap.
fn implied(
    k: usize,
    plane: &[[f64; 2]],
    hull: &[usize],
    contacts: &[Contact],
    group: &[usize],
) -> bool {
    let p = plane[k];
    let gap = |m: usize| contacts[group[m]].gap_mm;
    let a = hull[0];
    for w in hull[1..].windows(2) {
        let (b, c) = (w[0], w[1]);
        let (pa, pb, pc) = (plane[a], plane[b], plane[c]);
        let det = (pb[0] - pa[0]) * (pc[1] - pa[1]) - (pc[0] - pa[0]) * (pb[1] - pa[1]);
        if det.abs() < 1e-12 {
            continue;
        }
        let l1 = ((p[0] - pa[0]) * (pc[1] - pa[1]) - (pc[0] - pa[0]) * (p[1] - pa[1])) / det;
        let l2 = ((pb[0] - pa[0]) * (p[1] - pa[1]) - (p[0] - pa[0]) * (pb[1] - pa[1])) / det;
        let l0 = 1.0 - l1 - l2;
        if l0 >= -1e-9 && l1 >= -1e-9 && l2 >= -1e-9 {
            let interpolated = l0 * gap(a) + l1 * gap(b) + l2 * gap(c);
            return gap(k) >= interpolated - IMPLIED_GAP_MM;
        }
    }
    false
}

/// Indices (into `points`) of the convex hull's vertices, counter-clockwise, collinear
/// points dropped (Andrew's monotone chain); `order` is scratch.
fn convex_hull(points: &[[f64; 2]], order: &mut Vec<usize>, hull: &mut Vec<usize>) {
    order.clear();
    order.extend(0..points.len());
    order.sort_unstable_by(|&a, &b| {
        points[a][0]
            .total_cmp(&points[b][0])
            .then(points[a][1].total_cmp(&points[b][1]))
    });
    hull.clear();
    if points.len() < 3 {
        hull.extend_from_slice(order);
        return;
    }
    let cross = |o: usize, a: usize, b: usize| {
        let (o, a, b) = (points[o], points[a], points[b]);
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    // Lower hull, then upper hull; each pops points that do not turn left.
    for pass in 0..2 {
        let start = hull.len();
        for idx in 0..order.len() {
            let i = if pass == 0 {
                order[idx]
            } else {
                order[order.len() - 1 - idx]
            };
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], i) <= 1e-12
            {
                hull.pop();
            }
            hull.push(i);
        }
        hull.pop();
    }
}
