//! Shared fixtures: boxes, flat plates and a plain spring potential.

use embodied_core::so3;
use embodied_sim::worlds::insertion::Potential;
use nalgebra::{Isometry3, Matrix6, Vector3, Vector6};
use parry3d::math::{Pose, Vec3};
use parry3d::shape::{Compound, SharedShape};

/// A box of half extents `h` (mm) centred at `c` in its body frame, as a one-piece compound.
pub fn boxed(c: [f64; 3], h: [f64; 3]) -> Compound {
    Compound::new(vec![(
        Pose::from_translation(Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32)),
        SharedShape::cuboid(h[0] as f32, h[1] as f32, h[2] as f32),
    )])
}

/// A flat plate whose face is `y = 0`, material below (60 x 10 x 60 mm).
pub fn flat_plate() -> Compound {
    boxed([0.0, -5.0, 0.0], [30.0, 5.0, 30.0])
}

/// A linear spring pulling the body's origin toward `target` (stiffness `k` N/mm, `k_rot`
/// N mm/rad), plus a constant force `force_n` at the origin.
pub struct SpringTo {
    pub target: Isometry3<f64>,
    pub k: f64,
    pub k_rot: f64,
    pub force_n: Vector3<f64>,
}

impl Potential for SpringTo {
    fn quadratic_at(&self, pose: &Isometry3<f64>) -> (Matrix6<f64>, Vector6<f64>) {
        let mut p = Matrix6::zeros();
        for i in 0..3 {
            p[(i, i)] = self.k;
            p[(i + 3, i + 3)] = self.k_rot;
        }
        let e = pose.translation.vector - self.target.translation.vector;
        let r = so3::log_quat(&(pose.rotation * self.target.rotation.inverse()));
        let mut g = Vector6::zeros();
        for i in 0..3 {
            g[i] = self.k * e[i] - self.force_n[i];
            g[i + 3] = self.k_rot * r[i];
        }
        (p, g)
    }
}
