//! Kannala–Brandt and radial-tangential projection in `f32`, branch-free, for per-pixel
//! loops that compile to SIMD (e.g. `amc-stabilize`'s single-pass fisheye warps: 8 lanes
//! under AVX2). The `f64` models ([`super::KannalaBrandt`], [`super::RadTan`]) stay the
//! reference; these agree with them to the `f32` rounding of the pixel (tested below).
//!
//! - Kannala–Brandt: `r = |(x, y)|`, `theta = atan2(r, z)`, `theta_d = theta (1 + k1
//!   theta^2 + ... + k4 theta^8)`, pixel `(fx theta_d / r x + cx, fy theta_d / r y + cy)`,
//!   valid for `theta < theta_max`. `atan2` is [`atan_over`] (a minimax polynomial) on the
//!   ratio `min(r, |z|) / max(r, |z|)`; `theta / r` is `p / z` near the axis, so there is
//!   no singularity there.
//! - radial-tangential (OpenCV's order `[k1, k2, p1, p2, k3]`): `(x, y) / z`, then the
//!   polynomial distortion, valid in front of the camera inside the validity radius.
//!
//! Polynomials use Estrin's scheme with fused multiply-adds: a loop over these is
//! latency-bound on Horner chains. `mul_add` is one instruction where the loop is compiled
//! for FMA (x86-64 with FMA enabled, aarch64) and the exact, slow libm `fmaf` otherwise.

use super::CameraModel;
use crate::{Error, Result};

/// `atan(a) / a` for `a` in `[0, 1]`, as a polynomial in `t = a^2` (degree 7, fitted for
/// the least maximum error of `a * atan_over(a^2)` against `atan(a)` on `[0, 1]` by
/// iteratively reweighted least squares: 3.7e-8 in exact arithmetic, 1.6e-7 evaluated in
/// `f32`; tested in this module).
#[inline(always)]
pub fn atan_over(t: f32) -> f32 {
    const C: [f32; 8] = [
        0.999_999_34,
        -0.333_298_6,
        0.199_465_66,
        -0.139_086_29,
        0.096_421_96,
        -0.055_912_305,
        0.021_862_943,
        -0.004_054_562_7,
    ];
    // Estrin's scheme: a dependency chain of three multiply-adds instead of Horner's
    // seven, fused (module docs).
    let t2 = t * t;
    let t4 = t2 * t2;
    let q0 = t2.mul_add(C[3].mul_add(t, C[2]), C[1].mul_add(t, C[0]));
    let q1 = t2.mul_add(C[7].mul_add(t, C[6]), C[5].mul_add(t, C[4]));
    t4.mul_add(q1, q0)
}

/// A Kannala–Brandt lens in `f32`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KannalaBrandt32 {
    f: [f32; 2],
    c: [f32; 2],
    k: [f32; 4],
    theta_max: f32,
}

impl KannalaBrandt32 {
    /// The source pixel of the ray `(x, y, z)` and whether the ray is inside the model's
    /// monotonic range (`theta < theta_max`); non-finite or meaningless where not.
    #[inline(always)]
    pub fn project(&self, x: f32, y: f32, z: f32) -> (f32, f32, bool) {
        use std::f32::consts::{FRAC_PI_2, PI};
        let r = (x * x + y * y).sqrt();
        let az = z.abs();
        // atan2(r, z) from atan of the ratio min / max in [0, 1].
        let steep = r > az;
        let (lo, hi) = if steep { (az, r) } else { (r, az) };
        let inv = 1.0 / hi;
        let a = lo * inv;
        let p = atan_over(a * a);
        let at = a * p;
        let from_axis = if steep { FRAC_PI_2 - at } else { at };
        let behind = z < 0.0;
        let theta = if behind { PI - from_axis } else { from_axis };
        // theta / r without a singularity on the axis: atan(r / z) / r = p / z in front
        // and within 45 degrees of the axis; theta / r elsewhere (r >= |z| > 0 there, or
        // behind the camera near its axis, where theta ~ pi is outside any real lens).
        let theta_over_r = if !steep && !behind {
            p * inv
        } else {
            theta / r
        };
        let t2 = theta * theta;
        let [k1, k2, k3, k4] = self.k;
        // theta_d / theta = 1 + k1 t2 + k2 t2^2 + k3 t2^3 + k4 t2^4 (Estrin's scheme).
        let t4 = t2 * t2;
        let ratio = t4.mul_add(t4.mul_add(k4, k3.mul_add(t2, k2)), k1.mul_add(t2, 1.0));
        let s = ratio * theta_over_r;
        let u = self.f[0] * s * x + self.c[0];
        let v = self.f[1] * s * y + self.c[1];
        (u, v, theta < self.theta_max)
    }
}

/// A radial-tangential lens in `f32`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RadTan32 {
    f: [f32; 2],
    c: [f32; 2],
    /// `[k1, k2, k3]`.
    k: [f32; 3],
    /// `[p1, p2]`.
    p: [f32; 2],
    r_max2: f32,
}

impl RadTan32 {
    /// As [`KannalaBrandt32::project`]; valid in front of the camera (`z > 0`) with `r < r_max`.
    #[inline(always)]
    pub fn project(&self, x: f32, y: f32, z: f32) -> (f32, f32, bool) {
        let iz = 1.0 / z;
        let (x, y) = (x * iz, y * iz);
        let (xx, yy, xy) = (x * x, y * y, x * y);
        let r2 = xx + yy;
        let [k1, k2, k3] = self.k;
        let [p1, p2] = self.p;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let xd = x * radial + 2.0 * p1 * xy + p2 * (r2 + 2.0 * xx);
        let yd = y * radial + p1 * (r2 + 2.0 * yy) + 2.0 * p2 * xy;
        let u = self.f[0] * xd + self.c[0];
        let v = self.f[1] * yd + self.c[1];
        (u, v, z > 0.0 && r2 < self.r_max2)
    }
}

/// A lens model's `f32` projection, for code generic over the model (one monomorphized
/// loop per model, no per-pixel dispatch).
pub trait Project32: Copy + Sync {
    /// The pixel of the camera-frame ray `(x, y, z)` and whether the model sees the ray
    /// (the pixel is meaningless, possibly non-finite, where not).
    fn project(&self, x: f32, y: f32, z: f32) -> (f32, f32, bool);
}

impl Project32 for KannalaBrandt32 {
    #[inline(always)]
    fn project(&self, x: f32, y: f32, z: f32) -> (f32, f32, bool) {
        KannalaBrandt32::project(self, x, y, z)
    }
}

impl Project32 for RadTan32 {
    #[inline(always)]
    fn project(&self, x: f32, y: f32, z: f32) -> (f32, f32, bool) {
        RadTan32::project(self, x, y, z)
    }
}

/// A distorted lens in `f32` ([`Lens32::new`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Lens32 {
    /// A Kannala–Brandt fisheye.
    KannalaBrandt(KannalaBrandt32),
    /// A radial-tangential lens.
    RadTan(RadTan32),
}

impl Lens32 {
    /// The `f32` lens of a distorted camera model.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] for a pinhole (it has no distortion to evaluate) or when a
    /// parameter does not fit in `f32`.
    pub fn new(model: &CameraModel) -> Result<Self> {
        let narrow = |name: &'static str, x: f64| -> Result<f32> {
            let v = x as f32;
            if v.is_finite() || x.is_infinite() {
                Ok(v)
            } else {
                Err(Error::invalid(name, format!("{x} does not fit in f32")))
            }
        };
        Ok(match model {
            CameraModel::Pinhole(_) => {
                return Err(Error::invalid(
                    "model",
                    "a pinhole camera has no lens distortion to evaluate",
                ));
            }
            CameraModel::KannalaBrandt(kb) => {
                let [k1, k2, k3, k4] = kb.k();
                Lens32::KannalaBrandt(KannalaBrandt32 {
                    f: [narrow("fx", kb.fx())?, narrow("fy", kb.fy())?],
                    c: [narrow("cx", kb.cx())?, narrow("cy", kb.cy())?],
                    k: [
                        narrow("k1", k1)?,
                        narrow("k2", k2)?,
                        narrow("k3", k3)?,
                        narrow("k4", k4)?,
                    ],
                    theta_max: narrow("theta_max", kb.theta_max_rad())?,
                })
            }
            CameraModel::RadTan(rt) => {
                let [k1, k2, p1, p2, k3] = rt.coefficients();
                let r_max = rt.r_max();
                Lens32::RadTan(RadTan32 {
                    f: [narrow("fx", rt.fx())?, narrow("fy", rt.fy())?],
                    c: [narrow("cx", rt.cx())?, narrow("cy", rt.cy())?],
                    k: [narrow("k1", k1)?, narrow("k2", k2)?, narrow("k3", k3)?],
                    p: [narrow("p1", p1)?, narrow("p2", p2)?],
                    r_max2: narrow("r_max^2", r_max * r_max)?,
                })
            }
        })
    }

    /// Focal lengths `[fx, fy]` and principal point `[cx, cy]` (pixels).
    pub fn intrinsics(&self) -> ([f32; 2], [f32; 2]) {
        match self {
            Lens32::KannalaBrandt(l) => (l.f, l.c),
            Lens32::RadTan(l) => (l.f, l.c),
        }
    }

    /// The pixel of the camera-frame ray `(x, y, z)`, or `None` where the model does not
    /// see it or the pixel is not finite.
    pub fn project_checked(&self, x: f32, y: f32, z: f32) -> Option<(f32, f32)> {
        let (u, v, ok) = match self {
            Lens32::KannalaBrandt(l) => l.project(x, y, z),
            Lens32::RadTan(l) => l.project(x, y, z),
        };
        (ok && u.is_finite() && v.is_finite()).then_some((u, v))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::camera::{KannalaBrandt, RadTan};
    use nalgebra::Vector3;

    #[test]
    fn arctangent_polynomial_is_within_its_stated_error() {
        let mut worst = 0.0f64;
        for i in 0..=200_000 {
            let a = i as f32 / 200_000.0;
            let got = f64::from(a * atan_over(a * a));
            worst = worst.max((got - f64::from(a).atan()).abs());
        }
        eprintln!("atan error {worst:e} rad");
        // Measured 1.64e-7 (without fused multiply-adds 1.79e-7; Horner's scheme 1.37e-7).
        assert!(worst < 2e-7, "atan error {worst:e}");
    }

    /// Rays on a grid (in front of, across and behind the camera, on the axis), against the
    /// `f64` models in `embodied_core`: the same rays accepted, the same pixels.
    #[test]
    fn lens_projections_match_the_camera_models() {
        let kb =
            KannalaBrandt::new(300.0, 310.0, 639.5, 359.5, [0.05, -0.02, 0.005, -0.001]).unwrap();
        let rt = RadTan::new(700.0, 690.0, 640.0, 350.0, [-0.3, 0.1, 1e-3, -5e-4, -0.02]).unwrap();
        let mut worst = [0.0f64; 2];
        let mut counted = [0usize; 2];
        for (i, model) in [CameraModel::from(kb), CameraModel::from(rt)]
            .iter()
            .enumerate()
        {
            let lens = Lens32::new(model).unwrap();
            for ix in -40..=40 {
                for iy in -40..=40 {
                    for z in [-0.3, 0.0, 1e-3, 0.2, 1.0, 3.0] {
                        let p = Vector3::new(f64::from(ix) * 0.05, f64::from(iy) * 0.05, z);
                        let want = model.project(&p).ok();
                        let got = lens.project_checked(p.x as f32, p.y as f32, p.z as f32);
                        // Rays at the models' borders may fall either way in f32.
                        let border = match model {
                            CameraModel::KannalaBrandt(k) => {
                                (p.x.hypot(p.y).atan2(p.z) - k.theta_max_rad()).abs() < 1e-5
                            }
                            _ => {
                                let r = p.x.hypot(p.y) / p.z;
                                p.z > 0.0 && (r - rt.r_max()).abs() < 1e-5
                            }
                        };
                        match (want, got) {
                            (Some(w), Some((u, v))) => {
                                let e = (f64::from(u) - w.x).hypot(f64::from(v) - w.y);
                                worst[i] = worst[i].max(e);
                                counted[i] += 1;
                            }
                            (None, None) => {}
                            _ => assert!(border, "{model:?} at {p:?}: {want:?} vs {got:?}"),
                        }
                    }
                }
            }
        }
        // Measured 1.7e-4 px for both: the f32 rounding of pixel coordinates up to ~1250
        // (ulp 1.2e-4).
        eprintln!("worst errors {worst:?} px over {counted:?} rays");
        assert!(counted[0] > 30_000 && counted[1] > 5_000, "{counted:?}");
        assert!(worst[0] < 5e-4 && worst[1] < 5e-4, "{worst:?} px");
    }

    #[test]
    fn a_pinhole_has_no_f32_lens() {
        let p = crate::camera::Pinhole::new(100.0, 100.0, 50.0, 40.0).unwrap();
        assert!(Lens32::new(&CameraModel::from(p)).is_err());
    }
}
