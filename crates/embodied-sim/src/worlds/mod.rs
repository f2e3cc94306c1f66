//! The dissertation's chapter worlds, built from the generic simulator (scene, render,
//! trajectory, imu, rig, robot): each gives an experiment its scenes, motions and sensors
//! with the chapter's parameters.
//!
//! | module | chapter | what |
//! | --- | --- | --- |
//! | [`ttc`] | 2 | ten Table 2.1-shaped hand-held sequences: a fixated textured patch, IMU, time-ordered events |
//! | [`invariance`] | 2 | Fig. 2.4's closed loop: a delayed, lagged actuator with unknown gain before a visual target, IMU and frame schedule |
//! | [`evr`] | 3 | the touching and clearing scenes and the simulated omnidirectional robot behind `hal::Robot` |
//! | [`jump`] | 3 | the jumping robot on rapier3d: a body on piston legs with a lagged actuator of unknown gain, a gap, a platform with a red line, a 200 x 200 camera |
//! | [`insertion`] | 4 | quasi-static contact with Coulomb friction (one convex program per tick), gel grasp, peg-in-hole assemblies |
//! | [`flight`] | 5 | fifteen shaking-flight sequences (fisheye, rolling shutter, exposure, corrupted rows) |

pub mod evr;
pub mod flight;
pub mod insertion;
pub mod invariance;
pub mod jump;
pub mod ttc;
