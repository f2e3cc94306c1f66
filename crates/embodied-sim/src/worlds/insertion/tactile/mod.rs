//! A GelSight-Mini-like tactile image of one gel pad: a gray picture of a marker-dot and
//! texture pattern printed on the gel, deformed by the pad's elastic field, shaded by the
//! contact pressure, with seeded noise, a frame rate and a latency. Chapter 4's controller
//! registers these frames to the first by homography LK to get its strain (4.1); nothing
//! here hands it the deformation as a number.
//!
//! **Elastic model.** The pad is an incompressible elastic half-space (shear modulus `G`,
//! Poisson ratio 1/2, the grasp's [`GraspParams::shear_modulus_mpa`]) whose surface sticks to
//! the held object over the contact patch (`a x b`, [`GraspParams::patch_y_mm`] x
//! [`GraspParams::patch_z_mm`], centred in the image). The grasp spring's deviation is the
//! gel's: inside the patch the surface moves rigidly with the object,
//!
//! ```text
//! u(x) = s + theta e_n x (x - c)          (s: shear, theta: twist about the pad normal)
//! ```
//!
//! and outside it the displacement is the superposition of Cerruti's point-load solution
//! (Johnson, *Contact Mechanics*, ch. 3, with nu = 1/2) over the patch's tractions,
//!
//! ```text
//! u_i(x) = sum_k G_ij(x - x_k) Q_kj,    G(r) = (I + r r' / |r|^2) / (4 pi G |r|),
//! ```
//!
//! the tractions `Q_k` (one per cell of side about [`GelParams::cell_mm`]) solved once
//! by collocation so that the rigid motion holds at every cell centre (a rigid-punch
//! boundary-element problem; a cell's own influence is the exact integral of uniform
//! traction `Q / (4pq)` over its `2p x 2q` rectangle, `Q (4 pi G)^-1 [I + 4q asinh(p/q)] /
//! (4pq)` along the side `2p`, `I = 4p asinh(q/p) + 4q asinh(p/q)` the integral of `1/r`). This is Taxim's superposition of point loads with the analytic
//! half-space kernel in place of its FEM-calibrated one; the gel's rigid backing (a 4 mm
//! layer) is neglected, so the field spreads somewhat further than a real pad's. The three
//! unit responses (shear along each image axis, twist) are computed once per pixel; a frame
//! superposes them.
//!
//! **Pressure.** The pad's normal force `N` is spread Hertz-like over the ellipse inscribed
//! in the patch (semi-axes `a/2`, `b/2`), `p = 3N / (2 pi a/2 b/2) sqrt(1 - rho^2)`, plus the
//! linear term of the object's tilt on a Winkler layer, `(E/h)(theta_y v - theta_z u)` with
//! `E = 3G`; the image darkens by [`GelParams::pressure_shading`] at the grip's peak
//! pressure.
//!
//! **Image.** `I(x) = R(x - u(x)) (1 - k p(x) / p_ref) + n`, `R` the reference pattern, `n`
//! Gaussian noise of [`GelParams::noise_sigma`] from a seeded stream. Image `x` runs
//! along the gripper's `y` (the key's length), image `y` along the gripper's `z`.
//!
//! **Time.** The sensor keeps no clock: the world [`GelSensor::record`]s the pad's state
//! each tick and [`GelSensor::poll`]s for frames; a world that owns time wraps the two to
//! implement `hal::TactileSensor` (whose frames carry a stamp and a sensor name).

use embodied_core::image::GrayImage;
use embodied_core::texture::natural_texture;
use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::grasp::{Grasp, GraspParams};
use super::{Error, Result};

mod elastic;

pub use elastic::punch_shear_stiffness_n_per_mm;
use elastic::{PunchField, pixel_basis};

/// Parameters of the tactile sensor (GelSight-Mini-like defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GelParams {
    /// Image width (px). Default 320.
    pub width_px: usize,
    /// Image height (px). Default 240.
    pub height_px: usize,
    /// Gel surface per pixel (mm). Default 18.6 / 320 (the Mini's 18.6 mm wide view).
    pub mm_per_px: f64,
    /// Pitch of the marker grid (mm). Default 1.8.
    pub marker_spacing_mm: f64,
    /// Marker dot radius (mm, the Gaussian's 2 sigma). Default 0.3.
    pub marker_radius_mm: f64,
    /// Contrast of the gel's texture around its mean gray. Default 0.2.
    pub texture_contrast: f64,
    /// Standard deviation of the pixel noise (gray levels in `[0, 1]`). Default 0.01.
    pub noise_sigma: f64,
    /// Frames per second. Default 13 (chapter 4's strain feedback runs at 10-16 Hz).
    pub frame_rate_hz: f64,
    /// A frame shows the pad as it was this long before the frame's time (s). Default 0.05.
    pub latency_s: f64,
    /// Fraction by which the image darkens at the grip's peak pressure. Default 0.3.
    pub pressure_shading: f64,
    /// Side of the boundary-element cells on the contact patch (mm). Default 0.5.
    pub cell_mm: f64,
    /// Seed of the texture and the noise.
    pub seed: u64,
}

impl Default for GelParams {
    fn default() -> Self {
        Self {
            width_px: 320,
            height_px: 240,
            mm_per_px: 18.6 / 320.0,
            marker_spacing_mm: 1.8,
            marker_radius_mm: 0.3,
            texture_contrast: 0.2,
            noise_sigma: 0.01,
            frame_rate_hz: 13.0,
            latency_s: 0.05,
            pressure_shading: 0.3,
            cell_mm: 0.5,
            seed: 0,
        }
    }
}

impl GelParams {
    fn validate(&self) -> Result<()> {
        let side_ok = |n: usize| (16..=4096).contains(&n);
        if !(side_ok(self.width_px) && side_ok(self.height_px)) {
            return Err(Error::invalid(
                "width_px",
                format!(
                    "each image side must be 16..=4096 px, got {} x {}",
                    self.width_px, self.height_px
                ),
            ));
        }
        // (name, value, whether 0 is allowed)
        let numbers = [
            ("mm_per_px", self.mm_per_px, false),
            ("marker_spacing_mm", self.marker_spacing_mm, false),
            ("marker_radius_mm", self.marker_radius_mm, false),
            ("frame_rate_hz", self.frame_rate_hz, false),
            ("cell_mm", self.cell_mm, false),
            ("texture_contrast", self.texture_contrast, true),
            ("noise_sigma", self.noise_sigma, true),
            ("latency_s", self.latency_s, true),
            ("pressure_shading", self.pressure_shading, true),
        ];
        for (name, v, zero_ok) in numbers {
            if !v.is_finite() || v < 0.0 || (v == 0.0 && !zero_ok) {
                let bound = if zero_ok { ">= 0" } else { "> 0" };
                return Err(Error::invalid(
                    name,
                    format!("must be finite and {bound}, got {v}"),
                ));
            }
        }
        Ok(())
    }
}

/// What the pad feels: the gel's deformation under the held object (image axes: `u` along
/// the gripper's `y`, `v` along its `z`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PadLoad {
    /// Displacement of the gel surface in the contact patch `(u, v)` (mm).
    pub shear_mm: [f64; 2],
    /// Rotation of the patch about the pad normal (rad, turning `+u` toward `+v`).
    pub twist_rad: f64,
    /// Normal force on this pad (N; 0 when nothing is held).
    pub normal_force_n: f64,
    /// Tilt of the object against the pad about the gripper's `y` and `z` (rad).
    pub tilt_rad: [f64; 2],
}

impl PadLoad {
    /// Nothing on the pad: the image is the reference pattern (up to noise).
    pub const NONE: PadLoad = PadLoad {
        shear_mm: [0.0; 2],
        twist_rad: 0.0,
        normal_force_n: 0.0,
        tilt_rad: [0.0; 2],
    };

    /// The load on the sensing pad (the one on the gripper's `+x` side) of `grasp` holding
    /// the object at `world_from_object`: the spring's deviation `-K^-1 w` of its wrench `w`
    /// is the gel's, and the squeeze along `x` adds half the spring's `x` force to the grip.
    pub fn from_grasp(grasp: &Grasp, world_from_object: &Isometry3<f64>) -> Self {
        let p = grasp.params();
        let (force, torque) = grasp.spring_wrench_in_gripper(world_from_object);
        let k_t = p.translational_stiffness_n_per_mm();
        let k_r = p.rotational_stiffness_nmm_per_rad();
        PadLoad {
            shear_mm: [-force.y / k_t.y, -force.z / k_t.z],
            twist_rad: -torque.x / k_r.x,
            normal_force_n: (p.grip_force_n - 0.5 * force.x).max(0.0),
            tilt_rad: [-torque.y / k_r.y, -torque.z / k_r.z],
        }
    }

    fn is_finite(&self) -> bool {
        self.shear_mm
            .iter()
            .chain(&self.tilt_rad)
            .chain([&self.twist_rad, &self.normal_force_n])
            .all(|v| v.is_finite())
    }
}

/// One frame the sensor delivered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GelFrame {
    /// Frame number (0, 1, ...).
    pub index: u64,
    /// The frame's time (s): `index / frame_rate_hz`.
    pub t_s: f64,
    /// The time of the pad state it shows (s): the last state recorded at or before
    /// `t_s - latency_s`.
    pub shows_t_s: f64,
}

/// States kept for the latency (the oldest is dropped when more arrive).
const HISTORY: usize = 1024;

/// The simulated tactile sensor (see the module docs).
pub struct GelSensor {
    params: GelParams,
    /// The undeformed pattern.
    reference: GrayImage,
    /// Per pixel: displacement (px) per unit shear `u`, per unit shear `v` (mm) and per
    /// radian of twist, each `(du, dv)`.
    basis: Vec<[f32; 6]>,
    /// Patch semi-axes (mm) and the pressure constants.
    half_patch_mm: [f64; 2],
    winkler_n_per_mm3: f64,
    reference_pressure_mpa: f64,
    rng: ChaCha8Rng,
    history: Vec<(f64, PadLoad)>,
    /// Index of the oldest entry of `history` once it is full.
    oldest: usize,
    frames: u64,
}

impl std::fmt::Debug for GelSensor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GelSensor")
            .field("params", &self.params)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

impl GelSensor {
    /// A sensor on a pad of the gel and patch of `grasp`.
    pub fn new(params: GelParams, grasp: &GraspParams) -> Result<Self> {
        params.validate()?;
        let (w, h) = (params.width_px, params.height_px);
        let reference = reference_pattern(&params)?;
        let half_patch_mm = [0.5 * grasp.patch_y_mm, 0.5 * grasp.patch_z_mm];
        let view_mm = [w as f64 * params.mm_per_px, h as f64 * params.mm_per_px];
        if half_patch_mm[0] * 2.0 > view_mm[0] || half_patch_mm[1] * 2.0 > view_mm[1] {
            return Err(Error::invalid(
                "mm_per_px",
                format!(
                    "the {} x {} mm contact patch does not fit the {:.1} x {:.1} mm view",
                    grasp.patch_y_mm, grasp.patch_z_mm, view_mm[0], view_mm[1]
                ),
            ));
        }
        let field = PunchField::solve(half_patch_mm, params.cell_mm, grasp.shear_modulus_mpa)?;
        let basis = pixel_basis(&params, &field);
        let e = 3.0 * grasp.shear_modulus_mpa;
        Ok(Self {
            reference_pressure_mpa: hertz_peak(grasp.grip_force_n, half_patch_mm),
            winkler_n_per_mm3: e / grasp.gel_thickness_mm,
            half_patch_mm,
            basis,
            reference,
            rng: ChaCha8Rng::seed_from_u64(params.seed ^ 0x7ac7_11e5),
            params,
            history: Vec::with_capacity(HISTORY),
            oldest: 0,
            frames: 0,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &GelParams {
        &self.params
    }

    /// The undeformed, noiseless pattern (what the pad shows with nothing held).
    pub fn reference(&self) -> &GrayImage {
        &self.reference
    }

    /// Renders the pad under `load` into `out` (resized on first use; allocation-free
    /// after that), with fresh noise.
    pub fn render(&mut self, load: &PadLoad, out: &mut GrayImage) -> Result<()> {
        if !load.is_finite() {
            return Err(Error::invalid(
                "load",
                format!("must be finite, got {load:?}"),
            ));
        }
        let (w, h) = (self.params.width_px, self.params.height_px);
        if out.dimensions() != (w, h) {
            *out =
                GrayImage::new(w, h, 0.0).map_err(|e| Error::invalid("width_px", e.to_string()))?;
        }
        let px = self.params.mm_per_px;
        let k = [
            (load.shear_mm[0] / px) as f32,
            (load.shear_mm[1] / px) as f32,
            (load.twist_rad / px) as f32,
        ];
        let pressure = Pressure::new(self, load);
        let sigma = self.params.noise_sigma as f32;
        let reference = self.reference.as_slice();
        let centre_u = 0.5 * w as f64 - 0.5;
        for (y, (row, basis)) in out.rows_mut().zip(self.basis.chunks_exact(w)).enumerate() {
            let v_mm = (y as f64 + 0.5 - 0.5 * h as f64) * px;
            // The pressed columns of this row: the ellipse's chord at `v`.
            let (x_lo, x_hi, row_pressure) = pressure.row(v_mm, px, centre_u, w);
            for (x, (value, b)) in row.iter_mut().zip(basis).enumerate() {
                let du = b[0] * k[0] + b[2] * k[1] + b[4] * k[2];
                let dv = b[1] * k[0] + b[3] * k[1] + b[5] * k[2];
                let seen = bilinear_clamped(reference, w, h, x as f32 - du, y as f32 - dv);
                let shade = if (x_lo..x_hi).contains(&x) {
                    row_pressure.shade_at(((x as f64 - centre_u) * px) as f32)
                } else {
                    1.0
                };
                let noise: f32 = StandardNormal.sample(&mut self.rng);
                *value = seen * shade + sigma * noise;
            }
        }
        Ok(())
    }

    /// Records the pad's state at time `t_s` (non-decreasing).
    pub fn record(&mut self, t_s: f64, load: PadLoad) -> Result<()> {
        if !t_s.is_finite() {
            return Err(Error::invalid("t_s", format!("must be finite, got {t_s}")));
        }
        if let Some(&(last, _)) = self.newest() {
            if t_s < last {
                return Err(Error::invalid(
                    "t_s",
                    format!("states must be recorded in time order: {t_s} s after {last} s"),
                ));
            }
        }
        if self.history.len() < HISTORY {
            self.history.push((t_s, load));
        } else {
            self.history[self.oldest] = (t_s, load);
            self.oldest = (self.oldest + 1) % HISTORY;
        }
        Ok(())
    }

    fn newest(&self) -> Option<&(f64, PadLoad)> {
        if self.history.len() < HISTORY {
            self.history.last()
        } else {
            self.history.get((self.oldest + HISTORY - 1) % HISTORY)
        }
    }

    /// The last recorded state at or before `t_s` ([`PadLoad::NONE`] before the first
    /// one; the oldest kept one when more than the history holds arrived since).
    fn state_at(&self, t_s: f64) -> (f64, PadLoad) {
        let n = self.history.len();
        let start = if n < HISTORY { 0 } else { self.oldest };
        let mut best = None;
        for k in 0..n {
            let entry = self.history[(start + k) % n];
            if entry.0 > t_s {
                break;
            }
            best = Some(entry);
        }
        match (best, self.history.get(start)) {
            (Some(entry), _) => entry,
            // Everything kept is later: the history overflowed, the oldest is the closest.
            (None, Some(&oldest)) if n == HISTORY => oldest,
            _ => (f64::NEG_INFINITY, PadLoad::NONE),
        }
    }

    /// The time of the next frame (s).
    pub fn next_frame_t_s(&self) -> f64 {
        self.frames as f64 / self.params.frame_rate_hz
    }

    /// Renders the next frame into `out` when its time has come (`t_s` at or after it):
    /// the state recorded `latency_s` before the frame's time. `None` when no frame is due.
    pub fn poll(&mut self, t_s: f64, out: &mut GrayImage) -> Result<Option<GelFrame>> {
        let frame_t = self.next_frame_t_s();
        if t_s < frame_t {
            return Ok(None);
        }
        let (shows_t_s, load) = self.state_at(frame_t - self.params.latency_s);
        self.render(&load, out)?;
        let frame = GelFrame {
            index: self.frames,
            t_s: frame_t,
            shows_t_s,
        };
        self.frames += 1;
        Ok(Some(frame))
    }
}

/// Peak of the Hertz-like pressure `3N / (2 pi a b)` on the ellipse of semi-axes `a, b`.
fn hertz_peak(normal_force_n: f64, half_patch_mm: [f64; 2]) -> f64 {
    3.0 * normal_force_n / (2.0 * std::f64::consts::PI * half_patch_mm[0] * half_patch_mm[1])
}

/// The pressure field of one frame (see the module docs).
struct Pressure {
    peak_mpa: f64,
    gradient_mpa_per_mm: [f64; 2],
    inv_reference_mpa: f64,
    shading: f64,
    half_patch_mm: [f64; 2],
}

impl Pressure {
    fn new(sensor: &GelSensor, load: &PadLoad) -> Self {
        let k = sensor.winkler_n_per_mm3;
        let held = load.normal_force_n > 0.0;
        Self {
            peak_mpa: hertz_peak(load.normal_force_n, sensor.half_patch_mm),
            gradient_mpa_per_mm: if held {
                [-k * load.tilt_rad[1], k * load.tilt_rad[0]]
            } else {
                [0.0; 2]
            },
            inv_reference_mpa: 1.0 / sensor.reference_pressure_mpa.max(f64::MIN_POSITIVE),
            shading: sensor.params.pressure_shading,
            half_patch_mm: sensor.half_patch_mm,
        }
    }

    /// The columns `[lo, hi)` of the row at `v_mm` inside the pressed ellipse (pixel
    /// `x` at `(x - centre_u) px` mm) and the row's pressure profile.
    fn row(&self, v_mm: f64, px: f64, centre_u: f64, w: usize) -> (usize, usize, RowPressure) {
        let (a, b) = (self.half_patch_mm[0], self.half_patch_mm[1]);
        let chord = 1.0 - (v_mm / b).powi(2);
        if chord <= 0.0 || self.peak_mpa <= 0.0 {
            return (0, 0, RowPressure::default());
        }
        let half_mm = a * chord.sqrt();
        let lo = (centre_u - half_mm / px).ceil().max(0.0) as usize;
        let hi = ((centre_u + half_mm / px).floor() as usize + 1).min(w);
        let scale = self.shading * self.inv_reference_mpa;
        (
            lo,
            hi,
            RowPressure {
                inv_a2: (1.0 / (a * a)) as f32,
                chord: chord as f32,
                peak: (scale * self.peak_mpa) as f32,
                offset: (scale * self.gradient_mpa_per_mm[1] * v_mm) as f32,
                slope: (scale * self.gradient_mpa_per_mm[0]) as f32,
            },
        )
    }
}

/// One row's pressure, scaled to darkening: `k p(u) / p_ref` for `u` in the chord.
#[derive(Debug, Default, Clone, Copy)]
struct RowPressure {
    inv_a2: f32,
    chord: f32,
    peak: f32,
    offset: f32,
    slope: f32,
}

impl RowPressure {
    /// The brightness factor `1 - k p / p_ref` at `u_mm` along the row.
    fn shade_at(&self, u_mm: f32) -> f32 {
        let hertz = (self.chord - u_mm * u_mm * self.inv_a2).max(0.0).sqrt();
        1.0 - (self.peak * hertz + self.offset + self.slope * u_mm).max(0.0)
    }
}

/// Bilinear sample of a `w x h` image at `(x, y)` px, coordinates clamped to the image.
fn bilinear_clamped(img: &[f32], w: usize, h: usize, x: f32, y: f32) -> f32 {
    let x = x.clamp(0.0, (w - 1) as f32);
    let y = y.clamp(0.0, (h - 1) as f32);
    // Non-negative after the clamp: truncation is the floor.
    let (x0, y0) = (x as usize, y as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let top = img[y0 * w + x0] * (1.0 - fx) + img[y0 * w + x1] * fx;
    let bottom = img[y1 * w + x0] * (1.0 - fx) + img[y1 * w + x1] * fx;
    top * (1.0 - fy) + bottom * fy
}

/// The gel's printed pattern: dark Gaussian dots on a square grid over a seeded natural
/// texture (mean gray 0.6).
fn reference_pattern(params: &GelParams) -> Result<GrayImage> {
    let (w, h) = (params.width_px, params.height_px);
    let image_error = |e: embodied_core::Error| Error::invalid("width_px", e.to_string());
    let texture = natural_texture(w, h, params.seed).map_err(image_error)?;
    let px = params.mm_per_px;
    let pitch = params.marker_spacing_mm;
    let sigma = 0.5 * params.marker_radius_mm;
    let contrast = params.texture_contrast as f32;
    GrayImage::from_fn(w, h, |x, y| {
        let u = ((x as f64 + 0.5) - 0.5 * w as f64) * px;
        let v = ((y as f64 + 0.5) - 0.5 * h as f64) * px;
        // Distance to the nearest marker (markers at multiples of the pitch).
        let du = u - pitch * (u / pitch).round();
        let dv = v - pitch * (v / pitch).round();
        let dot = (-(du * du + dv * dv) / (2.0 * sigma * sigma)).exp() as f32;
        let base = 0.6 + contrast * (texture[(x, y)] - 0.5);
        base * (1.0 - 0.8 * dot)
    })
    .map_err(image_error)
}
