//! The sharpness decomposition (with `--oracle`): streams made from the true rotations,
//! one and `N_avg` frames (5.14), resampled in two passes or one, that split the sharpness
//! loss of the output into resampling, averaging and estimation ([`SHARPNESS_NOTE`]).

use amc_stabilize::metrics::{FrameMetrics, SequenceMetrics};
use amc_stabilize::warp::{PixelMap, source_from_output_matrix};
use amc_stabilize::{Parallelism, Stabilizer};
use anyhow::Result;
use embodied_core::camera::Camera;
use embodied_core::image::{Image, RgbImage};
use embodied_core::so3;
use nalgebra::{Rotation3, UnitQuaternion, Vector3};

use super::results::{SequenceResult, Stream};
use super::tables::fmt;
use crate::report::{Table, mean};

/// How the sharpness decomposition streams are made.
pub const SHARPNESS_NOTE: &str = "gt1 = the current frame's unstabilized reference image before the crop (downsampled, undistorted) warped by its true rotation (middle row) to a view that the stabilizer's SO(3) filter (5.11) computes from the TRUE orientations, bilinear like the stabilizer: none -> gt1 is the resampling loss; gt6 = the last N_avg such warps averaged (5.14): gt1 -> gt6 is the loss of averaging perfectly estimated global rotations (rolling shutter within frames, translation parallax, noise); gt6 -> stab adds the estimation error (and the estimated view); gt1s/gt6s = gt1/gt6 sampling the distorted downsampled frame ONCE per output pixel (the rotated ray projected through the fisheye) instead of undistorting first and warping the undistorted frame (two bilinear passes); est6s = the stabilizer's own estimates and view rendered that way (since the single-pass fisheye output path, this is what the stabilizer itself outputs: est6s equals stab up to the map interpolation)";

/// The sharpness decomposition streams' state (see [`SHARPNESS_NOTE`]).
pub(super) struct Oracle {
    filter: amc_stabilize::ViewFilter,
    source_cam: embodied_core::camera::Pinhole,
    output_cam: embodied_core::camera::Pinhole,
    ring: Vec<RgbImage>,
    ring_r: Vec<Rotation3<f64>>,
    next: usize,
    len: usize,
    maps: Vec<PixelMap>,
    one: RgbImage,
    one_valid: Image<u8>,
    avg: RgbImage,
    avg_valid: Image<u8>,
    /// The distorted processing-resolution frames (single-resampling streams).
    raw: Vec<RgbImage>,
    raw_camera: Camera,
    single: [RgbImage; 2],
    single_valid: [Image<u8>; 2],
    est_r: Vec<Rotation3<f64>>,
    est_next: usize,
    est_img: RgbImage,
    est_valid: Image<u8>,
    pub(super) metrics: [SequenceMetrics; 5],
}

/// Single-resampling average: output pixel `p` of `out_cam` averages the bilinear
/// samples of the distorted frames `raw[i]` at `cam.project(src_from_out[i] K_out^-1 p)`
/// (one resampling per frame, no intermediate undistorted image); `one` receives frame
/// `slot` alone. Valid where every frame covers the pixel.
#[allow(clippy::too_many_arguments)]
fn single_pass(
    raw: &[RgbImage],
    cam: &Camera,
    out_cam: &embodied_core::camera::Pinhole,
    src_from_out: &[Rotation3<f64>],
    slot: usize,
    mut one: Option<(&mut RgbImage, &mut Image<u8>)>,
    avg: &mut RgbImage,
    avg_valid: &mut Image<u8>,
) {
    let (ow, oh) = avg.dimensions();
    let o = out_cam;
    let to_u8 = |c: [f32; 3], n: usize| c.map(|v| (v / n as f32).round().clamp(0.0, 255.0) as u8);
    for y in 0..oh {
        for x in 0..ow {
            let ray = Vector3::new(
                (x as f64 - o.cx()) / o.fx(),
                (y as f64 - o.cy()) / o.fy(),
                1.0,
            );
            let mut acc = [0.0f32; 3];
            let mut n = 0usize;
            let mut all = true;
            let mut current = None;
            for (i, (img, r)) in raw.iter().zip(src_from_out).enumerate() {
                let sample = cam
                    .project(&(r * ray))
                    .ok()
                    .and_then(|px| bilinear_f32(img, px.x, px.y));
                match sample {
                    Some(c) => {
                        for k in 0..3 {
                            acc[k] += c[k];
                        }
                        n += 1;
                        if i == slot {
                            current = Some(c);
                        }
                    }
                    None => all = false,
                }
            }
            let idx = y * ow + x;
            if let Some((img, valid)) = one.as_mut() {
                img.as_mut_slice()[idx] = current.map_or([0; 3], |c| to_u8(c, 1));
                valid.as_mut_slice()[idx] = u8::from(current.is_some());
            }
            avg.as_mut_slice()[idx] = if n > 0 { to_u8(acc, n) } else { [0; 3] };
            avg_valid.as_mut_slice()[idx] = u8::from(all && n > 0);
        }
    }
}

/// Bilinear sample of `img` at `(u, v)` in floats (None outside the pixel centres' hull).
fn bilinear_f32(img: &RgbImage, u: f64, v: f64) -> Option<[f32; 3]> {
    let (w, h) = img.dimensions();
    if !(u >= 0.0 && v >= 0.0 && u <= (w - 1) as f64 && v <= (h - 1) as f64) {
        return None;
    }
    let (x0, y0) = (
        (u.floor() as usize).min(w - 2),
        (v.floor() as usize).min(h - 2),
    );
    let (fx, fy) = ((u - x0 as f64) as f32, (v - y0 as f64) as f32);
    let d = img.as_slice();
    let p = |x: usize, y: usize| d[y * w + x];
    let (a, b, c, e) = (p(x0, y0), p(x0 + 1, y0), p(x0, y0 + 1), p(x0 + 1, y0 + 1));
    Some([0, 1, 2].map(|k| {
        let top = f32::from(a[k]) * (1.0 - fx) + f32::from(b[k]) * fx;
        let bot = f32::from(c[k]) * (1.0 - fx) + f32::from(e[k]) * fx;
        top * (1.0 - fy) + bot * fy
    }))
}

impl Oracle {
    pub(super) fn new(stab: &Stabilizer, camera: &Camera, fps: f64) -> Result<Self> {
        let p = stab.params();
        let raw_camera = Camera::new(
            stab.processing_size().0,
            stab.processing_size().1,
            camera.model().box_downsampled(p.downsample)?,
        )?;
        let (pw, ph) = stab.processing_size();
        let (ow, oh) = stab.output_size();
        let blank = RgbImage::new(pw, ph, [0; 3])?;
        Ok(Self {
            filter: amc_stabilize::ViewFilter::for_frame_period(
                1.0 / fps,
                p.alpha_a_per_dt,
                p.alpha_b_per_dt,
            )?,
            source_cam: *stab.processing_camera(),
            output_cam: *stab.output_camera(),
            ring: vec![blank.clone(); p.n_avg],
            ring_r: vec![Rotation3::identity(); p.n_avg],
            next: 0,
            len: 0,
            maps: Vec::with_capacity(p.n_avg),
            one: RgbImage::new(ow, oh, [0; 3])?,
            one_valid: Image::new(ow, oh, 0u8)?,
            avg: RgbImage::new(ow, oh, [0; 3])?,
            avg_valid: Image::new(ow, oh, 0u8)?,
            raw: vec![blank.clone(); p.n_avg],
            raw_camera,
            single: [
                RgbImage::new(ow, oh, [0; 3])?,
                RgbImage::new(ow, oh, [0; 3])?,
            ],
            single_valid: [Image::new(ow, oh, 0u8)?, Image::new(ow, oh, 0u8)?],
            est_r: vec![Rotation3::identity(); p.n_avg],
            est_next: 0,
            est_img: RgbImage::new(ow, oh, [0; 3])?,
            est_valid: Image::new(ow, oh, 0u8)?,
            metrics: [
                SequenceMetrics::new(fps)?,
                SequenceMetrics::new(fps)?,
                SequenceMetrics::new(fps)?,
                SequenceMetrics::new(fps)?,
                SequenceMetrics::new(fps)?,
            ],
        })
    }

    /// Pushes the reference's uncropped processing image with its true `R_0i`.
    pub(super) fn push(
        &mut self,
        src: &RgbImage,
        raw: &RgbImage,
        q_true: &UnitQuaternion<f64>,
        est: Option<(Rotation3<f64>, Rotation3<f64>)>,
    ) -> Result<[FrameMetrics; 5]> {
        let r = q_true.to_rotation_matrix();
        let slot = self.next;
        self.ring[slot]
            .as_mut_slice()
            .copy_from_slice(src.as_slice());
        self.raw[slot]
            .as_mut_slice()
            .copy_from_slice(raw.as_slice());
        self.ring_r[slot] = r;
        self.next = (slot + 1) % self.ring.len();
        self.len = (self.len + 1).min(self.ring.len());
        self.filter.update(&r);
        let view = *self.filter.view();
        let map = |r_0i: &Rotation3<f64>| {
            PixelMap::new(&source_from_output_matrix(
                &self.source_cam,
                &(r_0i.inverse() * view),
                &self.output_cam,
            ))
        };
        let m1 = [map(&r)];
        amc_stabilize::averaging::direct_into(
            std::slice::from_ref(&self.ring[slot]),
            &m1,
            &mut self.one,
            &mut self.one_valid,
            Parallelism::Serial,
        )?;
        self.maps.clear();
        for r_0i in &self.ring_r[..self.len] {
            self.maps.push(map(r_0i));
        }
        amc_stabilize::averaging::direct_into(
            &self.ring[..self.len],
            &self.maps,
            &mut self.avg,
            &mut self.avg_valid,
            Parallelism::Serial,
        )?;
        let rs: Vec<Rotation3<f64>> = self.ring_r[..self.len]
            .iter()
            .map(|r_0i| r_0i.inverse() * view)
            .collect();
        let [s1, s6] = &mut self.single;
        let [v1, v6] = &mut self.single_valid;
        single_pass(
            &self.raw[..self.len],
            &self.raw_camera,
            &self.output_cam,
            &rs,
            slot,
            Some((s1, v1)),
            s6,
            v6,
        );
        // est6s: the stabilizer's own estimates and view, single resampling.
        let mut est_row = None;
        if let Some((q_est, q_view)) = est {
            let slot_e = self.est_next;
            self.est_r[slot_e] = q_est;
            self.est_next = (slot_e + 1) % self.est_r.len();
            let len = self.len;
            let rs: Vec<Rotation3<f64>> = self.est_r[..len]
                .iter()
                .map(|r_0i| r_0i.inverse() * q_view)
                .collect();
            single_pass(
                &self.raw[..len],
                &self.raw_camera,
                &self.output_cam,
                &rs,
                slot,
                None,
                &mut self.est_img,
                &mut self.est_valid,
            );
            est_row = Some(self.metrics[4].push(
                &self.est_img,
                Some(&self.est_valid),
                Some(so3::quat_to_wxyz(&so3::rotation_to_quat(&q_est))),
                Some(so3::quat_to_wxyz(&so3::rotation_to_quat(&q_view))),
            )?);
        }
        let q = Some(so3::quat_to_wxyz(q_true));
        let v = Some(so3::quat_to_wxyz(&so3::rotation_to_quat(&view)));
        Ok([
            self.metrics[0].push(&self.one, Some(&self.one_valid), q, v)?,
            self.metrics[1].push(&self.avg, Some(&self.avg_valid), q, v)?,
            self.metrics[2].push(&self.single[0], Some(&self.single_valid[0]), q, v)?,
            self.metrics[3].push(&self.single[1], Some(&self.single_valid[1]), q, v)?,
            est_row.unwrap_or_default(),
        ])
    }
}

/// The sharpness decomposition (needs the `gt1`/`gt6` rows of
/// [`BenchmarkOptions::oracle`](super::BenchmarkOptions::oracle)): per sequence the sharpness of none, gt1, gt6, stab and
/// the losses `1 - S_b / S_a` between consecutive streams, plus the totals over all
/// sequences, `1 - mean(S_b) / mean(S_a)` (the headline's formula).
pub fn sharpness_text(results: &[SequenceResult]) -> String {
    let streams = [
        Stream::Reference,
        Stream::TrueSingle,
        Stream::TrueAveraged,
        Stream::TrueSingleOnePass,
        Stream::TrueAveragedOnePass,
        Stream::Smooth,
        Stream::EstimatedAveragedOnePass,
    ];
    let get = |name: &str, mode: Stream| {
        results
            .iter()
            .find(|r| r.name == name && r.mode == mode)
            .and_then(|r| r.sharpness)
    };
    let mut names: Vec<&str> = Vec::new();
    for r in results {
        if !names.contains(&r.name.as_str()) {
            names.push(&r.name);
        }
    }
    let mut t = Table::new([
        "sequence",
        "S none",
        "S gt1",
        "S gt6",
        "S gt1s",
        "S gt6s",
        "S stab",
        "S est6s",
        "resample (2 passes) %",
        "resample (1 pass) %",
        "avg true R %",
        "avg true R (1 pass) %",
        "estimation %",
        "total %",
        "total, 1 pass %",
    ]);
    let loss = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) if a > 0.0 => Some(100.0 * (1.0 - b / a)),
        _ => None,
    };
    let mut rows: Vec<(String, [Option<f64>; 7])> = names
        .iter()
        .map(|n| (n.to_string(), streams.map(|m| get(n, m))))
        .collect();
    let means = streams.map(|m| mean(names.iter().filter_map(|n| get(n, m))));
    rows.push(("mean".into(), means));
    for (name, s) in rows {
        t.row([
            name,
            fmt(s[0], 4),
            fmt(s[1], 4),
            fmt(s[2], 4),
            fmt(s[3], 4),
            fmt(s[4], 4),
            fmt(s[5], 4),
            fmt(s[6], 4),
            fmt(loss(s[0], s[1]), 1),
            fmt(loss(s[0], s[3]), 1),
            fmt(loss(s[1], s[2]), 1),
            fmt(loss(s[3], s[4]), 1),
            fmt(loss(s[2], s[5]), 1),
            fmt(loss(s[0], s[5]), 1),
            fmt(loss(s[0], s[6]), 1),
        ]);
    }
    format!(
        "Sharpness decomposition (loss = 1 - S_after / S_before; mean row: of the means; {})\n{}",
        "gt = true rotations; s = one resampling of the distorted frame",
        t.render()
    )
}
