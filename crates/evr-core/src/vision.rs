//! The visual representations of the touching and clearing experiments (3.4.2, 3.4.3):
//! colour thresholding of a flat target parallel to the image plane, or of the two sides
//! of an opening, along image rows. `Phi_W` is the reciprocal of the target's (or the
//! opening's) width in normalized pixel coordinates, `Phi_W = Z / d`.
//!
//! A pixel's *score* is the projection of its chroma (colour minus its grey mean) onto
//! the chroma of the class colour: 1 on the class colour, 0 on any grey. Pixels scoring
//! above [`ColourClass::threshold`] belong to the class (the threshold). Edges are
//! located to a fraction of a pixel from the clamped scores of the boundary pixels (their
//! coverage), so the width is the class's area along the row. Each measured row gives a
//! width; the median over rows is reported. Pixel columns are converted to normalized
//! coordinates through the camera's model at the principal row (the rows measured are
//! near it when the target is at the camera's height).

use embodied_core::camera::Camera as Calibration;
use hal::msg::{FrameImage, ImageFrame};
use nalgebra::Vector2;

use crate::error::{Error, Result};

/// A colour to threshold for.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ColourClass {
    /// The class colour, RGB in `[0, 1]`; must not be grey.
    pub rgb: [f32; 3],
    /// Score above which a pixel belongs to the class (0.5 by default).
    pub threshold: f32,
    /// Fewest pixels a run needs to count.
    pub min_run_px: usize,
}

impl ColourClass {
    /// A class for `rgb` with threshold 0.5 and runs of at least 2 px.
    pub fn new(rgb: [f32; 3]) -> Self {
        Self {
            rgb,
            threshold: 0.5,
            min_run_px: 2,
        }
    }

    fn chroma(&self) -> Result<[f32; 3]> {
        let m = (self.rgb[0] + self.rgb[1] + self.rgb[2]) / 3.0;
        let c = self.rgb.map(|v| v - m);
        let n2 = c.iter().map(|v| v * v).sum::<f32>();
        if !(n2 > 1e-6 && n2.is_finite()) {
            return Err(Error::invalid("rgb", "a colour class must not be grey"));
        }
        Ok(c.map(|v| v / n2))
    }
}

/// A run of class pixels in one row, with sub-pixel edges (pixel coordinates: pixel `u`
/// covers `[u - 0.5, u + 0.5]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Run {
    /// Left edge (px).
    pub left_px: f64,
    /// Right edge (px).
    pub right_px: f64,
}

/// Runs of the class in one row of scores.
fn runs_in_row(score: &[f32], class: &ColourClass, out: &mut Vec<Run>) {
    let n = score.len();
    let cov = |i: isize| -> f64 {
        if i < 0 || i as usize >= n {
            0.0
        } else {
            f64::from(score[i as usize].clamp(0.0, 1.0))
        }
    };
    let mut u = 0;
    while u < n {
        if score[u] > class.threshold {
            let s = u;
            while u < n && score[u] > class.threshold {
                u += 1;
            }
            let e = u - 1;
            if e + 1 - s >= class.min_run_px {
                let (si, ei) = (s as isize, e as isize);
                // Partial coverage of the first/last pixel and of their outer neighbours.
                let left = s as f64 + 0.5 - cov(si) - cov(si - 1);
                let right = e as f64 - 0.5 + cov(ei) + cov(ei + 1);
                out.push(Run {
                    left_px: left,
                    right_px: right,
                });
            }
        } else {
            u += 1;
        }
    }
}

/// Reusable buffers for measuring frames (allocation-free in steady state).
#[derive(Debug, Clone, Default)]
pub struct VisionScratch {
    score: Vec<f32>,
    runs: Vec<Run>,
    lefts: Vec<f64>,
    rights: Vec<f64>,
}

/// What a frame shows: the horizontal extent of a target or an opening.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Extent {
    /// Left edge, normalized image coordinate `x/z`.
    pub left: f64,
    /// Right edge, normalized.
    pub right: f64,
    /// Width in pixels (median over rows).
    pub width_px: f64,
    /// Rows that saw it.
    pub rows: usize,
}

impl Extent {
    /// Width in normalized coordinates.
    pub fn width(&self) -> f64 {
        self.right - self.left
    }

    /// `Phi_W = 1 / width` (3.2.3.1): the target's distance in multiples of its width.
    pub fn phi(&self) -> f64 {
        1.0 / self.width()
    }

    /// Centre, normalized (`x/z` of the target's centre).
    pub fn centre(&self) -> f64 {
        0.5 * (self.left + self.right)
    }
}

fn scores(frame: &ImageFrame, y: usize, chroma: [f32; 3], out: &mut Vec<f32>) -> Result<()> {
    out.clear();
    match &frame.image {
        FrameImage::Rgb(img) => {
            let row = img
                .row(y)
                .ok_or_else(|| Error::invalid("frame", "row out of range"))?;
            out.extend(row.iter().map(|p| {
                let c = [p[0], p[1], p[2]].map(|v| f32::from(v) / 255.0);
                let m = (c[0] + c[1] + c[2]) / 3.0;
                (c[0] - m) * chroma[0] + (c[1] - m) * chroma[1] + (c[2] - m) * chroma[2]
            }));
            Ok(())
        }
        FrameImage::Gray(_) => Err(Error::invalid(
            "frame",
            "colour thresholding needs RGB frames",
        )),
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn normalized(calib: &Calibration, u_px: f64) -> Result<f64> {
    let cy = (calib.height() as f64 - 1.0) * 0.5;
    let r = calib
        .unproject(&Vector2::new(u_px, cy))
        .map_err(|e| Error::invalid("calibration", e.to_string()))?;
    if r.z <= 0.0 {
        return Err(Error::invalid("calibration", "edge behind the camera"));
    }
    Ok(r.x / r.z)
}

/// Which features a frame is measured for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Feature {
    /// A flat target of one colour: the widest run in each row (3.4.2).
    Target(ColourClass),
    /// An opening between two sides of one colour: the gap between the two runs around
    /// the reference column (the previous opening centre, or the image centre) (3.4.3).
    Opening {
        /// The sides' colour.
        sides: ColourClass,
        /// Column the opening is expected to contain (px).
        reference_px: f64,
    },
}

/// Measures a target or an opening in every row of `frame`; `None` when no row sees it.
///
/// # Errors
/// [`Error::InvalidArgument`] for a grey colour class, a grey frame, or a calibration
/// that cannot unproject the edges.
pub fn measure(
    frame: &ImageFrame,
    calib: &Calibration,
    feature: &Feature,
    scratch: &mut VisionScratch,
) -> Result<Option<Extent>> {
    let class = match feature {
        Feature::Target(c) => c,
        Feature::Opening { sides, .. } => sides,
    };
    let chroma = class.chroma()?;
    scratch.lefts.clear();
    scratch.rights.clear();
    let h = frame.image.height();
    for y in 0..h {
        let mut score = std::mem::take(&mut scratch.score);
        scores(frame, y, chroma, &mut score)?;
        scratch.runs.clear();
        runs_in_row(&score, class, &mut scratch.runs);
        scratch.score = score;
        match feature {
            Feature::Target(_) => {
                if let Some(r) = scratch
                    .runs
                    .iter()
                    .max_by(|a, b| (a.right_px - a.left_px).total_cmp(&(b.right_px - b.left_px)))
                {
                    scratch.lefts.push(r.left_px);
                    scratch.rights.push(r.right_px);
                }
            }
            Feature::Opening { reference_px, .. } => {
                // The gap between consecutive runs that contains (or is nearest) the
                // reference column.
                let runs = &scratch.runs;
                let best = runs
                    .windows(2)
                    .map(|w| (w[0].right_px, w[1].left_px))
                    .min_by(|a, b| {
                        let dist = |g: &(f64, f64)| {
                            if *reference_px >= g.0 && *reference_px <= g.1 {
                                0.0
                            } else {
                                (reference_px - g.0).abs().min((reference_px - g.1).abs())
                            }
                        };
                        dist(a).total_cmp(&dist(b))
                    });
                if let Some((l, r)) = best {
                    scratch.lefts.push(l);
                    scratch.rights.push(r);
                }
            }
        }
    }
    if scratch.lefts.is_empty() {
        return Ok(None);
    }
    let rows = scratch.lefts.len();
    let mut widths: Vec<f64> = Vec::new();
    let _ = &mut widths;
    let l = median(&mut scratch.lefts);
    let r = median(&mut scratch.rights);
    Ok(Some(Extent {
        left: normalized(calib, l)?,
        right: normalized(calib, r)?,
        width_px: r - l,
        rows,
    }))
}
