//! Gaussian pyramids rebuilt in place frame after frame.

use super::{GrayImage, Image};
use crate::{Error, Result};

/// A Gaussian pyramid: level 0 is a copy of the input, level `l + 1` is
/// [`pyr_down`](Image::<f32>::pyr_down) of level `l`, so a level-`l` pixel coordinate
/// relates to level 0 by `x0 = 2^l x_l`, `y0 = 2^l y_l`.
///
/// [`rebuild`](Self::rebuild) refills the same buffers for a new frame of the same size
/// without allocating. Levels below 1 x 1 are not possible: a 1 x 1 level stays 1 x 1.
#[derive(Clone, Debug)]
pub struct GaussianPyramid {
    levels: Vec<GrayImage>,
    scratch: Vec<f32>,
}

impl GaussianPyramid {
    /// Builds `levels` levels (including level 0, the input itself).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] if `levels` is 0.
    pub fn new(img: &GrayImage, levels: usize) -> Result<Self> {
        if levels == 0 {
            return Err(Error::invalid(
                "levels",
                "a pyramid needs at least one level (level 0 is the input)",
            ));
        }
        let mut scratch = vec![0.0; img.width];
        let mut all = Vec::with_capacity(levels);
        all.push(img.clone());
        for l in 1..levels {
            let prev = &all[l - 1];
            let (w2, h2) = (prev.width.div_ceil(2), prev.height.div_ceil(2));
            let mut next = Image {
                width: w2,
                height: h2,
                data: vec![0.0; w2 * h2],
            };
            prev.pyr_down_into(&mut next, &mut scratch);
            all.push(next);
        }
        Ok(Self {
            levels: all,
            scratch,
        })
    }

    /// Rebuilds every level from `img`, reusing the buffers. Allocates nothing when `img`
    /// has the size of the image the pyramid was last built from.
    pub fn rebuild(&mut self, img: &GrayImage) {
        let Some((first, rest)) = self.levels.split_first_mut() else {
            return;
        };
        first.ensure_shape(img.width, img.height);
        first.data.copy_from_slice(&img.data);
        let mut prev: &GrayImage = first;
        for level in rest {
            prev.pyr_down_into(level, &mut self.scratch);
            prev = level;
        }
    }

    /// Number of levels, including level 0.
    pub fn num_levels(&self) -> usize {
        self.levels.len()
    }

    /// Level `l` (0 is the full-resolution input), or `None` if `l >= num_levels()`.
    pub fn level(&self, l: usize) -> Option<&GrayImage> {
        self.levels.get(l)
    }

    /// All levels, finest (level 0) first.
    pub fn levels(&self) -> &[GrayImage] {
        &self.levels
    }
}
