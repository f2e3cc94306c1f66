//! How the camera pose varies over a frame: one pose (global shutter), one per row
//! (rolling shutter), or several per row averaged (an exposure, motion blur).

use std::cell::RefCell;

use nalgebra::Isometry3;

use super::Region;
use crate::{Error, Result};

/// The camera pose (world from camera) of every rendered row.
///
/// A rolling shutter reads row `v` out at `stamp + v * line_time`; the caller's closure
/// maps the row to the pose at that instant (e.g.
/// `&|v| trajectory.world_from_body(t0 + v as f64 * line_time_s)`), so the renderer
/// itself knows no clock.
#[derive(Clone, Copy)]
pub enum Shutter<'a> {
    /// Every row seen from one pose.
    Global(&'a Isometry3<f64>),
    /// Image row `v` seen from `pose_at_row(v)`.
    Rolling(&'a dyn Fn(usize) -> Isometry3<f64>),
    /// An exposure (motion blur): image row `v` is the mean radiance over the `samples`
    /// poses `pose_at(v, k)`, `k < samples` (the caller spreads them over each row's
    /// exposure window); noise and corrupted rows are applied once, to the mean. One
    /// sample equals [`Shutter::Rolling`] bit for bit; the cost grows linearly with
    /// `samples`.
    Exposure {
        /// The pose of sample `k` of image row `v`.
        pose_at: &'a dyn Fn(usize, usize) -> Isometry3<f64>,
        /// Samples per row (at least 1).
        samples: usize,
    },
}

impl std::fmt::Debug for Shutter<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Shutter::Global(pose) => f.debug_tuple("Global").field(pose).finish(),
            Shutter::Rolling(_) => f.write_str("Rolling(..)"),
            Shutter::Exposure { samples, .. } => f
                .debug_struct("Exposure")
                .field("samples", samples)
                .finish_non_exhaustive(),
        }
    }
}

/// The evaluated poses of a render's rows.
#[derive(Clone, Copy)]
pub(crate) enum Poses<'a> {
    /// One pose for all rows.
    Global(&'a Isometry3<f64>),
    /// The pose of region row `i` (image row `region.y + i`).
    PerRow(&'a [Isometry3<f64>]),
    /// `samples` poses per region row (an exposure): row `i`'s are
    /// `poses[i * samples..(i + 1) * samples]`.
    PerRowSamples {
        poses: &'a [Isometry3<f64>],
        samples: usize,
    },
}

impl<'a> Poses<'a> {
    /// The poses of region row `i`.
    pub(crate) fn of_row(&self, i: usize) -> &'a [Isometry3<f64>] {
        match *self {
            Poses::Global(p) => std::slice::from_ref(p),
            Poses::PerRow(ps) => std::slice::from_ref(&ps[i]),
            Poses::PerRowSamples { poses, samples } => &poses[i * samples..(i + 1) * samples],
        }
    }

    /// An error naming the first non-finite pose (image row numbers of `region`).
    pub(crate) fn check_finite(&self, region: Region) -> Result<()> {
        match *self {
            Poses::Global(p) => {
                if !pose_is_finite(p) {
                    return Err(Error::invalid("world_from_camera", "pose is not finite"));
                }
            }
            Poses::PerRow(ps) => {
                if let Some(i) = ps.iter().position(|p| !pose_is_finite(p)) {
                    return Err(Error::invalid(
                        "world_from_camera",
                        format!("pose of row {} is not finite", region.y + i),
                    ));
                }
            }
            Poses::PerRowSamples { poses, samples } => {
                if let Some(i) = poses.iter().position(|p| !pose_is_finite(p)) {
                    return Err(Error::invalid(
                        "world_from_camera",
                        format!(
                            "pose of row {}, exposure sample {}, is not finite",
                            region.y + i / samples,
                            i % samples
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

pub(crate) fn pose_is_finite(pose: &Isometry3<f64>) -> bool {
    pose.translation.vector.iter().all(|c| c.is_finite())
        && pose.rotation.coords.iter().all(|c| c.is_finite())
}

thread_local! {
    static POSES: RefCell<Vec<Isometry3<f64>>> = const { RefCell::new(Vec::new()) };
}

/// Runs `body` with the poses `fill` pushes into the calling thread's reused buffer
/// (cleared first; a fresh buffer if the thread's is in use), so a sequence of renders
/// allocates no pose list per frame.
pub(crate) fn with_pose_buffer<R>(
    fill: impl FnOnce(&mut Vec<Isometry3<f64>>),
    body: impl FnOnce(&[Isometry3<f64>]) -> R,
) -> R {
    POSES.with(|cell| match cell.try_borrow_mut() {
        Ok(mut buf) => {
            buf.clear();
            fill(&mut buf);
            body(&buf)
        }
        Err(_) => {
            let mut buf = Vec::new();
            fill(&mut buf);
            body(&buf)
        }
    })
}
