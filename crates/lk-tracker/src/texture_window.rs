//! Choosing a patch to track: the window of an image with the most texture in both
//! directions throughout (the Shi–Tomasi measure on the gradient structure tensor), the
//! patch an affine tracker can hold.

use embodied_core::image::GrayImage;

use crate::{Error, Rect, Result};

/// The `w x h` window of `image` whose weakest quadrant has the largest smaller
/// eigenvalue of its gradient structure tensor (Shi–Tomasi: texture in both directions,
/// which an affine patch tracker needs, and throughout the window, so that a window
/// straddling an object's edge loses), among windows whose centres lie in the central
/// half of the image, searched on an 8-pixel grid. An object's outline against a flat
/// surround is a strong gradient too, so the window may overlap an outline by a few
/// pixels; choose the window by hand when the patch must be exactly on one plane.
///
/// # Errors
/// [`Error::InvalidParameter`] when the window does not fit the image, or no window
/// of the grid has its centre in the central half.
pub fn most_textured_window(image: &GrayImage, w: usize, h: usize) -> Result<Rect> {
    let (iw, ih) = image.dimensions();
    if !(w >= 3 && h >= 3 && w <= iw && h <= ih) {
        return Err(Error::InvalidParameter {
            name: "window",
            reason: format!("a {w}x{h} window does not fit a {iw}x{ih} image"),
        });
    }
    let (gx, gy) = image.sobel();
    // Integral images of gx^2, gy^2, gx gy.
    let stride = iw + 1;
    let mut sums = vec![[0.0f64; 3]; stride * (ih + 1)];
    for y in 0..ih {
        let mut row = [0.0f64; 3];
        for x in 0..iw {
            let a = f64::from(gx.as_slice()[y * iw + x]);
            let b = f64::from(gy.as_slice()[y * iw + x]);
            row[0] += a * a;
            row[1] += b * b;
            row[2] += a * b;
            let above = sums[y * stride + x + 1];
            sums[(y + 1) * stride + x + 1] =
                [row[0] + above[0], row[1] + above[1], row[2] + above[2]];
        }
    }
    let window = |x: usize, y: usize, w: usize, h: usize| {
        let s = |xx: usize, yy: usize| sums[yy * stride + xx];
        let (a, b, c, d) = (s(x, y), s(x + w, y), s(x, y + h), s(x + w, y + h));
        [0, 1, 2].map(|k| d[k] - b[k] - c[k] + a[k])
    };
    let (cx_lo, cx_hi) = (iw / 4, 3 * iw / 4);
    let (cy_lo, cy_hi) = (ih / 4, 3 * ih / 4);
    let mut best: Option<(f64, usize, usize)> = None;
    let mut y = 0;
    while y + h <= ih {
        let mut x = 0;
        while x + w <= iw {
            let (cx, cy) = (x + w / 2, y + h / 2);
            if (cx_lo..=cx_hi).contains(&cx) && (cy_lo..=cy_hi).contains(&cy) {
                // Texture throughout: the weakest quadrant's smaller eigenvalue (a window
                // straddling an object's edge has a flat quadrant).
                let (hw, hh) = (w / 2, h / 2);
                let min_eig = [(0, 0), (hw, 0), (0, hh), (hw, hh)]
                    .iter()
                    .map(|&(dx, dy)| {
                        let [sxx, syy, sxy] = window(x + dx, y + dy, hw, hh);
                        let tr = 0.5 * (sxx + syy);
                        let det = sxx * syy - sxy * sxy;
                        tr - (tr * tr - det).max(0.0).sqrt()
                    })
                    .fold(f64::INFINITY, f64::min);
                if best.is_none_or(|b| min_eig > b.0) {
                    best = Some((min_eig, x, y));
                }
            }
            x += 8;
        }
        y += 8;
    }
    let (_, x, y) = best.ok_or_else(|| Error::InvalidParameter {
        name: "window",
        reason: format!(
            "no {w}x{h} window of the 8-pixel grid has its centre in the central half of a {iw}x{ih} image"
        ),
    })?;
    Ok(Rect::new(x, y, w, h))
}

#[cfg(test)]
mod tests {
    use super::*;
    use embodied_core::texture::natural_texture;

    #[test]
    fn the_most_textured_window_is_the_textured_square() {
        // A flat image with one textured 40x40 square centred at (120, 70): the chosen
        // 32x32 window must lie mostly on it. (The square's edge against the flat
        // surround is itself a strong gradient, so a window overlapping the edge by a few
        // pixels can win: at least 3/4 of the window must be on the square.)
        let mut img = GrayImage::new(200, 140, 0.5).unwrap();
        let tex = natural_texture(40, 40, 3).unwrap();
        for y in 0..40 {
            for x in 0..40 {
                img.as_mut_slice()[(50 + y) * 200 + 100 + x] = tex.get(x, y).unwrap();
            }
        }
        let r = most_textured_window(&img, 32, 32).unwrap();
        let overlap =
            |lo: usize, len: usize, a: usize, b: usize| (lo + len).min(b).saturating_sub(lo.max(a));
        let on_square = overlap(r.x, 32, 100, 140) * overlap(r.y, 32, 50, 90);
        assert!(
            4 * on_square >= 3 * 32 * 32,
            "{r:?}: {on_square} px on the square"
        );
    }

    #[test]
    fn a_window_larger_than_the_image_is_an_invalid_parameter() {
        let img = GrayImage::new(20, 10, 0.5).unwrap();
        let err = most_textured_window(&img, 32, 8).unwrap_err();
        assert!(
            matches!(err, Error::InvalidParameter { name: "window", .. }),
            "{err}"
        );
    }
}
