//! The pad's elastic field: the rigid-punch boundary-element solution on an incompressible
//! half-space (Cerruti's kernel) and the per-pixel unit responses it gives (the model is
//! documented in the [parent module](super)).

use nalgebra::{DMatrix, DVector};

use super::GelParams;
use crate::worlds::insertion::{Error, Result};

/// The rigid-punch boundary-element solution: cell centres and the tractions (N per mm of
/// shear, N per radian of twist) of the three unit motions.
pub(super) struct PunchField {
    half_patch_mm: [f64; 2],
    centres: Vec<[f64; 2]>,
    /// `tractions[m][k]`: load on cell `k` for unit motion `m` (shear u, shear v, twist).
    tractions: [Vec<[f64; 2]>; 3],
    inv_4pi_g: f64,
}

impl PunchField {
    pub(super) fn solve(
        half_patch_mm: [f64; 2],
        cell_mm: f64,
        shear_modulus_mpa: f64,
    ) -> Result<Self> {
        if !(shear_modulus_mpa.is_finite() && shear_modulus_mpa > 0.0) {
            return Err(Error::invalid("shear_modulus_mpa", "must be > 0"));
        }
        let cells = |side_mm: f64| (side_mm / cell_mm).ceil().max(2.0);
        let (nu_f, nv_f) = (cells(2.0 * half_patch_mm[0]), cells(2.0 * half_patch_mm[1]));
        if nu_f * nv_f > MAX_CELLS as f64 {
            return Err(Error::invalid(
                "cell_mm",
                format!(
                    "{cell_mm} mm cells make {nu_f} x {nv_f} boundary elements on the patch; \
                     at most {MAX_CELLS} (a dense solve of twice as many unknowns): use larger cells"
                ),
            ));
        }
        let (nu, nv) = (nu_f as usize, nv_f as usize);
        let (p, q) = (half_patch_mm[0] / nu as f64, half_patch_mm[1] / nv as f64);
        let centres: Vec<[f64; 2]> = (0..nv)
            .flat_map(|j| {
                (0..nu).map(move |i| {
                    [
                        -half_patch_mm[0] + (2 * i + 1) as f64 * p,
                        -half_patch_mm[1] + (2 * j + 1) as f64 * q,
                    ]
                })
            })
            .collect();
        let inv_4pi_g = 1.0 / (4.0 * std::f64::consts::PI * shear_modulus_mpa);
        let n = centres.len();
        let mut m = DMatrix::<f64>::zeros(2 * n, 2 * n);
        // Uniform traction Q / (4 p q) over the cell: its centre moves by this much.
        let area = 4.0 * p * q;
        let one_over_r = 4.0 * (p * (q / p).asinh() + q * (p / q).asinh());
        let self_u = inv_4pi_g * (one_over_r + 4.0 * q * (p / q).asinh()) / area;
        let self_v = inv_4pi_g * (one_over_r + 4.0 * p * (q / p).asinh()) / area;
        for (i, xi) in centres.iter().enumerate() {
            for (k, xk) in centres.iter().enumerate() {
                let g = if i == k {
                    [[self_u, 0.0], [0.0, self_v]]
                } else {
                    cerruti(inv_4pi_g, xi[0] - xk[0], xi[1] - xk[1])
                };
                for (a, row) in g.iter().enumerate() {
                    for (b, &v) in row.iter().enumerate() {
                        m[(2 * i + a, 2 * k + b)] = v;
                    }
                }
            }
        }
        let lu = m.lu();
        let motion = |which: usize, x: &[f64; 2]| match which {
            0 => [1.0, 0.0],
            1 => [0.0, 1.0],
            _ => [-x[1], x[0]],
        };
        let mut tractions: [Vec<[f64; 2]>; 3] = Default::default();
        for (which, out) in tractions.iter_mut().enumerate() {
            let rhs = DVector::from_iterator(2 * n, centres.iter().flat_map(|x| motion(which, x)));
            let sol = lu.solve(&rhs).ok_or_else(|| {
                Error::invalid(
                    "cell_mm",
                    "the contact patch's collocation matrix is singular",
                )
            })?;
            *out = (0..n).map(|k| [sol[2 * k], sol[2 * k + 1]]).collect();
        }
        Ok(Self {
            half_patch_mm,
            centres,
            tractions,
            inv_4pi_g,
        })
    }

    /// Total force per unit shear along `u` (N/mm): the punch's shear stiffness.
    fn shear_stiffness_n_per_mm(&self) -> f64 {
        self.tractions[0].iter().map(|q| q[0]).sum()
    }

    /// Displacement at `(u, v)` mm for each unit motion: inside the patch the rigid
    /// motion, outside the superposed Cerruti responses.
    fn displacement(&self, u: f64, v: f64) -> [[f64; 2]; 3] {
        if u.abs() <= self.half_patch_mm[0] && v.abs() <= self.half_patch_mm[1] {
            return [[1.0, 0.0], [0.0, 1.0], [-v, u]];
        }
        let mut out = [[0.0; 2]; 3];
        for (k, xk) in self.centres.iter().enumerate() {
            let g = cerruti(self.inv_4pi_g, u - xk[0], v - xk[1]);
            for (which, t) in self.tractions.iter().enumerate() {
                let q = t[k];
                out[which][0] += g[0][0] * q[0] + g[0][1] * q[1];
                out[which][1] += g[1][0] * q[0] + g[1][1] * q[1];
            }
        }
        out
    }
}

/// Most boundary elements on the patch (the collocation matrix is dense, `2n x 2n`).
const MAX_CELLS: usize = 1024;

/// Cerruti's surface displacement per unit tangential point load on an incompressible
/// half-space, `(I + r r' / |r|^2) / (4 pi G |r|)`.
fn cerruti(inv_4pi_g: f64, dx: f64, dy: f64) -> [[f64; 2]; 2] {
    let r2 = dx * dx + dy * dy;
    let r = r2.sqrt();
    let c = inv_4pi_g / r;
    [
        [c * (1.0 + dx * dx / r2), c * dx * dy / r2],
        [c * dx * dy / r2, c * (1.0 + dy * dy / r2)],
    ]
}

/// Spacing (px) of the grid on which the field outside the patch is evaluated and then
/// interpolated bilinearly (inside the patch the field is linear, so exact).
const GRID_PX: usize = 4;

/// The per-pixel unit responses in pixels per mm (shear) and per radian (twist).
pub(super) fn pixel_basis(params: &GelParams, field: &PunchField) -> Vec<[f32; 6]> {
    let (w, h) = (params.width_px, params.height_px);
    let px = params.mm_per_px;
    let to_mm = |x: f64, n: usize| (x + 0.5 - 0.5 * n as f64) * px;
    let (gw, gh) = (w / GRID_PX + 2, h / GRID_PX + 2);
    let grid: Vec<[[f64; 2]; 3]> = (0..gh)
        .flat_map(|j| (0..gw).map(move |i| (i, j)))
        .map(|(i, j)| {
            field.displacement(
                to_mm((i * GRID_PX) as f64, w),
                to_mm((j * GRID_PX) as f64, h),
            )
        })
        .collect();
    let mut basis = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let (u, v) = (to_mm(x as f64, w), to_mm(y as f64, h));
            let d = if u.abs() <= field.half_patch_mm[0] && v.abs() <= field.half_patch_mm[1] {
                field.displacement(u, v)
            } else {
                let (i, j) = (x / GRID_PX, y / GRID_PX);
                let (fx, fy) = (
                    (x % GRID_PX) as f64 / GRID_PX as f64,
                    (y % GRID_PX) as f64 / GRID_PX as f64,
                );
                let at = |i: usize, j: usize| grid[j * gw + i];
                let mut d = [[0.0; 2]; 3];
                for (corner, weight) in [
                    (at(i, j), (1.0 - fx) * (1.0 - fy)),
                    (at(i + 1, j), fx * (1.0 - fy)),
                    (at(i, j + 1), (1.0 - fx) * fy),
                    (at(i + 1, j + 1), fx * fy),
                ] {
                    for m in 0..3 {
                        d[m][0] += weight * corner[m][0];
                        d[m][1] += weight * corner[m][1];
                    }
                }
                d
            };
            // Twist responses are in mm per radian at the point; shear responses are
            // dimensionless (mm per mm): the renderer divides the load by mm_per_px.
            basis.push([
                d[0][0] as f32,
                d[0][1] as f32,
                d[1][0] as f32,
                d[1][1] as f32,
                d[2][0] as f32,
                d[2][1] as f32,
            ]);
        }
    }
    basis
}

/// The shear stiffness (N/mm) of a rigid `a x b` punch stuck to an incompressible
/// half-space of shear modulus `g`, by the boundary-element model the sensor renders with
/// (for checking it against Mindlin's circular punch, `16 G r / 3` for nu = 1/2).
pub fn punch_shear_stiffness_n_per_mm(
    patch_mm: [f64; 2],
    cell_mm: f64,
    shear_modulus_mpa: f64,
) -> Result<f64> {
    if !(patch_mm.iter().all(|v| v.is_finite() && *v > 0.0) && cell_mm.is_finite() && cell_mm > 0.0)
    {
        return Err(Error::invalid(
            "patch_mm",
            "the patch sides and the cell size must be finite and > 0",
        ));
    }
    let field = PunchField::solve(
        [0.5 * patch_mm[0], 0.5 * patch_mm[1]],
        cell_mm,
        shear_modulus_mpa,
    )?;
    Ok(field.shear_stiffness_n_per_mm())
}
