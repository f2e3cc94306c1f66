//! Chapter 3's jumping world (3.4.4) on rapier3d: a body on a piston leg whose force
//! follows the command through a first-order lag with an unknown gain, a near platform,
//! a gap, and a far platform with a red line, seen by a 200 x 200 camera on the body.

mod camera;
mod world;

pub use world::{JumpOutcome, JumpWorld, JumpWorldParams, Surface};
