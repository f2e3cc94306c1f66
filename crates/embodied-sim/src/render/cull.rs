//! Segment culling: each 32-pixel row segment carries a bounding cone of its rays, and a
//! plane is tested on a segment only if the cone meets the four half-spaces through the
//! camera centre and the plane's edges (the facets of `intersect`). The test
//! is conservative: it never drops a hit.

use nalgebra::Vector3;

use super::intersect::{Prepared, to_f32};

/// The bounding cone of a row segment's rays: every valid ray `d` has
/// `angle(d, axis) <= theta`, `sin_theta` includes a rounding margin; `sin_theta >= 1`
/// disables culling.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Cone {
    pub(crate) axis: [f32; 3],
    pub(crate) sin_theta: f32,
    /// No valid ray in the segment (all background).
    pub(crate) empty: bool,
}

/// The cones of every segment of a `w x h` image with `n x n` rays per pixel and
/// `segment_px` pixels per segment, row-major; `ray(line, col)` is the unit ray of
/// sub-pixel line `line`, column `col` (zero outside the model's image).
pub(crate) fn segment_cones(
    w: usize,
    h: usize,
    n: usize,
    segment_px: usize,
    ray: impl Fn(usize, usize) -> Vector3<f64>,
) -> Vec<Cone> {
    let segments = w.div_ceil(segment_px);
    let mut cones = Vec::with_capacity(h * segments);
    for v in 0..h {
        for seg in 0..segments {
            let cols = seg * segment_px * n..((seg + 1) * segment_px).min(w) * n;
            let rays = (v * n..(v + 1) * n)
                .flat_map(|line| cols.clone().map(move |col| (line, col)))
                .map(|(line, col)| ray(line, col))
                .filter(|r| r.norm_squared() > 0.5);
            let sum: Vector3<f64> = rays.clone().sum();
            if rays.clone().next().is_none() {
                cones.push(Cone {
                    axis: [0.0; 3],
                    sin_theta: 2.0,
                    empty: true,
                });
                continue;
            }
            let norm = sum.norm();
            let cone = if norm > 1e-9 {
                let axis = sum / norm;
                let cos_min = rays.map(|r| r.dot(&axis)).fold(1.0, f64::min);
                let sin_theta = if cos_min > 0.05 {
                    (1.0 - cos_min * cos_min).max(0.0).sqrt() + 1e-4
                } else {
                    2.0
                };
                Cone {
                    axis: to_f32(&axis),
                    sin_theta: sin_theta as f32,
                    empty: false,
                }
            } else {
                Cone {
                    axis: [0.0; 3],
                    sin_theta: 2.0,
                    empty: false,
                }
            };
            cones.push(cone);
        }
    }
    cones
}

/// The indices of the `prepared` planes a segment with `cone` may see, into `out`.
pub(crate) fn candidates(prepared: &[Prepared], cone: Cone, out: &mut Vec<u32>) {
    out.clear();
    if cone.empty {
        return;
    }
    for (k, p) in prepared.iter().enumerate() {
        let inside = !p.cull
            || p.facets.iter().all(|f| {
                f[0] * cone.axis[0] + f[1] * cone.axis[1] + f[2] * cone.axis[2] >= -cone.sin_theta
            });
        if inside {
            out.push(k as u32);
        }
    }
}
