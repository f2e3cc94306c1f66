//! One quasi-static tick as a convex program: Pang & Tedrake's convex quasi-static
//! time stepping (ICRA 2021) with Anitescu's relaxation of the friction cone.
//!
//! The held object's pose increment `dq = (dx_mm, dtheta_rad)` minimizes the quadratic
//! model `1/2 dq' P dq + g' dq` of its potential (grasp spring, gravity, ...) subject to
//! one exact second-order cone per contact point,
//!
//! ```text
//! (program_gap(phi_i) - n_i . v_i(dq),  mu t1_i . v_i(dq),  mu t2_i . v_i(dq))  in  SOC,
//! ```
//!
//! `v_i = dx + dtheta x r_i` the motion of the contact point, `phi_i` its gap and
//! [`program_gap`] the gap with the penetration slop (a contact penetrating by less than
//! the slop is held, not pushed out). The cone's dual variable is
//! the contact impulse `(lambda_n, lambda_t / mu)`, so the impulses lie exactly in the
//! Coulomb cone `|lambda_t| <= mu lambda_n` (exact cones, not a polyhedral approximation:
//! clarabel handles them natively, and a polyhedral cone would make friction anisotropic,
//! which matters when a peg wedges). The relaxation lets a sliding contact separate by
//! `mu |v_t|` per solve; the tick re-linearizes at the new pose with the same potential
//! until the penetration is below the tolerance and the increment has died out, which
//! also removes that separation geometrically (by a factor of about `mu^2` per pass).
//! Each solve is held to a trust region of half the contact prediction distance, so no
//! contact outside the program can be crossed; a tick that runs out of solves before it
//! settles simply continues next tick (only penetration flags it).

use nalgebra::{Isometry3, Matrix6, Vector3, Vector6};
use parry3d::shape::Compound;

use embodied_core::qp::{FixedQp, QpParams};

use super::contact::{Contact, ContactFinder, apply_increment, jacobian_row};
use super::{Error, Result};

/// A potential whose quadratic model at a pose drives the held object.
pub trait Potential {
    /// Hessian `P` (positive definite) and gradient `g` of the potential with respect to the
    /// increment `dq = (dx_mm, dtheta_rad)` at `world_from_object` (N/mm, N, N mm units).
    fn quadratic_at(&self, world_from_object: &Isometry3<f64>) -> (Matrix6<f64>, Vector6<f64>);
}

/// Parameters of a tick (faer-style, with `Default`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverParams {
    /// Coulomb friction coefficient between object and fixture. Default 0.3.
    pub friction: f64,
    /// Contact prediction distance (mm). Default 0.3.
    pub prediction_mm: f64,
    /// Largest admissible penetration after a tick (mm). Default 0.005 (5 µm).
    pub penetration_tolerance_mm: f64,
    /// Penetration the program tolerates without pushing out (mm), as rapier's
    /// `allowed_linear_error`; see [`program_gap`]. Must lie in
    /// `[0, penetration_tolerance_mm)`. Default 0.001 (1 µm): at a wedge, an f32-noise
    /// overlap of a nanometre pushed out in full left the program without a solution.
    pub penetration_slop_mm: f64,
    /// The increment (translation in mm, rotation times 10 mm) below which re-linearizing
    /// stops. Default 1e-4 mm.
    pub increment_tolerance_mm: f64,
    /// Most convex solves per tick. Default 8.
    pub max_solves: usize,
    /// Interior-point settings.
    pub qp: QpParams,
}

impl Default for SolverParams {
    fn default() -> Self {
        Self {
            friction: 0.3,
            prediction_mm: 0.3,
            penetration_tolerance_mm: 0.005,
            penetration_slop_mm: 0.001,
            increment_tolerance_mm: 1e-4,
            max_solves: 8,
            qp: QpParams::default(),
        }
    }
}

/// What a tick did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickInfo {
    /// Convex programs solved.
    pub solves: usize,
    /// Contact points in the last program.
    pub contacts: usize,
    /// Interior-point iterations of all the tick's programs.
    pub qp_iterations: u32,
    /// Deepest penetration after the tick (mm, >= 0).
    pub penetration_mm: f64,
    /// Whether the penetration is above the tolerance after every allowed solve, or the
    /// convex program failed; such a tick is kept and counted, never hidden.
    pub flagged: bool,
    /// Whether a convex program failed (the object then keeps its last pose).
    pub solver_failed: bool,
    /// Total contact force on the object (world frame, N), from the last program's duals.
    pub contact_force_n: Vector3<f64>,
    /// Total contact torque on the object about its origin (world frame, N mm).
    pub contact_torque_nmm: Vector3<f64>,
}

/// The quasi-static contact solver; holds scratch buffers between ticks.
#[derive(Debug)]
pub struct QuasiStaticSolver {
    params: SolverParams,
    finder: ContactFinder,
    contacts: Vec<Contact>,
    /// Contact Jacobian rows `[n, t1, t2]` of the last program, for its wrench.
    rows: Vec<[[f64; 6]; 3]>,
    programs: Programs,
}

/// Rotation increments count as `ROTATION_LENGTH_MM * |dtheta|` in the increment test.
const ROTATION_LENGTH_MM: f64 = 10.0;

impl QuasiStaticSolver {
    /// A solver with `params` (validated).
    pub fn new(params: SolverParams) -> Result<Self> {
        if !(params.friction.is_finite() && params.friction >= 0.0) {
            return Err(Error::invalid(
                "friction",
                format!("must be a finite coefficient >= 0, got {}", params.friction),
            ));
        }
        if !(params.penetration_tolerance_mm > 0.0 && params.increment_tolerance_mm > 0.0) {
            return Err(Error::invalid(
                "penetration_tolerance_mm",
                "the penetration and increment tolerances must be > 0 mm",
            ));
        }
        if !(params.penetration_slop_mm >= 0.0
            && params.penetration_slop_mm < params.penetration_tolerance_mm)
        {
            return Err(Error::invalid(
                "penetration_slop_mm",
                format!(
                    "must lie in [0, penetration_tolerance_mm = {}) mm, got {}",
                    params.penetration_tolerance_mm, params.penetration_slop_mm
                ),
            ));
        }
        if params.max_solves == 0 {
            return Err(Error::invalid(
                "max_solves",
                "a tick needs at least one solve",
            ));
        }
        Ok(Self {
            finder: ContactFinder::new(params.prediction_mm)?,
            params,
            contacts: Vec::new(),
            rows: Vec::new(),
            programs: Programs::default(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &SolverParams {
        &self.params
    }

    /// The contacts found at the pose the last tick ended in.
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
    }

    /// Moves `object` from `world_from_object` to the quasi-static equilibrium of
    /// `potential` against `fixture` (fixed at `world_from_fixture`); returns the new pose.
    pub fn tick(
        &mut self,
        object: &Compound,
        world_from_object: &Isometry3<f64>,
        fixture: &Compound,
        world_from_fixture: &Isometry3<f64>,
        potential: &dyn Potential,
    ) -> Result<(Isometry3<f64>, TickInfo)> {
        let mut pose = *world_from_object;
        self.finder.find(
            object,
            &pose,
            fixture,
            world_from_fixture,
            &mut self.contacts,
        )?;
        let mut info = TickInfo {
            solves: 0,
            contacts: 0,
            qp_iterations: 0,
            penetration_mm: penetration(&self.contacts),
            flagged: false,
            solver_failed: false,
            contact_force_n: Vector3::zeros(),
            contact_torque_nmm: Vector3::zeros(),
        };
        for _ in 0..self.params.max_solves {
            let (p, g) = potential.quadratic_at(&pose);
            let Solve {
                dq,
                force,
                torque,
                iterations,
            } = match self.solve_once(&pose, &p, &g) {
                Ok(answer) => answer,
                Err(Error::Solver(_)) => {
                    info.solver_failed = true;
                    break;
                }
                Err(other) => return Err(other),
            };
            pose = apply_increment(&pose, &dq);
            info.solves += 1;
            info.qp_iterations += iterations;
            info.contacts = self.contacts.len();
            info.contact_force_n = force;
            info.contact_torque_nmm = torque;
            self.finder.find(
                object,
                &pose,
                fixture,
                world_from_fixture,
                &mut self.contacts,
            )?;
            info.penetration_mm = penetration(&self.contacts);
            let step = Vector3::new(dq[0], dq[1], dq[2]).norm()
                + ROTATION_LENGTH_MM * Vector3::new(dq[3], dq[4], dq[5]).norm();
            if info.penetration_mm <= self.params.penetration_tolerance_mm
                && step <= self.params.increment_tolerance_mm
            {
                break;
            }
        }
        info.flagged =
            info.solver_failed || info.penetration_mm > self.params.penetration_tolerance_mm;
        Ok((pose, info))
    }

    /// One convex program at `pose`; returns the increment, the contact wrench and the
    /// interior-point iterations.
    fn solve_once(
        &mut self,
        pose: &Isometry3<f64>,
        p: &Matrix6<f64>,
        g: &Vector6<f64>,
    ) -> Result<Solve> {
        let mu = self.params.friction;
        let slop = self.params.penetration_slop_mm;
        let origin = pose.translation.vector.into();
        let count = self.contacts.len();
        let qp = self.programs.for_contacts(count, &self.params)?;
        for i in 0..6 {
            for j in i..6 {
                qp.set_quadratic(i, j, 0.5 * (p[(i, j)] + p[(j, i)]))?;
            }
        }
        qp.set_linear(g.as_slice())?;
        self.rows.clear();
        for (k, c) in self.contacts.iter().enumerate() {
            let (t1, t2) = tangents(&c.normal);
            let jn = jacobian_row(&c.point_mm, &origin, &c.normal);
            let j1 = jacobian_row(&c.point_mm, &origin, &t1);
            let j2 = jacobian_row(&c.point_mm, &origin, &t2);
            qp.set_cone_row(k, 0, &jn, program_gap(c.gap_mm, slop))?;
            qp.set_cone_row(k, 1, &j1.map(|v| -mu * v), 0.0)?;
            qp.set_cone_row(k, 2, &j2.map(|v| -mu * v), 0.0)?;
            self.rows.push([jn, j1, j2]);
        }
        let sol = qp.solve().map_err(Error::Solver)?;
        let mut wrench = Vector6::zeros();
        // Contact generalized force = -sum_k A_k' z_k (stationarity of the program).
        for (k, r) in self.rows.iter().enumerate() {
            let z = sol.cone_dual(k).unwrap_or(&[0.0; 3]);
            for i in 0..6 {
                wrench[i] -= r[0][i] * z[0] - mu * (r[1][i] * z[1] + r[2][i] * z[2]);
            }
        }
        let dq = [sol.x[0], sol.x[1], sol.x[2], sol.x[3], sol.x[4], sol.x[5]];
        Ok(Solve {
            dq,
            force: Vector3::new(wrench[0], wrench[1], wrench[2]),
            torque: Vector3::new(wrench[3], wrench[4], wrench[5]),
            iterations: sol.iterations,
        })
    }
}

/// What one convex program gave: the increment, the contact wrench (world frame, N and
/// N mm about the object's origin) and the interior-point iterations.
struct Solve {
    dq: [f64; 6],
    force: Vector3<f64>,
    torque: Vector3<f64>,
    iterations: u32,
}

/// The tick's convex programs, one per number of contacts, each built on first use and
/// then rewritten in place (so a tick allocates no program in steady state).
#[derive(Debug, Default)]
struct Programs {
    by_contacts: Vec<Option<FixedQp>>,
}

impl Programs {
    /// The program with `count` friction cones and the trust-region cone.
    fn for_contacts(&mut self, count: usize, params: &SolverParams) -> Result<&mut FixedQp> {
        if self.by_contacts.len() <= count {
            self.by_contacts.resize_with(count + 1, || None);
        }
        match &mut self.by_contacts[count] {
            Some(qp) => Ok(qp),
            slot @ None => Ok(slot.insert(trust_region_program(count, params)?)),
        }
    }
}

/// A program with `count` friction cones and the trust-region cone
/// `|(dx, L dtheta)| <= prediction / 2`: every contact that could close within one solve
/// is already in the program (no tunnelling), and a sliding contact's relaxed separation
/// `mu |v_t|` stays inside the prediction distance.
fn trust_region_program(count: usize, params: &SolverParams) -> Result<FixedQp> {
    let mut dims = vec![3; count];
    dims.push(7);
    let mut qp = FixedQp::new(6, 0, &dims, &params.qp)?;
    qp.set_cone_row(count, 0, &[0.0; 6], 0.5 * params.prediction_mm)?;
    for i in 0..6 {
        let mut row = [0.0; 6];
        row[i] = if i < 3 { -1.0 } else { -ROTATION_LENGTH_MM };
        qp.set_cone_row(count, i + 1, &row, 0.0)?;
    }
    Ok(qp)
}

/// The gap a contact enters the program with (mm): its measured gap `phi` when
/// `phi >= 0`, else `min(phi + slop, 0)` (the penetration slop, as rapier's
/// `allowed_linear_error`).
///
/// The cone's first row, `program_gap(phi) - n . v(dq) >= mu |t . v(dq)|`, then asks the
/// linearized next gap `phi - n . v(dq)` to satisfy
///
/// ```text
/// phi - n . v(dq)  >=  min(0, max(phi, -slop))  +  mu |t . v(dq)|,
/// ```
///
/// i.e. an open contact may close to zero, a contact penetrating by at most `slop` may not
/// deepen but is not pushed out, and a deeper one is pushed out only by what exceeds
/// `slop` (its next gap is `>= -slop`). Without the slop a contact at `phi < 0` demands a
/// separation of `|phi|` in the solve; at a wedge, where the contacts' relaxed cones
/// (separation `>= mu |t . v|` at each) admit no increment but zero, a gap a little below
/// zero (f32 rounding in the contact query) demands a separation no increment gives, and
/// the program is infeasible although nothing penetrates beyond the tolerance. With every
/// gap `>= -slop` the program is feasible (`dq = 0` lies in every cone). The slop must
/// stay well inside [`SolverParams::penetration_tolerance_mm`], since contacts may rest
/// at `-slop`.
pub fn program_gap(phi_mm: f64, slop_mm: f64) -> f64 {
    if phi_mm >= 0.0 {
        phi_mm
    } else {
        (phi_mm + slop_mm).min(0.0)
    }
}

/// Deepest penetration among `contacts` (mm, 0 when none penetrates).
fn penetration(contacts: &[Contact]) -> f64 {
    contacts.iter().fold(0.0_f64, |m, c| m.max(-c.gap_mm))
}

/// Two unit tangents completing `n` to an orthonormal frame.
fn tangents(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if n.x.abs() < 0.6 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let t1 = n.cross(&helper).normalize();
    let t2 = n.cross(&t1);
    (t1, t2)
}
