//! The insertion world: a rate-limited arm, the gel grasp, the held object and the fixed
//! fixture, advanced one control tick at a time.
//!
//! Each tick the arm moves toward the commanded gripper pose; the motion is cut into
//! substeps of at most [`WorldParams::max_substep_mm`] so that the relaxed friction cone's
//! separation (`mu |v_t|` per solve) stays small, and each substep solves the quasi-static
//! contact program, then lets the object slip in the grasp if the pads' friction is
//! exceeded (and solves again). The controller sees the gripper pose (a calibrated arm);
//! the object's pose, its depth, the contact forces and the slip are [`Truth`], for tests
//! and benchmarks only.

use nalgebra::{Isometry3, Vector3};
use parry3d::shape::Compound;

use embodied_core::so3;

use super::fixture::Setup;
use super::grasp::{Arm, ArmParams, Grasp, GraspParams};
use super::locks::SpringPins;
use super::solver::{Potential, QuasiStaticSolver, SolverParams, TickInfo};
use super::{Error, Result};

/// Success margin of (4.3): inserted once the tip is within this of the full depth (mm).
pub const INSERTED_MARGIN_MM: f64 = 0.5;

/// The grasp spring and the lock's pins acting together on the object.
struct GraspAndPins<'a> {
    grasp: &'a Grasp,
    pins: &'a SpringPins,
}

impl Potential for GraspAndPins<'_> {
    fn quadratic_at(
        &self,
        world_from_object: &Isometry3<f64>,
    ) -> (nalgebra::Matrix6<f64>, nalgebra::Vector6<f64>) {
        let (p, g) = self.grasp.quadratic_at(world_from_object);
        if self.pins.pins.is_empty() {
            return (p, g);
        }
        let (pp, gp) = self.pins.quadratic_at(world_from_object);
        (p + pp, g + gp)
    }
}

/// World parameters (with `Default`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldParams {
    /// Contact solver.
    pub solver: SolverParams,
    /// Grasp.
    pub grasp: GraspParams,
    /// Arm.
    pub arm: ArmParams,
    /// Control tick (s). Default 1/13 (the strain feedback's 13 Hz).
    pub dt_s: f64,
    /// Largest gripper motion per substep (mm; rotations count 10 mm per radian).
    /// Default 0.05.
    pub max_substep_mm: f64,
}

impl Default for WorldParams {
    fn default() -> Self {
        Self {
            solver: SolverParams::default(),
            grasp: GraspParams::default(),
            arm: ArmParams::default(),
            dt_s: 1.0 / 13.0,
            max_substep_mm: 0.05,
        }
    }
}

/// Ground truth of the world (for tests and benchmarks; never for the controller).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// The held object's pose (world = fixture frame, mm).
    pub world_from_object: Isometry3<f64>,
    /// Depth of the object's tip below the fixture face (mm; `-y` of the tip).
    pub insertion_depth_mm: f64,
    /// Contact force on the object in the last substep (world, N).
    pub contact_force_n: Vector3<f64>,
    /// Total slip of the object in the grasp (gripper frame, mm).
    pub slip_mm: Vector3<f64>,
    /// Deepest penetration seen in any substep so far (mm).
    pub max_penetration_mm: f64,
    /// Deepest penetration among the substeps of the last tick (mm).
    pub last_step_max_penetration_mm: f64,
    /// Substeps whose penetration stayed above the tolerance.
    pub flagged_substeps: usize,
    /// Substeps in which a convex program failed (counted among the flagged ones).
    pub failed_substeps: usize,
    /// Substeps solved.
    pub substeps: usize,
}

/// Poses from `[x, y, z, a, b, c]` (mm, degrees; intrinsic x-y-z Euler angles), the
/// protocol's and chapter 4's convention.
pub fn pose_from_mm_deg(p: &[f64; 6]) -> Result<Isometry3<f64>> {
    if p.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(
            "pose_mm_deg",
            format!("must be finite, got {p:?}"),
        ));
    }
    let r = so3::from_euler_xyz(p[3].to_radians(), p[4].to_radians(), p[5].to_radians());
    Ok(Isometry3::from_parts(
        Vector3::new(p[0], p[1], p[2]).into(),
        so3::rotation_to_quat(&r),
    ))
}

/// `[x, y, z, a, b, c]` (mm, degrees) of a pose; the inverse of [`pose_from_mm_deg`].
pub fn pose_to_mm_deg(pose: &Isometry3<f64>) -> [f64; 6] {
    let t = pose.translation.vector;
    let e = so3::to_euler_xyz(&pose.rotation.to_rotation_matrix());
    [
        t.x,
        t.y,
        t.z,
        e[0].to_degrees(),
        e[1].to_degrees(),
        e[2].to_degrees(),
    ]
}

/// The world (see the module docs).
pub struct InsertionWorld {
    object: Compound,
    fixture: Compound,
    world_from_fixture: Isometry3<f64>,
    params: WorldParams,
    arm: Arm,
    grasp: Grasp,
    solver: QuasiStaticSolver,
    world_from_object: Isometry3<f64>,
    t_s: f64,
    truth: Truth,
    pins: SpringPins,
    depth_mm: f64,
}

impl std::fmt::Debug for InsertionWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("InsertionWorld")
            .field("t_s", &self.t_s)
            .field("truth", &self.truth)
            .finish_non_exhaustive()
    }
}

impl InsertionWorld {
    /// A world holding `object` in the grasp with the gripper at `world_from_gripper`
    /// (the object at rest in the grasp there), `fixture` at the world origin.
    pub fn new(
        object: Compound,
        fixture: Compound,
        params: WorldParams,
        world_from_gripper: Isometry3<f64>,
    ) -> Result<Self> {
        if !(params.dt_s.is_finite() && params.dt_s > 0.0) {
            return Err(Error::invalid(
                "dt_s",
                format!("must be > 0 s, got {}", params.dt_s),
            ));
        }
        if !(params.max_substep_mm.is_finite() && params.max_substep_mm > 0.0) {
            return Err(Error::invalid("max_substep_mm", "must be > 0 mm"));
        }
        let mut grasp = Grasp::new(params.grasp)?;
        grasp.set_gripper(world_from_gripper);
        let world_from_object = grasp.world_from_object_rest();
        Ok(Self {
            object,
            fixture,
            world_from_fixture: Isometry3::identity(),
            arm: Arm::new(params.arm, world_from_gripper)?,
            solver: QuasiStaticSolver::new(params.solver)?,
            params,
            grasp,
            world_from_object,
            t_s: 0.0,
            pins: SpringPins::none(),
            depth_mm: f64::INFINITY,
            truth: Truth {
                world_from_object,
                insertion_depth_mm: -world_from_object.translation.vector.y,
                contact_force_n: Vector3::zeros(),
                slip_mm: Vector3::zeros(),
                max_penetration_mm: 0.0,
                last_step_max_penetration_mm: 0.0,
                flagged_substeps: 0,
                failed_substeps: 0,
                substeps: 0,
            },
        })
    }

    /// A world for a lock or assembly [`Setup`] (see [`super::Fixture::build`]): the
    /// grasp holds the object at the setup's pad centre, the setup's pins press on it,
    /// and [`InsertionWorld::inserted`] compares with its depth.
    pub fn from_setup(
        setup: Setup,
        mut params: WorldParams,
        world_from_gripper: Isometry3<f64>,
    ) -> Result<Self> {
        params.grasp.pad_center_in_object_mm = setup.pad_center_in_object_mm;
        let mut world = Self::new(setup.object, setup.fixture, params, world_from_gripper)?;
        world.pins = setup.pins;
        world.depth_mm = setup.depth_mm;
        Ok(world)
    }

    /// The spring-loaded pins acting on the object (ground truth: tests, benchmarks).
    pub fn pins(&self) -> &SpringPins {
        &self.pins
    }

    /// Full insertion depth (mm; infinite when the world was not built from a setup).
    pub fn depth_mm(&self) -> f64 {
        self.depth_mm
    }

    /// Whether the tip is within [`INSERTED_MARGIN_MM`] of the full depth (4.3); ground
    /// truth.
    pub fn inserted(&self) -> bool {
        self.truth.insertion_depth_mm > self.depth_mm - INSERTED_MARGIN_MM
    }

    /// Simulated time (s).
    pub fn t_s(&self) -> f64 {
        self.t_s
    }

    /// The measured gripper pose (the calibrated arm's reading; world frame, mm).
    pub fn world_from_gripper(&self) -> &Isometry3<f64> {
        self.arm.world_from_gripper()
    }

    /// The grasp (its spring wrench is what the tactile sensor sees).
    pub fn grasp(&self) -> &Grasp {
        &self.grasp
    }

    /// Ground truth (tests and benchmarks only).
    pub fn truth(&self) -> &Truth {
        &self.truth
    }

    /// Advances one control tick toward the commanded gripper pose; returns the last
    /// substep's solver report.
    pub fn step(&mut self, command: &Isometry3<f64>) -> Result<TickInfo> {
        let start = *self.arm.world_from_gripper();
        let mut after = self.arm.clone();
        after.step(command, self.params.dt_s);
        let end = *after.world_from_gripper();
        let dx = (end.translation.vector - start.translation.vector).norm();
        let dr = so3::log_quat(&(end.rotation * start.rotation.inverse())).norm();
        let n = ((dx + 10.0 * dr) / self.params.max_substep_mm)
            .ceil()
            .max(1.0) as usize;
        let mut last = None;
        self.truth.last_step_max_penetration_mm = 0.0;
        for k in 1..=n {
            let s = k as f64 / n as f64;
            let gripper = start.lerp_slerp(&end, s);
            last = Some(self.substep(gripper)?);
        }
        self.arm = after;
        self.t_s += self.params.dt_s;
        last.ok_or_else(|| Error::invalid("step", "no substep was taken"))
    }

    fn substep(&mut self, world_from_gripper: Isometry3<f64>) -> Result<TickInfo> {
        self.grasp.set_gripper(world_from_gripper);
        let mut info = self.solve()?;
        for _ in 0..3 {
            if self.grasp.slip(&self.world_from_object).norm() == 0.0 {
                break;
            }
            info = self.solve()?;
        }
        let t = &mut self.truth;
        t.world_from_object = self.world_from_object;
        t.insertion_depth_mm = -self.world_from_object.translation.vector.y;
        t.contact_force_n = info.contact_force_n;
        t.slip_mm = self.grasp.slip_mm();
        t.max_penetration_mm = t.max_penetration_mm.max(info.penetration_mm);
        t.last_step_max_penetration_mm = t.last_step_max_penetration_mm.max(info.penetration_mm);
        t.flagged_substeps += usize::from(info.flagged);
        t.failed_substeps += usize::from(info.solver_failed);
        t.substeps += 1;
        Ok(info)
    }

    fn solve(&mut self) -> Result<TickInfo> {
        let potential = GraspAndPins {
            grasp: &self.grasp,
            pins: &self.pins,
        };
        let (pose, info) = self.solver.tick(
            &self.object,
            &self.world_from_object,
            &self.fixture,
            &self.world_from_fixture,
            &potential,
        )?;
        self.world_from_object = pose;
        Ok(info)
    }
}
