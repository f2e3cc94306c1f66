//! The two-pad gel grasp and the position-controlled arm.
//!
//! The gripper closes along its `x` axis on two gel pads (GelSight-Mini-like elastomer).
//! Held, the object is tied to the gripper by a 6-DOF spring at the pad centre whose
//! stiffnesses follow from the gel's linear elasticity over the contact patch (area `A`,
//! sides `a` along `y`, `b` along `z`, gel thickness `h`, shear modulus `G`, incompressible
//! so `E = 3G`), both pads in parallel:
//!
//! ```text
//! shear (y, z):      k_s = 2 G A / h          squeeze (x):        k_n = 2 E A / h
//! twist (about x):   2 G A (a^2 + b^2) / (12 h)
//! tilt about y:      2 E A b^2 / (12 h)       tilt about z:       2 E A a^2 / (12 h)
//! ```
//!
//! The pads hold by friction: when the spring's shear force exceeds
//! `2 mu_pad F_grip` (two pads, Coulomb), the object slips in the grasp: the spring's rest
//! point moves (a return mapping, as in elasto-plastic friction) so that the shear force
//! stays on the limit, as a hard push makes a real key slip between the fingers.

use nalgebra::{Isometry3, Matrix3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};

use embodied_core::so3;

use super::solver::Potential;
use super::{Error, Result};

/// Grasp parameters (documented defaults of a GelSight-Mini-like pad on a key head).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspParams {
    /// Gel shear modulus (MPa = N/mm^2). Default 0.15 (a soft silicone, Shore 00 ~ 50).
    pub shear_modulus_mpa: f64,
    /// Gel thickness (mm). Default 4.
    pub gel_thickness_mm: f64,
    /// Contact patch side along the gripper's `y` axis (mm). Default 10.
    pub patch_y_mm: f64,
    /// Contact patch side along the gripper's `z` axis (mm). Default 8.
    pub patch_z_mm: f64,
    /// Squeeze force of the gripper on each pad (N). Default 15.
    pub grip_force_n: f64,
    /// Coulomb friction between gel and object. Default 1.0.
    pub pad_friction: f64,
    /// The pad centre in the object's frame (mm). Default `(0, 30, 0)`: the key head,
    /// 30 mm behind the tip.
    pub pad_center_in_object_mm: Vector3<f64>,
    /// Mass of the held object (kg), pulled along world `-z` by gravity at the pad centre.
    /// Default 0.01.
    pub object_mass_kg: f64,
}

impl Default for GraspParams {
    fn default() -> Self {
        Self {
            shear_modulus_mpa: 0.15,
            gel_thickness_mm: 4.0,
            patch_y_mm: 10.0,
            patch_z_mm: 8.0,
            grip_force_n: 15.0,
            pad_friction: 1.0,
            pad_center_in_object_mm: Vector3::new(0.0, 30.0, 0.0),
            object_mass_kg: 0.01,
        }
    }
}

impl GraspParams {
    fn validate(&self) -> Result<()> {
        let positive = [
            ("shear_modulus_mpa", self.shear_modulus_mpa),
            ("gel_thickness_mm", self.gel_thickness_mm),
            ("patch_y_mm", self.patch_y_mm),
            ("patch_z_mm", self.patch_z_mm),
            ("grip_force_n", self.grip_force_n),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("must be finite and > 0, got {v}"),
                ));
            }
        }
        if !(self.pad_friction.is_finite() && self.pad_friction >= 0.0) {
            return Err(Error::invalid("pad_friction", "must be finite and >= 0"));
        }
        if !(self.object_mass_kg.is_finite() && self.object_mass_kg >= 0.0) {
            return Err(Error::invalid("object_mass_kg", "must be finite and >= 0"));
        }
        if !self.pad_center_in_object_mm.iter().all(|v| v.is_finite()) {
            return Err(Error::invalid("pad_center_in_object_mm", "must be finite"));
        }
        Ok(())
    }

    /// Translational stiffness in the gripper frame, `(k_x, k_y, k_z)` (N/mm).
    pub fn translational_stiffness_n_per_mm(&self) -> Vector3<f64> {
        let area = self.patch_y_mm * self.patch_z_mm;
        let g = self.shear_modulus_mpa;
        let e = 3.0 * g;
        let h = self.gel_thickness_mm;
        Vector3::new(2.0 * e * area / h, 2.0 * g * area / h, 2.0 * g * area / h)
    }

    /// Rotational stiffness in the gripper frame, about `(x, y, z)` (N mm / rad).
    pub fn rotational_stiffness_nmm_per_rad(&self) -> Vector3<f64> {
        let (a, b) = (self.patch_y_mm, self.patch_z_mm);
        let area = a * b;
        let g = self.shear_modulus_mpa;
        let e = 3.0 * g;
        let h = self.gel_thickness_mm;
        Vector3::new(
            2.0 * g * area * (a * a + b * b) / (12.0 * h),
            2.0 * e * area * b * b / (12.0 * h),
            2.0 * e * area * a * a / (12.0 * h),
        )
    }

    /// The shear force at which the object starts to slip in the grasp (N):
    /// `2 mu_pad F_grip`.
    pub fn slip_force_n(&self) -> f64 {
        2.0 * self.pad_friction * self.grip_force_n
    }
}

/// Standard gravity (m/s^2).
const GRAVITY_MPS2: f64 = 9.81;

/// The grasp spring between the gripper and the held object (see the module docs).
#[derive(Debug, Clone)]
pub struct Grasp {
    params: GraspParams,
    k_t: Vector3<f64>,
    k_r: Vector3<f64>,
    /// Where the object rests in the gripper when the spring is relaxed.
    gripper_from_object_rest: Isometry3<f64>,
    /// The gripper pose the potential is evaluated against.
    world_from_gripper: Isometry3<f64>,
    /// Accumulated slip of the rest point in the gripper frame (mm).
    slip_mm: Vector3<f64>,
}

impl Grasp {
    /// A grasp holding the object at rest exactly at the gripper frame.
    pub fn new(params: GraspParams) -> Result<Self> {
        params.validate()?;
        Ok(Self {
            k_t: params.translational_stiffness_n_per_mm(),
            k_r: params.rotational_stiffness_nmm_per_rad(),
            params,
            gripper_from_object_rest: Isometry3::identity(),
            world_from_gripper: Isometry3::identity(),
            slip_mm: Vector3::zeros(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &GraspParams {
        &self.params
    }

    /// Sets the gripper pose the spring pulls toward.
    pub fn set_gripper(&mut self, world_from_gripper: Isometry3<f64>) {
        self.world_from_gripper = world_from_gripper;
    }

    /// Total slip of the object in the grasp so far (gripper frame, mm).
    pub fn slip_mm(&self) -> Vector3<f64> {
        self.slip_mm
    }

    /// Where the spring would put the object (world frame).
    pub fn world_from_object_rest(&self) -> Isometry3<f64> {
        self.world_from_gripper * self.gripper_from_object_rest
    }

    /// Translational and rotational deviation of the object from rest at the pad centre,
    /// in the gripper frame (mm, rad).
    fn deviation(&self, world_from_object: &Isometry3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let c: nalgebra::Point3<f64> = self.params.pad_center_in_object_mm.into();
        let rest = self.world_from_object_rest();
        let e_world = world_from_object * c - rest * c;
        let r_world = so3::log_quat(&(world_from_object.rotation * rest.rotation.inverse()));
        let to_gripper = self.world_from_gripper.rotation.inverse();
        (to_gripper * e_world, to_gripper * r_world)
    }

    /// The force (N) and torque about the pad centre (N mm) the spring exerts on the
    /// object, in the gripper frame.
    pub fn spring_wrench_in_gripper(
        &self,
        world_from_object: &Isometry3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let (e, r) = self.deviation(world_from_object);
        (-self.k_t.component_mul(&e), -self.k_r.component_mul(&r))
    }

    /// The force the spring exerts on the object in the world frame (N).
    pub fn spring_force_world(&self, world_from_object: &Isometry3<f64>) -> Vector3<f64> {
        self.world_from_gripper.rotation * self.spring_wrench_in_gripper(world_from_object).0
    }

    /// Applies Coulomb slip at the pads: when the shear force (gripper `y, z`) exceeds
    /// [`GraspParams::slip_force_n`], the rest point moves so that it lies on the limit.
    /// Returns the slip of this call (mm, gripper frame).
    pub fn slip(&mut self, world_from_object: &Isometry3<f64>) -> Vector3<f64> {
        let (e, _) = self.deviation(world_from_object);
        let shear = Vector3::new(0.0, self.k_t.y * e.y, self.k_t.z * e.z);
        let limit = self.params.slip_force_n();
        let norm = shear.norm();
        if norm <= limit {
            return Vector3::zeros();
        }
        let scale = 1.0 - limit / norm;
        let step = Vector3::new(0.0, e.y * scale, e.z * scale);
        // Moving the rest point by `step` in the gripper frame reduces the deviation by it.
        self.gripper_from_object_rest =
            Isometry3::from_parts(Translation3::from(step), UnitQuaternion::identity())
                * self.gripper_from_object_rest;
        self.slip_mm += step;
        step
    }
}

impl Potential for Grasp {
    fn quadratic_at(&self, world_from_object: &Isometry3<f64>) -> (Matrix6<f64>, Vector6<f64>) {
        let rg = self.world_from_gripper.rotation.to_rotation_matrix();
        let k_t = rg.matrix() * Matrix3::from_diagonal(&self.k_t) * rg.matrix().transpose();
        let k_r = rg.matrix() * Matrix3::from_diagonal(&self.k_r) * rg.matrix().transpose();
        let (e_g, r_g) = self.deviation(world_from_object);
        let e = rg * e_g;
        let r = rg * r_g;
        // d(pad point) = dx + dtheta x rho = [I, -hat(rho)] dq.
        let rho = world_from_object.rotation * self.params.pad_center_in_object_mm;
        let mut j = Matrix6::identity();
        j.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-so3::hat(&rho)));
        let mut k = Matrix6::zeros();
        k.fixed_view_mut::<3, 3>(0, 0).copy_from(&k_t);
        k.fixed_view_mut::<3, 3>(3, 3).copy_from(&k_r);
        let p = j.transpose() * k * j;
        let mut dev = Vector6::zeros();
        dev.fixed_rows_mut::<3>(0).copy_from(&e);
        dev.fixed_rows_mut::<3>(3).copy_from(&r);
        let mut g = j.transpose() * k * dev;
        // Gravity at the centre of mass, taken at the pad centre (the key's head or the
        // peg's grasped end carries the mass): potential -f . x_com, gradient -J' f.
        let f = Vector3::new(0.0, 0.0, -self.params.object_mass_kg * GRAVITY_MPS2);
        let moment = rho.cross(&f);
        for i in 0..3 {
            g[i] -= f[i];
            g[i + 3] -= moment[i];
        }
        (p, g)
    }
}

/// Arm parameters: a calibrated, position-controlled arm (millimetres, as the UR arm of
/// the dissertation) with a rate limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmParams {
    /// Top translational speed of the gripper (mm/s). Default 20.
    pub max_speed_mm_s: f64,
    /// Top rotational speed (deg/s). Default 30.
    pub max_rate_deg_s: f64,
}

impl Default for ArmParams {
    fn default() -> Self {
        Self {
            max_speed_mm_s: 20.0,
            max_rate_deg_s: 30.0,
        }
    }
}

/// The arm: moves the gripper toward the commanded pose at most at its rate limits.
#[derive(Debug, Clone)]
pub struct Arm {
    params: ArmParams,
    world_from_gripper: Isometry3<f64>,
}

impl Arm {
    /// An arm whose gripper starts at `world_from_gripper`.
    pub fn new(params: ArmParams, world_from_gripper: Isometry3<f64>) -> Result<Self> {
        if !(params.max_speed_mm_s > 0.0 && params.max_rate_deg_s > 0.0) {
            return Err(Error::invalid(
                "ArmParams",
                format!(
                    "rate limits must be > 0, got {} mm/s and {} deg/s",
                    params.max_speed_mm_s, params.max_rate_deg_s
                ),
            ));
        }
        Ok(Self {
            params,
            world_from_gripper,
        })
    }

    /// The gripper pose (world frame).
    pub fn world_from_gripper(&self) -> &Isometry3<f64> {
        &self.world_from_gripper
    }

    /// Moves toward `command` for `dt_s` seconds at most at the rate limits.
    pub fn step(&mut self, command: &Isometry3<f64>, dt_s: f64) {
        let dt = dt_s.max(0.0);
        let dx = command.translation.vector - self.world_from_gripper.translation.vector;
        let max_dx = self.params.max_speed_mm_s * dt;
        let dx = if dx.norm() > max_dx {
            dx * (max_dx / dx.norm())
        } else {
            dx
        };
        let dr = so3::log_quat(&(command.rotation * self.world_from_gripper.rotation.inverse()));
        let max_dr = self.params.max_rate_deg_s.to_radians() * dt;
        let dr = if dr.norm() > max_dr {
            dr * (max_dr / dr.norm())
        } else {
            dr
        };
        self.world_from_gripper = Isometry3::from_parts(
            (self.world_from_gripper.translation.vector + dx).into(),
            so3::exp_quat(&dr) * self.world_from_gripper.rotation,
        );
    }
}
