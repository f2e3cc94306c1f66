//! A scene of textured or flat-coloured rectangles (planes) and of boxes (solids that
//! are both rendered and collided with).
//!
//! Frames: the world is z up. A plane's own frame has its origin at the rectangle's
//! centre, x along the texture's columns (to the right), y along its rows (down), and z
//! = x cross y its normal; a camera whose frame coincides with the plane's frame, moved back
//! along -z, sees the texture upright (camera x right, y down, z forward). Both sides of
//! a plane are visible.

use embodied_core::check::positive_in;
use embodied_core::image::{GrayImage, RgbImage};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::{Error, Result};

/// What a plane looks like.
#[derive(Debug, Clone, PartialEq)]
pub enum Material {
    /// One colour, linear RGB in `[0, 1]` (a grey renderer sees its Rec. 601 luma).
    Flat {
        /// `[r, g, b]` in `[0, 1]`.
        rgb: [f32; 3],
    },
    /// A grey texture, grey levels in `[0, 1]`, sampled bilinearly.
    GrayTexture {
        /// The texture; texel `(col, row)` lies at plane coordinates
        /// `(-w/2 + (col + 0.5) m, -h/2 + (row + 0.5) m)`, `m` = `metres_per_texel`.
        image: GrayImage,
        /// Size of a texel on the plane (m).
        metres_per_texel: f64,
    },
    /// An 8-bit RGB texture (a photograph), sampled bilinearly; laid out as
    /// [`Material::GrayTexture`].
    RgbTexture {
        /// The texture.
        image: RgbImage,
        /// Size of a texel on the plane (m).
        metres_per_texel: f64,
    },
}

fn check_pose(name: &'static str, pose: &Isometry3<f64>) -> Result<()> {
    let ok = pose.translation.vector.iter().all(|c| c.is_finite())
        && pose.rotation.coords.iter().all(|c| c.is_finite());
    if ok {
        Ok(())
    } else {
        Err(Error::invalid(name, "pose must be finite"))
    }
}

fn check_rgb(rgb: [f32; 3]) -> Result<()> {
    if rgb.iter().all(|c| c.is_finite() && (0.0..=1.0).contains(c)) {
        Ok(())
    } else {
        Err(Error::invalid(
            "rgb",
            format!("colour channels must lie in [0, 1], got {rgb:?}"),
        ))
    }
}

/// A rectangle in the world: pose, extent and material.
#[derive(Debug, Clone, PartialEq)]
pub struct Plane {
    world_from_plane: Isometry3<f64>,
    half_width_m: f64,
    half_height_m: f64,
    material: Material,
}

impl Plane {
    /// A flat-coloured `width_m x height_m` rectangle (a target, an opening's frame, a
    /// red line) centred at the origin of `world_from_plane`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a non-finite pose, a non-positive size, or a colour
    /// outside `[0, 1]`.
    pub fn flat(
        world_from_plane: Isometry3<f64>,
        width_m: f64,
        height_m: f64,
        rgb: [f32; 3],
    ) -> Result<Self> {
        check_pose("world_from_plane", &world_from_plane)?;
        positive_in("width_m", width_m, "m")?;
        positive_in("height_m", height_m, "m")?;
        check_rgb(rgb)?;
        Ok(Self {
            world_from_plane,
            half_width_m: 0.5 * width_m,
            half_height_m: 0.5 * height_m,
            material: Material::Flat { rgb },
        })
    }

    /// A grey-textured rectangle whose extent is the texture's size times
    /// `metres_per_texel` (e.g. [`embodied_core::texture::natural_texture`]).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a non-finite pose or a non-positive texel size.
    pub fn textured_gray(
        world_from_plane: Isometry3<f64>,
        image: GrayImage,
        metres_per_texel: f64,
    ) -> Result<Self> {
        let size = image.dimensions();
        Self::textured(
            world_from_plane,
            size,
            metres_per_texel,
            Material::GrayTexture {
                image,
                metres_per_texel,
            },
        )
    }

    /// An RGB-textured rectangle (a photograph), laid out as [`Plane::textured_gray`].
    ///
    /// # Errors
    /// As [`Plane::textured_gray`].
    pub fn textured_rgb(
        world_from_plane: Isometry3<f64>,
        image: RgbImage,
        metres_per_texel: f64,
    ) -> Result<Self> {
        let size = image.dimensions();
        Self::textured(
            world_from_plane,
            size,
            metres_per_texel,
            Material::RgbTexture {
                image,
                metres_per_texel,
            },
        )
    }

    /// A rectangle of `size` texels of `metres_per_texel` each, with its texture.
    fn textured(
        world_from_plane: Isometry3<f64>,
        (w, h): (usize, usize),
        metres_per_texel: f64,
        material: Material,
    ) -> Result<Self> {
        check_pose("world_from_plane", &world_from_plane)?;
        positive_in("metres_per_texel", metres_per_texel, "m")?;
        Ok(Self {
            world_from_plane,
            half_width_m: 0.5 * w as f64 * metres_per_texel,
            half_height_m: 0.5 * h as f64 * metres_per_texel,
            material,
        })
    }

    /// The plane's pose in the world.
    pub fn world_from_plane(&self) -> &Isometry3<f64> {
        &self.world_from_plane
    }

    /// Width along the plane's x (m).
    pub fn width_m(&self) -> f64 {
        2.0 * self.half_width_m
    }

    /// Height along the plane's y (m).
    pub fn height_m(&self) -> f64 {
        2.0 * self.half_height_m
    }

    /// The material.
    pub fn material(&self) -> &Material {
        &self.material
    }

    /// The four corners in the world (m), in the order of the texture's top-left,
    /// top-right, bottom-right, bottom-left (plane coordinates `(-,-), (+,-), (+,+), (-,+)`).
    pub fn corners_world(&self) -> [Vector3<f64>; 4] {
        let (a, b) = (self.half_width_m, self.half_height_m);
        [(-a, -b), (a, -b), (a, b), (-a, b)]
            .map(|(x, y)| self.world_from_plane * nalgebra::Point3::new(x, y, 0.0))
            .map(|p| p.coords)
    }

    /// The ray parameter `s` (> 0, m along a unit direction) and the plane coordinates
    /// `(x, y)` (m) where the ray `origin + s dir` (world frame) meets the rectangle.
    pub fn intersect(&self, origin: &Vector3<f64>, dir: &Vector3<f64>) -> Option<(f64, f64, f64)> {
        let r = self.world_from_plane.rotation;
        let o = r.inverse_transform_vector(&(origin - self.world_from_plane.translation.vector));
        let d = r.inverse_transform_vector(dir);
        if d.z.abs() < 1e-12 {
            return None;
        }
        let s = -o.z / d.z;
        if s.is_nan() || s <= 0.0 {
            return None;
        }
        let x = o.x + s * d.x;
        let y = o.y + s * d.y;
        (x.abs() <= self.half_width_m && y.abs() <= self.half_height_m).then_some((s, x, y))
    }

    /// The linear RGB colour in `[0, 1]` at plane coordinates `(x, y)` (m); textures are
    /// sampled bilinearly and clamped at their border.
    pub fn shade(&self, x: f64, y: f64) -> [f32; 3] {
        let texel = |m: f64, w: usize, h: usize| {
            let u = ((x + self.half_width_m) / m - 0.5).clamp(0.0, w.saturating_sub(1) as f64);
            let v = ((y + self.half_height_m) / m - 0.5).clamp(0.0, h.saturating_sub(1) as f64);
            (u as f32, v as f32)
        };
        match &self.material {
            Material::Flat { rgb } => *rgb,
            Material::GrayTexture {
                image,
                metres_per_texel,
            } => {
                let (u, v) = texel(*metres_per_texel, image.width(), image.height());
                let g = image.sample_bilinear(u, v).unwrap_or(0.0);
                [g, g, g]
            }
            Material::RgbTexture {
                image,
                metres_per_texel,
            } => {
                let (u, v) = texel(*metres_per_texel, image.width(), image.height());
                let c = image.sample_bilinear(u, v).unwrap_or([0.0; 3]);
                c.map(|c| c / 255.0)
            }
        }
    }
}

/// A box in the scene: rendered as its six flat-coloured faces and collided with by
/// robots (see [`crate::robot`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Solid {
    /// Its name, reported in touch events.
    pub name: String,
    /// The box's pose: its centre and axes in the world.
    pub world_from_box: Isometry3<f64>,
    /// Half the box's size along its x, y, z (m).
    pub half_extents_m: Vector3<f64>,
}

/// Planes to render and solids to touch, over a background colour.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    planes: Vec<Plane>,
    solids: Vec<Solid>,
    background_rgb: [f32; 3],
}

impl Default for Scene {
    fn default() -> Self {
        Self::new()
    }
}

impl Scene {
    /// An empty scene over a black background.
    pub fn new() -> Self {
        Self {
            planes: Vec::new(),
            solids: Vec::new(),
            background_rgb: [0.0; 3],
        }
    }

    /// Sets the colour of rays that hit nothing (linear RGB in `[0, 1]`).
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a channel outside `[0, 1]`.
    pub fn set_background(&mut self, rgb: [f32; 3]) -> Result<()> {
        check_rgb(rgb)?;
        self.background_rgb = rgb;
        Ok(())
    }

    /// The background colour.
    pub fn background(&self) -> [f32; 3] {
        self.background_rgb
    }

    /// Adds a plane and returns its index.
    pub fn add_plane(&mut self, plane: Plane) -> usize {
        self.planes.push(plane);
        self.planes.len() - 1
    }

    /// Adds a flat-coloured box (a target to touch): its six faces for the renderer and
    /// a solid for contact. Returns the solid's index.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] on a non-finite pose, a non-positive half extent, a
    /// colour outside `[0, 1]`, or an empty name.
    pub fn add_box(
        &mut self,
        name: &str,
        world_from_box: Isometry3<f64>,
        half_extents_m: Vector3<f64>,
        rgb: [f32; 3],
    ) -> Result<usize> {
        if name.is_empty() {
            return Err(Error::invalid("name", "a solid needs a non-empty name"));
        }
        check_pose("world_from_box", &world_from_box)?;
        for &h in half_extents_m.iter() {
            positive_in("half_extents_m", h, "m")?;
        }
        let h = half_extents_m;
        // Each face: (rotation box_from_face whose z is the face normal, offset, w, h).
        let faces = [
            (
                Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
                    Vector3::y(),
                    Vector3::z(),
                    Vector3::x(),
                ])),
                Vector3::new(h.x, 0.0, 0.0),
                2.0 * h.y,
                2.0 * h.z,
            ),
            (
                Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
                    Vector3::y(),
                    -Vector3::z(),
                    -Vector3::x(),
                ])),
                Vector3::new(-h.x, 0.0, 0.0),
                2.0 * h.y,
                2.0 * h.z,
            ),
            (
                Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
                    Vector3::z(),
                    Vector3::x(),
                    Vector3::y(),
                ])),
                Vector3::new(0.0, h.y, 0.0),
                2.0 * h.z,
                2.0 * h.x,
            ),
            (
                Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
                    -Vector3::z(),
                    Vector3::x(),
                    -Vector3::y(),
                ])),
                Vector3::new(0.0, -h.y, 0.0),
                2.0 * h.z,
                2.0 * h.x,
            ),
            (
                Rotation3::identity(),
                Vector3::new(0.0, 0.0, h.z),
                2.0 * h.x,
                2.0 * h.y,
            ),
            (
                Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
                    Vector3::x(),
                    -Vector3::y(),
                    -Vector3::z(),
                ])),
                Vector3::new(0.0, 0.0, -h.z),
                2.0 * h.x,
                2.0 * h.y,
            ),
        ];
        for (r, offset, w, hh) in faces {
            let box_from_face = Isometry3::from_parts(
                Translation3::from(offset),
                UnitQuaternion::from_rotation_matrix(&r),
            );
            self.planes
                .push(Plane::flat(world_from_box * box_from_face, w, hh, rgb)?);
        }
        self.solids.push(Solid {
            name: name.to_string(),
            world_from_box,
            half_extents_m,
        });
        Ok(self.solids.len() - 1)
    }

    /// The planes, in the order added (a box's faces included).
    pub fn planes(&self) -> &[Plane] {
        &self.planes
    }

    /// The solids, in the order added.
    pub fn solids(&self) -> &[Solid] {
        &self.solids
    }

    /// The nearest hit of a world-frame ray (unit `dir`): `(plane index, s_m, x_m, y_m)`.
    pub fn cast(
        &self,
        origin: &Vector3<f64>,
        dir: &Vector3<f64>,
    ) -> Option<(usize, f64, f64, f64)> {
        let mut best: Option<(usize, f64, f64, f64)> = None;
        for (i, p) in self.planes.iter().enumerate() {
            if let Some((s, x, y)) = p.intersect(origin, dir)
                && best.is_none_or(|b| s < b.1)
            {
                best = Some((i, s, x, y));
            }
        }
        best
    }

    /// The linear RGB colour seen along a world-frame ray (unit `dir`).
    pub fn radiance(&self, origin: &Vector3<f64>, dir: &Vector3<f64>) -> [f32; 3] {
        match self.cast(origin, dir) {
            Some((i, _, x, y)) => self.planes[i].shade(x, y),
            None => self.background_rgb,
        }
    }
}

/// The pose of a camera (x right, y down, z forward) at `eye` (world, m) looking at
/// `target`, with the image's up direction as close to `up_world` as it can be:
/// `world_from_camera`.
///
/// # Errors
/// [`Error::InvalidArgument`] when `eye == target`, the inputs are not finite, or the
/// view direction is parallel to `up_world`.
pub fn camera_looking_at(
    eye: &Vector3<f64>,
    target: &Vector3<f64>,
    up_world: &Vector3<f64>,
) -> Result<Isometry3<f64>> {
    let z = target - eye;
    let zn = z.norm();
    if !(zn.is_finite() && zn > 0.0) {
        return Err(Error::invalid(
            "target",
            "must be finite and differ from eye",
        ));
    }
    let z = z / zn;
    let x = z.cross(up_world);
    let xn = x.norm();
    if !(xn.is_finite() && xn > 1e-9) {
        return Err(Error::invalid(
            "up_world",
            "must be finite and not parallel to the view direction",
        ));
    }
    let x = x / xn;
    let y = z.cross(&x);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Ok(Isometry3::from_parts(
        Translation3::from(*eye),
        UnitQuaternion::from_rotation_matrix(&r),
    ))
}
