//! Seeded procedural textures with the statistics of natural images.
//!
//! Direct image alignment (Lucas–Kanade) and the simulator need textured surfaces that
//! behave like photographs: energy at every scale (a roughly 1/f amplitude spectrum), and
//! occluding edges. Two generators, both deterministic in their seed:
//!
//! - [`fractal_noise`]: a sum of smooth value-noise octaves whose amplitude is
//!   proportional to their wavelength, so the amplitude spectrum falls like 1/f;
//! - [`dead_leaves`]: the dead-leaves model (discs with a power-law size distribution
//!   painted over each other), whose occlusions give the sharp edges and scale invariance
//!   of natural images, anti-aliased by supersampling.
//!
//! [`natural_texture`] blends the two and is the default test texture of the workspace.
//! Intensities lie in [0, 1].

use crate::image::GrayImage;
use crate::{Error, Result};

/// SplitMix64: a small, fast, well-mixed hash/PRNG step (Steele et al. 2014).
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Uniform in [0, 1) from a 64-bit hash.
fn unit_from_hash(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A tiny seeded generator for the textures (not for statistics).
struct Rng(u64);

impl Rng {
    fn next_unit(&mut self) -> f64 {
        self.0 = splitmix64(self.0);
        unit_from_hash(self.0)
    }
}

fn check_size(width: usize, height: usize) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(Error::invalid(
            "width/height",
            format!("a texture needs a positive size, got {width}x{height}"),
        ));
    }
    Ok(())
}

/// Lattice value in [-1, 1] at integer point (ix, iy) of an octave.
fn lattice(seed: u64, octave: u64, ix: i64, iy: i64) -> f64 {
    let h = splitmix64(
        seed ^ splitmix64(octave ^ splitmix64((ix as u64) ^ splitmix64(iy as u64 ^ 0x5555))),
    );
    2.0 * unit_from_hash(h) - 1.0
}

/// Quintic fade 6t^5 - 15t^4 + 10t^3 (C2-continuous interpolation).
fn fade(t: f64) -> f64 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

/// Multi-octave value noise with a 1/f amplitude spectrum, in [0, 1].
///
/// Octave wavelengths run from about half the larger image side down to 2 px, each with an
/// amplitude proportional to its wavelength. The result is affinely mapped so that its
/// minimum and maximum are 0.05 and 0.95. Errors on a zero size.
pub fn fractal_noise(width: usize, height: usize, seed: u64) -> Result<GrayImage> {
    check_size(width, height)?;
    let mut acc = vec![0.0f64; width * height];
    let mut wavelength = (width.max(height) as f64 / 2.0).max(2.0);
    let mut octave = 0u64;
    while wavelength >= 2.0 {
        let amplitude = wavelength;
        // A per-octave offset so that lattice points of different octaves do not align.
        let off_x = unit_from_hash(splitmix64(seed ^ (octave * 2 + 1))) * 17.0;
        let off_y = unit_from_hash(splitmix64(seed ^ (octave * 2 + 2))) * 17.0;
        for y in 0..height {
            let fy = y as f64 / wavelength + off_y;
            let iy = fy.floor();
            let ty = fade(fy - iy);
            let iy = iy as i64;
            for x in 0..width {
                let fx = x as f64 / wavelength + off_x;
                let ix = fx.floor();
                let tx = fade(fx - ix);
                let ix = ix as i64;
                let v00 = lattice(seed, octave, ix, iy);
                let v10 = lattice(seed, octave, ix + 1, iy);
                let v01 = lattice(seed, octave, ix, iy + 1);
                let v11 = lattice(seed, octave, ix + 1, iy + 1);
                let top = v00 + (v10 - v00) * tx;
                let bottom = v01 + (v11 - v01) * tx;
                acc[y * width + x] += amplitude * (top + (bottom - top) * ty);
            }
        }
        wavelength /= 2.0;
        octave += 1;
    }
    normalize(width, height, &acc)
}

/// The dead-leaves model: `count` discs, radii drawn from a density proportional to r^-3
/// between 1.5 px and a quarter of the smaller side, uniform grey levels, each painted
/// over the ones before; 3x3 supersampled so edges are anti-aliased. In [0, 1].
/// `count = 0` chooses `width * height / 40`. Errors on a zero size.
pub fn dead_leaves(width: usize, height: usize, seed: u64, count: usize) -> Result<GrayImage> {
    check_size(width, height)?;
    const SS: usize = 3;
    let (sw, sh) = (width * SS, height * SS);
    let count = if count == 0 {
        (width * height / 40).max(16)
    } else {
        count
    };
    let mut rng = Rng(splitmix64(seed ^ 0xDEAD_1EAF));
    let mut canvas = vec![0.5f32; sw * sh];
    let r_min = 1.5 * SS as f64;
    let r_max = (width.min(height) as f64 / 4.0 * SS as f64).max(r_min * 1.01);
    for _ in 0..count {
        // Inverse-CDF sample of p(r) ~ r^-3 on [r_min, r_max].
        let u = rng.next_unit();
        let inv2 = 1.0 / (r_min * r_min) - u * (1.0 / (r_min * r_min) - 1.0 / (r_max * r_max));
        let r = 1.0 / inv2.sqrt();
        let cx = rng.next_unit() * (sw as f64 + 2.0 * r) - r;
        let cy = rng.next_unit() * (sh as f64 + 2.0 * r) - r;
        let grey = rng.next_unit() as f32;
        let y0 = (cy - r).floor().max(0.0) as usize;
        let y1 = ((cy + r).ceil().max(0.0) as usize).min(sh);
        let x0 = (cx - r).floor().max(0.0) as usize;
        let x1 = ((cx + r).ceil().max(0.0) as usize).min(sw);
        for y in y0..y1 {
            let dy = y as f64 + 0.5 - cy;
            let row = &mut canvas[y * sw..(y + 1) * sw];
            for (x, px) in row.iter_mut().enumerate().take(x1).skip(x0) {
                let dx = x as f64 + 0.5 - cx;
                if dx * dx + dy * dy <= r * r {
                    *px = grey;
                }
            }
        }
    }
    let mut out = vec![0.0f64; width * height];
    let norm = 1.0 / (SS * SS) as f64;
    for (y, out_row) in out.chunks_exact_mut(width).enumerate() {
        for (x, o) in out_row.iter_mut().enumerate() {
            let mut sum = 0.0f64;
            for sy in 0..SS {
                let row = &canvas[(y * SS + sy) * sw..(y * SS + sy + 1) * sw];
                for &v in &row[x * SS..x * SS + SS] {
                    sum += v as f64;
                }
            }
            *o = sum * norm;
        }
    }
    let data = out.iter().map(|&v| v as f32).collect();
    GrayImage::from_vec(width, height, data)
}

/// The workspace's default "real-looking" texture: 0.6 dead leaves + 0.4 fractal noise,
/// normalized to [0.05, 0.95]. Deterministic in `seed`. Errors on a zero size.
pub fn natural_texture(width: usize, height: usize, seed: u64) -> Result<GrayImage> {
    let leaves = dead_leaves(width, height, seed, 0)?;
    let noise = fractal_noise(width, height, splitmix64(seed ^ 0x0123_4567))?;
    let acc: Vec<f64> = leaves
        .as_slice()
        .iter()
        .zip(noise.as_slice())
        .map(|(&l, &n)| 0.6 * l as f64 + 0.4 * n as f64)
        .collect();
    normalize(width, height, &acc)
}

/// Affine map of `acc` onto [0.05, 0.95] (a constant field maps to 0.5).
fn normalize(width: usize, height: usize, acc: &[f64]) -> Result<GrayImage> {
    let (lo, hi) = acc
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let span = hi - lo;
    let data = acc
        .iter()
        .map(|&v| {
            if span > 0.0 {
                (0.05 + 0.9 * (v - lo) / span) as f32
            } else {
                0.5
            }
        })
        .collect();
    GrayImage::from_vec(width, height, data)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mean_abs_gradient(img: &GrayImage) -> f64 {
        let (w, h) = img.dimensions();
        let s = img.as_slice();
        let mut sum = 0.0;
        for y in 0..h {
            for x in 0..w - 1 {
                sum += (s[y * w + x + 1] - s[y * w + x]).abs() as f64;
            }
        }
        sum / ((w - 1) * h) as f64
    }

    #[test]
    fn textures_are_deterministic_in_the_seed_and_differ_across_seeds() {
        for f in [fractal_noise, natural_texture] {
            let a = f(64, 48, 3).unwrap();
            let b = f(64, 48, 3).unwrap();
            let c = f(64, 48, 4).unwrap();
            assert_eq!(a, b);
            assert_ne!(a, c);
        }
    }

    #[test]
    fn textures_span_the_documented_range() {
        let t = natural_texture(80, 60, 1).unwrap();
        let (lo, hi) = t
            .as_slice()
            .iter()
            .fold((f32::MAX, f32::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        assert!(
            (lo - 0.05).abs() < 1e-6 && (hi - 0.95).abs() < 1e-6,
            "{lo} {hi}"
        );
    }

    #[test]
    fn textures_have_detail_at_the_pixel_scale() {
        // An LK tracker needs gradients: a smooth ramp of the same range would have a
        // mean absolute difference of 0.9/80 ~ 0.011 per pixel.
        let t = natural_texture(80, 60, 2).unwrap();
        let g = mean_abs_gradient(&t);
        assert!(g > 0.02, "mean |dI/dx| = {g}");
    }

    #[test]
    fn fractal_noise_has_more_energy_at_coarse_scales() {
        // 1/f amplitude: differences over 8 px exceed differences over 1 px.
        let t = fractal_noise(128, 128, 5).unwrap();
        let s = t.as_slice();
        let diff = |d: usize| {
            let mut sum = 0.0;
            for y in 0..128 {
                for x in 0..128 - d {
                    sum += (s[y * 128 + x + d] - s[y * 128 + x]).abs() as f64;
                }
            }
            sum / (128 * (128 - d)) as f64
        };
        assert!(diff(8) > 2.0 * diff(1), "{} vs {}", diff(8), diff(1));
    }

    #[test]
    fn zero_size_is_an_error() {
        assert!(fractal_noise(0, 5, 1).is_err());
        assert!(dead_leaves(5, 0, 1, 0).is_err());
    }
}
