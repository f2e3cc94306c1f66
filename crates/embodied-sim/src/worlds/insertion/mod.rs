//! Chapter 4's insertion world: a key or peg held in a compliant two-pad grasp, pushed by
//! a position-controlled arm into a lock or hole, with quasi-static Coulomb contact.
//!
//! | module | what |
//! | --- | --- |
//! | [`contact`] | contact points from parry's manifolds between compounds of convex pieces |
//! | [`solver`] | one tick as a convex program with exact friction cones (Pang & Tedrake, Anitescu) |
//! | [`grasp`] | the gel-pad grasp spring with Coulomb slip and the rate-limited arm |
//! | [`shapes`] | compounds of convex pieces: extruded profiles, plates with a polygonal hole, chamfers |
//! | [`assemblies`] | five peg-in-hole assemblies (round, square, keyed rectangle, D, triangle) |
//! | [`locks`] | the four locks of chapter 4 with their keys and spring-loaded pins |
//! | [`fixture`] | the registry of locks and assemblies by name |
//! | [`protocol`] | the line protocol (JSON lines) through which an outside controller drives the world |
//! | [`campaign`] | a seeded random campaign of scripted insertions: penetration and failure statistics |
//! | [`world`] | the world: arm, grasp, object and fixture, ticked; ground truth for tests |
//! | [`tactile`] | the GelSight-Mini-like gel image: markers and texture under the pad's elastic field |
//!
//! Units: millimetres, newtons, radians inside (degrees only at the edges). Frame: the
//! pose `[0; 6]` holds the object aligned with its hole, tip at the fixture's face
//! (`y = 0`); insertion is along `-y` (the dissertation's (4.2), `Y0 - d`).

pub mod assemblies;
pub mod campaign;
pub mod contact;
pub mod fixture;
pub mod grasp;
pub mod locks;
pub mod protocol;
pub mod shapes;
pub mod solver;
pub mod tactile;
pub mod world;

pub use contact::{Contact, ContactFinder};
pub use fixture::{Fixture, Setup};
pub use grasp::{Arm, ArmParams, Grasp, GraspParams};
pub use locks::LockKind;
pub use solver::{Potential, QuasiStaticSolver, SolverParams, TickInfo};
pub use tactile::{GelFrame, GelParams, GelSensor, PadLoad};
pub use world::{InsertionWorld, Truth, WorldParams};

/// Result alias of the insertion world.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in the insertion world. None of these is a panic.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is outside its domain.
    #[error("invalid argument `{name}`: {reason}")]
    InvalidArgument {
        /// The parameter's name.
        name: &'static str,
        /// What is wrong and what is expected.
        reason: String,
    },
    /// A shape could not be built (degenerate or non-convex piece).
    #[error("shape `{what}` could not be built: {reason}")]
    Shape {
        /// Which shape.
        what: &'static str,
        /// Why.
        reason: String,
    },
    /// parry has no contact query for a pair of pieces.
    #[error("parry has no contact-manifold query for these shapes")]
    ContactUnsupported,
    /// The tick's convex program failed (infeasible or unsolved).
    #[error("the contact program of a tick failed")]
    Solver(#[source] embodied_core::Error),
    /// Building the convex program failed (a non-finite contact or potential).
    #[error("the contact program could not be assembled")]
    Program(#[from] embodied_core::Error),
}

impl Error {
    pub(crate) fn invalid(name: &'static str, reason: impl Into<String>) -> Self {
        Error::InvalidArgument {
            name,
            reason: reason.into(),
        }
    }
}
