//! The row renderer: rows in parallel on rayon's current pool, each the mean over its
//! poses of the supersampled radiance (cull, intersect, shade per 32-pixel segment), then
//! degraded.

use std::cell::RefCell;
use std::sync::atomic::{AtomicU64, Ordering};

use embodied_core::image::Image;
use nalgebra::Isometry3;
use rayon::prelude::*;

use super::degrade::degrade_row;
use super::intersect::{LANES, NO_HIT, Prepared, intersect_run, prepare};
use super::shade::shade_span;
use super::shutter::Poses;
use super::{MAX_SEGMENT_RAYS, Region, Renderer, cull};
use crate::Result;
use crate::scene::Scene;

/// Per-thread scratch of the row renderer, reused across rows and frames.
#[derive(Debug, Default)]
pub(crate) struct RowScratch {
    /// Frame id and pose the `prepared` planes belong to.
    key: Option<(u64, Isometry3<f64>)>,
    prepared: Vec<Prepared>,
    candidates: Vec<u32>,
    acc: Vec<f32>,
    /// Per ray of a segment's sub-row: nearest hit distance, plane (as f32, or
    /// [`NO_HIT`]), lookup coordinates; shaded values.
    best_s: Vec<f32>,
    best_k: Vec<f32>,
    best_u: Vec<f32>,
    best_v: Vec<f32>,
    values: Vec<f32>,
}

thread_local! {
    static ROW_SCRATCH: RefCell<RowScratch> = RefCell::new(RowScratch::default());
}

/// Distinguishes render calls, so a thread's cached prepared planes are never reused for
/// another scene.
static FRAME_ID: AtomicU64 = AtomicU64::new(0);

impl Renderer {
    /// Renders `region` into `out` (resized if needed). `RGB` selects the channel layout
    /// of the accumulator; `write` converts a finished row (values in `[0, 1]`).
    pub(crate) fn render_region<const RGB: bool, O: Copy + Default + Send>(
        &self,
        scene: &Scene,
        poses: Poses<'_>,
        region: Region,
        seed: u64,
        out: &mut Image<O>,
        write: fn(&[f32], &mut [O]),
    ) -> Result<()> {
        self.check_region(region)?;
        poses.check_finite(region)?;
        if out.dimensions() != (region.width, region.height) {
            *out = Image::new(region.width, region.height, O::default())?;
        }
        let frame = FRAME_ID.fetch_add(1, Ordering::Relaxed);
        out.as_mut_slice()
            .par_chunks_mut(region.width)
            .enumerate()
            .for_each(|(i, out_row)| {
                let row_poses = poses.of_row(i);
                let v = region.y + i;
                ROW_SCRATCH.with(|cell| match cell.try_borrow_mut() {
                    Ok(mut s) => {
                        self.render_row::<RGB>(scene, row_poses, frame, v, region, seed, &mut s);
                        write(&s.acc, out_row);
                    }
                    Err(_) => {
                        let mut s = RowScratch::default();
                        self.render_row::<RGB>(scene, row_poses, frame, v, region, seed, &mut s);
                        write(&s.acc, out_row);
                    }
                })
            });
        Ok(())
    }

    /// Renders image row `v`, columns of `region`, into `s.acc` (`[0, 1]`, noise applied):
    /// the mean over `poses` (one pose, or the samples of an exposure) of the
    /// supersampled radiance. With one pose the sums are formed in the same order as
    /// without exposure support, so such images are unchanged bit for bit.
    #[allow(clippy::too_many_arguments)]
    fn render_row<const RGB: bool>(
        &self,
        scene: &Scene,
        poses: &[Isometry3<f64>],
        frame: u64,
        v: usize,
        region: Region,
        seed: u64,
        s: &mut RowScratch,
    ) {
        let ch = if RGB { 3 } else { 1 };
        s.acc.clear();
        s.acc.resize(region.width * ch, 0.0);
        for pose in poses {
            self.accumulate_row::<RGB>(scene, pose, frame, v, region, s);
        }
        let n = self.params.supersample;
        let inv = 1.0 / (n * n * poses.len().max(1)) as f32;
        for a in s.acc.iter_mut() {
            *a *= inv;
        }
        degrade_row(&self.params, &mut s.acc, ch, v, region.x, seed);
    }

    /// Adds the supersampled radiance sums of image row `v` seen from `pose` (columns of
    /// `region`) to `s.acc`.
    fn accumulate_row<const RGB: bool>(
        &self,
        scene: &Scene,
        pose: &Isometry3<f64>,
        frame: u64,
        v: usize,
        region: Region,
        s: &mut RowScratch,
    ) {
        if s.key != Some((frame, *pose)) {
            prepare(scene, pose, &mut s.prepared);
            s.key = Some((frame, *pose));
        }
        let RowScratch {
            prepared,
            candidates,
            acc,
            best_s,
            best_k,
            best_u,
            best_v,
            values,
            ..
        } = s;
        let ch = if RGB { 3 } else { 1 };
        let n = self.params.supersample;
        let line_len = self.camera.width() * n;
        let x_end = region.x + region.width;
        for buf in [&mut *best_s, &mut *best_k, &mut *best_u, &mut *best_v] {
            buf.resize(MAX_SEGMENT_RAYS, 0.0);
        }
        values.resize(3 * MAX_SEGMENT_RAYS, 0.0);
        let first_seg = region.x / self.segment_px;
        let last_seg = (x_end - 1) / self.segment_px;
        for seg in first_seg..=last_seg {
            let u0 = (seg * self.segment_px).max(region.x);
            let u1 = ((seg + 1) * self.segment_px).min(x_end);
            let cone = self.cones[v * self.segments + seg];
            cull::candidates(prepared, cone, candidates);
            let m = (u1 - u0) * n;
            // Whole SIMD chunks: the ray arrays carry LANES rays of padding at the end.
            let m_pad = m.div_ceil(LANES) * LANES;
            for j in 0..n {
                let start = (v * n + j) * line_len + u0 * n;
                let (Some(xs), Some(ys), Some(zs)) = (
                    self.ray_x.get(start..start + m_pad),
                    self.ray_y.get(start..start + m_pad),
                    self.ray_z.get(start..start + m_pad),
                ) else {
                    continue;
                };
                best_s[..m_pad].fill(f32::INFINITY);
                best_k[..m_pad].fill(NO_HIT);
                for &k in candidates.iter() {
                    if let Some(p) = prepared.get(k as usize) {
                        intersect_run(
                            p,
                            k as f32,
                            xs,
                            ys,
                            zs,
                            &mut best_s[..m_pad],
                            &mut best_k[..m_pad],
                            &mut best_u[..m_pad],
                            &mut best_v[..m_pad],
                        );
                    }
                }
                // Shade spans of rays that hit the same plane.
                let mut r = 0;
                while r < m {
                    let k = best_k[r];
                    let e = best_k[r..m]
                        .iter()
                        .position(|&q| q != k)
                        .map_or(m, |d| r + d);
                    shade_span::<RGB>(
                        scene,
                        k,
                        &best_u[r..e],
                        &best_v[r..e],
                        &mut values[r * ch..e * ch],
                    );
                    r = e;
                }
                let acc_seg = &mut acc[(u0 - region.x) * ch..(u1 - region.x) * ch];
                if n == 1 {
                    for (a, x) in acc_seg.iter_mut().zip(&values[..m * ch]) {
                        *a += x;
                    }
                } else {
                    for (a, px) in acc_seg
                        .chunks_exact_mut(ch)
                        .zip(values[..m * ch].chunks_exact(n * ch))
                    {
                        for sub in px.chunks_exact(ch) {
                            for (a, x) in a.iter_mut().zip(sub) {
                                *a += x;
                            }
                        }
                    }
                }
            }
        }
    }
}
