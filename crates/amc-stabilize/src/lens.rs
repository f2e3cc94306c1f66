//! The projection of a distorted source camera in `f32`, evaluated per sample by the
//! single-pass warps ([`crate::averaging::direct_into_distorted`],
//! [`crate::averaging::RecursiveAverage::push_distorted`]).
//!
//! A warp map ([`crate::warp::PixelMap`]) takes an output pixel to a pixel `q` of the
//! source's *pinhole virtual camera* (the pinhole with the lens's `fx, fy, cx, cy`), in
//! homogeneous form `(qx, qy, 1) hz`. The virtual camera's ray of `q` is
//! `((qx - cx) / fx, (qy - cy) / fy, 1) hz`, and the lens projects the ray to the distorted
//! source pixel in closed form:
//!
//! - Kannala–Brandt (`embodied_core::camera::KannalaBrandt`): `r = |(x, y)|`,
//!   `theta = atan2(r, z)`, `theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8)`, pixel
//!   `(fx theta_d / r x + cx, fy theta_d / r y + cy)`, valid for `theta < theta_max`;
//! - radial-tangential (`embodied_core::camera::RadTan`, OpenCV's order
//!   `[k1, k2, p1, p2, k3]`): `(x, y) / z`, then the polynomial distortion, valid in front
//!   of the camera inside the validity radius `r_max`.
//!
//! The arctangent is a minimax polynomial, [`atan_over`]: 1.6e-7 rad worst case in `f32`
//! (1e-4 px at a 560 px focal length). The formulas are branch-free (selects), so the
//! kernel's loop over a chunk of samples compiles to 8-lane AVX2 code. This replaced an
//! interpolated undistortion table (two gathers of four table entries per sample, ~1e-3 px
//! interpolation error).

use embodied_core::camera::{Camera, CameraModel, Pinhole};

use crate::{Error, Result};

/// `atan(a) / a` for `a` in `[0, 1]`, as a polynomial in `t = a^2` (degree 7, fitted for
/// the least maximum error of `a * atan_over(a^2)` against `atan(a)` on `[0, 1]` by
/// iteratively reweighted least squares: 3.7e-8 in exact arithmetic, 1.6e-7 evaluated in
/// `f32`; tested in this module).
#[inline(always)]
pub(crate) fn atan_over(t: f32) -> f32 {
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
    // seven, fused (the kernel's loop is latency-bound on these chains). `mul_add` is one
    // instruction under the kernel's AVX2/FMA dispatch and on aarch64; on an x86-64 CPU
    // without FMA it is the (exact, slow) libm `fmaf`.
    let t2 = t * t;
    let t4 = t2 * t2;
    let q0 = t2.mul_add(C[3].mul_add(t, C[2]), C[1].mul_add(t, C[0]));
    let q1 = t2.mul_add(C[7].mul_add(t, C[6]), C[5].mul_add(t, C[4]));
    t4.mul_add(q1, q0)
}

/// A Kannala–Brandt lens in `f32`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Fisheye {
    f: [f32; 2],
    c: [f32; 2],
    k: [f32; 4],
    theta_max: f32,
}

impl Fisheye {
    /// The source pixel of the ray `(x, y, z)` and whether the ray is inside the model's
    /// monotonic range (`theta < theta_max`); non-finite or meaningless where not.
    #[inline(always)]
    pub(crate) fn project(&self, x: f32, y: f32, z: f32) -> (f32, f32, bool) {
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
pub(crate) struct RadialTangential {
    f: [f32; 2],
    c: [f32; 2],
    /// `[k1, k2, k3]`.
    k: [f32; 3],
    /// `[p1, p2]`.
    p: [f32; 2],
    r_max2: f32,
}

impl RadialTangential {
    /// As [`Fisheye::project`]; valid in front of the camera (`z > 0`) with `r < r_max`.
    #[inline(always)]
    pub(crate) fn project(&self, x: f32, y: f32, z: f32) -> (f32, f32, bool) {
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

/// The lens models the kernel evaluates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum LensModel {
    Fisheye(Fisheye),
    RadialTangential(RadialTangential),
}

/// A distorted source camera for the single-pass warps: the image size, the pinhole
/// virtual camera that warp maps point into (the lens's own `fx, fy, cx, cy`), and the
/// lens's projection in `f32` (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SourceLens {
    size: (usize, usize),
    virtual_camera: Pinhole,
    pub(crate) model: LensModel,
}

impl SourceLens {
    /// The lens of a distorted `camera`.
    ///
    /// # Errors
    /// [`Error::Camera`] for a pinhole camera (it has no lens to model: warp its frames
    /// with [`crate::averaging::direct_into`]) or when a parameter does not fit in `f32`.
    pub fn new(camera: &Camera) -> Result<Self> {
        let narrow = |name: &str, x: f64| -> Result<f32> {
            let v = x as f32;
            if v.is_finite() || x.is_infinite() {
                Ok(v)
            } else {
                Err(Error::Camera(format!(
                    "the lens parameter {name} = {x} does not fit in f32"
                )))
            }
        };
        let model = match camera.model() {
            CameraModel::Pinhole(_) => {
                return Err(Error::Camera(
                    "a pinhole camera has no lens distortion to sample through; use the pinhole warps"
                        .into(),
                ));
            }
            CameraModel::KannalaBrandt(kb) => {
                let [k1, k2, k3, k4] = kb.k();
                LensModel::Fisheye(Fisheye {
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
                LensModel::RadialTangential(RadialTangential {
                    f: [narrow("fx", rt.fx())?, narrow("fy", rt.fy())?],
                    c: [narrow("cx", rt.cx())?, narrow("cy", rt.cy())?],
                    k: [narrow("k1", k1)?, narrow("k2", k2)?, narrow("k3", k3)?],
                    p: [narrow("p1", p1)?, narrow("p2", p2)?],
                    r_max2: narrow("r_max^2", r_max * r_max)?,
                })
            }
        };
        let k = camera.model().k_matrix();
        Ok(Self {
            size: (camera.width(), camera.height()),
            virtual_camera: Pinhole::new(k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)])?,
            model,
        })
    }

    /// The source frames' size (width, height).
    pub fn source_dimensions(&self) -> (usize, usize) {
        self.size
    }

    /// The pinhole virtual camera whose pixels the warp maps point to.
    pub fn virtual_camera(&self) -> &Pinhole {
        &self.virtual_camera
    }

    /// The source pixel of the virtual camera's ray `(x, y, z)` (normalized coordinates
    /// times any positive or negative depth scale for the fisheye; `z > 0` for the
    /// radial-tangential model), or `None` where the lens does not see it. Not checked
    /// against the image borders.
    pub fn project(&self, x: f32, y: f32, z: f32) -> Option<(f32, f32)> {
        let (u, v, ok) = match &self.model {
            LensModel::Fisheye(f) => f.project(x, y, z),
            LensModel::RadialTangential(r) => r.project(x, y, z),
        };
        (ok && u.is_finite() && v.is_finite()).then_some((u, v))
    }

    /// The matrix taking output pixels to virtual-camera rays, from `m` (row-major, output
    /// pixels to virtual pixels): rows `(m0 - cx m2) / fx`, `(m1 - cy m2) / fy`, `m2`.
    #[inline(always)]
    pub(crate) fn ray_matrix(&self, m: &[f32; 9]) -> [f32; 9] {
        let (f, c) = match &self.model {
            LensModel::Fisheye(l) => (l.f, l.c),
            LensModel::RadialTangential(l) => (l.f, l.c),
        };
        let (ifx, ify) = (1.0 / f[0], 1.0 / f[1]);
        [
            (m[0] - c[0] * m[6]) * ifx,
            (m[1] - c[0] * m[7]) * ifx,
            (m[2] - c[0] * m[8]) * ifx,
            (m[3] - c[1] * m[6]) * ify,
            (m[4] - c[1] * m[7]) * ify,
            (m[5] - c[1] * m[8]) * ify,
            m[6],
            m[7],
            m[8],
        ]
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use embodied_core::camera::{KannalaBrandt, RadTan};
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
            let lens = SourceLens::new(&Camera::new(1280, 720, *model).unwrap()).unwrap();
            for ix in -40..=40 {
                for iy in -40..=40 {
                    for z in [-0.3, 0.0, 1e-3, 0.2, 1.0, 3.0] {
                        let p = Vector3::new(f64::from(ix) * 0.05, f64::from(iy) * 0.05, z);
                        let want = model.project(&p).ok();
                        let got = lens.project(p.x as f32, p.y as f32, p.z as f32);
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
    fn a_pinhole_camera_has_no_lens() {
        let cam = Camera::pinhole_with_hfov(64, 48, 1.0).unwrap();
        assert!(matches!(SourceLens::new(&cam), Err(Error::Camera(_))));
    }
}
