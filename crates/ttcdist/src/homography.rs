//! Phi and the frequency of contact F from affine homographies (section 2.3.2).
//!
//! Conventions (normalized image coordinates, `K = I`): the affine homography `A` maps a
//! point of the patch in the first (template) frame to the rotation-compensated current
//! frame, `x(t) = A x(0)` (2.3). `X = [X, Y, Z]` is a scene point in the
//! rotation-compensated camera frame (axes of the first frame, origin at the camera), so
//! a translating camera at `c(t)` sees the fixed point `P` at `X = P - c`.
//!
//! * (2.3) for a fronto-parallel plane `A = [[Z0/Z, 0, (X - X0)/Z], [0, Z0/Z, (Y - Y0)/Z]]`;
//!   we use the area scale `s = sqrt(det A_lin)` for `Z0/Z` (robust to small in-plane
//!   rotation and shear), so for the patch centre `x_c`:
//!   `Phi_33 = Z/Z0 = 1/s`, `[Phi_13, Phi_23] = (X - X0)/Z0 = x_c(t) Z/Z0 - x_c(0)` (2.2).
//!   On a slanted plane `sqrt(det A_lin)` is biased by `sqrt(1 + q . delta)`;
//!   [`phi_from_affine_slanted`] with the plane's depth gradient `q` from
//!   [`SlantEstimator`] removes it ([`PhiSlant::Planar`], the default), and
//!   [`frequency_of_contact_slanted`] does the same for F.
//! * (2.4) `B = dA/dt A^-1` is the affine optical-flow field `u(x) = B x`; with this sign
//!   convention `B = [[-Z'/Z, 0, X'/Z], [0, -Z'/Z, Y'/Z]]` (the dissertation writes
//!   `u = -B x` with camera rather than point velocities; only the sign differs).
//!   `dA/dt` is a central difference at the midpoint of two frames
//!   ([`flow_matrix`]), second-order accurate there.
//! * (2.5) slanted plane `1/Z = r (1 + p' x + q' y)`: the linear flow terms are
//!   `b11 = F_X p' - F_Z`, `b12 = F_X q'`, `b21 = F_Y p'`, `b22 = F_Y q' - F_Z` with
//!   `F = [b13, b23, F_Z]` at the optical axis; eliminating `p'` gives the dissertation's
//!   `F_Z = eta = b21 b13 / b23 - b11` ([`eta`]). [`frequency_of_contact`] with
//!   [`SlantModel::Planar`] solves the four equations for `(p', q', F_Z)` in least squares
//!   with a small ridge on the slant, which equals `eta` when lateral motion dominates and
//!   degrades gracefully to the fronto-parallel `F_Z = -(b11 + b22)/2` when there is none
//!   (where `eta` divides by zero).

use embodied_core::camera::Pinhole;

use crate::{Error, Result};

/// A 2x3 affine matrix `[[a11, a12, a13], [a21, a22, a23]]`.
pub type Affine2 = [[f64; 3]; 2];

/// The identity affine.
pub const IDENTITY: Affine2 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

/// How the frequency of contact is recovered from the affine flow `B` (2.5).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum SlantModel {
    /// Fronto-parallel plane: `F = [b13, b23, -(b11 + b22)/2]` (2.4).
    FrontoParallel,
    /// Slanted plane (2.5), least squares in `(p', q', F_Z)` with ridge weight `ridge`
    /// (1/s) on the slant parameters.
    Planar {
        /// Ridge weight on `p', q'` (1/s); 0.05 is a good default.
        ridge: f64,
    },
}

/// Pixel affine `A_pix` (template pixel -> compensated pixel) to normalized coordinates:
/// `A_n = K^-1 A_pix K`.
pub fn normalize_affine(camera: &Pinhole, a_pix: &Affine2) -> Affine2 {
    let (fx, fy, cx, cy) = (camera.fx(), camera.fy(), camera.cx(), camera.cy());
    // x_pix = K x_n: u = fx x + cx, v = fy y + cy.
    // A_n = K^-1 A K; write A K first.
    let a = a_pix;
    let ak = [
        [
            a[0][0] * fx,
            a[0][1] * fy,
            a[0][0] * cx + a[0][1] * cy + a[0][2],
        ],
        [
            a[1][0] * fx,
            a[1][1] * fy,
            a[1][0] * cx + a[1][1] * cy + a[1][2],
        ],
    ];
    [
        [ak[0][0] / fx, ak[0][1] / fx, (ak[0][2] - cx) / fx],
        [ak[1][0] / fy, ak[1][1] / fy, (ak[1][2] - cy) / fy],
    ]
}

/// Normalized affine to pixels: `A_pix = K A_n K^-1`.
pub fn denormalize_affine(camera: &Pinhole, a_n: &Affine2) -> Affine2 {
    let (fx, fy, cx, cy) = (camera.fx(), camera.fy(), camera.cx(), camera.cy());
    let a = a_n;
    // K A (its third row is [0 0 1]), then times K^-1.
    let ka = [
        [fx * a[0][0], fx * a[0][1], fx * a[0][2] + cx],
        [fy * a[1][0], fy * a[1][1], fy * a[1][2] + cy],
    ];
    let mut out = [[0.0; 3]; 2];
    for r in 0..2 {
        out[r][0] = ka[r][0] / fx;
        out[r][1] = ka[r][1] / fy;
        out[r][2] = ka[r][2] - ka[r][0] * cx / fx - ka[r][1] * cy / fy;
    }
    out
}

/// `A x` for a 2D point.
pub fn apply(a: &Affine2, x: [f64; 2]) -> [f64; 2] {
    [
        a[0][0] * x[0] + a[0][1] * x[1] + a[0][2],
        a[1][0] * x[0] + a[1][1] * x[1] + a[1][2],
    ]
}

/// One sample of Phi for the patch centre (2.2, 2.3), relative to the first frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PhiSample {
    /// `[Phi_13, Phi_23, Phi_33]`: `(X - X0)/Z0`, `(Y - Y0)/Z0`, `Z/Z0`.
    pub column: [f64; 3],
    /// The patch centre in the rotation-compensated current frame (normalized).
    pub centre: [f64; 2],
}

/// Phi's third column for the patch centre `centre0` (normalized, first frame) from the
/// normalized affine homography `a` (2.2, 2.3), fronto-parallel model.
///
/// # Errors
/// [`Error::InvalidArgument`] when `A`'s linear part has a non-positive determinant (a
/// mirrored or degenerate patch) or a value is not finite.
pub fn phi_from_affine(a: &Affine2, centre0: [f64; 2]) -> Result<PhiSample> {
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    if !(det.is_finite() && det > 0.0) {
        return Err(Error::invalid(
            "affine homography",
            format!("linear part must have a positive determinant, got {det:e}"),
        ));
    }
    let s = det.sqrt();
    let c = apply(a, centre0);
    let z_ratio = 1.0 / s;
    phi_sample(c, centre0, z_ratio)
}

/// The sample of Phi for the patch centre `c` (current frame) of `centre0` (first frame)
/// at depth ratio `Z/Z0 = z_ratio`: `column = (c z_ratio - centre0, z_ratio)`.
fn phi_sample(c: [f64; 2], centre0: [f64; 2], z_ratio: f64) -> Result<PhiSample> {
    let column = [
        c[0] * z_ratio - centre0[0],
        c[1] * z_ratio - centre0[1],
        z_ratio,
    ];
    if column.iter().chain(c.iter()).any(|v| !v.is_finite()) {
        return Err(Error::invalid("affine homography", "non-finite Phi"));
    }
    Ok(PhiSample { column, centre: c })
}

/// The affine approximation of the homography `h` at the normalized point `x0`: its
/// Jacobian there, `A_lin = (H_2x2 - f h_3^T) / w` with `(f, 1) w = H (x0, 1)`, and the
/// translation that maps `x0` exactly to `f`.
pub fn affine_of_homography_at(h: &nalgebra::Matrix3<f64>, x0: [f64; 2]) -> Affine2 {
    let xh = h * nalgebra::Vector3::new(x0[0], x0[1], 1.0);
    let f = [xh.x / xh.z, xh.y / xh.z];
    let mut a = [[0.0; 3]; 2];
    for i in 0..2 {
        for j in 0..2 {
            a[i][j] = (h[(i, j)] - f[i] * h[(2, j)]) / xh.z;
        }
        a[i][2] = f[i] - a[i][0] * x0[0] - a[i][1] * x0[1];
    }
    a
}

/// How Phi is read from the affine homography's linear part (2.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum PhiSlant {
    /// (2.3) literally: a fronto-parallel plane, `Z0/Z = sqrt(det A_lin)`
    /// ([`phi_from_affine`]). Biased on a slanted plane by `sqrt(1 + q . delta)`
    /// (see [`PhiSlant::Planar`]).
    FrontoParallel,
    /// Slanted plane (default): `A_lin = (Z0/Z) (I + delta q^T)` with `delta = x_c(t) -
    /// x_c(0)` the patch centre's displacement and `q` the plane's constant depth
    /// gradient in the first frame ([`SlantEstimator`], [`phi_from_affine_slanted`]).
    #[default]
    Planar,
}

/// Phi's third column for the patch centre on a slanted plane (2.2, 2.3 generalized).
///
/// A plane `p^T X = 1` (first-frame camera coordinates) seen from the rotation-compensated
/// frame translated by `c` maps points by the homography `H = I - c p^T`; its Jacobian at
/// the patch centre `x0` is exactly `A_lin = (Z0/Z) (I + delta q^T)` with `delta = x_c(t) -
/// x0` (the centre's displacement, `x_c = A x0`) and `q = Z0 p_xy` (zero for a
/// fronto-parallel plane). So `det A_lin = (Z0/Z)^2 (1 + q . delta)` and
/// `Z/Z0 = sqrt((1 + q . delta) / det A_lin)`; [`phi_from_affine`] is the case `q = 0`.
///
/// # Errors
/// As [`phi_from_affine`], and when `1 + q . delta` is not positive.
pub fn phi_from_affine_slanted(a: &Affine2, centre0: [f64; 2], q: [f64; 2]) -> Result<PhiSample> {
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    let c = apply(a, centre0);
    let k = 1.0 + q[0] * (c[0] - centre0[0]) + q[1] * (c[1] - centre0[1]);
    if !(det.is_finite() && det > 0.0 && k.is_finite() && k > 0.0) {
        return Err(Error::invalid(
            "affine homography",
            format!(
                "linear part must have a positive determinant and slant factor, got {det:e}, {k:e}"
            ),
        ));
    }
    let z_ratio = (k / det).sqrt();
    phi_sample(c, centre0, z_ratio)
}

/// Online least-squares estimate of the plane's depth gradient `q` of
/// [`phi_from_affine_slanted`] from every affine of the sequence.
///
/// With `A_lin = l (I + delta q^T)`, the two components that neither the scale `l` nor a
/// small in-plane rotation error (antisymmetric) touch give, per frame, two equations
/// linear in `q`: `(a12 + a21)/l = delta_2 q_1 + delta_1 q_2` and
/// `(a11 - a22)/l = delta_1 q_1 - delta_2 q_2`, with `l = (a11 + a22)/(2 + q . delta)`
/// (the current `q`). Their normal equations are summed over frames (a constant plane: no
/// forgetting); a frame with `delta = 0` carries no information, as it should (there the
/// slant does not bias Phi).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct SlantEstimator {
    n: [[f64; 2]; 2],
    r: [f64; 2],
    q: [f64; 2],
}

impl SlantEstimator {
    /// Smallest `|delta|^2`-weighted information (normalized units^2 summed over frames)
    /// before `q` is trusted: below it `q` stays 0 (fronto-parallel).
    pub const MIN_INFORMATION: f64 = 1e-2;

    /// The current estimate of `q` (zero until enough displacement has been seen).
    pub fn q(&self) -> [f64; 2] {
        self.q
    }

    /// Adds the affine `a` (normalized) of the patch centre `centre0` and updates `q`.
    pub fn push(&mut self, a: &Affine2, centre0: [f64; 2]) {
        let c = apply(a, centre0);
        let d = [c[0] - centre0[0], c[1] - centre0[1]];
        let l = (a[0][0] + a[1][1]) / (2.0 + self.q[0] * d[0] + self.q[1] * d[1]);
        if !(l.is_finite() && l > 0.0 && d[0].is_finite() && d[1].is_finite()) {
            return;
        }
        let rows = [
            ([d[1], d[0]], (a[0][1] + a[1][0]) / l),
            ([d[0], -d[1]], (a[0][0] - a[1][1]) / l),
        ];
        for (row, b) in rows {
            for i in 0..2 {
                self.r[i] += row[i] * b;
                for j in 0..2 {
                    self.n[i][j] += row[i] * row[j];
                }
            }
        }
        let det = self.n[0][0] * self.n[1][1] - self.n[0][1] * self.n[1][0];
        let info = 0.5 * (self.n[0][0] + self.n[1][1]);
        if info >= Self::MIN_INFORMATION && det > 1e-6 * info * info {
            self.q = [
                (self.n[1][1] * self.r[0] - self.n[0][1] * self.r[1]) / det,
                (self.n[0][0] * self.r[1] - self.n[1][0] * self.r[0]) / det,
            ];
        }
    }
}

/// The frequency of contact `F = X'/Z` (2.1) of the patch centre on a slanted plane of
/// known depth gradient `q` ([`phi_from_affine_slanted`]).
///
/// Differentiating `A_lin = l (I + delta q^T)` (`l = Z0/Z`) gives
/// `B_lin = (l'/l) I + delta' q^T / (1 + q . delta)`, so
/// `F_Z = -(b11 + b22 - q . delta' / (1 + q . delta)) / 2`; the centre's image velocity
/// `x_c' = B_lin x_c + b_t = F_xy - x_c F_Z` then gives `F_xy = B_lin x_c + b_t + x_c F_Z`.
/// With `q = 0` this is the fronto-parallel `[b13, b23, -(b11 + b22)/2]` of (2.4).
/// `centre` is the patch centre at the flow's time, `centre0` at the first frame,
/// `centre_velocity` its image velocity `delta'` (normalized units per second).
pub fn frequency_of_contact_slanted(
    b: &Affine2,
    centre: [f64; 2],
    centre0: [f64; 2],
    centre_velocity: [f64; 2],
    q: [f64; 2],
) -> [f64; 3] {
    let k = 1.0 + q[0] * (centre[0] - centre0[0]) + q[1] * (centre[1] - centre0[1]);
    let dq = q[0] * centre_velocity[0] + q[1] * centre_velocity[1];
    let fz = -0.5 * (b[0][0] + b[1][1] - dq / k);
    let fx = b[0][0] * centre[0] + b[0][1] * centre[1] + b[0][2] + centre[0] * fz;
    let fy = b[1][0] * centre[0] + b[1][1] * centre[1] + b[1][2] + centre[1] * fz;
    if k > 0.0 && [fx, fy, fz].iter().all(|v| v.is_finite()) {
        [fx, fy, fz]
    } else {
        frequency_of_contact(b, centre, SlantModel::FrontoParallel)
    }
}

fn to3(a: &Affine2) -> nalgebra::Matrix3<f64> {
    nalgebra::Matrix3::new(
        a[0][0], a[0][1], a[0][2], a[1][0], a[1][1], a[1][2], 0.0, 0.0, 1.0,
    )
}

/// `B = dA/dt A^-1` (2.4) from two affines `dt_s` apart, evaluated at their midpoint:
/// `(A1 - A0)/dt ((A0 + A1)/2)^-1`.
///
/// # Errors
/// [`Error::InvalidArgument`] when `dt_s` is not positive or the mean affine is singular.
pub fn flow_matrix(a0: &Affine2, a1: &Affine2, dt_s: f64) -> Result<Affine2> {
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(Error::invalid(
            "dt_s",
            format!("must be positive, got {dt_s}"),
        ));
    }
    let (m0, m1) = (to3(a0), to3(a1));
    let mean = (m0 + m1) * 0.5;
    let inv = mean
        .try_inverse()
        .ok_or_else(|| Error::invalid("affine homography", "mean of two affines is singular"))?;
    let b = (m1 - m0) / dt_s * inv;
    Ok([
        [b[(0, 0)], b[(0, 1)], b[(0, 2)]],
        [b[(1, 0)], b[(1, 1)], b[(1, 2)]],
    ])
}

/// The dissertation's slanted-plane depth rate `eta = b21 b13 / b23 - b11` (2.5), in the
/// sign convention of this module (`eta = F_Z = Z'/Z` of the point on the optical axis).
/// `None` when `b23 = 0` (no vertical motion: use [`frequency_of_contact`]).
pub fn eta(b: &Affine2) -> Option<f64> {
    let b23 = b[1][2];
    if b23.abs() < 1e-300 {
        return None;
    }
    Some(b[1][0] * b[0][2] / b23 - b[0][0])
}

/// The frequency of contact `F = X'/Z` (2.1) of the patch centre `centre` (normalized,
/// current frame) from the affine flow `B` (2.4, 2.5).
pub fn frequency_of_contact(b: &Affine2, centre: [f64; 2], model: SlantModel) -> [f64; 3] {
    let (b11, b12, b13) = (b[0][0], b[0][1], b[0][2]);
    let (b21, b22, b23) = (b[1][0], b[1][1], b[1][2]);
    match model {
        SlantModel::FrontoParallel => [b13, b23, -0.5 * (b11 + b22)],
        SlantModel::Planar { ridge } => {
            // Unknowns (p', q', F_Z); rows:
            //   [b13, 0, -1] = b11, [0, b23, -1] = b22, [b23, 0, 0] = b21, [0, b13, 0] = b12,
            //   [ridge, 0, 0] = 0, [0, ridge, 0] = 0.
            let r2 = ridge * ridge;
            let n = nalgebra::Matrix3::new(
                b13 * b13 + b23 * b23 + r2,
                0.0,
                -b13,
                0.0,
                b23 * b23 + b13 * b13 + r2,
                -b23,
                -b13,
                -b23,
                2.0,
            );
            let rhs =
                nalgebra::Vector3::new(b13 * b11 + b23 * b21, b23 * b22 + b13 * b12, -b11 - b22);
            match n.cholesky() {
                Some(ch) => {
                    let x = ch.solve(&rhs);
                    let (p, q, fz) = (x[0], x[1], x[2]);
                    // 1/Z at the centre relative to the axis: 1 + p' x + q' y.
                    let k = 1.0 + p * centre[0] + q * centre[1];
                    [b13 * k, b23 * k, fz * k]
                }
                None => [b13, b23, -0.5 * (b11 + b22)],
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// Affine of a fronto-parallel plane at depth z0 seen after the camera moved by c
    /// (point X = P - c), for the centre and the linear part (2.3).
    fn fronto(z0: f64, c: [f64; 3]) -> Affine2 {
        let z = z0 - c[2];
        let s = z0 / z;
        [[s, 0.0, -c[0] / z], [0.0, s, -c[1] / z]]
    }

    #[test]
    fn phi_of_fronto_parallel_plane() {
        let z0 = 2.0;
        let x0 = [0.1, -0.05];
        let c = [0.3, -0.2, 0.5];
        let a = fronto(z0, c);
        let p = phi_from_affine(&a, x0).unwrap();
        // X = P - c with P = [x0 z0, y0 z0, z0].
        let want = [-c[0] / z0, -c[1] / z0, (z0 - c[2]) / z0];
        for i in 0..3 {
            assert!(
                (p.column[i] - want[i]).abs() < 1e-14,
                "{i} {:?} {want:?}",
                p.column
            );
        }
    }

    #[test]
    fn flow_of_translating_camera_is_frequency_of_contact() {
        // Camera velocity v: point velocity X' = -v; F = X'/Z.
        let z0 = 2.0;
        let v = [0.4, -0.3, 0.8];
        let (t, h) = (0.5, 1e-3);
        let pos = |t: f64| [v[0] * t, v[1] * t, v[2] * t];
        let (a0, a1) = (fronto(z0, pos(t - h / 2.0)), fronto(z0, pos(t + h / 2.0)));
        let b = flow_matrix(&a0, &a1, h).unwrap();
        let z = z0 - v[2] * t;
        let want = [-v[0] / z, -v[1] / z, -v[2] / z];
        for model in [
            SlantModel::FrontoParallel,
            SlantModel::Planar { ridge: 0.05 },
        ] {
            let f = frequency_of_contact(&b, [0.0, 0.0], model);
            for i in 0..3 {
                assert!((f[i] - want[i]).abs() < 1e-6, "{model:?} {f:?} {want:?}");
            }
        }
    }

    #[test]
    fn eta_recovers_depth_rate_on_slanted_plane() {
        // Linear flow terms of a slanted plane 1/Z = r (1 + p x + q y) under velocity V.
        let (r, p, q) = (0.5, 0.3, -0.2);
        let v = [0.6, 0.4, -0.7];
        let (fx, fy, fz) = (r * v[0], r * v[1], r * v[2]);
        let b: Affine2 = [[fx * p - fz, fx * q, fx], [fy * p, fy * q - fz, fy]];
        assert!((eta(&b).unwrap() - fz).abs() < 1e-14);
        let f = frequency_of_contact(&b, [0.0, 0.0], SlantModel::Planar { ridge: 1e-4 });
        assert!((f[2] - fz).abs() < 1e-6, "{f:?} {fz}");
        // Fronto-parallel ignores the slant and is biased here.
        let f0 = frequency_of_contact(&b, [0.0, 0.0], SlantModel::FrontoParallel);
        assert!((f0[2] - fz).abs() > 1e-3);
    }

    /// Exact affine (Jacobian at `x0` and the centre) of the homography `I - c p^T` of the
    /// plane `p^T X = 1`, optionally rotated in the image plane by `roll` (a gyro error).
    fn slanted(p: [f64; 3], c: [f64; 3], x0: [f64; 2], roll: f64) -> Affine2 {
        let h = nalgebra::Matrix3::new(
            roll.cos(),
            -roll.sin(),
            0.0,
            roll.sin(),
            roll.cos(),
            0.0,
            0.0,
            0.0,
            1.0,
        ) * (nalgebra::Matrix3::identity()
            - nalgebra::Vector3::from(c) * nalgebra::Vector3::from(p).transpose());
        affine_of_homography_at(&h, x0)
    }

    #[test]
    fn slanted_plane_phi_and_slant_estimate() {
        // Plane tilted by ~0.15 rad through the point at depth 1.5 m on the ray x0.
        let x0 = [0.05, -0.03];
        let n = nalgebra::Vector3::new(0.15, -0.12, 1.0).normalize();
        let z0 = 1.5;
        let p = n / n.dot(&nalgebra::Vector3::new(x0[0] * z0, x0[1] * z0, z0));
        let q = [z0 * p.x, z0 * p.y];
        let motions = [
            [0.3, -0.1, 0.2],
            [-0.25, 0.2, -0.3],
            [0.1, 0.3, 0.1],
            [-0.2, 0.25, 0.25],
        ];
        let mut est = SlantEstimator::default();
        for (k, c) in motions.iter().enumerate() {
            // The true Phi column of the centre: ((X - X0)/Z0, Z/Z0) with X = X0 - c.
            let want = [-c[0] / z0, -c[1] / z0, (z0 - c[2]) / z0];
            let a = slanted(p.into(), *c, x0, 0.0);
            let got = phi_from_affine_slanted(&a, x0, q).unwrap();
            for i in 0..3 {
                assert!((got.column[i] - want[i]).abs() < 1e-12, "{got:?} {want:?}");
            }
            // (2.3) literally is off by sqrt(1 + q . delta): here by 0.3-2 %.
            let fronto = phi_from_affine(&a, x0).unwrap();
            assert!((fronto.column[2] / want[2] - 1.0).abs() > 2e-3, "{k}");
            // A small roll error (antisymmetric) does not disturb the slant estimate.
            est.push(&slanted(p.into(), *c, x0, 1e-3 * k as f64), x0);
        }
        let e = est.q();
        assert!(
            (e[0] - q[0]).abs() < 2e-3 && (e[1] - q[1]).abs() < 2e-3,
            "{e:?} {q:?}"
        );
    }

    #[test]
    fn slanted_plane_frequency_of_contact() {
        // F from the central difference of two exact affines of a slanted plane.
        let x0 = [0.0, 0.0];
        let n = nalgebra::Vector3::new(-0.14, 0.1, 1.0).normalize();
        let z0 = 1.6;
        let p = n / (n.z * z0);
        let q = [z0 * p.x, z0 * p.y];
        let (c, v) = ([0.2, -0.15, 0.25], [0.8, 0.6, -0.7]);
        let h = 1e-4;
        let at = |s: f64| [c[0] + v[0] * s, c[1] + v[1] * s, c[2] + v[2] * s];
        let (a0, a1) = (
            slanted(p.into(), at(-h / 2.0), x0, 0.0),
            slanted(p.into(), at(h / 2.0), x0, 0.0),
        );
        let b = flow_matrix(&a0, &a1, h).unwrap();
        let (x_0, x_1) = (apply(&a0, x0), apply(&a1, x0));
        let mid = [0.5 * (x_0[0] + x_1[0]), 0.5 * (x_0[1] + x_1[1])];
        let vel = [(x_1[0] - x_0[0]) / h, (x_1[1] - x_0[1]) / h];
        let f = frequency_of_contact_slanted(&b, mid, x0, vel, q);
        // Truth: X = X0 - c, X' = -v, F = X'/Z.
        let z = z0 - c[2];
        let want = [-v[0] / z, -v[1] / z, -v[2] / z];
        for i in 0..3 {
            assert!((f[i] - want[i]).abs() < 1e-6, "{f:?} {want:?}");
        }
        let f0 = frequency_of_contact(&b, mid, SlantModel::FrontoParallel);
        assert!((f0[2] - want[2]).abs() > 1e-2, "{f0:?} {want:?}");
    }

    #[test]
    fn normalize_roundtrip() {
        let cam = Pinhole::new(400.0, 410.0, 320.0, 240.0).unwrap();
        let a: Affine2 = [[1.1, 0.02, 3.0], [-0.01, 0.95, -2.0]];
        let n = normalize_affine(&cam, &a);
        let back = denormalize_affine(&cam, &n);
        for r in 0..2 {
            for c in 0..3 {
                assert!((back[r][c] - a[r][c]).abs() < 1e-9, "{back:?}");
            }
        }
    }
}
