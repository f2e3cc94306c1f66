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
use parry3d::query::details::contact_manifold_cuboid_cuboid;
use parry3d::query::epa::EPA;
use parry3d::query::gjk::{self, CsoPoint, GJKResult, VoronoiSimplex};
use parry3d::query::{
    ContactManifold, DefaultQueryDispatcher, PersistentQueryDispatcher, TrackedContact,
};
use parry3d::shape::{
    Compound, PackedFeatureId, PolygonalFeature, PolygonalFeatureMap, Shape, ShapeType,
};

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
/// the convex-convex query, never its points: every query computes them afresh), and the
/// fixture's BVH (built with the compound) culls the pairs. EPA's buffers are kept too, so
/// once the buffers have grown to the contact set a query allocates nothing. A manifold
/// deeper than the pieces' separating-axis bound allows is recomputed or rebuilt.
pub struct ContactFinder {
    prediction_mm: f64,
    /// One manifold per (object piece, fixture piece), row-major by object piece.
    manifolds: Vec<ContactManifold<(), ()>>,
    /// Piece counts `(object, fixture)` the manifolds were laid out for.
    layout: (usize, usize),
    /// Scratch of the depth check ([`repair`]).
    check: DepthCheck,
    /// Scratch of the convex-convex queries ([`manifold_afresh`]).
    scratch: QueryScratch,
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
            check: DepthCheck::default(),
            scratch: QueryScratch::default(),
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
                manifold_afresh(
                    &mut self.scratch,
                    &part1_from_part2,
                    part1.as_ref(),
                    part2.as_ref(),
                    prediction,
                    manifold,
                )?;
                repair(
                    &mut self.check,
                    &mut self.scratch,
                    &part1_from_part2,
                    part1.as_ref(),
                    part2.as_ref(),
                    prediction,
                    manifold,
                )?;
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

/// A manifold deeper than this (mm) has its depth checked against the pieces' geometry.
const CHECKED_DEPTH_MM: f64 = 1e-3;

/// How much deeper (mm) than the pieces' geometry allows a manifold may claim to be
/// before it is rejected (f32 contact data on pieces of tens of millimetres).
const DEPTH_SLACK_MM: f64 = 1e-3;

/// Scratch of the depth check: the two pieces' vertices (in the first piece's frame) and
/// the candidate separating axes.
#[derive(Debug, Default)]
struct DepthCheck {
    vertices: [Vec<Vector3<f64>>; 2],
    faces: [Vec<Vector3<f64>>; 2],
    edges: [Vec<Vector3<f64>>; 2],
}

impl DepthCheck {
    /// Loads the pieces' geometry; `false` when a piece is neither a box nor a convex
    /// polyhedron (nothing to check against).
    fn load(&mut self, part1_from_part2: &ParryPose, part1: &dyn Shape, part2: &dyn Shape) -> bool {
        let identity = ParryPose::IDENTITY;
        for (k, (shape, pose)) in [(part1, &identity), (part2, part1_from_part2)]
            .into_iter()
            .enumerate()
        {
            let (v, f, e) = (
                &mut self.vertices[k],
                &mut self.faces[k],
                &mut self.edges[k],
            );
            v.clear();
            f.clear();
            e.clear();
            let axis = |a: Vec3| from_parry(pose.rotation * a);
            if let Some(c) = shape.as_cuboid() {
                let h = c.half_extents;
                for s in 0..8 {
                    let sign = |b: usize| if s & b == 0 { -1.0 } else { 1.0 };
                    let local = Vec3::new(sign(1) * h.x, sign(2) * h.y, sign(4) * h.z);
                    v.push(from_parry(pose.transform_point(local)));
                }
                for a in [Vec3::X, Vec3::Y, Vec3::Z] {
                    f.push(axis(a));
                    e.push(axis(a));
                }
            } else if let Some(c) = shape.as_convex_polyhedron() {
                v.extend(
                    c.points()
                        .iter()
                        .map(|p| from_parry(pose.transform_point(*p))),
                );
                f.extend(c.faces().iter().map(|face| axis(face.normal)));
                e.extend(c.edges().iter().map(|edge| axis(edge.dir)));
            } else {
                return false;
            }
        }
        true
    }

    /// Separation of the loaded pieces along the unit axis `n` pointing from the first
    /// into the second (negative: the overlap along `n`).
    fn separation(&self, n: &Vector3<f64>) -> f64 {
        let max1 = self.vertices[0]
            .iter()
            .fold(f64::NEG_INFINITY, |m, v| m.max(n.dot(v)));
        let min2 = self.vertices[1]
            .iter()
            .fold(f64::INFINITY, |m, v| m.min(n.dot(v)));
        min2 - max1
    }

    /// The largest separation over the separating-axis candidates (both pieces' face
    /// normals and the cross products of their edges, both signs) and its axis: minus
    /// an upper bound on the true penetration depth of the two convex pieces (exact for
    /// polyhedra, by the separating-axis theorem).
    fn best_axis(&self) -> (f64, Vector3<f64>) {
        let mut best = (f64::NEG_INFINITY, Vector3::y());
        let mut consider = |a: Vector3<f64>| {
            let norm = a.norm();
            if norm < 1e-6 {
                return;
            }
            for n in [a / norm, -a / norm] {
                let s = self.separation(&n);
                if s > best.0 {
                    best = (s, n);
                }
            }
        };
        for f in self.faces.iter().flatten() {
            consider(*f);
        }
        for e1 in &self.edges[0] {
            for e2 in &self.edges[1] {
                consider(e1.cross(e2));
            }
        }
        best
    }
}

/// Checks a penetrating manifold against the pieces' geometry and repairs it.
///
/// parry's polyhedron query runs GJK and, when the pieces overlap, EPA in f32. At an
/// overlap near f32 precision (a key resting on a wall's edge, which is where the solver
/// leaves contacts) EPA can return a normal that is not the minimal-overlap direction;
/// parry then clips the features that face each other along that normal (for a blade in
/// a slot: the far side of the blade against the outside of the wall) and reports points
/// centimetres deep, which its coherence test then keeps updating while the pose stays.
/// No point of a correct manifold can be deeper than the pieces' penetration depth, which
/// the separating-axis theorem bounds from above; a manifold that claims more is cleared
/// and computed again from scratch, and if that still claims more, rebuilt by clipping
/// the features along the separating axis itself.
fn repair(
    check: &mut DepthCheck,
    scratch: &mut QueryScratch,
    part1_from_part2: &ParryPose,
    part1: &dyn Shape,
    part2: &dyn Shape,
    prediction: f32,
    manifold: &mut ContactManifold<(), ()>,
) -> Result<()> {
    let deepest = |m: &ContactManifold<(), ()>| {
        m.points
            .iter()
            .fold(0.0_f64, |d, p| d.max(-f64::from(p.dist)))
    };
    let depth = deepest(manifold);
    if depth <= CHECKED_DEPTH_MM || !check.load(part1_from_part2, part1, part2) {
        return Ok(());
    }
    let (separation, axis) = check.best_axis();
    let allowed = -separation + DEPTH_SLACK_MM;
    if depth <= allowed {
        return Ok(());
    }
    // From scratch: without the warm start, GJK starts along the pieces' offset.
    manifold.local_n1 = Vec3::ZERO;
    manifold_afresh(
        scratch,
        part1_from_part2,
        part1,
        part2,
        prediction,
        manifold,
    )?;
    if deepest(manifold) <= allowed {
        return Ok(());
    }
    let (Some((pfm1, r1)), Some((pfm2, r2))) = (
        part1.as_polygonal_feature_map(),
        part2.as_polygonal_feature_map(),
    ) else {
        return Err(Error::ContactUnsupported);
    };
    let n1 = Vec3::new(axis.x as f32, axis.y as f32, axis.z as f32);
    let n2 = part1_from_part2.rotation.inverse() * -n1;
    let (mut f1, mut f2) = (PolygonalFeature::default(), PolygonalFeature::default());
    pfm1.local_support_feature(n1, &mut f1);
    pfm2.local_support_feature(n2, &mut f2);
    manifold.clear();
    PolygonalFeature::contacts(
        part1_from_part2,
        &part1_from_part2.inverse(),
        n1,
        n2,
        &f1,
        &f2,
        manifold,
        false,
    );
    for p in &mut manifold.points {
        p.local_p1 += n1 * r1;
        p.local_p2 += n2 * r2;
        p.dist -= r1 + r2;
    }
    manifold.local_n1 = n1;
    manifold.local_n2 = n2;
    Ok(())
}

/// EPA's buffers, kept between queries (GJK's simplex is a fixed-size value, made fresh
/// for each query as parry does).
#[derive(Default)]
struct QueryScratch {
    epa: EPA,
}

/// parry's convex-convex contact manifold (what
/// `DefaultQueryDispatcher::contact_manifold_convex_convex` computes), always from the
/// current pose and allocation-free for the boxes and convex polyhedra the worlds are
/// built of.
///
/// The points are cleared first, so parry's coherence never reuses them: it would keep
/// them while the pieces have turned by less than a degree and each point has slid less
/// than 1 µm, as a rigid-body engine can afford; here that hides a point that comes into
/// range (a blade turning about its tip toward the keyway's edge) and keeps a wrong
/// manifold for as long as the pose stays. The manifold's normal warm-starts GJK. Where
/// parry's polyhedron query creates an EPA per overlapping pair and copies the old points
/// (to carry solver data this finder has none of), this one reuses `scratch`; the
/// arithmetic is parry's, step for step. Other shape pairs go to parry's dispatcher.
fn manifold_afresh(
    scratch: &mut QueryScratch,
    part1_from_part2: &ParryPose,
    part1: &dyn Shape,
    part2: &dyn Shape,
    prediction: f32,
    manifold: &mut ContactManifold<(), ()>,
) -> Result<()> {
    manifold.clear();
    if let (Some(c1), Some(c2)) = (part1.as_cuboid(), part2.as_cuboid()) {
        contact_manifold_cuboid_cuboid(part1_from_part2, c1, c2, prediction, manifold);
        return Ok(());
    }
    let polyhedral = |s: &dyn Shape| {
        matches!(
            s.shape_type(),
            ShapeType::Cuboid | ShapeType::ConvexPolyhedron
        )
    };
    let pfms = (
        part1.as_polygonal_feature_map(),
        part2.as_polygonal_feature_map(),
    );
    let (true, true, Some((pfm1, r1)), Some((pfm2, r2))) =
        (polyhedral(part1), polyhedral(part2), pfms.0, pfms.1)
    else {
        return DefaultQueryDispatcher
            .contact_manifold_convex_convex(
                part1_from_part2,
                part1,
                part2,
                None,
                None,
                prediction,
                manifold,
            )
            .map_err(|_| Error::ContactUnsupported);
    };
    pfm_pfm(
        scratch,
        part1_from_part2,
        pfm1,
        r1,
        pfm2,
        r2,
        prediction,
        manifold,
    );
    Ok(())
}

/// parry's `contact_manifold_pfm_pfm` without normal constraints, coherence or contact
/// matching, on `scratch`.
#[allow(clippy::too_many_arguments)]
fn pfm_pfm(
    scratch: &mut QueryScratch,
    pos12: &ParryPose,
    pfm1: &dyn PolygonalFeatureMap,
    r1: f32,
    pfm2: &dyn PolygonalFeatureMap,
    r2: f32,
    prediction: f32,
    manifold: &mut ContactManifold<(), ()>,
) {
    let dir = manifold
        .local_n1
        .try_normalize()
        .or_else(|| pos12.translation.try_normalize())
        .unwrap_or(Vec3::X);
    let simplex = &mut VoronoiSimplex::new();
    simplex.reset(CsoPoint::from_shapes(pos12, pfm1, pfm2, dir));
    let mut result = gjk::closest_points(pos12, pfm1, pfm2, prediction + r1 + r2, true, simplex);
    if result == GJKResult::Intersection {
        result = match scratch.epa.closest_points(pos12, pfm1, pfm2, simplex) {
            Some((p1, p2_1, n)) => GJKResult::ClosestPoints(p1, p2_1, n),
            None => GJKResult::NoIntersection(Vec3::X),
        };
    }
    match result {
        GJKResult::ClosestPoints(p1, p2_1, n1) => {
            let n2 = pos12.rotation.inverse() * -n1;
            let p2 = pos12.inverse_transform_point(p2_1);
            let (mut f1, mut f2) = (PolygonalFeature::default(), PolygonalFeature::default());
            pfm1.local_support_feature_toward(n1, p1, &mut f1);
            pfm2.local_support_feature_toward(n2, p2, &mut f2);
            PolygonalFeature::contacts(pos12, &pos12.inverse(), n1, n2, &f1, &f2, manifold, false);
            manifold.points.push(TrackedContact::new(
                p1,
                p2,
                PackedFeatureId::UNKNOWN,
                PackedFeatureId::UNKNOWN,
                (p2_1 - p1).dot(n1),
            ));
            if r1 != 0.0 || r2 != 0.0 {
                for p in &mut manifold.points {
                    p.local_p1 += n1 * r1;
                    p.local_p2 += n2 * r2;
                    p.dist -= r1 + r2;
                }
            }
            manifold.local_n1 = n1;
            manifold.local_n2 = n2;
        }
        GJKResult::NoIntersection(n1) => {
            manifold.local_n1 = n1;
            manifold.local_n2 = Vec3::ZERO;
        }
        GJKResult::Intersection | GJKResult::Proximity(_) => {
            manifold.local_n1 = Vec3::ZERO;
            manifold.local_n2 = Vec3::ZERO;
        }
    }
}
