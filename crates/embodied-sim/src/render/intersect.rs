//! Ray–plane intersection in the camera frame: each plane is moved into the camera frame
//! once per pose (`prepare`), so a ray test is three `f32` dot products and a division,
//! four rays per SSE step (`intersect_run`), keeping the nearest hit per ray.

use glam::Vec4;
use nalgebra::{Isometry3, Vector3};

use crate::scene::{Material, Scene};

/// The plane index (as f32) of a ray that hit nothing.
pub(crate) const NO_HIT: f32 = -1.0;

/// A plane in the camera frame of one pose: for a unit camera ray `d`,
/// `s = neg_oz / (n . d)` is the ray parameter (m), `(ou + s ex . d, ov + s ey . d)` the
/// hit in texel coordinates (textures) or plane metres (flat), inside iff within
/// `[lo_u, hi_u] x [lo_v, hi_v]`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Prepared {
    pub(crate) n: [f32; 3],
    pub(crate) ex: [f32; 3],
    pub(crate) ey: [f32; 3],
    pub(crate) neg_oz: f32,
    pub(crate) ou: f32,
    pub(crate) ov: f32,
    pub(crate) lo_u: f32,
    pub(crate) hi_u: f32,
    pub(crate) lo_v: f32,
    pub(crate) hi_v: f32,
    /// Inward unit normals of the four planes through the camera centre and the
    /// rectangle's edges: a ray hits the rectangle iff it lies in all four half-spaces.
    pub(crate) facets: [[f32; 3]; 4],
    /// Whether `facets` may be used to cull (false when the camera centre is (nearly) in
    /// the plane).
    pub(crate) cull: bool,
}

pub(crate) fn to_f32(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// The planes of `scene` in the camera frame of `world_from_camera`, into `out`.
pub(crate) fn prepare(scene: &Scene, world_from_camera: &Isometry3<f64>, out: &mut Vec<Prepared>) {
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
pub(crate) const LANES: usize = 4;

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
pub(crate) fn intersect_run(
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
