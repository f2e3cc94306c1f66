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
use parry3d::math::{Pose as ParryPose, Rot3, Vec3};
use parry3d::query::{
    ContactManifold, ContactManifoldsWorkspace, DefaultQueryDispatcher, PersistentQueryDispatcher,
};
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

/// Finds the contacts of a held compound against a fixed compound; keeps parry's manifold
/// workspace between calls so consecutive queries reuse their allocations.
pub struct ContactFinder {
    prediction_mm: f64,
    manifolds: Vec<ContactManifold<(), ()>>,
    workspace: Option<ContactManifoldsWorkspace>,
}

impl std::fmt::Debug for ContactFinder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ContactFinder")
            .field("prediction_mm", &self.prediction_mm)
            .field("manifolds", &self.manifolds.len())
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
            workspace: None,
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
        let pose1 = to_parry(world_from_object);
        let pose2 = to_parry(world_from_fixture);
        let pos12 = pose1.inv_mul(&pose2);
        DefaultQueryDispatcher
            .contact_manifolds(
                &pos12,
                object,
                fixture,
                self.prediction_mm as f32,
                &mut self.manifolds,
                &mut self.workspace,
            )
            .map_err(|_| Error::ContactUnsupported)?;
        for m in &self.manifolds {
            let part1 = m.subshape_pos1().copied().unwrap_or(ParryPose::IDENTITY);
            let world_from_part1 = pose1 * part1;
            let normal = from_parry(world_from_part1.rotation * m.local_n1);
            for p in &m.points {
                if f64::from(p.dist) > self.prediction_mm {
                    continue;
                }
                out.push(Contact {
                    point_mm: from_parry(world_from_part1.transform_point(p.local_p1)),
                    normal,
                    gap_mm: f64::from(p.dist),
                });
            }
        }
        Ok(())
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
