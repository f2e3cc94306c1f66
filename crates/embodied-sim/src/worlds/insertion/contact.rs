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
