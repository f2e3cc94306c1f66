//! Synthetic alignment problems: a seeded texture scene, a template cut from it,
//! and images rendered by warping the scene with a known warp. The tests, benchmarks,
//! [`basin`](crate::basin) and `lk-bench` share these.
//!
//! Rendering: the image is `I(y) = B(W^-1(y) + m)`, `B` the scene texture with a margin
//! `m` around the template (`T(x) = B(x + m)`), sampled bilinearly; so `I(W(x)) = T(x)`
//! up to interpolation. Points whose pre-image falls outside the scene are set to 0.5.

use embodied_core::camera::Pinhole;
use embodied_core::check::non_negative;
use embodied_core::image::GrayImage;
use embodied_core::texture::{fractal_noise, natural_texture};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::solver::SolverParams;
use crate::template::{PixelSelection, Rect};
use crate::warp::{Affine, Homography, HomographyGeometry, Rotation, Translation, Warp};
use crate::{Error, Result};

/// The texture of a [`Scene`] (`embodied_core::texture`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Texture {
    /// `fractal_noise`: 1/f value noise. Its fine-scale contrast is low (RMS gradient
    /// about 0.006 per px on the problems' sizes), so image noise moves the estimate a lot:
    /// the Cramér–Rao bound of the affine problem at noise 2/255 is about 0.1 px.
    Fractal,
    /// `natural_texture`: dead leaves (occluding edges) blended with fractal noise, the
    /// workspace's default "real-looking" texture (RMS gradient about 0.05 per px after
    /// the default PSF).
    Natural,
}

/// The Gaussian point-spread function (pixels) of the problems' scenes. Without one, the
/// textures' content near the Nyquist frequency makes bilinear interpolation (used both
/// to render and to align) disagree by about 0.05 px.
pub const DEFAULT_PSF_SIGMA: f64 = 1.0;

/// A textured scene: a template image and the larger texture it was cut from.
#[derive(Clone, Debug)]
pub struct Scene {
    base: GrayImage,
    margin: usize,
    template: GrayImage,
}

impl Scene {
    /// A `width x height` template cut from a seeded texture extending `margin` pixels
    /// beyond it on every side, blurred by a Gaussian point-spread function of
    /// `psf_sigma` pixels (the optics of a camera; 0 for none).
    ///
    /// # Errors
    /// [`Error::Core`] on a zero size, [`Error::InvalidParameter`] on a negative sigma.
    pub fn new(
        texture: Texture,
        width: usize,
        height: usize,
        margin: usize,
        psf_sigma: f64,
        seed: u64,
    ) -> Result<Self> {
        let (bw, bh) = (width + 2 * margin, height + 2 * margin);
        let base = match texture {
            Texture::Fractal => fractal_noise(bw, bh, seed)?,
            Texture::Natural => natural_texture(bw, bh, seed)?,
        };
        Self::from_base(gaussian_blur(&base, psf_sigma)?, margin)
    }

    /// [`Scene::new`] with the problems' texture: [`Texture::Natural`] seen through a
    /// [`DEFAULT_PSF_SIGMA`] px Gaussian PSF.
    ///
    /// # Errors
    /// As [`Scene::new`].
    pub fn natural(width: usize, height: usize, margin: usize, seed: u64) -> Result<Self> {
        Self::new(
            Texture::Natural,
            width,
            height,
            margin,
            DEFAULT_PSF_SIGMA,
            seed,
        )
    }

    /// A scene from a texture `base`; the template is `base` without `margin` pixels on
    /// every side.
    ///
    /// # Errors
    /// [`Error::EmptyRect`] if nothing is left after the margins.
    pub fn from_base(base: GrayImage, margin: usize) -> Result<Self> {
        let width = base.width().saturating_sub(2 * margin);
        let height = base.height().saturating_sub(2 * margin);
        if width == 0 || height == 0 {
            return Err(Error::EmptyRect { width, height });
        }
        let template = GrayImage::from_fn(width, height, |x, y| {
            base.get(x + margin, y + margin).unwrap_or(0.5)
        })?;
        Ok(Self {
            base,
            margin,
            template,
        })
    }

    /// The template image (the scene seen through the identity warp).
    pub fn template(&self) -> &GrayImage {
        &self.template
    }

    /// The `width x height` image seen through `warp` (image_from_template):
    /// `I(y) = T(W^-1(y))`, bilinear in the scene texture.
    ///
    /// # Errors
    /// [`Error::DegenerateWarp`] if `warp` is not invertible; [`Error::Core`] on a zero size.
    pub fn render<W: Warp>(&self, warp: &W, width: usize, height: usize) -> Result<GrayImage> {
        let inv = warp.inverse()?;
        let m = self.margin as f64;
        let img = GrayImage::from_fn(width, height, |x, y| {
            let (u, v) = inv.apply_f64(x as f64, y as f64);
            self.base
                .sample_bilinear((u + m) as f32, (v + m) as f32)
                .unwrap_or(0.5)
        })?;
        Ok(img)
    }
}

/// Separable Gaussian blur of standard deviation `sigma` (pixels; kernel radius
/// `ceil(3 sigma)`, border replicated). `sigma = 0` returns a copy.
///
/// # Errors
/// [`Error::InvalidParameter`] unless `sigma` is finite and `>= 0`.
pub fn gaussian_blur(img: &GrayImage, sigma: f64) -> Result<GrayImage> {
    non_negative("sigma", sigma)?;
    if sigma == 0.0 {
        return Ok(img.clone());
    }
    let r = (3.0 * sigma).ceil() as isize;
    let mut k: Vec<f64> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f64 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= sum);
    let (w, h) = (img.width() as isize, img.height() as isize);
    let at = |im: &GrayImage, x: isize, y: isize| {
        im.get(x.clamp(0, w - 1) as usize, y.clamp(0, h - 1) as usize)
            .unwrap_or(0.0)
    };
    let tmp = GrayImage::from_fn(img.width(), img.height(), |x, y| {
        k.iter()
            .enumerate()
            .map(|(j, kv)| kv * f64::from(at(img, x as isize + j as isize - r, y as isize)))
            .sum::<f64>() as f32
    })?;
    Ok(GrayImage::from_fn(img.width(), img.height(), |x, y| {
        k.iter()
            .enumerate()
            .map(|(j, kv)| kv * f64::from(at(&tmp, x as isize, y as isize + j as isize - r)))
            .sum::<f64>() as f32
    })?)
}

/// Adds seeded Gaussian noise of standard deviation `sigma` (intensity units) to every
/// pixel (not clipped).
///
/// # Errors
/// [`Error::InvalidParameter`] unless `sigma` is finite and `>= 0`.
pub fn add_gaussian_noise(img: &mut GrayImage, sigma: f64, seed: u64) -> Result<()> {
    let normal = Normal::new(0.0, sigma).map_err(|e| Error::invalid("sigma", e.to_string()))?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for v in img.as_mut_slice() {
        *v += normal.sample(&mut rng) as f32;
    }
    Ok(())
}

/// RMS over the four corners of `rect` of the distance (pixels) between where `a` and `b`
/// map them: the accuracy measure of the tests and the basin.
pub fn corner_rms_px<W: Warp>(a: &W, b: &W, rect: &Rect) -> f64 {
    let s: f64 = rect
        .corners()
        .iter()
        .map(|c| {
            let (ax, ay) = a.apply_f64(c[0], c[1]);
            let (bx, by) = b.apply_f64(c[0], c[1]);
            (ax - bx).powi(2) + (ay - by).powi(2)
        })
        .sum();
    (s / 4.0).sqrt()
}

/// One of the benchmark configurations: a template, its rectangle, the warp
/// geometry, solver parameters, and the scene to render images from.
#[derive(Clone, Debug)]
pub struct Problem<W: Warp> {
    /// The scene (template and surrounding texture).
    pub scene: Scene,
    /// The template rectangle.
    pub rect: Rect,
    /// The warp geometry.
    pub geometry: W::Geometry,
    /// Solver parameters (pixel selection as the issue specifies).
    pub params: SolverParams,
    /// Size of the rendered images `(width, height)` (that of the template).
    pub image_size: (usize, usize),
}

impl<W: Warp> Problem<W> {
    /// The template image.
    pub fn template(&self) -> &GrayImage {
        self.scene.template()
    }

    /// The image seen through `truth`.
    ///
    /// # Errors
    /// As [`Scene::render`].
    pub fn render(&self, truth: &W) -> Result<GrayImage> {
        self.scene
            .render(truth, self.image_size.0, self.image_size.1)
    }

    /// Centre of the rectangle (pixels).
    pub fn rect_centre(&self) -> (f64, f64) {
        (
            self.rect.x as f64 + 0.5 * (self.rect.width as f64 - 1.0),
            self.rect.y as f64 + 0.5 * (self.rect.height as f64 - 1.0),
        )
    }
}

/// Chapter 2's affine problem: a 100x100 patch centred in a 200x200 image, subsampled to
/// 4000 px.
///
/// # Errors
/// Only on internal inconsistency (never for valid seeds).
pub fn affine_problem(seed: u64) -> Result<Problem<Affine>> {
    let scene = Scene::natural(200, 200, 64, seed)?;
    Ok(Problem {
        scene,
        rect: Rect::centred(200, 200, 100, 100)?,
        geometry: (),
        params: SolverParams {
            selection: PixelSelection::Subsample(4000),
            ..SolverParams::default()
        },
        image_size: (200, 200),
    })
}

/// Chapter 4's homography problem: a 320x240 frame, the patch the frame with 10% margins
/// (256x192, all pixels), corners parameterization.
///
/// # Errors
/// Only on internal inconsistency.
pub fn homography_problem(seed: u64) -> Result<Problem<Homography>> {
    let scene = Scene::natural(320, 240, 64, seed)?;
    let rect = Rect::with_margins(320, 240, 0.1)?;
    Ok(Problem {
        scene,
        geometry: HomographyGeometry::from_rect(&rect)?,
        rect,
        params: SolverParams::default(),
        image_size: (320, 240),
    })
}

/// The pinhole of the rotation problem: 320x180 with a 90 degree horizontal field of
/// view (fx = fy = 160 px), principal point at the centre.
///
/// # Errors
/// Only on internal inconsistency.
pub fn rotation_camera() -> Result<Pinhole> {
    Ok(Pinhole::from_hfov(320, 180, std::f64::consts::FRAC_PI_2)?)
}

/// Chapter 5's rotation problem: the full 320x180 frame (all pixels), pinhole of
/// [`rotation_camera`].
///
/// # Errors
/// Only on internal inconsistency.
pub fn rotation_problem(seed: u64) -> Result<Problem<Rotation>> {
    let scene = Scene::natural(320, 180, 96, seed)?;
    Ok(Problem {
        scene,
        rect: Rect::new(0, 0, 320, 180),
        geometry: rotation_camera()?,
        params: SolverParams::default(),
        image_size: (320, 180),
    })
}

/// A point-tracking translation problem: a 31x31 patch centred in a 64x64 image.
///
/// # Errors
/// Only on internal inconsistency.
pub fn translation_problem(seed: u64) -> Result<Problem<Translation>> {
    let scene = Scene::natural(64, 64, 32, seed)?;
    Ok(Problem {
        scene,
        rect: Rect::centred(64, 64, 31, 31)?,
        geometry: (),
        params: SolverParams::default(),
        image_size: (64, 64),
    })
}
