//! Rotations: the Lie group SO(3) and its algebra so(3).
//!
//! f64 on nalgebra for estimation and orientation chains, with the [`f32` module](self::f32)'s glam
//! mirrors for per-pixel hot loops (DESIGN.md, "Numbers").
//!
//! Conventions:
//! - A rotation vector `phi` (radians) is the axis times the angle; [`exp`] maps it to a
//!   rotation, [`log`] maps a rotation back to the `phi` with `|phi| <= pi`.
//! - `hat(a) * b = a x b` (cross product), and [`vee`] inverts [`hat`].
//! - Jacobians (Barfoot, "State Estimation for Robotics", 7.1.5; Sola et al., "A micro
//!   Lie theory", eq. 143-146), for a small increment `d`:
//!   - left: `exp(phi + d) ~= exp(J_l(phi) d) * exp(phi)`,
//!   - right: `exp(phi + d) ~= exp(phi) * exp(J_r(phi) d)`, with `J_r(phi) = J_l(-phi)`,
//!   - inverses: `log(exp(d) * exp(phi)) ~= phi + J_l(phi)^-1 d` and
//!     `log(exp(phi) * exp(d)) ~= phi + J_r(phi)^-1 d`.
//! - Quaternions are Hamilton quaternions (nalgebra's); arrays come in two orders,
//!   `[w, x, y, z]` and `[x, y, z, w]` (the TUM trajectory order).
//! - Euler angles are intrinsic x-y-z: `R = Rx(a) * Ry(b) * Rz(c)` (chapter 4's tip pose
//!   `[X Y Z alpha beta gamma]`).

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

use crate::{Error, Result};

/// Below this angle (rad) [`exp`] and the first-order coefficients use Taylor series.
const SMALL_ANGLE_RAD: f64 = 1e-4;

/// Below this angle (rad) the cancellation-prone Jacobian coefficients use Taylor series.
const SERIES_ANGLE_RAD: f64 = 0.1;

/// The skew-symmetric matrix of `v`: `hat(v) * w = v.cross(&w)`.
pub fn hat(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The vector of a skew-symmetric matrix, the inverse of [`hat`].
///
/// Reads the skew-symmetric part `(m - m^T) / 2`, so a matrix that is skew-symmetric
/// only up to rounding gives the nearest answer.
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        0.5 * (m[(2, 1)] - m[(1, 2)]),
        0.5 * (m[(0, 2)] - m[(2, 0)]),
        0.5 * (m[(1, 0)] - m[(0, 1)]),
    )
}

/// `sin(t) / t` and `(1 - cos(t)) / t^2` for `t >= 0`, accurate at every `t`.
fn rodrigues_coefficients(t: f64) -> (f64, f64) {
    if t < SMALL_ANGLE_RAD {
        let t2 = t * t;
        (
            1.0 - t2 / 6.0 * (1.0 - t2 / 20.0),
            0.5 - t2 / 24.0 * (1.0 - t2 / 30.0),
        )
    } else {
        let s = (0.5 * t).sin();
        (t.sin() / t, 2.0 * s * s / (t * t))
    }
}

/// `(t - sin(t)) / t^3` for `t >= 0`, accurate at every `t`.
fn third_coefficient(t: f64) -> f64 {
    if t < SERIES_ANGLE_RAD {
        let t2 = t * t;
        // sum_k (-1)^k t^(2k) / (2k + 3)!
        1.0 / 6.0 - t2 / 120.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0 * (1.0 - t2 / 110.0)))
    } else {
        (t - t.sin()) / (t * t * t)
    }
}

/// `1/t^2 - (1 + cos t) / (2 t sin t)` for `0 <= t < 2 pi`, accurate near 0.
fn inverse_coefficient(t: f64) -> f64 {
    if t < SERIES_ANGLE_RAD {
        let t2 = t * t;
        1.0 / 12.0
            + t2 * (1.0 / 720.0
                + t2 * (1.0 / 30_240.0 + t2 * (1.0 / 1_209_600.0 + t2 / 47_900_160.0)))
    } else {
        1.0 / (t * t) - (1.0 + t.cos()) / (2.0 * t * t.sin())
    }
}

/// The exponential map: the rotation by `|phi|` radians about `phi / |phi|`
/// (Rodrigues' formula, with Taylor series below 1e-4 rad).
///
/// Non-finite input gives a non-finite matrix; it never panics.
pub fn exp(phi: &Vector3<f64>) -> Rotation3<f64> {
    let (a, b) = rodrigues_coefficients(phi.norm());
    let k = hat(phi);
    Rotation3::from_matrix_unchecked(Matrix3::identity() + k * a + k * k * b)
}

/// The exponential map as a unit quaternion (`w = cos(|phi|/2) >= 0` for `|phi| <= pi`).
pub fn exp_quat(phi: &Vector3<f64>) -> UnitQuaternion<f64> {
    let t = phi.norm();
    // sin(t/2) / t
    let s = if t < SMALL_ANGLE_RAD {
        0.5 - t * t / 48.0
    } else {
        (0.5 * t).sin() / t
    };
    let v = phi * s;
    UnitQuaternion::new_unchecked(Quaternion::new((0.5 * t).cos(), v.x, v.y, v.z))
}

/// The logarithm of a unit quaternion: the rotation vector `phi` with `|phi| <= pi`.
///
/// The sign of `q` is chosen so that `w >= 0`, then `|phi| = 2 atan2(|v|, w)`, which is
/// accurate near 0 and near pi alike.
pub fn log_quat(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let q = q.quaternion();
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let n = v.norm();
    // 2 atan2(n, w) / n, with its series for small n (w ~= 1 there).
    let scale = if n < 1e-8 {
        2.0 / w * (1.0 - n * n / (3.0 * w * w))
    } else {
        2.0 * n.atan2(w) / n
    };
    v * scale
}

/// The logarithm map: the rotation vector `phi` with `|phi| <= pi` and `exp(phi) = r`.
///
/// Goes through a Shepperd quaternion extraction ([`rotation_to_quat`]) and
/// [`log_quat`], so it is accurate near the identity and near half turns (where
/// the trace-based `acos` formula loses half the digits). At exactly pi both `phi` and
/// `-phi` are logarithms; one of them is returned.
pub fn log(r: &Rotation3<f64>) -> Vector3<f64> {
    log_quat(&rotation_to_quat(r))
}

/// The left Jacobian `J_l(phi)`: `exp(phi + d) ~= exp(J_l(phi) d) * exp(phi)`.
///
/// `J_l = I + (1 - cos t)/t^2 hat(phi) + (t - sin t)/t^3 hat(phi)^2`, `t = |phi|`, with
/// Taylor series near 0.
pub fn left_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t = phi.norm();
    let (_, b) = rodrigues_coefficients(t);
    let c = third_coefficient(t);
    let k = hat(phi);
    Matrix3::identity() + k * b + k * k * c
}

/// The right Jacobian `J_r(phi) = J_l(-phi)`: `exp(phi + d) ~= exp(phi) * exp(J_r(phi) d)`.
pub fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    left_jacobian(&-phi)
}

/// The inverse of the left Jacobian: `log(exp(d) * exp(phi)) ~= phi + J_l(phi)^-1 d`.
///
/// `J_l^-1 = I - hat(phi)/2 + (1/t^2 - (1 + cos t)/(2 t sin t)) hat(phi)^2`, with Taylor
/// series near 0. Singular at `|phi| = 2 pi` (non-finite entries there, no panic); use it
/// for `|phi| <= pi`, the range of [`log`].
pub fn left_jacobian_inv(phi: &Vector3<f64>) -> Matrix3<f64> {
    let d = inverse_coefficient(phi.norm());
    let k = hat(phi);
    Matrix3::identity() - k * 0.5 + k * k * d
}

/// The inverse of the right Jacobian, `J_r(phi)^-1 = J_l(-phi)^-1`:
/// `log(exp(phi) * exp(d)) ~= phi + J_r(phi)^-1 d`.
pub fn right_jacobian_inv(phi: &Vector3<f64>) -> Matrix3<f64> {
    left_jacobian_inv(&-phi)
}

/// The unit quaternion of a rotation matrix by Shepperd's method (J. Guidance and
/// Control 1(3), 1978): the largest of `|w|, |x|, |y|, |z|` is found from the diagonal
/// and the others from off-diagonal sums, so no branch divides by a small number.
///
/// The result has `w >= 0`. A matrix that is orthonormal only up to rounding gives the
/// normalized nearest answer.
pub fn rotation_to_quat(r: &Rotation3<f64>) -> UnitQuaternion<f64> {
    let m = r.matrix();
    let (m00, m11, m22) = (m[(0, 0)], m[(1, 1)], m[(2, 2)]);
    let trace = m00 + m11 + m22;
    let (w, x, y, z);
    if trace >= m00 && trace >= m11 && trace >= m22 {
        let s = 2.0 * (1.0 + trace).sqrt(); // 4 |w|
        w = 0.25 * s;
        x = (m[(2, 1)] - m[(1, 2)]) / s;
        y = (m[(0, 2)] - m[(2, 0)]) / s;
        z = (m[(1, 0)] - m[(0, 1)]) / s;
    } else if m00 >= m11 && m00 >= m22 {
        let s = 2.0 * (1.0 + m00 - m11 - m22).sqrt(); // 4 |x|
        w = (m[(2, 1)] - m[(1, 2)]) / s;
        x = 0.25 * s;
        y = (m[(0, 1)] + m[(1, 0)]) / s;
        z = (m[(0, 2)] + m[(2, 0)]) / s;
    } else if m11 >= m22 {
        let s = 2.0 * (1.0 - m00 + m11 - m22).sqrt(); // 4 |y|
        w = (m[(0, 2)] - m[(2, 0)]) / s;
        x = (m[(0, 1)] + m[(1, 0)]) / s;
        y = 0.25 * s;
        z = (m[(1, 2)] + m[(2, 1)]) / s;
    } else {
        let s = 2.0 * (1.0 - m00 - m11 + m22).sqrt(); // 4 |z|
        w = (m[(1, 0)] - m[(0, 1)]) / s;
        x = (m[(0, 2)] + m[(2, 0)]) / s;
        y = (m[(1, 2)] + m[(2, 1)]) / s;
        z = 0.25 * s;
    }
    let q = if w < 0.0 {
        Quaternion::new(-w, -x, -y, -z)
    } else {
        Quaternion::new(w, x, y, z)
    };
    UnitQuaternion::new_normalize(q)
}

/// The rotation matrix of a unit quaternion.
pub fn quat_to_rotation(q: &UnitQuaternion<f64>) -> Rotation3<f64> {
    q.to_rotation_matrix()
}

/// Checks four quaternion coefficients (in the given storage order) and normalizes them.
fn normalized_quaternion(
    w: f64,
    x: f64,
    y: f64,
    z: f64,
    order: &[f64; 4],
) -> Result<UnitQuaternion<f64>> {
    if let Some(index) = order.iter().position(|c| !c.is_finite()) {
        return Err(Error::NonFinite {
            what: "quaternion",
            index,
        });
    }
    // Scale by the largest magnitude first, so huge or subnormal inputs normalize too.
    let largest = order.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    if largest == 0.0 {
        return Err(Error::invalid(
            "q",
            "the zero quaternion is not a rotation; give a non-zero quaternion",
        ));
    }
    let q = Quaternion::new(w, x, y, z) / largest;
    Ok(UnitQuaternion::new_unchecked(q / q.norm()))
}

/// A unit quaternion from `[w, x, y, z]`, normalized.
///
/// # Errors
/// [`Error::NonFinite`] on a NaN or infinite coefficient (index in `[w, x, y, z]`),
/// [`Error::InvalidArgument`] on a zero quaternion.
pub fn quat_from_wxyz(q: [f64; 4]) -> Result<UnitQuaternion<f64>> {
    let [w, x, y, z] = q;
    normalized_quaternion(w, x, y, z, &q)
}

/// The coefficients `[w, x, y, z]` of a unit quaternion.
pub fn quat_to_wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// A unit quaternion from `[x, y, z, w]` (the TUM trajectory order `qx qy qz qw`),
/// normalized.
///
/// # Errors
/// [`Error::NonFinite`] on a NaN or infinite coefficient (index in `[x, y, z, w]`),
/// [`Error::InvalidArgument`] on a zero quaternion.
pub fn quat_from_xyzw(q: [f64; 4]) -> Result<UnitQuaternion<f64>> {
    let [x, y, z, w] = q;
    normalized_quaternion(w, x, y, z, &q)
}

/// The coefficients `[x, y, z, w]` of a unit quaternion (the TUM trajectory order).
pub fn quat_to_xyzw(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.i, q.j, q.k, q.w]
}

/// The rotation of intrinsic x-y-z Euler angles (radians): `R = Rx(a) * Ry(b) * Rz(c)`.
///
/// Rotate about x by `a`, then about the new y by `b`, then about the newest z by `c`
/// (chapter 4's `[alpha beta gamma]`).
pub fn from_euler_xyz(a: f64, b: f64, c: f64) -> Rotation3<f64> {
    let (sa, ca) = a.sin_cos();
    let (sb, cb) = b.sin_cos();
    let (sc, cc) = c.sin_cos();
    Rotation3::from_matrix_unchecked(Matrix3::new(
        cb * cc,
        -cb * sc,
        sb,
        ca * sc + sa * sb * cc,
        ca * cc - sa * sb * sc,
        -sa * cb,
        sa * sc - ca * sb * cc,
        sa * cc + ca * sb * sc,
        ca * cb,
    ))
}

/// The intrinsic x-y-z Euler angles `[a, b, c]` (radians) of `r = Rx(a) Ry(b) Rz(c)`,
/// with `a, c` in `[-pi, pi]` and `b` in `[-pi/2, pi/2]`.
///
/// At gimbal lock (`|cos b| < 16 eps ~ 3.6e-15`, `b = +-pi/2`) only `a + c` (at `b = pi/2`) or
/// `c - a` (at `b = -pi/2`) is defined; the answer then has `a = 0` and `c` carries the
/// whole rotation about the common axis (this moves the rotation by at most
/// `pi * |cos b|`, i.e. by rounding). Elsewhere `c` and `b` are computed after removing
/// `Rx(a)`, so `from_euler_xyz(to_euler_xyz(r))` reproduces `r` to rounding even close to
/// the lock, where `a` and `c` separately are ill-determined.
pub fn to_euler_xyz(r: &Rotation3<f64>) -> [f64; 3] {
    let m = r.matrix();
    // Row 1 and row 2, column 2: (-sin a cos b, cos a cos b).
    let (m12, m22) = (m[(1, 2)], m[(2, 2)]);
    let a = if m12.hypot(m22) < 16.0 * f64::EPSILON {
        0.0
    } else {
        (-m12).atan2(m22)
    };
    // Rx(a)^T r = Ry(b) Rz(c), whose row 1 is (sin c, cos c, 0) and whose column 2 is
    // (sin b, 0, cos b).
    let (sa, ca) = a.sin_cos();
    let n10 = ca * m[(1, 0)] + sa * m[(2, 0)];
    let n11 = ca * m[(1, 1)] + sa * m[(2, 1)];
    let n22 = -sa * m[(1, 2)] + ca * m[(2, 2)];
    let c = n10.atan2(n11);
    let b = m[(0, 2)].atan2(n22);
    [a, b, c]
}

/// f32 mirrors on glam for per-pixel hot loops, and conversions between the f64
/// nalgebra types and the f32 glam types.
///
/// Same conventions as the parent module; accuracy is f32's (about 1e-7 relative).
pub mod f32 {
    use glam::{Mat3, Quat, Vec3};
    use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

    use crate::Result;

    /// The skew-symmetric matrix of `v`: `hat(v) * w = v.cross(w)`.
    pub fn hat(v: Vec3) -> Mat3 {
        Mat3::from_cols(
            Vec3::new(0.0, v.z, -v.y),
            Vec3::new(-v.z, 0.0, v.x),
            Vec3::new(v.y, -v.x, 0.0),
        )
    }

    /// The vector of the skew-symmetric part of `m`, the inverse of [`hat`].
    pub fn vee(m: &Mat3) -> Vec3 {
        Vec3::new(
            0.5 * (m.y_axis.z - m.z_axis.y),
            0.5 * (m.z_axis.x - m.x_axis.z),
            0.5 * (m.x_axis.y - m.y_axis.x),
        )
    }

    /// The exponential map as a unit quaternion (series below 1e-2 rad).
    pub fn exp(phi: Vec3) -> Quat {
        let t = phi.length();
        let s = if t < 1e-2 {
            0.5 - t * t / 48.0
        } else {
            (0.5 * t).sin() / t
        };
        let v = phi * s;
        Quat::from_xyzw(v.x, v.y, v.z, (0.5 * t).cos())
    }

    /// The exponential map as a rotation matrix.
    pub fn exp_mat(phi: Vec3) -> Mat3 {
        Mat3::from_quat(exp(phi))
    }

    /// The logarithm of a unit quaternion, `|phi| <= pi` (sign chosen so `w >= 0`).
    pub fn log(q: Quat) -> Vec3 {
        let (w, v) = if q.w < 0.0 {
            (-q.w, -q.xyz())
        } else {
            (q.w, q.xyz())
        };
        let n = v.length();
        let scale = if n < 1e-4 {
            2.0 / w * (1.0 - n * n / (3.0 * w * w))
        } else {
            2.0 * n.atan2(w) / n
        };
        v * scale
    }

    /// The logarithm of a rotation matrix, `|phi| <= pi`.
    pub fn log_mat(m: &Mat3) -> Vec3 {
        log(Quat::from_mat3(m).normalize())
    }

    /// An f64 vector as f32.
    pub fn vec3_to_glam(v: &Vector3<f64>) -> Vec3 {
        Vec3::new(v.x as f32, v.y as f32, v.z as f32)
    }

    /// An f32 vector as f64.
    pub fn vec3_from_glam(v: Vec3) -> Vector3<f64> {
        Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
    }

    /// An f64 unit quaternion as f32 (renormalized in f32).
    pub fn quat_to_glam(q: &UnitQuaternion<f64>) -> Quat {
        Quat::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize()
    }

    /// An f32 quaternion as an f64 unit quaternion, normalized in f64.
    ///
    /// # Errors
    /// As [`super::quat_from_xyzw`]: on a non-finite or zero quaternion.
    pub fn quat_from_glam(q: Quat) -> Result<UnitQuaternion<f64>> {
        super::quat_from_xyzw([
            f64::from(q.x),
            f64::from(q.y),
            f64::from(q.z),
            f64::from(q.w),
        ])
    }

    /// An f64 rotation matrix as f32.
    pub fn rotation_to_glam(r: &Rotation3<f64>) -> Mat3 {
        let m = r.matrix();
        let col = |j: usize| Vec3::new(m[(0, j)] as f32, m[(1, j)] as f32, m[(2, j)] as f32);
        Mat3::from_cols(col(0), col(1), col(2))
    }

    /// An f32 rotation matrix as an f64 rotation, re-orthonormalized through a quaternion
    /// (so the f32 rounding does not leave a non-orthonormal f64 matrix).
    ///
    /// # Errors
    /// [`crate::Error::NonFinite`] when `m` has a NaN or infinite entry (index in
    /// column-major order).
    pub fn rotation_from_glam(m: &Mat3) -> Result<Rotation3<f64>> {
        let cols = m.to_cols_array();
        if let Some(index) = cols.iter().position(|c| !c.is_finite()) {
            return Err(crate::Error::NonFinite {
                what: "rotation matrix",
                index,
            });
        }
        let m64 = Matrix3::from_column_slice(&cols.map(f64::from));
        let q = super::rotation_to_quat(&Rotation3::from_matrix_unchecked(m64));
        Ok(q.to_rotation_matrix())
    }
}
