//! The line detector of 3.4.4: colour thresholding of a horizontal line in the camera
//! image, giving its normalized image row `phi = (v - c_y) / f_y` (y down).
//!
//! Each column's pixels are scored by the projection of their chroma on the line
//! colour's chroma (1 on the line colour, 0 on grey, the covered fraction on a pixel the
//! line crosses); the line's row in the column is the score-weighted centroid of the run
//! of pixels around the column's best score that stay above a fraction of it
//! (sub-pixel), or the best-scoring pixel (quantized, as the dissertation). The threshold
//! is relative because a far line is thinner than a pixel: its best score is its
//! coverage. The median over the columns that see the line is reported.

use hal::msg::{FrameImage, ImageFrame};

use crate::error::{Error, Result};

/// How the row of the line is located in each column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowEstimate {
    /// Score-weighted centroid of the thresholded pixels (sub-pixel).
    Centroid,
    /// The best-scoring pixel's centre (pixel-quantized).
    Quantized,
}

/// Settings of [`LineDetector`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineDetector {
    /// Line colour, RGB in `[0, 1]`, not grey. Default red.
    pub rgb: [f32; 3],
    /// A pixel belongs to the line when its score is above this fraction of the
    /// column's best score. Default 0.3.
    pub threshold: f32,
    /// Smallest best score of a column that sees the line (a line covering less of
    /// a pixel is not seen). Default 0.02.
    pub min_score: f32,
    /// Focal length in pixels along y (`f_y`).
    pub fy_px: f64,
    /// Principal row (`c_y`, px; pixel `v` spans `[v - 0.5, v + 0.5]`).
    pub cy_px: f64,
    /// Row estimate per column.
    pub row: RowEstimate,
}

impl LineDetector {
    /// A red-line detector for a pinhole with `fy_px`, `cy_px`.
    pub fn red(fy_px: f64, cy_px: f64) -> Self {
        Self {
            rgb: [1.0, 0.0, 0.0],
            threshold: 0.3,
            min_score: 0.02,
            fy_px,
            cy_px,
            row: RowEstimate::Centroid,
        }
    }

    /// The line's normalized image row, `None` when no column sees it.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a grey line colour, a non-positive focal length or
    /// a grey-level frame (colour is needed).
    pub fn phi(&self, frame: &ImageFrame) -> Result<Option<f64>> {
        let FrameImage::Rgb(img) = &frame.image else {
            return Err(Error::invalid(
                "frame",
                "the line detector needs an RGB frame",
            ));
        };
        if !(self.fy_px.is_finite() && self.fy_px > 0.0 && self.cy_px.is_finite()) {
            return Err(Error::invalid(
                "fy_px/cy_px",
                "need a positive focal length and a finite principal row",
            ));
        }
        let m = (self.rgb[0] + self.rgb[1] + self.rgb[2]) / 3.0;
        let c = self.rgb.map(|v| v - m);
        let n2: f32 = c.iter().map(|v| v * v).sum();
        if n2.is_nan() || n2 <= 1e-6 {
            return Err(Error::invalid("rgb", "the line colour must not be grey"));
        }
        let chroma = c.map(|v| v / n2);
        let (w, h) = (img.width(), img.height());
        let data = img.as_slice();
        let mut rows = Vec::new();
        let mut column = vec![0.0f32; h];
        for x in 0..w {
            let mut best = (0.0f32, 0usize);
            for (y, score) in column.iter_mut().enumerate() {
                let p = data[y * w + x].map(|v| f32::from(v) / 255.0);
                let pm = (p[0] + p[1] + p[2]) / 3.0;
                *score =
                    ((p[0] - pm) * chroma[0] + (p[1] - pm) * chroma[1] + (p[2] - pm) * chroma[2])
                        .clamp(0.0, 1.0);
                if *score > best.0 {
                    best = (*score, y);
                }
            }
            if best.0 < self.min_score {
                continue;
            }
            let cut = self.threshold * best.0;
            let lo = (0..best.1)
                .rev()
                .take_while(|&y| column[y] > cut)
                .last()
                .unwrap_or(best.1);
            let hi = (best.1 + 1..h)
                .take_while(|&y| column[y] > cut)
                .last()
                .unwrap_or(best.1);
            let (mut sw, mut swy) = (0.0f64, 0.0f64);
            for (y, score) in column.iter().enumerate().take(hi + 1).skip(lo) {
                sw += f64::from(*score);
                swy += f64::from(*score) * y as f64;
            }
            rows.push(match self.row {
                RowEstimate::Centroid => swy / sw,
                RowEstimate::Quantized => best.1 as f64,
            });
        }
        if rows.is_empty() {
            return Ok(None);
        }
        rows.sort_by(f64::total_cmp);
        let mid = rows.len() / 2;
        let v = if rows.len() % 2 == 1 {
            rows[mid]
        } else {
            0.5 * (rows[mid - 1] + rows[mid])
        };
        Ok(Some((v - self.cy_px) / self.fy_px))
    }
}

/// The quantization of Fig. 3.12: `p = round(p_gt + offset) - offset` (pixels), applied
/// to a normalized row through `fy_px`, `cy_px`.
pub fn quantize_phi(phi: f64, offset_px: f64, fy_px: f64, cy_px: f64) -> f64 {
    let p = phi * fy_px + cy_px;
    ((p + offset_px).round() - offset_px - cy_px) / fy_px
}

#[cfg(test)]
mod tests {
    use super::*;
    use embodied_core::image::RgbImage;

    fn frame_with_band(rows: &[(usize, f32)]) -> ImageFrame {
        let mut img = RgbImage::new(20, 40, [128, 128, 128]).unwrap();
        for &(y, cover) in rows {
            for x in 0..20 {
                let r = (128.0 + cover * 127.0) as u8;
                let gb = (128.0 - cover * 128.0) as u8;
                img.row_mut(y).unwrap()[x] = [r, gb, gb];
            }
        }
        ImageFrame {
            stamp_ns: 0,
            camera_id: "cam".into(),
            image: FrameImage::Rgb(img),
        }
    }

    #[test]
    fn centroid_of_a_split_band_is_between_its_rows() {
        // Half the line in row 10, half in row 11: its centre is row 10.5.
        let f = frame_with_band(&[(10, 1.0), (11, 1.0)]);
        let d = LineDetector::red(20.0, 20.0);
        let phi = d.phi(&f).unwrap().unwrap();
        assert!((phi - (10.5 - 20.0) / 20.0).abs() < 1e-9, "{phi}");
        let q = LineDetector {
            row: RowEstimate::Quantized,
            ..d
        }
        .phi(&f)
        .unwrap()
        .unwrap();
        assert!((q - (10.0 - 20.0) / 20.0).abs() < 1e-9, "{q}");
    }

    #[test]
    fn a_line_thinner_than_a_pixel_is_found_at_its_covered_centroid() {
        // A line covering 0.1 of row 10 and 0.05 of row 11: weighted centre 10.33.
        let f = frame_with_band(&[(10, 0.1), (11, 0.05)]);
        let phi = LineDetector::red(20.0, 20.0).phi(&f).unwrap().unwrap();
        let want = (10.0 + 0.05 / 0.15 - 20.0) / 20.0;
        assert!((phi - want).abs() < 0.05 / 20.0, "{phi} vs {want}");
        // Below the floor it is not seen.
        let faint = frame_with_band(&[(10, 0.01)]);
        assert_eq!(LineDetector::red(20.0, 20.0).phi(&faint).unwrap(), None);
    }

    #[test]
    fn no_line_is_none_and_grey_colour_is_an_error() {
        let f = frame_with_band(&[]);
        assert_eq!(LineDetector::red(20.0, 20.0).phi(&f).unwrap(), None);
        let grey = LineDetector {
            rgb: [0.5; 3],
            ..LineDetector::red(20.0, 20.0)
        };
        assert!(matches!(
            grey.phi(&frame_with_band(&[(3, 1.0)])),
            Err(Error::InvalidArgument { .. })
        ));
    }

    #[test]
    fn quantization_rounds_to_the_shifted_grid() {
        // p_gt = 12.3 px: offset 0 gives 12, offset 0.4 gives round(12.7) - 0.4 = 12.6.
        let phi = (12.3 - 10.0) / 100.0;
        assert!((quantize_phi(phi, 0.0, 100.0, 10.0) * 100.0 + 10.0 - 12.0).abs() < 1e-9);
        assert!((quantize_phi(phi, 0.4, 100.0, 10.0) * 100.0 + 10.0 - 12.6).abs() < 1e-9);
    }
}
