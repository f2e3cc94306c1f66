//! Image files: PNG loading and saving for grey and RGB images (the `image` crate does the codecs).

use std::path::Path;

use super::color::luma601;
use super::{GrayImage, Image, RgbImage};
use crate::{Error, Result};

fn io_err(path: &Path, source: ::image::ImageError) -> Error {
    Error::ImageIo {
        path: path.to_path_buf(),
        source,
    }
}

/// The largest image, in pixels, that the loaders decode: 64 Mpx (8192 x 8192), above
/// any camera frame the experiments read. A file's header names its size before any
/// pixel is decoded, so a small file that claims a huge image (a PNG of 20000 x 20000
/// black pixels compresses to a few hundred KB) is refused without allocating for it.
pub const MAX_PIXELS: u64 = 1 << 26;

fn open_dynamic(path: &Path) -> Result<::image::DynamicImage> {
    use ::image::ImageDecoder as _;
    let decoder = ::image::ImageReader::open(path)
        .map_err(|e| io_err(path, ::image::ImageError::IoError(e)))?
        .with_guessed_format()
        .map_err(|e| io_err(path, ::image::ImageError::IoError(e)))?
        .into_decoder()
        .map_err(|e| io_err(path, e))?;
    let (width, height) = decoder.dimensions();
    if u64::from(width) * u64::from(height) > MAX_PIXELS {
        return Err(Error::ImageTooLarge {
            path: path.to_path_buf(),
            width,
            height,
            max_pixels: MAX_PIXELS,
        });
    }
    ::image::DynamicImage::from_decoder(decoder).map_err(|e| io_err(path, e))
}

fn dims_u32(path: &Path, width: usize, height: usize) -> Result<(u32, u32)> {
    match (u32::try_from(width), u32::try_from(height)) {
        (Ok(w), Ok(h)) => Ok((w, h)),
        _ => Err(io_err(
            path,
            ::image::ImageError::Parameter(::image::error::ParameterError::from_kind(
                ::image::error::ParameterErrorKind::DimensionMismatch,
            )),
        )),
    }
}

fn from_decoded<T>(path: &Path, width: u32, height: u32, data: Vec<T>) -> Result<Image<T>> {
    Image::from_vec(width as usize, height as usize, data).map_err(|_| {
        io_err(
            path,
            ::image::ImageError::Parameter(::image::error::ParameterError::from_kind(
                ::image::error::ParameterErrorKind::DimensionMismatch,
            )),
        )
    })
}

/// Loads an image file (format from its content; PNG is the one format compiled in) as
/// grey levels in `[0, 1]`.
///
/// Grey files load directly at full precision (a 16-bit PNG keeps all 16 bits, as
/// `v / 65535`); colour files are converted with the Rec. 601 weights of
/// [`Image::<[u8; 3]>::to_gray`] (at the file's precision). Alpha is ignored.
///
/// # Errors
/// [`Error::ImageIo`] with the path if the file cannot be opened or decoded;
/// [`Error::ImageTooLarge`] above [`MAX_PIXELS`].
pub fn load_gray(path: impl AsRef<Path>) -> Result<GrayImage> {
    let path = path.as_ref();
    let dynimg = open_dynamic(path)?;
    let (w, h) = (dynimg.width(), dynimg.height());
    let data = if dynimg.color().has_color() {
        dynimg
            .to_rgb32f()
            .into_raw()
            .chunks_exact(3)
            .map(|p| luma601(p[0], p[1], p[2]).clamp(0.0, 1.0))
            .collect()
    } else {
        dynimg.to_luma32f().into_raw()
    };
    from_decoded(path, w, h, data)
}

/// Saves grey levels as an 8-bit grey file (format from the extension; `.png`), each
/// value clamped to `[0, 1]` and rounded to `round(255 v)`. NaN is written as 0.
///
/// # Errors
/// [`Error::ImageIo`] with the path if the file cannot be encoded or written.
pub fn save_gray(path: impl AsRef<Path>, img: &GrayImage) -> Result<()> {
    let path = path.as_ref();
    let (w, h) = dims_u32(path, img.width, img.height)?;
    // `as u8` saturates and maps NaN to 0.
    let bytes: Vec<u8> = img
        .data
        .iter()
        .map(|&v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect();
    ::image::save_buffer(path, &bytes, w, h, ::image::ExtendedColorType::L8)
        .map_err(|e| io_err(path, e))
}

/// Loads an image file (format from its content) as 8-bit RGB. Grey files are expanded to
/// three equal channels, 16-bit files are reduced to 8 bits, alpha is ignored.
///
/// # Errors
/// [`Error::ImageIo`] with the path if the file cannot be opened or decoded;
/// [`Error::ImageTooLarge`] above [`MAX_PIXELS`].
pub fn load_rgb(path: impl AsRef<Path>) -> Result<RgbImage> {
    let path = path.as_ref();
    let dynimg = open_dynamic(path)?;
    let (w, h) = (dynimg.width(), dynimg.height());
    let data = dynimg
        .to_rgb8()
        .into_raw()
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    from_decoded(path, w, h, data)
}

/// Saves an 8-bit RGB file (format from the extension; `.png`).
///
/// # Errors
/// [`Error::ImageIo`] with the path if the file cannot be encoded or written.
pub fn save_rgb(path: impl AsRef<Path>, img: &RgbImage) -> Result<()> {
    let path = path.as_ref();
    let (w, h) = dims_u32(path, img.width, img.height)?;
    ::image::save_buffer(
        path,
        img.data.as_flattened(),
        w,
        h,
        ::image::ExtendedColorType::Rgb8,
    )
    .map_err(|e| io_err(path, e))
}
