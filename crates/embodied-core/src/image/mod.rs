//! Images for computation: [`Image<T>`], PNG I/O, bilinear sampling, gradients, Gaussian
//! pyramids and box downsampling.
//!
//! # Conventions
//!
//! - Storage is row-major: pixel `(x, y)` (column `x`, row `y`) is at index `y * width + x`.
//! - **Pixel centres lie on integer coordinates** (OpenCV's convention): the centre of the
//!   top-left pixel is `(0.0, 0.0)` and of the bottom-right one `(width - 1, height - 1)`.
//!   Sub-pixel positions between centres are interpolated; positions outside
//!   `[0, width - 1] x [0, height - 1]` are reported as invalid, never extrapolated.
//! - [`GrayImage`] holds `f32` intensities in `[0, 1]` (the compute type; DESIGN.md: f32 for
//!   pixels), [`RgbImage`] holds 8-bit colour as loaded from and saved to files.
//! - Every image has at least one row and one column; constructors check it.
//! - Functions ending in `_into` write into caller-provided images and allocate nothing
//!   once the outputs have the right size (an output of another size is resized first,
//!   which allocates only when it must grow).
//!
//! The `image` crate is used for file I/O only (DESIGN.md); all computation is here.

use std::ops::{Index, IndexMut};

use crate::{Error, Result};

mod color;
mod gradient;
mod io;
mod pyramid;
mod resample;
mod sample;

pub use io::{MAX_PIXELS, load_gray, load_rgb, save_gray, save_rgb};
pub use pyramid::GaussianPyramid;

/// A `width x height` raster of pixels of type `T`, stored row-major.
///
/// Invariant: `width >= 1`, `height >= 1` and `data.len() == width * height`.
#[derive(Clone, Debug, PartialEq)]
pub struct Image<T> {
    width: usize,
    height: usize,
    data: Vec<T>,
}

/// A grey-level image with `f32` intensities in `[0, 1]` (0 black, 1 white).
pub type GrayImage = Image<f32>;

/// An 8-bit RGB image, channels in the order `[r, g, b]`.
pub type RgbImage = Image<[u8; 3]>;

/// Checks `width, height >= 1` and returns `width * height` without overflow.
fn checked_len(width: usize, height: usize) -> Result<usize> {
    if width == 0 || height == 0 {
        return Err(Error::invalid(
            "width/height",
            format!("an image needs at least one row and one column, got {width} x {height}"),
        ));
    }
    width.checked_mul(height).ok_or_else(|| {
        Error::invalid(
            "width/height",
            format!("{width} x {height} pixels overflow usize"),
        )
    })
}

impl<T: Copy> Image<T> {
    /// A `width x height` image with every pixel set to `fill`.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] if `width` or `height` is zero or their product overflows.
    pub fn new(width: usize, height: usize, fill: T) -> Result<Self> {
        let len = checked_len(width, height)?;
        Ok(Self {
            width,
            height,
            data: vec![fill; len],
        })
    }

    /// A `width x height` image whose pixel `(x, y)` is `f(x, y)`, filled row by row.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] if `width` or `height` is zero or their product overflows.
    pub fn from_fn(
        width: usize,
        height: usize,
        mut f: impl FnMut(usize, usize) -> T,
    ) -> Result<Self> {
        let len = checked_len(width, height)?;
        let mut data = Vec::with_capacity(len);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// The pixel at column `x`, row `y`, or `None` outside the image.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> Option<T> {
        if x < self.width && y < self.height {
            self.data.get(y * self.width + x).copied()
        } else {
            None
        }
    }

    /// A new image with `f` applied to every pixel.
    pub fn map<U>(&self, f: impl FnMut(T) -> U) -> Image<U> {
        Image {
            width: self.width,
            height: self.height,
            data: self.data.iter().copied().map(f).collect(),
        }
    }

    /// Sets every pixel to `value`.
    pub fn fill(&mut self, value: T) {
        self.data.fill(value);
    }
}

impl<T> Image<T> {
    /// Wraps row-major `data` of `width * height` pixels.
    ///
    /// # Errors
    /// [`Error::InvalidArgument`] if `width` or `height` is zero (or their product
    /// overflows); [`Error::DimensionMismatch`] if `data.len() != width * height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<T>) -> Result<Self> {
        let len = checked_len(width, height)?;
        if data.len() != len {
            return Err(Error::DimensionMismatch {
                what: "image data length (width * height)",
                expected: len,
                got: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Number of columns (pixels per row), at least 1.
    #[inline]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Number of rows, at least 1.
    #[inline]
    pub fn height(&self) -> usize {
        self.height
    }

    /// `(width, height)`.
    #[inline]
    pub fn dimensions(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Number of pixels, `width * height`.
    #[inline]
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// Always `false`: an image has at least one pixel. Present for API symmetry with
    /// [`Image::len`].
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// All pixels, row-major.
    #[inline]
    pub fn as_slice(&self) -> &[T] {
        &self.data
    }

    /// All pixels, row-major, mutable.
    #[inline]
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// The pixel buffer, row-major.
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }

    /// Row `y` (`width` pixels), or `None` if `y >= height`.
    #[inline]
    pub fn row(&self, y: usize) -> Option<&[T]> {
        if y < self.height {
            self.data.get(y * self.width..(y + 1) * self.width)
        } else {
            None
        }
    }

    /// Row `y` mutable, or `None` if `y >= height`.
    #[inline]
    pub fn row_mut(&mut self, y: usize) -> Option<&mut [T]> {
        if y < self.height {
            self.data.get_mut(y * self.width..(y + 1) * self.width)
        } else {
            None
        }
    }

    /// The rows from top to bottom, each `width` pixels long.
    pub fn rows(&self) -> std::slice::ChunksExact<'_, T> {
        self.data.chunks_exact(self.width)
    }

    /// The rows from top to bottom, mutable.
    pub fn rows_mut(&mut self) -> std::slice::ChunksExactMut<'_, T> {
        self.data.chunks_exact_mut(self.width)
    }

    /// Row `y`, for internal use with `y < height` guaranteed by the caller's loop.
    #[inline]
    fn row_in(&self, y: usize) -> &[T] {
        let w = self.width;
        &self.data[y * w..(y + 1) * w]
    }
}

impl<T: Copy + Default> Image<T> {
    /// Makes this an output buffer of `width x height` (both >= 1, from an existing image),
    /// keeping the allocation when it is large enough. Contents are unspecified afterwards.
    fn ensure_shape(&mut self, width: usize, height: usize) {
        if self.width != width || self.height != height {
            self.width = width;
            self.height = height;
            self.data.resize(width * height, T::default());
        }
    }
}

/// `img[(x, y)]`: the pixel at column `x`, row `y`.
///
/// # Panics
/// If `x >= width` or `y >= height`, like slice indexing. Use [`Image::get`] for a checked
/// access.
impl<T> Index<(usize, usize)> for Image<T> {
    type Output = T;

    #[inline]
    fn index(&self, (x, y): (usize, usize)) -> &T {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside {} x {} image",
            self.width,
            self.height
        );
        &self.data[y * self.width + x]
    }
}

/// `img[(x, y)] = v`: the pixel at column `x`, row `y`.
///
/// # Panics
/// If `x >= width` or `y >= height`, like slice indexing.
impl<T> IndexMut<(usize, usize)> for Image<T> {
    #[inline]
    fn index_mut(&mut self, (x, y): (usize, usize)) -> &mut T {
        assert!(
            x < self.width && y < self.height,
            "pixel ({x}, {y}) outside {} x {} image",
            self.width,
            self.height
        );
        &mut self.data[y * self.width + x]
    }
}
