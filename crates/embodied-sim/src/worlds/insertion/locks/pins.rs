//! Spring-loaded lock pins pressing on a key face, as a potential of the key's pose.
//!
//! A pin slides in its chamber along a fixed axis; its spring pushes it toward the key
//! with `F = F0 + k c`, `c` the compression from the pin's stop (`F0` the preload). The
//! pin is massless and frictionless in its chamber, so it is a constraint that keeps its
//! tip on the key's surface: where the axis meets the key face, the pin is compressed by
//! `c = s_stop - s` (`s` the distance of that meeting point along the axis). Its energy
//! `E(c) = F0 c + k c^2 / 2` is one more term of the tick's potential (see
//! [`Potential`]): with `n` the face's outward normal and `d` the pin's push direction,
//! `dc/dq = J_c = [n', (r x n)'] / |n . d|`, so the gradient is `(F0 + k c) J_c'` and the
//! Gauss–Newton Hessian `k J_c' J_c`. The key face is a height field over the key's
//! frame: a top edge cut in V-shaped bitting, or a flat side with conical dimples.

use nalgebra::{Isometry3, Matrix6, Vector3, Vector6};

use super::super::contact::jacobian_row;
use super::super::solver::Potential;
use super::super::{Error, Result};

/// A conical pit (dimple) in a key's side face: centre `(y, z)` in the key frame (mm),
/// radius at the face (mm), wall slope below the face (degrees).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dimple {
    /// Centre along the blade (key frame `y`, mm from the tip).
    pub y_mm: f64,
    /// Centre across the blade (key frame `z`, mm).
    pub z_mm: f64,
    /// Radius where the cone meets the face (mm).
    pub radius_mm: f64,
    /// Wall slope against the face (degrees); the pit is `radius tan(slope)` deep.
    pub wall_deg: f64,
}

impl Dimple {
    /// Depth of the pit's apex below the face (mm).
    pub fn depth_mm(&self) -> f64 {
        self.radius_mm * self.wall_deg.to_radians().tan()
    }
}

/// A face of the key that pins press on, as a height field in the key frame.
#[derive(Debug, Clone, PartialEq)]
pub enum KeyFace {
    /// The blade's top edge: `z = profile(y)` (piecewise linear through `points`, `(y, z)`
    /// sorted by `y`) for `|x| <= half_width_mm`; V-cut bitting.
    TopProfile {
        /// `(y, z)` vertices of the edge (mm), `y` increasing.
        points: Vec<[f64; 2]>,
        /// Half the blade's thickness (mm).
        half_width_mm: f64,
    },
    /// A flat side at `x = side * half_thickness_mm` for `z` in `z_range_mm` and `y` in
    /// `[0, length_mm]`, its leading edge bevelled at 45 degrees over `bevel_mm`, with
    /// conical dimples.
    DimpledSide {
        /// `+1` for the `+x` side, `-1` for the `-x` side.
        side: f64,
        /// Half the blade's thickness (mm).
        half_thickness_mm: f64,
        /// The face's extent across the blade (mm).
        z_range_mm: [f64; 2],
        /// The face's length from the tip (mm).
        length_mm: f64,
        /// 45-degree bevel of the side at the tip (mm).
        bevel_mm: f64,
        /// The pits.
        dimples: Vec<Dimple>,
    },
}

/// Local frame of a height field: `w` along the outward normal, `(u, v)` in the face.
struct FaceFrame {
    e_w: Vector3<f64>,
    e_u: Vector3<f64>,
    e_v: Vector3<f64>,
}

impl KeyFace {
    fn frame(&self) -> FaceFrame {
        match self {
            KeyFace::TopProfile { .. } => FaceFrame {
                e_w: Vector3::z(),
                e_u: Vector3::y(),
                e_v: Vector3::x(),
            },
            KeyFace::DimpledSide { side, .. } => FaceFrame {
                e_w: Vector3::x() * side.signum(),
                e_u: Vector3::y(),
                e_v: Vector3::z(),
            },
        }
    }

    /// Height `w` of the face at `(u, v)` and its slopes `(dw/du, dw/dv)`; `None` off the
    /// face.
    fn height(&self, u: f64, v: f64) -> Option<(f64, f64, f64)> {
        match self {
            KeyFace::TopProfile {
                points,
                half_width_mm,
            } => {
                if v.abs() > *half_width_mm {
                    return None;
                }
                let seg = points.windows(2).find(|s| u >= s[0][0] && u <= s[1][0])?;
                let (a, b) = (seg[0], seg[1]);
                let slope = (b[1] - a[1]) / (b[0] - a[0]).max(1e-12);
                Some((a[1] + slope * (u - a[0]), slope, 0.0))
            }
            KeyFace::DimpledSide {
                half_thickness_mm,
                z_range_mm,
                length_mm,
                bevel_mm,
                dimples,
                ..
            } => {
                if !(u >= 0.0 && u <= *length_mm && v >= z_range_mm[0] && v <= z_range_mm[1]) {
                    return None;
                }
                let mut w = *half_thickness_mm;
                let (mut du, mut dv) = (0.0, 0.0);
                if u < *bevel_mm {
                    w -= bevel_mm - u;
                    du = 1.0;
                }
                for d in dimples {
                    let (ru, rv) = (u - d.y_mm, v - d.z_mm);
                    let rho = ru.hypot(rv);
                    if rho >= d.radius_mm {
                        continue;
                    }
                    let tan = d.wall_deg.to_radians().tan();
                    let pit = tan * (d.radius_mm - rho);
                    if half_thickness_mm - pit < w {
                        w = half_thickness_mm - pit;
                        (du, dv) = if rho > 1e-9 {
                            (tan * ru / rho, tan * rv / rho)
                        } else {
                            (0.0, 0.0)
                        };
                    }
                }
                Some((w, du, dv))
            }
        }
    }
}

/// One pin: its axis in the lock frame and the key face it presses on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pin {
    /// A point on the pin's axis (lock frame, mm); the pin's travel is measured from it.
    pub axis_point_mm: Vector3<f64>,
    /// Unit direction in which the spring pushes the pin (toward the key).
    pub push_dir: Vector3<f64>,
    /// Travel of the pin's tip from `axis_point_mm` when it rests on its stop (mm).
    pub stop_mm: f64,
    /// Index of the key face (in [`SpringPins::faces`]) the pin presses on.
    pub face: usize,
}

/// Spring constants of the pins.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinSpring {
    /// Stiffness (N/mm). Default 0.2.
    pub stiffness_n_per_mm: f64,
    /// Force on the pin at its stop (N). Default 0.3.
    pub preload_n: f64,
}

impl Default for PinSpring {
    fn default() -> Self {
        Self {
            stiffness_n_per_mm: 0.2,
            preload_n: 0.3,
        }
    }
}

/// Where a pin touches the key and how hard it pushes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinContact {
    /// Compression of the spring from the stop (mm, > 0).
    pub compression_mm: f64,
    /// The pin's tip on the key face (lock frame, mm).
    pub point_mm: Vector3<f64>,
    /// The face's outward unit normal there (lock frame).
    pub normal: Vector3<f64>,
    /// The force the pin exerts on the key (lock frame, N).
    pub force_n: Vector3<f64>,
}

/// A lock's set of spring-loaded pins and the key faces they press on.
#[derive(Debug, Clone, PartialEq)]
pub struct SpringPins {
    /// The key's faces (key frame).
    pub faces: Vec<KeyFace>,
    /// The pins (lock frame = world frame of the insertion world).
    pub pins: Vec<Pin>,
    /// Their spring.
    pub spring: PinSpring,
}

impl SpringPins {
    /// Pins with `spring`, checked: unit push directions, faces that exist, finite numbers.
    pub fn new(faces: Vec<KeyFace>, pins: Vec<Pin>, spring: PinSpring) -> Result<Self> {
        if !(spring.stiffness_n_per_mm.is_finite()
            && spring.stiffness_n_per_mm >= 0.0
            && spring.preload_n.is_finite()
            && spring.preload_n >= 0.0)
        {
            return Err(Error::invalid(
                "PinSpring",
                format!("stiffness and preload must be finite and >= 0, got {spring:?}"),
            ));
        }
        for (i, p) in pins.iter().enumerate() {
            let ok = p.face < faces.len()
                && (p.push_dir.norm() - 1.0).abs() < 1e-9
                && p.axis_point_mm.iter().all(|v| v.is_finite())
                && p.stop_mm.is_finite();
            if !ok {
                return Err(Error::invalid(
                    "pins",
                    format!(
                        "pin {i} needs a unit push direction, finite numbers and a face < {}",
                        faces.len()
                    ),
                ));
            }
        }
        Ok(Self {
            faces,
            pins,
            spring,
        })
    }

    /// No pins at all (locks without springs, peg-in-hole assemblies).
    pub fn none() -> Self {
        Self {
            faces: Vec::new(),
            pins: Vec::new(),
            spring: PinSpring::default(),
        }
    }

    /// The contact of pin `index` with the key at `world_from_key`, if it touches.
    pub fn contact(&self, index: usize, world_from_key: &Isometry3<f64>) -> Option<PinContact> {
        let pin = self.pins.get(index)?;
        let face = &self.faces[pin.face];
        let f = face.frame();
        let key_from_world = world_from_key.inverse();
        let a = key_from_world * nalgebra::Point3::from(pin.axis_point_mm);
        let d = key_from_world.rotation * pin.push_dir;
        let (aw, au, av) = (
            f.e_w.dot(&a.coords),
            f.e_u.dot(&a.coords),
            f.e_v.dot(&a.coords),
        );
        let (dw, du, dv) = (f.e_w.dot(&d), f.e_u.dot(&d), f.e_v.dot(&d));
        if dw > -0.5 {
            return None; // the pin does not point into this face
        }
        // Fixed point s = (H(u(s), v(s)) - a_w) / d_w: a contraction for slopes times the
        // axis tilt below one, as for every face here at the tilts of chapter 4.
        let (mut s, mut slopes) = (0.0, (0.0, 0.0));
        for _ in 0..12 {
            let (h, hu, hv) = face.height(au + s * du, av + s * dv)?;
            let next = (h - aw) / dw;
            slopes = (hu, hv);
            let settled = (next - s).abs() < 1e-9;
            s = next;
            if settled {
                break;
            }
        }
        let compression = pin.stop_mm - s;
        if compression <= 0.0 {
            return None;
        }
        let n_key = (f.e_w - f.e_u * slopes.0 - f.e_v * slopes.1).normalize();
        let normal = world_from_key.rotation * n_key;
        let point = pin.axis_point_mm + pin.push_dir * s;
        let along = normal.dot(&pin.push_dir).abs().max(1e-6);
        let magnitude = self.spring.preload_n + self.spring.stiffness_n_per_mm * compression;
        Some(PinContact {
            compression_mm: compression,
            point_mm: point,
            normal,
            force_n: -normal * (magnitude / along),
        })
    }

    /// Total force (N, lock frame) the pins exert on the key at `world_from_key`.
    pub fn total_force_n(&self, world_from_key: &Isometry3<f64>) -> Vector3<f64> {
        (0..self.pins.len())
            .filter_map(|i| self.contact(i, world_from_key))
            .map(|c| c.force_n)
            .sum()
    }
}

impl Potential for SpringPins {
    fn quadratic_at(&self, world_from_object: &Isometry3<f64>) -> (Matrix6<f64>, Vector6<f64>) {
        let mut p = Matrix6::zeros();
        let mut g = Vector6::zeros();
        let origin = world_from_object.translation.vector.into();
        for i in 0..self.pins.len() {
            let Some(c) = self.contact(i, world_from_object) else {
                continue;
            };
            let along = c.normal.dot(&self.pins[i].push_dir).abs().max(1e-6);
            let row = jacobian_row(&c.point_mm, &origin, &c.normal);
            let j = Vector6::from_iterator(row.iter().map(|v| v / along));
            let magnitude =
                self.spring.preload_n + self.spring.stiffness_n_per_mm * c.compression_mm;
            g += j * magnitude;
            p += j * j.transpose() * self.spring.stiffness_n_per_mm;
        }
        (p, g)
    }
}
