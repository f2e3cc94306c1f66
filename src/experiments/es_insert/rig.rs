//! The insertion world as an [`es_insert::Rig`]: the arm takes the commanded tip pose, the
//! gel sensor records the pad's load each tick and delivers its frames; the controller
//! sees the arm's measured pose and the gel images only. Ground truth (is the object in?)
//! stays here, for the trial's record.

use anyhow::{Context, Result};
use embodied_core::image::GrayImage;
use embodied_sim::worlds::insertion::world::{pose_from_mm_deg, pose_to_mm_deg};
use embodied_sim::worlds::insertion::{
    GelParams, GelSensor, InsertionWorld, PadLoad, Setup, WorldParams,
};
pub use es_insert::procedure::{mm_deg_from_si, si_from_mm_deg};
use es_insert::{Measurement, Pose6, Rig};

/// The world behind the [`Rig`] trait.
pub struct WorldRig {
    world: InsertionWorld,
    gel: GelSensor,
    frame: GrayImage,
    started: bool,
}

impl WorldRig {
    /// A world for `setup` with the gripper (tip) at `start` (mm, deg), gel noise seeded.
    pub fn new(setup: Setup, params: WorldParams, start: [f64; 6], gel_seed: u64) -> Result<Self> {
        let gel = GelSensor::new(
            GelParams {
                seed: gel_seed,
                ..GelParams::default()
            },
            &params.grasp,
        )?;
        let world = InsertionWorld::from_setup(setup, params, pose_from_mm_deg(&start)?)?;
        Ok(Self {
            world,
            gel,
            frame: GrayImage::new(1, 1, 0.0)?,
            started: false,
        })
    }

    /// The world (ground truth: [`InsertionWorld::inserted`], [`InsertionWorld::truth`]).
    pub fn world(&self) -> &InsertionWorld {
        &self.world
    }

    fn measure(&mut self) -> Result<Measurement> {
        let t = self.world.t_s();
        let load = PadLoad::from_grasp(self.world.grasp(), &self.world.truth().world_from_object);
        self.gel.record(t, load)?;
        let new_frame = self.gel.poll(t, &mut self.frame)?.is_some();
        Ok(Measurement {
            t_s: t,
            pose: si_from_mm_deg(&pose_to_mm_deg(self.world.world_from_gripper())),
            new_frame,
        })
    }
}

fn rig_error(e: anyhow::Error) -> es_insert::Error {
    es_insert::Error::Rig(crate::report::error_chain(&e))
}

impl Rig for WorldRig {
    fn read(&mut self) -> es_insert::Result<Measurement> {
        if self.started {
            let mut m = self.measure().map_err(rig_error)?;
            m.new_frame = false;
            return Ok(m);
        }
        self.started = true;
        self.measure().map_err(rig_error)
    }

    fn step(&mut self, command: &Pose6) -> es_insert::Result<Measurement> {
        let target = pose_from_mm_deg(&mm_deg_from_si(command))
            .context("commanded pose")
            .map_err(rig_error)?;
        self.world
            .step(&target)
            .context("world step")
            .map_err(rig_error)?;
        self.measure().map_err(rig_error)
    }

    fn frame(&self) -> &GrayImage {
        &self.frame
    }
}
