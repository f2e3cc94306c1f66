//! A ray-casting renderer: a [`Scene`] of planes seen by any
//! [`embodied_core::camera::Camera`] (pinhole or Kannala–Brandt fisheye) at a pose.
//!
//! Each pixel averages an `n x n` grid of rays spread over its area (supersampling, so
//! edges are anti-aliased and pixel quantization behaves like a real sensor's area
//! integration), each ray coloured by a bilinear texture lookup. Then, optionally,
//! additive Gaussian noise (seeded) and corrupted rows (a wireless link's dropouts) are
//! applied; values are clamped to `[0, 1]`. A rolling shutter takes one camera pose per
//! image row; an exposure ([`Renderer::render_rgb_exposure`], motion blur) takes several
//! per row and averages their radiance before the noise.
//!
//! Pixel convention (embodied-core's): pixel centres on integer coordinates, pixel `(u,
//! v)` covers `[u - 0.5, u + 0.5] x [v - 0.5, v + 0.5]`. Rays whose pixel lies outside a
//! fisheye model's image see the background.
//!
//! # How it is fast
//!
//! The unit rays of every sub-pixel are computed once per [`Renderer`] (camera frame,
//! `f32`, structure of arrays; rays outside a fisheye model's image are stored as zero
//! vectors, which hit nothing). Per frame — per row with a rolling shutter — every plane
//! is transformed into the camera frame once, so a ray test is three `f32` dot products
//! and a division, vectorised over a row segment. Each segment of
//! 32 pixels of a row carries a bounding cone of its rays (axis, half angle); a plane is
//! tested on a segment only if that cone meets the four half-spaces through the camera
//! centre and the plane's edges, a conservative test that culls most planes.
//!
//! # Threads and determinism
//!
//! Rows are rendered in parallel on rayon's current pool (the global pool unless the
//! caller runs inside [`rayon::ThreadPool::install`]; use a 1-thread pool to render on
//! one thread). The result does not depend on the number of threads: noise and corrupted
//! rows use a ChaCha8 stream per row (key from `seed`, stream number = row index), so a
//! row's random numbers are the same whichever thread renders it, and a region (crop)
//! render gives exactly the pixels of the full render, noise included (the row's stream
//! is drawn from column 0, so a region's noise costs as much as its rows' full width).
//! Poses per row are evaluated on the calling thread first, so the pose closures need not
//! be `Sync`.

use std::cell::RefCell;
use std::sync::atomic::{AtomicU64, Ordering};

use embodied_core::camera::Camera;
use embodied_core::image::{GrayImage, Image, RgbImage};
use glam::Vec4;
use nalgebra::{Isometry3, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use crate::scene::{Material, Scene};
use crate::{Error, Result};

/// Renderer settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderParams {
    /// Rays per pixel along each axis (`n x n` per pixel); 1 disables anti-aliasing.
    pub supersample: usize,
    /// Standard deviation of the additive Gaussian noise, in grey levels (`[0, 1]` scale;
    /// per channel for RGB). 0 disables it.
    pub noise_sigma: f32,
    /// Probability that a row is corrupted (replaced by uniform random values), per row
    /// and frame. 0 disables it.
    pub corrupted_row_probability: f64,
}

impl Default for RenderParams {
    /// 3 x 3 supersampling, no noise, no corrupted rows.
    fn default() -> Self {
        Self {
            supersample: 3,
            noise_sigma: 0.0,
            corrupted_row_probability: 0.0,
        }
    }
}

/// A rectangle of pixels of the camera's image: columns `x..x + width`, rows
/// `y..y + height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Region {
    /// First column.
    pub x: usize,
    /// First row.
    pub y: usize,
    /// Number of columns (> 0).
    pub width: usize,
    /// Number of rows (> 0).
    pub height: usize,
}

impl Region {
    /// Columns `x..x + width`, rows `y..y + height`.
    pub fn new(x: usize, y: usize, width: usize, height: usize) -> Self {
        Self {
            x,
            y,
            width,
            height,
        }
    }
}

/// Pixels per row segment (one bounding cone each), at most.
const SEGMENT_PX: usize = 32;
/// Rays per segment and sub-row, at most (sizes the stack buffers).
const MAX_SEGMENT_RAYS: usize = 256;
/// The plane index (as f32) of a ray that hit nothing.
const NO_HIT: f32 = -1.0;
/// Rec. 601 luma weights.
const LUMA: [f32; 3] = [0.299, 0.587, 0.114];

fn luma(c: [f32; 3]) -> f32 {
    LUMA[0] * c[0] + LUMA[1] * c[1] + LUMA[2] * c[2]
}

/// The bounding cone of a row segment's rays: every valid ray `d` has
/// `angle(d, axis) <= theta`, `sin_theta` includes a rounding margin; `sin_theta >= 1`
/// disables culling.
#[derive(Debug, Clone, Copy)]
struct Cone {
    axis: [f32; 3],
    sin_theta: f32,
    /// No valid ray in the segment (all background).
    empty: bool,
}

/// A plane in the camera frame of one pose: for a unit camera ray `d`,
/// `s = neg_oz / (n . d)` is the ray parameter (m), `(ou + s ex . d, ov + s ey . d)` the
/// hit in texel coordinates (textures) or plane metres (flat), inside iff within
/// `[lo_u, hi_u] x [lo_v, hi_v]`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Prepared {
    n: [f32; 3],
    ex: [f32; 3],
    ey: [f32; 3],
    neg_oz: f32,
    ou: f32,
    ov: f32,
    lo_u: f32,
    hi_u: f32,
    lo_v: f32,
    hi_v: f32,
    /// Inward unit normals of the four planes through the camera centre and the
    /// rectangle's edges: a ray hits the rectangle iff it lies in all four half-spaces.
    facets: [[f32; 3]; 4],
    /// Whether `facets` may be used to cull (false when the camera centre is (nearly) in
    /// the plane).
    cull: bool,
}

/// Per-thread scratch of the row renderer, reused across rows and frames.
#[derive(Debug, Default)]
struct RowScratch {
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
    static POSES: RefCell<Vec<Isometry3<f64>>> = const { RefCell::new(Vec::new()) };
}

/// Distinguishes render calls, so a thread's cached prepared planes are never reused for
/// another scene.
static FRAME_ID: AtomicU64 = AtomicU64::new(0);

/// The camera pose of every rendered row.
#[derive(Clone, Copy)]
enum Poses<'a> {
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

fn pose_is_finite(pose: &Isometry3<f64>) -> bool {
    pose.translation.vector.iter().all(|c| c.is_finite())
        && pose.rotation.coords.iter().all(|c| c.is_finite())
}

fn to_f32(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// The planes of `scene` in the camera frame of `world_from_camera`, into `out`.
fn prepare(scene: &Scene, world_from_camera: &Isometry3<f64>, out: &mut Vec<Prepared>) {
    out.clear();
    let rc = world_from_camera.rotation.to_rotation_matrix().into_inner();
    let c = world_from_camera.translation.vector;
    for plane in scene.planes() {
        let wp = plane.world_from_plane();
        let rpt = wp.rotation.to_rotation_matrix().into_inner().transpose();
        // plane_from_camera: rotation m, camera centre o in the plane frame.
        let m = rpt * rc;
        let o = rpt * (c - wp.translation.vector);
        let (hw, hh) = (0.5 * plane.width_m(), 0.5 * plane.height_m());
        // Plane metres (x, y) -> lookup coordinates (a x + bu, a y + bv).
        let (a, bu, bv) = match plane.material() {
            Material::Flat { .. } => (1.0, 0.0, 0.0),
            Material::GrayTexture {
                metres_per_texel, ..
            }
            | Material::RgbTexture {
                metres_per_texel, ..
            } => (
                1.0 / metres_per_texel,
                hw / metres_per_texel - 0.5,
                hh / metres_per_texel - 0.5,
            ),
        };
        let row = |i: usize| Vector3::new(m[(i, 0)], m[(i, 1)], m[(i, 2)]);
        let corners = plane.corners_world().map(|p| rc.transpose() * (p - c));
        let scale = corners.iter().map(|p| p.norm()).fold(0.0, f64::max);
        let mut cull = o.z.abs() > 1e-9 * (1.0 + scale) && scale.is_finite();
        let mut facets = [[0.0f32; 3]; 4];
        for (i, f_out) in facets.iter_mut().enumerate() {
            let mut f = corners[i].cross(&corners[(i + 1) % 4]);
            if f.dot(&corners[(i + 2) % 4]) < 0.0 {
                f = -f;
            }
            let norm = f.norm();
            if !(norm.is_finite() && norm > 1e-12 * scale * scale) {
                cull = false;
                continue;
            }
            *f_out = to_f32(&(f / norm));
        }
        out.push(Prepared {
            n: to_f32(&row(2)),
            ex: to_f32(&(row(0) * a)),
            ey: to_f32(&(row(1) * a)),
            neg_oz: (-o.z) as f32,
            ou: (a * o.x + bu) as f32,
            ov: (a * o.y + bv) as f32,
            lo_u: (-a * hw + bu) as f32,
            hi_u: (a * hw + bu) as f32,
            lo_v: (-a * hh + bv) as f32,
            hi_v: (a * hh + bv) as f32,
            facets,
            cull,
        });
    }
}

/// SIMD width of the intersection loop (one SSE register of f32).
const LANES: usize = 4;

#[inline]
fn load4(c: &[f32]) -> Vec4 {
    match <[f32; 4]>::try_from(c) {
        Ok(a) => Vec4::from_array(a),
        Err(_) => Vec4::ZERO,
    }
}

#[inline]
fn store4(c: &mut [f32], v: Vec4) {
    if let Ok(a) = <&mut [f32; 4]>::try_from(c) {
        *a = v.to_array();
    }
}

/// Nearest-hit update of one plane (index `k`, as f32) over a run of rays (structure of
/// arrays, a multiple of [`LANES`] long), four rays per step.
#[inline]
#[allow(clippy::too_many_arguments)]
fn intersect_run(
    p: &Prepared,
    k: f32,
    xs: &[f32],
    ys: &[f32],
    zs: &[f32],
    best_s: &mut [f32],
    best_k: &mut [f32],
    best_u: &mut [f32],
    best_v: &mut [f32],
) {
    let sp = |x: f32| Vec4::splat(x);
    let (n0, n1, n2) = (sp(p.n[0]), sp(p.n[1]), sp(p.n[2]));
    let (ex0, ex1, ex2) = (sp(p.ex[0]), sp(p.ex[1]), sp(p.ex[2]));
    let (ey0, ey1, ey2) = (sp(p.ey[0]), sp(p.ey[1]), sp(p.ey[2]));
    let (neg_oz, ou, ov) = (sp(p.neg_oz), sp(p.ou), sp(p.ov));
    let (lo_u, hi_u, lo_v, hi_v) = (sp(p.lo_u), sp(p.hi_u), sp(p.lo_v), sp(p.hi_v));
    let (eps, kk) = (sp(1e-12), sp(k));
    let chunks = xs
        .chunks_exact(LANES)
        .zip(ys.chunks_exact(LANES))
        .zip(zs.chunks_exact(LANES))
        .zip(best_s.chunks_exact_mut(LANES))
        .zip(best_k.chunks_exact_mut(LANES))
        .zip(best_u.chunks_exact_mut(LANES))
        .zip(best_v.chunks_exact_mut(LANES));
    for ((((((xs, ys), zs), bs), bk), bu), bv) in chunks {
        let (x, y, z) = (load4(xs), load4(ys), load4(zs));
        let dn = n0 * x + n1 * y + n2 * z;
        let s = neg_oz / dn;
        let u = ou + s * (ex0 * x + ex1 * y + ex2 * z);
        let v = ov + s * (ey0 * x + ey1 * y + ey2 * z);
        let old_s = load4(bs);
        let hit = dn.abs().cmpge(eps)
            & s.cmpgt(Vec4::ZERO)
            & s.cmplt(old_s)
            & u.cmpge(lo_u)
            & u.cmple(hi_u)
            & v.cmpge(lo_v)
            & v.cmple(hi_v);
        if hit.any() {
            store4(bs, Vec4::select(hit, s, old_s));
            store4(bk, Vec4::select(hit, kk, load4(bk)));
            store4(bu, Vec4::select(hit, u, load4(bu)));
            store4(bv, Vec4::select(hit, v, load4(bv)));
        }
    }
}

#[inline]
fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + t * (b - a)
}

/// Bilinear lookup geometry of a `w x h` texture (as [`crate::Plane::shade`]: texel
/// coordinates clamped to `[0, w - 1] x [0, h - 1]`, the last cell reused on the border).
#[derive(Clone, Copy)]
struct Taps {
    w: usize,
    u_max: f32,
    v_max: f32,
    x0_max: i32,
    y0_max: i32,
    dx: usize,
    dy: usize,
}

impl Taps {
    fn new(w: usize, h: usize) -> Self {
        let to_i32 = |x: usize| i32::try_from(x).unwrap_or(i32::MAX);
        Self {
            w,
            // The cell rounding of `at` needs coordinates below 2^22: textures wider or
            // taller than 4 million texels are sampled up to texel 4 million only.
            u_max: w.saturating_sub(1).min(4_000_000) as f32,
            v_max: h.saturating_sub(1).min(4_000_000) as f32,
            x0_max: to_i32(w.saturating_sub(2)),
            y0_max: to_i32(h.saturating_sub(2)),
            dx: usize::from(w > 1),
            dy: if h > 1 { w } else { 0 },
        }
    }

    /// Whether the texture has at least 2 x 2 texels (the fast path's case).
    fn full(&self) -> bool {
        self.dx == 1 && self.dy == self.w
    }

    /// Index of the top-left texel and the fractions at `(u, v)`.
    ///
    /// The cell is found by rounding `u - 0.5` to the nearest integer with the
    /// `1.5 * 2^23` trick (cheaper than a saturating float-to-int conversion); at a tie
    /// this may pick the neighbouring cell with fraction 0 or 1, which interpolates to the
    /// same value.
    #[inline]
    fn at(&self, u: f32, v: f32) -> (usize, f32, f32) {
        const MAGIC: f32 = 12_582_912.0; // 1.5 * 2^23
        let u = u.max(0.0).min(self.u_max);
        let v = v.max(0.0).min(self.v_max);
        let cell = |x: f32, max: i32| {
            // For |y| < 2^22, y + 1.5 * 2^23 lies in [2^23, 2^24), where floats are the
            // integers: its mantissa is 2^22 + round(y).
            let r = ((x - 0.5 + MAGIC).to_bits() & 0x007f_ffff) as i32 - 0x0040_0000;
            r.min(max).max(0)
        };
        let x0 = cell(u, self.x0_max);
        let y0 = cell(v, self.y0_max);
        (
            y0 as usize * self.w + x0 as usize,
            u - x0 as f32,
            v - y0 as f32,
        )
    }

    /// The four texels at top-left index `i` (any texture size; 0 outside the data).
    #[inline]
    fn quad<T: Copy + Default>(&self, d: &[T], i: usize) -> [T; 4] {
        let at = |j: usize| d.get(j).copied().unwrap_or_default();
        [
            at(i),
            at(i + self.dx),
            at(i + self.dy),
            at(i + self.dy + self.dx),
        ]
    }

    /// The four texels at top-left index `i` of a texture of at least 2 x 2 texels.
    #[inline]
    fn quad_full<T: Copy + Default>(&self, d: &[T], i: usize) -> [T; 4] {
        let w = self.w;
        match i.checked_add(w + 2).and_then(|end| d.get(i..end)) {
            Some(q) if q.len() == w + 2 => [q[0], q[1], q[w], q[w + 1]],
            _ => [T::default(); 4],
        }
    }
}

#[inline]
fn bilerp(q: [f32; 4], fx: f32, fy: f32) -> f32 {
    lerp(lerp(q[0], q[1], fx), lerp(q[2], q[3], fx), fy)
}

/// Colours of a span of rays that all hit plane `k` (or nothing, `k == NO_HIT`), into
/// `out` (per ray: grey luma, or linear RGB when `RGB`).
#[inline]
fn shade_span<const RGB: bool>(scene: &Scene, k: f32, us: &[f32], vs: &[f32], out: &mut [f32]) {
    let ch = if RGB { 3 } else { 1 };
    let emit = |out: &mut [f32], c: [f32; 3]| {
        if RGB {
            for o in out.chunks_exact_mut(3) {
                o.copy_from_slice(&c);
            }
        } else {
            out.fill(luma(c));
        }
    };
    let plane = if k >= 0.0 {
        scene.planes().get(k as usize)
    } else {
        None
    };
    let Some(plane) = plane else {
        emit(out, scene.background());
        return;
    };
    let luma_sum = LUMA[0] + LUMA[1] + LUMA[2];
    match plane.material() {
        Material::Flat { rgb } => emit(out, *rgb),
        Material::GrayTexture { image, .. } => {
            let t = Taps::new(image.width(), image.height());
            let d = image.as_slice();
            let rays = us.iter().zip(vs).zip(out.chunks_exact_mut(ch));
            let put = |o: &mut [f32], g: f32| {
                if RGB {
                    o.fill(g);
                } else {
                    o[0] = luma_sum * g;
                }
            };
            if t.full() {
                for ((&u, &v), o) in rays {
                    let (i, fx, fy) = t.at(u, v);
                    put(o, bilerp(t.quad_full(d, i), fx, fy));
                }
            } else {
                for ((&u, &v), o) in rays {
                    let (i, fx, fy) = t.at(u, v);
                    put(o, bilerp(t.quad(d, i), fx, fy));
                }
            }
        }
        Material::RgbTexture { image, .. } => {
            let t = Taps::new(image.width(), image.height());
            let d = image.as_slice();
            for ((&u, &v), o) in us.iter().zip(vs).zip(out.chunks_exact_mut(ch)) {
                let (i, fx, fy) = t.at(u, v);
                let q = if t.full() {
                    t.quad_full(d, i)
                } else {
                    t.quad(d, i)
                };
                let c = [0, 1, 2].map(|c| bilerp(q.map(|p| f32::from(p[c])), fx, fy) / 255.0);
                if RGB {
                    o.copy_from_slice(&c);
                } else {
                    o[0] = luma(c);
                }
            }
        }
    }
}

/// A renderer for one camera: the camera-frame rays of every sub-pixel are computed once
/// (fisheye unprojection is iterative) and reused by every frame.
#[derive(Debug, Clone)]
pub struct Renderer {
    camera: Camera,
    params: RenderParams,
    /// Unit rays (camera frame) of the sub-pixel grid, `height * n` lines of `width * n`
    /// rays, row-major; zero outside the model's image.
    ray_x: Vec<f32>,
    ray_y: Vec<f32>,
    ray_z: Vec<f32>,
    /// Pixels per row segment.
    segment_px: usize,
    /// Segments per row.
    segments: usize,
    /// Bounding cone of each row segment, row-major.
    cones: Vec<Cone>,
}

impl Renderer {
    /// A renderer for `camera` with `params`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when `supersample` is 0 or above 16, `noise_sigma` is
    /// negative or not finite, or `corrupted_row_probability` is outside `[0, 1]`.
    pub fn new(camera: Camera, params: RenderParams) -> Result<Self> {
        let n = params.supersample;
        if n == 0 || n > 16 {
            return Err(Error::invalid(
                "supersample",
                format!("rays per pixel axis must be in 1..=16, got {n}"),
            ));
        }
        if !(params.noise_sigma.is_finite() && params.noise_sigma >= 0.0) {
            return Err(Error::invalid(
                "noise_sigma",
                format!("must be finite and >= 0, got {}", params.noise_sigma),
            ));
        }
        if !(0.0..=1.0).contains(&params.corrupted_row_probability) {
            return Err(Error::invalid(
                "corrupted_row_probability",
                format!(
                    "must lie in [0, 1], got {}",
                    params.corrupted_row_probability
                ),
            ));
        }
        let (w, h) = (camera.width(), camera.height());
        let line_len = w * n;
        // Fisheye unprojection is iterative: compute the lines in parallel.
        let lines: Vec<Vec<[f32; 3]>> = (0..h * n)
            .into_par_iter()
            .map(|line| {
                let (v, j) = (line / n, line % n);
                let dv = (j as f64 + 0.5) / n as f64 - 0.5;
                (0..line_len)
                    .map(|col| {
                        let (u, i) = (col / n, col % n);
                        let du = (i as f64 + 0.5) / n as f64 - 0.5;
                        let px = Vector2::new(u as f64 + du, v as f64 + dv);
                        camera
                            .unproject(&px)
                            .ok()
                            .map(|r| r.normalize())
                            .filter(|r| r.iter().all(|c| c.is_finite()))
                            .map_or([0.0; 3], |r| to_f32(&r))
                    })
                    .collect()
            })
            .collect();
        let total = h * n * line_len;
        let (mut ray_x, mut ray_y, mut ray_z) = (
            Vec::with_capacity(total + LANES),
            Vec::with_capacity(total + LANES),
            Vec::with_capacity(total + LANES),
        );
        for r in lines.iter().flatten() {
            ray_x.push(r[0]);
            ray_y.push(r[1]);
            ray_z.push(r[2]);
        }
        // Padding, so every run can be processed in whole SIMD chunks (zero rays hit
        // nothing).
        for rays in [&mut ray_x, &mut ray_y, &mut ray_z] {
            rays.extend([0.0; LANES]);
        }
        let segment_px = SEGMENT_PX.min(MAX_SEGMENT_RAYS / n).max(1);
        let segments = w.div_ceil(segment_px);
        let mut cones = Vec::with_capacity(h * segments);
        let ray = |line: usize, col: usize| {
            let i = line * line_len + col;
            Vector3::new(
                f64::from(ray_x[i]),
                f64::from(ray_y[i]),
                f64::from(ray_z[i]),
            )
        };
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
        Ok(Self {
            camera,
            params,
            ray_x,
            ray_y,
            ray_z,
            segment_px,
            segments,
            cones,
        })
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The settings.
    pub fn params(&self) -> &RenderParams {
        &self.params
    }

    /// The whole image as a [`Region`].
    pub fn full_region(&self) -> Region {
        Region::new(0, 0, self.camera.width(), self.camera.height())
    }

    fn check_region(&self, region: Region) -> Result<()> {
        let (w, h) = (self.camera.width(), self.camera.height());
        let fits = |a: usize, len: usize, max: usize| {
            len > 0 && a.checked_add(len).is_some_and(|e| e <= max)
        };
        if fits(region.x, region.width, w) && fits(region.y, region.height, h) {
            Ok(())
        } else {
            Err(Error::invalid(
                "region",
                format!("{region:?} must be non-empty and lie inside the {w} x {h} image"),
            ))
        }
    }

    /// Renders `region` into `out` (resized if needed). `RGB` selects the channel layout
    /// of the accumulator; `write` converts a finished row (values in `[0, 1]`).
    fn render_region<const RGB: bool, O: Copy + Default + Send>(
        &self,
        scene: &Scene,
        poses: Poses<'_>,
        region: Region,
        seed: u64,
        out: &mut Image<O>,
        write: fn(&[f32], &mut [O]),
    ) -> Result<()> {
        self.check_region(region)?;
        match poses {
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
        if out.dimensions() != (region.width, region.height) {
            *out = Image::new(region.width, region.height, O::default())?;
        }
        let frame = FRAME_ID.fetch_add(1, Ordering::Relaxed);
        out.as_mut_slice()
            .par_chunks_mut(region.width)
            .enumerate()
            .for_each(|(i, out_row)| {
                let row_poses = match poses {
                    Poses::Global(p) => std::slice::from_ref(p),
                    Poses::PerRow(ps) => std::slice::from_ref(&ps[i]),
                    Poses::PerRowSamples { poses, samples } => {
                        &poses[i * samples..(i + 1) * samples]
                    }
                };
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
        self.degrade_row(&mut s.acc, ch, v, region.x, seed);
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
            candidates.clear();
            if !cone.empty {
                for (k, p) in prepared.iter().enumerate() {
                    let inside = !p.cull
                        || p.facets.iter().all(|f| {
                            f[0] * cone.axis[0] + f[1] * cone.axis[1] + f[2] * cone.axis[2]
                                >= -cone.sin_theta
                        });
                    if inside {
                        candidates.push(k as u32);
                    }
                }
            }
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

    /// Noise or corruption of image row `v` (values from column `x0` on, `channels` per
    /// pixel), then clamping to `[0, 1]`. The row's stream is drawn from column 0, so a
    /// region gets the full render's values.
    fn degrade_row(&self, values: &mut [f32], channels: usize, v: usize, x0: usize, seed: u64) {
        let sigma = self.params.noise_sigma;
        let p = self.params.corrupted_row_probability;
        if sigma > 0.0 || p > 0.0 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(v as u64);
            let lo = x0 * channels;
            if p > 0.0 && rng.random::<f64>() < p {
                for _ in 0..lo {
                    let _: f32 = rng.random();
                }
                for x in values.iter_mut() {
                    *x = rng.random::<f32>();
                }
            } else if sigma > 0.0 {
                for _ in 0..lo {
                    let _: f32 = StandardNormal.sample(&mut rng);
                }
                for x in values.iter_mut() {
                    let z: f32 = StandardNormal.sample(&mut rng);
                    *x += sigma * z;
                }
            }
        }
        for x in values.iter_mut() {
            *x = x.clamp(0.0, 1.0);
        }
    }

    /// Evaluates the rows' poses of `region` on the calling thread (into a reused
    /// thread-local buffer) and runs `body` with them.
    fn with_row_poses<R>(
        &self,
        world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
        region: Region,
        body: impl FnOnce(&[Isometry3<f64>]) -> R,
    ) -> R {
        let fill = |buf: &mut Vec<Isometry3<f64>>| {
            buf.clear();
            buf.extend((region.y..region.y + region.height).map(world_from_camera_at_row));
        };
        POSES.with(|cell| match cell.try_borrow_mut() {
            Ok(mut buf) => {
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

    /// A grey image (`[0, 1]`, Rec. 601 luma of the scene's colours) from a global-shutter
    /// camera at `world_from_camera`; `seed` drives the noise and corrupted rows.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a non-finite pose.
    pub fn render_gray(
        &self,
        scene: &Scene,
        world_from_camera: &Isometry3<f64>,
        seed: u64,
    ) -> Result<GrayImage> {
        let mut out = GrayImage::new(self.camera.width(), self.camera.height(), 0.0)?;
        self.render_gray_into(scene, world_from_camera, seed, &mut out)?;
        Ok(out)
    }

    /// [`Renderer::render_gray`] into `out` (resized to the camera's size if needed, so a
    /// sequence reuses one buffer).
    ///
    /// # Errors
    /// As [`Renderer::render_gray`].
    pub fn render_gray_into(
        &self,
        scene: &Scene,
        world_from_camera: &Isometry3<f64>,
        seed: u64,
        out: &mut GrayImage,
    ) -> Result<()> {
        self.render_region::<false, f32>(
            scene,
            Poses::Global(world_from_camera),
            self.full_region(),
            seed,
            out,
            write_gray,
        )
    }

    /// As [`Renderer::render_gray`] with a rolling shutter: row `v` is exposed at the
    /// pose `world_from_camera_at_row(v)`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when a row's pose is not finite.
    pub fn render_gray_rolling(
        &self,
        scene: &Scene,
        world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
        seed: u64,
    ) -> Result<GrayImage> {
        self.render_gray_region(scene, world_from_camera_at_row, self.full_region(), seed)
    }

    /// [`Renderer::render_gray_rolling`] into `out` (resized if needed).
    ///
    /// # Errors
    /// As [`Renderer::render_gray_rolling`].
    pub fn render_gray_rolling_into(
        &self,
        scene: &Scene,
        world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
        seed: u64,
        out: &mut GrayImage,
    ) -> Result<()> {
        self.render_gray_region_into(
            scene,
            world_from_camera_at_row,
            self.full_region(),
            seed,
            out,
        )
    }

    /// The `region.width x region.height` crop at `region` of
    /// [`Renderer::render_gray_rolling`]'s image, pixel for pixel (noise and corrupted
    /// rows included): only the region's rays are cast, and
    /// `world_from_camera_at_row` is called for the region's rows (image row indices)
    /// only.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when the region is empty or leaves the image, or a
    /// row's pose is not finite.
    pub fn render_gray_region(
        &self,
        scene: &Scene,
        world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
        region: Region,
        seed: u64,
    ) -> Result<GrayImage> {
        self.check_region(region)?;
        let mut out = GrayImage::new(region.width, region.height, 0.0)?;
        self.render_gray_region_into(scene, world_from_camera_at_row, region, seed, &mut out)?;
        Ok(out)
    }

    /// [`Renderer::render_gray_region`] into `out` (resized to the region if needed).
    ///
    /// # Errors
    /// As [`Renderer::render_gray_region`].
    pub fn render_gray_region_into(
        &self,
        scene: &Scene,
        world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
        region: Region,
        seed: u64,
        out: &mut GrayImage,
    ) -> Result<()> {
        self.check_region(region)?;
        self.with_row_poses(world_from_camera_at_row, region, |poses| {
            self.render_region::<false, f32>(
                scene,
                Poses::PerRow(poses),
                region,
                seed,
                out,
                write_gray,
            )
        })
    }

    /// An 8-bit RGB image from a global-shutter camera at `world_from_camera`; `seed`
    /// drives the noise and corrupted rows.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a non-finite pose.
    pub fn render_rgb(
        &self,
        scene: &Scene,
        world_from_camera: &Isometry3<f64>,
        seed: u64,
    ) -> Result<RgbImage> {
        let mut out = RgbImage::new(self.camera.width(), self.camera.height(), [0; 3])?;
        self.render_rgb_into(scene, world_from_camera, seed, &mut out)?;
        Ok(out)
    }

    /// [`Renderer::render_rgb`] into `out` (resized if needed).
    ///
    /// # Errors
    /// As [`Renderer::render_rgb`].
    pub fn render_rgb_into(
        &self,
        scene: &Scene,
        world_from_camera: &Isometry3<f64>,
        seed: u64,
        out: &mut RgbImage,
    ) -> Result<()> {
        self.render_region::<true, [u8; 3]>(
            scene,
            Poses::Global(world_from_camera),
            self.full_region(),
            seed,
            out,
            write_rgb,
        )
    }

    /// As [`Renderer::render_rgb`] with a rolling shutter (a pose per row).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when a row's pose is not finite.
    pub fn render_rgb_rolling(
        &self,
        scene: &Scene,
        world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
        seed: u64,
    ) -> Result<RgbImage> {
        self.render_rgb_region(scene, world_from_camera_at_row, self.full_region(), seed)
    }

    /// [`Renderer::render_rgb_rolling`] into `out` (resized if needed).
    ///
    /// # Errors
    /// As [`Renderer::render_rgb_rolling`].
    pub fn render_rgb_rolling_into(
        &self,
        scene: &Scene,
        world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
        seed: u64,
        out: &mut RgbImage,
    ) -> Result<()> {
        self.render_rgb_region_into(
            scene,
            world_from_camera_at_row,
            self.full_region(),
            seed,
            out,
        )
    }

    /// The crop at `region` of [`Renderer::render_rgb_rolling`]'s image, pixel for pixel
    /// (as [`Renderer::render_gray_region`]).
    ///
    /// # Errors
    /// As [`Renderer::render_gray_region`].
    pub fn render_rgb_region(
        &self,
        scene: &Scene,
        world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
        region: Region,
        seed: u64,
    ) -> Result<RgbImage> {
        self.check_region(region)?;
        let mut out = RgbImage::new(region.width, region.height, [0; 3])?;
        self.render_rgb_region_into(scene, world_from_camera_at_row, region, seed, &mut out)?;
        Ok(out)
    }

    /// [`Renderer::render_rgb_region`] into `out` (resized to the region if needed).
    ///
    /// # Errors
    /// As [`Renderer::render_gray_region`].
    pub fn render_rgb_region_into(
        &self,
        scene: &Scene,
        world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
        region: Region,
        seed: u64,
        out: &mut RgbImage,
    ) -> Result<()> {
        self.check_region(region)?;
        self.with_row_poses(world_from_camera_at_row, region, |poses| {
            self.render_region::<true, [u8; 3]>(
                scene,
                Poses::PerRow(poses),
                region,
                seed,
                out,
                write_rgb,
            )
        })
    }
}

impl Renderer {
    /// An 8-bit RGB image integrated over an exposure (motion blur): every row is the
    /// mean of `samples` renders, sample `k` of image row `v` seen from
    /// `world_from_camera_at(v, k)` (the caller picks the sample times, e.g. spread over
    /// each row's exposure window of a rolling shutter); noise and corrupted rows are
    /// applied once, to the mean. With `samples = 1` this is
    /// [`Renderer::render_rgb_rolling`] bit for bit. The cost grows linearly with
    /// `samples`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] when `samples` is 0 or a pose is not finite.
    pub fn render_rgb_exposure(
        &self,
        scene: &Scene,
        world_from_camera_at: &dyn Fn(usize, usize) -> Isometry3<f64>,
        samples: usize,
        seed: u64,
    ) -> Result<RgbImage> {
        let mut out = RgbImage::new(self.camera.width(), self.camera.height(), [0; 3])?;
        self.render_rgb_exposure_region_into(
            scene,
            world_from_camera_at,
            samples,
            self.full_region(),
            seed,
            &mut out,
        )?;
        Ok(out)
    }

    /// The crop at `region` of [`Renderer::render_rgb_exposure`]'s image, pixel for pixel,
    /// into `out` (resized to the region if needed); `world_from_camera_at` is called for
    /// the region's rows (image row indices) only, on the calling thread.
    ///
    /// # Errors
    /// As [`Renderer::render_rgb_exposure`], and when the region is empty or leaves the
    /// image.
    pub fn render_rgb_exposure_region_into(
        &self,
        scene: &Scene,
        world_from_camera_at: &dyn Fn(usize, usize) -> Isometry3<f64>,
        samples: usize,
        region: Region,
        seed: u64,
        out: &mut RgbImage,
    ) -> Result<()> {
        self.check_region(region)?;
        if samples == 0 {
            return Err(Error::invalid(
                "samples",
                "an exposure needs at least 1 sample (1 = an instantaneous exposure)",
            ));
        }
        let fill = |buf: &mut Vec<Isometry3<f64>>| {
            buf.clear();
            for v in region.y..region.y + region.height {
                buf.extend((0..samples).map(|k| world_from_camera_at(v, k)));
            }
        };
        let render = |poses: &[Isometry3<f64>], out: &mut RgbImage| {
            self.render_region::<true, [u8; 3]>(
                scene,
                Poses::PerRowSamples { poses, samples },
                region,
                seed,
                out,
                write_rgb,
            )
        };
        // The thread's reused pose buffer (as the rolling-shutter renders).
        POSES.with(|cell| match cell.try_borrow_mut() {
            Ok(mut buf) => {
                fill(&mut buf);
                render(&buf, out)
            }
            Err(_) => {
                let mut buf = Vec::new();
                fill(&mut buf);
                render(&buf, out)
            }
        })
    }
}

fn write_gray(values: &[f32], out: &mut [f32]) {
    out.copy_from_slice(&values[..out.len()]);
}

fn write_rgb(values: &[f32], out: &mut [[u8; 3]]) {
    for (o, c) in out.iter_mut().zip(values.chunks_exact(3)) {
        *o = [0, 1, 2].map(|k| (c[k] * 255.0).round() as u8);
    }
}

#[cfg(test)]
mod reference {
    //! The original renderer (f64, every plane per ray, one noise stream per image),
    //! kept as the truth the fast path is compared with.

    use super::*;

    /// Linear RGB per pixel with a pose per row, before noise.
    pub fn render_linear(
        renderer: &Renderer,
        scene: &Scene,
        world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
    ) -> Vec<[f32; 3]> {
        let camera = renderer.camera();
        let n = renderer.params().supersample;
        let (w, h) = (camera.width(), camera.height());
        let inv = 1.0 / (n * n) as f32;
        let bg = scene.background();
        let mut out = Vec::with_capacity(w * h);
        for v in 0..h {
            let pose = world_from_camera_at_row(v);
            let origin = pose.translation.vector;
            for u in 0..w {
                let mut acc = [0.0f32; 3];
                for j in 0..n {
                    for i in 0..n {
                        let du = (i as f64 + 0.5) / n as f64 - 0.5;
                        let dv = (j as f64 + 0.5) / n as f64 - 0.5;
                        let px = Vector2::new(u as f64 + du, v as f64 + dv);
                        let ray = camera.unproject(&px).ok().map(|r| r.normalize());
                        let c = match ray {
                            Some(r) => scene.radiance(&origin, &(pose.rotation * r)),
                            None => bg,
                        };
                        for k in 0..3 {
                            acc[k] += c[k];
                        }
                    }
                }
                out.push(acc.map(|a| a * inv));
            }
        }
        out
    }

    /// The noise-free grey image of the original renderer.
    pub fn render_gray(
        renderer: &Renderer,
        scene: &Scene,
        world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
    ) -> GrayImage {
        let c = renderer.camera();
        let lin = render_linear(renderer, scene, world_from_camera_at_row);
        let gray = lin
            .iter()
            .map(|c| (0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]).clamp(0.0, 1.0))
            .collect();
        GrayImage::from_vec(c.width(), c.height(), gray).unwrap()
    }

    /// The noise-free RGB image of the original renderer, before 8-bit quantization.
    pub fn render_rgb_linear(
        renderer: &Renderer,
        scene: &Scene,
        world_from_camera_at_row: &dyn Fn(usize) -> Isometry3<f64>,
    ) -> Vec<[f32; 3]> {
        render_linear(renderer, scene, world_from_camera_at_row)
            .into_iter()
            .map(|c| c.map(|x| x.clamp(0.0, 1.0)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    //! Fast path vs the reference renderer, regions vs crops, thread-count independence.

    use super::*;
    use crate::scene::Plane;
    use embodied_core::camera::{KannalaBrandt, Pinhole};
    use embodied_core::texture::natural_texture;
    use nalgebra::{Translation3, UnitQuaternion};
    use std::f64::consts::FRAC_PI_2;

    /// A room: textured floor and walls (grey and RGB), a patch, a box, a plane behind the
    /// camera and one the camera stands in, over a coloured background.
    fn room() -> Scene {
        let mut scene = Scene::new();
        scene.set_background([0.2, 0.4, 0.6]).unwrap();
        let gray = natural_texture(64, 64, 1).unwrap();
        let rgb = RgbImage::from_fn(48, 40, |x, y| {
            [(x * 5) as u8, (y * 6) as u8, ((x * y) % 256) as u8]
        })
        .unwrap();
        let iso = |t: [f64; 3], r: [f64; 3]| {
            Isometry3::from_parts(
                Translation3::new(t[0], t[1], t[2]),
                UnitQuaternion::from_euler_angles(r[0], r[1], r[2]),
            )
        };
        scene.add_plane(
            Plane::textured_gray(iso([3.0, 0.0, 0.0], [0.0, 0.0, 0.3]), gray.clone(), 0.1).unwrap(),
        );
        scene.add_plane(
            Plane::textured_rgb(iso([6.0, 0.0, 2.0], [0.0, FRAC_PI_2, 0.0]), rgb, 0.12).unwrap(),
        );
        scene.add_plane(
            Plane::textured_gray(
                iso([3.0, 3.0, 2.0], [FRAC_PI_2, 0.0, 0.0]),
                gray.clone(),
                0.1,
            )
            .unwrap(),
        );
        scene.add_plane(
            Plane::textured_gray(iso([3.0, -2.5, 1.5], [FRAC_PI_2, 0.2, 0.0]), gray, 0.05).unwrap(),
        );
        scene.add_plane(
            Plane::flat(
                iso([2.0, 0.3, 1.2], [0.0, 1.4, 0.2]),
                0.5,
                0.4,
                [0.9, 0.1, 0.3],
            )
            .unwrap(),
        );
        scene
            .add_box(
                "box",
                iso([2.5, -0.6, 0.5], [0.0, 0.0, 0.5]),
                Vector3::new(0.25, 0.3, 0.5),
                [0.1, 0.8, 0.2],
            )
            .unwrap();
        // Behind the camera, and containing the camera centre.
        scene.add_plane(
            Plane::flat(
                iso([-1.0, 0.0, 1.0], [0.0, FRAC_PI_2, 0.0]),
                2.0,
                2.0,
                [1.0; 3],
            )
            .unwrap(),
        );
        scene.add_plane(
            Plane::flat(iso([0.0, 0.0, 1.0], [0.0, 0.0, 0.0]), 2.0, 2.0, [1.0; 3]).unwrap(),
        );
        scene
    }

    fn pose() -> Isometry3<f64> {
        crate::camera_looking_at(
            &Vector3::new(0.0, 0.0, 1.0),
            &Vector3::new(2.0, -0.2, 0.9),
            &Vector3::z(),
        )
        .unwrap()
    }

    fn rolling(v: usize) -> Isometry3<f64> {
        pose()
            * Isometry3::from_parts(
                Translation3::new(0.004 * v as f64, 0.0, 0.0),
                UnitQuaternion::from_euler_angles(0.0, 0.003 * v as f64, 0.0),
            )
    }

    fn pinhole() -> Camera {
        Camera::new(80, 60, Pinhole::new(40.0, 40.0, 39.5, 29.5).unwrap()).unwrap()
    }

    /// About 190 degrees across the diagonal: the corners lie outside the model's image.
    fn fisheye() -> Camera {
        let kb = KannalaBrandt::new(22.0, 22.0, 39.5, 29.5, [0.02, -0.01, 0.002, 0.0]).unwrap();
        Camera::new(80, 60, kb).unwrap()
    }

    fn params(n: usize) -> RenderParams {
        RenderParams {
            supersample: n,
            ..RenderParams::default()
        }
    }

    fn max_gray_diff(a: &GrayImage, b: &GrayImage) -> f32 {
        a.as_slice()
            .iter()
            .zip(b.as_slice())
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max)
    }

    #[test]
    fn fast_gray_equals_reference() {
        let scene = room();
        for camera in [pinhole(), fisheye()] {
            for n in [1, 2] {
                let r = Renderer::new(camera, params(n)).unwrap();
                let fast = r.render_gray(&scene, &pose(), 0).unwrap();
                let slow = reference::render_gray(&r, &scene, &|_| pose());
                let d = max_gray_diff(&fast, &slow);
                assert!(d < 1e-4, "global, n = {n}: max difference {d}");
                let fast = r.render_gray_rolling(&scene, &rolling, 0).unwrap();
                let slow = reference::render_gray(&r, &scene, &rolling);
                let d = max_gray_diff(&fast, &slow);
                assert!(d < 1e-4, "rolling, n = {n}: max difference {d}");
                // The scene is not trivially uniform: several shades are seen.
                let distinct = fast
                    .as_slice()
                    .iter()
                    .map(|x| (x * 50.0) as i32)
                    .collect::<std::collections::BTreeSet<_>>();
                assert!(distinct.len() > 20, "{} shades", distinct.len());
            }
        }
    }

    fn write_rgb_f32(values: &[f32], out: &mut [[f32; 3]]) {
        for (o, c) in out.iter_mut().zip(values.chunks_exact(3)) {
            *o = [c[0], c[1], c[2]];
        }
    }

    #[test]
    fn fast_rgb_equals_reference() {
        let scene = room();
        for camera in [pinhole(), fisheye()] {
            for n in [1, 2] {
                let r = Renderer::new(camera, params(n)).unwrap();
                let poses: Vec<_> = (0..60).map(rolling).collect();
                let mut fast = Image::new(1, 1, [0.0f32; 3]).unwrap();
                r.render_region::<true, [f32; 3]>(
                    &scene,
                    Poses::PerRow(&poses),
                    r.full_region(),
                    0,
                    &mut fast,
                    write_rgb_f32,
                )
                .unwrap();
                let slow = reference::render_rgb_linear(&r, &scene, &rolling);
                let d = fast
                    .as_slice()
                    .iter()
                    .zip(&slow)
                    .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
                    .fold(0.0, f32::max);
                assert!(d < 1e-4, "n = {n}: max difference {d}");
                // The bytes are those values rounded.
                let bytes = r.render_rgb_rolling(&scene, &rolling, 0).unwrap();
                for (b, f) in bytes.as_slice().iter().zip(fast.as_slice()) {
                    assert_eq!(*b, f.map(|x| (x * 255.0).round() as u8));
                }
            }
        }
    }

    #[test]
    fn region_equals_crop_of_full_render_with_noise() {
        let scene = room();
        let noisy = RenderParams {
            supersample: 2,
            noise_sigma: 0.03,
            corrupted_row_probability: 0.15,
        };
        for camera in [pinhole(), fisheye()] {
            let r = Renderer::new(camera, noisy).unwrap();
            let full = r.render_gray_rolling(&scene, &rolling, 5).unwrap();
            let full_rgb = r.render_rgb_rolling(&scene, &rolling, 5).unwrap();
            let region = Region::new(13, 7, 41, 29);
            let crop = r.render_gray_region(&scene, &rolling, region, 5).unwrap();
            let crop_rgb = r.render_rgb_region(&scene, &rolling, region, 5).unwrap();
            assert_eq!(crop.dimensions(), (41, 29));
            for y in 0..29 {
                for x in 0..41 {
                    assert_eq!(crop[(x, y)], full[(x + 13, y + 7)], "grey ({x}, {y})");
                    assert_eq!(
                        crop_rgb[(x, y)],
                        full_rgb[(x + 13, y + 7)],
                        "rgb ({x}, {y})"
                    );
                }
            }
            // The noise is there: the noisy render differs from the clean one.
            let clean = Renderer::new(camera, params(2))
                .unwrap()
                .render_gray_rolling(&scene, &rolling, 5)
                .unwrap();
            assert!(max_gray_diff(&full, &clean) > 0.05);
        }
        let r = Renderer::new(pinhole(), noisy).unwrap();
        for bad in [
            Region::new(0, 0, 0, 5),
            Region::new(70, 0, 11, 5),
            Region::new(0, 59, 1, 2),
        ] {
            assert!(
                r.render_gray_region(&scene, &rolling, bad, 0).is_err(),
                "{bad:?}"
            );
        }
    }

    /// Sample `k` of 4 of row `v`: the rolling pose turned further by `k` steps.
    fn exposure_pose(v: usize, k: usize) -> Isometry3<f64> {
        rolling(v)
            * Isometry3::from_parts(
                Translation3::new(0.0, 0.002 * k as f64, 0.0),
                UnitQuaternion::from_euler_angles(0.004 * k as f64, 0.01 * k as f64, 0.0),
            )
    }

    #[test]
    fn exposure_is_the_mean_of_the_reference_renders_of_its_samples() {
        let scene = room();
        for camera in [pinhole(), fisheye()] {
            for n in [1, 2] {
                let r = Renderer::new(camera, params(n)).unwrap();
                // One sample: the rolling-shutter render, bit for bit.
                let one = r
                    .render_rgb_exposure(&scene, &|v, _| rolling(v), 1, 0)
                    .unwrap();
                assert_eq!(one, r.render_rgb_rolling(&scene, &rolling, 0).unwrap());
                // Four samples: the mean of the reference renderer's four images, rounded.
                let blurred = r.render_rgb_exposure(&scene, &exposure_pose, 4, 0).unwrap();
                let refs: Vec<Vec<[f32; 3]>> = (0..4)
                    .map(|k| reference::render_rgb_linear(&r, &scene, &|v| exposure_pose(v, k)))
                    .collect();
                let mut worst = 0.0f32;
                let mut moved = 0usize;
                for (i, b) in blurred.as_slice().iter().enumerate() {
                    for c in 0..3 {
                        let mean = refs.iter().map(|im| im[i][c]).sum::<f32>() / 4.0;
                        worst = worst.max((f32::from(b[c]) / 255.0 - mean).abs());
                        if (refs[0][i][c] - refs[3][i][c]).abs() > 0.05 {
                            moved += 1;
                        }
                    }
                }
                assert!(worst <= 0.5 / 255.0 + 1e-4, "n = {n}: {worst}");
                // The samples differ (the test sees real blur, not four equal images).
                assert!(moved > 100, "only {moved} values change over the exposure");
            }
        }
        let r = Renderer::new(pinhole(), params(1)).unwrap();
        assert!(r.render_rgb_exposure(&scene, &exposure_pose, 0, 0).is_err());
        let nan = |_: usize, k: usize| {
            if k == 2 {
                Isometry3::translation(f64::NAN, 0.0, 0.0)
            } else {
                pose()
            }
        };
        assert!(r.render_rgb_exposure(&scene, &nan, 3, 0).is_err());
    }

    #[test]
    fn exposure_renders_do_not_depend_on_the_thread_count_and_crop_exactly() {
        let scene = room();
        let noisy = RenderParams {
            supersample: 1,
            noise_sigma: 0.02,
            corrupted_row_probability: 0.1,
        };
        let r = Renderer::new(fisheye(), noisy).unwrap();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let three = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let a = one.install(|| r.render_rgb_exposure(&scene, &exposure_pose, 4, 9).unwrap());
        let b = three.install(|| r.render_rgb_exposure(&scene, &exposure_pose, 4, 9).unwrap());
        assert_eq!(a, b);
        let region = Region::new(13, 7, 40, 30);
        let mut crop = RgbImage::new(1, 1, [0; 3]).unwrap();
        r.render_rgb_exposure_region_into(&scene, &exposure_pose, 4, region, 9, &mut crop)
            .unwrap();
        for y in 0..region.height {
            for x in 0..region.width {
                assert_eq!(crop.get(x, y), a.get(x + region.x, y + region.y));
            }
        }
    }

    #[test]
    fn images_do_not_depend_on_the_thread_count() {
        let scene = room();
        let noisy = RenderParams {
            supersample: 1,
            noise_sigma: 0.02,
            corrupted_row_probability: 0.1,
        };
        let r = Renderer::new(fisheye(), noisy).unwrap();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let three = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let a = one.install(|| r.render_gray_rolling(&scene, &rolling, 9).unwrap());
        let b = three.install(|| r.render_gray_rolling(&scene, &rolling, 9).unwrap());
        let c = r.render_gray_rolling(&scene, &rolling, 9).unwrap();
        let bits = |img: &GrayImage| {
            img.as_slice()
                .iter()
                .map(|x| x.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&a), bits(&b));
        assert_eq!(bits(&a), bits(&c));
        let a = one.install(|| r.render_rgb(&scene, &pose(), 9).unwrap());
        let b = three.install(|| r.render_rgb(&scene, &pose(), 9).unwrap());
        assert_eq!(a, b);
    }

    #[test]
    fn non_finite_row_pose_is_an_error() {
        let scene = room();
        let r = Renderer::new(pinhole(), params(1)).unwrap();
        let bad = |v: usize| {
            let mut p = pose();
            if v == 17 {
                p.translation.vector.x = f64::NAN;
            }
            p
        };
        let e = r.render_gray_rolling(&scene, &bad, 0).unwrap_err();
        assert!(e.to_string().contains("row 17"), "{e}");
    }
}
